//! The line protocols (`eval`, `lift`, `mass-matrix`) as a co-process, and issue 13's hostile-input
//! reproducers of the CLI: each gets a clear error or a right answer, within seconds and bounded
//! memory, never a panic, a hang or a `null` number.
use serde_json::{Value, json};
use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::Duration;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_geoflat")
}

fn dir() -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("geoflat-cli-lines-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Solves a shipped robot once per test process; returns the map path.
fn map(name: &str) -> String {
    let out = dir().join(format!("{name}.json"));
    let lock = dir().join(format!("{name}.lock"));
    // Tests run in parallel threads: the first to create the lock file solves, the others wait.
    if std::fs::OpenOptions::new().write(true).create_new(true).open(&lock).is_ok() {
        let tmp = dir().join(format!("{name}.tmp.json"));
        let st = Command::new(bin())
            .args(["solve", &format!("robots/{name}.urdf"), &format!("robots/{name}.yaml"), "-q", "--out", tmp.to_str().unwrap()])
            .status()
            .unwrap();
        assert!(st.success());
        std::fs::rename(&tmp, &out).unwrap();
    }
    for _ in 0..600 {
        if out.exists() {
            return out.to_str().unwrap().to_string();
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("map {name} was not written");
}

/// A running command with its stdin open and its stdout lines arriving on a channel.
struct CoProcess {
    child: Child,
    stdin: Option<ChildStdin>,
    lines: Receiver<String>,
}

impl CoProcess {
    fn start(args: &[&str]) -> CoProcess {
        let mut child = Command::new(bin()).args(args).stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            for l in BufReader::new(stdout).lines() {
                let Ok(l) = l else { break };
                if tx.send(l).is_err() {
                    break;
                }
            }
        });
        CoProcess { stdin: child.stdin.take(), child, lines: rx }
    }

    fn send(&mut self, bytes: &[u8]) {
        let s = self.stdin.as_mut().unwrap();
        s.write_all(bytes).unwrap();
        s.flush().unwrap();
    }

    /// The next answer line, which must come within `within` while stdin stays open.
    fn answer(&self, within: Duration) -> Value {
        let l = self.lines.recv_timeout(within).unwrap_or_else(|e| panic!("no answer within {within:?} while stdin is open: {e}"));
        let v: Value = serde_json::from_str(&l).unwrap_or_else(|e| panic!("answer is not JSON ({e}): {l}"));
        assert!(!l.contains("null"), "an answer holds null: {l}");
        v
    }

    fn ask(&mut self, line: &[u8]) -> Value {
        self.send(line);
        self.answer(Duration::from_secs(1))
    }

    fn no_answer(&self) {
        assert!(self.lines.recv_timeout(Duration::from_millis(200)).is_err(), "a blank line was answered");
    }

    /// Closes stdin; the exit code and stderr.
    fn finish(mut self) -> (i32, String) {
        drop(self.stdin.take());
        let out = self.child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(!err.contains("panicked"), "{err}");
        (out.status.code().unwrap_or(-1), err)
    }
}

const ROCKET_Q: &[u8] = b"{\"joints\": {\"base_x\": 1, \"base_z\": 2, \"base_pitch\": 0}}\n";

#[test]
fn eval_answers_each_line_while_stdin_stays_open() {
    let m = map("planar_rocket");
    let mut p = CoProcess::start(&["eval", &m]);
    // The first answer also waits for start-up (map, URDF); each later one within a second.
    p.send(ROCKET_Q);
    let a = p.answer(Duration::from_secs(10));
    let x = a["position"].as_array().unwrap();
    assert!((x[0].as_f64().unwrap() - 1.0).abs() < 1e-6 && (x[2].as_f64().unwrap() - 2.1).abs() < 1e-6, "{a}");
    for k in 0..20 {
        let line = format!("{{\"joints\": {{\"base_x\": {k}, \"base_z\": 0, \"base_pitch\": 0}}}}\n");
        let a = p.ask(line.as_bytes());
        assert!((a["position"][0].as_f64().unwrap() - k as f64).abs() < 1e-6, "{a}");
    }
    // Invalid UTF-8 is a bad line, not the end of the stream.
    let a = p.ask(b"{\"joints\": {\"base_\xff\xfe\": 1}}\n");
    assert!(a["error"].as_str().unwrap().contains("not valid UTF-8"), "{a}");
    // Blank lines are skipped.
    p.send(b"\n   \n\r\n");
    p.no_answer();
    // Velocities of 1e308: an error object, never [null, null, null].
    let a = p.ask(b"{\"joints\": {\"base_x\": 1, \"base_z\": 2, \"base_pitch\": 0}, \"joint_velocities\": {\"base_x\": 1e308, \"base_z\": 1e308, \"base_pitch\": 1e308}}\n");
    assert!(a["error"].as_str().unwrap().contains("not finite"), "{a}");
    let a = p.ask(b"not json\n");
    assert!(a["error"].as_str().unwrap().contains("bad configuration"), "{a}");
    // A line over the limit is consumed and answered, and the stream goes on.
    let mut long = vec![b' '; geoflat::io::lines::MAX_LINE + 10];
    long.push(b'\n');
    let a = p.ask(&long);
    assert!(a["error"].as_str().unwrap().contains("more than the limit"), "{a}");
    let a = p.ask(ROCKET_Q);
    assert!(a["position"].is_array(), "{a}");
    let (code, err) = p.finish();
    assert_eq!(code, 0, "{err}");
}

#[test]
fn mass_matrix_answers_each_line_and_goes_on_after_blank_and_bad_lines() {
    let mut p = CoProcess::start(&["mass-matrix", "robots/planar_aerial_manipulator.urdf", "--planar-free-flyer"]);
    let head = p.answer(Duration::from_secs(10));
    let n = head["coordinates"].as_array().unwrap().len();
    assert_eq!(n, 4, "{head}");
    let q = json!({"q": [0.1, 0.2, 0.3, 0.4]}).to_string() + "\n";
    let a = p.ask(q.as_bytes());
    let m = a["M"].as_array().unwrap();
    assert_eq!(m.len(), 4);
    // Symmetric and positive on the diagonal.
    let at = |i: usize, j: usize| m[i][j].as_f64().unwrap();
    for i in 0..4 {
        assert!(at(i, i) > 0.0);
        assert!((0..4).all(|j| (at(i, j) - at(j, i)).abs() < 1e-12));
    }
    p.send(b"\n\n");
    p.no_answer();
    let a = p.ask(b"{\"q\": [1, 2]}\n");
    assert!(a["error"].as_str().unwrap().contains("4 finite entries"), "{a}");
    let a = p.ask(b"\xc3\x28\n");
    assert!(a["error"].as_str().unwrap().contains("UTF-8"), "{a}");
    let a = p.ask(b"{\"q\": [1e300, 0, 0, 0]}\n");
    assert!(a["error"].is_string(), "{a}");
    let a = p.ask(b"{\"q\": [0.1, 0.2, 0.3, 0.4], \"qd\": [0, 0, 0, 0]}\n");
    assert!(a["error"].as_str().unwrap().contains("both"), "{a}");
    let a = p.ask(b"{\"q\": [0.1, 0.2, 0.3, 0.4], \"qd\": [0, 0, 0, 0], \"qdd\": [0, 0, 0, 0]}\n");
    assert_eq!(a["tau"].as_array().unwrap().len(), 4, "{a}");
    // The same configuration after the blank and bad lines: the same matrix.
    let b = p.ask(q.as_bytes());
    assert_eq!(b["M"], a["M"]);
    let (code, err) = p.finish();
    assert_eq!(code, 0, "{err}");
}

#[test]
fn mass_matrix_of_a_spatial_free_flyer_has_a_quaternion_in_q_and_six_velocities() {
    let mut p = CoProcess::start(&["mass-matrix", "robots/spatial_aerial_manipulator.urdf", "--spatial-free-flyer"]);
    let head = p.answer(Duration::from_secs(10));
    let (coords, vels) = (head["coordinates"].as_array().unwrap(), head["velocities"].as_array().unwrap());
    assert_eq!((coords.len(), vels.len()), (9, 8), "{head}");
    assert_eq!(vels[0], "free_flyer_vx");
    assert_eq!(vels[6..], [json!("pan_joint"), json!("tilt_joint")]);
    // Identity orientation (q = [x, y, z, qx, qy, qz, qw, pan, tilt]), a quaternion of norm 2
    // (normalized): the linear block is the total mass 1.2 + 0.06 + 0.25 kg times the identity.
    let a = p.ask(b"{\"q\": [0.5, -1, 2, 0, 0, 0, 2, 0.3, 0.7], \"qd\": [0, 0, 0, 0, 0, 0, 0, 0], \"qdd\": [0, 0, 0, 0, 0, 0, 0, 0]}\n");
    let m = a["M"].as_array().unwrap();
    assert_eq!(m.len(), 8, "{a}");
    for (i, row) in m.iter().take(3).enumerate() {
        for (j, x) in row.as_array().unwrap().iter().take(3).enumerate() {
            let want = if i == j { 1.51 } else { 0.0 };
            assert!((x.as_f64().unwrap() - want).abs() < 1e-12, "M[{i}][{j}] = {x}");
        }
    }
    // At rest, τ holds gravity: the body-frame force is the weight, 1.51 kg · 9.81 m/s² along +z.
    let tau = a["tau"].as_array().unwrap();
    assert!((tau[2].as_f64().unwrap() - 1.51 * 9.81).abs() < 1e-9, "{a}");
    let a = p.ask(b"{\"q\": [0, 0, 0, 0, 0, 0, 0, 0, 0]}\n");
    assert!(a["error"].as_str().unwrap().contains("quaternion"), "{a}");
    let a = p.ask(b"{\"q\": [0, 0, 0, 0, 0, 0, 1, 0, 0], \"qd\": [0, 0, 0, 0, 0, 0, 0, 0, 0], \"qdd\": [0, 0, 0, 0, 0, 0, 0, 0, 0]}\n");
    assert!(a["error"].as_str().unwrap().contains("8 finite entries"), "{a}");
    let (code, err) = p.finish();
    assert_eq!(code, 0, "{err}");
}

/// A hovering aerial-manipulator plan with every derivative: x accelerating, a small pitch wave.
fn am_sample(t: f64) -> Value {
    let a = 0.1 * t.sin();
    json!({"t": t, "pose": {"position": [0.5 * t + 0.3 * t * t, 0.0, 1.0], "orientation": [0.0, (0.5 * a).sin(), 0.0, (0.5 * a).cos()]},
        "velocity": [0.5 + 0.6 * t, 0.0, 0.1 * t.cos()], "acceleration": [0.6, 0.0, -0.1 * t.sin()],
        "jerk": [0.0, 0.0, -0.1 * t.cos()], "snap": [0.0, 0.0, 0.1 * t.sin()]})
}

fn arm(v: &Value) -> f64 {
    v["joints"]["arm_joint"].as_f64().unwrap_or_else(|| panic!("no arm_joint: {v}"))
}

#[test]
fn lift_answers_each_sample_line_and_each_plan_line() {
    let m = map("planar_aerial_manipulator");
    let mut p = CoProcess::start(&["lift", &m, "-q"]);
    p.send(format!("{}\n", am_sample(0.0)).as_bytes());
    let first = p.answer(Duration::from_secs(10));
    assert_eq!(first["ok"], json!(true), "{first}");
    let mut prev = arm(&first);
    for k in 1..30 {
        let a = p.ask(format!("{}\n", am_sample(0.02 * k as f64)).as_bytes());
        assert_eq!(a["ok"], json!(true), "{a}");
        assert!((arm(&a) - prev).abs() < 0.05, "{a}");
        prev = arm(&a);
    }
    // A sample line must carry its derivatives (no spline through later lines).
    let a = p.ask(b"{\"t\": 5, \"pose\": {\"position\": [0, 0, 1], \"orientation\": [0, 0, 0, 1]}}\n");
    assert!(a["error"].as_str().unwrap().contains("velocity"), "{a}");
    assert_eq!(a["t"], json!(5.0));
    let a = p.ask(b"{\"t\": 5, \"pose\": \xff}\n");
    assert!(a["error"].as_str().unwrap().contains("UTF-8"), "{a}");
    p.send(b"\n\n");
    p.no_answer();
    // A whole plan on one line, timed poses only (spline derivatives).
    let plan: Vec<Value> =
        (0..20).map(|k| json!({"t": 0.05 * k as f64, "pose": {"position": [0.1 * k as f64, 0.0, 1.0], "orientation": [0, 0, 0, 1]}})).collect();
    let a = p.ask(format!("{}\n", json!({"samples": plan})).as_bytes());
    let s = a["samples"].as_array().unwrap();
    assert_eq!(s.len(), 20);
    assert!(s.iter().all(|x| x["ok"] == json!(true)), "{a}");
    // The same plan pretty-printed over many lines: one answer.
    let pretty = serde_json::to_string_pretty(&json!({"samples": plan})).unwrap();
    assert!(pretty.lines().count() > 20);
    let b = p.ask(format!("{pretty}\n").as_bytes());
    assert_eq!(a, b);
    let a = p.ask(b"{\"points\": []}\n");
    assert!(a["error"].as_str().unwrap().contains("samples") || a["error"].as_str().unwrap().contains("velocity"), "{a}");
    let (code, err) = p.finish();
    assert_eq!(code, 0, "{err}");
}

fn lift_all(map: &str, stdin: &str) -> (i32, Vec<Value>, String) {
    let mut child = Command::new(bin()).args(["lift", map, "-q"]).stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let _ = child.stdin.take().unwrap().write_all(stdin.as_bytes());
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(!text.contains("null"), "{text}");
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!err.contains("panicked"), "{err}");
    (out.status.code().unwrap_or(-1), text.lines().map(|l| serde_json::from_str(l).unwrap()).collect(), err)
}

