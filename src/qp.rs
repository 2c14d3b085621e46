//! The lexicographic QP of one re-linearization step: minimize the cost J(δ) = ½δᵀAδ + bᵀδ among
//! the minimizers of the orthogonality functional C(δ) = ½δᵀDδ + eᵀδ, i.e. subject to the
//! stationarity constraint Dδ + e = 0.
//!
//! D is rank-deficient when rank Δ < dim G, with near-null eigenvalues at round-off level (~1e-14
//! λmax). Enforcing those would let round-off choose the free directions, so the constraint is
//! solved rank-revealingly: eigenvalues below `null_tolerance · λmax` count as null, a particular
//! solution δp = -D⁺e is taken in the range, and the cost is minimized over δp + Z z (Z the null
//! basis) by Clarabel.

use crate::error::{Error, Result};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus};
use nalgebra::{DMatrix, DVector};

/// Outcome of one step.
#[derive(Clone, Debug)]
pub struct StepSolution {
    pub delta: DVector<f64>,
    /// Dimension of the numerical null space of D (the freedom the cost decides).
    pub null_dim: usize,
    /// Whether Clarabel was needed (null_dim > 0) and its status.
    pub clarabel_status: Option<String>,
}

/// Upper triangle of a dense symmetric matrix as CSC.
fn csc_upper(m: &DMatrix<f64>) -> CscMatrix<f64> {
    let n = m.ncols();
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..n {
        for i in 0..=j {
            let v = m[(i, j)];
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(n, n, colptr, rowval, nzval)
}

/// Solve min ½δᵀAδ + bᵀδ s.t. Dδ + e = 0 (rank-revealing in D).
pub fn solve_step(d: &DMatrix<f64>, e: &DVector<f64>, a: &DMatrix<f64>, b: &DVector<f64>, null_tolerance: f64) -> Result<StepSolution> {
    let n = d.nrows();
    if d.iter().chain(e.iter()).chain(a.iter()).chain(b.iter()).any(|x| !x.is_finite()) {
        return Err(Error::Numerical("the QP has non-finite entries (singular geometry on the mesh?)".into()));
    }
    let eig = d.clone().symmetric_eigen();
    let lmax = eig.eigenvalues.iter().cloned().fold(0.0, f64::max).max(1e-300);
    let mut delta = DVector::zeros(n);
    let mut null_cols = Vec::new();
    for (i, lam) in eig.eigenvalues.iter().enumerate() {
        let v = eig.eigenvectors.column(i);
        if *lam > null_tolerance * lmax {
            delta -= v * (v.dot(e) / lam);
        } else {
            null_cols.push(i);
        }
    }
    if null_cols.is_empty() {
        return Ok(StepSolution { delta, null_dim: 0, clarabel_status: None });
    }
    let z = DMatrix::from_columns(&null_cols.iter().map(|&i| eig.eigenvectors.column(i).into_owned()).collect::<Vec<_>>());
    let mut p = z.transpose() * a * &z;
    p = (&p + p.transpose()) * 0.5;
    let q = z.transpose() * (a * &delta + b);
    let k = z.ncols();
    let pm = csc_upper(&p);
    let am = CscMatrix::new(0, k, vec![0; k + 1], vec![], vec![]);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-12)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .build()
        .map_err(|e| Error::Numerical(format!("Clarabel settings: {e:?}")))?;
    let mut solver = DefaultSolver::new(&pm, q.as_slice(), &am, &[], &[], settings).map_err(|e| Error::Numerical(format!("Clarabel setup: {e:?}")))?;
    solver.solve();
    let status = solver.solution.status;
    match status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        other => return Err(Error::Numerical(format!("Clarabel did not solve the cost QP: {other:?}"))),
    }
    let zs = DVector::from_column_slice(&solver.solution.x);
    delta += z * zs;
    Ok(StepSolution { delta, null_dim: k, clarabel_status: Some(format!("{status:?}")) })
}
