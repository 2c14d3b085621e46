//! Configurations inside the singular set of a `flat_except` map are refused, per sample and with
//! the reason, by `eval` and by the lift; everything outside is served as before (equal to what the
//! same map without a singular set serves), and a `flat` map refuses nothing.
//!
//! The map: robots/spatial_aerial_manipulator (S = T², verdict `flat_except`) solved at 4×4
//! elements. Its singular set is fold strips at constant tilt (see tests/spatial.rs). The lift's
//! samples are hovers: the base level (body z up) at a chosen shape s, the flat output there held
//! still, so that s is a root of the unactuated equations (the thrust balances gravity).
use geoflat::error::Error;
use geoflat::lift::{LiftOptions, LiftStatus, Lifter, MotionSample};
use geoflat::map::{ConfigurationInput, Evaluator, FlatOutputMap, SingularEvidence, build_bundle};
use geoflat::pose::WorldPose;
use geoflat::problem::Problem;
use geoflat::section::VerdictKind;
use nalgebra::Vector3;
use std::collections::BTreeMap;
use std::sync::OnceLock;

fn solve(name: &str, elements: usize) -> FlatOutputMap {
    let urdf = std::fs::read_to_string(format!("robots/{name}.urdf")).unwrap();
    let mut problem = Problem::parse(&std::fs::read_to_string(format!("robots/{name}.yaml")).unwrap()).unwrap();
    problem.solver.elements = elements;
    let b = build_bundle(&urdf, &problem).unwrap();
    let section = geoflat::section::Solver::new(&b, &problem.solver).unwrap().solve(&mut |_| {}).unwrap();
    // Through the file's text, as users load it.
    FlatOutputMap::from_json(&FlatOutputMap::new(&b, &problem, &urdf, section).to_json()).unwrap()
}

/// The T² map at 4×4 (solved once for the file).
fn torus() -> &'static FlatOutputMap {
    static MAP: OnceLock<FlatOutputMap> = OnceLock::new();
    MAP.get_or_init(|| solve("spatial_aerial_manipulator", 4))
}

/// The same map with its singular set removed (the unrefused reference).
fn unrefused(map: &FlatOutputMap) -> FlatOutputMap {
    let mut m = map.clone();
    m.section.verdict.singular_set = None;
    m.section.verdict.verdict = VerdictKind::Flat;
    m
}

/// The configuration at shape s with the base level at a position (yaw 0).
fn configuration(ev: &Evaluator, s: &[f64]) -> ConfigurationInput {
    let names = ev.bundle.shape_names();
    let joints: BTreeMap<String, f64> = names.iter().zip(s).map(|(n, v)| (n.to_string(), *v)).collect();
    ConfigurationInput { base: Some(WorldPose { position: [0.4, -0.3, 1.5], orientation: [0.0, 0.0, 0.0, 1.0] }), joints, ..Default::default() }
}

/// A hover at shape s: the flat output of the level configuration, held still.
fn hover(ev: &Evaluator, s: &[f64], t: f64) -> MotionSample {
    let q = ev.coordinates(&configuration(ev, s)).unwrap();
    let y = ev.flat_output(&q);
    let z = Vector3::zeros();
    MotionSample::from_world_derivatives(t, &[y.t, z, z, z, z], &y.r, &[z, z, z, z])
}

/// The shapes the verdict lists and a shape well inside the regular region.
fn singular_points(map: &FlatOutputMap) -> Vec<Vec<f64>> {
    map.section.verdict.singular_set.as_ref().unwrap().points.iter().map(|p| p.0.clone()).collect()
}
const REGULAR: [f64; 2] = [0.7, 1.2];

