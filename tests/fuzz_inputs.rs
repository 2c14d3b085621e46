//! Property / mutation fuzz targets, one per input surface of the CLI (problem file, map file,
//! `eval` / `lift` / `mass-matrix` lines, bags; the URDF has its own): valid seed inputs mutated
//! by random byte edits and hostile tokens, run through the same library functions the commands
//! use. The property everywhere: no panic, an answer within seconds, and no `null` where a number
//! belongs; a clear error is always an acceptable answer.
//!
//! `GEOFLAT_FUZZ_CASES` sets the cases per target (default 48, what CI runs); e.g.
//! `GEOFLAT_FUZZ_CASES=5000 cargo test --release --test fuzz_inputs` for a longer campaign.
//! proptest shrinks a failure to a minimal input and prints it.
use geoflat::io::lines::{LiftSession, eval_line, has_null, mass_matrix_line};
use geoflat::lift::{LiftOptions, Lifter};
use geoflat::map::FlatOutputMap;
use geoflat::problem::Problem;
use proptest::prelude::*;
use serde_json::{Value, json};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

fn cases() -> u32 {
    std::env::var("GEOFLAT_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(48)
}

fn config() -> ProptestConfig {
    ProptestConfig { cases: cases(), failure_persistence: None, ..ProptestConfig::default() }
}

/// Longest time one case may take (a hang guard, not a performance figure).
const CASE_LIMIT: Duration = Duration::from_secs(10);

fn bounded<T>(what: &str, f: impl FnOnce() -> T) -> T {
    let t0 = Instant::now();
    let r = f();
    assert!(t0.elapsed() < CASE_LIMIT, "{what} took {:?}", t0.elapsed());
    r
}

/// Tokens that break parsers: structure, extreme numbers, YAML specials, odd bytes.
const TOKENS: &[&str] = &[
    "[",
    "]",
    "{",
    "}",
    ":",
    ": ",
    "- ",
    ",",
    "\n",
    "\n  ",
    "\"",
    "'",
    "#",
    "&a ",
    "*a",
    "!!binary ",
    "~",
    "null",
    "true",
    "0",
    "-1",
    "1e308",
    "-1e308",
    "1e-320",
    "NaN",
    ".nan",
    ".inf",
    "-.inf",
    "9999999999999999999999",
    "é",
    "\u{0}",
    "\u{feff}",
    "\\u0000",
    "\"\\ud800\"",
    "[[[[[[[[",
    "]]]]]]]]",
    "{{{{",
    "}}}}",
    "---\n",
    "...\n",
    "<<: ",
    "? ",
    "|\n",
    ">\n",
    "\t",
];

#[derive(Clone, Debug)]
enum Mutation {
    Byte(f64, u8),
    Insert(f64, usize),
    Delete(f64, usize),
    Duplicate(f64, usize),
    Repeat(f64, usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (0.0..1.0, any::<u8>()).prop_map(|(p, b)| Mutation::Byte(p, b)),
        (0.0..1.0, 0..TOKENS.len()).prop_map(|(p, t)| Mutation::Insert(p, t)),
        (0.0..1.0, 1usize..40).prop_map(|(p, n)| Mutation::Delete(p, n)),
        (0.0..1.0, 1usize..200).prop_map(|(p, n)| Mutation::Duplicate(p, n)),
        (0.0..1.0, 0..TOKENS.len(), 1usize..2000).prop_map(|(p, t, n)| Mutation::Repeat(p, t, n)),
    ]
}

fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    prop::collection::vec(mutation(), 1..8)
}

fn apply(seed: &[u8], ms: &[Mutation]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for m in ms {
        let at = |p: f64, len: usize| ((p * len as f64) as usize).min(len);
        match *m {
            Mutation::Byte(p, x) if !b.is_empty() => {
                let i = at(p, b.len() - 1);
                b[i] = x;
            }
            Mutation::Byte(..) => {}
            Mutation::Insert(p, t) => {
                let i = at(p, b.len());
                b.splice(i..i, TOKENS[t].bytes());
            }
            Mutation::Delete(p, n) => {
                let i = at(p, b.len());
                let j = (i + n).min(b.len());
                b.drain(i..j);
            }
            Mutation::Duplicate(p, n) => {
                let i = at(p, b.len());
                let j = (i + n).min(b.len());
                let part: Vec<u8> = b[i..j].to_vec();
                b.splice(j..j, part);
            }
            Mutation::Repeat(p, t, n) => {
                let i = at(p, b.len());
                b.splice(i..i, TOKENS[t].repeat(n).into_bytes());
            }
        }
    }
    b
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

struct Maps {
    rocket: String,
    am: String,
}

/// Maps of the shipped robots, solved once (in-process, as `geoflat solve` does).
fn maps() -> &'static Maps {
    static M: OnceLock<Maps> = OnceLock::new();
    M.get_or_init(|| {
        let solve = |name: &str| {
            let urdf = std::fs::read_to_string(format!("robots/{name}.urdf")).unwrap();
            let pr = Problem::parse(&std::fs::read_to_string(format!("robots/{name}.yaml")).unwrap()).unwrap();
            let b = geoflat::map::build_bundle(&urdf, &pr).unwrap();
            let section = geoflat::section::Solver::new(&b, &pr.solver).unwrap().solve(&mut |_| {}).unwrap();
            FlatOutputMap::new(&b, &pr, &urdf, section).to_json()
        };
        Maps { rocket: solve("planar_rocket"), am: solve("planar_aerial_manipulator") }
    })
}

