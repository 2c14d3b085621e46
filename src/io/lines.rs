//! The line protocols of the command line (`eval`, `lift`, `mass-matrix`): one JSON answer line
//! per input line, written and flushed as soon as the line is read, so that a planner can keep the
//! command open as a co-process.
//!
//! Conventions shared by the three: lines end with `\n` (a trailing `\r` is dropped); blank lines
//! are skipped; a line that is too long, not UTF-8, not JSON or otherwise bad is answered with
//! `{"error": "..."}` (the lift: `{"ok": false, "error": "..."}`) and the stream goes on; no answer
//! holds `null` where a number belongs (a result that is not finite becomes an error object).
//! A JSON document spread over several lines (pretty-printed) is read until its brackets balance
//! and answered as one.

use crate::error::{ShellError, ShellResult};
use crate::io::plan::{Sequencer, full_sample, lift_plan_each, lifted_json, parse_plan_text, parse_sample, parse_spatial_sample};
use crate::lift::{LiftStream, Lifter};
use crate::map::{ConfigurationInput, Evaluator};
use crate::model::Model;
use serde_json::{Value, json};
use std::io::{BufRead, Write};

/// Longest `eval` / `mass-matrix` line (bytes).
pub const MAX_LINE: usize = 1 << 20;
/// Longest `lift` request (bytes; a plan of 100,000 samples with derivatives is about 25 MB).
pub const MAX_LIFT_REQUEST: usize = 64 << 20;

/// One line read by [`read_line`].
#[derive(Debug, PartialEq, Eq)]
pub enum Line {
    /// The line is in the buffer (without its line ending).
    Read,
    /// The line had this many bytes, more than the limit; it was consumed and dropped.
    TooLong(usize),
}

