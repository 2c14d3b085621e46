//! The multibody stack on random trees (the 3-D algorithms themselves are checked against
//! Pinocchio in tests/pinocchio.rs):
//! - invariants: M symmetric positive definite, RNEA(q, v, a) = M a + RNEA(q, v, 0);
//! - the closed-form ∂M/∂q (model::crba) and ∂F/∂q (bundle) against dual numbers, with planar and
//!   floating joints (a floating joint's derivatives are along its velocity directions);
//! - a planar joint (nq = nv = 3) equals the free-flyer's three virtual joints;
//! - the RNEA on Taylor jets (what the lift uses): value = RNEA at (q, q̇, q̈), first coefficient =
//!   the dual-number time derivative, and power balance q̇ · τ = dE/dt to every exact order, with
//!   E = ½ q̇ᵀ M q̇ + P from the CRBA on the same jets;
//! - the same in 3-D on random spatial trees with fixed and floating bases;
//! - the kernel vector annihilates the input matrix.
mod common;
use common::*;
use geoflat::geometry::kernel_vector;
use geoflat::io::urdf::{FreeFlyer, parse, read_spatial};
use geoflat::jet::Jet;
use geoflat::map::build_bundle;
use geoflat::model::{Joint, JointKind, Model};
use geoflat::problem::Problem;
use nalgebra::{DMatrix, DVector, Quaternion, UnitQuaternion, Vector3};
use num_dual::Dual64;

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

/// The model with the planar free-flyer's three virtual joints replaced by one planar joint.
fn with_planar_joint(m: &Model) -> Model {
    assert_eq!(m.joints[..3].iter().map(|j| j.name.as_str()).collect::<Vec<_>>(), ["free_flyer_x", "free_flyer_z", "free_flyer_pitch"]);
    let mut links = vec![m.links[0].clone(), m.links[3].clone()];
    links[1].parent_joint = Some(0);
    links.extend(m.links[4..].iter().cloned().map(|mut l| {
        l.parent_joint = l.parent_joint.map(|j| j - 2);
        l
    }));
    let mut joints = vec![Joint { name: "base".into(), kind: JointKind::Planar, child: 1, ..m.joints[0].clone() }];
    joints.extend(m.joints[3..].iter().cloned().map(|mut j| {
        j.parent -= 2;
        j.child -= 2;
        j
    }));
    Model::new(m.name.clone(), links, joints)
}

/// A random configuration (a unit quaternion for a floating joint).
fn random_q(m: &Model, rng: &mut Lcg) -> Vec<f64> {
    let mut q: Vec<f64> = (0..m.nq()).map(|_| 2.0 * rng.next()).collect();
    for j in &m.joints {
        if j.kind == JointKind::Floating {
            let u = UnitQuaternion::new_normalize(Quaternion::new(rng.next(), rng.next(), rng.next(), rng.next()));
            q[j.idx_q + 3..j.idx_q + 7].copy_from_slice(&[u.i, u.j, u.k, u.w]);
        }
    }
    q
}

/// q moved along velocity coordinate k by ε (dual): q̇ = v for every joint but a floating one,
/// whose translation moves along the child frame's axes and whose quaternion turns about them.
fn along(m: &Model, q: &[f64], k: usize) -> Vec<Dual64> {
    let mut out: Vec<Dual64> = q.iter().map(|&x| Dual64::from_re(x)).collect();
    let j = &m.joints[m.dofs[k]];
    if j.kind != JointKind::Floating {
        out[j.idx_q + (k - j.idx_v)].eps = 1.0;
        return out;
    }
    let i = j.idx_q;
    let quat = Quaternion::new(q[i + 6], q[i + 3], q[i + 4], q[i + 5]);
    let a = k - j.idx_v;
    let mut e = Vector3::zeros();
    e[a % 3] = 1.0;
    if a < 3 {
        let d = UnitQuaternion::new_unchecked(quat) * e;
        (0..3).for_each(|c| out[i + c].eps = d[c]);
    } else {
        // d/dε (quat ⊗ exp(ε e / 2)) = ½ quat ⊗ (0, e)
        let d = quat * Quaternion::new(0.0, e.x, e.y, e.z) * 0.5;
        [d.i, d.j, d.k, d.w].iter().enumerate().for_each(|(c, v)| out[i + 3 + c].eps = *v);
    }
    out
}

fn worst_diff(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).abs().max() / b.abs().max().max(1.0)
}

