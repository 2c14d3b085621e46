//! The lift of a spatial flat output (issue 10) against an independent simulation
//! (tests/spatial_truth.py `fly`: Pinocchio ABA + RK4 on the same URDF and YAML).
//!
//! The robot and the flat output: tests/common/spatial_map.rs (the tilt-limited aerial manipulator
//! with the pan revolute on [−2, 2], the hand-built orthogonal map y(q) = (R_arm R_z(−pan), COM)).
//!
//! Round trip: the flight's COM (position to snap) and the arm link's orientation and world angular
//! velocity with 3 derivatives, with the pan's derivatives, give y's jets; the lift returns the
//! shape, its rates, the base's motion and the inputs, compared with the simulated ones. A control
//! with the flat output's origin off the COM (0.05 m along its z) must fail.
//!
//! Forward: a planned flat-output motion lifted on the shipped robots' solved maps and flown open
//! loop by Pinocchio (`spatial_truth.py replay`) follows the plan; inputs 1 % off do not.
//! Needs a Python with `pin` (GEOFLAT_PYTHON); GEOFLAT_SKIP_PINOCCHIO=1 skips.
use geoflat::jet::Jet;
use geoflat::lie::Motion;
use geoflat::lift::{Jet4, LiftOptions, LiftedSample, Lifter, MotionSample};
use geoflat::map::Evaluator;
use geoflat::problem::Problem;
use geoflat::section::VerdictKind;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use serde_json::Value;
use std::process::{Command, Stdio};
use std::sync::OnceLock;

#[path = "common/spatial_map.rs"]
mod spatial_map;
use spatial_map::{YAML, evaluator};
use std::io::Write;

/// The robot (tests/common/spatial_map.rs) with its URDF written to a temporary file for the truth.
fn robot() -> (String, String, Problem) {
    let (urdf, problem) = spatial_map::robot();
    let path = std::env::temp_dir().join(format!("geoflat_lift_spatial_{}.urdf", std::process::id()));
    std::fs::write(&path, &urdf).unwrap();
    (urdf, path.to_string_lossy().into_owned(), problem)
}

/// `spatial_truth.py fly` on the rewritten URDF, or None when skipping is asked for.
fn fly(urdf_path: &str, seconds: &str, rate: &str, seed: &str) -> Option<Value> {
    fly_with(urdf_path, YAML, seconds, rate, seed)
}

/// A Pinocchio flight of the robot (`fly`) with the map's evaluator and the pan joint's velocity
/// index (its coordinate − 1: the base's quaternion has one coordinate more than its rates), or
/// None when skipping is asked for.
fn flight(seconds: &str, rate: &str, seed: &str) -> Option<(Value, Evaluator, usize)> {
    let (urdf, path, problem) = robot();
    let truth = fly(&path, seconds, rate, seed)?;
    let ev = evaluator(&urdf, &problem);
    let pan_index = ev.bundle.model.coord_of_joint("pan_joint").unwrap() - 1;
    Some((truth, ev, pan_index))
}

/// `spatial_truth.py fly` on a URDF and problem file.
fn fly_with(urdf_path: &str, yaml: &str, seconds: &str, rate: &str, seed: &str) -> Option<Value> {
    truth(&["fly", urdf_path, yaml, "--seconds", seconds, "--rate", rate, "--seed", seed], None)
}

