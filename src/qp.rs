//! The lexicographic QP of one re-linearization step, sparse: minimize the cost J(δ) = ½δᵀAδ + bᵀδ
//! among the minimizers of the orthogonality functional C(δ) = ½δᵀDδ + eᵀδ.
//!
//! D is positive semidefinite and numerically rank-deficient when rank Δ < dim G: its small
//! eigenvalues decay continuously from round-off level (~1e-14 λmax) upwards, and enforcing the
//! near-null ones would let round-off choose the free directions. The step is therefore the
//! minimizer of the scalarization C + εJ,
//!
//!   (D + εA) δ = −(e + εb),   ε = τ · max diag D / max diag A,
//!
//! one sparse Cholesky factorization (faer, supernodal; the symbolic analysis is done once per
//! pattern and reused across iterations and candidates). Directions in which C curves less than
//! about τ relative to its stiffest direction are decided by the cost, the others by C: the soft
//! form of the relative eigenvalue threshold τ (`solver.null_tolerance`) of a rank-revealing
//! solve. Alone it leaves an O(τ) bias where C is stiff; two multiplier updates (method of
//! multipliers on Dδ + e = 0, each one more solve with the same factor) remove it. Round-off in
//! the directions the cost decides grows like 1e-16/τ, the bias like τ: τ = 1e-7 balances them (a
//! study over 1e-14..3e-7 is in the commit that introduced this solver).
//!
//! Matrices are symmetric, stored as their upper triangle in compressed sparse columns over a
//! [`SymmetricPattern`] that the finite-element assembly builds from its element cliques.

use crate::error::{Error, Result};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::{CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// The sparsity pattern of a symmetric matrix: upper triangle (row ≤ column), compressed sparse
/// columns with sorted row indices.
#[derive(Clone, Debug)]
pub struct SymmetricPattern {
    n: usize,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
}

impl SymmetricPattern {
    /// The pattern of Σ_k (dense block on clique k): every pair of indices within one clique is a
    /// nonzero. Indices `None` (fixed degrees of freedom) are left out; all others must be < `n`.
    pub fn from_cliques<'c>(n: usize, cliques: impl IntoIterator<Item = &'c [Option<usize>]>) -> SymmetricPattern {
        let mut cols: Vec<Vec<usize>> = vec![Vec::new(); n];
        for clique in cliques {
            for &gi in clique.iter().flatten() {
                for &gj in clique.iter().flatten() {
                    if gi <= gj {
                        cols[gj].push(gi);
                    }
                }
            }
        }
        // The diagonal is always stored (the regularized matrix is positive definite).
        for (j, c) in cols.iter_mut().enumerate() {
            c.push(j);
            c.sort_unstable();
            c.dedup();
        }
        let mut colptr = Vec::with_capacity(n + 1);
        colptr.push(0);
        let mut rowval = Vec::new();
        for c in cols {
            rowval.extend(c);
            colptr.push(rowval.len());
        }
        SymmetricPattern { n, colptr, rowval }
    }

    pub fn n(&self) -> usize {
        self.n
    }

    pub fn nnz(&self) -> usize {
        self.rowval.len()
    }

    /// Position of entry (i, j) (either order) among the stored values.
    pub fn index(&self, i: usize, j: usize) -> Option<usize> {
        let (r, c) = if i <= j { (i, j) } else { (j, i) };
        if c >= self.n {
            return None;
        }
        let (lo, hi) = (self.colptr[c], self.colptr[c + 1]);
        self.rowval[lo..hi].binary_search(&r).ok().map(|k| lo + k)
    }

    fn diagonal(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.n).map(|j| self.colptr[j + 1] - 1)
    }

    /// y = M x for the symmetric M whose upper triangle is `values`.
    pub fn mul(&self, values: &[f64], x: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; self.n];
        for j in 0..self.n {
            for k in self.colptr[j]..self.colptr[j + 1] {
                let i = self.rowval[k];
                y[i] += values[k] * x[j];
                if i != j {
                    y[j] += values[k] * x[i];
                }
            }
        }
        y
    }

    fn faer(&self) -> SymbolicSparseColMatRef<'_, usize> {
        SymbolicSparseColMatRef::new_checked(self.n, self.n, &self.colptr, None, &self.rowval)
    }
}

/// Multiplier updates per step (see [`StepSolver::solve`]).
const MULTIPLIER_UPDATES: usize = 2;

/// Outcome of one step.
#[derive(Clone, Debug)]
pub struct StepSolution {
    pub delta: Vec<f64>,
}

