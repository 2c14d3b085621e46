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
//! one sparse Cholesky factorization: an envelope (profile) factorization in the pattern's order
//! where the envelope is within a few times the nonzeros (the banded matrices of a 1-D mesh,
//! O(n·band²), no per-factorization overhead), else faer's supernodal one (symbolic analysis done
//! once per pattern and reused across iterations and candidates). Directions in which C curves less than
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
use faer::sparse::linalg::cholesky::{CholeskySymbolicParams, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering, factorize_symbolic_cholesky};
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

    /// Number of unknowns.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Number of stored entries (upper triangle, diagonal included).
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
            let (lo, hi) = (self.colptr[j], self.colptr[j + 1]);
            // The diagonal is the column's last entry.
            let (rows, vals) = (&self.rowval[lo..hi - 1], &values[lo..hi - 1]);
            let xj = x[j];
            let mut yj = values[hi - 1] * xj;
            for (&i, &v) in rows.iter().zip(vals) {
                y[i] += v * xj;
                yj += v * x[i];
            }
            y[j] += yj;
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
    /// The step over the reduced unknowns.
    pub delta: Vec<f64>,
}

/// The Cholesky factor of the step's matrix, by the pattern's shape.
enum Factorization {
    /// Envelope (profile) Cholesky in the pattern's own order: row i of L is stored densely from
    /// its first nonzero column to the diagonal (Cholesky fill stays inside that envelope). For
    /// the banded patterns of a 1-D mesh (with the periodic wrap's unknowns numbered last) this is
    /// O(n·b²) with no per-factorization overhead.
    Envelope(Envelope),
    /// Supernodal sparse Cholesky (faer) with a fill-reducing ordering, for patterns whose
    /// envelope is much larger than their nonzeros; the symbolic analysis is done once.
    Supernodal(Box<SymbolicCholesky<usize>>),
}

/// The envelope of a symmetric pattern by rows of its lower triangle.
struct Envelope {
    /// First column of row i's envelope.
    first: Vec<usize>,
    /// Offset of row i in the envelope values (row i holds columns first[i]..=i).
    start: Vec<usize>,
    /// For each stored value of the pattern (upper triangle, column j row i): its envelope position.
    position: Vec<usize>,
    /// Row blocks: maximal runs of consecutive rows with one first column, rows
    /// blocks[k]..blocks[k + 1] (the unknowns of one mesh node, on a banded pattern).
    blocks: Vec<usize>,
}

/// The envelope is used while it holds at most this many times the pattern's nonzeros.
const ENVELOPE_FILL: usize = 4;

/// The envelope factorization's speed per operation relative to the supernodal one's (see
/// [`StepSolver::new`]).
const ENVELOPE_SPEED: f64 = 0.4;

/// Envelopes up to this many entries are used without comparing with the supernodal factorization
/// (the 1-D meshes' banded patterns: no symbolic analysis for them).
const ENVELOPE_SMALL: usize = 100_000;

/// The supernodal symbolic analysis (AMD order) of a pattern. Supernodal always: the element
/// cliques make dense blocks (BLAS-3 kernels), where the up-looking simplicial factorization
/// spends its time on the elimination reach.
fn supernodal_symbolic(pattern: &SymmetricPattern) -> Result<SymbolicCholesky<usize>> {
    let params = CholeskySymbolicParams { supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL, ..Default::default() };
    factorize_symbolic_cholesky(pattern.faer(), Side::Upper, SymmetricOrdering::Amd, params)
        .map_err(|e| Error::Numerical(format!("sparse Cholesky analysis: {e:?}")))
}

/// Multiply–adds of a supernodal factorization: per supernode of c columns and r rows below its
/// diagonal block, c³/6 (its dense Cholesky) + c² r / 2 (the triangular solve) + c r² / 2 (its
/// update of the later supernodes).
fn supernodal_flops(symbolic: &SymbolicCholesky<usize>) -> f64 {
    match symbolic.raw() {
        SymbolicCholeskyRaw::Supernodal(sn) => (0..sn.n_supernodes())
            .map(|k| {
                let c = (sn.supernode_end()[k] - sn.supernode_begin()[k]) as f64;
                let r = (sn.col_ptr_for_row_idx()[k + 1] - sn.col_ptr_for_row_idx()[k]) as f64;
                c * c * c / 6.0 + c * c * r / 2.0 + c * r * r / 2.0
            })
            .sum(),
        SymbolicCholeskyRaw::Simplicial(_) => f64::INFINITY,
    }
}

