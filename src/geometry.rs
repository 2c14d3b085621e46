//! Pointwise geometry over the shape space, in the reference trivialization q = g · q0(s) at g = e:
//! trivialized metric blocks m(s), locked inertia I(s), local mechanical connection A(s), horizontal
//! shape metric G(s) = m - A^T I A, the underactuation distribution Delta = span{X, nabla_Y X}
//! (Levi-Civita connection of the kinetic-energy metric, X in UQ = ker F) and
//! K(s) = sum_i P_i^T P_i for a metric-orthonormal basis of Delta.
//! Ordering of trivialized coordinates: (d/ds, Lie algebra basis).
//!
//! Tangent vectors are in velocity coordinates (length nv): coordinate rates, and for a floating
//! joint its body twist. Those frame fields are left-invariant on SE(3), so M and F do not change
//! along them and their brackets are SE(3)'s: the Levi-Civita connection carries the bracket
//! terms of the Koszul formula.

use crate::bundle::Bundle;
use crate::lie::{LieGroup, Motion, Se3};
use crate::model::JointKind;
use crate::real::Real;
use nalgebra::{DMatrix, DVector};
use num_dual::Dual64;

/// Relative eigenvalue threshold for the rank of Delta.
pub const RANK_TOL: f64 = 1e-9;

