//! Shape spaces of dimension 2 end to end, and the one-dimensional path of the same code against
//! maps written before it (geoflat 0.2, one shape coordinate): same format, same answers.
use geoflat::lie::Planar;
use geoflat::lift::{LiftOptions, Lifter};
use geoflat::map::{ConfigurationInput, FlatOutputMap, build_bundle};
use geoflat::problem::Problem;
use geoflat::section::{Solver, VerdictKind};
use serde_json::Value;

fn robot(name: &str) -> (String, Problem) {
    let urdf = std::fs::read_to_string(format!("robots/{name}.urdf")).unwrap();
    let problem = Problem::parse(&std::fs::read_to_string(format!("robots/{name}.yaml")).unwrap()).unwrap();
    (urdf, problem)
}

/// The two-link aerial manipulator over T²: the whole pipeline runs in two dimensions (geometry,
/// nine initial-map windings per link, the 2-D transcription and step, rank scan, regularity and
/// error-estimate grids, the map file), and gives the verdict the mechanics gives: the passive
/// elbow's field and its covariant derivatives make rank Δ = 4 > dim Q − d = 3, so no section is
/// orthogonal (C far from 0).
#[test]
fn a_two_dimensional_shape_space_is_solved_end_to_end() {
    let (urdf, mut problem) = robot("planar_aerial_manipulator_2link");
    problem.solver.reference_link = "base_link".into();
    let bundle = build_bundle(&urdf, &problem).unwrap();
    assert_eq!(bundle.shape_names(), ["shoulder", "elbow"]);
    assert_eq!(bundle.space.dim(), 2);
    let t0 = std::time::Instant::now();
    let section = Solver::new(&bundle, &problem.solver).unwrap().solve(&mut |_| {}).unwrap();
    println!("2-D solve at m = {}: {:.0} ms, {}", section.mesh.elements, t0.elapsed().as_secs_f64() * 1e3, section.verdict.reason);
    let v = &section.verdict;
    assert_eq!(v.verdict, VerdictKind::None, "{}", v.reason);
    assert!(v.constraint_residual > 0.1 && v.constraint_residual < 1.0, "C/(d∫√det𝔾) = {}", v.constraint_residual);
    assert_eq!((v.rank_delta, v.rank_delta_max), (4, 4), "rank Δ at the quadrature points");
    assert_eq!(section.candidates.len(), 9, "windings 0, ±1 around each circle");
    assert!(section.error_estimate.is_some());
    // The map file: a 2-D mesh and winding, read back.
    let map = FlatOutputMap::new(&bundle, &problem, &urdf, section);
    let json: Value = serde_json::from_str(&map.to_json()).unwrap();
    assert_eq!(json["section"]["mesh"]["domains"].as_array().map(|d| d.len()), Some(2), "{}", json["section"]["mesh"]);
    assert_eq!(json["section"]["winding"].as_array().map(|d| d.len()), Some(2));
    assert_eq!(json["shape_joints"], serde_json::json!(["shoulder", "elbow"]));
    let back = FlatOutputMap::from_json(&map.to_json()).unwrap();
    let ev = back.evaluator().unwrap();
    // y(Q(s, y)) = y and the shape of Q(s, y) is s, over a grid of S.
    for i in 0..7 {
        for j in 0..7 {
            let s = [0.3 + 0.9 * i as f64, -2.0 + 0.8 * j as f64];
            let y = Planar { angle: 0.4 - 0.1 * i as f64, t: [0.2 * j as f64, 1.0] };
            let q = ev.configuration(&s, &geoflat::lie::Motion::of_planar(&y));
            assert_eq!(bundle.shape_of(&q), s);
            let y2 = ev.flat_output(&q).planar();
            let d = (y2.t[0] - y.t[0]).abs() + (y2.t[1] - y.t[1]).abs() + geoflat::real::wrap_angle(y2.angle - y.angle).abs();
            assert!(d < 1e-12, "s = {s:?}: {y:?} -> {y2:?}");
        }
    }
    // A seed names every shape joint; the lift refuses a map without a flat output.
    let mut joints = std::collections::BTreeMap::new();
    joints.insert("shoulder".to_string(), 0.5);
    assert!(ev.shape_seed(&joints).unwrap_err().to_string().contains("elbow"));
    joints.insert("elbow".to_string(), -0.5);
    assert_eq!(ev.shape_seed(&joints).unwrap(), [0.5, -0.5]);
    let refused = Lifter::new(&ev, LiftOptions::default()).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(refused.contains("no geometric flat output"), "{refused}");
}

/// The same robot with a pinned gauge is refused with the reason (a pinned gauge names one shape).
#[test]
fn a_pinned_gauge_needs_one_shape_coordinate() {
    let (urdf, mut problem) = robot("planar_aerial_manipulator_2link");
    problem.solver.gauge = geoflat::problem::Gauge::Pinned { shape: 0.0, position: [0.0; 3], angle: 0.0 };
    let bundle = build_bundle(&urdf, &problem).unwrap();
    let e = Solver::new(&bundle, &problem.solver).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(e.contains("dimension 2") && e.contains("gauge: auto"), "{e}");
}

fn eval_lines(map: &FlatOutputMap, configurations: &str) -> Vec<Value> {
    let ev = map.evaluator().unwrap();
    configurations
        .lines()
        .map(|l| {
            let c: ConfigurationInput = serde_json::from_str(l).unwrap();
            serde_json::to_value(ev.evaluate(&c).unwrap()).unwrap()
        })
        .collect()
}

