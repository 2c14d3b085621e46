//! The lift: a flat-output trajectory y(t) ∈ G -> the configuration trajectory q(t), its rates and
//! the feed-forward inputs u(t) (the paper's "locally unique dynamically feasible lift").
//!
//! In the trivialization q = Q(s, y) induced by the flat output (y = g · φ(s)⁻¹ · h), the
//! unactuated equations of motion N(q)ᵀ (M q̈ + c + ∂P) = 0 (N spanning ker Fᵀ) do not involve ṡ
//! and s̈: at each time they are dim S = 1 equation in the shape s alone, given y, ẏ, ÿ. Their
//! first and second time derivatives (which bring in the jerk and snap) are affine in ṡ and s̈ with
//! the same coefficient ∂e/∂s, which gives ṡ, s̈ (the implicit-function theorem). All of it is one
//! computation on Taylor jets in time: s(t) and y(t) as jets, q(t) = Q(s(t), y(t)), q̇ and q̈ by
//! differentiating the jet, and the residual e(t) by the recursive Newton–Euler algorithm on jets.
//! The inputs follow from the actuated equations: u = argmin |F u − τ|.
//!
//! Conventions: y is given by the world coordinates (x, z, angle) of the flat output and their time
//! derivatives (angle about +y; ignored for translation groups); q, q̇, q̈ in model order; u in
//! [`Bundle::input_layout`] order. The residual e = Nᵀτ / (|N| |τ|) is dimensionless; the
//! regularity is |∂e/∂s| (per rad or per m of shape).

use crate::bundle::{Bundle, ShapeDomain};
use crate::error::{Error, Result};
use crate::geometry::kernel_vector;
use crate::jet::Jet;
use crate::lie::{Group, Planar};
use crate::map::Evaluator;
use crate::model::JointKind;
use crate::real::Real;
use crate::section::VerdictKind;
use nalgebra::DMatrix;
use std::f64::consts::TAU;

/// Taylor jet of order 4 (value to snap).
pub type Jet4 = Jet<5>;

/// One flat-output sample: time (s) and the order-4 Taylor jets in time of the flat output's world
/// coordinates (x, z, angle).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlatSample {
    pub t: f64,
    pub y: [Jet4; 3],
}

impl FlatSample {
    /// A sample from derivatives: `d[k]` = k-th time derivative of (x, z, angle), k = 0..=4.
    pub fn from_derivatives(t: f64, d: &[[f64; 3]; 5]) -> FlatSample {
        let y = std::array::from_fn(|i| Jet4::from_derivatives(&[d[0][i], d[1][i], d[2][i], d[3][i], d[4][i]]));
        FlatSample { t, y }
    }
}

/// Settings of the lift (builder-style setters; defaults in [`LiftOptions::default`]).
#[derive(Clone, Debug)]
pub struct LiftOptions {
    /// Largest |e| (dimensionless) accepted at a solution.
    pub tolerance: f64,
    /// Smallest regularity |∂e/∂s| for a sample to count as regular.
    pub min_regularity: f64,
    /// Newton iterations per sample.
    pub max_iterations: usize,
    /// Points of the global search over S.
    pub scan_points: usize,
}

impl Default for LiftOptions {
    fn default() -> Self {
        LiftOptions { tolerance: 1e-8, min_regularity: 1e-3, max_iterations: 25, scan_points: 72 }
    }
}

impl LiftOptions {
    pub fn tolerance(mut self, v: f64) -> Self {
        self.tolerance = v;
        self
    }
    pub fn min_regularity(mut self, v: f64) -> Self {
        self.min_regularity = v;
        self
    }
}

/// The motion at one lifted sample.
#[derive(Clone, Debug, PartialEq)]
pub struct LiftedState {
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    /// Feed-forward inputs, in [`Bundle::input_layout`] order.
    pub inputs: Vec<f64>,
    /// |F u − τ| / |τ| of the actuated equations.
    pub input_residual: f64,
    /// (s, ṡ, s̈).
    pub shape: [f64; 3],
}

