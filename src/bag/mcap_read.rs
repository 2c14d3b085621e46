//! MCAP reading. The `mcap` crate's sans-io record reader walks the file (decompressing zstd/lz4
//! chunks as a stream, so a truncated chunk still yields its complete records); the record bodies
//! needed here (schema, channel, message, statistics) are parsed by the bounds-checked code below
//! rather than `mcap::parse_record`, so no input can panic.

use super::{BagError, BagMessage, MCAP_MAGIC, TopicInfo, io_err};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;
const OP_FOOTER: u8 = 0x02;
const OP_STATISTICS: u8 = 0x0B;
const OP_DATA_END: u8 = 0x0F;

/// Little-endian cursor over a record body; every read is bounds-checked.
struct Cur<'a> {
    b: &'a [u8],
    p: usize,
}

impl<'a> Cur<'a> {
    fn new(b: &'a [u8]) -> Self {
        Cur { b, p: 0 }
    }
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.p.checked_add(n)?;
        let s = self.b.get(self.p..end)?;
        self.p = end;
        Some(s)
    }
    fn u16(&mut self) -> Option<u16> {
        Some(u16::from_le_bytes(self.take(2)?.try_into().ok()?))
    }
    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
    fn bytes32(&mut self) -> Option<&'a [u8]> {
        let n = self.u32()? as usize;
        self.take(n)
    }
    fn string(&mut self) -> Option<String> {
        Some(String::from_utf8_lossy(self.bytes32()?).into_owned())
    }
    fn rest(&mut self) -> &'a [u8] {
        let s = &self.b[self.p.min(self.b.len())..];
        self.p = self.b.len();
        s
    }
}

struct Channel {
    topic: String,
    schema_id: u16,
    encoding: String,
}

#[derive(Default)]
struct Records {
    /// schema id -> (name, encoding)
    schemas: HashMap<u16, (String, String)>,
    channels: BTreeMap<u16, Channel>,
    stats: Option<BTreeMap<u16, u64>>,
    bad: BTreeMap<&'static str, u64>,
}

impl Records {
    fn schema(&mut self, body: &[u8]) {
        let mut c = Cur::new(body);
        let parsed = (|| Some((c.u16()?, c.string()?, c.string()?)))();
        match parsed {
            Some((id, name, enc)) if id != 0 => {
                self.schemas.entry(id).or_insert((name, enc));
            }
            _ => *self.bad.entry("schema").or_default() += 1,
        }
    }
    fn channel(&mut self, body: &[u8]) {
        let mut c = Cur::new(body);
        let parsed = (|| Some((c.u16()?, c.u16()?, c.string()?, c.string()?)))();
        match parsed {
            Some((id, schema_id, topic, encoding)) => {
                self.channels.entry(id).or_insert(Channel { topic, schema_id, encoding });
            }
            None => *self.bad.entry("channel").or_default() += 1,
        }
    }
    fn statistics(&mut self, body: &[u8]) {
        let mut c = Cur::new(body);
        let parsed = (|| {
            c.take(8 + 2 + 4 + 4 + 4 + 4 + 8 + 8)?;
            let map = c.bytes32()?;
            let mut m = Cur::new(map);
            let mut counts = BTreeMap::new();
            while m.p < map.len() {
                let id = m.u16()?;
                let n = m.u64()?;
                counts.insert(id, n);
            }
            Some(counts)
        })();
        match parsed {
            Some(counts) => self.stats = Some(counts),
            None => *self.bad.entry("statistics").or_default() += 1,
        }
    }
    fn msg_type(&self, ch: &Channel) -> String {
        self.schemas.get(&ch.schema_id).map(|s| s.0.clone()).unwrap_or_default()
    }
    fn topic_list(&self, counts: &BTreeMap<u16, u64>) -> Vec<TopicInfo> {
        self.channels
            .iter()
            .map(|(id, ch)| TopicInfo { name: ch.topic.clone(), msg_type: self.msg_type(ch), count: counts.get(id).copied().unwrap_or(0) })
            .collect()
    }
}