#[test]
fn the_torus_map_stores_its_regularity_and_decides_at_every_reported_point() {
    let map = torus();
    let v = &map.section.verdict;
    assert_eq!(v.verdict, VerdictKind::FlatExcept, "{}", v.reason);
    let field = map.regularity_field().unwrap().expect("the regularity grid is stored");
    let set = v.singular_set.as_ref().unwrap();
    assert_eq!(field.samples().values.len(), set.samples);
    assert!(!field.samples().folds.is_empty(), "the torus map's singular set is fold strips");
    // Every reported point is inside, with a regularity below the threshold.
    for p in singular_points(map) {
        let hit = map.singular_at(&p).unwrap_or_else(|| panic!("reported singular point {p:?} is not refused"));
        let r = hit.regularity.unwrap();
        assert!(r < hit.threshold && r >= 0.0, "{p:?}: regularity {r}");
    }
    // The verdict's minimum is a fold, found as one, with its regularity.
    let at = &v.min_regularity_at.0;
    let hit = map.singular_at(at).unwrap();
    assert!(matches!(hit.evidence, SingularEvidence::Fold(_)), "{hit:?}");
    assert!((hit.regularity.unwrap() - v.min_regularity).abs() <= 1e-12 + 1e-6 * v.min_regularity, "{hit:?} vs {}", v.min_regularity);
    // The measured share of S: the fraction of a probe grid inside equals the verdict's (the
    // strips are a few mrad wide across the tilt: 20,000 probes on it, 64 on the pan).
    let (np, nt) = (64, 20_000);
    let l = std::f64::consts::TAU;
    let probe = |i: usize, j: usize| [l * (i as f64 + 0.5) / np as f64, l * (j as f64 + 0.5) / nt as f64];
    let ev = map.evaluator().unwrap();
    let inside = (0..np * nt).filter(|k| ev.singular_at(&probe(k % np, k / np)).is_some()).count();
    let share = inside as f64 / (np * nt) as f64;
    assert!((share - set.fraction).abs() <= 0.1 * set.fraction, "probed share {share:.5} vs the verdict's {:.5}", set.fraction);
    // Well inside the regular region: outside, and the regularity the grid measured.
    assert!(map.singular_at(&REGULAR).is_none());
    assert!(map.regularity_at(&REGULAR).unwrap() >= 0.1, "{:?}", map.regularity_at(&REGULAR));
}

#[test]
fn eval_refuses_singular_configurations_with_the_reason_and_serves_the_rest_unchanged() {
    let map = torus();
    let ev = map.evaluator().unwrap();
    let plain = unrefused(map).evaluator().unwrap();
    for p in singular_points(map) {
        let c = configuration(&ev, &p);
        match ev.evaluate(&c) {
            Err(Error::Singular(hit)) => {
                let msg = hit.to_string();
                assert!(msg.contains("singular set") && msg.contains("pan_joint = ") && msg.contains("tilt_joint = "), "{msg}");
            }
            other => panic!("{p:?}: expected a refusal, got {other:?}"),
        }
        // Not refused by the map without the set.
        plain.evaluate(&c).unwrap();
        // The line protocol: an error with where and why.
        let line = serde_json::to_string(&c).unwrap();
        let answer = geoflat::io::lines::eval_line(&ev, &line);
        assert!(answer["error"].as_str().unwrap().contains("singular set"), "{answer}");
        let s = &answer["singular"];
        assert!(s["regularity"].as_f64().unwrap() < s["threshold"].as_f64().unwrap(), "{answer}");
        assert!((s["shape"]["tilt_joint"].as_f64().unwrap() - p[1]).abs() < 1e-15, "{answer}");
        assert!(["cell", "fold"].contains(&s["evidence"].as_str().unwrap()), "{answer}");
    }
    let c = configuration(&ev, &REGULAR);
    let (a, b) = (ev.evaluate(&c).unwrap(), plain.evaluate(&c).unwrap());
    assert_eq!((a.position, a.orientation), (b.position, b.orientation));
    let line = serde_json::to_string(&c).unwrap();
    assert_eq!(geoflat::io::lines::eval_line(&ev, &line), geoflat::io::lines::eval_line(&plain, &line));
}

