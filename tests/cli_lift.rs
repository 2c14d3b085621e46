//! `geoflat lift` as users call it: JSON in, JSON out, per-sample errors, clear refusals.
use serde_json::{Value, json};
use std::io::Write;
use std::process::{Command, Stdio};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_geoflat")
}

fn solve(name: &str, dir: &std::path::Path) -> String {
    let out = dir.join(format!("{name}.json"));
    let st = Command::new(bin())
        .args(["solve", &format!("robots/{name}.urdf"), &format!("robots/{name}.yaml"), "-q", "--out", out.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(st.success());
    out.to_str().unwrap().to_string()
}

fn lift(map: &str, extra: &[&str], stdin: &str) -> (i32, String, String) {
    let mut child = Command::new(bin()).arg("lift").arg(map).args(extra).stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    // The command may refuse before reading stdin: a broken pipe here is expected then.
    let _ = child.stdin.take().unwrap().write_all(stdin.as_bytes());
    let out = child.wait_with_output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

fn dir() -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("geoflat-cli-lift-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn aerial_manipulator_plan_with_derivatives_and_bad_samples() {
    let d = dir();
    let map = solve("planar_aerial_manipulator", &d);
    let mut samples = Vec::new();
    for k in 0..20 {
        let t = k as f64 * 0.05;
        let a: f64 = 0.1 * t.sin();
        samples.push(json!({"t": t, "pose": {"position": [0.5 * t, 0.0, 1.0], "orientation": [0.0, (0.5 * a).sin(), 0.0, (0.5 * a).cos()]},
            "velocity": [0.5, 0.0, 0.1 * t.cos()], "acceleration": [0.0, 0.0, -0.1 * t.sin()], "jerk": [0.0, 0.0, -0.1 * t.cos()], "snap": [0.0, 0.0, 0.1 * t.sin()]}));
    }
    samples[5]["velocity"] = json!([0.5, null, 0.0]);
    samples[8]["pose"]["orientation"] = json!([0.3, 0.0, 0.0, 1.0]);
    samples[11]["t"] = json!(0.1);
    samples[14]["colour"] = json!("red");
    let (code, out, err) = lift(&map, &["--seed", r#"{"arm_joint": 0.0}"#], &json!({"samples": samples}).to_string());
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let s = v["samples"].as_array().unwrap();
    assert_eq!(s.len(), 20);
    for (k, x) in s.iter().enumerate() {
        match k {
            5 => assert!(x["error"].as_str().unwrap().contains("not a finite number"), "{x}"),
            8 => assert!(x["error"].as_str().unwrap().contains("not a rotation about +y"), "{x}"),
            11 => assert!(x["error"].as_str().unwrap().contains("increasing time"), "{x}"),
            14 => assert!(x["error"].as_str().unwrap().contains("unknown field `colour`"), "{x}"),
            _ => {
                assert_eq!(x["ok"], json!(true), "{x}");
                assert_eq!(x["base"]["position"].as_array().unwrap().len(), 3);
                assert!(x["joints"]["arm_joint"].is_f64() && x["joint_velocities"]["arm_joint"].is_f64() && x["joint_accelerations"]["arm_joint"].is_f64());
                assert_eq!(x["inputs"]["thrust"].as_array().unwrap().len(), 1);
                assert_eq!(x["inputs"]["body_torque"].as_array().unwrap().len(), 1);
                assert!(x["inputs"]["thrust"][0].as_f64().unwrap() > 0.0, "hover thrust is positive on the default branch: {x}");
                assert!(x["residual"].as_f64().unwrap() < 1e-8 && x["regularity"].as_f64().unwrap() > 1e-3);
            }
        }
    }
    assert!(err.contains("16 ok, 4 flagged"), "{err}");
}

#[test]
fn rocket_plan_from_timed_poses_only() {
    let d = dir();
    let map = solve("planar_rocket", &d);
    let samples: Vec<Value> = (0..50)
        .map(|k| {
            let t = k as f64 * 0.02;
            json!({"t": t, "pose": {"position": [0.3 * t * t, 0.0, 0.2 * t]}})
        })
        .collect();
    let (code, out, err) = lift(&map, &[], &json!({"samples": samples}).to_string());
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    for x in v["samples"].as_array().unwrap() {
        assert_eq!(x["ok"], json!(true), "{x}");
        assert!(x.get("base").is_none(), "a joint base has no free-flyer pose");
        // ẍ = 0.6, z̈ = 0: the heading satisfies tan θ = ẍ / (z̈ + g).
        let th = x["joints"]["base_pitch"].as_f64().unwrap();
        assert!((th - 0.6f64.atan2(9.81)).abs() < 1e-6, "{th}");
        assert_eq!(x["inputs"]["thrust"].as_array().unwrap().len(), 2);
    }
}

#[test]
fn refusals() {
    let d = dir();
    let map = solve("planar_rocket", &d);
    let (code, _, err) = lift(&map, &["--seed", r#"{"elbow": 1.0}"#], "{\"samples\": []}");
    assert_eq!(code, 2);
    assert!(err.contains("unknown joint 'elbow'") && err.contains("base_pitch"), "{err}");
    // Bad requests are answered with an error object, and the stream goes on (exit 0).
    let (code, out, err) = lift(&map, &[], "not json\n{\"samples\": {}}\n{\"samples\": [], \"points\": []}\n");
    assert_eq!(code, 0, "{err}");
    let answers: Vec<Value> = out.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(answers.len(), 3, "{out}");
    assert!(answers[0]["error"].as_str().unwrap().contains("not JSON"), "{out}");
    assert!(answers[1]["error"].as_str().unwrap().contains("array `samples`"), "{out}");
    assert!(answers[2]["error"].as_str().unwrap().contains("unknown key `points`"), "{out}");
    assert!(answers.iter().all(|a| a["ok"] == json!(false)));
    let cart = solve("cartpole", &d);
    let (code, _, err) = lift(&cart, &[], "{\"samples\": []}");
    assert_eq!(code, 2);
    assert!(err.contains("no geometric flat output"), "{err}");
    assert!(!err.contains("panicked"));
}
