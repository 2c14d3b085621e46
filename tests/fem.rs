//! The finite elements (src/fem.rs): C² quintic Hermite elements reproduce polynomials of degree
//! ≤ 5 exactly (values and derivatives), are C² across element boundaries, wrap on the circle, and
//! Gauss–Legendre quadrature with p points is exact to degree 2p − 1; the same for the tensor
//! products on shape spaces of dimension 2 and 3 (per coordinate), which reduce to the 1-D element
//! bit for bit at d = 1.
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

// ---- Tensor-product elements on shape spaces of dimension 1–3 ----

use geoflat::fem::{Basis, ShapeSpace, TensorMesh, tensor_gauss_legendre};

const TAU: f64 = std::f64::consts::TAU;

/// A random shape space of dimension `d` and its mesh: factor r is a circle when `circle[r]`, else
/// [lower[r], lower[r] + len[r]]; `m[r]` elements.
fn tensor_mesh(d: usize, circle: &[bool], lower: &[f64], len: &[f64], m: &[usize]) -> TensorMesh {
    let factors = (0..d).map(|r| if circle[r] { ShapeDomain::Circle } else { ShapeDomain::Interval { lower: lower[r], upper: lower[r] + len[r] } }).collect();
    let space = ShapeSpace::new(factors).unwrap();
    TensorMesh::new(&space, &m[..d]).unwrap()
}

/// Every multi-index in {0, …, n − 1}^d (coordinate 0 fastest).
fn multi_indices(n: usize, d: usize) -> Vec<Vec<usize>> {
    (0..n.pow(d as u32)).map(|mut x| (0..d).map(|_| (x % n, x /= n).0).collect()).collect()
}

/// ∂^a of Σ_α c_α s^α (α ∈ {0..5}^d, index Σ α_r 6^r).
fn tensor_poly(c: &[f64], s: &[f64], a: &[usize]) -> f64 {
    let d = s.len();
    multi_indices(6, d)
        .iter()
        .zip(c)
        .map(|(alpha, ca)| {
            let mut x = *ca;
            for r in 0..d {
                if alpha[r] < a[r] {
                    return 0.0;
                }
                let falling: usize = (alpha[r] - a[r] + 1..=alpha[r]).product();
                x *= falling as f64 * s[r].powi((alpha[r] - a[r]) as i32);
            }
            x
        })
        .sum()
}

/// Coefficients (one component) holding ∂^a f at every node, for every a ∈ {0, 1, 2}^d.
fn tensor_interpolate(mesh: &TensorMesh, f: impl Fn(&[f64], &[usize]) -> f64) -> Vec<f64> {
    let d = mesh.shape_dim();
    let mut w = vec![f64::NAN; mesh.scalar_dofs()];
    for n in 0..mesh.nodes() {
        let x = mesh.node_position(n);
        for a in multi_indices(3, d) {
            w[mesh.dof(n, &a)] = f(&x, &a);
        }
    }
    w
}

