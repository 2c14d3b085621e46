//! Spatial free-flyers (G = SE(3)) over two-dimensional shape spaces: the bundle and the pointwise
//! geometry of the shipped spatial aerial manipulators against closed forms. Δ is the translations
//! (rank 3, the span of the three translation generators: see ../shared/notes/spatial.md), so K is
//! the metric projector onto that span; with the origin of the reference trivialization at the
//! system COM the locked inertia is block diagonal, (m I₃, I_com).
use geoflat::bundle::ShapeDomain;
use geoflat::lie::Group;
use geoflat::map::build_bundle;
use geoflat::problem::Problem;
use nalgebra::DMatrix;

fn bundle(name: &str) -> geoflat::bundle::Bundle {
    let urdf = std::fs::read_to_string(format!("robots/{name}.urdf")).unwrap();
    let problem = Problem::parse(&std::fs::read_to_string(format!("robots/{name}.yaml")).unwrap()).unwrap();
    build_bundle(&urdf, &problem).unwrap()
}

/// K of the span of the translation generators: Σ (M u)(M u)ᵀ over an M-orthonormal basis u of
/// it, pulled back to the trivialized coordinates by T.
fn translation_k(b: &geoflat::bundle::Bundle, geo: &geoflat::geometry::ShapeGeometry) -> DMatrix<f64> {
    let mut kin = b.model.kinematics(&geo.q);
    let m = b.model.mass_matrix(&mut kin);
    let gens = b.generators(&geo.q).columns(0, 3).into_owned();
    // M-orthonormalize (Cholesky of the Gram matrix).
    let gram = gens.transpose() * &m * &gens;
    let l = gram.cholesky().unwrap().l();
    let u = &gens * l.try_inverse().unwrap().transpose();
    let mu = &m * &u;
    geo.t.transpose() * (&mu * mu.transpose()) * &geo.t
}

#[test]
fn spatial_aerial_manipulators_have_se3_bundles_over_two_dimensional_shape_spaces() {
    for (name, second) in [
        ("spatial_aerial_manipulator", ShapeDomain::Circle),
        ("spatial_aerial_manipulator_tilt_limited", ShapeDomain::Interval { lower: 0.2, upper: std::f64::consts::PI - 0.2 }),
    ] {
        let b = bundle(name);
        assert_eq!(b.group, Group::Se3, "{name}");
        assert_eq!((b.model.nq(), b.model.nv(), b.shape_dim()), (9, 8, 2), "{name}");
        assert_eq!(b.shape_names(), ["pan_joint", "tilt_joint"], "{name}");
        let f = b.space.factors();
        assert_eq!(f[0], ShapeDomain::Circle, "{name}");
        match (f[1], second) {
            (ShapeDomain::Interval { lower, upper }, ShapeDomain::Interval { lower: l, upper: u }) => {
                assert!((lower - l).abs() < 1e-9 && (upper - u).abs() < 1e-9, "{name}: {lower} {upper}")
            }
            (a, b) => assert_eq!(a, b, "{name}"),
        }
        assert_eq!(b.n_inputs(), 6);
    }
}

#[test]
fn delta_is_the_translations_and_the_locked_inertia_is_block_diagonal_at_the_com() {
    for name in ["spatial_aerial_manipulator", "spatial_aerial_manipulator_tilt_limited"] {
        let b = bundle(name);
        let mass = b.model.total_mass();
        let links: Vec<usize> = ["base_link", "pan_link", "arm_link"].iter().map(|l| b.model.link_index(l).unwrap()).collect();
        for &link in &links {
            for i in 0..5 {
                for j in 0..5 {
                    let s = [0.3 + 1.2 * i as f64, 0.25 + 0.6 * j as f64];
                    let geo = b.geometry(&s, link);
                    assert_eq!(geo.rank_delta, 3, "{name}, link {link}, s = {s:?}");
                    let want = translation_k(&b, &geo);
                    let err = (&geo.k - &want).amax() / want.amax();
                    assert!(err <= 1e-9, "{name}, link {link}, s = {s:?}: K differs from the translations' by {err:e}");
                    // The COM reference: 𝕀 = [[m I, 0], [0, I_com]] (v first, then ω).
                    let li = &geo.locked_inertia;
                    let scale = li.amax();
                    let top = li.view((0, 0), (3, 3)) - DMatrix::identity(3, 3) * mass;
                    assert!(top.amax() <= 1e-12 * scale && li.view((0, 3), (3, 3)).amax() <= 1e-12 * scale, "{name}, s = {s:?}: {li}");
                    // q0(s) puts the system COM at the origin.
                    assert!(geo.com.iter().all(|x| x.abs() <= 1e-12), "{name}, s = {s:?}: COM {:?}", geo.com);
                }
            }
        }
    }
}