fn max_difference(a: &Value, b: &Value) -> f64 {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => (x.as_f64().unwrap() - y.as_f64().unwrap()).abs(),
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x.iter().zip(y).map(|(a, b)| max_difference(a, b)).fold(0.0, f64::max),
        (Value::Object(x), Value::Object(y)) if x.len() == y.len() => x
            .iter()
            .map(|(k, v)| match (k.as_str(), y.get(k)) {
                // q and −q are one rotation: this geoflat writes qw ≥ 0, geoflat 0.2 wrote the sign
                // of its unwrapped angle.
                ("orientation", Some(w)) => {
                    let neg: Value = v.as_array().map(|a| a.iter().map(|x| Value::from(-x.as_f64().unwrap_or(f64::NAN))).collect()).unwrap_or_default();
                    max_difference(v, w).min(max_difference(&neg, w))
                }
                (_, Some(w)) => max_difference(v, w),
                (_, None) => f64::INFINITY,
            })
            .fold(0.0, f64::max),
        _ => f64::INFINITY,
    }
}

/// Maps written by geoflat 0.2 (one shape coordinate, `{domain, elements}` mesh, scalar winding)
/// load, evaluate exactly as geoflat 0.2 evaluated them (its `eval` output, stored beside them), and
/// are written back in the same format.
#[test]
fn maps_written_by_the_one_dimensional_code_load_and_evaluate_the_same() {
    for (name, configurations) in [("aerial_manipulator", "aerial_manipulator_configurations"), ("rocket", "rocket_configurations")] {
        let text = std::fs::read_to_string(format!("tests/data/maps/{name}_v0.2.json")).unwrap();
        let map = FlatOutputMap::from_json(&text).unwrap();
        let cfg = std::fs::read_to_string(format!("tests/data/maps/{configurations}.jsonl")).unwrap();
        let expected: Vec<Value> =
            std::fs::read_to_string(format!("tests/data/maps/{name}_v0.2_eval.jsonl")).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        let got = eval_lines(&map, &cfg);
        assert_eq!(got.len(), expected.len());
        for (g, e) in got.iter().zip(&expected) {
            assert!(max_difference(g, e) <= 1e-14, "{name}: {g} vs geoflat 0.2's {e}");
        }
        let old: Value = serde_json::from_str(&text).unwrap();
        let new: Value = serde_json::from_str(&map.to_json()).unwrap();
        for key in ["mesh", "winding", "min_regularity_at"] {
            let (o, n) = if key == "min_regularity_at" {
                (&old["section"]["verdict"][key], &new["section"]["verdict"][key])
            } else {
                (&old["section"][key], &new["section"][key])
            };
            assert_eq!(o, n, "{name}: section.{key} written as before");
        }
        assert!(new.get("shape_joints").is_none(), "{name}: no shape_joints list for one coordinate");
    }
}

/// The one-dimensional path of the n-dimensional solver reproduces the map geoflat 0.2's 1-D solver
/// wrote for the same problem (same candidate, winding, coefficients and gauge to round-off).
#[test]
fn the_unified_solver_at_d_1_reproduces_the_one_dimensional_maps() {
    for (name, robot_name) in [("aerial_manipulator", "planar_aerial_manipulator"), ("rocket", "planar_rocket")] {
        let old = FlatOutputMap::from_json(&std::fs::read_to_string(format!("tests/data/maps/{name}_v0.2.json")).unwrap()).unwrap();
        let (urdf, mut problem) = robot(robot_name);
        problem.solver.elements = old.section.mesh.elements;
        let bundle = build_bundle(&urdf, &problem).unwrap();
        let s = Solver::new(&bundle, &problem.solver).unwrap().solve(&mut |_| {}).unwrap();
        assert_eq!((&s.reference_link, &s.winding), (&old.section.reference_link, &old.section.winding), "{name}");
        assert_eq!(s.verdict.verdict, old.section.verdict.verdict, "{name}");
        let dw = s.coefficients.iter().zip(&old.section.coefficients).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let (g, go) = (s.gauge.planar(), old.section.gauge.planar());
        let dg = (g.angle - go.angle).abs() + (g.t[0] - go.t[0]).abs() + (g.t[1] - go.t[1]).abs();
        // The two transcriptions number the unknowns differently, so the step's round-off differs:
        // in the cost-decided directions it is ~1e-16/τ = 1e-9 (τ = 1e-7, see `qp`).
        let ev_old = old.evaluator().unwrap();
        let map = FlatOutputMap::new(&bundle, &problem, &urdf, s.clone());
        let ev = map.evaluator().unwrap();
        let mut dy = 0.0f64;
        for i in 0..200 {
            let mut q = vec![0.3, -0.2, 0.1, 0.2];
            q[bundle.shape_coords[0]] = 0.0314 * i as f64;
            let (a, b) = (ev.flat_output(&q).planar(), ev_old.flat_output(&q).planar());
            dy = dy.max((a.t[0] - b.t[0]).abs() + (a.t[1] - b.t[1]).abs() + geoflat::real::wrap_angle(a.angle - b.angle).abs());
        }
        println!("{name}: coefficients within {dw:.1e}, gauge within {dg:.1e}, flat output within {dy:.1e}");
        assert!(dw <= 1e-8 && dg <= 1e-9 && dy <= 1e-9, "{name}: coefficients {dw:e}, gauge {dg:e}, flat output {dy:e}");
        assert!((s.verdict.constraint_residual - old.section.verdict.constraint_residual).abs() <= 1e-12, "{name}");
    }
}
