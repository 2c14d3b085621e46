//! The independent truth for spatial robots (tests/spatial_truth.py: Pinocchio from PyPI on the
//! shipped URDFs) against what geoflat has today: the COM table against `Model::com` and the link
//! poses, a simulated flight's τ = M a + h (`geoflat mass-matrix --spatial-free-flyer`) against
//! the YAML's actuators F u, and the truth's Δ (rank 3, the translations) in geoflat's metric.
//! Needs a Python with `pin` (GEOFLAT_PYTHON, set by .ci/test); without one the tests fail unless
//! GEOFLAT_SKIP_PINOCCHIO=1 says to skip them.
use geoflat::model::{Data, Model};
use nalgebra::{DMatrix, DVector, Matrix3, Quaternion, UnitQuaternion, Vector3};
use serde_json::Value;
use std::io::Write;
use std::process::{Command, Stdio};

const ROBOTS: [&str; 2] = ["spatial_aerial_manipulator", "spatial_aerial_manipulator_tilt_limited"];

/// `spatial_truth.py ARGS` as JSON, or None (with a message) when skipping is asked for.
fn truth(args: &[&str]) -> Option<Value> {
    let Ok(py) = std::env::var("GEOFLAT_PYTHON") else {
        if std::env::var("GEOFLAT_SKIP_PINOCCHIO").as_deref() == Ok("1") {
            eprintln!("skipped: GEOFLAT_SKIP_PINOCCHIO=1 (no Python with `pin`)");
            return None;
        }
        panic!("GEOFLAT_PYTHON (a Python with `pin`) is not set: run `bash .ci/setup` and the README's test command");
    };
    let t = std::time::Instant::now();
    let out = Command::new(py).arg("tests/spatial_truth.py").args(args).output().expect("python");
    assert!(out.status.success(), "spatial_truth.py {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    println!("spatial_truth.py {} {}: {:.1} s", args[0], args[1], t.elapsed().as_secs_f64());
    Some(serde_json::from_slice(&out.stdout).expect("JSON"))
}

fn model(robot: &str) -> Model {
    model_file(&format!("robots/{robot}.urdf"))
}

fn model_file(path: &str) -> Model {
    geoflat::io::urdf::read_spatial(&std::fs::read_to_string(path).unwrap()).unwrap().model
}

fn vec3(v: &Value) -> Vector3<f64> {
    Vector3::new(v[0].as_f64().unwrap(), v[1].as_f64().unwrap(), v[2].as_f64().unwrap())
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap_or_else(|| panic!("not an array: {v}")).iter().map(|x| x.as_f64().unwrap()).collect()
}

/// geoflat's q for a root pose (position, quaternion x y z w) and the shape joints' values.
fn configuration(m: &Model, p: &[f64], quat: &[f64], joints: &[&str], s: &[f64]) -> Vec<f64> {
    let mut q = vec![0.0; m.nq()];
    q[..3].copy_from_slice(p);
    q[3..7].copy_from_slice(quat);
    for (name, x) in joints.iter().zip(s) {
        q[m.coord_of_joint(name).unwrap_or_else(|| panic!("no joint {name}"))] = *x;
    }
    q
}

fn link_frame(m: &Model, d: &Data<f64>, link: &str) -> (Matrix3<f64>, Vector3<f64>) {
    let li = m.link_index(link).unwrap_or_else(|| panic!("no link {link}"));
    (d.rot[li], d.pos[li])
}

/// The COM table (root at the identity) against `Model::com` with the root at a generic pose,
/// expressed in every link's frame: the system COM within 1e-12 m, the total mass within 1e-12 kg.
#[test]
fn com_table_equals_model_com_in_every_link_frame() {
    for robot in ROBOTS {
        let Some(t) = truth(&["com", &format!("robots/{robot}.urdf"), "--grid", "12"]) else { return };
        let m = model(robot);
        assert!((t["total_mass"].as_f64().unwrap() - m.total_mass()).abs() < 1e-12, "{robot}: total mass {} vs {}", t["total_mass"], m.total_mass());
        let joints: Vec<&str> = t["shape_joints"].as_array().unwrap().iter().map(|j| j.as_str().unwrap()).collect();
        let points = t["points"].as_array().unwrap();
        assert_eq!(points.len(), 144);
        let quat = UnitQuaternion::new_normalize(Quaternion::new(0.8, -0.3, 0.2, 0.5));
        let mut worst = 0.0f64;
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for p in points {
            let s = floats(&p["s"]);
            let q = configuration(&m, &[1.0, -2.0, 0.5], &[quat.i, quat.j, quat.k, quat.w], &joints, &s);
            let d = m.kinematics(&q);
            let c = m.com(&d);
            for (link, want) in p["com"].as_object().unwrap() {
                let (r, o) = link_frame(&m, &d, link);
                worst = worst.max((r.transpose() * (c - o) - vec3(want)).amax());
            }
            let offset = vec3(&p["com"]["base_link"]).norm();
            (lo, hi) = (lo.min(offset), hi.max(offset));
        }
        println!("{robot}: COM in every link frame: max difference {worst:.1e} m; |COM - base_link origin| in [{lo:.4}, {hi:.4}] m");
        assert!(worst < 1e-12, "{robot}: COM differs from the truth by {worst:e} m");
    }
}

/// Δ from the truth at every grid point: rank 3 with σ₃/σ₄ ≥ 1e6, the chart and the frame
/// computations agreeing, Δ = the world translations; its basis is orthonormal in geoflat's mass
/// matrix and contains the translations of geoflat's model (so the truth's velocity convention is
/// geoflat's); geoflat's `Bundle::geometry` has the same rank and K = Σ PᵢᵀPᵢ within 1e-9.
#[test]
fn delta_has_rank_three_and_is_the_translations() {
    for robot in ROBOTS {
        let (urdf, yaml) = (format!("robots/{robot}.urdf"), format!("robots/{robot}.yaml"));
        let Some(t) = truth(&["rank", &urdf, &yaml, "--grid", "8"]) else { return };
        let m = model(robot);
        let joints: Vec<&str> = t["shape_joints"].as_array().unwrap().iter().map(|j| j.as_str().unwrap()).collect();
        let names: Vec<&str> = t["velocities"].as_array().unwrap().iter().map(|j| j.as_str().unwrap()).collect();
        let perm: Vec<usize> = names
            .iter()
            .map(|n| {
                if let Some(j) = m.joint_index(n) {
                    m.joints[j].idx_v
                } else {
                    ["vx", "vy", "vz", "wx", "wy", "wz"].iter().position(|c| n.ends_with(c)).unwrap()
                }
            })
            .collect();
        let (p, quat) = (floats(&t["base_pose"]["position"]), floats(&t["base_pose"]["orientation"]));
        let rot = UnitQuaternion::new_normalize(Quaternion::new(quat[3], quat[0], quat[1], quat[2])).to_rotation_matrix().into_inner();
        let bundle = geoflat::map::build_bundle(
            &std::fs::read_to_string(&urdf).unwrap(),
            &geoflat::problem::Problem::parse(&std::fs::read_to_string(&yaml).unwrap()).unwrap(),
        )
        .unwrap();
        let base = bundle.model.link_index("base_link").unwrap();
        let mut min_gap = f64::INFINITY;
        let (mut worst_orth, mut worst_trans, mut worst_k) = (0.0f64, 0.0f64, 0.0f64);
        for pt in t["points"].as_array().unwrap() {
            assert_eq!((pt["rank_F"].as_u64(), pt["dim_UQ"].as_u64()), (Some(6), Some(2)), "{robot}: {}", pt["s"]);
            assert_eq!((pt["rank"].as_u64(), pt["rank_frame"].as_u64()), (Some(3), Some(3)), "{robot}: rank Δ at {}: {}", pt["s"], pt["sigma"]);
            let gap = pt["gaps"][2].as_f64().unwrap_or(f64::INFINITY);
            min_gap = min_gap.min(gap);
            assert!(pt["chart_vs_frame"].as_f64().unwrap() < 1e-8, "{robot}: {}", pt["chart_vs_frame"]);
            assert!(pt["translation_residual"].as_f64().unwrap() < 1e-8, "{robot}: {}", pt["translation_residual"]);
            let q = configuration(&m, &p, &quat, &joints, &floats(&pt["s"]));
            let mm = m.mass_matrix(&mut m.kinematics(&q));
            // the basis in geoflat's velocity order
            let rows = pt["basis"].as_array().unwrap();
            let mut b = DMatrix::zeros(m.nv(), 3);
            for (i, row) in rows.iter().enumerate() {
                for (k, x) in floats(row).iter().enumerate() {
                    b[(perm[i], k)] = *x;
                }
            }
            worst_orth = worst_orth.max((b.transpose() * &mm * &b - DMatrix::identity(3, 3)).amax());
            // a world translation e_i: body-frame linear velocity Rᵀ e_i
            for i in 0..3 {
                let mut tr = DVector::zeros(m.nv());
                tr.rows_mut(0, 3).copy_from(&rot.transpose().column(i));
                let inside = &b * (b.transpose() * &mm * &tr);
                worst_trans = worst_trans.max((inside - &tr).amax() / tr.amax());
            }
            // geoflat's Δ (Bundle::geometry, base_link's trivialization): the same rank and
            // K = Tᵀ (M D)(M D)ᵀ T. In body-frame velocity components Δ does not depend on the
            // root's pose (M, F and the frame's connection are SE(3)-invariant), so D serves at q0(s).
            let geo = bundle.geometry(&floats(&pt["s"]), base);
            assert_eq!(geo.rank_delta, 3, "{robot}: geoflat's rank Δ at {}", pt["s"]);
            let m0 = bundle.model.mass_matrix(&mut bundle.model.kinematics(&geo.q));
            let md = &m0 * &b;
            let want = geo.t.transpose() * (&md * md.transpose()) * &geo.t;
            worst_k = worst_k.max((&geo.k - &want).amax() / want.amax());
        }
        println!(
            "{robot}: rank Δ = 3 at all 64 points, min σ₃/σ₄ = {min_gap:.2e}; in geoflat's M: basis orthonormal within {worst_orth:.1e}, translations inside within {worst_trans:.1e}; geoflat's K within {worst_k:.1e} (relative)"
        );
        assert!(min_gap >= 1e6, "{robot}: σ₃/σ₄ = {min_gap:e}");
        assert!(worst_orth < 1e-9 && worst_trans < 1e-9, "{robot}: {worst_orth:e} {worst_trans:e}");
        assert!(worst_k < 1e-9, "{robot}: geoflat's K differs from the truth's by {worst_k:e}");
    }
}

/// A control: without the yaw torque (rank F = 5, dim UQ = 3) Δ is larger than the translations
/// (rank 6 to 8 over S), and the chart and frame computations still agree.
#[test]
fn delta_without_the_yaw_torque_is_larger() {
    let work = std::env::temp_dir().join(format!("geoflat-spatial-truth-noyaw-{}", std::process::id()));
    std::fs::create_dir_all(&work).unwrap();
    let yaml = work.join("no_yaw.yaml");
    let shipped = std::fs::read_to_string("robots/spatial_aerial_manipulator.yaml").unwrap();
    let fewer = shipped.replace("axes: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]", "axes: [[1, 0, 0], [0, 1, 0]]");
    assert_ne!(fewer, shipped);
    std::fs::write(&yaml, fewer).unwrap();
    let Some(t) = truth(&["rank", "robots/spatial_aerial_manipulator.urdf", yaml.to_str().unwrap(), "--grid", "6"]) else { return };
    for pt in t["points"].as_array().unwrap() {
        assert_eq!((pt["rank_F"].as_u64(), pt["dim_UQ"].as_u64()), (Some(5), Some(3)), "{}", pt["s"]);
        let rank = pt["rank"].as_u64().unwrap();
        assert!(rank >= 6 && pt["rank_frame"].as_u64() == Some(rank), "rank Δ at {}: {}", pt["s"], pt["sigma"]);
        assert!(pt["chart_vs_frame"].as_f64().unwrap() < 1e-8, "{}", pt["chart_vs_frame"]);
    }
    println!("without the yaw torque: rank Δ in [{}, {}]", t["summary"]["rank_min"], t["summary"]["rank_max"]);
}

/// The YAML's input matrix F(q) (nv x inputs) built from geoflat's model: a force along d at point
/// p of a link is Jₚᵀ (R d) with Jₚ the world point Jacobian, a torque about a is J_ωᵀ (R a), an
/// effort the joint's unit vector.
fn input_matrix(m: &Model, d: &Data<f64>, problem: &geoflat::problem::Problem) -> DMatrix<f64> {
    use geoflat::problem::ActuatorKind;
    let mut cols: Vec<DVector<f64>> = Vec::new();
    for a in &problem.actuators {
        match a.kind().unwrap() {
            ActuatorKind::Force(f) => {
                let li = m.link_index(&f.link).unwrap();
                let jp = m.point_jacobian(d, li, &Vector3::from(f.point));
                cols.extend(f.directions.iter().map(|dir| jp.transpose() * (d.rot[li] * Vector3::from(*dir))));
            }
            ActuatorKind::Torque(t) => {
                let li = m.link_index(&t.link).unwrap();
                let jw = m.angular_jacobian(d, li);
                cols.extend(t.axes.iter().map(|ax| jw.transpose() * (d.rot[li] * Vector3::from(*ax))));
            }
            ActuatorKind::Joint(j) => {
                let mut e = DVector::zeros(m.nv());
                e[m.joints[m.joint_index(j).unwrap()].idx_v] = 1.0;
                cols.push(e);
            }
        }
    }
    DMatrix::from_columns(&cols)
}

/// A flight simulated by the truth (Pinocchio ABA + RK4): along it geoflat's M equals Pinocchio's,
/// and geoflat's inverse dynamics τ(q, v, a) (`geoflat mass-matrix`) equals the truth's F(q) u and
/// the F(q) u of the YAML's actuators (thrust, body torques, joint efforts) built from geoflat's
/// Jacobians: this checks the simulator and the input convention the lift will use (forces and
/// axes in the link frame, v with the root's velocities in its frame); geoflat's COM and link
/// poses equal the flight's, and so does `Bundle::input_matrix` (F u); the flight stays where the lift is
/// regular (|sin tilt| ≥ 0.5) and moves the shape (pan over ≥ 1.5 rad, tilt over ≥ 0.5 rad). A third
/// flight has the thrust off the origin and tilted torque axes, so that the point and axis
/// conventions are exercised; a fourth has the robot written with a floating root joint.
#[test]
fn flight_inverse_dynamics_equals_the_actuators() {
    let work = std::env::temp_dir().join(format!("geoflat-spatial-truth-{}", std::process::id()));
    std::fs::create_dir_all(&work).unwrap();
    let offset = work.join("offset_thrust.yaml");
    let shipped = std::fs::read_to_string("robots/spatial_aerial_manipulator.yaml").unwrap();
    let moved = shipped
        .replace("point: [0, 0, 0]", "point: [0.03, -0.02, 0.01]")
        .replace("axes: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]", "axes: [[1, 0, 0], [0, 0.8, 0.6], [0, -0.6, 0.8]]");
    assert_ne!(moved, shipped);
    std::fs::write(&offset, moved).unwrap();
    // the same robot written with a floating root joint from `world`
    let floating = work.join("floating_root.urdf");
    let urdf = std::fs::read_to_string("robots/spatial_aerial_manipulator.urdf").unwrap();
    let root = urdf.replacen(
        "<link name=\"base_link\">",
        "<link name=\"world\"/><joint name=\"base_joint\" type=\"floating\"><parent link=\"world\"/><child link=\"base_link\"/></joint><link name=\"base_link\">",
        1,
    );
    assert_ne!(root, urdf);
    std::fs::write(&floating, root).unwrap();
    let shipped = |robot: &str| (format!("robots/{robot}.urdf"), format!("robots/{robot}.yaml"));
    let cases = [
        (shipped(ROBOTS[0]), "0"),
        (shipped(ROBOTS[1]), "1"),
        ((shipped(ROBOTS[0]).0, offset.to_str().unwrap().to_string()), "2"),
        ((floating.to_str().unwrap().to_string(), shipped(ROBOTS[0]).1), "3"),
    ];
    for ((urdf, yaml), seed) in &cases {
        let robot = urdf.rsplit('/').next().unwrap();
        let Some(t) = truth(&["fly", urdf, yaml, "--seconds", "2", "--rate", "50", "--seed", seed]) else { return };
        let robot = format!("{robot}, {} (seed {seed})", yaml.rsplit('/').next().unwrap());
        assert_eq!(floats(&t["gravity"]), [0.0, 0.0, -9.81], "geoflat mass-matrix uses gravity -9.81 z");
        assert!(t["integration_check"].as_f64().unwrap() < 1e-8, "{}", t["integration_check"]);
        let samples = t["samples"].as_array().unwrap();
        assert_eq!(samples.len(), 101);
        let mut child = Command::new(env!("CARGO_BIN_EXE_geoflat"))
            .args(["mass-matrix", urdf, "--spatial-free-flyer"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut input = String::new();
        for s in samples {
            input += &format!("{}\n", serde_json::json!({"q": s["q"], "qd": s["v"], "qdd": s["a"]}));
        }
        child.stdin.take().unwrap().write_all(input.as_bytes()).unwrap();
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success());
        let lines: Vec<Value> = String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        assert_eq!(lines[0]["coordinates"], t["coordinates"], "coordinate order");
        assert_eq!(lines[0]["velocities"], t["velocities"], "velocity order");
        let m = model_file(urdf);
        let problem = geoflat::problem::Problem::parse(&std::fs::read_to_string(yaml).unwrap()).unwrap();
        let bundle = geoflat::map::build_bundle(&std::fs::read_to_string(urdf).unwrap(), &problem).unwrap_or_else(|e| panic!("{robot}: {e}"));
        let mut worst_bundle = 0.0f64;
        let (mut worst_m, mut worst_tau, mut worst_pose, mut worst_f) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let (mut tilt_lo, mut tilt_hi, mut pan_lo, mut pan_hi, mut sin_min) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY, 1.0f64);
        for (s, g) in samples.iter().zip(&lines[1..]) {
            assert!(g.get("error").is_none(), "{g}");
            let (mp, mg) = (s["M"].as_array().unwrap(), g["M"].as_array().unwrap());
            let scale = mp.iter().flat_map(floats).fold(0.0f64, |a, x| a.max(x.abs()));
            for (rp, rg) in mp.iter().zip(mg) {
                for (x, y) in floats(rp).iter().zip(floats(rg)) {
                    worst_m = worst_m.max((x - y).abs() / scale);
                }
            }
            let (tau_f, tau_g) = (floats(&s["tau"]), floats(&g["tau"]));
            let scale = tau_f.iter().fold(1.0f64, |a, x| a.max(x.abs()));
            worst_tau = worst_tau.max(tau_f.iter().zip(&tau_g).fold(0.0f64, |a, (x, y)| a.max((x - y).abs())) / scale);
            let q = floats(&s["q"]);
            let d = m.kinematics(&q);
            let u = floats(&s["u"]);
            assert_eq!(u.len(), t["inputs"].as_array().unwrap().len());
            let u = DVector::from_vec(u);
            let fu = input_matrix(&m, &d, &problem) * &u;
            let fb = bundle.input_matrix(&q) * &u;
            worst_bundle = worst_bundle.max(fb.iter().zip(&tau_f).fold(0.0f64, |a, (x, y)| a.max((x - y).abs())) / scale);
            worst_f = worst_f.max(fu.iter().zip(&tau_g).fold(0.0f64, |a, (x, y)| a.max((x - y).abs())) / scale);
            worst_pose = worst_pose.max((m.com(&d) - vec3(&s["com"]["position"])).amax());
            for (link, pose) in s["links"].as_object().unwrap() {
                let (r, o) = link_frame(&m, &d, link);
                let qt = floats(&pose["orientation"]);
                let want = UnitQuaternion::new_normalize(Quaternion::new(qt[3], qt[0], qt[1], qt[2])).to_rotation_matrix().into_inner();
                worst_pose = worst_pose.max((o - vec3(&pose["position"])).amax()).max((r - want).amax());
            }
            let sh = floats(&s["s"]);
            (pan_lo, pan_hi, tilt_lo, tilt_hi) = (pan_lo.min(sh[0]), pan_hi.max(sh[0]), tilt_lo.min(sh[1]), tilt_hi.max(sh[1]));
            sin_min = sin_min.min(sh[1].sin().abs());
        }
        println!(
            "{robot}: {} samples, max relative difference M {worst_m:.1e}, τ - F u {worst_tau:.1e} (the truth's F), {worst_f:.1e} (geoflat's Jacobians), {worst_bundle:.1e} (Bundle::input_matrix); COM and poses {worst_pose:.1e}; pan [{pan_lo:.2}, {pan_hi:.2}], tilt [{tilt_lo:.2}, {tilt_hi:.2}] rad",
            samples.len()
        );
        assert!(
            worst_m < 1e-10 && worst_tau < 1e-10 && worst_f < 1e-10 && worst_pose < 1e-12,
            "{robot}: M {worst_m:e}, tau {worst_tau:e} / {worst_f:e}, poses {worst_pose:e}"
        );
        assert!(sin_min >= 0.5 && pan_hi - pan_lo >= 1.5 && tilt_hi - tilt_lo >= 0.5, "{robot}: the flight leaves the regular region or hardly moves");
    }
}

/// The flight's derivatives are those of one smooth motion: at 1 kHz over 0.1 s (the smooth start,
/// where they are largest), 4th-order central differences of the samples give, within 1e-6 of each
/// quantity's largest value (measured: 1e-8 or better, the differences' own truncation): v from
/// q by geoflat's `Model::difference` (so v is geoflat's body-frame velocity), a from v, jerk from
/// a, snap from jerk; the COM's velocity to snap; every link's world angular velocity from its
/// orientations, and its angular acceleration to snap. Newton: m c̈ = thrust · (world thrust axis)
/// + m g within 1e-12.
#[test]
fn flight_derivatives_are_those_of_one_motion() {
    let Some(t) = truth(&["fly", "robots/spatial_aerial_manipulator.urdf", "robots/spatial_aerial_manipulator.yaml", "--seconds", "0.1", "--rate", "1000"])
    else {
        return;
    };
    let m = model(ROBOTS[0]);
    let samples = t["samples"].as_array().unwrap();
    let h = 1e-3;
    // 4th-order central difference at sample k of the vectors y(k + j) (j = ±1, ±2)
    let diff = |y: &dyn Fn(usize, i64) -> DVector<f64>, k: usize| (8.0 * (y(k, 1) - y(k, -1)) - (y(k, 2) - y(k, -2))) / (12.0 * h);
    let at = |k: usize, j: i64| &samples[(k as i64 + j) as usize];
    let field = |path: &[&str]| {
        let path: Vec<String> = path.iter().map(|s| s.to_string()).collect();
        move |s: &Value| DVector::from_vec(floats(path.iter().fold(s, |v, p| &v[p.as_str()])))
    };
    type Extract = Box<dyn Fn(&Value) -> DVector<f64>>;
    let mut pairs: Vec<(String, Extract, Extract)> = vec![
        ("a from v".into(), Box::new(field(&["v"])), Box::new(field(&["a"]))),
        ("jerk from a".into(), Box::new(field(&["a"])), Box::new(field(&["jerk"]))),
        ("snap from jerk".into(), Box::new(field(&["jerk"])), Box::new(field(&["snap"]))),
    ];
    for (x, y) in [("position", "velocity"), ("velocity", "acceleration"), ("acceleration", "jerk"), ("jerk", "snap")] {
        pairs.push((format!("COM {y}"), Box::new(field(&["com", x])), Box::new(field(&["com", y]))));
    }
    for link in t["samples"][0]["links"].as_object().unwrap().keys() {
        for (x, y) in [("angular_velocity", "angular_acceleration"), ("angular_acceleration", "angular_jerk"), ("angular_jerk", "angular_snap")] {
            pairs.push((format!("{link} {y}"), Box::new(field(&["links", link, x])), Box::new(field(&["links", link, y]))));
        }
    }
    let mut report = Vec::new();
    let mut check = |name: &str, y: &dyn Fn(usize, i64) -> DVector<f64>, want: &dyn Fn(usize) -> DVector<f64>| {
        let (mut err, mut scale) = (0.0f64, 0.0f64);
        for k in 2..samples.len() - 2 {
            let w = want(k);
            err = err.max((diff(y, k) - &w).amax());
            scale = scale.max(w.amax());
        }
        report.push(format!("{name} {:.0e}", err / scale));
        assert!(err <= 1e-6 * scale, "{name}: differences of the samples differ by {err:e} (largest value {scale:e})");
    };
    for (name, x, y) in &pairs {
        check(name, &|k, j| x(at(k, j)), &|k| y(&samples[k]));
    }
    let q = |k: usize| floats(&samples[k]["q"]);
    check("v from q", &|k, j| DVector::from_vec(m.difference(&q(k), &q((k as i64 + j) as usize))), &|k| field(&["v"])(&samples[k]));
    for link in t["samples"][0]["links"].as_object().unwrap().keys() {
        let rot = |k: usize| {
            let o = floats(&samples[k]["links"][link]["orientation"]);
            UnitQuaternion::new_normalize(Quaternion::new(o[3], o[0], o[1], o[2]))
        };
        let log = |k: usize, j: i64| {
            let w = (rot((k as i64 + j) as usize) * rot(k).inverse()).scaled_axis();
            DVector::from_column_slice(w.as_slice())
        };
        check(&format!("{link} angular_velocity"), &log, &|k| field(&["links", link, "angular_velocity"])(&samples[k]));
    }
    println!("relative differences: {}", report.join(", "));
    let (mass, g) = (t["total_mass"].as_f64().unwrap(), Vector3::new(0.0, 0.0, -9.81));
    for s in samples {
        let o = floats(&s["links"]["base_link"]["orientation"]);
        let r = UnitQuaternion::new_normalize(Quaternion::new(o[3], o[0], o[1], o[2]));
        let thrust = r * Vector3::z() * floats(&s["u"])[0];
        let newton = vec3(&s["com"]["acceleration"]) * mass - thrust - g * mass;
        assert!(newton.amax() < 1e-12, "m c'' - thrust - m g = {newton:?}");
    }
}
