//! sqlite3 storage (`.db3`): tables `topics(id, name, type, serialization_format,
//! offered_qos_profiles, ...)` and `messages(id, topic_id, timestamp, data)`.

use super::{BagError, BagMessage, TopicInfo};
use rusqlite::{Connection, OpenFlags};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::Path;

fn open(path: &Path) -> Result<Connection, BagError> {
    let flags = OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX | OpenFlags::SQLITE_OPEN_URI;
    Connection::open_with_flags(path, flags).map_err(|source| BagError::Sqlite { path: path.to_path_buf(), source })
}

fn table_error(path: &Path, e: rusqlite::Error) -> BagError {
    let msg = e.to_string();
    if msg.contains("no such table") || msg.contains("no such column") {
        BagError::Format { path: path.to_path_buf(), reason: format!("not a rosbag2 sqlite3 bag: {msg}") }
    } else {
        BagError::Sqlite { path: path.to_path_buf(), source: e }
    }
}

/// (id, name, type) of the topics table.
fn topic_rows(path: &Path, conn: &Connection) -> Result<Vec<(i64, String, String)>, BagError> {
    let mut st = conn.prepare("SELECT id, name, type FROM topics ORDER BY id").map_err(|e| table_error(path, e))?;
    let rows = st.query_map([], |r| Ok((r.get::<_, i64>(0)?, r.get::<_, String>(1)?, r.get::<_, String>(2)?))).map_err(|e| table_error(path, e))?;
    rows.collect::<Result<Vec<_>, _>>().map_err(|e| table_error(path, e))
}

pub(super) fn topics(path: &Path, notes: &mut Vec<String>) -> Result<Vec<TopicInfo>, BagError> {
    let conn = open(path)?;
    let rows = topic_rows(path, &conn)?;
    let mut counts: HashMap<i64, u64> = HashMap::new();
    let grouped = (|| -> rusqlite::Result<()> {
        let mut st = conn.prepare("SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id")?;
        let mut it = st.query([])?;
        while let Some(r) = it.next()? {
            counts.insert(r.get(0)?, r.get::<_, i64>(1)?.max(0) as u64);
        }
        Ok(())
    })();
    if let Err(e) = grouped {
        if e.to_string().contains("no such table") {
            return Err(table_error(path, e));
        }
        // A damaged database: count the rows that can be read, as read() will.
        counts.clear();
        let partial = (|| -> rusqlite::Result<()> {
            let mut st = conn.prepare("SELECT topic_id FROM messages")?;
            let mut it = st.query([])?;
            while let Some(r) = it.next()? {
                *counts.entry(r.get(0)?).or_default() += 1;
            }
            Ok(())
        })();
        let e = partial.err().unwrap_or(e);
        notes.push(format!("{}: sqlite3: {e}; counted the messages that can be read", path.display()));
    }
    Ok(rows.into_iter().map(|(id, name, msg_type)| TopicInfo { name, msg_type, count: counts.get(&id).copied().unwrap_or(0) }).collect())
}

pub(super) fn read_file(path: &Path, want: Option<&HashSet<&str>>, out: &mut Vec<BagMessage>, warnings: &mut Vec<String>) {
    let p = path.display();
    let result = (|| -> Result<(), BagError> {
        let conn = open(path)?;
        let rows = topic_rows(path, &conn)?;
        let all_ids: HashSet<i64> = rows.iter().map(|r| r.0).collect();
        let topics: HashMap<i64, String> =
            rows.into_iter().filter(|(_, name, _)| want.is_none_or(|w| w.contains(name.as_str()))).map(|(id, name, _)| (id, name)).collect();
        if topics.is_empty() {
            return Ok(());
        }
        let sql = if want.is_some() {
            let ids: Vec<String> = topics.keys().map(|i| i.to_string()).collect();
            format!("SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN ({})", ids.join(","))
        } else {
            "SELECT topic_id, timestamp, data FROM messages".to_string()
        };
        let mut st = conn.prepare(&sql).map_err(|e| table_error(path, e))?;
        let mut rows = st.query([]).map_err(|e| table_error(path, e))?;
        let mut unknown: BTreeMap<i64, u64> = BTreeMap::new();
        let (mut negative, mut bad) = (0u64, 0u64);
        let mut read = 0u64;
        loop {
            let row = match rows.next() {
                Ok(Some(r)) => r,
                Ok(None) => break,
                Err(e) => {
                    warnings.push(format!("{p}: sqlite3: {e}; read {read} messages before the damage"));
                    break;
                }
            };
            let (tid, ts, data) = match (row.get::<_, i64>(0), row.get::<_, i64>(1), row.get::<_, Vec<u8>>(2)) {
                (Ok(a), Ok(b), Ok(c)) => (a, b, c),
                _ => {
                    bad += 1;
                    continue;
                }
            };
            let Some(topic) = topics.get(&tid) else {
                if !all_ids.contains(&tid) {
                    *unknown.entry(tid).or_default() += 1;
                }
                continue;
            };
            let Ok(log_time) = u64::try_from(ts) else {
                negative += 1;
                continue;
            };
            read += 1;
            out.push(BagMessage { topic: topic.clone(), log_time, data });
        }
        for (id, n) in unknown {
            warnings.push(format!("{p}: skipped {n} messages with unknown topic id {id}"));
        }
        if negative > 0 {
            warnings.push(format!("{p}: skipped {negative} messages with a negative timestamp"));
        }
        if bad > 0 {
            warnings.push(format!("{p}: skipped {bad} message rows with missing or mistyped columns"));
        }
        Ok(())
    })();
    if let Err(e) = result {
        warnings.push(e.to_string());
    }
}