#[test]
fn lift_outliers_are_flagged_and_the_lift_stays_on_its_branch() {
    let m = map("planar_aerial_manipulator");
    let clean: Vec<Value> = (0..60).map(|k| am_sample(0.02 * k as f64)).collect();
    let (_, out, _) = lift_all(&m, &json!({"samples": clean}).to_string());
    let reference: Vec<f64> = out[0]["samples"].as_array().unwrap().iter().map(arm).collect();
    // The issue's outlier: orientation [0, 2, 0, 2] (not a unit quaternion), with derivatives and
    // as timed poses only (spline derivatives).
    for timed_only in [false, true] {
        let mut plan = clean.clone();
        if timed_only {
            for s in plan.iter_mut() {
                for d in ["velocity", "acceleration", "jerk", "snap"] {
                    s.as_object_mut().unwrap().remove(d);
                }
            }
        }
        plan[20]["pose"]["orientation"] = json!([0, 2, 0, 2]);
        let (code, out, err) = lift_all(&m, &json!({"samples": plan}).to_string());
        assert_eq!(code, 0, "{err}");
        let s = out[0]["samples"].as_array().unwrap();
        assert_eq!(s[20]["ok"], json!(false));
        assert!(s[20]["error"].as_str().unwrap().contains("unit quaternion"), "{}", s[20]);
        assert_eq!(s[20]["t"], json!(0.4));
        for (k, x) in s.iter().enumerate().filter(|(k, _)| *k != 20) {
            assert_eq!(x["ok"], json!(true), "{x}");
            let tol = if timed_only { 0.02 } else { 1e-9 };
            assert!((arm(x) - reference[k]).abs() < tol, "sample {k}: arm {} vs {} without the outlier", arm(x), reference[k]);
        }
    }
    // A unit-quaternion outlier (a quarter turn for one sample) with consistent-looking derivatives:
    // it lands on another root of the shape equation, is flagged, and the next samples continue
    // from the last trusted one.
    let mut plan = clean.clone();
    plan[20]["pose"]["orientation"] = json!([0, 0.5f64.sqrt(), 0, 0.5f64.sqrt()]);
    let (_, out, _) = lift_all(&m, &json!({"samples": plan}).to_string());
    let s = out[0]["samples"].as_array().unwrap();
    assert_eq!(s[20]["ok"], json!(false), "{}", s[20]);
    assert!(s[20]["message"].as_str().unwrap().contains("inconsistent with its neighbours"), "{}", s[20]);
    for (k, x) in s.iter().enumerate().filter(|(k, _)| *k != 20) {
        assert_eq!(x["ok"], json!(true), "{x}");
        assert!((arm(x) - reference[k]).abs() < 1e-9, "sample {k}: arm {} vs {}", arm(x), reference[k]);
    }
}