#[test]
fn mass_matrix_is_spd_and_rnea_is_m_a_plus_bias() {
    let mut rng = Lcg(7);
    let g = Vector3::new(0.3, -0.2, -9.81);
    let mut worst = 0.0f64;
    for t in 0..12 {
        let urdf = spatial_tree(&mut rng, 2 + t % 5);
        let m = if t % 2 == 0 { read_spatial(&urdf).unwrap().model } else { parse(&urdf, None).unwrap() };
        for _ in 0..5 {
            let q = random_q(&m, &mut rng);
            let v: Vec<f64> = (0..m.nv()).map(|_| rng.next()).collect();
            let a: Vec<f64> = (0..m.nv()).map(|_| rng.next()).collect();
            let mut d = m.kinematics(&q);
            let mm = m.mass_matrix(&mut d);
            worst = worst.max(worst_diff(&mm, &mm.transpose()));
            let eig = mm.clone().symmetric_eigen().eigenvalues;
            assert!(eig.min() > 1e-9 * eig.max(), "M not positive definite: {eig}");
            let tau = m.inverse_dynamics(&mut d, &v, &a, &g);
            let bias = m.inverse_dynamics(&mut d, &v, &vec![0.0; m.nv()], &g);
            let ma = &mm * DVector::from_column_slice(&a) + &bias;
            worst = worst.max((&tau - &ma).amax() / tau.amax().max(1.0));
            // Gravity alone: RNEA(q, 0, 0) = ∂P/∂q.
            let zero = vec![0.0; m.nv()];
            let grav = m.inverse_dynamics(&mut d, &zero, &zero, &g);
            worst = worst.max((&grav - m.gravity_force(&d, &g)).amax() / grav.amax().max(1.0));
        }
    }
    println!("M symmetric, RNEA = M a + bias: max difference {worst:.2e}");
    assert!(worst < 1e-12, "{worst:.3e}");
}

#[test]
fn closed_form_mass_matrix_derivatives_equal_dual_numbers() {
    let mut rng = Lcg(11);
    let mut worst = 0.0f64;
    let mut checked = 0;
    for t in 0..10 {
        let m = match t % 3 {
            0 => read_spatial(&spatial_tree(&mut rng, 3 + t % 4)).unwrap().model,
            1 => parse(&spatial_tree(&mut rng, 3 + t % 4), None).unwrap(),
            _ => with_planar_joint(&parse(&planar_tree(&mut rng, 3), Some(FreeFlyer::Planar)).unwrap()),
        };
        let n = m.nv();
        for _ in 0..4 {
            let q = random_q(&m, &mut rng);
            let mut d = m.kinematics(&q);
            let mut mm = DMatrix::zeros(n, n);
            m.mass_matrix_into(&mut d, &mut mm);
            let mut dm = vec![DMatrix::zeros(n, n); n];
            m.mass_matrix_derivatives_into(&d, &mut dm);
            for (k, dmk) in dm.iter().enumerate() {
                let mut dd = m.kinematics(&along(&m, &q, k));
                let reference = m.mass_matrix(&mut dd).map(|x| x.eps);
                worst = worst.max(worst_diff(dmk, &reference));
                checked += 1;
            }
        }
    }
    println!("∂M/∂q closed form vs duals: {checked} directions, max difference {worst:.2e}");
    assert!(worst < 1e-12, "{worst:.3e}");
}

#[test]
fn planar_joint_equals_the_virtual_free_flyer_chain() {
    let mut rng = Lcg(5);
    let g = Vector3::new(0.0, 0.0, -9.81);
    let mut worst = 0.0f64;
    for _ in 0..4 {
        let chain = parse(&planar_tree(&mut rng, 3), Some(FreeFlyer::Planar)).unwrap();
        let planar = with_planar_joint(&chain);
        assert_eq!((planar.nq(), planar.nv()), (chain.nq(), chain.nv()));
        assert_eq!(&planar.coord_names[..3], ["base_x", "base_z", "base_pitch"]);
        for _ in 0..5 {
            let q = random_q(&chain, &mut rng);
            let v: Vec<f64> = (0..chain.nv()).map(|_| rng.next()).collect();
            let a: Vec<f64> = (0..chain.nv()).map(|_| rng.next()).collect();
            let (mut dc, mut dp) = (chain.kinematics(&q), planar.kinematics(&q));
            worst = worst.max(worst_diff(&planar.mass_matrix(&mut dp), &chain.mass_matrix(&mut dc)));
            let (tc, tp) = (chain.inverse_dynamics(&mut dc, &v, &a, &g), planar.inverse_dynamics(&mut dp, &v, &a, &g));
            worst = worst.max((&tp - &tc).amax() / tc.amax().max(1.0));
            for li in 1..planar.links.len() {
                let (rp, pp) = planar.link_pose(&q, li);
                let (rc, pc) = chain.link_pose(&q, li + 2);
                worst = worst.max((rp - rc).abs().max()).max((pp - pc).abs().max());
                worst = worst.max((dp.pos[li] - pc).abs().max());
            }
        }
    }
    println!("planar joint vs virtual chain: max difference {worst:.2e}");
    assert!(worst < 1e-12, "{worst:.3e}");
}

