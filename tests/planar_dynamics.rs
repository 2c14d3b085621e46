//! The planar fast path against the general 3-D code (which is checked against Pinocchio):
//! link poses, input matrices, and inverse dynamics along a motion jet versus the recursive
//! Newton–Euler algorithm at (q, q̇, q̈) and on the same jets.
mod common;
use common::*;
use geoflat::jet::Jet;
use geoflat::map::build_bundle;
use geoflat::model::planar::kernel_vector;
use geoflat::model::urdf::{FreeFlyer, parse};
use geoflat::problem::Problem;

/// A random planar tree: revolute joints about ±y and prismatic joints in the x–z plane, offsets
/// and fixed rotations in the plane, a planar free-flyer base.
fn planar_tree(rng: &mut Lcg, n: usize) -> String {
    let mut links = vec![r#"<link name="base_link"><inertial><origin xyz="0.05 0 -0.02"/><mass value="1.2"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.02"/></inertial></link>"#.to_string()];
    let mut joints = Vec::new();
    for i in 0..n {
        let parent = if i == 0 { "base_link".to_string() } else { format!("l{}", (rng.next().abs() * i as f64) as usize) };
        let (kind, axis) = if rng.next() > -0.3 { ("continuous", if rng.next() > 0.0 { "0 1 0" } else { "0 -1 0" }) } else { ("prismatic", "0.6 0 0.8") };
        let lim = if kind == "prismatic" { r#"<limit lower="-1" upper="1" effort="1" velocity="1"/>"# } else { "" };
        links.push(format!(
            r#"<link name="l{i}"><inertial><origin xyz="{} 0 {}"/><mass value="{}"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="{}" iyz="0" izz="0.02"/></inertial></link>"#,
            0.2 * rng.next(), 0.2 * rng.next(), 0.6 + 0.5 * rng.next(), 0.02 + 0.01 * rng.next()
        ));
        joints.push(format!(
            r#"<joint name="j{i}" type="{kind}"><parent link="{parent}"/><child link="l{i}"/><origin xyz="{} 0 {}" rpy="0 {} 0"/><axis xyz="{axis}"/>{lim}</joint>"#,
            0.3 * rng.next(), 0.3 * rng.next(), rng.next()
        ));
    }
    format!("<robot name=\"planar_tree\">{}{}</robot>", links.join(""), joints.join(""))
}

#[test]
fn planar_path_equals_the_general_dynamics() {
    let mut rng = Lcg(21);
    let mut cases: Vec<(String, String)> = vec![
        (std::fs::read_to_string("robots/planar_rocket.urdf").unwrap(), std::fs::read_to_string("robots/planar_rocket.yaml").unwrap()),
        (std::fs::read_to_string("robots/planar_aerial_manipulator.urdf").unwrap(), std::fs::read_to_string("robots/planar_aerial_manipulator.yaml").unwrap()),
    ];
    for _ in 0..4 {
        // Only the model and inputs are used here: a problem with thrust and torque on the base
        // and an effort on the first joint (its flatness is irrelevant).
        let problem = "base: {free_flyer: planar}\nsymmetry: rigid\nactuators:\n  - {name: thrust, force: {link: base_link, point: [0.1, 0, 0.2], directions: [[0, 0, 1], [1, 0, 0]]}}\n  - {name: torque, torque: {link: l0, axes: [[0, 1, 0]]}}\n  - {name: effort, joint: j0}\n";
        cases.push((planar_tree(&mut rng, 3), problem.to_string()));
    }
    let g = nalgebra::Vector3::new(0.0, 0.0, -9.81);
    let mut worst = 0.0f64;
    let (mut models, mut inputs) = (0, 0);
    for (urdf, problem) in &cases {
        let pr = Problem::parse(problem).unwrap();
        // Random trees have more than one shape coordinate, which the bundle refuses: the input
        // matrices are compared on the shipped robots, the dynamics on every model.
        let bundle = build_bundle(urdf, &pr).ok();
        let free_flyer = pr.base.free_flyer.is_some().then_some(FreeFlyer::Planar);
        let model = parse(urdf, free_flyer).unwrap();
        assert!(model.is_planar());
        let m = &model;
        models += 1;
        let n = m.nq();
        for _ in 0..10 {
            let q: Vec<f64> = (0..n).map(|_| 2.0 * rng.next()).collect();
            let qd: Vec<f64> = (0..n).map(|_| rng.next()).collect();
            let qdd: Vec<f64> = (0..n).map(|_| rng.next()).collect();
            let q3: Vec<f64> = (0..n).map(|_| rng.next()).collect();
            let q4: Vec<f64> = (0..n).map(|_| rng.next()).collect();
            // Link poses.
            for li in 0..m.links.len() {
                let (r, p) = m.link_pose(&q, li);
                let pl = m.planar_link_pose(&q, li);
                let a = r[(0, 2)].atan2(r[(0, 0)]);
                worst = worst.max((pl.angle - a).abs()).max((pl.t[0] - p.x).abs()).max((pl.t[1] - p.z).abs());
            }
            // Inverse dynamics along q(t) = q + q̇ t + q̈ t²/2 + q⃛ t³/6 + q⁗ t⁴/24.
            let qj: Vec<Jet<5>> = (0..n).map(|i| Jet::from_derivatives(&[q[i], qd[i], qdd[i], q3[i], q4[i]])).collect();
            let tau_along = m.inverse_dynamics_along(&m.planar_frames(&qj), &g);
            let kin = m.kinematics(&q);
            let tau = m.inverse_dynamics(&kin, &qd, &qdd, &g);
            // The general RNEA on the same jets gives the time derivatives of τ.
            let qdj: Vec<Jet<5>> = qj.iter().map(|x| x.shift()).collect();
            let qddj: Vec<Jet<5>> = qdj.iter().map(|x| x.shift()).collect();
            let tau_jet = m.inverse_dynamics(&m.kinematics(&qj), &qdj, &qddj, &g);
            let scale = tau.amax().max(1.0);
            for c in 0..n {
                worst = worst.max((tau_along[c].c[0] - tau[c]).abs() / scale);
                for k in 0..3 {
                    worst = worst.max((tau_along[c].c[k] - tau_jet[c].c[k]).abs() / scale);
                }
            }
            // Input matrices.
            let Some(b) = &bundle else { continue };
            inputs += 1;
            let f3 = b.input_matrix(&q);
            let fp = b.planar_input_matrix(&m.planar_frames(&q));
            worst = worst.max((&f3 - &fp).abs().max());
            // The kernel vector annihilates the input matrix.
            let nv = kernel_vector(&fp);
            if fp.ncols() + 1 == n {
                let r: f64 = (0..fp.ncols()).map(|k| (0..n).map(|i| nv[i] * fp[(i, k)]).sum::<f64>().abs()).fold(0.0, f64::max);
                worst = worst.max(r / fp.amax().powi(n as i32 - 1).max(1e-300));
            }
        }
    }
    println!("planar path vs general dynamics: {models} models, {inputs} input-matrix checks, max difference {worst:.2e}");
    assert!(models == 6 && inputs == 20);
    assert!(worst < 1e-11, "{worst:.3e}");
}