/// Element counts that keep the 3-D cases small.
fn elements_for(d: usize, m: &[usize]) -> Vec<usize> {
    m.iter().map(|&k| if d == 3 { 1 + k % 3 } else { k }).collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// The values-only evaluation (the transition map's and the lift's) equals the value of the
    /// full one (values and first partials), on duals too, on circles and intervals.
    #[test]
    fn value_at_is_the_value_of_eval_at(
        d in 1usize..4, circle in proptest::collection::vec(any::<bool>(), 3), w in proptest::collection::vec(-1.0f64..1.0, 64 * 27 * 3),
        m in proptest::collection::vec(1usize..4, 3), t in proptest::collection::vec(-0.5f64..1.5, 3),
    ) {
        let mesh = tensor_mesh(d, &circle, &[-1.0; 3], &[2.0; 3], &m[..d]);
        let dim = 3;
        let w = &w[..mesh.scalar_dofs() * dim];
        let s: Vec<f64> = (0..d).map(|r| if circle[r] { TAU * t[r] } else { -1.0 + 2.0 * t[r] }).collect();
        let (full, _) = mesh.eval_at(w, dim, &s);
        prop_assert_eq!(mesh.value_at(w, dim, &s), full);
        let sd: Vec<num_dual::Dual64> = s.iter().map(|x| num_dual::Dual64::new(*x, 0.7)).collect();
        let (fd, _) = mesh.eval_at(w, dim, &sd);
        for (a, b) in mesh.value_at(w, dim, &sd).iter().zip(&fd) {
            prop_assert!((a.re - b.re).abs() <= 1e-14 && (a.eps - b.eps).abs() <= 1e-12, "{a:?} vs {b:?}");
        }
        if d == 1 {
            let line = &mesh.factors()[0];
            prop_assert_eq!(line.value(w, dim, s[0]), line.eval(w, dim, s[0]).0);
        }
    }

    /// The prolongation to a subdivided mesh (the coarse-to-fine candidate search's start) is the
    /// same spline: values and partials agree everywhere on S, on circles and intervals; onto
    /// the same mesh it is the identity; coefficients of another mesh are refused.
    #[test]
    fn prolongation_to_a_subdivision_is_the_same_spline(
        d in 1usize..3, circle in proptest::collection::vec(any::<bool>(), 3), w in proptest::collection::vec(-1.0f64..1.0, 16 * 9 * 2),
        m in proptest::collection::vec(1usize..4, 3), k in 2usize..4, t in proptest::collection::vec(0.0f64..1.0, 3),
    ) {
        let coarse = tensor_mesh(d, &circle, &[-1.0; 3], &[2.0; 3], &m[..d]);
        let fm: Vec<usize> = m[..d].iter().map(|x| x * k).collect();
        let fine = tensor_mesh(d, &circle, &[-1.0; 3], &[2.0; 3], &fm);
        let dim = 2;
        let w = &w[..coarse.scalar_dofs() * dim];
        let wf = coarse.prolong(w, dim, &fine).unwrap();
        let s: Vec<f64> = (0..d).map(|r| if circle[r] { TAU * t[r] } else { -1.0 + 2.0 * t[r] }).collect();
        let (vc, dc) = coarse.eval_at(w, dim, &s);
        let (vf, df) = fine.eval_at(&wf, dim, &s);
        for (a, b) in vc.iter().chain(&dc).zip(vf.iter().chain(&df)) {
            prop_assert!((a - b).abs() <= 1e-11 * (1.0 + a.abs()), "{a} vs {b} at {s:?}");
        }
        prop_assert!(coarse.prolong(w, dim, &coarse).unwrap().iter().zip(w).all(|(a, b)| (a - b).abs() <= 1e-12));
        prop_assert!(coarse.prolong(&w[1..], dim, &fine).is_err());
    }

    #[test]
    fn tensor_basis_reproduces_degree_5_per_coordinate(
        d in 1usize..4, c in proptest::collection::vec(-1.0f64..1.0, 216), lower in proptest::collection::vec(-1.5f64..0.0, 3),
        len in proptest::collection::vec(0.5f64..3.0, 3), m in proptest::collection::vec(1usize..5, 3), t in proptest::collection::vec(0.0f64..1.0, 3),
    ) {
        let mesh = tensor_mesh(d, &[false; 3], &lower, &len, &elements_for(d, &m));
        let c = &c[..6usize.pow(d as u32)];
        let w = tensor_interpolate(&mesh, |x, a| tensor_poly(c, x, a));
        let s: Vec<f64> = (0..d).map(|r| lower[r] + t[r] * len[r]).collect();
        // Size of the polynomial's terms on the domain, and the derivative scales of the elements.
        let big: f64 = (0..d).map(|r| (1.0 + lower[r].abs().max((lower[r] + len[r]).abs())).powi(5)).product();
        let hmin = mesh.factors().iter().map(|f| f.h()).fold(f64::INFINITY, f64::min);
        let tol = 1e-12 * big * c.len() as f64 / (hmin * hmin);
        for a in multi_indices(3, d) {
            let got = mesh.eval_partial(&w, 1, &s, &a)[0];
            let want = tensor_poly(c, &s, &a);
            prop_assert!((got - want).abs() <= tol, "d = {d}, order {a:?}: {got} vs {want} (tol {tol:e})");
        }
        // The basis's value and first partials (the transcription's path) agree too.
        let (v, g) = mesh.eval_at(&w, 1, &s);
        prop_assert!((v[0] - tensor_poly(c, &s, &[0; 3][..d])).abs() <= tol);
        for r in 0..d {
            let mut a = vec![0; d];
            a[r] = 1;
            prop_assert!((g[r] - tensor_poly(c, &s, &a)).abs() <= tol, "∂_{r}: {} vs {}", g[r], tensor_poly(c, &s, &a));
        }
    }

    #[test]
    fn tensor_nodal_data_is_interpolated(
        d in 1usize..4, circle in proptest::collection::vec(any::<bool>(), 3), raw in proptest::collection::vec(-1.0f64..1.0, 64),
        m in proptest::collection::vec(1usize..5, 3), node in any::<usize>(),
    ) {
        // ∂^a at a node is that node's dof of order a (the dof numbering matches the basis).
        let mesh = tensor_mesh(d, &circle, &[-0.5; 3], &[1.5; 3], &elements_for(d, &m));
        let w: Vec<f64> = (0..mesh.scalar_dofs()).map(|i| raw[(i * 7 + i / 5) % raw.len()]).collect();
        let n = node % mesh.nodes();
        let x = mesh.node_position(n);
        for a in multi_indices(3, d) {
            let got = mesh.eval_partial(&w, 1, &x, &a)[0];
            prop_assert!((got - w[mesh.dof(n, &a)]).abs() <= 1e-9, "node {n}, order {a:?}: {got} vs {}", w[mesh.dof(n, &a)]);
        }
        // Local dofs: what an element's clique lists is what the basis at a point of it uses.
        let b = mesh.basis_at(&x);
        let mut dofs = Vec::new();
        mesh.element_dofs_into(b.element, &mut dofs);
        prop_assert_eq!(&dofs, &b.dofs);
    }

    #[test]
    fn tensor_basis_is_c2_across_element_boundaries(
        d in 1usize..4, circle in proptest::collection::vec(any::<bool>(), 3), raw in proptest::collection::vec(-1.0f64..1.0, 64),
        m in proptest::collection::vec(2usize..4, 3), q in 0usize..3, node in any::<usize>(), t in proptest::collection::vec(0.0f64..1.0, 3),
    ) {
        // Arbitrary nodal data; across a node of factor q (circle: node 0 is the seam), every
        // ∂^a with a_r ≤ 2 is continuous: the two sides differ by O(ε · third derivative).
        let q = q % d;
        let mesh = tensor_mesh(d, &circle, &[0.0; 3], &[1.0; 3], &m);
        let f = &mesh.factors()[q];
        let j = if circle[q] { node % f.elements } else { 1 + node % (f.elements - 1) };
        let w: Vec<f64> = (0..mesh.scalar_dofs()).map(|i| raw[(i * 7 + i / 5) % raw.len()]).collect();
        let mut s: Vec<f64> = (0..d).map(|r| mesh.factors()[r].lower() + t[r] * mesh.factors()[r].length()).collect();
        let x = f.lower() + j as f64 * f.h();
        // Sides ε apart; the derivatives of the local functions are of order 60 / h² (second) and
        // 120 / h³ (third) per factor, so ε · |∂^{a + e_q} f| ≪ 1e-9 · scale.
        let eps = 1e-12 * f.h();
        let scale: f64 = mesh.factors().iter().map(|f| 1.0 + 60.0 / (f.h() * f.h())).product();
        for a in multi_indices(3, d) {
            s[q] = x - eps;
            let left = mesh.eval_partial(&w, 1, &s, &a)[0];
            s[q] = x + eps;
            let right = mesh.eval_partial(&w, 1, &s, &a)[0];
            prop_assert!((left - right).abs() <= 1e-9 * scale, "factor {q}, node {j}, order {a:?}: {left} vs {right}");
        }
    }

    #[test]
    fn tensor_circle_factors_wrap(
        d in 1usize..4, circle in proptest::collection::vec(any::<bool>(), 3), raw in proptest::collection::vec(-1.0f64..1.0, 64),
        m in proptest::collection::vec(1usize..5, 3), t in proptest::collection::vec(0.0f64..1.0, 3), turns in proptest::collection::vec(-3i32..4, 3),
    ) {
        let mesh = tensor_mesh(d, &circle, &[-0.5; 3], &[1.5; 3], &elements_for(d, &m));
        let w: Vec<f64> = (0..mesh.scalar_dofs()).map(|i| raw[(i * 7 + i / 5) % raw.len()]).collect();
        let s: Vec<f64> = (0..d).map(|r| mesh.factors()[r].lower() + t[r] * mesh.factors()[r].length()).collect();
        let shifted: Vec<f64> = (0..d).map(|r| if circle[r] { s[r] + turns[r] as f64 * TAU } else { s[r] }).collect();
        let scale: f64 = mesh.factors().iter().map(|f| 1.0 + 1.0 / (f.h() * f.h())).product();
        for a in multi_indices(3, d) {
            let (x, y) = (mesh.eval_partial(&w, 1, &s, &a)[0], mesh.eval_partial(&w, 1, &shifted, &a)[0]);
            prop_assert!((x - y).abs() <= 1e-9 * scale, "order {a:?}: {x} vs {y}");
        }
    }

    #[test]
    fn tensor_quadrature_is_exact_to_degree_2p_minus_1_per_coordinate(
        d in 2usize..4, p in 1usize..7, k in proptest::collection::vec(0usize..64, 3), circle in proptest::collection::vec(any::<bool>(), 3),
        lower in proptest::collection::vec(-1.5f64..0.5, 3), len in proptest::collection::vec(0.5f64..2.0, 3), m in proptest::collection::vec(1usize..4, 3),
    ) {
        let mesh = tensor_mesh(d, &circle, &lower, &len, &m);
        let degree: Vec<usize> = k[..d].iter().map(|k| k % (2 * p)).collect();
        let integral: f64 = mesh.quadrature(p).iter().map(|q| q.weight * (0..d).map(|r| q.s[r].powi(degree[r] as i32)).product::<f64>()).sum();
        let mut exact = 1.0;
        let mut size = 1.0;
        for (r, f) in mesh.factors().iter().enumerate() {
            let (a, b, n) = (f.lower(), f.lower() + f.length(), degree[r] as i32 + 1);
            exact *= (b.powi(n) - a.powi(n)) / n as f64;
            size *= (b.abs().max(a.abs())).powi(n) * 2.0;
        }
        prop_assert!((integral - exact).abs() <= 1e-13 * size, "d = {d}, p = {p}, degree {degree:?}: {integral} vs {exact}");
        // And on the reference cube.
        let (x, wt) = tensor_gauss_legendre(p, d);
        let reference: f64 = x.iter().zip(&wt).map(|(x, w)| w * (0..d).map(|r| x[r].powi(degree[r] as i32)).product::<f64>()).sum();
        let exact: f64 = degree.iter().map(|&n| if n % 2 == 1 { 0.0 } else { 2.0 / (n as f64 + 1.0) }).product();
        prop_assert!((reference - exact).abs() <= 1e-13, "reference cube: {reference} vs {exact}");
    }

    #[test]
    fn tensor_quadrature_points_lie_in_their_elements(
        d in 1usize..4, p in 1usize..5, circle in proptest::collection::vec(any::<bool>(), 3), m in proptest::collection::vec(1usize..4, 3),
    ) {
        let mesh = tensor_mesh(d, &circle, &[-1.0; 3], &[2.0; 3], &m);
        let quads = mesh.quadrature(p);
        prop_assert_eq!(quads.len(), mesh.elements() * p.pow(d as u32));
        for (i, q) in quads.iter().enumerate() {
            prop_assert_eq!(q.element, i / p.pow(d as u32), "element order");
            prop_assert_eq!(mesh.basis_at(&q.s).element, q.element);
        }
    }

    #[test]
    fn one_factor_tensor_mesh_is_the_1d_mesh_bit_for_bit(
        circle in any::<bool>(), lower in -3.0f64..0.0, len in 0.5f64..4.0, m in 1usize..9, t in -0.2f64..1.2, p in 1usize..7,
        raw in proptest::collection::vec(-1.0f64..1.0, 30), dim in 1usize..4,
    ) {
        let one = tensor_mesh(1, &[circle], &[lower], &[len], &[m]);
        let mesh = &one.factors()[0];
        let s = mesh.lower() + t * mesh.length();
        let (b, tb) = (mesh.basis(s), one.basis_at(&[s]));
        prop_assert_eq!(&b.dofs[..], &tb.dofs[..]);
        prop_assert_eq!(&b.value[..], &tb.value[..]);
        prop_assert_eq!(&b.deriv[..], &tb.deriv[..]);
        let w: Vec<f64> = (0..mesh.scalar_dofs() * dim).map(|i| raw[i % raw.len()]).collect();
        let (v, g) = mesh.eval(&w, dim, s);
        prop_assert_eq!((v, g), one.eval_at(&w, dim, &[s]));
        let quads: Vec<(f64, f64, usize)> = one.quadrature(p).into_iter().map(|q| (q.s[0], q.weight, q.element)).collect();
        prop_assert_eq!(quads, mesh.quadrature_points(p));
        let mut dofs = Vec::new();
        for e in 0..m {
            one.element_dofs_into(e, &mut dofs);
            prop_assert_eq!(&dofs[..], &mesh.element_dofs(e)[..]);
        }
    }
}