#[test]
fn rnea_on_jets_is_the_time_expansion_of_tau() {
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
    let g = Vector3::new(0.0, 0.0, -9.81);
    let mut worst = 0.0f64;
    let (mut models, mut inputs) = (0, 0);
    for (urdf, problem) in &cases {
        let pr = Problem::parse(problem).unwrap();
        // Random trees have more than one shape coordinate, which the bundle refuses: the input
        // matrices are checked on the shipped robots, the dynamics on every model.
        let bundle = build_bundle(urdf, &pr).ok();
        let free_flyer = pr.base.free_flyer.is_some().then_some(FreeFlyer::Planar);
        let m = &parse(urdf, free_flyer).unwrap();
        models += 1;
        let n = m.nq();
        for _ in 0..10 {
            let d: [Vec<f64>; 6] = std::array::from_fn(|_| (0..n).map(|_| rng.next()).collect());
            let q: Vec<f64> = d[0].iter().map(|x| 2.0 * x).collect();
            // q(t) = q + q̇ t + q̈ t²/2 + q⃛ t³/6 + q⁗ t⁴/24 + ...
            let qj: Vec<Jet<6>> = (0..n).map(|i| Jet::from_derivatives(&[q[i], d[1][i], d[2][i], d[3][i], d[4][i], d[5][i]])).collect();
            let qdj: Vec<Jet<6>> = qj.iter().map(|x| x.shift()).collect();
            let qddj: Vec<Jet<6>> = qdj.iter().map(|x| x.shift()).collect();
            let mut dj = m.kinematics(&qj);
            let tau_jet = m.inverse_dynamics(&mut dj, &qdj, &qddj, &g);
            let mut dk = m.kinematics(&q);
            let tau = m.inverse_dynamics(&mut dk, &d[1], &d[2], &g);
            // d/dt τ(q, q̇, q̈) by duals: q + ε q̇, q̇ + ε q̈, q̈ + ε q⃛.
            let dual = |k: usize| -> Vec<Dual64> { (0..n).map(|i| Dual64::new(if k == 0 { q[i] } else { d[k][i] }, d[k + 1][i])).collect() };
            let mut dd = m.kinematics(&dual(0));
            let tau_dot = m.inverse_dynamics(&mut dd, &dual(1), &dual(2), &g);
            let scale = tau.amax().max(1.0);
            for c in 0..n {
                worst = worst.max((tau_jet[c].c[0] - tau[c]).abs() / scale);
                worst = worst.max((tau_jet[c].c[1] - tau_dot[c].eps).abs() / scale);
            }
            // Power balance: q̇ · τ = dE/dt, E = ½ q̇ᵀ M q̇ + P, coefficients k ≤ N − 3 exact.
            let mm = m.mass_matrix(&mut dj);
            let v = DVector::from_column_slice(&qdj);
            let energy = (v.transpose() * &mm * &v)[(0, 0)].scale(0.5) + m.potential(&dj, &g);
            let power = (0..n).fold(Jet::<6>::constant(0.0), |acc, c| acc + qdj[c] * tau_jet[c]);
            let de = energy.shift();
            for k in 0..4 {
                worst = worst.max((power.c[k] - de.c[k]).abs() / (scale * (1.0 + v.amax().re())));
            }
            let Some(b) = &bundle else { continue };
            inputs += 1;
            // The input matrix on jets is that at q to first order, and the kernel vector
            // annihilates it.
            let fj = b.input_matrix(&qj);
            let f = b.input_matrix(&q);
            worst = worst.max((fj.map(|x| x.c[0]) - &f).abs().max());
            let nv = kernel_vector(&f);
            if f.ncols() + 1 == n {
                let r: f64 = (0..f.ncols()).map(|k| (0..n).map(|i| nv[i] * f[(i, k)]).sum::<f64>().abs()).fold(0.0, f64::max);
                worst = worst.max(r / f.amax().powi(n as i32 - 1).max(1e-300));
            }
            // ∂F/∂q in closed form against duals.
            let mut df = vec![DMatrix::zeros(n, f.ncols()); n];
            b.input_matrix_derivatives_into(&dk, &mut df);
            for (k, dfk) in df.iter().enumerate() {
                let reference = b.input_matrix(&along(m, &q, k)).map(|x| x.eps);
                worst = worst.max(worst_diff(dfk, &reference));
            }
        }
    }
    println!("RNEA on jets, power balance, input matrices: {models} models, {inputs} input checks, max difference {worst:.2e}");
    assert!(models == 6 && inputs == 20);
    assert!(worst < 1e-11, "{worst:.3e}");
}