fn solve(name: &str, elements: usize) -> (geoflat::map::FlatOutputMap, geoflat::map::Evaluator) {
    let (map, ev, _) = solve_with(name, elements, None);
    (map, ev)
}

/// The solve at `elements` (with `cost` if given), the map read back, and its regularity samples.
fn solve_with(
    name: &str,
    elements: usize,
    cost: Option<geoflat::problem::Cost>,
) -> (geoflat::map::FlatOutputMap, geoflat::map::Evaluator, geoflat::section::RegularitySamples) {
    let urdf = std::fs::read_to_string(format!("robots/{name}.urdf")).unwrap();
    let mut problem = Problem::parse(&std::fs::read_to_string(format!("robots/{name}.yaml")).unwrap()).unwrap();
    problem.solver.elements = elements;
    if let Some(c) = cost {
        problem.solver.cost = c;
    }
    let b = build_bundle(&urdf, &problem).unwrap();
    let solver = geoflat::section::Solver::new(&b, &problem.solver).unwrap();
    let section = solver.solve(&mut |_| {}).unwrap();
    let samples = solver.regularity_samples(&section).unwrap();
    let map = geoflat::map::FlatOutputMap::new(&b, &problem, &urdf, section);
    let ev = geoflat::map::FlatOutputMap::from_json(&map.to_json()).unwrap().evaluator().unwrap();
    (map, ev, samples)
}

/// The flat output's origin is the system COM (Δ = the translations): y(q) against the model's
/// COM (which tests/spatial_truth.rs checks against Pinocchio) at configurations with random base
/// poses and shapes.
fn origin_is_the_com(ev: &geoflat::map::Evaluator) -> f64 {
    let b = &ev.bundle;
    let mut worst = 0.0f64;
    for k in 0..20 {
        let x = k as f64;
        let mut q = b.model.neutral();
        q[..3].copy_from_slice(&[0.3 * x.sin(), -0.2 * x, 1.0 + 0.1 * x.cos()]);
        let quat = nalgebra::UnitQuaternion::from_euler_angles(0.3 * x, -0.2 * x.cos(), 0.7 * x.sin());
        q[3..7].copy_from_slice(&[quat.i, quat.j, quat.k, quat.w]);
        q[7] = 0.37 * x;
        q[8] = 0.25 + 0.13 * x;
        let y = ev.flat_output(&q);
        let com = b.model.com(&b.model.kinematics(&q));
        worst = worst.max((y.t - com).norm());
    }
    worst
}

/// On T² with the arm-frame cost, `auto` reaches the independent study's section: the arm's frame
/// with the pan winding (φ0 turning the flat output back by the pan angle about the pan axis, +z in
/// the arm's frame at the home shape), singular only near tilt ∈ {0, π}.
#[test]
fn the_torus_robot_is_flat_except_on_a_thin_singular_set() {
    let (map, ev, samples) = solve_with("spatial_aerial_manipulator", 8, None);
    let v = &map.section.verdict;
    assert!(v.constraint_residual.abs() <= 1e-12, "C/∫vol = {:e}", v.constraint_residual);
    assert_eq!((v.rank_delta, v.rank_delta_max), (3, 3));
    // No smooth map T² → S² (the rest thrust direction) is regular everywhere: not `flat`.
    assert_eq!(v.verdict, geoflat::section::VerdictKind::FlatExcept, "{}", v.reason);
    let w = &map.section.winding;
    assert_eq!((map.section.reference_link.as_str(), w.turns.as_slice()), ("arm_link", &[1, 0][..]), "{w}");
    // Searched on 4×4 (coarse to fine), the chosen candidate solved on 8×8.
    let on = |c: &&geoflat::section::CandidateSummary| c.reference_link == "arm_link" && c.winding == *w;
    assert!(map.section.candidates.iter().filter(|c| !on(c)).all(|c| c.elements == Some(4)), "{:?}", map.section.candidates);
    assert!(map.section.candidates.iter().find(on).is_some_and(|c| c.elements.is_none() && c.converged && (c.cost - v.cost).abs() <= 1e-12));
    assert!((w.axis[2] - 1.0).abs() <= 1e-12, "winding axis {:?}", w.axis);
    // The map file writes the winding with its axis and refuses an axis that is not a unit vector.
    let mut json: serde_json::Value = serde_json::from_str(&map.to_json()).unwrap();
    assert_eq!(json["section"]["winding"]["turns"], serde_json::json!([1, 0]));
    json["section"]["winding"]["axis"] = serde_json::json!([0.0, 0.0, 2.0]);
    let err = geoflat::map::FlatOutputMap::from_json(&json.to_string()).err().map(|e| e.to_string());
    assert!(err.as_deref().is_some_and(|e| e.contains("not a unit vector")), "{err:?}");
    let set = v.singular_set.as_ref().unwrap();
    // At 8×8: 0.47 % of S; elsewhere min 0.092 (a sample beside a fold, where |sin tilt| < 0.15),
    // median 0.82.
    assert!(set.fraction <= 0.05 && set.min_regularity_elsewhere >= 0.05 && set.median_regularity_elsewhere >= 0.7, "{set:?}");
    // Regular wherever the arm is away from the pan axis (the study: ≥ 0.1 where |sin tilt| ≥ 0.15).
    let away: Vec<_> = samples.iter().filter(|(s, _)| s[1].sin().abs() >= 0.15).collect();
    assert!(away.len() * 10 >= samples.len() * 8, "{} of {} samples", away.len(), samples.len());
    let mut least = f64::INFINITY;
    for (s, r) in away {
        assert!(r.is_some_and(|r| r >= 0.1), "regularity {r:?} at {s:?}");
        least = least.min(r.unwrap_or(0.0));
    }
    assert!(least >= 0.25, "regularity away from the pan axis down to {least}");
    let e = origin_is_the_com(&ev);
    assert!(e <= 1e-9, "flat-output origin off the COM by {e:e} m");
}

