//! Pointwise geometry over the shape space, in the reference trivialization q = g · q0(s) at g = e:
//! trivialized metric blocks m(s), locked inertia I(s), local mechanical connection A(s), horizontal
//! shape metric G(s) = m - A^T I A, the underactuation distribution Delta = span{X, nabla_Y X}
//! (Levi-Civita connection of the kinetic-energy metric, X in UQ = ker F) and
//! K(s) = sum_i P_i^T P_i for a metric-orthonormal basis of Delta.
//! Ordering of trivialized coordinates: (d/ds, Lie algebra basis).

use crate::bundle::{Bundle, planar_pose};
use crate::lie::Planar;
use crate::real::Real;
use nalgebra::{DMatrix, DVector};

/// Relative eigenvalue threshold for the rank of Delta.
pub const RANK_TOL: f64 = 1e-9;

/// Geometry at one shape.
#[derive(Clone, Debug)]
pub struct ShapeGeometry {
    pub s: f64,
    /// Configuration q0(s) (reference link at the identity).
    pub q: Vec<f64>,
    /// T = dq/d(s, xi) at q0(s) (nq x nq).
    pub t: DMatrix<f64>,
    /// Trivialized metric T^T M T.
    pub metric: DMatrix<f64>,
    pub m: f64,
    pub locked_inertia: DMatrix<f64>,
    pub connection: DVector<f64>,
    pub shape_metric: f64,
    pub rank_delta: usize,
    /// Sum P_i^T P_i in trivialized coordinates.
    pub k: DMatrix<f64>,
    /// System COM (x, z) in the reference frame.
    pub com: [f64; 2],
}

/// Solve M x = b for small dense SPD matrices (LU fallback).
fn solve(m: &DMatrix<f64>, b: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    if let Some(ch) = m.clone().cholesky() {
        return Some(ch.solve(b));
    }
    m.clone().lu().solve(b)
}

/// A basis vector field of UQ = ker F near q: the column of the Euclidean projector onto ker F with
/// the largest norm at q (smooth nearby). Returns (column index to use).
pub fn ukernel_column(f: &DMatrix<f64>) -> usize {
    let p = kernel_projector(f);
    let mut best = (0, -1.0);
    for c in 0..p.ncols() {
        let n = p.column(c).norm();
        if n > best.1 {
            best = (c, n);
        }
    }
    best.0
}

/// Column `col` of ∂P along each ∂F in `df` for P = I − F A Fᵀ, A = (FᵀF)⁻¹ (see
/// [`kernel_projector`]): ∂P = −(∂F B + Bᵀ ∂Fᵀ − Bᵀ (∂Fᵀ F + Fᵀ ∂F) B) with B = A Fᵀ.
fn kernel_projector_column_derivatives(f: &DMatrix<f64>, df: &[DMatrix<f64>], col: usize) -> Vec<DVector<f64>> {
    let ftf = f.transpose() * f;
    let a = ftf.clone().try_inverse().unwrap_or_else(|| DMatrix::zeros(ftf.nrows(), ftf.ncols()));
    let b = &a * f.transpose();
    let bc = b.column(col).into_owned();
    let fbc = f * &bc;
    df.iter()
        .map(|dfj| {
            let dbc = dfj * &bc;
            let sym = dfj.tr_mul(&fbc) + f.tr_mul(&dbc);
            -(dbc + b.tr_mul(&(dfj.row(col).transpose() - sym)))
        })
        .collect()
}

/// Euclidean projector onto ker F^T (F: nq x inputs, columns are generalized forces).
pub fn kernel_projector<T: Real>(f: &DMatrix<T>) -> DMatrix<T> {
    let n = f.nrows();
    let ftf = f.transpose() * f;
    let inv = ftf.clone().try_inverse().unwrap_or_else(|| DMatrix::zeros(ftf.nrows(), ftf.ncols()));
    DMatrix::identity(n, n) - f * inv * f.transpose()
}