#[test]
fn the_lift_refuses_samples_that_land_in_the_singular_set_and_lifts_the_rest_as_before() {
    let map = torus();
    let ev = map.evaluator().unwrap();
    let plain_map = unrefused(map);
    let plain = plain_map.evaluator().unwrap();
    let lifter = Lifter::new(&ev, LiftOptions::default()).unwrap();
    let plain_lifter = Lifter::new(&plain, LiftOptions::default()).unwrap();
    // A fold of each strip (tilt ≈ 2.36, π, 3.92, 0).
    let mut folds: Vec<Vec<f64>> = singular_points(map);
    folds.dedup_by(|a, b| (a[1] - b[1]).abs() < 1e-9);
    assert!(folds.len() >= 3, "{folds:?}");
    for p in &folds {
        let sample = hover(&ev, p, 0.0);
        let out = lifter.lift_motions(&[sample], Some(p.clone()));
        let LiftStatus::InSingularSet(hit) = &out[0].status else { panic!("{p:?}: expected a refusal, got {:?}", out[0].status) };
        assert!(!out[0].ok());
        let st = out[0].state.as_ref().unwrap();
        for (r, x) in st.shape.iter().enumerate() {
            let mut dx = x[0] - p[r];
            dx -= std::f64::consts::TAU * (dx / std::f64::consts::TAU).round();
            assert!(dx.abs() < 1e-3, "{p:?}: lifted shape {:?}", st.shape);
            assert_eq!(hit.shape[r], x[0]);
        }
        assert!(hit.regularity.unwrap() < hit.threshold, "{hit:?}");
        assert!(out[0].message().unwrap().contains("singular set"), "{:?}", out[0].message());
        // The map without its singular set does not refuse it (but the lift there is poorly
        // conditioned at best).
        let plain_out = plain_lifter.lift_motions(&[sample], Some(p.clone()));
        assert!(!matches!(plain_out[0].status, LiftStatus::InSingularSet(_)));
        // The line protocol carries where and why.
        let v = geoflat::io::plan::lifted_json(&ev.bundle, 0.0, &Ok(out[0].clone()));
        assert_eq!(v["ok"], false);
        assert!(v["singular"]["regularity"].as_f64().unwrap() < 0.01, "{v}");
    }
    // A stream of hovers in the regular region: lifted exactly as by the map without the set.
    let shapes = [REGULAR.to_vec(), vec![0.72, 1.22], vec![0.74, 1.24]];
    let samples: Vec<MotionSample> = shapes.iter().enumerate().map(|(k, s)| hover(&ev, s, 0.1 * k as f64)).collect();
    let (a, b) = (lifter.lift_motions(&samples, Some(REGULAR.to_vec())), plain_lifter.lift_motions(&samples, Some(REGULAR.to_vec())));
    for (k, (a, b)) in a.iter().zip(&b).enumerate() {
        assert_eq!(a.status, LiftStatus::Lifted, "sample {k}: {:?}", a.status);
        assert_eq!(a, b, "sample {k}: the regular sample differs from the unrefused lift");
        let st = a.state.as_ref().unwrap();
        assert!((st.shape[0][0] - shapes[k][0]).abs() < 1e-6 && (st.shape[1][0] - shapes[k][1]).abs() < 1e-6, "{:?}", st.shape);
    }
}

#[test]
fn a_map_file_without_the_regularity_grid_refuses_near_its_listed_points() {
    // As written before the grid was stored: only the listed points.
    let map = torus();
    let mut v: serde_json::Value = serde_json::from_str(&map.to_json()).unwrap();
    v["section"]["verdict"].as_object_mut().unwrap().remove("regularity_grid");
    let old = FlatOutputMap::from_json(&v.to_string()).unwrap();
    assert!(old.regularity_field().unwrap().is_none());
    let ev = old.evaluator().unwrap();
    for p in singular_points(map) {
        let hit = ev.singular_at(&p).unwrap();
        assert!(matches!(hit.evidence, SingularEvidence::Listed(_)) && hit.regularity.is_none(), "{hit:?}");
        assert!(matches!(ev.evaluate(&configuration(&ev, &p)), Err(Error::Singular(_))));
        // The line protocol writes no null for the unknown regularity.
        let answer = geoflat::io::lines::eval_line(&ev, &serde_json::to_string(&configuration(&ev, &p)).unwrap());
        assert!(answer.get("singular").is_some_and(|s| s.get("regularity").is_none()), "{answer}");
    }
    assert!(ev.singular_at(&REGULAR).is_none());
}

