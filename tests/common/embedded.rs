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
