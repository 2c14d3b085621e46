//! Mass matrix (CRBA) and inverse dynamics (RNEA) equal Pinocchio's to 1e-10 relative (shipped URDFs and random trees). Needs a
//! Python with `pin` (GEOFLAT_PYTHON, set by .ci/test); without one the test fails unless
//! GEOFLAT_SKIP_PINOCCHIO=1 says to skip it.
mod common;
use std::process::Command;

#[test]
fn mass_matrix_matches_pinocchio() {
    let Ok(py) = std::env::var("GEOFLAT_PYTHON") else {
        if std::env::var("GEOFLAT_SKIP_PINOCCHIO").as_deref() == Ok("1") {
            eprintln!("skipped: GEOFLAT_SKIP_PINOCCHIO=1");
            return;
        }
        panic!("GEOFLAT_PYTHON (a Python with `pin`) is not set: run `bash .ci/setup` and the README's test command");
    };
    let work = std::env::temp_dir().join(format!("geoflat-pin-{}", std::process::id()));
    std::fs::create_dir_all(&work).unwrap();
    let out = Command::new(py).args(["tests/pinocchio_check.py", env!("CARGO_BIN_EXE_geoflat"), work.to_str().unwrap()]).output().expect("python");
    println!("{}", String::from_utf8_lossy(&out.stdout));
    assert!(out.status.success(), "{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
}

/// Kinematics (every link's world pose), CRBA and RNEA of models with a spatial free-flyer (one
/// floating joint, q = (x, y, z, qx, qy, qz, qw), v = (linear, angular) in the body frame) equal
/// Pinocchio's with a JointModelFreeFlyer root, to 1e-10 relative, on random 3-D trees; and
/// `Model::integrate` / `difference` against `pin.integrate` / `pin.difference`.
#[test]
fn floating_base_matches_pinocchio() {
    use geoflat::model::JointKind;
    use nalgebra::{Quaternion, UnitQuaternion, Vector3};
    use serde_json::json;
    let Ok(py) = std::env::var("GEOFLAT_PYTHON") else {
        if std::env::var("GEOFLAT_SKIP_PINOCCHIO").as_deref() == Ok("1") {
            eprintln!("skipped: GEOFLAT_SKIP_PINOCCHIO=1");
            return;
        }
        panic!("GEOFLAT_PYTHON (a Python with `pin`) is not set: run `bash .ci/setup` and the README's test command");
    };
    let work = std::env::temp_dir().join(format!("geoflat-pin-floating-{}", std::process::id()));
    std::fs::create_dir_all(&work).unwrap();
    let mut rng = common::Lcg(3);
    let g = Vector3::new(0.0, 0.0, -9.81);
    let mut robots = Vec::new();
    let mut files: Vec<(String, String)> = (0..6).map(|t| (format!("floating_{t}.urdf"), common::spatial_tree(&mut rng, 2 + t))).collect();
    for robot in ["planar_aerial_manipulator", "spatial_aerial_manipulator", "spatial_aerial_manipulator_tilt_limited"] {
        files.push((format!("{robot}.urdf"), std::fs::read_to_string(format!("robots/{robot}.urdf")).unwrap()));
    }
    for (name, urdf) in &files {
        let path = work.join(name);
        std::fs::write(&path, urdf).unwrap();
        let m = geoflat::io::urdf::read_spatial(urdf).unwrap().model;
        assert_eq!(m.joints[0].kind, JointKind::Floating);
        assert_eq!((m.nq(), m.nv()), (m.nv() + 1, m.joints.iter().map(|j| j.nv).sum()));
        let joints: Vec<_> =
            m.joints.iter().filter(|j| j.nq > 0).map(|j| json!({"name": j.name, "kind": j.kind.name(), "idx_q": j.idx_q, "idx_v": j.idx_v})).collect();
        let mut cases = Vec::new();
        for _ in 0..8 {
            let mut q: Vec<f64> = (0..m.nq()).map(|_| 2.0 * rng.next()).collect();
            let u = UnitQuaternion::new_normalize(Quaternion::new(rng.next(), rng.next(), rng.next(), rng.next()));
            q[3..7].copy_from_slice(&[u.i, u.j, u.k, u.w]);
            let v: Vec<f64> = (0..m.nv()).map(|_| 2.0 * rng.next()).collect();
            let a: Vec<f64> = (0..m.nv()).map(|_| 2.0 * rng.next()).collect();
            let mut d = m.kinematics(&q);
            let mm = m.mass_matrix(&mut d);
            let tau = m.inverse_dynamics(&mut d, &v, &a, &g);
            let poses: serde_json::Map<String, serde_json::Value> = m
                .links
                .iter()
                .enumerate()
                .skip(1)
                .map(|(li, l)| (l.name.clone(), json!({"R": d.rot[li].transpose().as_slice(), "p": d.pos[li].as_slice()})))
                .collect();
            let rows: Vec<Vec<f64>> = (0..m.nv()).map(|i| mm.row(i).iter().copied().collect()).collect();
            // The configuration manifold: q ⊕ dv and q1 ⊖ q (rotations between them below π).
            let dv: Vec<f64> = (0..m.nv()).map(|_| 0.8 * rng.next()).collect();
            let q1 = m.integrate(&q, &(0..m.nv()).map(|_| 0.8 * rng.next()).collect::<Vec<f64>>());
            let (moved, between) = (m.integrate(&q, &dv), m.difference(&q, &q1));
            let back = m.difference(&q, &moved);
            assert!(back.iter().zip(&dv).all(|(a, b)| (a - b).abs() < 1e-12), "difference(q, integrate(q, v)) = v: {back:?} vs {dv:?}");
            let integrate = json!({"dv": dv, "q": moved, "q1": q1, "difference": between});
            cases.push(json!({"q": q, "v": v, "a": a, "M": rows, "tau": tau.as_slice(), "poses": poses, "integrate": integrate}));
        }
        robots.push(json!({"urdf": path.to_str().unwrap(), "joints": joints, "cases": cases}));
    }
    let input = work.join("floating.json");
    std::fs::write(&input, serde_json::to_string(&robots).unwrap()).unwrap();
    let out = Command::new(py).args(["tests/pinocchio_check.py", "--floating", input.to_str().unwrap()]).output().expect("python");
    println!("{}", String::from_utf8_lossy(&out.stdout));
    assert!(out.status.success(), "{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
}