#[test]
fn lift_takes_a_new_branch_after_three_disagreeing_samples() {
    let m = map("planar_aerial_manipulator");
    // From sample 20 on, the plan's heading is a quarter turn further for good: samples 20 and 21
    // disagree with the last trusted one (19) and are flagged, 22 is taken as the new branch
    // (flagged, saying so), and the lift continues from it.
    let plan: Vec<Value> = (0..40)
        .map(|k| {
            let mut s = am_sample(0.02 * k as f64);
            if k >= 20 {
                let q = s["pose"]["orientation"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect::<Vec<_>>();
                let a = 2.0 * q[1].atan2(q[3]) + std::f64::consts::FRAC_PI_2;
                s["pose"]["orientation"] = json!([0.0, (0.5 * a).sin(), 0.0, (0.5 * a).cos()]);
            }
            s
        })
        .collect();
    let (code, out, err) = lift_all(&m, &json!({"samples": plan}).to_string());
    assert_eq!(code, 0, "{err}");
    let s = out[0]["samples"].as_array().unwrap();
    for (k, x) in s.iter().enumerate() {
        let msg = x["message"].as_str().unwrap_or("");
        match k {
            20 | 21 => assert!(x["ok"] == json!(false) && msg.contains("inconsistent with its neighbours"), "{k}: {x}"),
            22 => assert!(x["ok"] == json!(false) && msg.contains("moved to another branch"), "{k}: {x}"),
            _ => assert_eq!(x["ok"], json!(true), "{k}: {x}"),
        }
    }
    // The new branch is followed smoothly.
    for k in 23..40 {
        assert!((arm(&s[k]) - arm(&s[k - 1])).abs() < 0.05, "{k}: {} after {}", arm(&s[k]), arm(&s[k - 1]));
    }
    assert!((arm(&s[30]) - arm(&s[10])).abs() > 0.5);
}

#[test]
fn lift_at_extreme_times_answers_at_once() {
    let m = map("planar_aerial_manipulator");
    // A sample at t = 1e308 after good ones.
    let mut plan: Vec<Value> = (0..6).map(|k| am_sample(0.1 * k as f64)).collect();
    plan[5]["t"] = json!(1e308);
    let (code, out, err) = lift_all(&m, &json!({"samples": plan}).to_string());
    assert_eq!(code, 0, "{err}");
    let s = out[0]["samples"].as_array().unwrap();
    assert!(s[..5].iter().all(|x| x["ok"] == json!(true)));
    assert!(s[5]["error"].as_str().unwrap().contains("out of range"), "{}", s[5]);
    // Timed poses at t = k·1e300.
    let plan: Vec<Value> = (0..8).map(|k| json!({"t": k as f64 * 1e300, "pose": {"position": [0, 0, 1], "orientation": [0, 0, 0, 1]}})).collect();
    let (code, out, _) = lift_all(&m, &json!({"samples": plan}).to_string());
    assert_eq!(code, 0);
    let s = out[0]["samples"].as_array().unwrap();
    assert_eq!(s.len(), 8);
    assert!(s.iter().all(|x| x["ok"] == json!(false) && x["error"].is_string()), "{s:?}");
    // The largest times in range, with a huge gap: an answer (ok or flagged), not a hang.
    let plan: Vec<Value> = (0..8).map(|k| am_sample(if k < 7 { 0.1 * k as f64 } else { 1e9 })).collect();
    let (code, out, _) = lift_all(&m, &json!({"samples": plan}).to_string());
    assert_eq!(code, 0);
    assert_eq!(out[0]["samples"].as_array().unwrap().len(), 8);
    // Library users can pass any time: the lift still answers.
    let text = std::fs::read_to_string(&m).unwrap();
    let map = geoflat::map::FlatOutputMap::from_json(&text).unwrap();
    let ev = map.evaluator().unwrap();
    let lifter = geoflat::lift::Lifter::new(&ev, Default::default()).unwrap();
    let d = [[0.0, 1.0, 0.0], [0.1, 0.0, 0.0], [0.0; 3], [0.0; 3], [0.0; 3]];
    let samples: Vec<_> = [0.0, 0.1, 1e308, f64::MAX, f64::INFINITY].iter().map(|&t| geoflat::lift::FlatSample::from_derivatives(t, &d)).collect();
    let lifted = lifter.lift(&samples, None);
    assert_eq!(lifted.len(), 5);
    assert!(lifted[0].ok() && lifted[1].ok(), "{lifted:?}");
    assert!(!lifted[4].ok());
}

fn write(name: &str, text: &str) -> String {
    let p = dir().join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

fn expect_error(args: &[&str], stdin: &[u8], needle: &str) {
    let mut child = Command::new(bin()).args(args).stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let _ = child.stdin.take().unwrap().write_all(stdin);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "expected '{needle}' in: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn map_without_actuators_is_refused_on_load() {
    let m = map("planar_rocket");
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(&m).unwrap()).unwrap();
    v["problem"]["actuators"] = json!([]);
    let bad = write("no-actuators.json", &v.to_string());
    expect_error(&["eval", &bad], ROCKET_Q, "no actuators");
    expect_error(&["lift", &bad], b"{\"samples\": []}", "no actuators");
    expect_error(&["plot", &bad, "--out", "/dev/null"], b"", "no actuators");
    expect_error(&["lift", &m, "--seed", r#"{"base_pitch": 1e308}"#], b"", "out of range");
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(&m).unwrap()).unwrap();
    v["section"]["mesh"]["elements"] = json!(0);
    let bad = write("no-elements.json", &v.to_string());
    expect_error(&["eval", &bad], ROCKET_Q, "section.mesh.elements = 0");
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(&m).unwrap()).unwrap();
    v["section"]["coefficients"][0] = json!(1e300);
    let bad = write("huge-coefficient.json", &v.to_string());
    expect_error(&["eval", &bad], ROCKET_Q, "section.coefficients");
}

#[test]
fn hostile_problem_files_get_clear_errors() {
    let urdf = "robots/planar_aerial_manipulator.urdf";
    let base = std::fs::read_to_string("robots/planar_aerial_manipulator.yaml").unwrap();
    // YAML nested 100,000 deep, as flow and as block sequences.
    let deep = write("deep.yaml", &format!("{base}\nextra: {}{}\n", "[".repeat(100_000), "]".repeat(100_000)));
    expect_error(&["solve", urdf, &deep, "-q"], b"", "nests at most");
    let deep = write("deep-block.yaml", &format!("gravity:\n{}1\n", "- ".repeat(100_000)));
    expect_error(&["solve", urdf, &deep, "-q"], b"", "nests at most");
    // 1000 thrust directions.
    let dirs = vec!["[0, 0, 1]"; 1000].join(", ");
    let p = write("dirs.yaml", &base.replace("directions: [[0, 0, 1]]", &format!("directions: [{dirs}]")));
    expect_error(&["solve", urdf, &p, "-q"], b"", "at most 64");
    // Unknown keys anywhere, named.
    let p = write("cost.yaml", &base.replace("cost: momentum", "cost: {frame: base_link, colour: red}"));
    expect_error(&["solve", urdf, &p, "-q"], b"", "unknown field `colour`");
    let p = write("gauge.yaml", &format!("{base}  gauge: {{shape: 0, angle: 0, spin: 1}}\n"));
    expect_error(&["solve", urdf, &p, "-q"], b"", "unknown field `spin`");
    let p = write("top.yaml", &format!("{base}mass: 3\n"));
    expect_error(&["solve", urdf, &p, "-q"], b"", "unknown field `mass`");
    let p = write("sym.yaml", &base.replace("symmetry: rigid", "symmetry: {joints: [arm_joint]}"));
    expect_error(&["solve", urdf, &p, "-q"], b"", "expected a list of base joint names, `translation` or `rigid`");
    // Out-of-range numbers.
    let p = write("gravity.yaml", &base.replace("gravity: [0, 0, -9.81]", "gravity: [0, 0, -1e300]"));
    expect_error(&["solve", urdf, &p, "-q"], b"", "gravity");
    // The shipped problem (and the cost as a frame) still parse.
    let p = write("frame.yaml", &base.replace("cost: momentum", "cost: {frame: base_link}"));
    let st = Command::new(bin()).args(["solve", urdf, &p, "-q"]).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
}

#[test]
fn yaml_depth_estimate() {
    use geoflat::problem::yaml_depth;
    for name in ["planar_rocket", "planar_aerial_manipulator", "cartpole"] {
        let d = yaml_depth(&std::fs::read_to_string(format!("robots/{name}.yaml")).unwrap());
        assert!((2..=8).contains(&d), "{name}: {d}");
    }
    assert_eq!(yaml_depth("a: [1, [2, [3]]]\n"), 4);
    // One level per indentation and per `- ` marker: an over-estimate by at most one.
    assert_eq!(yaml_depth("a:\n  b:\n    - - 1\n"), 5);
    // Brackets inside plain scalars, quotes and comments do not nest.
    assert_eq!(yaml_depth(&format!("a: {}\n", "x[1]".repeat(100))), 1);
    assert_eq!(yaml_depth(&format!("a: '{}'\nb: \"{}\" # {}\n", "[".repeat(100), "{".repeat(100), "[".repeat(100))), 1);
    assert_eq!(yaml_depth(&format!("a: {}{}\n", "[".repeat(1000), "]".repeat(1000))), 1001);
    // JSON is YAML too; its indentation inside brackets does not count.
    let json = serde_json::to_string_pretty(&json!({"gravity": [0, 0, -9.81], "base": {"joints": ["a"]}})).unwrap();
    assert_eq!(yaml_depth(&json), 4);
}

/// Peak resident memory of a child (wait4), in bytes.
fn wait_peak_rss(child: &mut Child) -> (i32, u64) {
    let mut status = 0;
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = child.id() as libc::pid_t;
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut ru) };
    assert_eq!(r, pid);
    (libc::WEXITSTATUS(status), ru.ru_maxrss as u64 * 1024)
}