/// Reads the next line into `buf` (cleared first), keeping at most `max` bytes; `None` at the end
/// of input. Memory stays bounded by `max` whatever the input.
pub fn read_line(r: &mut impl BufRead, buf: &mut Vec<u8>, max: usize) -> std::io::Result<Option<Line>> {
    buf.clear();
    let mut len = 0usize;
    let mut any = false;
    loop {
        let avail = match r.fill_buf() {
            Ok(a) => a,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if avail.is_empty() {
            break;
        }
        any = true;
        let (chunk, done) = match avail.iter().position(|&b| b == b'\n') {
            Some(i) => (&avail[..i], Some(i + 1)),
            None => (avail, None),
        };
        if len + chunk.len() <= max {
            buf.extend_from_slice(chunk);
        }
        len += chunk.len();
        let used = done.unwrap_or(chunk.len());
        r.consume(used);
        if done.is_some() {
            break;
        }
    }
    if !any {
        return Ok(None);
    }
    if len > max {
        buf.clear();
        return Ok(Some(Line::TooLong(len)));
    }
    if buf.last() == Some(&b'\r') {
        buf.pop();
    }
    Ok(Some(Line::Read))
}

/// The line as text, or why it is not.
pub fn utf8(line: &[u8]) -> std::result::Result<&str, String> {
    std::str::from_utf8(line).map_err(|e| format!("the line is not valid UTF-8 (at byte {})", e.valid_up_to()))
}

/// Whether a JSON value holds `null` anywhere (serde_json writes non-finite numbers as `null`).
pub fn has_null(v: &Value) -> bool {
    match v {
        Value::Null => true,
        Value::Array(a) => a.iter().any(has_null),
        Value::Object(o) => o.values().any(has_null),
        _ => false,
    }
}

/// `v`, or an error object when some number in it is not finite.
fn finite_or_error(v: Value) -> Value {
    if has_null(&v) { json!({"error": "the result is not finite: the input is out of range"}) } else { v }
}

/// Net bracket depth of JSON text (`{`/`[` minus `}`/`]` outside strings), fed line by line:
/// > 0 means the document continues on the next line. Linear in the text, whatever its length.
#[derive(Clone, Copy, Debug, Default)]
pub struct Depth {
    depth: isize,
    in_str: bool,
    escaped: bool,
}

impl Depth {
    pub fn feed(&mut self, text: &str) -> isize {
        for b in text.bytes() {
            if self.in_str {
                match (self.escaped, b) {
                    (true, _) => self.escaped = false,
                    (false, b'\\') => self.escaped = true,
                    (false, b'"') => self.in_str = false,
                    _ => {}
                }
            } else {
                match b {
                    b'"' => self.in_str = true,
                    b'{' | b'[' => self.depth += 1,
                    b'}' | b']' => self.depth -= 1,
                    _ => {}
                }
            }
        }
        self.depth
    }
}

/// The `eval` answer to one line: the flat-output pose, or `{"error"}` (for a configuration inside
/// the singular set of a `flat_except` map, with `"singular"`: see [`singular_json`]).
pub fn eval_line(ev: &Evaluator, line: &str) -> Value {
    let answer = match serde_json::from_str::<ConfigurationInput>(line) {
        Err(e) => json!({"error": format!("bad configuration: {e}")}),
        Ok(c) => match ev.evaluate(&c) {
            Ok(p) => serde_json::to_value(p).unwrap_or_else(|e| json!({"error": e.to_string()})),
            Err(crate::error::Error::Singular(p)) => json!({"error": p.to_string(), "singular": singular_json(&p)}),
            Err(e) => json!({"error": e.to_string()}),
        },
    };
    finite_or_error(answer)
}

/// Where a refused shape is in the singular set, as the line protocols write it:
/// `{"shape": {joint: value}, "regularity": r, "threshold": t, "evidence": "cell" | "fold" |
/// "listed", "at": {joint: value}}` (`regularity` absent for maps that store only the singular
/// points; `at`: the grid point, fold or listed point that puts it there).
pub fn singular_json(p: &crate::map::SingularPoint) -> Value {
    use crate::map::SingularEvidence;
    let named = |v: &[f64]| -> serde_json::Map<String, Value> { p.joints.iter().zip(v).map(|(n, x)| (n.clone(), json!(x))).collect() };
    let (evidence, at) = match &p.evidence {
        SingularEvidence::Cell(at) => ("cell", at),
        SingularEvidence::Fold(at) => ("fold", at),
        SingularEvidence::Listed(at) => ("listed", at),
    };
    let mut o = serde_json::Map::new();
    o.insert("shape".into(), Value::Object(named(&p.shape)));
    if let Some(r) = p.regularity.filter(|r| r.is_finite()) {
        o.insert("regularity".into(), json!(r));
    }
    o.insert("threshold".into(), json!(p.threshold));
    o.insert("evidence".into(), json!(evidence));
    o.insert("at".into(), Value::Object(named(at)));
    Value::Object(o)
}

/// Largest |value| of a `mass-matrix` coordinate, rate or acceleration.
pub const MAX_COORDINATE: f64 = 1e6;

/// The `mass-matrix` answer to one line `{"q": [...], "qd": [...], "qdd": [...]}` (q: `nq`
/// configuration coordinates; qd, qdd: `nv` velocity coordinates, which differ where a floating
/// joint has a quaternion): `{"M"}` (nv × nv) and `"tau"` (nv) with `qd` and `qdd`, or `{"error"}`.
pub fn mass_matrix_line(model: &Model, line: &str) -> Value {
    match mass_matrix(model, line) {
        Ok(v) => finite_or_error(v),
        Err(e) => json!({"error": e}),
    }
}

fn mass_matrix(model: &Model, line: &str) -> std::result::Result<Value, String> {
    let v: Value = serde_json::from_str(line).map_err(|e| format!("not JSON: {e}"))?;
    let o = v.as_object().ok_or("a line must be a JSON object {\"q\": [...]}")?;
    if let Some(k) = o.keys().find(|k| !["q", "qd", "qdd"].contains(&k.as_str())) {
        return Err(format!("unknown key `{k}` (known: q, qd, qdd)"));
    }
    let vector = |key: &str, n: usize| -> std::result::Result<Option<Vec<f64>>, String> {
        let Some(x) = o.get(key).filter(|x| !x.is_null()) else { return Ok(None) };
        let r: Vec<f64> = serde_json::from_value(x.clone()).map_err(|e| format!("{key}: {e}"))?;
        if r.len() != n || r.iter().any(|x| !(x.is_finite() && x.abs() <= MAX_COORDINATE)) {
            return Err(format!("{key} must have {n} finite entries of at most {MAX_COORDINATE:e} in magnitude"));
        }
        Ok(Some(r))
    };
    let (nq, nv) = (model.nq(), model.nv());
    let q = vector("q", nq)?.ok_or_else(|| format!("`q` ({nq} numbers in the order of `coordinates`) is required"))?;
    for j in model.joints.iter().filter(|j| j.kind == crate::model::JointKind::Floating) {
        // the orientation [qx, qy, qz, qw] is normalized; it must not be zero
        let quaternion = &q[j.idx_q + 3..j.idx_q + 7];
        if !(quaternion.iter().map(|x| x * x).sum::<f64>() >= 1e-18) {
            return Err(format!("the orientation quaternion of `{}` (q[{}..{}]) is zero", j.name, j.idx_q + 3, j.idx_q + 7));
        }
    }
    let mut kin = model.kinematics(&q);
    let m = model.mass_matrix(&mut kin);
    let rows: Vec<Vec<f64>> = (0..m.nrows()).map(|i| m.row(i).iter().cloned().collect()).collect();
    Ok(match (vector("qd", nv)?, vector("qdd", nv)?) {
        (Some(qd), Some(qdd)) => {
            let tau = model.inverse_dynamics(&mut kin, &qd, &qdd, &nalgebra::Vector3::new(0.0, 0.0, -9.81));
            json!({"M": rows, "tau": tau.as_slice()})
        }
        (None, None) => json!({"M": rows}),
        _ => return Err("give both `qd` and `qdd` (for tau) or neither".into()),
    })
}

fn stdin(source: std::io::Error) -> ShellError {
    ShellError::Read { path: "stdin".into(), source }
}

fn stdout(source: std::io::Error) -> ShellError {
    ShellError::Write { path: "stdout".into(), source }
}

/// Answers every line of `input` on `out` with `answer`, flushing after each; blank lines are
/// skipped, bad lines answered with `{"error"}`. Returns the number of lines answered.
pub fn serve_lines(input: &mut impl BufRead, out: &mut impl Write, mut answer: impl FnMut(&str) -> Value) -> ShellResult<usize> {
    let mut buf = Vec::new();
    let mut n = 0;
    while let Some(line) = read_line(input, &mut buf, MAX_LINE).map_err(stdin)? {
        let v = match line {
            Line::TooLong(len) => json!({"error": format!("the line has {len} bytes, more than the limit of {MAX_LINE}")}),
            Line::Read => match utf8(&buf) {
                Err(e) => json!({"error": e}),
                Ok(text) if text.trim().is_empty() => continue,
                Ok(text) => answer(text),
            },
        };
        writeln!(out, "{v}").and_then(|_| out.flush()).map_err(stdout)?;
        n += 1;
    }
    Ok(n)
}

/// Counts of a lift session: samples lifted ok, and flagged or refused.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LiftCounts {
    pub ok: usize,
    pub flagged: usize,
}