/// The best-first candidate search makes the choice of the exhaustive one (every candidate run to
/// its end, then verified in order of cost) on the T² robot, and the candidates it leaves
/// unfinished end, when run to their end, above the chosen cost and above their bound.
#[test]
fn the_best_first_search_chooses_as_the_exhaustive_one() {
    let urdf = std::fs::read_to_string("robots/spatial_aerial_manipulator.urdf").unwrap();
    let mut problem = Problem::parse(&std::fs::read_to_string("robots/spatial_aerial_manipulator.yaml").unwrap()).unwrap();
    problem.solver.elements = 4;
    let b = build_bundle(&urdf, &problem).unwrap();
    let best = geoflat::section::Solver::new(&b, &problem.solver).unwrap().solve(&mut |_| {}).unwrap();
    problem.solver.search = geoflat::problem::Search::Exhaustive;
    let all = geoflat::section::Solver::new(&b, &problem.solver).unwrap().solve(&mut |_| {}).unwrap();
    assert_eq!((best.reference_link.as_str(), &best.winding), (all.reference_link.as_str(), &all.winding));
    // The same candidate's re-linearization; its steps ran beside others or alone (on more cores:
    // sums in another order), so equal to round-off.
    let gap = best.coefficients.iter().zip(&all.coefficients).fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
    assert!(best.coefficients.len() == all.coefficients.len() && gap <= 1e-9, "coefficients differ by {gap:e}");
    let chosen = best.verdict.cost;
    let left: Vec<_> = best.candidates.iter().filter(|c| c.cost_bound.is_some()).collect();
    assert!(!left.is_empty(), "nothing left unfinished: {:?}", best.candidates);
    let steps = |s: &geoflat::section::Section| s.candidates.iter().map(|c| c.iterations).sum::<usize>();
    assert!(steps(&best) * 2 <= steps(&all), "best first {} steps, exhaustive {}", steps(&best), steps(&all));
    for c in left {
        let bound = c.cost_bound.unwrap();
        assert!(!c.converged && bound > chosen, "{c:?}");
        let end = all.candidates.iter().find(|e| e.reference_link == c.reference_link && e.winding == c.winding).unwrap();
        assert!(end.cost_bound.is_none() && end.cost > chosen && end.cost >= bound, "left {c:?}, at its end {end:?}");
    }
}