impl Envelope {
    fn new(p: &SymmetricPattern) -> Envelope {
        // Upper-triangle column j is lower-triangle row j; its rows are sorted, so the first one
        // is the row's first column.
        let first: Vec<usize> = (0..p.n).map(|j| p.rowval[p.colptr[j]]).collect();
        let mut start = Vec::with_capacity(p.n + 1);
        start.push(0);
        for (j, f) in first.iter().enumerate() {
            start.push(start[j] + j + 1 - f);
        }
        let mut position = vec![0; p.nnz()];
        for j in 0..p.n {
            for (k, pos) in position.iter_mut().enumerate().take(p.colptr[j + 1]).skip(p.colptr[j]) {
                *pos = start[j] + p.rowval[k] - first[j];
            }
        }
        let mut blocks: Vec<usize> = (0..p.n).filter(|&i| i == 0 || first[i] != first[i - 1]).collect();
        blocks.push(p.n);
        Envelope { first, start, position, blocks }
    }

    fn len(&self) -> usize {
        self.start[self.start.len() - 1]
    }

    /// Multiply–adds of the factorization: row i's entry j costs its overlap with row j,
    /// about Σ_i len_i² / 2.
    fn flops(&self) -> f64 {
        self.start.windows(2).map(|w| ((w[1] - w[0]) as f64).powi(2) / 2.0).sum()
    }

    /// Factor in place: `l` holds the matrix's envelope on entry and L's on return, `inv` the
    /// inverse pivots 1/L_jj. Up-looking by row blocks: a block's rows share their first column
    /// f, so for each earlier column j the rows' dots run over the same columns max(f, f_j)..j of
    /// row j, taken two rows at a time; then the block's own triangle.
    fn factorize(&self, l: &mut [f64], inv: &mut [f64]) -> Result<()> {
        for w in self.blocks.windows(2) {
            let (b0, b1) = (w[0], w[1]);
            let f = self.first[b0];
            let (done, block) = l.split_at_mut(self.start[b0]);
            // Row i of the block at block[off(i)..], columns f..=i.
            let off = |i: usize| self.start[i] - self.start[b0];
            for j in f..b0 {
                let (fj, sj) = (self.first[j], self.start[j]);
                let k0 = f.max(fj);
                let lj = &done[sj + k0 - fj..sj + j - fj];
                let pj = inv[j];
                let mut i = b0;
                while i + 1 < b1 {
                    let (r0, r1) = (off(i), off(i + 1));
                    let (x0, x1) = dot2(&block[r0 + k0 - f..r0 + j - f], &block[r1 + k0 - f..r1 + j - f], lj);
                    block[r0 + j - f] = (block[r0 + j - f] - x0) * pj;
                    block[r1 + j - f] = (block[r1 + j - f] - x1) * pj;
                    i += 2;
                }
                if i < b1 {
                    let r0 = off(i);
                    let x0 = dot(&block[r0 + k0 - f..r0 + j - f], lj);
                    block[r0 + j - f] = (block[r0 + j - f] - x0) * pj;
                }
            }
            for i in b0..b1 {
                let ri = off(i);
                let (before, row) = block.split_at_mut(ri);
                for j in b0..i {
                    let rj = off(j);
                    let x = dot(&row[..j - f], &before[rj..rj + j - f]);
                    row[j - f] = (row[j - f] - x) * inv[j];
                }
                let pivot = row[i - f] - dot(&row[..i - f], &row[..i - f]);
                if !(pivot > 0.0) {
                    return Err(Error::Numerical(format!("the QP step is not positive definite (pivot {pivot:.3e} at unknown {i})")));
                }
                row[i - f] = pivot.sqrt();
                inv[i] = 1.0 / row[i - f];
            }
        }
        Ok(())
    }

    /// x ← (L Lᵀ)⁻¹ x (`inv`: the inverse pivots).
    fn solve_in_place(&self, l: &[f64], inv: &[f64], x: &mut [f64]) {
        let n = self.first.len();
        for i in 0..n {
            let (fi, si) = (self.first[i], self.start[i]);
            let row = &l[si..si + i - fi];
            x[i] = (x[i] - dot(row, &x[fi..i])) * inv[i];
        }
        for i in (0..n).rev() {
            let (fi, si) = (self.first[i], self.start[i]);
            let row = &l[si..si + i - fi];
            x[i] *= inv[i];
            let xi = x[i];
            for (xk, a) in x[fi..i].iter_mut().zip(row) {
                *xk -= a * xi;
            }
        }
    }
}