#[test]
fn flat_and_planar_maps_refuse_nothing() {
    // The tilt-limited robot: `flat`, its grid stored, no singular set.
    let map = solve("spatial_aerial_manipulator_tilt_limited", 4);
    assert_eq!(map.section.verdict.verdict, VerdictKind::Flat);
    let field = map.regularity_field().unwrap().expect("stored");
    let ev = map.evaluator().unwrap();
    let at = map.section.verdict.min_regularity_at.0.clone();
    for k in 0..field.samples().values.len() {
        let s = field.point(k);
        assert!(ev.singular_at(&s).is_none() && map.singular_at(&s).is_none(), "{s:?}");
        ev.evaluate(&configuration(&ev, &s)).unwrap();
    }
    assert!(ev.singular_at(&at).is_none());
    // A planar map file of the 1-D solver (no grid, no singular set).
    let planar = FlatOutputMap::from_json(&std::fs::read_to_string("tests/data/maps/aerial_manipulator_v0.2.json").unwrap()).unwrap();
    assert!(planar.regularity_field().unwrap().is_none());
    let ev = planar.evaluator().unwrap();
    for i in 0..64 {
        let s = [std::f64::consts::TAU * i as f64 / 64.0];
        assert!(ev.singular_at(&s).is_none() && planar.singular_at(&s).is_none());
    }
}

/// The live stream (and so `geoflat replay` and the node's /geoflat/flat_output) publishes y
/// inside the singular set too (y is defined there), flagged per sample and counted, and equal to
/// the unflagged map's output everywhere.
#[test]
fn the_stream_publishes_inside_the_singular_set_and_flags_it() {
    use geoflat::stream::{BaseSample, FlatOutputStream, JointSample, StreamEvent};
    let map = torus();
    let ev = map.evaluator().unwrap();
    let plain = unrefused(map).evaluator().unwrap();
    let names: Vec<String> = ev.bundle.shape_names().iter().map(|n| n.to_string()).collect();
    let mut shapes = singular_points(map);
    shapes.truncate(3);
    shapes.push(REGULAR.to_vec());
    let run = |ev: &Evaluator| {
        let mut stream = FlatOutputStream::new(ev, 0.005);
        let mut out = Vec::new();
        for (k, s) in shapes.iter().enumerate() {
            let t = (k as i64 + 1) * 10_000_000;
            let mut events = stream.push_base(ev, BaseSample { stamp: t, position: [0.4, -0.3, 1.5], orientation: [0.0, 0.0, 0.0, 1.0] });
            events.extend(stream.push_joints(ev, JointSample { stamp: t, names: names.clone(), positions: s.clone(), tag: k as u64 }));
            out.extend(events.into_iter().map(|e| match e {
                StreamEvent::Output(y) => y,
                StreamEvent::Dropped(d) => panic!("dropped: {}", d.reason),
            }));
        }
        out.extend(stream.flush(ev).into_iter().filter_map(|e| if let StreamEvent::Output(y) = e { Some(y) } else { None }));
        (out, stream.stats)
    };
    let (flagged, stats) = run(&ev);
    let (reference, plain_stats) = run(&plain);
    assert_eq!(flagged.len(), shapes.len());
    assert_eq!(flagged.iter().map(|y| y.singular).collect::<Vec<_>>(), (0..shapes.len()).map(|k| k + 1 < shapes.len()).collect::<Vec<_>>());
    assert_eq!((stats.published, stats.singular, plain_stats.singular), (shapes.len() as u64, shapes.len() as u64 - 1, 0));
    for (a, b) in flagged.iter().zip(&reference) {
        assert_eq!((a.position, a.orientation), (b.position, b.orientation));
    }
}
