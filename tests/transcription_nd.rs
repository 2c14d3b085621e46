//! The transcription over a d-dimensional shape space (src/transcription/nd.rs): its models are
//! the Taylor expansions of C and J in 2 and 3 dimensions, and a 1-D problem embedded as a 2-D one
//! with a trivial second factor (geometry independent of s², 𝔾 = diag(G, 1), no Δ or connection
//! along ∂₂) has the same answer: ζ(s¹, s²) = ζ(s¹), C and J equal.
mod common;
use common::*;
use geoflat::bundle::{Bundle, ShapeDomain};
use geoflat::fem::{Basis, Mesh, ShapeSpace, TensorMesh};
use geoflat::map::build_bundle;
use geoflat::problem::Problem;
use geoflat::transcription::nd::{ShapeQuadPoint, ShapeTranscription};
use geoflat::transcription::omega0;
use nalgebra::DMatrix;

const TAU: f64 = 1e-7;
const P: usize = 6;

fn am_bundle() -> Bundle {
    let pr = Problem::parse(&am_problem(8, "momentum", "base_link")).unwrap();
    build_bundle(&am_urdf(1.0, 0.02, 0.3, 0.005, 0.1, 0.25), &pr).unwrap()
}

fn rocket_bundle() -> Bundle {
    let pr = Problem::parse(&rocket_problem(0.3, 8, "base_link")).unwrap();
    build_bundle(&rocket_urdf(0.5, 0.015, 0.3), &pr).unwrap()
}

fn reference(b: &Bundle) -> usize {
    b.model.link_index("base_link").unwrap()
}

/// The points of `mesh` (factor 0: the bundle's shape space; any further factors trivial).
fn quads_nd(b: &Bundle, mesh: &impl Basis) -> Vec<ShapeQuadPoint> {
    common::embedded::quads_embedded(b, mesh, P, reference(b))
}

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// Gauss–Newton from ζ = 0 as the solver runs it, 30 steps; returns the last 3 step sizes.
fn relinearize(coefficients: usize, mut step: impl FnMut(&[f64]) -> Vec<f64>, apply: impl Fn(&mut [f64], &[f64]) -> f64) -> (Vec<f64>, Vec<f64>) {
    let mut w = vec![0.0; coefficients];
    let steps: Vec<f64> = (0..30)
        .map(|_| {
            let delta = step(&w);
            apply(&mut w, &delta)
        })
        .collect();
    (w, steps[27..].to_vec())
}

#[test]
fn a_1d_problem_embedded_as_2d_with_a_trivial_second_factor_has_the_same_answer() {
    for (name, b, winding, m2) in [("aerial manipulator", am_bundle(), 0, 2), ("rocket", rocket_bundle(), 1, 3)] {
        let dim = b.group.dim();
        let o0 = omega0(&b.group, winding, &geoflat::section::PLANAR_AXIS);
        // 1-D.
        let mesh = Mesh::new(b.space.factors()[0], 8);
        let q1 = quads_nd(&b, &mesh);
        let t1 = ShapeTranscription::new(b.group, &mesh, &q1, TAU).unwrap();
        let o01 = std::slice::from_ref(&o0);
        let (w1, it1) = relinearize(t1.coefficients(), |w| t1.step(&t1.models(w, o01)).unwrap().delta, |w, d| t1.apply(w, d));
        let (c1, j1) = t1.functionals(&w1, o01);
        // 2-D: S × [0, 1], the second factor trivial (its initial map velocity zero).
        let space = ShapeSpace::new(vec![b.space.factors()[0], ShapeDomain::Interval { lower: 0.0, upper: 1.0 }]).unwrap();
        let mesh2 = TensorMesh::new(&space, &[8, m2]).unwrap();
        let q2 = quads_nd(&b, &mesh2);
        let t2 = ShapeTranscription::new(b.group, &mesh2, &q2, TAU).unwrap();
        let o02 = [o0.clone(), vec![0.0; dim]];
        let (w2, it2) = relinearize(t2.coefficients(), |w| t2.step(&t2.models(w, &o02)).unwrap().delta, |w, d| t2.apply(w, d));
        let (c2, j2) = t2.functionals(&w2, &o02);
        // Same section everywhere (and constant along s²).
        let mut worst: f64 = 0.0;
        for i in 0..32 {
            let s1 = mesh.lower() + mesh.length() * (i as f64 + 0.5) / 32.0;
            let (z1, _) = mesh.eval(&w1, dim, s1);
            for s2 in [0.0, 0.31, 0.5, 1.0] {
                let (z2, dz2) = mesh2.eval_at(&w2, dim, &[s1, s2]);
                for k in 0..dim {
                    worst = worst.max((z1[k] - z2[k]).abs()).max(dz2[dim + k].abs());
                }
            }
        }
        let size = max_abs(&w1).max(1.0);
        println!(
            "{name}: 1-D steps {it1:?}, C {c1:.3e}, J {j1:.6e}; 2-D ({} unknowns) steps {it2:?}, C {c2:.3e}, J {j2:.6e}; max |ζ₂ − ζ₁|, |∂₂ζ₂| = {worst:.2e}",
            t2.coefficients() - dim
        );
        assert!(worst <= 1e-8 * size, "{name}: the embedded answer differs by {worst:e}");
        assert!((j1 - j2).abs() <= 1e-9 * j1.abs() && (c1 - c2).abs() <= 1e-9 * j1.abs(), "{name}: C {c1} vs {c2}, J {j1} vs {j2}");
    }
}