/// (a0 · b, a1 · b) over b's length (a0, a1 at least as long), b read once.
#[inline]
fn dot2(a0: &[f64], a1: &[f64], b: &[f64]) -> (f64, f64) {
    let n = b.len();
    let (a0, a1) = (&a0[..n], &a1[..n]);
    let (mut s0, mut s1) = (0.0, 0.0);
    for k in 0..n {
        s0 += a0[k] * b[k];
        s1 += a1[k] * b[k];
    }
    (s0, s1)
}

/// a · b over the shorter length, with two partial sums.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let (mut s0, mut s1) = (0.0, 0.0);
    let mut pa = a.chunks_exact(2);
    let mut pb = b.chunks_exact(2);
    for (x, y) in (&mut pa).zip(&mut pb) {
        s0 += x[0] * y[0];
        s1 += x[1] * y[1];
    }
    if let (Some(x), Some(y)) = (pa.remainder().first(), pb.remainder().first()) {
        s0 += x * y;
    }
    s0 + s1
}

/// The sizes of a step's factorization.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FactorStatistics {
    /// Unknowns n.
    pub unknowns: usize,
    /// Stored entries of the matrix (upper triangle).
    pub pattern_nnz: usize,
    /// Stored entries of the Cholesky factor L (the envelope, or the supernodes' dense blocks).
    pub factor_nnz: usize,
    /// Estimated multiply–adds of one numeric factorization.
    pub flops: f64,
    /// Whether the envelope factorization is used (else the supernodal one).
    pub envelope: bool,
}

impl std::fmt::Display for FactorStatistics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let kind = if self.envelope { "envelope" } else { "supernodal" };
        write!(
            f,
            "{} unknowns, {} stored entries, {kind} factor with {} entries ({:.2e} multiply–adds)",
            self.unknowns, self.pattern_nnz, self.factor_nnz, self.flops
        )
    }
}

/// Sparse solver of the lexicographic step on one pattern (analysis done once).
pub struct StepSolver {
    pattern: SymmetricPattern,
    factorization: Factorization,
    tolerance: f64,
    /// The supernodal factor's values and workspace, kept between steps (tens of MB on a 2-D
    /// mesh: fresh ones cost their page faults every step); a step running beside another on the
    /// same pattern takes fresh ones.
    workspace: std::sync::Mutex<Option<(Vec<f64>, MemBuffer)>>,
}

impl StepSolver {
    /// `tolerance`: τ, the relative curvature of C below which the cost decides a direction.
    pub fn new(pattern: SymmetricPattern, tolerance: f64) -> Result<StepSolver> {
        let envelope = Envelope::new(&pattern);
        if envelope.len() > ENVELOPE_FILL * pattern.nnz() {
            return StepSolver::with(pattern, tolerance, None);
        }
        if envelope.len() <= ENVELOPE_SMALL {
            return StepSolver::with(pattern, tolerance, Some(envelope));
        }
        // A large envelope within the fill bound (a 2-D mesh in a banded order): the envelope's
        // up-looking factorization only where it needs less than ENVELOPE_SPEED of the supernodal
        // one's operations (with its fill-reducing order): its dot products run at under half
        // the speed of the supernodal BLAS-3 blocks (the T² robot's 4×4 pattern, 858 unknowns:
        // 8.1e7 against 7.1e7 multiply–adds, 35 against 14 ms per step).
        let symbolic = supernodal_symbolic(&pattern)?;
        if envelope.flops() <= ENVELOPE_SPEED * supernodal_flops(&symbolic) {
            StepSolver::with(pattern, tolerance, Some(envelope))
        } else {
            Ok(StepSolver { pattern, factorization: Factorization::Supernodal(Box::new(symbolic)), tolerance, workspace: Default::default() })
        }
    }

    /// With the envelope factorization if given, else the supernodal one.
    fn with(pattern: SymmetricPattern, tolerance: f64, envelope: Option<Envelope>) -> Result<StepSolver> {
        let factorization = match envelope {
            Some(envelope) => Factorization::Envelope(envelope),
            None => Factorization::Supernodal(Box::new(supernodal_symbolic(&pattern)?)),
        };
        Ok(StepSolver { pattern, factorization, tolerance, workspace: Default::default() })
    }