/// How a sample's lift went. Only [`LiftStatus::Lifted`] is a trusted sample; its `Display` is
/// the explanation users see (the CLI's and the services' `message`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LiftStatus {
    #[error("lifted")]
    Lifted,
    #[error("the sample is not finite (NaN or infinite time, pose or derivative)")]
    NotFinite,
    #[error("t = {t} is not after the previous sample's t = {previous}: samples must be in increasing time; this one was skipped")]
    NotIncreasing { t: f64, previous: f64 },
    #[error(
        "no shape satisfies the unactuated equations for this flat-output acceleration: the plan cannot be realised by the actuators ({shape} = any value)"
    )]
    NoRoot { shape: String },
    #[error("the lift gave non-finite values: the sample is out of range (too large a pose, rate or time step)")]
    OutOfRange,
    #[error("the feed-forward inputs could not be computed (least squares did not converge)")]
    InputsUnsolved,
    #[error(
        "near-singular lift: regularity {regularity:.2e} < {min_regularity:.0e}, the unactuated equations barely depend on the shape here (e.g. free fall: no force to orient the robot), so {shape} is not determined"
    )]
    NearSingular { regularity: f64, min_regularity: f64, shape: String },
    #[error("the lift did not converge (residual {residual:.2e}, tolerance {tolerance:.0e})")]
    Unconverged { residual: f64, tolerance: f64 },
    #[error(
        "inconsistent with its neighbours: {shape} = {value:.4}, but the Taylor prediction from the last trusted sample (t = {from}) is {predicted:.4} (another branch of the shape equation, or an outlier in the plan); not trusted: the next samples continue from t = {from}"
    )]
    Inconsistent { shape: String, value: f64, predicted: f64, from: f64 },
    #[error(
        "{jumps} samples since the last trusted one (t = {from}) disagree with it: the plan has moved to another branch ({shape} = {value:.4}, predicted {predicted:.4}); continuing from this sample"
    )]
    BranchChanged { jumps: usize, shape: String, value: f64, predicted: f64, from: f64 },
}

/// One sample of a lifted trajectory: the motion where one was found (also for flagged samples
/// that are near-singular, unconverged or off-branch), and the status.
#[derive(Clone, Debug, PartialEq)]
pub struct LiftedSample {
    pub t: f64,
    pub state: Option<LiftedState>,
    /// |e| at the returned shape.
    pub residual: Option<f64>,
    pub regularity: Option<f64>,
    pub status: LiftStatus,
}

impl LiftedSample {
    fn failed(t: f64, status: LiftStatus) -> LiftedSample {
        LiftedSample { t, state: None, residual: None, regularity: None, status }
    }

    /// Lifted, regular, converged and consistent with its neighbours.
    pub fn ok(&self) -> bool {
        self.status == LiftStatus::Lifted
    }

    /// Why the sample is flagged (None when it is ok).
    pub fn message(&self) -> Option<String> {
        (!self.ok()).then(|| self.status.to_string())
    }
}

/// Solution of the per-sample equations.
struct Solved {
    shape: [f64; 3],
    residual: f64,
    regularity: f64,
    /// ∂e/∂s along the motion (the Newton Jacobian), reused by the next sample.
    slope: Jet<3>,
    converged: bool,
    q: Vec<Jet4>,
    tau: Vec<f64>,
    f: DMatrix<f64>,
}

/// One evaluation of the unactuated residual along the motion.
struct Residual<const N: usize> {
    e: Jet<N>,
    q: Vec<Jet<N>>,
    /// τ and the input matrix F at t = 0.
    tau: Vec<f64>,
    f: DMatrix<f64>,
}

/// Lifts flat-output samples of one map (immutable).
pub struct Lifter<'a> {
    ev: &'a Evaluator,
    options: LiftOptions,
    /// Floor for |τ| in the normalization (a millionth of the weight).
    force_floor: f64,
}

