//! The sparse lexicographic step (src/qp.rs) against an independent solver: for random problems
//! with an exactly rank-deficient D = V Vᵀ (V: n × r, r < n) and e = V c in its range, the
//! lexicographic step is min ½δᵀAδ + bᵀδ subject to Vᵀδ = −c, which Clarabel solves as an
//! equality-constrained QP. The scalarized step with multiplier updates must agree, and its KKT
//! residuals (stationarity Dδ + e = 0, and Aδ + b in the range of D) must vanish.
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use geoflat::qp::{StepSolver, SymmetricPattern};
use proptest::prelude::*;

fn dense_csc(rows: usize, cols: usize, at: impl Fn(usize, usize) -> f64, upper: bool) -> CscMatrix<f64> {
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for j in 0..cols {
        for i in 0..rows {
            if upper && i > j {
                continue;
            }
            let v = at(i, j);
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

fn clarabel_lexicographic(a: &[Vec<f64>], b: &[f64], v: &[Vec<f64>], c: &[f64]) -> Vec<f64> {
    let (n, r) = (b.len(), c.len());
    let p = dense_csc(n, n, |i, j| a[i][j], true);
    let cons = dense_csc(r, n, |k, j| v[j][k], false);
    let rhs: Vec<f64> = c.iter().map(|x| -x).collect();
    let settings = DefaultSettingsBuilder::default().verbose(false).tol_gap_abs(1e-13).tol_gap_rel(1e-13).tol_feas(1e-13).build().unwrap();
    let mut solver = DefaultSolver::new(&p, b, &cons, &rhs, &[SupportedConeT::ZeroConeT(r)], settings).unwrap();
    solver.solve();
    assert!(matches!(solver.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved), "{:?}", solver.solution.status);
    solver.solution.x.clone()
}

/// (V, A, b, c) of one instance.
type Instance = (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<f64>, Vec<f64>);

/// A random instance: n unknowns, D = V Vᵀ of rank r, A = W Wᵀ + I/10 (positive definite).
fn instance(n: usize, r: usize, raw: &[f64]) -> Instance {
    let mut it = raw.iter().cycle();
    let mut next = || *it.next().unwrap();
    let v: Vec<Vec<f64>> = (0..n).map(|_| (0..r).map(|_| next()).collect()).collect();
    let w: Vec<Vec<f64>> = (0..n).map(|_| (0..n).map(|_| next()).collect()).collect();
    let a = (0..n).map(|i| (0..n).map(|j| (0..n).map(|k| w[i][k] * w[j][k]).sum::<f64>() + if i == j { 0.1 } else { 0.0 }).collect()).collect();
    let b = (0..n).map(|_| next()).collect();
    let c = (0..r).map(|_| next()).collect();
    (v, a, b, c)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn step_is_the_lexicographic_minimizer(n in 2usize..14, rank_frac in 0.0f64..1.0, raw in proptest::collection::vec(-1.0f64..1.0, 64..256)) {
        let r = ((n as f64 * rank_frac) as usize).clamp(1, n - 1);
        let (v, a, b, c) = instance(n, r, &raw);
        // D must be of rank r for the comparison to be well posed.
        let d: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| (0..r).map(|k| v[i][k] * v[j][k]).sum()).collect()).collect();
        let e: Vec<f64> = (0..n).map(|i| (0..r).map(|k| v[i][k] * c[k]).sum()).collect();
        let gram_det_ok = {
            // smallest singular value of V via the Gram matrix's Cholesky pivots
            let g: Vec<Vec<f64>> = (0..r).map(|p| (0..r).map(|q| (0..n).map(|i| v[i][p] * v[i][q]).sum()).collect()).collect();
            let m = nalgebra::DMatrix::from_fn(r, r, |i, j| g[i][j]);
            m.symmetric_eigen().eigenvalues.min() > 1e-3
        };
        prop_assume!(gram_det_ok);
        let all: Vec<Option<usize>> = (0..n).map(Some).collect();
        let pattern = SymmetricPattern::from_cliques(n, [all.as_slice()]);
        let upper = |m: &Vec<Vec<f64>>| {
            let mut vals = vec![0.0; pattern.nnz()];
            for i in 0..n {
                for j in i..n {
                    vals[pattern.index(i, j).unwrap()] = m[i][j];
                }
            }
            vals
        };
        let (dv, av) = (upper(&d), upper(&a));
        let solver = StepSolver::new(pattern.clone(), 1e-7).unwrap();
        let step = solver.solve(&dv, &e, &av, &b).unwrap();
        let truth = clarabel_lexicographic(&a, &b, &v, &c);
        let scale = truth.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        for (x, y) in step.delta.iter().zip(&truth) {
            prop_assert!((x - y).abs() <= 1e-6 * scale, "step {:?} vs Clarabel {:?}", step.delta, truth);
        }
        // KKT: Dδ + e = 0, and Aδ + b = −Dλ lies in range(D) = range(V): orthogonal to null(Vᵀ).
        let dd = pattern.mul(&dv, &step.delta);
        let stat = dd.iter().zip(&e).map(|(x, y)| (x + y).abs()).fold(0.0, f64::max);
        prop_assert!(stat <= 1e-8 * (1.0 + e.iter().fold(0.0f64, |m, x| m.max(x.abs()))), "stationarity residual {stat}");
        let g: Vec<f64> = pattern.mul(&av, &step.delta).iter().zip(&b).map(|(x, y)| x + y).collect();
        let vm = nalgebra::DMatrix::from_fn(n, r, |i, k| v[i][k]);
        let q = vm.clone().qr().q();
        let gv = nalgebra::DVector::from_column_slice(&g);
        let off_range = &gv - &q * (q.transpose() * &gv);
        prop_assert!(off_range.amax() <= 1e-6 * (1.0 + gv.amax()), "cost gradient outside range(D): {}", off_range.amax());
    }
}

#[test]
fn full_rank_step_solves_the_constraint_exactly() {
    // D positive definite: the cost has no say, δ = −D⁻¹e.
    let n = 5;
    let all: Vec<Option<usize>> = (0..n).map(Some).collect();
    let pattern = SymmetricPattern::from_cliques(n, [all.as_slice()]);
    let mut d = vec![0.0; pattern.nnz()];
    let mut a = vec![0.0; pattern.nnz()];
    for i in 0..n {
        d[pattern.index(i, i).unwrap()] = (i + 1) as f64;
        a[pattern.index(i, i).unwrap()] = 1.0;
    }
    let e: Vec<f64> = (0..n).map(|i| i as f64 - 2.0).collect();
    let b = vec![1.0; n];
    let step = StepSolver::new(pattern, 1e-7).unwrap().solve(&d, &e, &a, &b).unwrap();
    for (i, (x, ei)) in step.delta.iter().zip(&e).enumerate() {
        let want = -ei / (i + 1) as f64;
        assert!((x - want).abs() <= 1e-12, "{i}: {x} vs {want}");
    }
}

#[test]
fn non_finite_or_mismatched_input_is_an_error() {
    let all = [Some(0), Some(1)];
    let pattern = SymmetricPattern::from_cliques(2, [all.as_slice()]);
    let solver = StepSolver::new(pattern, 1e-7).unwrap();
    assert!(solver.solve(&[1.0, 0.0, 1.0], &[f64::NAN, 0.0], &[1.0, 0.0, 1.0], &[0.0, 0.0]).is_err());
    assert!(solver.solve(&[1.0, 0.0], &[0.0, 0.0], &[1.0, 0.0, 1.0], &[0.0, 0.0]).is_err());
    assert!(solver.solve(&[1.0, 0.0, 1.0], &[0.0, 0.0], &[0.0, 0.0, 0.0], &[0.0, 0.0]).is_err());
}

/// The KKT residuals of the step on the banded pattern of a mesh (a chain of overlapping cliques,
/// optionally closed into a circle with the wrap's unknowns numbered last, as the transcription
/// numbers them), where the envelope factorization works by row blocks: D = Σ_c v_c v_cᵀ (one
/// rank-1 block per clique, so rank D ≤ cliques < n), e = Σ_c γ_c v_c in its range, A = Σ_c
/// (W_c W_cᵀ + I/10) over the cliques. Dδ + e = 0 and Aδ + b must lie in range(D).
fn banded_kkt(cliques: usize, width: usize, periodic: bool, raw: &[f64]) -> std::result::Result<(), TestCaseError> {
    let shift = width / 2;
    let n = if periodic { cliques * shift } else { (cliques - 1) * shift + width };
    // Unknown of position k along the chain: on a circle the first `width - shift` positions are
    // shared with the last clique and numbered last.
    let wrap = if periodic { width - shift } else { 0 };
    let id = |k: usize| {
        let k = k % n;
        if k < wrap { n - wrap + k } else { k - wrap }
    };
    let members: Vec<Vec<usize>> = (0..cliques).map(|c| (0..width).map(|k| id(c * shift + k)).collect()).collect();
    clique_kkt(n, &members, raw, Some(true), 1e-6)
}

/// The KKT residuals of the step for D = Σ_c v_c v_cᵀ, e = Σ_c γ_c v_c, A = Σ_c (W_c W_cᵀ + I/10)
/// over the cliques `members` of n unknowns (see [`banded_kkt`]); `envelope`: the factorization
/// the solver must choose, if given; `range_tol`: the largest component of the cost gradient
/// outside range(D) allowed, relative to 1 + its size.
fn clique_kkt(n: usize, members: &[Vec<usize>], raw: &[f64], envelope: Option<bool>, range_tol: f64) -> std::result::Result<(), TestCaseError> {
    let cliques = members.len();
    let opt: Vec<Vec<Option<usize>>> = members.iter().map(|m| m.iter().map(|&i| Some(i)).collect()).collect();
    let pattern = SymmetricPattern::from_cliques(n, opt.iter().map(|c| c.as_slice()));
    let mut it = raw.iter().cycle();
    let mut next = || *it.next().unwrap();
    let (mut d, mut a) = (vec![0.0; pattern.nnz()], vec![0.0; pattern.nnz()]);
    let mut v = nalgebra::DMatrix::zeros(n, cliques);
    let mut e = vec![0.0; n];
    for (c, m) in members.iter().enumerate() {
        let vc: Vec<f64> = (0..m.len()).map(|_| next()).collect();
        let wc: Vec<f64> = (0..m.len()).map(|_| next()).collect();
        let gamma = next();
        for (x, &i) in m.iter().enumerate() {
            v[(i, c)] = vc[x];
            e[i] += gamma * vc[x];
            for (y, &j) in m.iter().enumerate() {
                if i <= j {
                    let k = pattern.index(i, j).unwrap();
                    d[k] += vc[x] * vc[y];
                    a[k] += wc[x] * wc[y] + if x == y { 0.1 } else { 0.0 };
                }
            }
        }
    }
    let b: Vec<f64> = (0..n).map(|_| next()).collect();
    let solver = StepSolver::new(pattern.clone(), 1e-7).unwrap();
    if let Some(env) = envelope {
        prop_assert_eq!(solver.uses_envelope(), env);
    }
    let step = solver.solve(&d, &e, &a, &b).unwrap();
    let dd = pattern.mul(&d, &step.delta);
    let stat = dd.iter().zip(&e).map(|(x, y)| (x + y).abs()).fold(0.0, f64::max);
    prop_assert!(stat <= 1e-8 * (1.0 + e.iter().fold(0.0f64, |m, x| m.max(x.abs()))), "stationarity residual {stat}");
    // range(D) = range(V) when V has full column rank (checked through its singular values).
    let sv = v.clone().svd(false, false).singular_values;
    prop_assume!(sv.min() > 1e-3 * sv.max());
    let g: Vec<f64> = pattern.mul(&a, &step.delta).iter().zip(&b).map(|(x, y)| x + y).collect();
    let q = v.qr().q();
    let gv = nalgebra::DVector::from_column_slice(&g);
    let off_range = &gv - &q * (q.transpose() * &gv);
    prop_assert!(off_range.amax() <= range_tol * (1.0 + gv.amax()), "cost gradient outside range(D): {}", off_range.amax());
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn banded_step_satisfies_kkt(cliques in 3usize..12, width in 4usize..10, periodic in any::<bool>(), raw in proptest::collection::vec(-1.0f64..1.0, 64..256)) {
        banded_kkt(cliques, width, periodic, &raw)?;
    }
}

/// The cliques of a periodic p × q mesh of square elements (a torus, as the 2-D transcription's
/// T² mesh), each node carrying `per_node` unknowns (scalar dofs × dim G = 6): one clique of the
/// four corner nodes' unknowns per element.
fn torus_cliques(p: usize, q: usize, per_node: usize) -> (usize, Vec<Vec<usize>>) {
    let node = |i: usize, j: usize| (i % p) * q + j % q;
    let members = (0..p)
        .flat_map(|i| (0..q).map(move |j| (i, j)))
        .map(|(i, j)| {
            [node(i, j), node(i + 1, j), node(i, j + 1), node(i + 1, j + 1)].iter().flat_map(|&k| (0..per_node).map(move |u| k * per_node + u)).collect()
        })
        .collect();
    (p * q * per_node, members)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    /// The KKT residuals of the step on the pattern of a periodic 2-D mesh with dim G = 6 blocks
    /// (9 scalar dofs per node as the tensor quintic Hermite basis has, 54 unknowns), where the
    /// supernodal factorization (AMD order) is chosen over the envelope (from 7 × 7 elements on;
    /// at 5 × 5 the envelope still needs fewer operations).
    #[test]
    fn torus_step_with_six_dimensional_blocks_satisfies_kkt(p in 7usize..9, q in 7usize..9, raw in proptest::collection::vec(-1.0f64..1.0, 64..256)) {
        let (n, members) = torus_cliques(p, q, 54);
        // 3,456 unknowns: the step's round-off (~1e-16/τ relative, see `qp`) grows with the
        // factor's size; measured 1.6e-6 on one case (tests/qp.proptest-regressions), so the range
        // condition is held to 1e-5 here (1e-6 on the banded patterns of at most ~500 unknowns).
        clique_kkt(n, &members, &raw, Some(false), 1e-5)?;
    }
}