/// `spatial_truth.py` with the arguments (and a JSON request on stdin), or None when skipping is
/// asked for.
fn truth(args: &[&str], request: Option<&Value>) -> Option<Value> {
    let Ok(py) = std::env::var("GEOFLAT_PYTHON") else {
        if std::env::var("GEOFLAT_SKIP_PINOCCHIO").as_deref() == Ok("1") {
            eprintln!("skipped: GEOFLAT_SKIP_PINOCCHIO=1 (no Python with `pin`)");
            return None;
        }
        panic!("GEOFLAT_PYTHON (a Python with `pin`) is not set: run `bash .ci/setup` and the README's test command");
    };
    let mut child =
        Command::new(py).arg("tests/spatial_truth.py").args(args).stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("python");
    let mut stdin = child.stdin.take().unwrap();
    if let Some(r) = request {
        stdin.write_all(r.to_string().as_bytes()).unwrap();
    }
    drop(stdin);
    let out = child.wait_with_output().expect("python");
    assert!(out.status.success(), "spatial_truth.py {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    Some(serde_json::from_slice(&out.stdout).expect("JSON"))
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap_or_else(|| panic!("not an array: {v}")).iter().map(|x| x.as_f64().unwrap()).collect()
}

fn vec3(v: &Value) -> Vector3<f64> {
    let f = floats(v);
    Vector3::new(f[0], f[1], f[2])
}

fn rotation(v: &Value) -> Matrix3<f64> {
    let o = floats(v);
    UnitQuaternion::new_normalize(Quaternion::new(o[3], o[0], o[1], o[2])).to_rotation_matrix().into_inner()
}

/// R_z(a) for a jet.
fn rot_z(a: Jet4) -> Matrix3<Jet4> {
    let (s, c) = a.sin_cos();
    let (o, z) = (Jet::constant(1.0), Jet::constant(0.0));
    Matrix3::new(c, -s, z, s, c, z, z, z, o)
}

/// The motion (R_arm, COM) of a simulated state with its world-frame derivatives up to snap.
fn arm_and_com(s: &Value) -> MotionSample {
    let com = &s["com"];
    let position: [Vector3<f64>; 5] = ["position", "velocity", "acceleration", "jerk", "snap"].map(|k| vec3(&com[k]));
    let arm = &s["links"]["arm_link"];
    let angular: [Vector3<f64>; 4] = ["angular_velocity", "angular_acceleration", "angular_jerk", "angular_snap"].map(|k| vec3(&arm[k]));
    MotionSample::from_world_derivatives(s["t"].as_f64().unwrap(), &position, &rotation(&arm["orientation"]), &angular)
}

/// The flat output's sample at one simulated state: y = (R_arm R_z(−pan), COM + R_y · offset),
/// from the world-frame derivatives of the arm link and the COM and the pan's derivatives.
fn flat_sample(s: &Value, pan_index: usize, offset: Vector3<f64>) -> MotionSample {
    let arm = arm_and_com(s);
    let d: Vec<f64> = ["q", "v", "a", "jerk", "snap"].iter().map(|k| floats(&s[*k])[if *k == "q" { pan_index + 1 } else { pan_index }]).collect();
    let pan = Jet4::from_derivatives(&d);
    let r = arm.y.r * rot_z(-pan);
    let t_jet = arm.y.t + r * offset.map(Jet::constant);
    MotionSample { t: arm.t, y: Motion { r, t: t_jet } }
}

/// Errors of a lifted flight against the simulation: (shape, shape rate, shape acceleration (rad,
/// rad/s, rad/s²), the base's body twist (m/s, rad/s), inputs (relative to the largest)), over the
/// samples lifted (None when a sample has no motion).
fn errors(lifted: &[LiftedSample], samples: &[Value], ev: &Evaluator) -> Option<[f64; 5]> {
    let m = &ev.bundle.model;
    let shape_v: Vec<usize> = ["pan_joint", "tilt_joint"].iter().map(|n| m.coord_of_joint(n).unwrap() - 1).collect();
    let mut e = [0.0f64; 5];
    for (l, s) in lifted.iter().zip(samples) {
        let st = l.state.as_ref()?;
        let (v, a, u) = (floats(&s["v"]), floats(&s["a"]), floats(&s["u"]));
        let sq = floats(&s["s"]);
        for r in 0..2 {
            e[0] = e[0].max((st.shape[r][0] - sq[r]).abs());
            e[1] = e[1].max((st.shape[r][1] - v[shape_v[r]]).abs());
            e[2] = e[2].max((st.shape[r][2] - a[shape_v[r]]).abs());
        }
        for (x, y) in st.qd.iter().zip(&v).take(6) {
            e[3] = e[3].max((x - y).abs());
        }
        let un = u.iter().fold(0.0f64, |x, y| x.max(y.abs()));
        for (x, y) in st.inputs.iter().zip(&u) {
            e[4] = e[4].max((x - y).abs() / un);
        }
    }
    Some(e)
}

#[test]
fn the_spatial_lift_recovers_a_simulated_flight() {
    let Some((truth, ev, pan_index)) = flight("2", "50", "3") else { return };
    let m = &ev.bundle.model;
    let names: Vec<String> = floats_names(&truth["coordinates"]);
    assert_eq!(names, (0..m.nq()).map(|c| m.coord_name(c).to_string()).collect::<Vec<_>>(), "coordinate order");
    let samples = truth["samples"].as_array().unwrap();

    // The map is the one described: y(q) = (R_arm R_z(−pan), COM) at a simulated state.
    let s0 = &samples[samples.len() / 2];
    let q0 = floats(&s0["q"]);
    let y = ev.flat_output(&q0);
    let r_want = rotation(&s0["links"]["arm_link"]["orientation"]) * rot_z(Jet4::constant(-q0[pan_index + 1])).map(|x| x.c[0]);
    assert!((y.r - r_want).amax() < 1e-12 && (y.t - vec3(&s0["com"]["position"])).amax() < 1e-12, "y(q) = {y:?}");

    let flat: Vec<MotionSample> = samples.iter().map(|s| flat_sample(s, pan_index, Vector3::zeros())).collect();
    let lifter = Lifter::new(&ev, LiftOptions::default()).unwrap();
    let t0 = std::time::Instant::now();
    let lifted = lifter.lift_motions(&flat, None);
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    for l in &lifted {
        assert!(l.ok(), "t = {}: {}", l.t, l.status);
    }
    let e = errors(&lifted, samples, &ev).unwrap();
    let min_reg = lifted.iter().filter_map(|l| l.regularity).fold(f64::INFINITY, f64::min);
    println!(
        "{} samples in {ms:.1} ms; shape {:.1e} rad, rate {:.1e} rad/s, acceleration {:.1e} rad/s², base twist {:.1e} (m/s, rad/s), inputs {:.1e} (relative); min regularity {min_reg:.3}",
        lifted.len(),
        e[0],
        e[1],
        e[2],
        e[3],
        e[4]
    );
    assert!(e[0] <= 1e-8, "shape error {:e} rad", e[0]);
    assert!(e[1] <= 1e-6 && e[2] <= 1e-4, "shape rate error {:e} rad/s, acceleration {:e} rad/s²", e[1], e[2]);
    assert!(e[3] <= 1e-6, "base twist error {:e}", e[3]);
    assert!(e[4] <= 1e-5, "input error {:e} (relative)", e[4]);

    // The control: the flat output's origin 0.05 m off the COM (along its z) is not flat.
    let off: Vec<MotionSample> = samples.iter().map(|s| flat_sample(s, pan_index, Vector3::new(0.0, 0.0, 0.05))).collect();
    let control = lifter.lift_motions(&off, None);
    let failed = control.iter().filter(|l| !l.ok()).count();
    let ec = errors(&control, samples, &ev);
    println!("control (origin off the COM): {failed} of {} samples flagged, errors {ec:?}", control.len());
    assert!(failed > 0 || ec.is_none_or(|e| e[0] > 1e-3 && e[4] > 1e-2), "the control lifted like a flat output: {ec:?}");
}

fn floats_names(v: &Value) -> Vec<String> {
    v.as_array().unwrap().iter().map(|x| x.as_str().unwrap().to_string()).collect()
}

/// The rotation's jet from Ṙ = ω̂ R: for a constant ω it is exp(ω̂ t) R0, and the world angular
/// velocity of the jet (Ṙ Rᵀ) is ω with the given derivatives.
#[test]
fn the_rotation_jet_solves_the_angular_velocity_equation() {
    let r0 = UnitQuaternion::from_euler_angles(0.3, -0.7, 1.1).to_rotation_matrix().into_inner();
    let w = Vector3::new(0.4, -1.3, 0.8);
    let zero = Vector3::zeros();
    let s = MotionSample::from_world_derivatives(0.0, &[zero; 5], &r0, &[w, zero, zero, zero]);
    for h in [0.05, 0.1] {
        let want = UnitQuaternion::from_scaled_axis(w * h).to_rotation_matrix().into_inner() * r0;
        let got = s.y.r.map(|x| (0..5).rev().fold(0.0, |acc, k| acc * h + x.c[k]));
        // Truncation after the h⁴ term: the error is of order |ω h|⁵ / 5!.
        let bound = 2.0 * (w.norm() * h).powi(5) / 120.0;
        assert!((got - want).amax() < bound, "h = {h}: {:e} > {bound:e}", (got - want).amax());
    }
    // A varying ω: ω(t) = ω0 + ω1 t + ω2 t²/2 + ω3 t³/6; the jet of Ṙ Rᵀ has those coefficients.
    let d = [Vector3::new(0.4, -1.3, 0.8), Vector3::new(2.0, 0.5, -1.0), Vector3::new(-3.0, 1.0, 4.0), Vector3::new(10.0, -7.0, 2.0)];
    let s = MotionSample::from_world_derivatives(0.0, &[zero; 5], &r0, &d);
    let rd = s.y.r.map(|x| x.shift());
    let omega = rd * s.y.r.transpose();
    for (k, dk) in d.iter().enumerate() {
        let want = dk / (1..=k).product::<usize>() as f64;
        let got = Vector3::new(omega[(2, 1)].c[k], omega[(0, 2)].c[k], omega[(1, 0)].c[k]);
        assert!((got - want).amax() < 1e-12, "ω coefficient {k}: {got:?} vs {want:?}");
    }
}

/// The 3-D JSON line of a motion sample: position, orientation and the world derivatives (ω and its
/// derivatives from the rotation's jet: ω̂ = Ṙ Rᵀ).
fn line(s: &MotionSample) -> Value {
    let d = |x: &Jet4| x.derivatives();
    let p: Vec<[f64; 5]> = s.y.t.iter().map(d).collect();
    let w = s.y.r.map(|x| x.shift()) * s.y.r.transpose();
    let omega = [w[(2, 1)], w[(0, 2)], w[(1, 0)]].map(|x| x.derivatives());
    let q = UnitQuaternion::from_matrix(&s.y.r.map(|x| x.c[0]));
    let v = |k: usize| serde_json::json!([p[0][k], p[1][k], p[2][k]]);
    let a = |k: usize| serde_json::json!([omega[0][k], omega[1][k], omega[2][k]]);
    serde_json::json!({"t": s.t, "pose": {"position": v(0), "orientation": [q.i, q.j, q.k, q.w]},
        "velocity": v(1), "acceleration": v(2), "jerk": v(3), "snap": v(4),
        "angular_velocity": a(0), "angular_acceleration": a(1), "angular_jerk": a(2), "angular_snap": a(3)})
}

/// `geoflat lift` with 3-D JSON lines (one sample per line, and a `{"samples": [...]}` plan) gives
/// the simulated shape and inputs, as the library does.
#[test]
fn the_command_line_lifts_three_dimensional_lines() {
    let (urdf, path, problem) = robot();
    let Some(truth) = fly(&path, "0.5", "20", "5") else { return };
    let map = spatial_map::map(&urdf, &problem);
    let map_path = std::env::temp_dir().join(format!("geoflat_lift_spatial_map_{}.json", std::process::id()));
    std::fs::write(&map_path, map.to_json()).unwrap();
    let ev = map.evaluator().unwrap();
    let pan_index = ev.bundle.model.coord_of_joint("pan_joint").unwrap() - 1;
    let samples = truth["samples"].as_array().unwrap();
    let lines: Vec<Value> = samples.iter().map(|s| line(&flat_sample(s, pan_index, Vector3::zeros()))).collect();
    let mut input: String = lines.iter().map(|l| format!("{l}\n")).collect();
    input += &format!("{}\n", serde_json::json!({ "samples": lines }));
    let mut child = Command::new(env!("CARGO_BIN_EXE_geoflat"))
        .args(["lift", map_path.to_str().unwrap(), "-q"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(input.as_bytes()).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let answers: Vec<Value> = String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(answers.len(), samples.len() + 1);
    let plan = answers[samples.len()]["samples"].as_array().unwrap().clone();
    let (mut es, mut eu) = (0.0f64, 0.0f64);
    for (a, s) in answers[..samples.len()].iter().zip(samples).chain(plan.iter().zip(samples)) {
        assert_eq!(a["ok"], Value::Bool(true), "{a}");
        let sq = floats(&s["s"]);
        for (r, name) in ["pan_joint", "tilt_joint"].iter().enumerate() {
            es = es.max((a["joints"][name].as_f64().unwrap() - sq[r]).abs());
        }
        let u = floats(&s["u"]);
        let got: Vec<f64> = ["thrust", "body_torque", "pan", "tilt"].iter().flat_map(|k| floats(&a["inputs"][k])).collect();
        let un = u.iter().fold(0.0f64, |x, y| x.max(y.abs()));
        for (x, y) in got.iter().zip(&u) {
            eu = eu.max((x - y).abs() / un);
        }
        assert_eq!(floats(&a["base"]["orientation"]).len(), 4);
        assert_eq!(floats(&a["base_velocity"]).len(), 6);
    }
    println!("geoflat lift, 3-D lines and plan: shape within {es:.1e} rad, inputs within {eu:.1e} (relative)");
    assert!(es <= 1e-8 && eu <= 1e-5, "shape {es:e}, inputs {eu:e}");
    // A line without the angular snap names the missing field.
    let mut partial = lines[0].clone();
    partial.as_object_mut().unwrap().remove("angular_snap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_geoflat"))
        .args(["lift", map_path.to_str().unwrap(), "-q"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(format!("{partial}\n").as_bytes()).unwrap();
    let out = String::from_utf8(child.wait_with_output().unwrap().stdout).unwrap();
    assert!(out.contains("angular_snap") && out.contains("\"ok\":false"), "{out}");
}

/// `geoflat eval`'s rates on a spatial map (the library's `Evaluator::evaluate`): the world rates of
/// a simulated flight's state (the base's world linear and angular velocity and their derivatives,
/// the joints' rates) give the flat output's world velocity, angular velocity and their derivatives
/// as Pinocchio computes them (the COM's, and the arm link's with the pan's); lifting those (with
/// the simulated jerks and snaps) gives back the joint rates and the base twist the flight had.
#[test]
fn eval_rates_of_a_simulated_flight_lift_back_to_its_rates() {
    use geoflat::map::{ConfigurationInput, FlatOutputRate};
    let Some((truth, ev, pan_index)) = flight("1", "25", "11") else { return };
    let m = &ev.bundle.model;
    let samples = truth["samples"].as_array().unwrap();
    let joints = ["pan_joint", "tilt_joint"].map(|n| (n, m.velocity_index(m.coord_of_joint(n).unwrap())));
    let v3 = |v: &[f64]| Vector3::new(v[0], v[1], v[2]);
    let (mut e_eval, mut plan) = (0.0f64, Vec::new());
    for s in samples {
        let (q, v, a) = (floats(&s["q"]), floats(&s["v"]), floats(&s["a"]));
        let r = UnitQuaternion::new_normalize(Quaternion::new(q[6], q[3], q[4], q[5]));
        // The body twist (v, ω) and its derivative to world rates: ṗ = R v, ω_world = R ω,
        // p̈ = R (v̇ + ω × v), ω̇_world = R ω̇.
        let (vb, wb) = (v3(&v[0..3]), v3(&v[3..6]));
        let world = [r * vb, r * wb, r * (v3(&a[0..3]) + wb.cross(&vb)), r * v3(&a[3..6])];
        let rates = |lin: &Vector3<f64>, ang: &Vector3<f64>, x: &[f64]| {
            let mut o = serde_json::json!({"free_flyer_x": lin.x, "free_flyer_y": lin.y, "free_flyer_z": lin.z,
                "free_flyer_wx": ang.x, "free_flyer_wy": ang.y, "free_flyer_wz": ang.z});
            for (n, i) in joints {
                o[n] = serde_json::json!(x[i]);
            }
            o
        };
        let c: ConfigurationInput = serde_json::from_value(serde_json::json!({
            "base": {"position": &q[0..3], "orientation": &q[3..7]},
            "joints": {"pan_joint": q[joints[0].1 + 1], "tilt_joint": q[joints[1].1 + 1]},
            "joint_velocities": rates(&world[0], &world[1], &v),
            "joint_accelerations": rates(&world[2], &world[3], &a)}))
        .unwrap();
        let p = ev.evaluate(&c).unwrap();
        let (Some(FlatOutputRate::Spatial { linear: lv, angular: av }), Some(FlatOutputRate::Spatial { linear: la, angular: aa })) =
            (p.velocity.clone(), p.acceleration.clone())
        else {
            panic!("no spatial rates: {p:?}")
        };
        // Pinocchio's: the COM's velocity and acceleration, the flat output's ω and ω̇ from the arm
        // link's and the pan's (`line` of the flat sample gives them as world rates).
        let want = line(&flat_sample(s, pan_index, Vector3::zeros()));
        for (got, key) in [(lv, "velocity"), (la, "acceleration"), (av, "angular_velocity"), (aa, "angular_acceleration")] {
            e_eval = e_eval.max((Vector3::from(got) - vec3(&want[key])).amax());
        }
        // The lift's sample from eval's rates, with the flight's jerks and snaps.
        let pose = &want["pose"];
        let position = [vec3(&pose["position"]), Vector3::from(lv), Vector3::from(la), vec3(&want["jerk"]), vec3(&want["snap"])];
        let angular = [Vector3::from(av), Vector3::from(aa), vec3(&want["angular_jerk"]), vec3(&want["angular_snap"])];
        plan.push(MotionSample::from_world_derivatives(s["t"].as_f64().unwrap(), &position, &rotation(&pose["orientation"]), &angular));
    }
    let lifted = Lifter::new(&ev, LiftOptions::default()).unwrap().lift_motions(&plan, None);
    for l in &lifted {
        assert!(l.ok(), "t = {}: {}", l.t, l.status);
    }
    let e = errors(&lifted, samples, &ev).unwrap();
    println!(
        "{} states: eval's rates within {e_eval:.1e} of Pinocchio's; lifted back: shape {:.1e} rad, rate {:.1e} rad/s, acceleration {:.1e} rad/s², base twist {:.1e}",
        samples.len(),
        e[0],
        e[1],
        e[2],
        e[3]
    );
    assert!(e_eval <= 1e-9, "eval's rates differ from Pinocchio's by {e_eval:e}");
    assert!(e[0] <= 1e-8 && e[1] <= 1e-6 && e[2] <= 1e-4 && e[3] <= 1e-6, "lifted back: {e:?}");
}

/// The shipped robots' solved maps: (name, elements, verdict), each solved once per test binary
/// (the round trip and the forward simulation share it).
static SOLVED: [(&str, usize, VerdictKind, OnceLock<String>); 2] = [
    ("spatial_aerial_manipulator_tilt_limited", 4, VerdictKind::Flat, OnceLock::new()),
    ("spatial_aerial_manipulator", 8, VerdictKind::FlatExcept, OnceLock::new()),
];

/// The solved map of a shipped robot (its verdict checked), through its JSON as a user gets it.
fn solved(name: &str) -> Evaluator {
    let (_, elements, verdict, map) = SOLVED.iter().find(|s| s.0 == name).unwrap_or_else(|| panic!("no solved robot {name}"));
    let json = map.get_or_init(|| {
        let urdf = std::fs::read_to_string(format!("robots/{name}.urdf")).unwrap();
        let mut problem = Problem::parse(&std::fs::read_to_string(format!("robots/{name}.yaml")).unwrap()).unwrap();
        problem.solver.elements = *elements;
        let bundle = geoflat::map::build_bundle(&urdf, &problem).unwrap();
        let section = geoflat::section::Solver::new(&bundle, &problem.solver).unwrap().solve(&mut |_| {}).unwrap();
        assert_eq!(section.verdict.verdict, *verdict, "{}", section.verdict.reason);
        geoflat::map::FlatOutputMap::new(&bundle, &problem, &urdf, section).to_json()
    });
    geoflat::map::FlatOutputMap::from_json(json).unwrap().evaluator().unwrap()
}

/// The round trip on solved maps: the shipped robots solved by the solver, flown by Pinocchio.
/// The flat output's jets come from the map's equivariance, y(q_world) = h · y(q_neutral) with h
/// taking the neutral configuration's arm link and COM to the simulated ones: y = (R_arm ψ(s),
/// COM + R_arm c(s)) with ψ(s) = R_armᵀ y.r and c(s) = R_armᵀ (y.t − COM) at the neutral base (the
/// map evaluated on the shape's jets), and R_arm, COM with their derivatives from the simulation.
/// The lift must give back the shape, its rates, the base twist and the inputs; a flat output off
/// the COM must fail.
fn solved_round_trip(name: &str) {
    let (urdf_path, yaml) = (format!("robots/{name}.urdf"), format!("robots/{name}.yaml"));
    let ev = solved(name);
    let Some(truth) = fly_with(&urdf_path, &yaml, "2", "50", "3") else { return };
    let m = &ev.bundle.model;
    let samples = truth["samples"].as_array().unwrap();
    let arm = m.link_index("arm_link").unwrap();
    let shape: Vec<(usize, usize)> = ["pan_joint", "tilt_joint"].iter().map(|n| m.coord_of_joint(n).unwrap()).map(|c| (c, m.velocity_index(c))).collect();
    let neutral = m.neutral();
    let flat: Vec<MotionSample> = samples
        .iter()
        .map(|s| {
            let world = arm_and_com(s);
            let mut qn: Vec<Jet4> = neutral.iter().map(|x| Jet4::constant(*x)).collect();
            let q = floats(&s["q"]);
            for &(c, v) in &shape {
                let d: Vec<f64> = [q[c]].into_iter().chain(["v", "a", "jerk", "snap"].iter().map(|k| floats(&s[*k])[v])).collect();
                qn[c] = Jet4::from_derivatives(&d);
            }
            let yn = ev.flat_output(&qn);
            let kin = m.kinematics(&qn);
            let (r_arm, com_n) = (kin.rot[arm], m.com(&kin));
            let psi = r_arm.transpose() * yn.r;
            let c = r_arm.transpose() * (yn.t - com_n);
            MotionSample { t: world.t, y: Motion { r: world.y.r * psi, t: world.y.t + world.y.r * c } }
        })
        .collect();
    // The flat output of the simulated state itself agrees with the jets' values.
    let s0 = &samples[samples.len() / 2];
    let y0 = ev.flat_output(&floats(&s0["q"]));
    let f0 = &flat[samples.len() / 2].y;
    assert!((y0.r - f0.r.map(|x| x.c[0])).amax() < 1e-9 && (y0.t - f0.t.map(|x| x.c[0])).amax() < 1e-9, "y(q) = {y0:?}, jets {f0:?}");
    // The lift has several roots per flat output (here pan + π with tilt mirrored, the same thrust
    // axis): seeded with the flight's first shape, as `geoflat lift --seed` is.
    let lifter = Lifter::new(&ev, LiftOptions::default()).unwrap();
    let lifted = lifter.lift_motions(&flat, Some(floats(&samples[0]["s"])));
    for l in &lifted {
        assert!(l.ok(), "t = {}: {}", l.t, l.status);
    }
    let e = errors(&lifted, samples, &ev).unwrap();
    println!(
        "solved map of {name}: shape {:.1e} rad, rate {:.1e} rad/s, acceleration {:.1e} rad/s², base twist {:.1e}, inputs {:.1e} (relative)",
        e[0], e[1], e[2], e[3], e[4]
    );
    assert!(e[0] <= 1e-8, "shape error {:e} rad", e[0]);
    assert!(e[1] <= 1e-6 && e[2] <= 1e-4, "shape rate error {:e} rad/s, acceleration {:e} rad/s²", e[1], e[2]);
    assert!(e[3] <= 1e-6, "base twist error {:e}", e[3]);
    assert!(e[4] <= 1e-5, "input error {:e} (relative)", e[4]);
    // The control: the same flat output with its origin 0.05 m off the COM (along its z) is not flat.
    let off: Vec<MotionSample> =
        flat.iter().map(|f| MotionSample { t: f.t, y: Motion { r: f.y.r, t: f.y.t + f.y.r * Vector3::new(0.0, 0.0, 0.05).map(Jet::constant) } }).collect();
    let control = lifter.lift_motions(&off, Some(floats(&samples[0]["s"])));
    let failed = control.iter().filter(|l| !l.ok()).count();
    let ec = errors(&control, samples, &ev);
    assert!(failed > 0 || ec.is_none_or(|e| e[0] > 1e-3 && e[4] > 1e-2), "the control lifted like a flat output: {ec:?}");
}

/// The tilt-limited robot (S = S¹ × [0.2, π − 0.2], verdict `flat`), solved at 4×4.
#[test]
fn a_solved_map_lifts_a_simulated_flight_of_the_tilt_limited_robot() {
    solved_round_trip("spatial_aerial_manipulator_tilt_limited");
}

/// The T² robot (verdict `flat_except`) solved at 8×8, the flight away from its singular set
/// (|sin tilt| ≥ 0.88 along it).
#[test]
fn a_solved_map_lifts_a_simulated_flight_of_the_torus_robot() {
    solved_round_trip("spatial_aerial_manipulator");
}

/// R_x, R_y or R_z (axis 0, 1, 2) of a jet angle.
fn rot_axis(axis: usize, a: Jet4) -> Matrix3<Jet4> {
    let (s, c) = a.sin_cos();
    let (o, z) = (Jet::constant(1.0), Jet::constant(0.0));
    match axis {
        0 => Matrix3::new(o, z, z, z, c, -s, z, s, c),
        1 => Matrix3::new(c, z, s, z, o, z, -s, z, c),
        _ => rot_z(a),
    }
}

/// A planned flat-output motion about y0 with exact jets (sums of sines): position
/// y0.t + (a_i sin(w_i t + φ_i))_i (m), orientation R_z(θ_z) R_y(θ_y) R_x(θ_x) y0.r with
/// θ_i = b_i sin(v_i t + ψ_i) (rad; rotations about the world axes).
fn planned_motion(t: f64, y0: &Motion<f64>) -> MotionSample {
    let tj = Jet4::variable(t, 1.0);
    let wave = |(amp, w, ph): (f64, f64, f64)| Jet::constant(amp) * (tj * Jet::constant(w) + Jet::constant(ph)).sin();
    let position = [(0.45, 2.1, 0.3), (0.3, 1.7, 1.1), (0.24, 2.6, 2.0)];
    let angle = [(0.45, 1.9, 0.7), (0.36, 2.3, 2.5), (1.2, 1.3, 0.1)];
    let r = rot_axis(2, wave(angle[2])) * rot_axis(1, wave(angle[1])) * rot_axis(0, wave(angle[0])) * y0.r.map(Jet::constant);
    MotionSample { t, y: Motion { r, t: y0.t.map(Jet::constant) + Vector3::from_fn(|i, _| wave(position[i])) } }
}

/// The angle (rad) of Aᵀ B, from both its sine and cosine (accurate at small angles).
fn rotation_angle(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let e = a.transpose() * b;
    let sin = Vector3::new(e[(2, 1)] - e[(1, 2)], e[(0, 2)] - e[(2, 0)], e[(1, 0)] - e[(0, 1)]).norm() / 2.0;
    sin.atan2((e.trace() - 1.0) / 2.0)
}

/// A lifted plan flown forward by Pinocchio (`spatial_truth.py replay`).
struct Forward {
    /// The largest deviation of the simulated flat output from the plan: position (m), orientation (rad).
    deviation: [f64; 2],
    /// The replay's Richardson estimate of its integration error (q in the chart, v; the 2 dt run
    /// takes every other lifted input).
    integration: f64,
    /// max |ABA(q, v, F u) − q̈| / max |q̈| over every tenth lifted sample: the lift's q̈ and
    /// inputs against Pinocchio's dynamics.
    aba: f64,
    /// The lifted shapes' range, [lower, upper] per shape coordinate (pan, tilt; rad).
    shape_range: [[f64; 2]; 2],
    /// The smallest regularity and |sin tilt| along the lifted plan.
    min_regularity: f64,
    min_sin_tilt: f64,
}

/// Plan a flat-output motion about the hover-like configuration with shape `s0` (the root at
/// (0, 0, 1), level), lift it at the RK4 stage times (a dt/2 grid), and fly the lifted plan forward
/// with Pinocchio from the lifted initial state under the lifted feed-forward inputs (times
/// `input_scale`; each step takes the inputs lifted at its start, midpoint and end: the exact
/// inputs at RK4's stage times, no interpolation). None when skipping.
fn fly_lifted_plan(name: &str, ev: &Evaluator, s0: [f64; 2], dt: f64, steps: usize, input_scale: f64) -> Option<Forward> {
    let m = &ev.bundle.model;
    let mut q0 = m.neutral();
    q0[2] = 1.0;
    for (n, s) in ["pan_joint", "tilt_joint"].iter().zip(s0) {
        q0[m.coord_of_joint(n).unwrap()] = s;
    }
    let y0 = ev.flat_output(&q0);
    let plan: Vec<MotionSample> = (0..=2 * steps).map(|k| planned_motion(k as f64 * 0.5 * dt, &y0)).collect();
    let lifted = Lifter::new(ev, LiftOptions::default()).unwrap().lift_motions(&plan, Some(s0.to_vec()));
    for l in &lifted {
        assert!(l.ok(), "{name}: t = {}: {}", l.t, l.status);
    }
    let states: Vec<&geoflat::lift::LiftedState> = lifted.iter().map(|l| l.state.as_ref().unwrap()).collect();
    let min_regularity = lifted.iter().filter_map(|l| l.regularity).fold(f64::INFINITY, f64::min);
    let min_sin_tilt = states.iter().map(|st| st.shape[1][0].sin().abs()).fold(f64::INFINITY, f64::min);
    let shape_range = [0, 1].map(|r| states.iter().map(|st| st.shape[r][0]).fold([f64::INFINITY, f64::NEG_INFINITY], |[a, b], x| [a.min(x), b.max(x)]));
    let inputs: Vec<Vec<f64>> = states.iter().map(|st| st.inputs.iter().map(|u| u * input_scale).collect()).collect();
    let check: Vec<Value> = states.iter().step_by(10).map(|st| serde_json::json!({"q": st.q, "v": st.qd, "a": st.qdd, "u": st.inputs})).collect();
    let request = serde_json::json!({"q0": states[0].q, "v0": states[0].qd, "dt": dt, "steps": steps, "u": inputs, "check": check});
    let (urdf_path, yaml) = (format!("robots/{name}.urdf"), format!("robots/{name}.yaml"));
    let sim = truth(&["replay", &urdf_path, &yaml], Some(&request))?;
    assert_eq!(floats_names(&sim["coordinates"]), (0..m.nq()).map(|c| m.coord_name(c).to_string()).collect::<Vec<_>>(), "coordinate order");
    let qs = sim["q"].as_array().unwrap();
    assert_eq!(qs.len(), steps + 1);
    let mut deviation = [0.0f64; 2];
    for (k, q) in qs.iter().enumerate() {
        let y = ev.flat_output(&floats(q));
        let p = &plan[2 * k].y;
        deviation[0] = deviation[0].max((y.t - p.t.map(|x| x.c[0])).norm());
        deviation[1] = deviation[1].max(rotation_angle(&p.r.map(|x| x.c[0]), &y.r));
    }
    let aba = sim["aba_residual"].as_f64().unwrap() / sim["aba_scale"].as_f64().unwrap();
    Some(Forward { deviation, integration: sim["integration_check"].as_f64().unwrap(), aba, shape_range, min_regularity, min_sin_tilt })
}

/// Issue 10: a smooth flat-output plan for a shipped robot's solved map, lifted by geoflat and
/// flown open loop by Pinocchio (ABA + RKMK4 on the URDF and YAML, independent of geoflat's
/// dynamics) for 1 s at dt = 1 ms, is followed: the simulated flat output stays within 1e-6 m and
/// 1e-6 rad of the plan (measured 3.0e-7 m, 3.6e-7 rad on the tilt-limited robot, 1.9e-7 m,
/// 1.6e-7 rad on the T² one; the lifted shape moves by 0.35 rad in pan and 0.7 rad in tilt).
/// The floor is the lift's accuracy, not RK4's: the deviation stays at 2–8e-7 for dt from 0.5 ms
/// to 10 ms, and the lift's Newton accepts s̈ within 1e-6 rad/s² (src/lift.rs `solve`; with that
/// rule tightened to 1e-10 the deviations are 1.6e-10 m, 8.8e-10 rad and 2.3e-9 m, 1.4e-8 rad).
/// The replay's Richardson estimate (printed) compares with a 2 dt run on every other lifted input,
/// so it also sees that sample-to-sample error. The lifted q̈ must agree with Pinocchio's ABA under
/// the lifted inputs (measured 1.4e-11, 3.2e-12 relative). A control with the lifted inputs 1 %
/// too large must leave the plan (by 4.8e-2 m).
fn forward_simulation_follows_the_plan(name: &str, s0: [f64; 2]) {
    let ev = solved(name);
    let (dt, steps) = (1e-3, 1000);
    let t0 = std::time::Instant::now();
    let Some(f) = fly_lifted_plan(name, &ev, s0, dt, steps, 1.0) else { return };
    let Some(c) = fly_lifted_plan(name, &ev, s0, dt, steps, 1.01) else { return };
    let [pan, tilt] = f.shape_range;
    println!(
        "{name}: the lifted plan flown by Pinocchio over {:.1} s (dt = {dt} s) stays within {:.1e} m and {:.1e} rad of it \
         (integration error {:.1e}; lifted q̈ within {:.1e} of ABA, relative; pan in [{:.2}, {:.2}], tilt in [{:.2}, {:.2}] rad, \
         min regularity {:.3}, min |sin tilt| {:.3}); inputs 1 % off: {:.1e} m, {:.1e} rad; {:.1} s",
        steps as f64 * dt,
        f.deviation[0],
        f.deviation[1],
        f.integration,
        f.aba,
        pan[0],
        pan[1],
        tilt[0],
        tilt[1],
        f.min_regularity,
        f.min_sin_tilt,
        c.deviation[0],
        c.deviation[1],
        t0.elapsed().as_secs_f64()
    );
    assert!(f.aba <= 1e-9, "{name}: the lifted accelerations differ from Pinocchio's ABA under the lifted inputs by {:e} (relative)", f.aba);
    assert!(f.deviation[0] <= 1e-6 && f.deviation[1] <= 1e-6, "{name}: the flown plan deviates by {:e} m, {:e} rad", f.deviation[0], f.deviation[1]);
    assert!(c.deviation[0] >= 1e-3, "{name}: the control (inputs 1 % off) stays within {:e} m of the plan", c.deviation[0]);
}

/// The tilt-limited robot (verdict `flat`, 4×4) about pan 0.5, tilt π/2.
#[test]
fn a_lifted_plan_of_the_tilt_limited_robot_flown_by_pinocchio_follows_it() {
    forward_simulation_follows_the_plan("spatial_aerial_manipulator_tilt_limited", [0.5, std::f64::consts::FRAC_PI_2]);
}

/// The T² robot (verdict `flat_except`, 8×8) about pan 0.5, tilt π/2 (|sin tilt| ≥ 0.88 along the
/// plan, away from the singular set).
#[test]
fn a_lifted_plan_of_the_torus_robot_flown_by_pinocchio_follows_it() {
    forward_simulation_follows_the_plan("spatial_aerial_manipulator", [0.5, std::f64::consts::FRAC_PI_2]);
}
