//! `geoflat eval` with rates on a spatial map (G = SE(3)): the flat output's world velocity and
//! angular velocity and their derivatives against central differences of the evaluated poses along
//! an analytic motion q(t), and the error lines of bad rates (the stream goes on).
//!
//! The map: tests/common/spatial_map.rs (y(q) = (R_arm R_z(−pan), COM)). The motion: base position
//! p(t) with closed-form derivatives, orientation R(t) = exp(t ŵ1) exp(t ŵ2) R0, whose world angular
//! velocity is ω = w1 + exp(t ŵ1) w2 and ω̇ = w1 × exp(t ŵ1) w2, and smooth pan and tilt.
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde_json::{Value, json};
use std::io::Write;
use std::process::{Command, Stdio};

#[path = "common/spatial_map.rs"]
mod spatial_map;

/// The motion at t: (position, ṗ, p̈), (R, ω, ω̇), and (pan, tilt) with first and second derivatives.
struct State {
    p: [Vector3<f64>; 3],
    r: Matrix3<f64>,
    w: [Vector3<f64>; 2],
    shape: [[f64; 3]; 2],
}

fn state(t: f64) -> State {
    let p = [
        Vector3::new(0.3 * (0.8 * t).sin(), 0.2 * (1.1 * t).cos(), 1.0 + 0.1 * t * t),
        Vector3::new(0.24 * (0.8 * t).cos(), -0.22 * (1.1 * t).sin(), 0.2 * t),
        Vector3::new(-0.192 * (0.8 * t).sin(), -0.242 * (1.1 * t).cos(), 0.2),
    ];
    let (w1, w2) = (Vector3::new(0.3, -0.5, 0.7), Vector3::new(-0.9, 0.4, 0.2));
    let r0 = UnitQuaternion::from_euler_angles(0.2, 1.4, -0.5).to_rotation_matrix().into_inner();
    let e1 = Rotation3::from_scaled_axis(w1 * t).into_inner();
    let e2 = Rotation3::from_scaled_axis(w2 * t).into_inner();
    let e1w2 = e1 * w2;
    let shape = [
        [0.2 + 0.6 * (1.3 * t).sin(), 0.78 * (1.3 * t).cos(), -1.014 * (1.3 * t).sin()],
        [1.3 + 0.4 * (0.9 * t).sin(), 0.36 * (0.9 * t).cos(), -0.324 * (0.9 * t).sin()],
    ];
    State { p, r: e1 * e2 * r0, w: [w1 + e1w2, w1.cross(&e1w2)], shape }
}

/// The `eval` line at t: the pose, with the world rates when `rates`.
fn line(t: f64, rates: bool) -> Value {
    let s = state(t);
    let q = UnitQuaternion::from_matrix(&s.r);
    let mut l = json!({"base": {"position": [s.p[0].x, s.p[0].y, s.p[0].z], "orientation": [q.i, q.j, q.k, q.w]},
        "joints": {"pan_joint": s.shape[0][0], "tilt_joint": s.shape[1][0]}});
    if rates {
        let named = |k: usize| {
            let (p, w) = (s.p[k], s.w[k - 1]);
            json!({"free_flyer_x": p.x, "free_flyer_y": p.y, "free_flyer_z": p.z, "free_flyer_wx": w.x, "free_flyer_wy": w.y, "free_flyer_wz": w.z,
                "pan_joint": s.shape[0][k], "tilt_joint": s.shape[1][k]})
        };
        l["joint_velocities"] = named(1);
        l["joint_accelerations"] = named(2);
    }
    l
}

/// `geoflat eval` on the map for these lines (one answer per line).
fn eval(lines: &[String]) -> Vec<Value> {
    let map = spatial_map::map(&spatial_map::robot().0, &spatial_map::robot().1);
    let path = std::env::temp_dir().join(format!("geoflat_eval_spatial_{}.json", std::process::id()));
    std::fs::write(&path, map.to_json()).unwrap();
    let mut child =
        Command::new(env!("CARGO_BIN_EXE_geoflat")).args(["eval", path.to_str().unwrap()]).stdin(Stdio::piped()).stdout(Stdio::piped()).spawn().unwrap();
    child.stdin.take().unwrap().write_all((lines.join("\n") + "\n").as_bytes()).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let answers: Vec<Value> = String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(answers.len(), lines.len());
    answers
}

fn vec3(v: &Value) -> Vector3<f64> {
    let f: Vec<f64> = v.as_array().unwrap_or_else(|| panic!("not an array: {v}")).iter().map(|x| x.as_f64().unwrap()).collect();
    Vector3::new(f[0], f[1], f[2])
}

fn pose(a: &Value) -> (Vector3<f64>, Matrix3<f64>) {
    let o: Vec<f64> = a["orientation"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o[3], o[0], o[1], o[2]));
    (vec3(&a["position"]), q.to_rotation_matrix().into_inner())
}

/// log(a bᵀ) as a rotation vector.
fn log(a: &Matrix3<f64>, b: &Matrix3<f64>) -> Vector3<f64> {
    Rotation3::from_matrix_unchecked(a * b.transpose()).scaled_axis()
}

/// Central differences of the poses at t + k h (k = −2..=2): (ṗ, p̈, ω, ω̇), each O(h²).
fn differences(p: &[(Vector3<f64>, Matrix3<f64>)], h: f64) -> [Vector3<f64>; 4] {
    let (m2, m1, c, p1, p2) = (&p[0], &p[1], &p[2], &p[3], &p[4]);
    [(p1.0 - m1.0) / (2.0 * h), (p1.0 - 2.0 * c.0 + m1.0) / (h * h), log(&p1.1, &m1.1) / (2.0 * h), (log(&p2.1, &c.1) - log(&c.1, &m2.1)) / (4.0 * h * h)]
}