/// The body-frame RNEA on Taylor jets in 3-D (what a spatial lift uses): on random spatial trees
/// with a fixed base and with a floating base, value = RNEA at (q, v, v̇) and first coefficient =
/// the dual-number time derivative along the same input curves q(t), v(t), v̇(t); with a fixed
/// base (q̇ = v) also power balance v · τ = dE/dt to every exact order. A reused workspace gives
/// the same jets as a new one.
#[test]
fn rnea_on_jets_is_the_time_expansion_of_tau_in_space() {
    let mut rng = Lcg(33);
    let g = Vector3::new(0.2, -0.1, -9.81);
    let mut worst = 0.0f64;
    let mut cases = 0;
    for t in 0..8 {
        let urdf = spatial_tree(&mut rng, 2 + t % 4);
        let floating = t % 2 == 1;
        let m = if floating { read_spatial(&urdf).unwrap().model } else { parse(&urdf, None).unwrap() };
        let (nq, nv) = (m.nq(), m.nv());
        let mut reused = m.data::<Jet<6>>();
        for _ in 0..6 {
            let q0 = random_q(&m, &mut rng);
            let dq: [Vec<f64>; 5] = std::array::from_fn(|_| (0..nq).map(|_| rng.next()).collect());
            let dv: [Vec<f64>; 5] = std::array::from_fn(|_| (0..nv).map(|_| rng.next()).collect());
            let qj: Vec<Jet<6>> = (0..nq).map(|i| Jet::from_derivatives(&[q0[i], dq[0][i], dq[1][i], dq[2][i], dq[3][i], dq[4][i]])).collect();
            // v(t): its own curve for a floating base, q̇(t) otherwise.
            let vj: Vec<Jet<6>> = if floating {
                (0..nv).map(|i| Jet::from_derivatives(&[dv[0][i], dv[1][i], dv[2][i], dv[3][i], dv[4][i]])).collect()
            } else {
                qj.iter().map(|x| x.shift()).collect()
            };
            let aj: Vec<Jet<6>> = vj.iter().map(|x| x.shift()).collect();
            let mut dj = m.kinematics(&qj);
            let tau_jet = m.inverse_dynamics(&mut dj, &vj, &aj, &g);
            m.kinematics_into(&qj, &mut reused);
            let mut tau_reused = vec![Jet::<6>::constant(0.0); nv];
            m.inverse_dynamics_into(&mut reused, &vj, &aj, &g, &mut tau_reused);
            assert_eq!(tau_jet.as_slice(), &tau_reused[..]);
            let (qv, vv, av): (Vec<f64>, Vec<f64>, Vec<f64>) =
                (qj.iter().map(|x| x.c[0]).collect(), vj.iter().map(|x| x.c[0]).collect(), aj.iter().map(|x| x.c[0]).collect());
            let mut dk = m.kinematics(&qv);
            let tau = m.inverse_dynamics(&mut dk, &vv, &av, &g);
            let dual = |x: &[Jet<6>]| -> Vec<Dual64> { x.iter().map(|x| Dual64::new(x.c[0], x.c[1])).collect() };
            let mut dd = m.kinematics(&dual(&qj));
            let tau_dot = m.inverse_dynamics(&mut dd, &dual(&vj), &dual(&aj), &g);
            let scale = tau.amax().max(1.0);
            for c in 0..nv {
                worst = worst.max((tau_jet[c].c[0] - tau[c]).abs() / scale);
                worst = worst.max((tau_jet[c].c[1] - tau_dot[c].eps).abs() / scale);
            }
            if !floating {
                let mm = m.mass_matrix(&mut dj);
                let v = DVector::from_column_slice(&vj);
                let energy = (v.transpose() * &mm * &v)[(0, 0)].scale(0.5) + m.potential(&dj, &g);
                let power = (0..nv).fold(Jet::<6>::constant(0.0), |acc, c| acc + vj[c] * tau_jet[c]);
                let de = energy.shift();
                for k in 0..4 {
                    worst = worst.max((power.c[k] - de.c[k]).abs() / (scale * (1.0 + v.amax().re())));
                }
            }
            cases += 1;
        }
    }
    println!("3-D RNEA on jets vs duals, power balance: {cases} cases, max difference {worst:.2e}");
    assert_eq!(cases, 48);
    assert!(worst < 1e-11, "{worst:.3e}");
}