#[test]
fn shape_spaces_and_meshes_are_checked() {
    let interval = ShapeDomain::Interval { lower: 0.0, upper: 1.0 };
    assert!(ShapeSpace::new(vec![]).is_err());
    assert!(ShapeSpace::new(vec![ShapeDomain::Circle; 4]).is_err());
    assert!(ShapeSpace::new(vec![ShapeDomain::Circle, ShapeDomain::Interval { lower: 1.0, upper: 1.0 }]).is_err());
    assert!(ShapeSpace::new(vec![ShapeDomain::Interval { lower: 0.0, upper: f64::INFINITY }]).is_err());
    let space = ShapeSpace::new(vec![ShapeDomain::Circle, interval]).unwrap();
    assert!(TensorMesh::new(&space, &[3]).is_err());
    assert!(TensorMesh::new(&space, &[3, 0]).is_err());
    let mesh = TensorMesh::new(&space, &[3, 2]).unwrap();
    // Circle × interval: 3 × 3 nodes, 9 dofs each; 36 local functions per element.
    assert_eq!((mesh.nodes(), mesh.scalar_dofs(), mesh.elements(), mesh.local_dofs()), (9, 81, 6, 36));
    let json = serde_json::to_string(&mesh).unwrap();
    assert_eq!(serde_json::from_str::<TensorMesh>(&json).unwrap(), mesh);
    let bad = json.replace("\"elements\":2", "\"elements\":0");
    assert!(serde_json::from_str::<TensorMesh>(&bad).is_err(), "{bad}");
    assert!(serde_json::from_str::<ShapeSpace>("[]").is_err());
}