impl LiftCounts {
    fn add(&mut self, r: &std::result::Result<crate::lift::LiftedSample, String>) {
        if r.as_ref().is_ok_and(|s| s.ok()) {
            self.ok += 1;
        } else {
            self.flagged += 1;
        }
    }
}

/// The `lift` line protocol. Each request is one JSON object, on one line (or pretty-printed over
/// several): a whole plan `{"samples": [...]}` is answered with one line `{"samples": [...]}`
/// (lifted on its own, first sample from the global search near the seed; missing derivatives from
/// the spline through the plan), a single sample `{"t", "pose", "velocity", "acceleration", "jerk",
/// "snap"}` with one lifted sample, continuing from the previous single-sample lines.
pub struct LiftSession<'l, 'a> {
    lifter: &'l Lifter<'a>,
    seed: Option<Vec<f64>>,
    stream: LiftStream<'l, 'a>,
    sequencer: Sequencer,
    pub counts: LiftCounts,
}

impl<'l, 'a> LiftSession<'l, 'a> {
    pub fn new(lifter: &'l Lifter<'a>, seed: Option<Vec<f64>>) -> Self {
        LiftSession { lifter, stream: lifter.stream(seed.clone()), seed, sequencer: Sequencer::default(), counts: LiftCounts::default() }
    }

    fn error(&mut self, out: &mut impl Write, e: &str) -> std::io::Result<()> {
        self.counts.flagged += 1;
        writeln!(out, "{}", json!({"ok": false, "error": e}))
    }

    /// Answers one request (a complete JSON document) on `out`, without flushing.
    pub fn request(&mut self, text: &str, out: &mut impl Write) -> std::io::Result<()> {
        let lifter = self.lifter;
        let bundle = lifter.bundle();
        let group = bundle.group;
        let is_plan = text.trim_start().strip_prefix('{').is_some_and(|r| r.trim_start().starts_with("\"samples\""));
        if !group.is_planar() {
            return self.spatial_request(text, is_plan, out);
        }
        if is_plan {
            let (plan, times) = match parse_plan_text(text, &group) {
                Ok(p) => p,
                Err(e) => return self.error(out, &e),
            };
            out.write_all(b"{\"samples\":[")?;
            let mut first = true;
            let mut result = Ok(());
            let counts = &mut self.counts;
            lift_plan_each(lifter, plan, self.seed.clone(), |k, t, r| {
                counts.add(&r);
                let t = if t.is_finite() { t } else { times[k] };
                let v = sample_json(bundle, t, &r);
                if result.is_ok() {
                    result =
                        (if first { Ok(()) } else { out.write_all(b",") }).and_then(|_| serde_json::to_writer(&mut *out, &v).map_err(std::io::Error::other));
                }
                first = false;
            });
            result?;
            return out.write_all(b"]}\n");
        }
        let v: Value = match serde_json::from_str(text) {
            Ok(v) => v,
            Err(e) => return self.error(out, &format!("not JSON: {e}")),
        };
        if v.as_object().is_some_and(|o| o.contains_key("samples")) {
            return self.error(out, "a plan request has the one key `samples`");
        }
        let r = self.sequencer.next(parse_sample(&v, &group)).and_then(|p| full_sample(&p)).map(|s| self.stream.push(&s));
        self.counts.add(&r);
        let t = v.get("t").and_then(Value::as_f64).filter(|t| t.is_finite()).unwrap_or(f64::NAN);
        writeln!(out, "{}", sample_json(bundle, t, &r))
    }