/// Sparse solver of the lexicographic step on one pattern (symbolic factorization reused).
pub struct StepSolver {
    pattern: SymmetricPattern,
    symbolic: SymbolicCholesky<usize>,
    tolerance: f64,
}

impl StepSolver {
    /// `tolerance`: τ, the relative curvature of C below which the cost decides a direction.
    pub fn new(pattern: SymmetricPattern, tolerance: f64) -> Result<StepSolver> {
        // Supernodal always: the element cliques make dense blocks (BLAS-3 kernels), where the
        // up-looking simplicial factorization spends its time on the elimination reach.
        let params = CholeskySymbolicParams { supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL, ..Default::default() };
        let symbolic = factorize_symbolic_cholesky(pattern.faer(), Side::Upper, SymmetricOrdering::Amd, params)
            .map_err(|e| Error::Numerical(format!("sparse Cholesky analysis: {e:?}")))?;
        Ok(StepSolver { pattern, symbolic, tolerance })
    }

    pub fn pattern(&self) -> &SymmetricPattern {
        &self.pattern
    }

    /// Solve the step for C = ½δᵀDδ + eᵀδ and J = ½δᵀAδ + bᵀδ (D, A as values over the pattern).
    pub fn solve(&self, d: &[f64], e: &[f64], a: &[f64], b: &[f64]) -> Result<StepSolution> {
        let p = &self.pattern;
        let nnz = p.nnz();
        if d.len() != nnz || a.len() != nnz || e.len() != p.n || b.len() != p.n {
            return Err(Error::Numerical("QP step: matrix and pattern sizes differ".into()));
        }
        if d.iter().chain(e).chain(a).chain(b).any(|x| !x.is_finite()) {
            return Err(Error::Numerical("the QP has non-finite entries (singular geometry on the mesh?)".into()));
        }
        let dmax = p.diagonal().map(|k| d[k]).fold(0.0, f64::max);
        let amax = p.diagonal().map(|k| a[k]).fold(0.0, f64::max);
        if !(amax > 0.0) {
            return Err(Error::Numerical("the cost of the QP step is zero (no locked inertia?)".into()));
        }
        // With D = 0 (nothing to make orthogonal) the cost alone decides.
        let epsilon = if dmax > 0.0 { self.tolerance * dmax / amax } else { 1.0 };
        let h: Vec<f64> = d.iter().zip(a).map(|(x, y)| x + epsilon * y).collect();
        let rhs: Vec<f64> = e.iter().zip(b).map(|(x, y)| -(x + epsilon * y)).collect();
        let matrix = SparseColMatRef::new(p.faer(), &h);
        let sym = &self.symbolic;
        let scratch = sym.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()).or(sym.solve_in_place_scratch::<f64>(1, Par::Seq));
        let mut buffer = MemBuffer::try_new(scratch).map_err(|_| Error::Numerical("out of memory for the sparse Cholesky workspace".into()))?;
        let mut values = vec![0.0; sym.len_val()];
        let llt = sym
            .factorize_numeric_llt(&mut values, matrix, Side::Upper, Default::default(), Par::Seq, MemStack::new(&mut buffer), Default::default())
            .map_err(|e| Error::Numerical(format!("the QP step is not positive definite (sparse Cholesky: {e:?})")))?;
        let buffer = std::cell::RefCell::new(buffer);
        let solve = |rhs: &[f64]| {
            let mut v = rhs.to_vec();
            let n = v.len();
            llt.solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(v.as_mut_slice(), n, 1),
                Par::Seq,
                MemStack::new(&mut buffer.borrow_mut()),
            );
            v
        };
        let mut delta = solve(&rhs);
        // Method of multipliers on the stationarity Dδ + e = 0: μ ← μ + (Dδ + e)/ε, then
        // (D + εA) δ = −(e + εb + εμ). Removes the O(τ) bias where C is stiff; where C curves
        // less than about ε·A the cost keeps deciding.
        let mut mu = vec![0.0; p.n];
        for _ in 0..MULTIPLIER_UPDATES {
            let dd = p.mul(d, &delta);
            for ((m, x), y) in mu.iter_mut().zip(&dd).zip(e) {
                *m += (x + y) / epsilon;
            }
            let rhs_mu: Vec<f64> = rhs.iter().zip(&mu).map(|(r, m)| r - epsilon * m).collect();
            delta = solve(&rhs_mu);
        }
        if delta.iter().any(|x| !x.is_finite()) {
            return Err(Error::Numerical("the QP step is not finite".into()));
        }
        Ok(StepSolution { delta })
    }
}