fn am_sample(t: f64) -> Value {
    let a = 0.1 * t.sin();
    json!({"t": t, "pose": {"position": [0.5 * t, 0.0, 1.0], "orientation": [0.0, (0.5 * a).sin(), 0.0, (0.5 * a).cos()]},
        "velocity": [0.5, 0.0, 0.1 * t.cos()], "acceleration": [0.0, 0.0, -0.1 * t.sin()], "jerk": [0.0, 0.0, -0.1 * t.cos()], "snap": [0.0, 0.0, 0.1 * t.sin()]})
}

/// Every line of a lift session's output is JSON without null, a sample or a plan answer.
fn check_lift_output(out: &[u8]) {
    let out = std::str::from_utf8(out).expect("lift output is UTF-8");
    for l in out.lines() {
        let v: Value = serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}"));
        assert!(!has_null(&v), "null in {l}");
        match v.get("samples") {
            Some(s) => assert!(s.as_array().unwrap().iter().all(|x| x["ok"].is_boolean()), "{l}"),
            None => assert!(v["ok"].is_boolean(), "{l}"),
        }
    }
}

fn lift_bytes(map_json: &str, input: &[u8]) -> Vec<u8> {
    let m = FlatOutputMap::from_json(map_json).unwrap();
    let ev = m.evaluator().unwrap();
    let lifter = Lifter::new(&ev, LiftOptions::default()).unwrap();
    let mut session = LiftSession::new(&lifter, None);
    let mut out = Vec::new();
    session.serve(&mut &input[..], &mut out).unwrap();
    out
}

/// Bag bytes `whole` with the bytes at fractions `ms` overwritten (and cut at `cut` when
/// `truncate`), written to `work` as a `.ext` file, opened, read and replayed within the bound:
/// no panic, no hang, and every flat output finite.
fn replay_mutated(whole: &[u8], ms: &[(f64, u8)], truncate: bool, cut: f64, work: &std::path::Path, ext: &str, what: &str) {
    let mut b = whole.to_vec();
    for (p, x) in ms {
        let i = ((p * b.len() as f64) as usize).min(b.len() - 1);
        b[i] = *x;
    }
    if truncate {
        b.truncate((cut * b.len() as f64) as usize);
    }
    let f = work.join(format!("case-{}.{ext}", std::thread::current().name().unwrap_or("t").replace(':', "_")));
    std::fs::write(&f, &b).unwrap();
    let problem = Problem::parse(&std::fs::read_to_string("robots/planar_rocket.yaml").unwrap()).unwrap();
    bounded(what, || {
        let Ok(reader) = geoflat::bag::BagReader::open(&f) else { return };
        let _ = reader.read(&[]);
        if let Ok(r) = geoflat::replay::replay(&reader, None, &problem, &Default::default(), &mut |_| {}) {
            for (_, s) in &r.outputs {
                assert!(s.position.iter().chain(&s.orientation).all(|x| x.is_finite()), "{s:?}");
            }
        }
    });
}