    /// A request for a spatial group: a 3-D sample ([`parse_spatial_sample`]) or a plan of them
    /// (`{"samples": [...]}`, lifted on its own from the seed), answered like planar ones.
    fn spatial_request(&mut self, text: &str, is_plan: bool, out: &mut impl Write) -> std::io::Result<()> {
        let bundle = self.lifter.bundle();
        let v: Value = match serde_json::from_str(text) {
            Ok(v) => v,
            Err(e) => return self.error(out, &format!("not JSON: {e}")),
        };
        let time = |v: &Value| v.get("t").and_then(Value::as_f64).filter(|t| t.is_finite()).unwrap_or(f64::NAN);
        if is_plan {
            let Some(samples) = v.get("samples").and_then(Value::as_array).filter(|_| v.as_object().is_some_and(|o| o.len() == 1)) else {
                return self.error(out, "a plan request has the one key `samples`, an array");
            };
            let mut stream = self.lifter.stream(self.seed.clone());
            let answers: Vec<Value> = samples
                .iter()
                .map(|x| {
                    let r = parse_spatial_sample(x).map(|s| stream.push_motion(&s));
                    self.counts.add(&r);
                    sample_json(bundle, time(x), &r)
                })
                .collect();
            return writeln!(out, "{}", json!({ "samples": answers }));
        }
        if v.as_object().is_some_and(|o| o.contains_key("samples")) {
            return self.error(out, "a plan request has the one key `samples`");
        }
        let r = parse_spatial_sample(&v).map(|s| self.stream.push_motion(&s));
        self.counts.add(&r);
        writeln!(out, "{}", sample_json(bundle, time(&v), &r))
    }

    /// Serves every request of `input` on `out`, flushing after each answer.
    pub fn serve(&mut self, input: &mut impl BufRead, out: &mut impl Write) -> ShellResult<()> {
        let mut buf = Vec::new();
        // A document spread over several lines, and its bracket depth so far.
        let mut doc = String::new();
        let mut depth = Depth::default();
        while let Some(line) = read_line(input, &mut buf, MAX_LIFT_REQUEST).map_err(stdin)? {
            let answered = match line {
                Line::TooLong(len) => {
                    doc.clear();
                    depth = Depth::default();
                    self.error(out, &format!("the line has {len} bytes, more than the limit of {MAX_LIFT_REQUEST}"))
                }
                Line::Read => match utf8(&buf) {
                    Err(e) => {
                        doc.clear();
                        depth = Depth::default();
                        self.error(out, &e)
                    }
                    Ok(text) if text.trim().is_empty() => continue,
                    Ok(text) if doc.len() + text.len() > MAX_LIFT_REQUEST => {
                        doc.clear();
                        depth = Depth::default();
                        self.error(out, &format!("the request has more than {MAX_LIFT_REQUEST} bytes"))
                    }
                    Ok(text) => {
                        if depth.feed(text) > 0 {
                            if !doc.is_empty() {
                                doc.push('\n');
                            }
                            doc.push_str(text);
                            continue;
                        }
                        depth = Depth::default();
                        if doc.is_empty() {
                            // The usual case, one request per line: answered from the line buffer.
                            self.request(text, out)
                        } else {
                            doc.push('\n');
                            doc.push_str(text);
                            let text = std::mem::take(&mut doc);
                            self.request(&text, out)
                        }
                    }
                },
            };
            answered.and_then(|_| out.flush()).map_err(stdout)?;
        }
        if !doc.is_empty() {
            self.error(out, "the input ends inside a JSON document (its brackets do not close)").and_then(|_| out.flush()).map_err(stdout)?;
        }
        Ok(())
    }
}

fn sample_json(bundle: &crate::bundle::Bundle, t: f64, r: &std::result::Result<crate::lift::LiftedSample, String>) -> Value {
    let v = lifted_json(bundle, t, r);
    if has_null(&v) {
        let mut e = json!({"ok": false, "error": "the lifted sample is not finite: the input is out of range"});
        if t.is_finite() {
            e["t"] = json!(t);
        }
        e
    } else {
        v
    }
}