/// Topics of one MCAP file: from its summary section (schemas, channels, statistics) when it
/// has a usable one, else from a scan of the whole file.
pub(super) fn topics(path: &Path, notes: &mut Vec<String>) -> Result<Vec<TopicInfo>, BagError> {
    match read_summary(path)? {
        Summary::Usable(recs) => {
            if let Some(stats) = &recs.stats
                && (!recs.channels.is_empty() || stats.is_empty())
            {
                return Ok(recs.topic_list(stats));
            }
        }
        Summary::Absent => {}
        Summary::Damaged(why) => notes.push(format!("{}: {why}; scanned the whole file instead", path.display())),
    }
    let buf = std::fs::read(path).map_err(|e| io_err(path, e))?;
    let mut scan = Scan::new(None, false);
    scan.run(&buf);
    Ok(scan.recs.topic_list(&scan.counts))
}

enum Summary {
    Usable(Records),
    /// A valid file written without a summary section.
    Absent,
    Damaged(String),
}

/// The summary section's records, if the file has a usable footer and summary.
fn read_summary(path: &Path) -> Result<Summary, BagError> {
    let mut f = std::fs::File::open(path).map_err(|e| io_err(path, e))?;
    let len = f.metadata().map_err(|e| io_err(path, e))?.len();
    const TAIL: u64 = 1 + 8 + 20 + 8;
    let damaged = |why: &str| Ok(Summary::Damaged(why.to_string()));
    if len < 8 + TAIL {
        return damaged("too short for an MCAP footer (truncated?)");
    }
    let mut tail = [0u8; TAIL as usize];
    f.seek(SeekFrom::Start(len - TAIL)).and_then(|_| f.read_exact(&mut tail)).map_err(|e| io_err(path, e))?;
    if &tail[29..] != MCAP_MAGIC || tail[0] != OP_FOOTER || u64::from_le_bytes(tail[1..9].try_into().unwrap()) != 20 {
        return damaged("does not end with an MCAP footer and magic (truncated?)");
    }
    let summary_start = u64::from_le_bytes(tail[9..17].try_into().unwrap());
    let footer_at = len - TAIL;
    if summary_start == 0 {
        return Ok(Summary::Absent);
    }
    if summary_start < 8 || summary_start > footer_at {
        return damaged("the footer points outside the file");
    }
    let mut sec = vec![0u8; (footer_at - summary_start) as usize];
    f.seek(SeekFrom::Start(summary_start)).and_then(|_| f.read_exact(&mut sec)).map_err(|e| io_err(path, e))?;
    let mut recs = Records::default();
    let mut p = 0usize;
    while p < sec.len() {
        let Some(head) = sec.get(p..p + 9) else { return damaged("malformed summary section") };
        let op = head[0];
        let n = u64::from_le_bytes(head[1..9].try_into().unwrap());
        let start = p + 9;
        let Some(end) = usize::try_from(n).ok().and_then(|n| start.checked_add(n)).filter(|&e| e <= sec.len()) else {
            return damaged("malformed summary section");
        };
        let body = &sec[start..end];
        match op {
            OP_SCHEMA => recs.schema(body),
            OP_CHANNEL => recs.channel(body),
            OP_STATISTICS => recs.statistics(body),
            _ => {}
        }
        p = end;
    }
    if !recs.bad.is_empty() {
        return damaged("malformed summary section");
    }
    Ok(Summary::Usable(recs))
}

/// One linear pass over an MCAP file.
struct Scan<'w> {
    want: Option<&'w HashSet<&'w str>>,
    collect: bool,
    recs: Records,
    counts: BTreeMap<u16, u64>,
    unknown_channel: BTreeMap<u16, u64>,
    messages: Vec<BagMessage>,
    /// Why the pass stopped early, if it did.
    error: Option<String>,
    /// Per channel: wanted? (cached).
    wanted: HashMap<u16, bool>,
    bad_messages: u64,
    data_end: bool,
}

impl<'w> Scan<'w> {
    fn new(want: Option<&'w HashSet<&'w str>>, collect: bool) -> Self {
        Scan {
            want,
            collect,
            recs: Records::default(),
            counts: BTreeMap::new(),
            unknown_channel: BTreeMap::new(),
            messages: Vec::new(),
            error: None,
            wanted: HashMap::new(),
            bad_messages: 0,
            data_end: false,
        }
    }