proptest! {
    #![proptest_config(config())]

    /// Problem files: parse (with its depth limit and unknown-key checks) and validate.
    #[test]
    fn problem_file(seed in 0usize..3, ms in mutations()) {
        let name = ["planar_rocket", "planar_aerial_manipulator", "cartpole"][seed];
        let base = std::fs::read(format!("robots/{name}.yaml")).unwrap();
        let t = text(&apply(&base, &ms));
        bounded("problem parse", || {
            if let Ok(p) = Problem::parse(&t) {
                p.validate().unwrap();
                // The command line re-parses its serialized problem after overrides.
                Problem::parse(&serde_yaml::to_string(&p).unwrap()).unwrap();
            }
        });
    }

    /// Map files: load (validated), build the evaluator, evaluate and lift with it.
    #[test]
    fn map_file(rocket in any::<bool>(), ms in mutations()) {
        let m = maps();
        let base = if rocket { &m.rocket } else { &m.am };
        let t = text(&apply(base.as_bytes(), &ms));
        bounded("map load and use", || {
            let Ok(map) = FlatOutputMap::from_json(&t) else { return };
            let Ok(ev) = map.evaluator() else { return };
            let c = if rocket { r#"{"joints": {"base_x": 1, "base_z": 2, "base_pitch": 0.3}}"# } else {
                r#"{"base": {"position": [1, 0, 2], "orientation": [0, 0, 0, 1]}, "joints": {"arm_joint": 0.3}}"#
            };
            assert!(!has_null(&eval_line(&ev, c)));
            if let Ok(lifter) = Lifter::new(&ev, LiftOptions::default()) {
                let plan: Vec<Value> = (0..8).map(|k| am_sample(0.05 * k as f64)).collect();
                let mut out = Vec::new();
                LiftSession::new(&lifter, None).serve(&mut json!({"samples": plan}).to_string().as_bytes(), &mut out).unwrap();
                check_lift_output(&out);
            }
        });
    }

    /// Structured map mutations: one field anywhere set to a hostile value.
    #[test]
    fn map_field(rocket in any::<bool>(), pick in any::<prop::sample::Index>(), value in 0usize..10) {
        let m = maps();
        let mut v: Value = serde_json::from_str(if rocket { &m.rocket } else { &m.am }).unwrap();
        let mut paths = Vec::new();
        fn walk(v: &Value, at: String, out: &mut Vec<String>) {
            match v {
                Value::Object(o) => o.iter().for_each(|(k, x)| walk(x, format!("{at}/{k}"), out)),
                Value::Array(a) => a.iter().enumerate().take(8).for_each(|(i, x)| walk(x, format!("{at}/{i}"), out)),
                _ => {}
            }
            out.push(at);
        }
        walk(&v, String::new(), &mut paths);
        let hostile = [json!(0), json!(-1), json!(1e308), json!(-1e308), json!(""), json!([]), json!({}), Value::Null, json!(u64::MAX), json!(vec![1.0; 1000])];
        let path = pick.get(&paths).clone();
        if path.is_empty() { v = hostile[value].clone(); } else if let Some(x) = v.pointer_mut(&path) { *x = hostile[value].clone(); }
        let t = v.to_string();
        bounded("map field", || {
            let Ok(map) = FlatOutputMap::from_json(&t) else { return };
            let Ok(ev) = map.evaluator() else { return };
            if let Ok(lifter) = Lifter::new(&ev, LiftOptions::default()) {
                let line = format!("{}\n{}\n", am_sample(0.0), am_sample(0.1));
                let mut out = Vec::new();
                LiftSession::new(&lifter, None).serve(&mut line.as_bytes(), &mut out).unwrap();
                check_lift_output(&out);
            }
            let c = r#"{"joints": {"base_x": 1, "base_z": 2, "base_pitch": 0.3}}"#;
            assert!(!has_null(&eval_line(&ev, c)));
        });
    }

    /// eval lines.
    #[test]
    fn eval_lines(rocket in any::<bool>(), ms in mutations()) {
        let m = maps();
        let map = FlatOutputMap::from_json(if rocket { &m.rocket } else { &m.am }).unwrap();
        let ev = map.evaluator().unwrap();
        let base = if rocket {
            r#"{"joints": {"base_x": 1, "base_z": 2, "base_pitch": 0.3}, "joint_velocities": {"base_x": 0.1, "base_z": 0, "base_pitch": 2}, "joint_accelerations": {"base_pitch": 1}}"#
        } else {
            r#"{"base": {"position": [1, 0, 2], "orientation": [0, 0.2, 0, 0.9797958971]}, "joints": {"arm_joint": 0.3}, "joint_velocities": {"free_flyer_x": 1, "arm_joint": 2}}"#
        };
        let b = apply(base.as_bytes(), &ms);
        let mut out = Vec::new();
        bounded("eval lines", || geoflat::io::lines::serve_lines(&mut &b[..], &mut out, |l| eval_line(&ev, l)).unwrap());
        for l in std::str::from_utf8(&out).unwrap().lines() {
            let v: Value = serde_json::from_str(l).unwrap();
            prop_assert!(!has_null(&v), "{}", l);
            prop_assert!(v.get("position").is_some() != v.get("error").is_some(), "{}", l);
        }
    }

    /// mass-matrix lines.
    #[test]
    fn mass_matrix_lines(ms in mutations()) {
        static MODEL: OnceLock<geoflat::model::Model> = OnceLock::new();
        let model = MODEL.get_or_init(|| {
            let u = std::fs::read_to_string("robots/planar_aerial_manipulator.urdf").unwrap();
            geoflat::io::urdf::parse(&u, Some(geoflat::io::urdf::FreeFlyer::Planar)).unwrap()
        });
        let base = br#"{"q": [0.1, 0.2, 0.3, 0.4], "qd": [1, 2, 3, 4], "qdd": [0, 0, 1, 0]}"#;
        let b = apply(base, &ms);
        let mut out = Vec::new();
        bounded("mass-matrix lines", || geoflat::io::lines::serve_lines(&mut &b[..], &mut out, |l| mass_matrix_line(model, l)).unwrap());
        for l in std::str::from_utf8(&out).unwrap().lines() {
            let v: Value = serde_json::from_str(l).unwrap();
            prop_assert!(!has_null(&v), "{}", l);
            prop_assert!(v.get("M").is_some() != v.get("error").is_some(), "{}", l);
        }
    }

    /// lift lines: single samples, then a whole plan (with and without derivatives), mutated.
    #[test]
    fn lift_lines(timed_only in any::<bool>(), ms in mutations()) {
        let mut base = String::new();
        for k in 0..4 {
            base += &format!("{}\n", am_sample(0.02 * k as f64));
        }
        let plan: Vec<Value> = (0..10)
            .map(|k| {
                let mut s = am_sample(0.1 + 0.02 * k as f64);
                if timed_only {
                    for d in ["velocity", "acceleration", "jerk", "snap"] {
                        s.as_object_mut().unwrap().remove(d);
                    }
                }
                s
            })
            .collect();
        base += &format!("{}\n", json!({"samples": plan}));
        let b = apply(base.as_bytes(), &ms);
        let out = bounded("lift lines", || lift_bytes(&maps().am, &b));
        check_lift_output(&out);
    }

    /// Bags in sqlite3 storage written by an independent writer (rosbags, through GEOFLAT_PYTHON as
    /// in tests/bag.rs), mutated, then opened, read and replayed.
    #[test]
    fn bag_sqlite_bytes(ms in prop::collection::vec((0.0..1.0f64, any::<u8>()), 1..6), cut in 0.5..1.0f64, truncate in any::<bool>()) {
        static BAG: OnceLock<Option<(Vec<u8>, std::path::PathBuf)>> = OnceLock::new();
        let seed = BAG.get_or_init(|| {
            let py = match std::env::var("GEOFLAT_PYTHON") {
                Ok(p) if !p.is_empty() => p,
                _ if std::env::var("GEOFLAT_SKIP_BAGS").as_deref() == Ok("1") => return None,
                _ => panic!("GEOFLAT_PYTHON (a Python with `rosbags`) is not set: run `bash .ci/setup`, or set GEOFLAT_SKIP_BAGS=1"),
            };
            let work = std::env::temp_dir().join(format!("geoflat-fuzz-sqlite-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&work);
            std::fs::create_dir_all(&work).unwrap();
            let t0 = 1_700_000_000_000_000_000u64;
            let mut messages = vec![json!({"topic": "/robot_description", "time": t0, "msg": {"data": std::fs::read_to_string("robots/planar_rocket.urdf").unwrap()}})];
            for k in 0..50u64 {
                let t = t0 + 10_000_000 * (k + 1);
                messages.push(json!({"topic": "/joint_states", "time": t, "msg": {
                    "header": {"stamp": {"sec": t / 1_000_000_000, "nanosec": t % 1_000_000_000}, "frame_id": ""},
                    "name": ["base_x", "base_z", "base_pitch"], "position": [0.01 * k as f64, 1.0, 0.1 * (k as f64).sin()]}}));
            }
            let spec = json!({"topics": [{"name": "/robot_description", "type": "std_msgs/msg/String", "latched": true},
                {"name": "/joint_states", "type": "sensor_msgs/msg/JointState", "latched": false}], "messages": messages});
            std::fs::write(work.join("spec.json"), spec.to_string()).unwrap();
            let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bags/write_bag.py");
            let dir = work.join("seed");
            let out = std::process::Command::new(&py)
                .args([script.to_str().unwrap(), work.join("spec.json").to_str().unwrap(), dir.to_str().unwrap(), "--storage", "sqlite3"])
                .output()
                .unwrap();
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            let db = std::fs::read_dir(&dir).unwrap().filter_map(|e| e.ok()).map(|e| e.path()).find(|p| p.extension().is_some_and(|x| x == "db3")).unwrap();
            Some((std::fs::read(db).unwrap(), work))
        });
        let Some((whole, work)) = seed else { return Ok(()) };
        replay_mutated(whole, &ms, truncate, cut, work, "db3", "sqlite bag");
    }

    /// Bags: a replayable MCAP bag (robot_description + joint states of the rocket) mutated, then
    /// opened, read and replayed.
    #[test]
    fn bag_bytes(ms in prop::collection::vec((0.0..1.0f64, any::<u8>()), 1..6), cut in 0.5..1.0f64, truncate in any::<bool>()) {
        static BAG: OnceLock<(Vec<u8>, std::path::PathBuf)> = OnceLock::new();
        let (whole, work) = BAG.get_or_init(|| {
            use geoflat::bag::BagWriter;
            use geoflat::ros::msgs::{Header, JointState, StringMsg, Time};
            let work = std::env::temp_dir().join(format!("geoflat-fuzz-bag-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&work);
            let dir = work.join("seed");
            let mut w = BagWriter::create(&dir).unwrap();
            let cd = w.add_topic_with_qos("/robot_description", "std_msgs/msg/String", "string data\n", geoflat::bag::Qos::latched()).unwrap();
            let cj = w.add_topic("/joint_states", "sensor_msgs/msg/JointState", "").unwrap();
            let t0 = 1_700_000_000_000_000_000u64;
            w.write_msg(cd, t0, &StringMsg { data: std::fs::read_to_string("robots/planar_rocket.urdf").unwrap() }).unwrap();
            for k in 0..50u64 {
                let t = t0 + 10_000_000 * (k + 1);
                let js = JointState {
                    header: Header { stamp: Time { sec: (t / 1_000_000_000) as i32, nanosec: (t % 1_000_000_000) as u32 }, frame_id: String::new() },
                    name: vec!["base_x".into(), "base_z".into(), "base_pitch".into()],
                    position: vec![0.01 * k as f64, 1.0, 0.1 * (k as f64).sin()],
                    ..Default::default()
                };
                w.write_msg(cj, t, &js).unwrap();
            }
            w.finish().unwrap();
            (std::fs::read(dir.join("seed_0.mcap")).unwrap(), work)
        });
        replay_mutated(whole, &ms, truncate, cut, work, "mcap", "bag");
    }
}

proptest! {
    #![proptest_config(config())]

    /// Problem files with one field anywhere set to a hostile value, through the whole solve
    /// (bundle, section, verdict) as `geoflat solve` runs them.
    #[test]
    fn problem_field_solve(seed in 0usize..3, pick in any::<prop::sample::Index>(), value in 0usize..14) {
        let name = ["planar_rocket", "planar_aerial_manipulator", "cartpole"][seed];
        let urdf = std::fs::read_to_string(format!("robots/{name}.urdf")).unwrap();
        let mut v: Value = serde_yaml::from_str(&std::fs::read_to_string(format!("robots/{name}.yaml")).unwrap()).unwrap();
        let mut paths = Vec::new();
        fn walk(v: &Value, at: String, out: &mut Vec<String>) {
            match v {
                Value::Object(o) => o.iter().for_each(|(k, x)| walk(x, format!("{at}/{k}"), out)),
                Value::Array(a) => a.iter().enumerate().for_each(|(i, x)| walk(x, format!("{at}/{i}"), out)),
                _ => {}
            }
            out.push(at);
        }
        walk(&v, String::new(), &mut paths);
        // Not 512: `solver.elements` up to 512 is accepted and a dense solve there takes hours
        // (m = 128: about 2 min on this machine), a known limit of the dense QP, not a hang.
        let hostile = [json!(0), json!(-1), json!(1e308), json!(1e-300), json!(""), json!([]), json!({}), Value::Null, json!(100_000), json!(16),
            json!([0, 0, 0]), json!([1e-300, 0, 1e-300]), json!("base_link"), json!(vec![[0.0, 0.0, 1.0]; 64])];
        let path = pick.get(&paths).clone();
        if let Some(x) = v.pointer_mut(&path) { *x = hostile[value].clone(); }
        let t = serde_yaml::to_string(&v).unwrap();
        bounded("problem field solve", || {
            let Ok(p) = Problem::parse(&t) else { return };
            let Ok(b) = geoflat::map::build_bundle(&urdf, &p) else { return };
            let Ok(solver) = geoflat::section::Solver::new(&b, &p.solver) else { return };
            let _ = solver.solve(&mut |_| {});
        });
    }
}
