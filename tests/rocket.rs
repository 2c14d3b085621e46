//! Planar rocket: the flat output is the centre of oscillation, J/(m r) ahead of the COM on the body
//! axis b = (sin θ, cos θ) (closed form derived independently of the solver).
mod common;
use common::*;

/// Max relative error of the offset y - COM against (J/(m r)) b over configurations.
fn offset_error(m: f64, j: f64, r: f64, elements: usize, reference: &str) -> f64 {
    offset_error_and_map(m, j, r, elements, reference).0
}

fn offset_error_and_map(m: f64, j: f64, r: f64, elements: usize, reference: &str) -> (f64, geoflat::map::FlatOutputMap) {
    let (map, ev) = solve(&rocket_urdf(m, j, r), &rocket_problem(r, elements, reference));
    assert_eq!(map.section.verdict.verdict, geoflat::section::VerdictKind::Flat, "{:?}", map.section.verdict);
    let d = j / (m * r);
    let mut rng = Lcg(7);
    let mut err: f64 = 0.0;
    for _ in 0..200 {
        let (x, z, th) = (3.0 * rng.next(), 3.0 * rng.next(), 10.0 * rng.next());
        let y = ev.flat_output(&[x, z, th]).planar();
        let ex = x + d * th.sin();
        let ez = z + d * th.cos();
        err = err.max(((y.t[0] - ex).powi(2) + (y.t[1] - ez).powi(2)).sqrt() / d);
    }
    (err, map)
}

#[test]
fn error_estimate_within_a_factor_ten_of_the_true_error() {
    for (m, j, r) in [(0.5, 0.015, 0.3), (1.0, 0.2, 0.2)] {
        for elements in [4, 8, 16] {
            let (rel, map) = offset_error_and_map(m, j, r, elements, "auto");
            let truth = rel * j / (m * r);
            let e = map.section.error_estimate.clone().expect("an error estimate");
            println!(
                "m={m} J={j} r={r}, {elements} elements: true error {truth:.2e} m, estimate {:.2e} m (order {:.2}, observed {:?})",
                e.position, e.order, e.observed_order
            );
            assert_eq!(e.angle, 0.0, "translations only: no angle error");
            assert!(e.position <= 10.0 * truth && e.position >= 0.1 * truth, "{elements} elements: estimate {} for a true error {truth}", e.position);
        }
    }
}

#[test]
fn centre_of_oscillation_three_parameter_sets_and_h5_convergence() {
    // realistic, exaggerated (offset 1 m, 5x the thrust arm), tiny offset (1 mm); and the reference
    // data's extreme set (offset 20 m = 200 r), where the independent reference implementation itself
    // reaches 6.7e-6 at m = 8, so it gets that bound.
    for (m, j, r, bound) in [(0.5, 0.015, 0.3, 1e-6), (1.0, 0.2, 0.2, 1e-6), (2.0, 0.002, 1.0, 1e-6), (1.0, 2.0, 0.1, 6.7e-6)] {
        let e8 = offset_error(m, j, r, 8, "auto");
        let e16 = offset_error(m, j, r, 16, "auto");
        println!("m={m} J={j} r={r}: rel err m=8 {e8:.3e}, m=16 {e16:.3e}, ratio {:.1}", e8 / e16);
        assert!(e8 <= bound, "relative offset error {e8} at m = 8");
        assert!(e8 / e16 >= 32.0 || e16 < 1e-12, "convergence slower than h^5: {e8} -> {e16}");
    }
}

#[test]
fn same_point_whichever_link_is_the_reference() {
    let (m, j, r) = (0.5, 0.015, 0.3);
    let urdf = rocket_urdf(m, j, r);
    // The thrust point is 4 offsets away from the flat output: absolute error grows with that distance.
    for (elements, tol) in [(8usize, 2e-6), (16, 5e-8)] {
        let (_, a) = solve(&urdf, &rocket_problem(r, elements, "base_link"));
        let (_, b) = solve(&urdf, &rocket_problem(r, elements, "thrust_point"));
        let mut rng = Lcg(3);
        for _ in 0..50 {
            let q = [rng.next(), rng.next(), 4.0 * rng.next()];
            let (ya, yb) = (a.flat_output(&q).planar(), b.flat_output(&q).planar());
            let d = ((ya.t[0] - yb.t[0]).powi(2) + (ya.t[1] - yb.t[1]).powi(2)).sqrt();
            assert!(d <= tol * j / (m * r), "m = {elements}: references disagree by {d}");
        }
    }
}

#[test]
fn verdict_fields() {
    let (map, _) = solve(&rocket_urdf(0.5, 0.015, 0.3), &rocket_problem(0.3, 8, "auto"));
    let v = &map.section.verdict;
    assert!(v.constraint_residual < 1e-9, "{v:?}");
    assert_eq!(v.rank_delta, 2);
    assert!((v.min_regularity - 1.0).abs() < 1e-6, "rocket regularity should be 1 (balance direction turns with the body): {v:?}");
}

#[test]
fn tolerance_refines_the_mesh_until_the_estimate_is_below_it() {
    let (m, j, r) = (0.5, 0.015, 0.3);
    let tolerance = 1e-9;
    let problem = rocket_problem(r, 4, "auto").replace("reference_link: auto}", &format!("reference_link: auto, tolerance: {tolerance:e}}}"));
    let (map, ev) = solve(&rocket_urdf(m, j, r), &problem);
    let s = &map.section;
    let t = s.tolerance.as_ref().expect("the tolerance outcome");
    let e = s.error_estimate.as_ref().expect("an error estimate");
    assert!(t.met && e.position <= tolerance, "{t:?} {e:?}");
    assert!(s.mesh.elements > 4 && s.mesh.elements == t.elements, "refined from 4 elements: {}", s.mesh.elements);
    // The answer really is that accurate (closed form).
    let d = j / (m * r);
    let mut worst: f64 = 0.0;
    for th in (0..100).map(|i| i as f64 * 0.0628) {
        let y = ev.flat_output(&[0.0, 0.0, th]).planar();
        worst = worst.max(((y.t[0] - d * th.sin()).powi(2) + (y.t[1] - d * th.cos()).powi(2)).sqrt());
    }
    println!("tolerance {tolerance:e}: {} elements, estimate {:.2e} m, true error {worst:.2e} m", s.mesh.elements, e.position);
    assert!(worst <= 10.0 * tolerance, "true error {worst} for tolerance {tolerance}");
    // A tolerance that cannot be met stops at the largest mesh and says so.
    let problem = rocket_problem(r, 256, "auto").replace("reference_link: auto}", "reference_link: auto, tolerance: 1e-300}");
    let (map, _) = solve(&rocket_urdf(m, j, r), &problem);
    let t = map.section.tolerance.expect("the tolerance outcome");
    assert!(!t.met && t.elements == 512, "{t:?}");
}
