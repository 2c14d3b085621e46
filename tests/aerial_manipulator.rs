//! Planar aerial manipulator: closed forms derived independently (system COM; arm orientation with
//! the arm frame's flat-connection cost).
mod common;
use common::*;
use geoflat::map::Evaluator;
use geoflat::section::VerdictKind;

const P: (f64, f64, f64, f64, f64, f64) = (1.0, 0.02, 0.3, 0.005, 0.1, 0.25);

/// System COM and arm angle at q = (x, z, θ, ψ).
fn closed_form(q: &[f64; 4]) -> ([f64; 2], f64) {
    let (mq, _, ma, _, lq, la) = P;
    let (x, z, th, psi) = (q[0], q[1], q[2], q[3]);
    // pivot at l_q along -body z; arm COM l_a along the arm's -z; R(a) maps z-axis to (sin a, cos a).
    let pivot = [x - lq * th.sin(), z - lq * th.cos()];
    let a = th + psi;
    let arm = [pivot[0] - la * a.sin(), pivot[1] - la * a.cos()];
    let mt = mq + ma;
    ([(mq * x + ma * arm[0]) / mt, (mq * z + ma * arm[1]) / mt], a)
}

fn errors(ev: &Evaluator) -> (f64, f64) {
    let mut rng = Lcg(11);
    let (mut ep, mut ea) = (0.0f64, 0.0f64);
    for _ in 0..200 {
        let q = [2.0 * rng.next(), 2.0 * rng.next(), 3.0 * rng.next(), 4.0 * rng.next()];
        let y = ev.flat_output(&q).planar();
        let (c, a) = closed_form(&q);
        ep = ep.max(((y.t[0] - c[0]).powi(2) + (y.t[1] - c[1]).powi(2)).sqrt());
        ea = ea.max(geoflat::real::wrap_angle(y.angle - a).abs());
    }
    (ep, ea)
}

fn urdf() -> String {
    am_urdf(P.0, P.1, P.2, P.3, P.4, P.5)
}

#[test]
fn arm_frame_cost_gives_com_with_arm_orientation() {
    for (m, tp, ta) in [(8, 1e-5, 1e-4), (16, 1e-7, 1e-6)] {
        let (map, ev) = solve(&urdf(), &am_problem(m, "{frame: arm_link}", "arm_link"));
        assert_eq!(map.section.verdict.verdict, VerdictKind::Flat, "{:?}", map.section.verdict);
        let (ep, ea) = errors(&ev);
        println!("m = {m}: position {ep:.2e} m, angle {ea:.2e} rad");
        assert!(ep <= tp && ea <= ta, "m = {m}: position {ep}, angle {ea}");
    }
}

#[test]
fn momentum_cost_origin_is_com_and_same_answer_for_every_reference() {
    let mut evs = Vec::new();
    for reference in ["auto", "arm_link", "base_link"] {
        for (m, tp) in [(8, 1e-5), (16, 1e-7)] {
            let (map, ev) = solve(&urdf(), &am_problem(m, "momentum", reference));
            let v = &map.section.verdict;
            assert_eq!(v.verdict, VerdictKind::Flat, "{reference}: {v:?}");
            assert!(v.constraint_residual <= 1e-9, "{reference}: C/L = {}", v.constraint_residual);
            assert!(v.min_regularity >= 0.5, "{reference}: regularity {}", v.min_regularity);
            let (ep, ea) = errors(&ev);
            println!(
                "{reference} m = {m}: origin {ep:.2e} m from the COM; orientation differs from the arm by up to {ea:.3} rad; winding {}",
                map.section.winding
            );
            assert!(ep <= tp, "{reference} m = {m}: origin {ep} from the COM");
            assert!(ea > 0.1 && ea < 0.4, "minimum-perturbation orientation should differ from the arm's (0.2-0.4 rad), got {ea}");
            evs.push((reference, m, ev));
        }
    }
    // Same flat output whatever the reference link, and converging with h to the answer on a fine
    // mesh (m = 96). The discretization differs with the initial map; at m = 8 every reference is
    // about 1e-3 rad from the fine answer, at m = 16 about 2.5e-5 rad.
    let (_, fine) = solve(&urdf(), &am_problem(96, "momentum", "arm_link"));
    let mut rng = Lcg(5);
    for _ in 0..100 {
        let q = [rng.next(), rng.next(), 3.0 * rng.next(), 4.0 * rng.next()];
        let yf = fine.flat_output(&q).planar();
        for (m, tp, ta) in [(8, 1e-5, 2e-3), (16, 1e-7, 5e-5)] {
            let same: Vec<_> = evs.iter().filter(|e| e.1 == m).collect();
            let y0 = same[0].2.flat_output(&q).planar();
            let df = geoflat::real::wrap_angle(y0.angle - yf.angle).abs();
            assert!(df <= ta, "m = {m}: auto is {df} rad from the answer at m = 96");
            for (name, _, ev) in &same[1..] {
                let y = ev.flat_output(&q).planar();
                let dp = ((y.t[0] - y0.t[0]).powi(2) + (y.t[1] - y0.t[1]).powi(2)).sqrt();
                let da = geoflat::real::wrap_angle(y.angle - y0.angle).abs();
                assert!(dp <= tp && da <= ta, "m = {m}: {name} differs from auto: {dp} m, {da} rad");
            }
        }
    }
}

#[test]
fn orientation_regularity_bounded_away_from_zero() {
    // d(output angle relative to the quadrotor)/dψ along the map, by central differences.
    let (_, ev) = solve(&urdf(), &am_problem(8, "momentum", "auto"));
    let mut min = f64::INFINITY;
    for i in 0..200 {
        let psi = i as f64 * std::f64::consts::TAU / 200.0;
        let h = 1e-5;
        let a = |p: f64| ev.flat_output(&[0.0, 0.0, 0.0, p]).planar().angle;
        let d = geoflat::real::wrap_angle(a(psi + h) - a(psi - h)) / (2.0 * h);
        min = min.min(d.abs());
    }
    assert!(min > 0.5, "d angle / d psi comes close to 0: {min}");
}