#[test]
fn lift_of_100k_samples_streams_in_bounded_memory() {
    let m = map("planar_aerial_manipulator");
    let n = 100_000;
    let mut req = String::from("{\"samples\": [");
    for k in 0..n {
        if k > 0 {
            req.push(',');
        }
        req += &am_sample(1e-3 * k as f64).to_string();
    }
    req += "]}\n";
    let mut child = Command::new(bin()).args(["lift", &m, "-q"]).stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::null()).spawn().unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || stdin.write_all(req.as_bytes()));
    let stdout = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        // Count the answered samples without holding the answer.
        let mut r = BufReader::new(stdout);
        let mut buf = Vec::new();
        let (mut bytes, mut ok, mut lines) = (0usize, 0usize, 0usize);
        while r.read_until(b'}', &mut buf).unwrap() > 0 {
            bytes += buf.len();
            if buf.windows(9).any(|w| w == b"\"ok\":true") {
                ok += 1;
            }
            lines += buf.iter().filter(|&&b| b == b'\n').count();
            buf.clear();
        }
        (bytes, ok, lines)
    });
    writer.join().unwrap().unwrap();
    let (code, peak) = wait_peak_rss(&mut child);
    let (bytes, ok, lines) = reader.join().unwrap();
    eprintln!("lift of {n} samples: peak RSS {:.1} MB ({:.0} bytes per sample), {bytes} bytes out, {ok} ok", peak as f64 / 1e6, peak as f64 / n as f64);
    assert_eq!(code, 0);
    assert_eq!(lines, 1, "one answer line");
    assert_eq!(ok, n, "every sample lifted ok");
    assert!(peak <= 300_000_000, "peak RSS {peak} bytes");
    assert!(peak / n as u64 <= 2048, "{} bytes per sample", peak / n as u64);
}