    /// The pattern the step matrix is assembled in.
    pub fn pattern(&self) -> &SymmetricPattern {
        &self.pattern
    }

    /// Whether the envelope factorization is used (else the supernodal one).
    pub fn uses_envelope(&self) -> bool {
        matches!(self.factorization, Factorization::Envelope(_))
    }

    /// The sizes of the factorization (for benchmarks and reports).
    pub fn statistics(&self) -> FactorStatistics {
        let (factor_nnz, flops) = match &self.factorization {
            Factorization::Envelope(env) => (env.len(), env.flops()),
            Factorization::Supernodal(sym) => (sym.len_val(), supernodal_flops(sym)),
        };
        FactorStatistics { unknowns: self.pattern.n, pattern_nnz: self.pattern.nnz(), factor_nnz, flops, envelope: self.uses_envelope() }
    }

    /// Solve the step for C = ½δᵀDδ + eᵀδ and J = ½δᵀAδ + bᵀδ (D, A as values over the pattern).
    pub fn solve(&self, d: &[f64], e: &[f64], a: &[f64], b: &[f64]) -> Result<StepSolution> {
        self.solve_on(d, e, a, b, 1)
    }

    /// [`Self::solve`] with the supernodal factorization on up to `threads` threads (rayon; the
    /// envelope one is sequential).
    pub fn solve_on(&self, d: &[f64], e: &[f64], a: &[f64], b: &[f64], threads: usize) -> Result<StepSolution> {
        let par = if threads > 1 { Par::rayon(threads) } else { Par::Seq };
        let p = &self.pattern;
        let nnz = p.nnz();
        if d.len() != nnz || a.len() != nnz || e.len() != p.n || b.len() != p.n {
            return Err(Error::Numerical("QP step: matrix and pattern sizes differ".into()));
        }
        if ![d, e, a, b].iter().all(|v| v.iter().all(|x| x.is_finite())) {
            return Err(Error::Numerical("the QP has non-finite entries (singular geometry on the mesh?)".into()));
        }
        let dmax = p.diagonal().map(|k| d[k]).fold(0.0, f64::max);
        let amax = p.diagonal().map(|k| a[k]).fold(0.0, f64::max);
        if !(amax > 0.0) {
            return Err(Error::Numerical("the cost of the QP step is zero (no locked inertia?)".into()));
        }
        // With D = 0 (nothing to make orthogonal) the cost alone decides.
        let epsilon = if dmax > 0.0 { self.tolerance * dmax / amax } else { 1.0 };
        let rhs: Vec<f64> = e.iter().zip(b).map(|(x, y)| -(x + epsilon * y)).collect();
        let h = d.iter().zip(a).map(|(x, y)| x + epsilon * y);
        match &self.factorization {
            Factorization::Envelope(env) => {
                let mut l = vec![0.0; env.len()];
                for (&pos, v) in env.position.iter().zip(h) {
                    l[pos] = v;
                }
                let mut inv = vec![0.0; p.n];
                env.factorize(&mut l, &mut inv)?;
                self.finish(d, e, epsilon, rhs, |v: &mut [f64]| env.solve_in_place(&l, &inv, v))
            }
            Factorization::Supernodal(sym) => {
                let h: Vec<f64> = h.collect();
                let matrix = SparseColMatRef::new(p.faer(), &h);
                // A workspace is sized for its parallelism: kept only for the sequential one.
                let kept = if threads > 1 { None } else { self.workspace.try_lock().ok().and_then(|mut w| w.take()) };
                let (mut values, mut buffer) = match kept {
                    Some(w) => w,
                    None => {
                        let scratch = sym.factorize_numeric_llt_scratch::<f64>(par, Default::default()).or(sym.solve_in_place_scratch::<f64>(1, par));
                        let buffer = MemBuffer::try_new(scratch).map_err(|_| Error::Numerical("out of memory for the sparse Cholesky workspace".into()))?;
                        (vec![0.0; sym.len_val()], buffer)
                    }
                };
                // (faer zeroes the factor's values itself.)
                let step = match sym.factorize_numeric_llt(
                    &mut values,
                    matrix,
                    Side::Upper,
                    Default::default(),
                    par,
                    MemStack::new(&mut buffer),
                    Default::default(),
                ) {
                    Ok(llt) => self.finish(d, e, epsilon, rhs, |v: &mut [f64]| {
                        let n = v.len();
                        llt.solve_in_place_with_conj(Conj::No, MatMut::from_column_major_slice_mut(v, n, 1), Par::Seq, MemStack::new(&mut buffer));
                    }),
                    Err(e) => Err(Error::Numerical(format!("the QP step is not positive definite (sparse Cholesky: {e:?})"))),
                };
                if threads <= 1
                    && let Ok(mut w) = self.workspace.try_lock()
                {
                    *w = Some((values, buffer));
                }
                step
            }
        }
    }