    fn message(&mut self, body: &[u8]) {
        let mut c = Cur::new(body);
        let Some((channel, _seq, log_time, _pub)) = (|| Some((c.u16()?, c.u32()?, c.u64()?, c.u64()?)))() else {
            self.bad_messages += 1;
            return;
        };
        let data = c.rest();
        let Some(ch) = self.recs.channels.get(&channel) else {
            *self.unknown_channel.entry(channel).or_default() += 1;
            return;
        };
        *self.counts.entry(channel).or_default() += 1;
        if !self.collect {
            return;
        }
        let want = self.want;
        let wanted = *self.wanted.entry(channel).or_insert_with(|| want.is_none_or(|w| w.contains(ch.topic.as_str())));
        if wanted {
            self.messages.push(BagMessage { topic: ch.topic.clone(), log_time, data: data.to_vec() });
        }
    }

    fn record(&mut self, op: u8, body: &[u8]) {
        match op {
            OP_SCHEMA => self.recs.schema(body),
            OP_CHANNEL => self.recs.channel(body),
            OP_MESSAGE => self.message(body),
            OP_DATA_END => self.data_end = true,
            _ => {}
        }
    }

    fn run(&mut self, buf: &[u8]) {
        if !buf.starts_with(MCAP_MAGIC) {
            self.error = Some("not an MCAP file (bad magic bytes)".into());
            return;
        }
        // Records cannot be longer than the file, except inside compressed chunks.
        let limit = buf.len().saturating_mul(16).max(256 << 20);
        let opts = LinearReaderOptions::default().with_emit_chunks(false).with_record_length_limit(limit);
        let mut reader = LinearReader::new_with_options(opts);
        let mut rest = buf;
        loop {
            // The record reader should not panic on any bytes; if it does, stop here like at
            // any other damage.
            let r = &mut reader;
            let ev = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || {
                let r = r;
                r.next_event()
            }));
            let ev = match ev {
                Ok(Some(ev)) => ev,
                Ok(None) => break,
                Err(_) => {
                    self.error = Some("the MCAP record reader failed on malformed data".into());
                    return;
                }
            };
            match ev {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let k = need.min(rest.len());
                    reader.insert(k).copy_from_slice(&rest[..k]);
                    reader.notify_read(k);
                    rest = &rest[k..];
                }
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    self.record(opcode, data);
                    if self.data_end {
                        return;
                    }
                }
                Err(e) => {
                    let at = buf.len() - rest.len();
                    self.error = Some(match e {
                        mcap::McapError::UnexpectedEof => {
                            format!("truncated: the file ({} bytes) ends inside a record", buf.len())
                        }
                        e => format!("{e} (near byte {at} of {})", buf.len()),
                    });
                    return;
                }
            }
        }
        self.error = Some("no data end record (truncated?)".into());
    }

    /// Warnings of this pass, naming the file.
    fn warnings(&self, path: &Path, out: &mut Vec<String>) {
        let p = path.display();
        let read: u64 = self.counts.values().sum();
        if let Some(e) = &self.error {
            out.push(format!("{p}: {e}; read the {read} complete messages before the damage"));
        }
        for (id, n) in &self.unknown_channel {
            out.push(format!("{p}: skipped {n} messages on unknown channel id {id}"));
        }
        if self.bad_messages > 0 {
            out.push(format!("{p}: skipped {} malformed message records", self.bad_messages));
        }
        for (what, n) in &self.recs.bad {
            out.push(format!("{p}: skipped {n} malformed {what} records"));
        }
        for (id, ch) in &self.recs.channels {
            let wanted = self.want.is_none_or(|w| w.contains(ch.topic.as_str()));
            if !wanted || self.counts.get(id).copied().unwrap_or(0) == 0 {
                continue;
            }
            if ch.encoding != "cdr" {
                out.push(format!("{p}: topic {} has message encoding '{}', not cdr", ch.topic, ch.encoding));
            }
            if ch.schema_id != 0 && !self.recs.schemas.contains_key(&ch.schema_id) {
                out.push(format!("{p}: topic {} refers to missing schema id {}", ch.topic, ch.schema_id));
            }
        }
    }
}

/// Appends the wanted messages of one MCAP file (file order) and warnings for what could not be
/// read.
pub(super) fn read_file(path: &Path, want: Option<&HashSet<&str>>, out: &mut Vec<BagMessage>, warnings: &mut Vec<String>) {
    let buf = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) => {
            warnings.push(io_err(path, e).to_string());
            return;
        }
    };
    let mut scan = Scan::new(want, true);
    scan.run(&buf);
    scan.warnings(path, warnings);
    out.append(&mut scan.messages);
}