/// Geometry at one shape (d shape coordinates).
#[derive(Clone, Debug)]
pub struct ShapeGeometry {
    /// The shape point (d coordinates).
    pub s: Vec<f64>,
    /// Configuration q0(s) (reference link at the identity).
    pub q: Vec<f64>,
    /// T = dq/d(s, xi) at q0(s) (nv x nv, velocity coordinates): columns ∂q0/∂s_i (i < d), then
    /// the generators.
    pub t: DMatrix<f64>,
    /// Trivialized metric T^T M T.
    pub metric: DMatrix<f64>,
    /// The shape block m(s) of the metric (d x d).
    pub m: DMatrix<f64>,
    /// Locked inertia 𝕀 (dim G × dim G) in the reference trivialization.
    pub locked_inertia: DMatrix<f64>,
    /// Local mechanical connection, dim G x d: column i is 𝔸(∂_i).
    pub connection: DMatrix<f64>,
    /// Horizontal shape metric 𝔾 = m - 𝔸ᵀ 𝕀 𝔸 (d x d).
    pub shape_metric: DMatrix<f64>,
    /// Rank of the underactuation distribution Δ at this point.
    pub rank_delta: usize,
    /// Sum P_i^T P_i in trivialized coordinates.
    pub k: DMatrix<f64>,
    /// System COM in the world at q0(s) (the reference link's group component at the identity), m.
    pub com: [f64; 3],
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

/// `count` columns of the Euclidean projector onto ker Fᵀ that span it at F, chosen greedily
/// (largest norm, then largest part orthogonal to those chosen): smooth nearby.
pub fn ukernel_columns(f: &DMatrix<f64>, count: usize) -> Vec<usize> {
    spanning_columns(&kernel_projector(f), count)
}

/// `count` columns of the projector `p` that span its range, chosen greedily (largest norm, then
/// largest part orthogonal to those chosen).
pub fn spanning_columns(p: &DMatrix<f64>, count: usize) -> Vec<usize> {
    let mut chosen: Vec<usize> = Vec::with_capacity(count);
    let mut basis: Vec<DVector<f64>> = Vec::with_capacity(count);
    for _ in 0..count.min(p.ncols()) {
        let mut best = (usize::MAX, -1.0, DVector::zeros(p.nrows()));
        for c in (0..p.ncols()).filter(|c| !chosen.contains(c)) {
            let mut v = p.column(c).into_owned();
            for b in &basis {
                v -= b * b.dot(&v);
            }
            let n = v.norm();
            if n > best.1 {
                best = (c, n, v);
            }
        }
        if best.0 == usize::MAX {
            break;
        }
        chosen.push(best.0);
        basis.push(best.2 / best.1.max(1e-300));
    }
    chosen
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
    /// Geometry at shape `s` (d coordinates) in the trivialization of link `reference`.
    pub fn geometry(&self, s: &[f64], reference: usize) -> ShapeGeometry {
        let n = self.model.nv();
        let d = self.shape_dim();
        let dim_g = self.group.dim();
        let q = self.configuration_at(s, &Motion::identity(), reference);
        // T = [∂q0/∂s_i | generators], one dual pass per shape direction.
        let mut t = DMatrix::zeros(n, n);
        for i in 0..d {
            let qd = self.configuration_at(&crate::real::variables(s, i), &Motion::identity(), reference);
            t.set_column(i, &DVector::from_vec(self.model.tangent(&qd)));
        }
        t.view_mut((0, d), (n, dim_g)).copy_from(&self.generators(&q));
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
        let projector = kernel_projector(&f);
        // The floating joints' first velocity coordinates and se(3)'s brackets [e_a, e_b].
        let floating: Vec<usize> = model.joints.iter().filter(|j| j.kind == JointKind::Floating).map(|j| j.idx_v).collect();
        let unit = |a: usize| -> Vec<f64> { (0..6).map(|k| if k == a { 1.0 } else { 0.0 }).collect() };
        let brackets: Vec<Vec<Vec<f64>>> =
            if floating.is_empty() { Vec::new() } else { (0..6).map(|a| (0..6).map(|b| Se3.ad(&unit(a), &unit(b))).collect()).collect() };
        let cols = ukernel_columns(&f, n.saturating_sub(f.ncols()).max(1));
        // Δ = span{X_a, ∇_{e_j} X_a}: per unactuated field X_a, its value and covariant derivatives
        // ∂_j X_a + Γ(e_j, X_a).
        let minv_rhs = |rhs: &DMatrix<f64>| solve(&mm, rhs).unwrap_or_else(|| DMatrix::zeros(n, rhs.ncols()));
        let mut span = DMatrix::zeros(n, cols.len() * (n + 1));
        for (a, &col) in cols.iter().enumerate() {
            let x = projector.column(col).into_owned();
            let dx = kernel_projector_column_derivatives(&f, &df, col);
            // Christoffel symbols of the first kind contracted with X: C_l(j) = Gamma_{l, j i} X^i.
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
            // Koszul's bracket terms, ½ X^i (g([E_j, E_i], E_l) − g([E_j, E_l], E_i) − g([E_i, E_l], E_j)),
            // nonzero where two of the fields are velocities of one floating joint.
            if !floating.is_empty() {
                let bracket_dot = |a: usize, b: usize, row: usize| -> f64 {
                    match floating.iter().find(|&&f0| (f0..f0 + 6).contains(&a) && (f0..f0 + 6).contains(&b)) {
                        Some(&f0) => (0..6).map(|k| brackets[a - f0][b - f0][k] * mm[(f0 + k, row)]).sum(),
                        None => 0.0,
                    }
                };
                for j in 0..n {
                    for l in 0..n {
                        let mut acc = 0.0;
                        for i in (0..n).filter(|&i| x[i] != 0.0) {
                            acc += x[i] * (bracket_dot(j, i, l) - bracket_dot(j, l, i) - bracket_dot(i, l, j));
                        }
                        first_kind[(l, j)] += 0.5 * acc;
                    }
                }
            }
            let gamma_x = minv_rhs(&first_kind); // column j: Gamma^k_{j i} X^i
            let base = a * (n + 1);
            span.set_column(base, &x);
            for j in 0..n {
                let v = &dx[j] + gamma_x.column(j);
                span.set_column(base + j + 1, &v);
            }
        }
        // Metric-orthonormal basis of Delta with rank detection. Columns whose metric norm is below
        // 1e-12 of the largest cannot lift an eigenvalue over RANK_TOL (their squares are 1e-24) and
        // are dropped first: left in, their cascades of tiny entries (1e-60 … 1e-130) can make the
        // symmetric eigensolver return NaN.
        let norms: Vec<f64> = (0..span.ncols()).map(|c| span.column(c).dot(&(&mm * span.column(c))).max(0.0).sqrt()).collect();
        let largest = norms.iter().copied().fold(0.0, f64::max);
        let kept: Vec<usize> = (0..span.ncols()).filter(|&c| norms[c] > 1e-12 * largest).collect();
        let span = span.select_columns(&kept);
        let gram = span.transpose() * &mm * &span;
        let eig = gram.symmetric_eigen();
        let lmax = eig.eigenvalues.iter().copied().filter(|x| x.is_finite()).fold(1e-300, f64::max);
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
        let c = model.com(&kin);
        ShapeGeometry::from_blocks(s.to_vec(), q, t, metric, rank_delta, k, [c.x, c.y, c.z], d)
    }

    /// Transition map chi(s) from the reference trivialization to that of `link` (g_link = g chi(s))
    /// and its right-trivialized derivatives ∂_i chi chi^-1 (dim G x d, column i): the local form of
    /// the canonical flat connection of `link`'s frame. `origin`: the link's own frame (a cost
    /// frame); otherwise the trivialization `link` induces ([`Bundle::link_group_component`]).
    pub fn frame_connection(&self, s: &[f64], reference: usize, link: usize, origin: bool) -> (Motion<f64>, DMatrix<f64>) {
        let d = s.len();
        let mut a = DMatrix::zeros(self.group.dim(), d);
        let mut chi_re = Motion::identity();
        for i in 0..d {
            let qd = self.configuration_at(&crate::real::variables(s, i), &Motion::identity(), reference);
            let chi = if origin {
                let (r, t) = self.model.link_pose(&qd, link);
                self.group.project(&Motion { r, t })
            } else {
                self.link_group_component(&qd, link)
            };
            chi_re = chi.re();
            let dot = Motion { r: chi.r.map(|x: Dual64| x.eps), t: chi.t.map(|x: Dual64| x.eps) };
            let col = self.group.spatial_velocity(&chi_re, &dot);
            for (k, v) in col.iter().enumerate() {
                a[(k, i)] = *v;
            }
        }
        (chi_re, a)
    }
}

impl ShapeGeometry {
    /// The blocks that follow from the trivialized metric: m (d x d), 𝕀, 𝔸 = 𝕀⁻¹ (metric's G-shape
    /// block) and 𝔾 = m − 𝔸ᵀ 𝕀 𝔸.
    #[allow(clippy::too_many_arguments)]
    pub fn from_blocks(
        s: Vec<f64>,
        q: Vec<f64>,
        t: DMatrix<f64>,
        metric: DMatrix<f64>,
        rank_delta: usize,
        k: DMatrix<f64>,
        com: [f64; 3],
        d: usize,
    ) -> ShapeGeometry {
        let dim_g = metric.nrows() - d;
        let m = metric.view((0, 0), (d, d)).into_owned();
        let locked_inertia = metric.view((d, d), (dim_g, dim_g)).into_owned();
        let ia = metric.view((d, 0), (dim_g, d)).into_owned();
        let connection = solve(&locked_inertia, &ia).unwrap_or_else(|| DMatrix::zeros(dim_g, d));
        let shape_metric = &m - ia.transpose() * &connection;
        ShapeGeometry { s, q, t, metric, m, locked_inertia, connection, shape_metric, rank_delta, k, com }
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
