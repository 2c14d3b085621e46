//! The finite elements (src/fem.rs): C² quintic Hermite elements reproduce polynomials of degree
//! ≤ 5 exactly (values and derivatives), are C² across element boundaries, wrap on the circle, and
//! Gauss–Legendre quadrature with p points is exact to degree 2p − 1.
use geoflat::bundle::ShapeDomain;
use geoflat::fem::{Mesh, gauss_legendre};
use proptest::prelude::*;

fn poly(c: &[f64], s: f64) -> [f64; 3] {
    let (mut v, mut d1, mut d2) = (0.0, 0.0, 0.0);
    for (k, ck) in c.iter().enumerate() {
        let k = k as i32;
        v += ck * s.powi(k);
        if k >= 1 {
            d1 += ck * k as f64 * s.powi(k - 1);
        }
        if k >= 2 {
            d2 += ck * (k * (k - 1)) as f64 * s.powi(k - 2);
        }
    }
    [v, d1, d2]
}

/// Coefficients (value, first and second derivative per node) interpolating `f` (one component).
fn interpolate(mesh: &Mesh, f: impl Fn(f64) -> [f64; 3]) -> Vec<f64> {
    mesh.node_positions().into_iter().flat_map(f).collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn quintic_polynomials_are_reproduced(c in proptest::collection::vec(-2.0f64..2.0, 6), lower in -3.0f64..0.0, len in 0.5f64..4.0, m in 1usize..9, t in 0.0f64..1.0) {
        let mesh = Mesh::new(ShapeDomain::Interval { lower, upper: lower + len }, m);
        let w = interpolate(&mesh, |s| poly(&c, s));
        let s = lower + t * len;
        let (v, d) = mesh.eval(&w, 1, s);
        let want = poly(&c, s);
        let scale = 1.0 + want[0].abs().max(want[1].abs());
        prop_assert!((v[0] - want[0]).abs() <= 1e-9 * scale && (d[0] - want[1]).abs() <= 1e-8 * scale, "{v:?} {d:?} vs {want:?}");
    }

    #[test]
    fn c2_across_element_boundaries(raw in proptest::collection::vec(-1.0f64..1.0, 30), m in 2usize..10) {
        // Arbitrary nodal data: the spline is C² by construction; check value and first derivative
        // from both sides of every interior node, and the second derivative by central differences.
        let mesh = Mesh::new(ShapeDomain::Interval { lower: 0.0, upper: 1.0 }, m);
        let w: Vec<f64> = (0..mesh.scalar_dofs()).map(|i| raw[i % raw.len()]).collect();
        let h = mesh.h();
        for node in 1..m {
            let x = node as f64 * h;
            let eps = 1e-7 * h;
            let (vl, dl) = mesh.eval(&w, 1, x - eps);
            let (vr, dr) = mesh.eval(&w, 1, x + eps);
            prop_assert!((vl[0] - vr[0]).abs() <= 1e-6 && (dl[0] - dr[0]).abs() <= 1e-4, "node {node}");
            prop_assert!((vr[0] - w[3 * node]).abs() <= 1e-6 && (dr[0] - w[3 * node + 1]).abs() <= 1e-4);
            let k = 1e-5 * h;
            let second = |a: f64| (mesh.eval(&w, 1, a + k).1[0] - mesh.eval(&w, 1, a - k).1[0]) / (2.0 * k);
            // One-sided limits by linear extrapolation of central differences of f′ (error
            // O(k² f⁗) ~ 3e-7 / h² for data of size 1).
            let sl = 2.0 * second(x - 3.0 * k) - second(x - 6.0 * k);
            let sr = 2.0 * second(x + 3.0 * k) - second(x + 6.0 * k);
            let tol = 1e-5 * (1.0 + 1.0 / (h * h));
            prop_assert!((sl - w[3 * node + 2]).abs() <= tol && (sr - w[3 * node + 2]).abs() <= tol, "second derivative at node {node}: {sl} {sr} vs {}", w[3 * node + 2]);
        }
    }

    #[test]
    fn circle_wraps(raw in proptest::collection::vec(-1.0f64..1.0, 24), m in 1usize..9, s in 0.0f64..std::f64::consts::TAU, turns in -3i32..4) {
        let mesh = Mesh::new(ShapeDomain::Circle, m);
        let w: Vec<f64> = (0..mesh.scalar_dofs()).map(|i| raw[i % raw.len()]).collect();
        let (v0, d0) = mesh.eval(&w, 1, s);
        let (v1, d1) = mesh.eval(&w, 1, s + turns as f64 * std::f64::consts::TAU);
        prop_assert!((v0[0] - v1[0]).abs() <= 1e-9 && (d0[0] - d1[0]).abs() <= 1e-8);
    }

    #[test]
    fn gauss_legendre_is_exact_to_degree_2p_minus_1(p in 1usize..17, k in 0usize..40) {
        let degree = k % (2 * p);
        let (x, w) = gauss_legendre(p);
        let integral: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(degree as i32)).sum();
        let exact = if degree % 2 == 1 { 0.0 } else { 2.0 / (degree as f64 + 1.0) };
        prop_assert!((integral - exact).abs() <= 1e-13, "p = {p}, degree {degree}: {integral} vs {exact}");
    }
}

#[test]
fn circle_elements_join_c1_at_the_seam() {
    // Periodic: the last element ends on node 0's data.
    let mesh = Mesh::new(ShapeDomain::Circle, 4);
    let w: Vec<f64> = (0..mesh.scalar_dofs()).map(|i| (i as f64 * 0.37).sin()).collect();
    let tau = std::f64::consts::TAU;
    let (vl, dl) = mesh.eval(&w, 1, tau - 1e-9);
    let (vr, dr) = mesh.eval(&w, 1, 1e-9);
    assert!((vl[0] - vr[0]).abs() < 1e-7 && (dl[0] - dr[0]).abs() < 1e-6, "{vl:?} {vr:?} {dl:?} {dr:?}");
}
