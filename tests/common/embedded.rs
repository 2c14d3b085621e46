//! A 1-D problem's quadrature points on a d-dimensional mesh whose factor 0 is the bundle's shape
//! space and whose further factors are trivial (𝔾 = diag(G, 1), no Δ or connection along them):
//! the embedded-1-D check of the n-D transcription, shared by tests/transcription_nd.rs and
//! benches/transcription.rs (included there by path).
use geoflat::bundle::Bundle;
use geoflat::fem::Basis;
use geoflat::transcription::nd::ShapeQuadPoint;
use nalgebra::DMatrix;

/// The points of `mesh` at `p` Gauss points per element and coordinate, in the trivialization of
/// link `reference`.
pub fn quads_embedded(b: &Bundle, mesh: &impl Basis, p: usize, reference: usize) -> Vec<ShapeQuadPoint> {
    let (d, dim) = (mesh.shape_dim(), b.group.dim());
    mesh.quadrature(p)
        .iter()
        .map(|q| {
            let geo = b.geometry(&q.s[..1], reference);
            let mut g = DMatrix::identity(d, d);
            g[(0, 0)] = geo.shape_metric[(0, 0)];
            // K over (s¹, …, s^d, 𝔤): the 1-D K on (s¹, 𝔤), zero along the trivial directions.
            let mut k = DMatrix::zeros(d + dim, d + dim);
            let at = |i: usize| if i == 0 { 0 } else { i + d - 1 };
            for i in 0..=dim {
                for j in 0..=dim {
                    k[(at(i), at(j))] = geo.k[(i, j)];
                }
            }
            let mut a = DMatrix::zeros(dim, d);
            a.column_mut(0).copy_from(&geo.connection);
            ShapeQuadPoint::new(mesh, q, &g, k, geo.locked_inertia.clone(), a).expect("the mesh's own points")
        })
        .collect()
}

/// Plane coordinates [v_x, v_z, ω_y] of SE(2) among SE(3)'s [v, ω], and the out-of-plane ones.
pub const PLANE: [usize; 3] = [0, 2, 4];
/// [v_y, ω_x, ω_z].
pub const OUT_OF_PLANE: [usize; 3] = [1, 3, 5];

/// An SE(2) problem's points as an SE(3) one: the geometry blocks at the plane coordinates, and
/// positive-definite K and 𝕀 blocks of their own on the out-of-plane coordinates (a tenth of the
/// plane's scale, so that the step's largest curvatures and with them its scalarization ε are the
/// plane's), decoupled from the plane and the shape directions, no connection along them. The
/// reflection y ↦ −y then leaves C and J invariant and fixes the plane's sections: the optimum has
/// ζ_out = 0 and the SE(2) answer in the plane.
pub fn se2_in_se3(quads: &[ShapeQuadPoint]) -> Vec<ShapeQuadPoint> {
    let block = [[0.2, 0.03, -0.02], [0.03, 0.15, 0.025], [-0.02, 0.025, 0.1]];
    quads
        .iter()
        .map(|q| {
            let d = q.s.len();
            assert_eq!(q.locked_inertia.nrows(), 3, "an SE(2) problem");
            let (kscale, iscale) = ((d..d + 3).map(|i| q.k[(i, i)]).sum::<f64>() / 3.0, q.locked_inertia.trace() / 3.0);
            let mut k = DMatrix::zeros(d + 6, d + 6);
            let at = |i: usize| if i < d { i } else { d + PLANE[i - d] };
            for i in 0..d + 3 {
                for j in 0..d + 3 {
                    k[(at(i), at(j))] = q.k[(i, j)];
                }
            }
            let (mut li, mut a) = (DMatrix::zeros(6, 6), DMatrix::zeros(6, d));
            for (x, &i) in PLANE.iter().enumerate() {
                for (y, &j) in PLANE.iter().enumerate() {
                    li[(i, j)] = q.locked_inertia[(x, y)];
                }
                a.row_mut(i).copy_from(&q.cost_connection.row(x));
            }
            for (x, &i) in OUT_OF_PLANE.iter().enumerate() {
                for (y, &j) in OUT_OF_PLANE.iter().enumerate() {
                    k[(d + i, d + j)] = kscale.max(1e-3) * block[x][y];
                    li[(i, j)] = iscale * block[x][y];
                }
            }
            ShapeQuadPoint { k, locked_inertia: li, cost_connection: a, ..q.clone() }
        })
        .collect()
}

/// Smooth synthetic SE(3) geometry at `p` Gauss points per element and coordinate of a mesh of
/// angles (each factor a circle, or any interval), shaped like a spatial free-flyer's: K = PᵀP of
/// rank 5 over (s, 𝔤) (Δ of rank 3 in an 8-dimensional [e; Ω] at d = 2), 𝕀 and 𝔾 positive
/// definite, a connection; every entry a trigonometric polynomial of the shape coordinates.
pub fn synthetic_se3(mesh: &impl Basis, p: usize) -> Vec<ShapeQuadPoint> {
    let d = mesh.shape_dim();
    let wave = |s: &[f64], k: usize| -> f64 {
        let phase = 0.37 * k as f64;
        s.iter().enumerate().map(|(r, x)| ((1 + (k + r) % 3) as f64 * x + phase * (r + 1) as f64).cos() / (1 + r) as f64).sum::<f64>() + 0.1 * (k % 7) as f64
    };
    mesh.quadrature(p)
        .iter()
        .map(|q| {
            let s = &q.s;
            let mut k = 0;
            let mut next = || {
                k += 1;
                wave(s, k)
            };
            let pm = DMatrix::from_fn(5, d + 6, |_, _| next());
            let m = DMatrix::from_fn(6, 6, |_, _| next());
            let l = DMatrix::from_fn(d, d, |_, _| 0.3 * next());
            let g = &l * l.transpose() + DMatrix::identity(d, d);
            let li = &m * m.transpose() + DMatrix::identity(6, 6);
            let a = DMatrix::from_fn(6, d, |_, _| 0.2 * next());
            ShapeQuadPoint::new(mesh, q, &g, pm.transpose() * &pm, li, a).expect("positive-definite metric")
        })
        .collect()
}