impl Bundle {
    /// Geometry at shape `s` in the trivialization of link `reference`.
    pub fn geometry(&self, s: f64, reference: usize) -> ShapeGeometry {
        let n = self.nq();
        let dim_g = self.group.dim();
        let q = self.configuration_at(s, &Planar::identity(), reference);
        // T = [dq0/ds | generators]
        let qd = self.configuration_at(crate::real::variable(s), &Planar::identity(), reference);
        let mut t = DMatrix::zeros(n, n);
        for i in 0..n {
            t[(i, 0)] = qd[i].eps;
        }
        t.view_mut((0, 1), (n, dim_g)).copy_from(&self.generators(&q));
        // M, ∂M/∂q_j, F, ∂F/∂q_j in closed form from one kinematics pass (see model::crba).
        let model = &self.model;
        let mut kin = model.kinematics(&q);
        let mut mm = DMatrix::zeros(n, n);
        model.mass_matrix_into(&mut kin, &mut mm);
        let mut dm = vec![DMatrix::zeros(n, n); n];
        model.mass_matrix_derivatives_into(&kin, &mut dm);
        let f = self.input_matrix_at(&kin);
        let mut df = vec![DMatrix::zeros(n, f.ncols()); n];
        self.input_matrix_derivatives_into(&kin, &mut df);
        let col = ukernel_column(&f);
        let x = kernel_projector(&f).column(col).into_owned();
        let dx = kernel_projector_column_derivatives(&f, &df, col);
        // Christoffel symbols of the first kind contracted with X: C_l(j) = Gamma_{l, j i} X^i.
        let minv_rhs = |rhs: &DMatrix<f64>| solve(&mm, rhs).unwrap_or_else(|| DMatrix::zeros(n, rhs.ncols()));
        let mut span = DMatrix::zeros(n, n + 1);
        span.set_column(0, &x);
        let mut first_kind = DMatrix::zeros(n, n);
        for j in 0..n {
            for l in 0..n {
                let mut acc = 0.0;
                for i in 0..n {
                    acc += 0.5 * (dm[j][(l, i)] + dm[i][(l, j)] - dm[l][(i, j)]) * x[i];
                }
                first_kind[(l, j)] = acc;
            }
        }
        let gamma_x = minv_rhs(&first_kind); // column j: Gamma^k_{j i} X^i
        for j in 0..n {
            let v = &dx[j] + gamma_x.column(j);
            span.set_column(j + 1, &v);
        }
        // Metric-orthonormal basis of Delta with rank detection.
        let gram = span.transpose() * &mm * &span;
        let eig = gram.symmetric_eigen();
        let lmax = eig.eigenvalues.max().max(1e-300);
        let mut basis = Vec::new();
        for (i, lam) in eig.eigenvalues.iter().enumerate() {
            if *lam > RANK_TOL * lmax {
                basis.push(&span * eig.eigenvectors.column(i) / lam.sqrt());
            }
        }
        let rank_delta = basis.len();
        let mut kq = DMatrix::zeros(n, n);
        for u in &basis {
            let mu = &mm * u;
            kq += &mu * mu.transpose();
        }
        let metric = t.transpose() * &mm * &t;
        let k = t.transpose() * kq * &t;
        let m = metric[(0, 0)];
        let locked_inertia = metric.view((1, 1), (dim_g, dim_g)).into_owned();
        let ia = metric.view((1, 0), (dim_g, 1)).into_owned();
        let connection = solve(&locked_inertia, &ia).unwrap_or_else(|| DMatrix::zeros(dim_g, 1)).column(0).into_owned();
        let shape_metric = m - ia.column(0).dot(&connection);
        let c = model.com(&kin);
        ShapeGeometry { s, q, t, metric, m, locked_inertia, connection, shape_metric, rank_delta, k, com: [c.x, c.z] }
    }

    /// Transition map chi(s) from the reference trivialization to that of `link` (g_link = g chi(s))
    /// and its right-trivialized derivative chi' chi^-1: the local form of the canonical flat
    /// connection of `link`'s frame.
    pub fn frame_connection(&self, s: f64, reference: usize, link: usize) -> (Planar<f64>, Vec<f64>) {
        let qd = self.configuration_at(crate::real::variable(s), &Planar::identity(), reference);
        let (r, p) = self.model.link_pose(&qd, link);
        let chi = self.group.project(&planar_pose(&r, &p));
        let re = chi.re();
        let a = self.group.spatial_velocity(&re, chi.angle.eps, [chi.t[0].eps, chi.t[1].eps]);
        (re, a)
    }
}

/// The kernel direction N of Fᵀ (F: nq × k generalized-force columns) as a smooth function of F:
/// for k = nq − 1 the generalized cross product (cofactors, N_i = (−1)ⁱ det F without row i),
/// otherwise the column of the projector I − F (FᵀF)⁻¹ Fᵀ chosen at the value part.
pub fn kernel_vector<T: Real>(f: &DMatrix<T>) -> Vec<T> {
    let (n, k) = f.shape();
    if k + 1 == n && n <= 4 {
        // Cofactors by explicit minors (no allocation).
        return (0..n)
            .map(|i| {
                let mut r = [0usize; 3];
                for (slot, row) in r.iter_mut().zip((0..n).filter(|&row| row != i)) {
                    *slot = row;
                }
                let e = |a: usize, b: usize| f[(r[a], b)];
                let d = match k {
                    1 => e(0, 0),
                    2 => e(0, 0) * e(1, 1) - e(0, 1) * e(1, 0),
                    _ => {
                        e(0, 0) * (e(1, 1) * e(2, 2) - e(1, 2) * e(2, 1)) - e(0, 1) * (e(1, 0) * e(2, 2) - e(1, 2) * e(2, 0))
                            + e(0, 2) * (e(1, 0) * e(2, 1) - e(1, 1) * e(2, 0))
                    }
                };
                if i % 2 == 0 { d } else { -d }
            })
            .collect();
    }
    if k + 1 == n {
        return (0..n)
            .map(|i| {
                let d = f.clone().remove_row(i).determinant();
                if i % 2 == 0 { d } else { -d }
            })
            .collect();
    }
    let p = kernel_projector(f);
    let col = ukernel_column(&f.map(|x| x.re()));
    p.column(col).iter().copied().collect()
}