#[test]
fn spatial_rates_equal_central_differences_of_the_poses() {
    let names = ["linear velocity", "linear acceleration", "angular velocity", "angular acceleration"];
    let h = 2e-2;
    let steps = [h, 0.5 * h, 0.25 * h];
    for t in [0.0, 0.37, 1.1] {
        // The answer with rates at t, then the poses at t + k step for each step.
        let mut lines = vec![line(t, true).to_string()];
        for step in steps {
            lines.extend((-2..=2).map(|k| line(t + k as f64 * step, false).to_string()));
        }
        let answers = eval(&lines);
        let a = &answers[0];
        assert!(a.get("error").is_none(), "{a}");
        let got = [&a["velocity"]["linear"], &a["acceleration"]["linear"], &a["velocity"]["angular"], &a["acceleration"]["angular"]].map(vec3);
        let poses: Vec<_> = answers[1..].iter().map(pose).collect();
        // The same pose at t as without rates (to round-off: the rates' path runs on duals).
        let (p0, r0) = (pose(a), &poses[2]);
        assert!((p0.0 - r0.0).amax() < 1e-14 && (p0.1 - r0.1).amax() < 1e-14, "{a} vs {}", answers[3]);
        let d: Vec<[Vector3<f64>; 4]> = steps.iter().enumerate().map(|(i, s)| differences(&poses[5 * i..5 * i + 5], *s)).collect();
        for k in 0..4 {
            // The differences' errors go as h², h⁴, …: Richardson's (4 D(h/2) − D(h)) / 3 is
            // O(h⁴), so that of the two finer steps is within |R(h, h/2) − R(h/2, h/4)| / 15 of
            // the truth (allowed: the whole difference). The poses' round-off δ (1e-14, some ulps
            // of values ~1 after the kinematics) enters the second differences as δ / step², and
            // Richardson's weights 4/3 of the finest.
            let richardson = |a: &Vector3<f64>, b: &Vector3<f64>| (b * 4.0 - a) / 3.0;
            let (r1, r2) = (richardson(&d[0][k], &d[1][k]), richardson(&d[1][k], &d[2][k]));
            let rounding = 4.0 / 3.0 * 1e-14 / if k % 2 == 1 { steps[2] * steps[2] } else { steps[2] };
            let estimate = (r1 - r2).amax() + rounding;
            let err = (got[k] - r2).amax();
            let plain = (got[k] - d[2][k]).amax();
            println!(
                "t = {t}: {} {:?}, error {err:.1e} against extrapolated differences within {estimate:.1e} (plain differences {plain:.1e})",
                names[k],
                got[k].as_slice()
            );
            assert!(got[k].amax() > 1e-2, "{}: a trivial motion", names[k]);
            assert!(err <= estimate, "t = {t}: {} {:?} vs differences {:?} (estimated error {estimate:e})", names[k], got[k], r2);
        }
    }
}

#[test]
fn bad_rates_get_an_error_line_and_the_stream_goes_on() {
    let good = line(0.3, true);
    let with = |f: &dyn Fn(&mut Value)| {
        let mut l = good.clone();
        f(&mut l);
        l.to_string()
    };
    let cases: Vec<(String, &[&str])> = vec![
        (with(&|l| drop(l["joint_velocities"].as_object_mut().unwrap().remove("tilt_joint"))), &["joint_velocities", "missing", "tilt_joint"]),
        (with(&|l| drop(l["joint_accelerations"].as_object_mut().unwrap().remove("free_flyer_wz"))), &["joint_accelerations", "missing", "free_flyer_wz"]),
        (with(&|l| l["joint_velocities"]["elbow_joint"] = json!(1.0)), &["elbow_joint", "known: free_flyer_x"]),
        (with(&|l| l["joint_velocities"]["free_flyer_qx"] = json!(0.1)), &["free_flyer_qx", "world angular velocity"]),
        (with(&|l| drop(l.as_object_mut().unwrap().remove("joint_velocities"))), &["joint_accelerations need joint_velocities"]),
        (good.to_string().replace("\"pan_joint\":", "\"pan_joint\":1e999,\"x\":"), &["bad configuration"]),
    ];
    let mut lines: Vec<String> = cases.iter().map(|(l, _)| l.clone()).collect();
    lines.push(good.to_string());
    let answers = eval(&lines);
    for ((l, want), a) in cases.iter().zip(&answers) {
        let e = a["error"].as_str().unwrap_or_else(|| panic!("no error for {l}: {a}"));
        for w in *want {
            assert!(e.contains(w), "'{e}' does not say '{w}' (line {l})");
        }
    }
    let last = answers.last().unwrap();
    assert!(last.get("error").is_none() && last["velocity"]["angular"].is_array() && last["acceleration"]["linear"].is_array(), "{last}");
    // Velocities alone: no acceleration in the answer.
    let mut v = good.clone();
    v.as_object_mut().unwrap().remove("joint_accelerations");
    let a = &eval(&[v.to_string()])[0];
    assert!(a["velocity"]["linear"].is_array() && a.get("acceleration").is_none(), "{a}");
    // A non-finite rate (the library's input; JSON has no NaN) is named.
    let (urdf, problem) = spatial_map::robot();
    let ev = spatial_map::evaluator(&urdf, &problem);
    let mut c: geoflat::map::ConfigurationInput = serde_json::from_value(good).unwrap();
    c.joint_velocities.as_mut().unwrap().insert("pan_joint".into(), f64::NAN);
    let e = ev.evaluate(&c).unwrap_err().to_string();
    assert!(e.contains("pan_joint") && e.contains("not finite"), "{e}");
}