/// Random geometry at the quadrature points of `mesh`: 𝔾 = LLᵀ + I, K = PᵀP (P: 2 × (d + dim G)),
/// 𝕀 = MMᵀ + I, 𝔸 arbitrary.
fn synthetic_quads(mesh: &TensorMesh, dim: usize, rng: &mut Lcg) -> Vec<ShapeQuadPoint> {
    let d = mesh.shape_dim();
    let mut rand = |r: usize, c: usize| DMatrix::from_fn(r, c, |_, _| rng.next());
    mesh.quadrature(3)
        .iter()
        .map(|q| {
            let l = rand(d, d);
            let p = rand(2, d + dim);
            let m = rand(dim, dim);
            let g = &l * l.transpose() + DMatrix::identity(d, d);
            ShapeQuadPoint::new(mesh, q, &g, p.transpose() * &p, &m * m.transpose() + DMatrix::identity(dim, dim), rand(dim, d)).unwrap()
        })
        .collect()
}

/// δᵀ X δ for X stored as the upper triangle over `tr`'s pattern.
fn quadratic(tr: &ShapeTranscription, x: &[f64], delta: &[f64]) -> f64 {
    let p = tr.pattern();
    let mut acc = 0.0;
    for i in 0..p.n() {
        for j in i..p.n() {
            if let Some(k) = p.index(i, j) {
                acc += if i == j { 1.0 } else { 2.0 } * x[k] * delta[i] * delta[j];
            }
        }
    }
    acc
}

#[test]
fn models_are_the_taylor_expansions_of_c_and_j_in_two_and_three_dimensions() {
    // Gradients e, b: exact derivatives of C and J (central differences); D, A: their exact
    // Hessians for a translation group (Ω affine in the coefficients), Gauss–Newton ones for SE(2)
    // and SE(3) (SE(3)'s kernel is for d ≤ 2).
    use geoflat::transcription::Algebra;
    let mut rng = Lcg(17);
    let interval = ShapeDomain::Interval { lower: -0.5, upper: 1.0 };
    for (factors, elements) in [(vec![ShapeDomain::Circle, interval], vec![3, 2]), (vec![interval, ShapeDomain::Circle, interval], vec![2, 1, 2])] {
        let space = ShapeSpace::new(factors).unwrap();
        let mesh = TensorMesh::new(&space, &elements).unwrap();
        let d = mesh.shape_dim();
        for group in [Algebra::Abelian(2), Algebra::Se2, Algebra::Abelian(3), Algebra::Se3] {
            if group == Algebra::Se3 && d > 2 {
                continue;
            }
            let dim = group.dim();
            let quads = synthetic_quads(&mesh, dim, &mut rng);
            let tr = ShapeTranscription::new(group, &mesh, &quads, TAU).unwrap();
            // Initial maps as the solver makes them: a rotation rate about +y per direction for SE(2)
            // and about one body axis per direction for SE(3) (winding), any constant velocity for
            // translations.
            let winds = |k: usize, r: usize| match group {
                Algebra::Se2 => k == 2,
                Algebra::Se3 => k == 3 + (r + 1) % 3,
                Algebra::Abelian(_) => true,
            };
            let o0: Vec<Vec<f64>> = (0..d).map(|r| (0..dim).map(|k| if winds(k, r) { (3.0 * rng.next()).round() } else { 0.0 }).collect()).collect();
            let w: Vec<f64> = (0..tr.coefficients()).map(|i| if i < dim { 0.0 } else { 0.3 * rng.next() }).collect();
            let models = tr.models(&w, &o0);
            let n = tr.coefficients() - dim;
            // Coefficient c moves unknown tr.unknown(c) (the order is the transcription's).
            let shifted = |c: usize, h: f64| {
                let mut v = w.clone();
                v[c] += h;
                tr.functionals(&v, &o0)
            };
            let h = 1e-6;
            let (mut ge, mut gb) = (0.0f64, 0.0f64);
            for c in dim..tr.coefficients() {
                let i = tr.unknown(c).unwrap();
                let (cp, jp) = shifted(c, h);
                let (cm, jm) = shifted(c, -h);
                ge = ge.max(((cp - cm) / (2.0 * h) - models.e[i]).abs());
                gb = gb.max(((jp - jm) / (2.0 * h) - models.b[i]).abs());
            }
            let (se, sb) = (max_abs(&models.e), max_abs(&models.b));
            assert!(ge <= 1e-6 * se && gb <= 1e-6 * sb, "d = {d}, {group:?}: gradients off by {ge:e} (of {se:e}), {gb:e} (of {sb:e})");
            let delta: Vec<f64> = (0..n).map(|_| 1e-3 * rng.next()).collect();
            let mut moved = w.clone();
            tr.apply(&mut moved, &delta);
            let ((c0, j0), (c1, j1)) = (tr.functionals(&w, &o0), tr.functionals(&moved, &o0));
            let dot = |g: &[f64]| g.iter().zip(&delta).map(|(a, b)| a * b).sum::<f64>();
            let rc = c1 - c0 - dot(&models.e) - 0.5 * quadratic(&tr, &models.d, &delta);
            let rj = j1 - j0 - dot(&models.b) - 0.5 * quadratic(&tr, &models.a, &delta);
            println!(
                "d = {d}, {group:?}: {n} unknowns, gradient errors {ge:.1e} / {gb:.1e}, second-order remainders {rc:.1e} / {rj:.1e} (C − C0 = {:.1e})",
                c1 - c0
            );
            // SE(3)'s Gauss–Newton Hessian leaves out more curvature of Ω than SE(2)'s at this
            // linearization point (remainder ~2e-3 of J − J0, where SE(2)'s bound is 1e-3); it is
            // checked against the dense Gauss–Newton assembly to 1e-12 in src/transcription/nd.rs
            // (se3_models_match_the_dense_assembly), here only its gradients.
            if group != Algebra::Se3 {
                let tol = if group.is_abelian() { 1e-10 * c0.abs().max(j0.abs()) } else { 1e-3 * (c1 - c0).abs().max((j1 - j0).abs()) };
                assert!(rc.abs() <= tol && rj.abs() <= tol, "d = {d}, {group:?}: remainders {rc:e}, {rj:e} (tol {tol:e})");
            }
        }
    }
}