impl<'a> Lifter<'a> {
    /// A lifter for a map; refuses a map without a geometric flat output.
    pub fn new(ev: &'a Evaluator, options: LiftOptions) -> Result<Lifter<'a>> {
        let v = &ev.section.verdict;
        if v.verdict == VerdictKind::None {
            return Err(Error::Input(format!("this map has no geometric flat output (verdict none: {}), so there is nothing to lift", v.reason)));
        }
        let b = &ev.bundle;
        let weight = b.model.total_mass() * b.gravity.norm();
        Ok(Lifter { ev, options, force_floor: (1e-6 * weight).max(1e-12) })
    }

    pub fn bundle(&self) -> &Bundle {
        &self.ev.bundle
    }

    /// The flat output as a planar element from world coordinates (translation groups drop the
    /// angle; a one-dimensional translation projects onto its axis).
    fn flat_element<T: Real>(&self, y: &[T; 3]) -> Planar<T> {
        match self.ev.bundle.group {
            Group::Se2 => Planar { angle: y[2], t: [y[0], y[1]] },
            Group::Translation2 => Planar { angle: T::zero(), t: [y[0], y[1]] },
            Group::Translation1 { axis } => {
                let a = [T::c(axis[0]), T::c(axis[1])];
                let d = y[0] * a[0] + y[1] * a[1];
                Planar { angle: T::zero(), t: [d * a[0], d * a[1]] }
            }
        }
    }

    /// The normalized unactuated residual e(t) as a jet, for the shape jet s(t) = s0 + s1 t +
    /// s2 t²/2 and flat-output jets `y`; also q(t), and τ and the normalization at t = 0.
    /// Coefficients k ≤ N − 3 of e are exact. (τ and F at t = 0 serve the feed-forward inputs.)
    fn residual<const N: usize>(&self, s: &[f64; 3], y: &[Jet<N>; 3]) -> Residual<N> {
        let b = &self.ev.bundle;
        let mut c = [0.0; N];
        c[0] = s[0];
        if N > 1 {
            c[1] = s[1];
        }
        if N > 2 {
            c[2] = 0.5 * s[2];
        }
        let q = self.ev.configuration(Jet::new(c), &self.flat_element(y));
        // τ(t) by the RNEA on the jets q(t), q̇(t) = q', q̈(t) = q'' (coefficients k ≤ N − 3 exact).
        let qd: Vec<Jet<N>> = q.iter().map(|x| x.shift()).collect();
        let qdd: Vec<Jet<N>> = qd.iter().map(|x| x.shift()).collect();
        let mut data = b.model.kinematics(&q);
        let tau = b.model.inverse_dynamics(&mut data, &qd, &qdd, &b.gravity);
        let f = b.input_matrix_at(&data);
        let n = kernel_vector(&f);
        let tau_re: Vec<f64> = tau.iter().map(|x| x.re()).collect();
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let n_re: Vec<f64> = n.iter().map(|x| x.re()).collect();
        let scale = norm(&n_re).max(1e-300) * norm(&tau_re).max(self.force_floor);
        let e = n.iter().zip(&tau).fold(Jet::constant(0.0), |acc, (a, b)| acc + *a * *b) / Jet::constant(scale);
        Residual { e, q, tau: tau_re, f: f.map(|x| x.re()) }
    }

    /// e at (s, ṡ = 0, s̈ = 0) for the value of y, ẏ, ÿ (the static-shape residual of the scan).
    fn residual0(&self, s: f64, y: &[Jet4; 3]) -> f64 {
        self.residual::<3>(&[s, 0.0, 0.0], &truncate(y)).e.c[0]
    }

    /// Newton on the shape jet s(t) = s0 + s1 t + s2 t²/2 from `guess` (s0, s1, s2): e(t) ≡ 0 to
    /// second order in t. To first order δe(t) = d(t) δs(t) with d(t) = ∂e/∂s along the motion
    /// (a lower-triangular Toeplitz Jacobian), so the Newton step is the jet quotient e / d; d
    /// comes from a forward difference of the exact residual jet.
    fn solve(&self, y: &[Jet4; 3], guess: [f64; 3], hint: Option<Jet<3>>) -> Solved {
        let mut s = guess;
        let mut r = self.residual::<5>(&s, y);
        let mut d = hint.unwrap_or(Jet::<3>::constant(0.0));
        let mut converged = false;
        for it in 0..self.options.max_iterations {
            if !r.e.c.iter().all(|x| x.is_finite()) {
                break;
            }
            if (it == 0 && hint.is_none()) || it % 4 == 3 {
                // The Jacobian, refreshed every few iterations (a chord method in between).
                let h = 1e-7 * (1.0 + s[0].abs());
                let eh = self.residual::<5>(&[s[0] + h, s[1], s[2]], y).e;
                d = Jet::new(std::array::from_fn(|k| (eh.c[k] - r.e.c[k]) / h));
            }
            if d.c[0].is_nan() || d.c[0].abs() < 1e-12 {
                break;
            }
            let step = Jet::<3>::new([r.e.c[0], r.e.c[1], r.e.c[2]]) / d;
            let step = [step.c[0], step.c[1], 2.0 * step.c[2]];
            // The step is the remaining error of the current iterate: accept it when small.
            if step[0].abs() <= 1e-10 && step[1].abs() <= 1e-8 * (1.0 + s[1].abs()) && step[2].abs() <= 1e-6 * (1.0 + s[2].abs()) {
                converged = true;
                break;
            }
            s = [s[0] - step[0].clamp(-0.5, 0.5), s[1] - step[1], s[2] - step[2]];
            r = self.residual::<5>(&s, y);
        }
        Solved { shape: s, residual: r.e.c[0].abs(), regularity: d.c[0].abs(), slope: d, converged, q: r.q, tau: r.tau, f: r.f }
    }

    /// Roots of the static-shape residual over S (global search), each refined by bisection.
    pub fn roots(&self, sample: &FlatSample) -> Vec<f64> {
        let b = &self.ev.bundle;
        let n = self.options.scan_points.max(8);
        let (lo, hi, periodic) = match b.domain {
            // Offset from ±π and 0 by an irrational fraction of a step, so that symmetric roots
            // (e.g. exactly upside down) never sit on a grid point.
            ShapeDomain::Circle => {
                let off = (0.5f64.sqrt() - 0.5) * TAU / n as f64;
                (-std::f64::consts::PI + off, std::f64::consts::PI + off, true)
            }
            ShapeDomain::Interval { lower, upper } => (lower, upper, false),
        };
        let grid: Vec<f64> = (0..=n).map(|i| lo + (hi - lo) * i as f64 / n as f64).collect();
        let vals: Vec<f64> = grid.iter().map(|&s| self.residual0(s, &sample.y)).collect();
        let mut roots = Vec::new();
        for i in 0..n {
            let (a, fa, c, fc) = (grid[i], vals[i], grid[i + 1], vals[i + 1]);
            if !(fa.is_finite() && fc.is_finite()) || fa.signum() == fc.signum() {
                if fa == 0.0 {
                    roots.push(a);
                }
                continue;
            }
            let (mut a, mut fa, mut c) = (a, fa, c);
            for _ in 0..60 {
                let m = 0.5 * (a + c);
                let fm = self.residual0(m, &sample.y);
                if fm.signum() == fa.signum() {
                    a = m;
                    fa = fm;
                } else {
                    c = m;
                }
                if c - a < 1e-12 {
                    break;
                }
            }
            roots.push(0.5 * (a + c));
        }
        if !periodic && vals[n] == 0.0 {
            roots.push(grid[n]);
        }
        roots
    }

    /// The root of the global search nearest `near` (circular distance on S¹), unwrapped to be
    /// nearest it.
    fn nearest_root(&self, sample: &FlatSample, near: f64) -> Option<f64> {
        let circle = matches!(self.ev.bundle.domain, ShapeDomain::Circle);
        self.roots(sample)
            .into_iter()
            .map(|r| if circle { r + TAU * ((near - r) / TAU).round() } else { r })
            .min_by(|a, b| (a - near).abs().total_cmp(&(b - near).abs()))
    }

    /// Lift one sample from a guess of (s, ṡ, s̈); `global` first replaces the guess of s by the
    /// nearest root of the global search.
    pub fn lift_sample(&self, sample: &FlatSample, guess: [f64; 3], global: bool) -> LiftedSample {
        self.lift_one(sample, guess, global, None).0
    }

    /// As [`Lifter::lift_sample`], with a predicted Newton Jacobian; also returns the Jacobian.
    fn lift_one(&self, sample: &FlatSample, guess: [f64; 3], global: bool, hint: Option<Jet<3>>) -> (LiftedSample, Option<Jet<3>>) {
        let t = sample.t;
        if !t.is_finite() || sample.y.iter().any(|j| j.c.iter().any(|x| !x.is_finite())) {
            return (LiftedSample::failed(t, LiftStatus::NotFinite), None);
        }
        let mut guess = guess;
        if global {
            match self.nearest_root(sample, guess[0]) {
                Some(r) => guess = [r, 0.0, 0.0],
                None => return (self.no_root(sample), None),
            }
        }
        let mut sol = self.solve(&sample.y, guess, if global { None } else { hint });
        if !global && (!sol.converged || (sol.shape[0] - guess[0]).abs() > 0.5) {
            // Continuation lost the branch: restart from the global search near the guess.
            match self.nearest_root(sample, guess[0]) {
                Some(r) => sol = self.solve(&sample.y, [r, guess[1], guess[2]], None),
                None => return (self.no_root(sample), None),
            }
        }
        let slope = sol.slope;
        (self.finish(t, sol), Some(slope))
    }

    fn no_root(&self, sample: &FlatSample) -> LiftedSample {
        LiftedSample::failed(sample.t, LiftStatus::NoRoot { shape: self.ev.bundle.shape_name().to_string() })
    }

    fn finish(&self, t: f64, sol: Solved) -> LiftedSample {
        let b = &self.ev.bundle;
        let q: Vec<f64> = sol.q.iter().map(|x| x.c[0]).collect();
        let qd: Vec<f64> = sol.q.iter().map(|x| x.c[1]).collect();
        let qdd: Vec<f64> = sol.q.iter().map(|x| 2.0 * x.c[2]).collect();
        let f = sol.f;
        let tau = nalgebra::DVector::from_column_slice(&sol.tau);
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !(finite(&q)
            && finite(&qd)
            && finite(&qdd)
            && finite(f.as_slice())
            && finite(tau.as_slice())
            && sol.residual.is_finite()
            && sol.regularity.is_finite())
        {
            return LiftedSample::failed(t, LiftStatus::OutOfRange);
        }
        // A bounded SVD (nalgebra's unbounded one may iterate forever on extreme entries).
        let solved = f.clone().try_svd(true, true, f64::EPSILON, 1000).and_then(|svd| svd.solve(&tau, 1e-12).ok());
        let (inputs, input_residual) = match solved {
            Some(u) if finite(u.as_slice()) => {
                let r = (&f * &u - &tau).norm() / tau.norm().max(self.force_floor);
                (u.as_slice().to_vec(), r)
            }
            _ => return LiftedSample::failed(t, LiftStatus::InputsUnsolved),
        };
        let regular = sol.regularity >= self.options.min_regularity;
        let within = sol.residual <= self.options.tolerance;
        let status = if !regular {
            LiftStatus::NearSingular { regularity: sol.regularity, min_regularity: self.options.min_regularity, shape: b.shape_name().to_string() }
        } else if !sol.converged || !within {
            LiftStatus::Unconverged { residual: sol.residual, tolerance: self.options.tolerance }
        } else {
            LiftStatus::Lifted
        };
        LiftedSample {
            t,
            state: Some(LiftedState { q, qd, qdd, inputs, input_residual, shape: sol.shape }),
            residual: Some(sol.residual),
            regularity: Some(sol.regularity),
            status,
        }
    }

    /// Lift a trajectory. The first sample comes from the global search over S, taking the root
    /// nearest `seed` (the shape joint's value; default 0); later samples continue from the last
    /// trusted one (see [`LiftStream`]). Samples whose time does not increase are refused (flagged)
    /// and skipped; continuous coordinates are unwrapped so the output is continuous.
    pub fn lift(&self, samples: &[FlatSample], seed: Option<f64>) -> Vec<LiftedSample> {
        let mut stream = self.stream(seed);
        samples.iter().map(|s| stream.push(s)).collect()
    }

    /// A lift that takes one sample at a time (memory independent of the trajectory's length).
    pub fn stream(&self, seed: Option<f64>) -> LiftStream<'_, 'a> {
        LiftStream { lifter: self, seed, last: None, last_t: f64::NEG_INFINITY, jerk_from: None, slope: None, jumps: 0 }
    }

    /// Shift continuous coordinates (and the free-flyer's pitch) by whole turns to be nearest the
    /// previous sample's values.
    fn unwrap_continuous(&self, q: &mut [f64], prev: &[f64]) {
        let m = &self.ev.bundle.model;
        for c in 0..q.len() {
            if m.coord_kind(c) == JointKind::Continuous {
                q[c] += TAU * ((prev[c] - q[c]) / TAU).round();
            }
        }
    }
}

/// Largest difference (rad or m) between a sample's lifted shape and its Taylor prediction from the
/// last trusted sample that still counts as the same branch of the shape equation.
pub const MAX_SHAPE_JUMP: f64 = 0.5;
/// After this many samples since the last trusted one that disagree with it, the lift trusts the
/// new branch (the plan itself went there) and continues from it.
pub const REANCHOR_AFTER: usize = 3;

/// The last sample the lift trusts: the continuation starts from it.
struct Trusted {
    t: f64,
    shape: [f64; 3],
    q: Vec<f64>,
}

/// A lift in progress, one sample at a time (from [`Lifter::stream`]). Each sample continues from
/// the last *trusted* one by Taylor extrapolation of the shape (with the jerk from the last two
/// trusted samples) and its Newton Jacobian moved in time, falling back to the global search near
/// the prediction when Newton loses the branch. A sample that converges but lands more than
/// [`MAX_SHAPE_JUMP`] from the prediction (another root of the shape equation, typically after an
/// outlier in the plan) is flagged ([`LiftStatus::Inconsistent`]) and not trusted; the [`REANCHOR_AFTER`]-th such
/// sample since the last trusted one is trusted: the lift takes the new branch (flagged too, with a
/// message saying so).
pub struct LiftStream<'l, 'a> {
    lifter: &'l Lifter<'a>,
    seed: Option<f64>,
    last: Option<Trusted>,
    last_t: f64,
    jerk_from: Option<(f64, f64)>,
    slope: Option<Jet<3>>,
    jumps: usize,
}

impl LiftStream<'_, '_> {
    /// Lift the next sample.
    pub fn push(&mut self, sample: &FlatSample) -> LiftedSample {
        let lifter = self.lifter;
        if sample.t.is_finite() && sample.t <= self.last_t {
            return LiftedSample::failed(sample.t, LiftStatus::NotIncreasing { t: sample.t, previous: self.last_t });
        }
        let mut predicted = None;
        let (mut lifted, d) = match &self.last {
            Some(tr) => {
                let (t0, s) = (tr.t, tr.shape);
                let dt = sample.t - t0;
                let s3 = match self.jerk_from {
                    Some((t1, s2_prev)) if t0 > t1 && dt < 4.0 * (t0 - t1) => (s[2] - s2_prev) / (t0 - t1),
                    _ => 0.0,
                };
                let guess = [s[0] + s[1] * dt + 0.5 * s[2] * dt * dt + s3 * dt.powi(3) / 6.0, s[1] + s[2] * dt + 0.5 * s3 * dt * dt, s[2] + s3 * dt];
                if guess.iter().all(|x| x.is_finite()) {
                    predicted = Some(guess[0]);
                    // The Jacobian jet moved to the new time.
                    let hint = self.slope.map(|d: Jet<3>| Jet::new([d.c[0] + d.c[1] * dt + d.c[2] * dt * dt, d.c[1] + 2.0 * d.c[2] * dt, d.c[2]]));
                    lifter.lift_one(sample, guess, false, hint)
                } else {
                    // A gap too long to extrapolate over: the global search near the last shape.
                    lifter.lift_one(sample, [s[0], 0.0, 0.0], true, None)
                }
            }
            None => lifter.lift_one(sample, [self.seed.unwrap_or(0.0), 0.0, 0.0], true, None),
        };
        if sample.t.is_finite() {
            self.last_t = sample.t;
        }
        let lifted_ok = lifted.ok();
        let Some(st) = lifted.state.as_mut() else {
            return lifted;
        };
        if let Some(tr) = &self.last {
            lifter.unwrap_continuous(&mut st.q, &tr.q);
        }
        let mut trust = lifted_ok;
        if let (Some(p), true) = (predicted, lifted_ok) {
            let mut jump = st.shape[0] - p;
            if matches!(lifter.ev.bundle.domain, ShapeDomain::Circle) {
                jump -= TAU * (jump / TAU).round();
            }
            if jump.abs() > MAX_SHAPE_JUMP {
                self.jumps += 1;
                let shape = lifter.ev.bundle.shape_name().to_string();
                let from = self.last.as_ref().map_or(f64::NAN, |tr| tr.t);
                let value = st.shape[0];
                lifted.status = if self.jumps < REANCHOR_AFTER {
                    trust = false;
                    LiftStatus::Inconsistent { shape, value, predicted: p, from }
                } else {
                    LiftStatus::BranchChanged { jumps: self.jumps, shape, value, predicted: p, from }
                };
            }
        }
        if trust {
            self.jumps = 0;
            self.slope = d;
            self.jerk_from = self.last.as_ref().map(|tr| (tr.t, tr.shape[2]));
            self.last = Some(Trusted { t: sample.t, shape: st.shape, q: st.q.clone() });
        } else {
            self.jerk_from = None;
        }
        lifted
    }
}

fn truncate<const N: usize, const M: usize>(y: &[Jet<N>; 3]) -> [Jet<M>; 3] {
    std::array::from_fn(|i| {
        let mut c = [0.0; M];
        for (k, v) in c.iter_mut().enumerate() {
            *v = if k < N { y[i].c[k] } else { 0.0 };
        }
        Jet::new(c)
    })
}