/// Another base style and arm: a URDF whose floating root joint (`floating_base`, from a massless
/// `world`) is the base, with `base` left out of the problem, and an arm 2.4× heavier with its COM
/// 1.5× farther out. The same kind of answer: the arm's frame with the pan winding, thin singular
/// set, regular away from the pan axis, origin at the system COM.
#[test]
fn a_heavier_arm_on_a_floating_root_joint_gives_the_same_kind_of_section() {
    let urdf = std::fs::read_to_string("robots/spatial_aerial_manipulator.urdf")
        .unwrap()
        .replacen(
            "<link name=\"base_link\">",
            "<link name=\"world\"/>\n  <joint name=\"floating_base\" type=\"floating\"><parent link=\"world\"/><child link=\"base_link\"/></joint>\n  <link name=\"base_link\">",
            1,
        )
        .replace("<origin xyz=\"0 0 -0.2\" rpy=\"0 0 0\"/>\n      <mass value=\"0.25\"/>", "<origin xyz=\"0 0 -0.3\" rpy=\"0 0 0\"/>\n      <mass value=\"0.6\"/>");
    assert!(urdf.contains("floating_base") && urdf.contains("<mass value=\"0.6\"/>"));
    let text = std::fs::read_to_string("robots/spatial_aerial_manipulator.yaml").unwrap().replace("base: {free_flyer: spatial}\n", "");
    let mut problem = Problem::parse(&text).unwrap();
    problem.solver.elements = 4;
    let b = build_bundle(&urdf, &problem).unwrap();
    assert_eq!(b.group, Group::Se3);
    let solver = geoflat::section::Solver::new(&b, &problem.solver).unwrap();
    let section = solver.solve(&mut |_| {}).unwrap();
    let samples = solver.regularity_samples(&section).unwrap();
    let v = &section.verdict;
    assert_eq!(v.verdict, geoflat::section::VerdictKind::FlatExcept, "{}", v.reason);
    assert!(v.constraint_residual.abs() <= 1e-12, "C/∫vol = {:e}", v.constraint_residual);
    assert_eq!((section.reference_link.as_str(), section.winding.turns.as_slice()), ("arm_link", &[1, 0][..]), "{}", section.winding);
    let set = v.singular_set.as_ref().unwrap();
    assert!(set.fraction <= 0.05, "{set:?}");
    for (s, r) in samples.iter().filter(|(s, _)| s[1].sin().abs() >= 0.15) {
        assert!(r.is_some_and(|r| r >= 0.1), "regularity {r:?} at {s:?}");
    }
    let map = geoflat::map::FlatOutputMap::new(&b, &problem, &urdf, section);
    let ev = geoflat::map::FlatOutputMap::from_json(&map.to_json()).unwrap().evaluator().unwrap();
    let e = origin_is_the_com(&ev);
    assert!(e <= 1e-9, "flat-output origin off the COM by {e:e} m");
}

/// With the paper's momentum cost the section is still orthogonal, but its lift is poorly regular
/// (the study: at most ≈ 0.17): the verdict says so rather than `flat`.
#[test]
fn the_torus_robot_with_the_momentum_cost_is_not_called_flat() {
    let (map, _, samples) = solve_with("spatial_aerial_manipulator", 4, Some(geoflat::problem::Cost::Momentum));
    let v = &map.section.verdict;
    assert!(v.constraint_residual.abs() <= 1e-12, "C/∫vol = {:e}", v.constraint_residual);
    assert_ne!(v.verdict, geoflat::section::VerdictKind::Flat, "{}", v.reason);
    let min = samples.iter().map(|(_, r)| r.unwrap_or(0.0)).fold(f64::INFINITY, f64::min);
    // The reported minimum is the samples' (or a fold's, lower still).
    assert!(v.min_regularity <= min + 1e-12, "reported {} above the sampled minimum {min}", v.min_regularity);
    if let Some(set) = &v.singular_set {
        let below = samples.iter().filter(|(_, r)| r.is_none_or(|r| r < geoflat::section::SINGULAR_REGULARITY)).count();
        assert!(set.fraction * samples.len() as f64 >= below as f64 - 1e-9, "{set:?}: {below} samples below");
    }
}

#[test]
fn the_tilt_limited_robot_is_flat_and_its_cost_converges() {
    let (m4, ev) = solve("spatial_aerial_manipulator_tilt_limited", 4);
    let v = &m4.section.verdict;
    assert_eq!(v.verdict, geoflat::section::VerdictKind::Flat, "{}", v.reason);
    assert!(v.constraint_residual.abs() <= 1e-12 && v.min_regularity >= 0.1, "{v:?}");
    let e = origin_is_the_com(&ev);
    assert!(e <= 1e-9, "flat-output origin off the COM by {e:e} m");
    let (m6, _) = solve("spatial_aerial_manipulator_tilt_limited", 6);
    assert_eq!(m6.section.reference_link, m4.section.reference_link);
    let (j4, j6) = (v.cost, m6.section.verdict.cost);
    assert!((j4 - j6).abs() <= 1e-5 * j6.abs().max(1.0), "J = {j4} at 4×4, {j6} at 6×6");
}