/// A planar SE(2) problem embedded in SE(3) (its geometry on the x–z-plane coordinates
/// [v_x, v_z, ω_y], positive-definite blocks of their own on [v_y, ω_x, ω_z], see
/// common::embedded::se2_in_se3) has the SE(2) transcription's answer: the same models on the
/// plane's coefficients at each Gauss–Newton iterate, the same minimizer with ζ_out = 0, the same
/// C and J; on the 1-D shape space and embedded in 2-D with a trivial second factor (d = 2). (The
/// iterates themselves are not compared: where the cost decides, the step amplifies the models'
/// 1e-13 differences by the conditioning of D + εA, ~1e8 for the 2-D aerial manipulator, and
/// later steps correct them.)
#[test]
fn a_planar_problem_embedded_in_se3_has_the_se2_answer() {
    use common::embedded::{OUT_OF_PLANE, PLANE, se2_in_se3};
    use geoflat::transcription::Algebra;
    // The aerial manipulator without and with a winding about +y (ω0 = (0, 0, 0, 0, −1, 0) in SE(3)).
    for (name, b, winding) in [("aerial manipulator", am_bundle(), 0), ("wound aerial manipulator", am_bundle(), -1)] {
        assert_eq!(Algebra::from(&b.group), Algebra::Se2);
        let o2 = omega0(&b.group, winding, &geoflat::section::PLANAR_AXIS);
        let o3 = vec![0.0, 0.0, 0.0, 0.0, winding as f64, 0.0];
        let space = ShapeSpace::new(vec![b.space.factors()[0], ShapeDomain::Interval { lower: 0.0, upper: 1.0 }]).unwrap();
        for d in [1, 2] {
            let mesh = TensorMesh::new(&if d == 1 { ShapeSpace::new(vec![b.space.factors()[0]]).unwrap() } else { space.clone() }, &[8, 2][..d]).unwrap();
            let q2 = quads_nd(&b, &mesh);
            let q3 = se2_in_se3(&q2);
            let t2 = ShapeTranscription::new(Algebra::Se2, &mesh, &q2, TAU).unwrap();
            let t3 = ShapeTranscription::new(Algebra::Se3, &mesh, &q3, TAU).unwrap();
            let (o2s, o3s): (Vec<Vec<f64>>, Vec<Vec<f64>>) =
                (0..d).map(|r| if r == 0 { (o2.clone(), o3.clone()) } else { (vec![0.0; 3], vec![0.0; 6]) }).unzip();
            let scalar = t2.coefficients() / 3;
            let (mut w2, mut w3) = (vec![0.0; 3 * scalar], vec![0.0; 6 * scalar]);
            let mut model_gap: f64 = 0.0;
            let mut last_step = 0.0;
            // Largest |ζ_plane(SE(3)) − ζ(SE(2))| and |ζ_out| over the coefficients.
            let gaps = |w2: &[f64], w3: &[f64]| {
                let (mut plane, mut out): (f64, f64) = (0.0, 0.0);
                for dof in 0..scalar {
                    for k in 0..3 {
                        plane = plane.max((w2[dof * 3 + k] - w3[dof * 6 + PLANE[k]]).abs());
                        out = out.max(w3[dof * 6 + OUT_OF_PLANE[k]].abs());
                    }
                }
                (plane, out)
            };
            for it in 0..30 {
                let (m2, m3) = (t2.models(&w2, &o2s), t3.models(&w3, &o3s));
                if it < 3 || it == 29 {
                    // At the SE(2) iterate embedded (ζ_out = 0), the plane's block of the SE(3)
                    // models is the SE(2) models.
                    let mut embedded = vec![0.0; 6 * scalar];
                    for (c, x) in w2.iter().enumerate() {
                        embedded[(c / 3) * 6 + PLANE[c % 3]] = *x;
                    }
                    let m3 = t3.models(&embedded, &o3s);
                    let scale = max_abs(&m2.d).max(max_abs(&m2.a)).max(max_abs(&m2.e)).max(max_abs(&m2.b));
                    for c in 3..3 * scalar {
                        let (i2, i3) = (t2.unknown(c).unwrap(), t3.unknown((c / 3) * 6 + PLANE[c % 3]).unwrap());
                        model_gap = model_gap.max((m2.e[i2] - m3.e[i3]).abs()).max((m2.b[i2] - m3.b[i3]).abs());
                        for c2 in 3..3 * scalar {
                            let (j2, j3) = (t2.unknown(c2).unwrap(), t3.unknown((c2 / 3) * 6 + PLANE[c2 % 3]).unwrap());
                            if let (Some(k2), Some(k3)) = (t2.pattern().index(i2, j2), t3.pattern().index(i3, j3)) {
                                model_gap = model_gap.max((m2.d[k2] - m3.d[k3]).abs()).max((m2.a[k2] - m3.a[k3]).abs());
                            }
                        }
                    }
                    assert!(model_gap <= 1e-11 * scale, "{name}, d = {d}, iterate {it}: plane models differ by {model_gap:e} (of {scale:e})");
                    // The step's scalarization ε = τ max diag D / max diag A is the plane's.
                    let diag_max = |t: &ShapeTranscription, x: &[f64]| (0..t.pattern().n()).map(|i| x[t.pattern().index(i, i).unwrap()]).fold(0.0, f64::max);
                    let (e2, e3) = (diag_max(&t2, &m2.d) / diag_max(&t2, &m2.a), diag_max(&t3, &m3.d) / diag_max(&t3, &m3.a));
                    assert!((e2 - e3).abs() <= 1e-12 * e2, "{name}, d = {d}: ε/τ {e2} vs {e3}");
                }
                let s2 = t2.step(&m2).unwrap().delta;
                let s3 = t3.step(&m3).unwrap().delta;
                last_step = t2.apply(&mut w2, &s2).max(t3.apply(&mut w3, &s3));
            }
            let (c2, j2) = t2.functionals(&w2, &o2s);
            let (c3, j3) = t3.functionals(&w3, &o3s);
            let (plane, out) = gaps(&w2, &w3);
            let size = max_abs(&w2).max(1.0);
            println!(
                "{name}, d = {d}: SE(2) C {c2:.3e}, J {j2:.9e}; SE(3) C {c3:.3e}, J {j3:.9e}; plane |Δζ| {plane:.1e}, |ζ_out| {out:.1e}, models {model_gap:.1e}, last step {last_step:.1e}"
            );
            // Where Gauss–Newton still creeps along the directions the cost decides (the aerial
            // manipulator at d = 2: steps ~1e-6 at 30 iterations, a rate ~0.9), the two runs'
            // round-off differences stay as far apart as ~10 steps each from the common limit.
            assert!(plane <= 1e-8 * size + 20.0 * last_step && out <= 1e-12 * size, "{name}, d = {d}: plane differs by {plane:e}, ζ_out {out:e}");
            assert!((j2 - j3).abs() <= 1e-9 * j2.abs() && (c2 - c3).abs() <= 1e-9 * j2.abs(), "{name}, d = {d}: C {c2} vs {c3}, J {j2} vs {j3}");
        }
    }
}