    /// The first solve and the multiplier updates, given the factor's solve.
    fn finish(&self, d: &[f64], e: &[f64], epsilon: f64, rhs: Vec<f64>, mut solve: impl FnMut(&mut [f64])) -> Result<StepSolution> {
        let p = &self.pattern;
        let mut delta = rhs.clone();
        solve(&mut delta);
        // Method of multipliers on the stationarity Dδ + e = 0: μ ← μ + (Dδ + e)/ε, then
        // (D + εA) δ = −(e + εb + εμ). Removes the O(τ) bias where C is stiff; where C curves
        // less than about ε·A the cost keeps deciding.
        let mut mu = vec![0.0; p.n];
        for _ in 0..MULTIPLIER_UPDATES {
            let dd = p.mul(d, &delta);
            for ((m, x), y) in mu.iter_mut().zip(&dd).zip(e) {
                *m += (x + y) / epsilon;
            }
            for ((x, r), m) in delta.iter_mut().zip(&rhs).zip(&mu) {
                *x = r - epsilon * m;
            }
            solve(&mut delta);
        }
        if delta.iter().any(|x| !x.is_finite()) {
            return Err(Error::Numerical("the QP step is not finite".into()));
        }
        Ok(StepSolution { delta })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The envelope and the supernodal factorizations give the same step on the pattern of a
    /// periodic chain of cliques (the 1-D mesh's shape, border last) and on an arrow pattern.
    #[test]
    fn envelope_and_supernodal_agree() {
        let chain = |n: usize, width: usize| -> Vec<Vec<Option<usize>>> { (0..n / 3).map(|e| (0..width).map(|k| Some((3 * e + k) % n)).collect()).collect() };
        let arrow = |n: usize| -> Vec<Vec<Option<usize>>> { (1..n).map(|k| vec![Some(0), Some(k)]).collect() };
        for (n, cliques) in [(30, chain(30, 6)), (45, chain(45, 9)), (20, arrow(20))] {
            let pattern = SymmetricPattern::from_cliques(n, cliques.iter().map(|c| c.as_slice()));
            // D: a rank-deficient Gram matrix of per-clique vectors; A: diagonally dominant.
            let (mut d, mut a) = (vec![0.0; pattern.nnz()], vec![0.0; pattern.nnz()]);
            for (c, clique) in cliques.iter().enumerate() {
                let idx: Vec<usize> = clique.iter().flatten().copied().collect();
                for (x, &i) in idx.iter().enumerate() {
                    for (y, &j) in idx.iter().enumerate() {
                        let k = pattern.index(i, j).unwrap();
                        if i <= j && (i < j || x == y) {
                            d[k] += ((c + x) as f64 * 0.37).sin() * ((c + y) as f64 * 0.37).sin();
                            a[k] += if i == j { 4.0 } else { 0.1 * ((i * 7 + j * 3) % 5) as f64 / 5.0 };
                        }
                    }
                }
            }
            let e: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).cos()).collect();
            let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin()).collect();
            let env = StepSolver::with(pattern.clone(), 1e-7, Some(Envelope::new(&pattern))).unwrap();
            let sup = StepSolver::with(pattern.clone(), 1e-7, None).unwrap();
            assert!(env.uses_envelope() && !sup.uses_envelope());
            let (x, y) = (env.solve(&d, &e, &a, &b).unwrap().delta, sup.solve(&d, &e, &a, &b).unwrap().delta);
            let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (u, v) in x.iter().zip(&y) {
                assert!((u - v).abs() <= 1e-8 * scale, "n = {n}: {u} vs {v}");
            }
        }
        // The arrow's envelope is quadratic: the automatic choice is the supernodal one.
        let p = SymmetricPattern::from_cliques(40, arrow(40).iter().map(|c| c.as_slice()));
        assert!(!StepSolver::new(p, 1e-7).unwrap().uses_envelope());
    }
}
