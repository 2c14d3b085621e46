//! The lift: a flat-output trajectory y(t) ∈ G -> the configuration trajectory q(t), its rates and
//! the feed-forward inputs u(t) (the paper's "locally unique dynamically feasible lift").
//!
//! In the trivialization q = Q(s, y) induced by the flat output (y = g · φ(s)⁻¹ · h), the
//! unactuated equations of motion N(q)ᵀ (M q̈ + c + ∂P) = 0 (N spanning ker Fᵀ) do not involve ṡ
//! and s̈: at each time they are dim S = d equations in the shape s alone, given y, ẏ, ÿ. Their
//! first and second time derivatives (which bring in the jerk and snap) are affine in ṡ and s̈ with
//! the same coefficient ∂e/∂s (d × d), which gives ṡ, s̈ (the implicit-function theorem). All of it is one
//! computation on Taylor jets in time: s(t) and y(t) as jets, q(t) = Q(s(t), y(t)), q̇ and q̈ by
//! differentiating the jet, and the residual e(t) by the recursive Newton–Euler algorithm on jets.
//! The inputs follow from the actuated equations: u = argmin |F u − τ|.
//!
//! Every group shares one path: a sample is the flat output's Taylor jet in time as a motion of the
//! world ([`MotionSample`]: for SE(3) built from the position's derivatives up to snap and the
//! orientation with the world angular velocity's derivatives up to its third, by Ṙ = ω̂ R; planar
//! samples [`FlatSample`] are the world coordinates (x, z, angle) and their derivatives, angle about
//! +y, ignored for translation groups). q in model order (a floating joint: position, unit
//! quaternion x y z w); q̇, q̈ in velocity coordinates (a floating joint: the body twist, linear then
//! angular, in the child frame, and its time derivative); u in [`Bundle::input_layout`] order. The residual e_i = N_iᵀτ / (|N_i| |τ|) is dimensionless (N_i
//! spanning ker Fᵀ); the regularity is the smallest singular value of ∂e/∂s (|∂e/∂s| for d = 1;
//! per rad or per m of shape).

use crate::bundle::{Bundle, ShapeDomain};
use crate::error::{Error, Result};
#[cfg(test)]
use crate::geometry::kernel_projector;
use crate::geometry::kernel_vector;
use crate::jet::Jet;
use crate::lie::{Group, Motion, Planar};
use crate::map::{Evaluator, SingularPoint};
use crate::model::{Data, JointKind};
use crate::real::Real;
use crate::section::VerdictKind;
use nalgebra::{DMatrix, Matrix3, Vector3};
use std::f64::consts::TAU;

/// Taylor jet of order 4 (value to snap).
pub type Jet4 = Jet<5>;

/// One flat-output sample: time (s) and the order-4 Taylor jets in time of the flat output's world
/// coordinates (x, z, angle).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlatSample {
    /// Time (s).
    pub t: f64,
    /// Jets of (x, z, angle): value and derivatives up to snap, as Taylor coefficients.
    pub y: [Jet4; 3],
}

impl FlatSample {
    /// A sample from derivatives: `d[k]` = k-th time derivative of (x, z, angle), k = 0..=4.
    pub fn from_derivatives(t: f64, d: &[[f64; 3]; 5]) -> FlatSample {
        let y = std::array::from_fn(|i| Jet4::from_derivatives(&[d[0][i], d[1][i], d[2][i], d[3][i], d[4][i]]));
        FlatSample { t, y }
    }
}

/// One flat-output sample of any group: time (s) and the order-4 Taylor jet in time of the flat
/// output as a motion of the world (p ↦ r p + t). The lift projects it onto the robot's group
/// (for planar groups: the x–z plane's angle about +y and (x, z); translations: the translation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionSample {
    /// Time (s).
    pub t: f64,
    /// The flat output's rotation and translation as jets (value and derivatives up to snap).
    pub y: Motion<Jet4>,
}

impl MotionSample {
    /// A sample from world-frame derivatives: `position[k]` = k-th time derivative of the flat
    /// output's origin (m, m/s, …, k = 0..=4), `rotation` its orientation (world from flat-output
    /// frame), `angular[k]` = k-th time derivative of its world angular velocity ω (rad/s, …,
    /// k = 0..=3). The rotation's jet solves Ṙ = ω̂ R: R_{k+1} = Σ_{j ≤ k} W_j R_{k−j} / (k + 1) in
    /// Taylor coefficients (W_j those of ω̂).
    pub fn from_world_derivatives(t: f64, position: &[Vector3<f64>; 5], rotation: &Matrix3<f64>, angular: &[Vector3<f64>; 4]) -> MotionSample {
        let mut fact = 1.0;
        let w: Vec<Matrix3<f64>> = (0..4)
            .map(|j| {
                if j > 0 {
                    fact *= j as f64;
                }
                angular[j].cross_matrix() / fact
            })
            .collect();
        let mut r = vec![*rotation];
        for k in 0..4 {
            let next = (0..=k).fold(Matrix3::zeros(), |acc, j| acc + w[j] * r[k - j]) / (k + 1) as f64;
            r.push(next);
        }
        let rj = Matrix3::from_fn(|i, j| Jet4::new(std::array::from_fn(|k| r[k][(i, j)])));
        let tj = Vector3::from_fn(|i, _| Jet4::from_derivatives(&std::array::from_fn::<f64, 5, _>(|k| position[k][i])));
        MotionSample { t, y: Motion { r: rj, t: tj } }
    }

    /// Whether the time and every coefficient are finite.
    fn is_finite(&self) -> bool {
        self.t.is_finite() && self.y.r.iter().chain(self.y.t.iter()).all(|x| x.c.iter().all(|c| c.is_finite()))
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
    /// The Newton tolerance on the normalized residual.
    pub fn tolerance(mut self, v: f64) -> Self {
        self.tolerance = v;
        self
    }
    /// The regularity below which a sample is flagged near-singular.
    pub fn min_regularity(mut self, v: f64) -> Self {
        self.min_regularity = v;
        self
    }
}

/// The motion at one lifted sample.
#[derive(Clone, Debug, PartialEq)]
pub struct LiftedState {
    /// Configuration (the model's coordinates).
    pub q: Vec<f64>,
    /// Velocity, in velocity coordinates (length nv; a floating joint's body twist, linear then
    /// angular, in the child frame).
    pub qd: Vec<f64>,
    /// Acceleration: the time derivative of `qd` (length nv).
    pub qdd: Vec<f64>,
    /// Feed-forward inputs, in [`Bundle::input_layout`] order.
    pub inputs: Vec<f64>,
    /// |F u − τ| / |τ| of the actuated equations.
    pub input_residual: f64,
    /// (s_i, ṡ_i, s̈_i) per shape coordinate.
    pub shape: Vec<[f64; 3]>,
}

/// How a sample's lift went. Only [`LiftStatus::Lifted`] is a trusted sample; its `Display` is
/// the explanation users see (the CLI's and the services' `message`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LiftStatus {
    /// Lifted.
    #[error("lifted")]
    Lifted,
    /// A NaN or infinite time, pose or derivative.
    #[error("the sample is not finite (NaN or infinite time, pose or derivative)")]
    NotFinite,
    /// Not after the previous sample (skipped).
    #[error("t = {t} is not after the previous sample's t = {previous}: samples must be in increasing time; this one was skipped")]
    NotIncreasing {
        /// This sample's time (s).
        t: f64,
        /// The previous sample's time (s).
        previous: f64,
    },
    /// No shape satisfies the unactuated equations.
    #[error(
        "no shape satisfies the unactuated equations for this flat-output acceleration: the plan cannot be realised by the actuators ({shape} = any value)"
    )]
    NoRoot {
        /// The shape joints' names.
        shape: String,
    },
    /// The lift gave non-finite values.
    #[error("the lift gave non-finite values: the sample is out of range (too large a pose, rate or time step)")]
    OutOfRange,
    /// The feed-forward inputs' least squares did not converge.
    #[error("the feed-forward inputs could not be computed (least squares did not converge)")]
    InputsUnsolved,
    /// The shape is barely determined here.
    #[error(
        "near-singular lift: regularity {regularity:.2e} < {min_regularity:.0e}, the unactuated equations barely depend on the shape here (e.g. free fall: no force to orient the robot), so {shape} is not determined"
    )]
    NearSingular {
        /// The regularity found.
        regularity: f64,
        /// The threshold.
        min_regularity: f64,
        /// The shape joints' names.
        shape: String,
    },
    /// The lifted shape is inside the singular set of a `flat_except` map (its shape, the map's
    /// regularity there and why): refused, whatever the Newton found.
    #[error("{0}")]
    InSingularSet(Box<SingularPoint>),
    /// The Newton did not converge.
    #[error("the lift did not converge (residual {residual:.2e}, tolerance {tolerance:.0e})")]
    Unconverged {
        /// The residual reached.
        residual: f64,
        /// The tolerance.
        tolerance: f64,
    },
    /// Off the branch the neighbours predict (not trusted).
    #[error(
        "inconsistent with its neighbours: {shape} = {value:.4}, but the Taylor prediction from the last trusted sample (t = {from}) is {predicted:.4} (another branch of the shape equation, or an outlier in the plan); not trusted: the next samples continue from t = {from}"
    )]
    Inconsistent {
        /// The shape joints' names.
        shape: String,
        /// The shape found.
        value: f64,
        /// The Taylor prediction.
        predicted: f64,
        /// Time of the last trusted sample (s).
        from: f64,
    },
    /// The plan moved to another branch; continuing from here.
    #[error(
        "{jumps} samples since the last trusted one (t = {from}) disagree with it: the plan has moved to another branch ({shape} = {value:.4}, predicted {predicted:.4}); continuing from this sample"
    )]
    BranchChanged {
        /// Samples since the last trusted one.
        jumps: usize,
        /// The shape joints' names.
        shape: String,
        /// The shape found.
        value: f64,
        /// The Taylor prediction.
        predicted: f64,
        /// Time of the last trusted sample (s).
        from: f64,
    },
}

/// One sample of a lifted trajectory: the motion where one was found (also for flagged samples
/// that are near-singular, inside the map's singular set, unconverged or off-branch), and the
/// status.
#[derive(Clone, Debug, PartialEq)]
pub struct LiftedSample {
    /// Time (s).
    pub t: f64,
    /// The motion, where one was found.
    pub state: Option<LiftedState>,
    /// |e| at the returned shape.
    pub residual: Option<f64>,
    /// The lift's regularity at the returned shape.
    pub regularity: Option<f64>,
    /// What happened.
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
    shape: Vec<[f64; 3]>,
    /// max_i |e_i|.
    residual: f64,
    regularity: f64,
    /// ∂e/∂s along the motion (the Newton Jacobian, d × d column-major), reused by the next sample.
    slope: Slope,
    converged: bool,
    q: Vec<f64>,
    v: Vec<Jet4>,
    tau: Vec<f64>,
    f: DMatrix<f64>,
}

/// ∂e/∂s along the motion: d × d jets, column-major.
type Slope = Vec<Jet<3>>;

/// One evaluation of the unactuated residual along the motion.
struct Residual<const N: usize> {
    /// e_i, one per unactuated direction.
    e: Vec<Jet<N>>,
    /// q at t = 0.
    q: Vec<f64>,
    /// The velocity jets (velocity coordinates).
    v: Vec<Jet<N>>,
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

    /// The robot's bundle.
    pub fn bundle(&self) -> &Bundle {
        &self.ev.bundle
    }

    /// A planar sample as a motion sample of the robot's group.
    pub fn motion_sample(&self, sample: &FlatSample) -> MotionSample {
        MotionSample { t: sample.t, y: self.flat_element(&sample.y) }
    }

    /// The flat output as a planar element from world coordinates (translation groups drop the
    /// angle; a one-dimensional translation projects onto its axis).
    fn flat_element<T: Real>(&self, y: &[T; 3]) -> Motion<T> {
        Motion::of_planar(&match self.ev.bundle.group {
            Group::Translation1 { axis } => {
                let a = [T::c(axis[0]), T::c(axis[1])];
                let d = y[0] * a[0] + y[1] * a[1];
                Planar { angle: T::zero(), t: [d * a[0], d * a[1]] }
            }
            Group::Translation2 => Planar { angle: T::zero(), t: [y[0], y[1]] },
            _ => Planar { angle: y[2], t: [y[0], y[1]] },
        })
    }

    /// The normalized unactuated residuals e_i(t) as jets, for the shape jets s_r(t) = s0 + s1 t +
    /// s2 t²/2 (per coordinate) and flat-output jets `y`; also q(t), and τ and F at t = 0.
    /// Coefficients k ≤ N − 3 of e are exact. (τ and F at t = 0 serve the feed-forward inputs.)
    fn residual<const N: usize>(&self, s: &[[f64; 3]], y: &Motion<Jet<N>>) -> Residual<N> {
        let sj: Vec<Jet<N>> = s
            .iter()
            .map(|s| {
                let mut c = [0.0; N];
                c[0] = s[0];
                if N > 1 {
                    c[1] = s[1];
                }
                if N > 2 {
                    c[2] = 0.5 * s[2];
                }
                Jet::new(c)
            })
            .collect();
        // Only coefficients k ≤ N − 3 of e are exact, so the forces run on q, q̇, q̈ truncated to
        // them (Jet<3> for the Newton's Jet<5>, Jet<1> for the static scan's Jet<3>).
        if N >= 5 { self.residual_to::<N, 3>(&sj, y) } else { self.residual_to::<N, 1>(&sj, y) }
    }

    /// [`Self::residual`] with the forces on jets of M coefficients (M ≤ N − 2). A floating base
    /// takes the forces' kinematics from the pass that gives g1(s) (see
    /// [`Bundle::floating_configuration_at`]) and its velocity from the motion g · g1⁻¹; other
    /// bases q = Q(s, y) and its kinematics.
    fn residual_to<const N: usize, const M: usize>(&self, sj: &[Jet<N>], y: &Motion<Jet<N>>) -> Residual<N> {
        let b = &self.ev.bundle;
        let m = &b.model;
        let cut = |x: &Jet<N>| Jet::<M>::new(std::array::from_fn(|k| if k < N { x.c[k] } else { 0.0 }));
        let g = self.ev.reference_element(sj, y);
        let (q, v, mut data) = match b.floating_configuration_at(sj, &g, self.ev.reference) {
            Some(c) => {
                let q0: Vec<f64> = c.neutral.iter().map(|x| x.c[0]).collect();
                let q = b.act(&c.motion.re(), &q0);
                // The shape coordinates' rates; the other coordinates are constant in q0(s), and
                // the floating joint's velocity is the body velocity of its motion.
                let mut v = vec![Jet::<N>::constant(0.0); m.nv()];
                for &sc in &b.shape_coords {
                    v[m.velocity_index(sc)] = c.neutral[sc].shift();
                }
                let l = c.joint_motion(m);
                let (lin, ang) = l.body_velocity(&Motion { r: l.r.map(|x| x.shift()), t: l.t.map(|x| x.shift()) });
                let iv = m.joints[c.joint].idx_v;
                v[iv..iv + 3].copy_from_slice(lin.as_slice());
                v[iv + 3..iv + 6].copy_from_slice(ang.as_slice());
                (q, v, c.forces_kinematics(m, cut))
            }
            None => {
                let q = b.configuration_at(sj, &g, self.ev.reference);
                let v = self.velocity_jets(&q);
                let data = m.kinematics(&q.iter().map(cut).collect::<Vec<_>>());
                (q.iter().map(|x| x.c[0]).collect(), v, data)
            }
        };
        let (e, tau, f) = self.forces::<N, M>(&mut data, &v, sj.len());
        Residual { e, q, v, tau, f }
    }

    /// The velocity jets v(t) (velocity coordinates, length nv) of the configuration jets q(t):
    /// q′ for one-coordinate and planar joints; for a floating joint the body twist (Rᵀ ṗ, ω with
    /// ω̂ = Rᵀ Ṙ). The highest coefficient is not known (0).
    fn velocity_jets<const N: usize>(&self, q: &[Jet<N>]) -> Vec<Jet<N>> {
        self.ev.bundle.model.velocity_along(q, |x| x.shift())
    }

    /// The d normalized residuals e (their first M coefficients, the rest zero), and τ and F at
    /// t = 0, from the kinematics at q(t) (`data`, M coefficients) and v(t): RNEA and input matrix
    /// on q, q̇ = v, q̈ = v′ truncated to M coefficients (exact for e's first M when M ≤ N − 2).
    fn forces<const N: usize, const M: usize>(&self, data: &mut Data<Jet<M>>, v: &[Jet<N>], d: usize) -> (Vec<Jet<N>>, Vec<f64>, DMatrix<f64>) {
        let b = &self.ev.bundle;
        let cut = |x: &Jet<N>| Jet::<M>::new(std::array::from_fn(|k| if k < N { x.c[k] } else { 0.0 }));
        let qd: Vec<Jet<M>> = v.iter().map(cut).collect();
        let qdd: Vec<Jet<M>> = v.iter().map(|x| cut(&x.shift())).collect();
        let tau = b.model.inverse_dynamics(data, &qd, &qdd, &b.gravity);
        let f = b.input_matrix_at(data);
        let tau_re: Vec<f64> = tau.iter().map(|x| x.re()).collect();
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let tau_norm = norm(&tau_re).max(self.force_floor);
        let pad = |e: Jet<M>| Jet::new(std::array::from_fn(|k| if k < M { e.c[k] } else { 0.0 }));
        let f_re = f.map(|x| x.re());
        if d == 1 {
            let n = kernel_vector(&f);
            let n_re: Vec<f64> = n.iter().map(|x| x.re()).collect();
            let scale = norm(&n_re).max(1e-300) * tau_norm;
            let e = n.iter().zip(&tau).fold(Jet::<M>::constant(0.0), |acc, (a, b)| acc + *a * *b) / Jet::constant(scale);
            return (vec![pad(e)], tau_re, f_re);
        }
        // N_i = P e_{c_i} (P = I − F (FᵀF)⁻¹ Fᵀ, columns chosen at the value), so N_iᵀ τ = (P τ)_{c_i}:
        // one solve with FᵀF instead of P itself; |N_i| = |P e_{c_i}| at the value.
        let (cols, norms) = kernel_columns(&f_re, d);
        let ptau = projected_components(&f, tau.as_slice(), &cols);
        let e = norms
            .iter()
            .enumerate()
            .map(|(i, norm)| {
                let scale = norm.max(1e-300) * tau_norm;
                pad(ptau.as_ref().map_or(Jet::constant(f64::NAN), |p| p[i] / Jet::constant(scale)))
            })
            .collect();
        (e, tau_re, f_re)
    }

    /// e at (s, ṡ = 0, s̈ = 0) for the value of y, ẏ, ÿ (the static-shape residuals of the scan).
    fn residual0(&self, s: &[f64], y: &Motion<Jet4>) -> Vec<f64> {
        let s: Vec<[f64; 3]> = s.iter().map(|x| [*x, 0.0, 0.0]).collect();
        self.residual::<3>(&s, &truncate(y)).e.iter().map(|e| e.c[0]).collect()
    }

    /// Newton on the shape jets s_r(t) = s0 + s1 t + s2 t²/2 from `guess`: e(t) ≡ 0 to second order
    /// in t. To first order δe(t) = D(t) δs(t) with D(t) = ∂e/∂s along the motion (a block
    /// lower-triangular Toeplitz Jacobian), so the Newton step is the jet quotient D⁻¹ e; D comes
    /// from forward differences of the exact residual jets.
    fn solve(&self, y: &Motion<Jet4>, guess: &[[f64; 3]], hint: Option<Slope>) -> Solved {
        let d = guess.len();
        let mut s = guess.to_vec();
        let mut r = self.residual::<5>(&s, y);
        let mut jac = hint.clone().unwrap_or_else(|| vec![Jet::<3>::constant(0.0); d * d]);
        let mut converged = false;
        for it in 0..self.options.max_iterations {
            if !r.e.iter().all(|e| e.c.iter().all(|x| x.is_finite())) {
                break;
            }
            if (it == 0 && hint.is_none()) || it % 4 == 3 {
                // The Jacobian, refreshed every few iterations (a chord method in between).
                for j in 0..d {
                    let h = 1e-7 * (1.0 + s[j][0].abs());
                    let mut sh = s.clone();
                    sh[j][0] += h;
                    let eh = self.residual::<5>(&sh, y).e;
                    for i in 0..d {
                        jac[j * d + i] = Jet::new(std::array::from_fn(|k| (eh[i].c[k] - r.e[i].c[k]) / h));
                    }
                }
            }
            let e3: Vec<Jet<3>> = r.e.iter().map(|e| Jet::<3>::new([e.c[0], e.c[1], e.c[2]])).collect();
            let Some(step) = jet_solve(&jac, &e3) else { break };
            let step: Vec<[f64; 3]> = step.iter().map(|x| [x.c[0], x.c[1], 2.0 * x.c[2]]).collect();
            // The step is the remaining error of the current iterate: accept it when small.
            if step.iter().zip(&s).all(|(st, s)| st[0].abs() <= 1e-10 && st[1].abs() <= 1e-8 * (1.0 + s[1].abs()) && st[2].abs() <= 1e-6 * (1.0 + s[2].abs())) {
                converged = true;
                break;
            }
            for (s, st) in s.iter_mut().zip(&step) {
                *s = [s[0] - st[0].clamp(-0.5, 0.5), s[1] - st[1], s[2] - st[2]];
            }
            r = self.residual::<5>(&s, y);
        }
        let residual = r.e.iter().fold(0.0f64, |a, e| a.max(e.c[0].abs()));
        let regularity = regularity_of(&jac, d);
        Solved { shape: s, residual, regularity, slope: jac, converged, q: r.q, v: r.v, tau: r.tau, f: r.f }
    }

    /// Roots of the static-shape residual over S (global search), each refined by bisection.
    /// (One shape coordinate; see [`Self::nearest_root`] for more.)
    pub fn roots(&self, sample: &FlatSample) -> Vec<f64> {
        self.roots_of(&self.flat_element(&sample.y))
    }

    /// [`Self::roots`] for the flat output's jet as a motion of the group.
    fn roots_of(&self, y: &Motion<Jet4>) -> Vec<f64> {
        let b = &self.ev.bundle;
        let n = self.options.scan_points.max(8);
        let (lo, hi, periodic) = match b.space.factors()[0] {
            // Offset from ±π and 0 by an irrational fraction of a step, so that symmetric roots
            // (e.g. exactly upside down) never sit on a grid point.
            ShapeDomain::Circle => {
                let off = (0.5f64.sqrt() - 0.5) * TAU / n as f64;
                (-std::f64::consts::PI + off, std::f64::consts::PI + off, true)
            }
            ShapeDomain::Interval { lower, upper } => (lower, upper, false),
        };
        let grid: Vec<f64> = (0..=n).map(|i| lo + (hi - lo) * i as f64 / n as f64).collect();
        let vals: Vec<f64> = grid.iter().map(|&s| self.residual0(&[s], y)[0]).collect();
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
                let fm = self.residual0(&[m], y)[0];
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
    /// nearest it. One coordinate: every root of the scan over S, refined by bisection. More: the
    /// static Newton from `near`, else from the points of a coarse grid over S (nearest first),
    /// the first that converges.
    fn nearest_root(&self, y: &Motion<Jet4>, near: &[f64]) -> Option<Vec<f64>> {
        let b = &self.ev.bundle;
        if near.len() == 1 {
            let near = near[0];
            let circle = matches!(b.space.factors()[0], ShapeDomain::Circle);
            return self
                .roots_of(y)
                .into_iter()
                .map(|r| if circle { r + TAU * ((near - r) / TAU).round() } else { r })
                .min_by(|a, b| (a - near).abs().total_cmp(&(b - near).abs()))
                .map(|r| vec![r]);
        }
        if let Some(r) = self.static_newton(y, near) {
            return Some(r);
        }
        let n: usize = 8;
        let meshes: Vec<crate::fem::Mesh> = b.space.factors().iter().map(|f| crate::fem::Mesh::new(*f, 1)).collect();
        let d = near.len();
        let mut seeds: Vec<(f64, Vec<f64>)> = (0..n.pow(d as u32))
            .map(|mut k| {
                let s: Vec<f64> = meshes
                    .iter()
                    .zip(near)
                    .map(|(m, x)| {
                        let i = k % n;
                        k /= n;
                        let v = m.lower() + m.length() * (i as f64 + 0.5) / n as f64;
                        if m.periodic() { v + TAU * ((x - v) / TAU).round() } else { v }
                    })
                    .collect();
                (s.iter().zip(near).map(|(a, b)| (a - b).powi(2)).sum::<f64>(), s)
            })
            .collect();
        seeds.sort_by(|a, b| a.0.total_cmp(&b.0));
        seeds.into_iter().find_map(|(_, s)| self.static_newton(y, &s))
    }

    /// Newton on the static-shape residuals from `start` (d > 1; forward-difference Jacobian),
    /// within the shape space; None when it does not converge.
    fn static_newton(&self, y: &Motion<Jet4>, start: &[f64]) -> Option<Vec<f64>> {
        let b = &self.ev.bundle;
        let d = start.len();
        let mut s = start.to_vec();
        let inside = |s: &[f64]| {
            b.space.factors().iter().zip(s).all(|(f, x)| match *f {
                ShapeDomain::Circle => true,
                ShapeDomain::Interval { lower, upper } => *x >= lower - 1e-9 && *x <= upper + 1e-9,
            })
        };
        for _ in 0..30 {
            let e = self.residual0(&s, y);
            if !e.iter().all(|x| x.is_finite()) {
                return None;
            }
            if e.iter().all(|x| x.abs() <= 1e-11) {
                return inside(&s).then_some(s);
            }
            let mut jac = DMatrix::zeros(d, d);
            for j in 0..d {
                let h = 1e-7 * (1.0 + s[j].abs());
                let mut sh = s.clone();
                sh[j] += h;
                let eh = self.residual0(&sh, y);
                for i in 0..d {
                    jac[(i, j)] = (eh[i] - e[i]) / h;
                }
            }
            let step = jac.lu().solve(&nalgebra::DVector::from_column_slice(&e))?;
            for (x, st) in s.iter_mut().zip(step.iter()) {
                *x -= st.clamp(-0.5, 0.5);
            }
            if step.iter().all(|x| x.abs() <= 1e-12) {
                return inside(&s).then_some(s);
            }
        }
        None
    }

    /// Lift one sample from a guess of (s, ṡ, s̈) per shape coordinate; `global` first replaces
    /// the guess of s by the nearest root of the global search.
    pub fn lift_sample(&self, sample: &FlatSample, guess: &[[f64; 3]], global: bool) -> LiftedSample {
        if sample.y.iter().any(|j| j.c.iter().any(|x| !x.is_finite())) {
            return LiftedSample::failed(sample.t, LiftStatus::NotFinite);
        }
        self.lift_one(&self.motion_sample(sample), guess, global, None).0
    }

    /// [`Self::lift_sample`] for a motion sample (projected onto the robot's group).
    pub fn lift_motion_sample(&self, sample: &MotionSample, guess: &[[f64; 3]], global: bool) -> LiftedSample {
        self.lift_one(&self.project(sample), guess, global, None).0
    }

    /// A motion sample projected onto the robot's group.
    fn project(&self, sample: &MotionSample) -> MotionSample {
        MotionSample { t: sample.t, y: self.ev.bundle.group.project(&sample.y) }
    }

    /// As [`Lifter::lift_sample`], with a predicted Newton Jacobian; also returns the Jacobian.
    fn lift_one(&self, sample: &MotionSample, guess: &[[f64; 3]], global: bool, hint: Option<Slope>) -> (LiftedSample, Option<Slope>) {
        let t = sample.t;
        if !sample.is_finite() {
            return (LiftedSample::failed(t, LiftStatus::NotFinite), None);
        }
        let mut guess = guess.to_vec();
        let values = |g: &[[f64; 3]]| g.iter().map(|x| x[0]).collect::<Vec<f64>>();
        if global {
            match self.nearest_root(&sample.y, &values(&guess)) {
                Some(r) => guess = r.iter().map(|x| [*x, 0.0, 0.0]).collect(),
                None => return (self.no_root(sample), None),
            }
        }
        let mut sol = self.solve(&sample.y, &guess, if global { None } else { hint });
        let strayed = sol.shape.iter().zip(&guess).any(|(a, b)| (a[0] - b[0]).abs() > 0.5);
        if !global && (!sol.converged || strayed) {
            // Continuation lost the branch: restart from the global search near the guess.
            match self.nearest_root(&sample.y, &values(&guess)) {
                Some(r) => {
                    let start: Vec<[f64; 3]> = r.iter().zip(&guess).map(|(x, g)| [*x, g[1], g[2]]).collect();
                    sol = self.solve(&sample.y, &start, None)
                }
                None => return (self.no_root(sample), None),
            }
        }
        let slope = sol.slope.clone();
        (self.finish(t, sol), Some(slope))
    }

    fn no_root(&self, sample: &MotionSample) -> LiftedSample {
        LiftedSample::failed(sample.t, LiftStatus::NoRoot { shape: self.ev.bundle.shape_name().to_string() })
    }

    fn finish(&self, t: f64, sol: Solved) -> LiftedSample {
        let b = &self.ev.bundle;
        let q = sol.q;
        let qd: Vec<f64> = sol.v.iter().map(|x| x.c[0]).collect();
        let qdd: Vec<f64> = sol.v.iter().map(|x| x.c[1]).collect();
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
        let solved = solve_inputs(&f, &tau);
        let (inputs, input_residual) = match solved {
            Some(u) if finite(u.as_slice()) => {
                let r = (&f * &u - &tau).norm() / tau.norm().max(self.force_floor);
                (u.as_slice().to_vec(), r)
            }
            _ => return LiftedSample::failed(t, LiftStatus::InputsUnsolved),
        };
        let regular = sol.regularity >= self.options.min_regularity;
        let within = sol.residual <= self.options.tolerance;
        let shape: Vec<f64> = sol.shape.iter().map(|x| x[0]).collect();
        let status = if let Some(p) = self.ev.singular_at(&shape) {
            LiftStatus::InSingularSet(Box::new(p))
        } else if !regular {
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
    /// nearest `seed` (the first shape joint's value, the others 0; default 0); later samples
    /// continue from the last trusted one (see [`LiftStream`]). Samples whose time does not
    /// increase are refused (flagged) and skipped; continuous coordinates are unwrapped so the
    /// output is continuous.
    pub fn lift(&self, samples: &[FlatSample], seed: Option<f64>) -> Vec<LiftedSample> {
        self.lift_from(samples, seed.map(|s| vec![s]))
    }

    /// [`Self::lift`] with a seed for every shape coordinate (missing ones 0).
    pub fn lift_from(&self, samples: &[FlatSample], seed: Option<Vec<f64>>) -> Vec<LiftedSample> {
        let mut stream = self.stream(seed);
        samples.iter().map(|s| stream.push(s)).collect()
    }

    /// [`Self::lift_from`] for motion samples (any group; each projected onto the robot's).
    pub fn lift_motions(&self, samples: &[MotionSample], seed: Option<Vec<f64>>) -> Vec<LiftedSample> {
        let mut stream = self.stream(seed);
        samples.iter().map(|s| stream.push_motion(s)).collect()
    }

    /// A lift that takes one sample at a time (memory independent of the trajectory's length),
    /// first sample nearest `seed` (the shape joints' values, missing ones 0).
    pub fn stream(&self, seed: Option<Vec<f64>>) -> LiftStream<'_, 'a> {
        let d = self.ev.bundle.shape_dim();
        let mut seed = seed.unwrap_or_default();
        seed.resize(d, 0.0);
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
    shape: Vec<[f64; 3]>,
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
    seed: Vec<f64>,
    last: Option<Trusted>,
    last_t: f64,
    /// (t, s̈ per coordinate) of the trusted sample before the last.
    jerk_from: Option<(f64, Vec<f64>)>,
    slope: Option<Slope>,
    jumps: usize,
}

impl LiftStream<'_, '_> {
    /// Lift the next planar sample.
    pub fn push(&mut self, sample: &FlatSample) -> LiftedSample {
        if sample.t.is_finite() && sample.t > self.last_t && sample.y.iter().any(|j| j.c.iter().any(|x| !x.is_finite())) {
            // Not finite (checked on the coordinates: sin and cos of an infinite angle are NaN).
            self.last_t = sample.t;
            return LiftedSample::failed(sample.t, LiftStatus::NotFinite);
        }
        self.push_group(&self.lifter.motion_sample(sample))
    }

    /// Lift the next motion sample (projected onto the robot's group).
    pub fn push_motion(&mut self, sample: &MotionSample) -> LiftedSample {
        self.push_group(&self.lifter.project(sample))
    }

    /// Lift the next sample, already an element of the robot's group.
    fn push_group(&mut self, sample: &MotionSample) -> LiftedSample {
        let lifter = self.lifter;
        if sample.t.is_finite() && sample.t <= self.last_t {
            return LiftedSample::failed(sample.t, LiftStatus::NotIncreasing { t: sample.t, previous: self.last_t });
        }
        let mut predicted: Option<Vec<f64>> = None;
        let (mut lifted, d) = match &self.last {
            Some(tr) => {
                let t0 = tr.t;
                let dt = sample.t - t0;
                let guess: Vec<[f64; 3]> = tr
                    .shape
                    .iter()
                    .enumerate()
                    .map(|(r, s)| {
                        let s3 = match &self.jerk_from {
                            Some((t1, s2_prev)) if t0 > *t1 && dt < 4.0 * (t0 - t1) => (s[2] - s2_prev[r]) / (t0 - t1),
                            _ => 0.0,
                        };
                        [s[0] + s[1] * dt + 0.5 * s[2] * dt * dt + s3 * dt.powi(3) / 6.0, s[1] + s[2] * dt + 0.5 * s3 * dt * dt, s[2] + s3 * dt]
                    })
                    .collect();
                if guess.iter().all(|g| g.iter().all(|x| x.is_finite())) {
                    predicted = Some(guess.iter().map(|g| g[0]).collect());
                    // The Jacobian jets moved to the new time.
                    let hint = self
                        .slope
                        .as_ref()
                        .map(|sl| sl.iter().map(|d| Jet::new([d.c[0] + d.c[1] * dt + d.c[2] * dt * dt, d.c[1] + 2.0 * d.c[2] * dt, d.c[2]])).collect());
                    lifter.lift_one(sample, &guess, false, hint)
                } else {
                    // A gap too long to extrapolate over: the global search near the last shape.
                    let at: Vec<[f64; 3]> = tr.shape.iter().map(|s| [s[0], 0.0, 0.0]).collect();
                    lifter.lift_one(sample, &at, true, None)
                }
            }
            None => {
                let at: Vec<[f64; 3]> = self.seed.iter().map(|s| [*s, 0.0, 0.0]).collect();
                lifter.lift_one(sample, &at, true, None)
            }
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
            // The coordinate farthest from its prediction (wrapped on circles).
            let factors = lifter.ev.bundle.space.factors();
            let (mut worst, mut jump) = (0, 0.0f64);
            for (r, (s, p)) in st.shape.iter().zip(&p).enumerate() {
                let mut j = s[0] - p;
                if matches!(factors[r], ShapeDomain::Circle) {
                    j -= TAU * (j / TAU).round();
                }
                if j.abs() > jump.abs() {
                    (worst, jump) = (r, j);
                }
            }
            if jump.abs() > MAX_SHAPE_JUMP {
                self.jumps += 1;
                let shape = lifter.ev.bundle.shape_names()[worst].to_string();
                let from = self.last.as_ref().map_or(f64::NAN, |tr| tr.t);
                let (value, predicted) = (st.shape[worst][0], p[worst]);
                lifted.status = if self.jumps < REANCHOR_AFTER {
                    trust = false;
                    LiftStatus::Inconsistent { shape, value, predicted, from }
                } else {
                    LiftStatus::BranchChanged { jumps: self.jumps, shape, value, predicted, from }
                };
            }
        }
        if trust {
            self.jumps = 0;
            self.slope = d;
            self.jerk_from = self.last.as_ref().map(|tr| (tr.t, tr.shape.iter().map(|s| s[2]).collect()));
            self.last = Some(Trusted { t: sample.t, shape: st.shape.clone(), q: st.q.clone() });
        } else {
            self.jerk_from = None;
        }
        lifted
    }
}

/// The motion's jets truncated (or padded with zeros) to M coefficients.
fn truncate<const N: usize, const M: usize>(y: &Motion<Jet<N>>) -> Motion<Jet<M>> {
    let cut = |x: &Jet<N>| Jet::<M>::new(std::array::from_fn(|k| if k < N { x.c[k] } else { 0.0 }));
    Motion { r: y.r.map(|x| cut(&x)), t: y.t.map(|x| cut(&x)) }
}

/// The feed-forward inputs: u with F u = τ. The normal equations by Cholesky where F is well
/// conditioned (the factor's diagonal within 1e4: κ(FᵀF) ≲ 1e8, so u to ~1e-8); else (redundant
/// or nearly dependent inputs) the least-norm answer of a bounded SVD (nalgebra's unbounded one
/// may iterate forever on extreme entries).
fn solve_inputs(f: &DMatrix<f64>, tau: &nalgebra::DVector<f64>) -> Option<nalgebra::DVector<f64>> {
    let conditioned = |c: &nalgebra::linalg::Cholesky<f64, nalgebra::Dyn>| {
        let d = c.l_dirty().diagonal();
        d.min() > 1e-4 * d.max()
    };
    let normal = f.tr_mul(f).cholesky().filter(conditioned).map(|c| c.solve(&f.tr_mul(tau))).filter(|u| u.iter().all(|x| x.is_finite()));
    normal.or_else(|| f.clone().try_svd(true, true, f64::EPSILON, 1000).and_then(|svd| svd.solve(tau, 1e-12).ok()))
}

/// [`crate::geometry::ukernel_columns`] with the chosen columns' norms |P e_c|, P = I − F (FᵀF)⁻¹ Fᵀ
/// (F: n × k), without forming P's columns as vectors: the greedy choice (largest norm, then largest
/// part orthogonal to those chosen) is a pivoted Cholesky of the Gram matrix of P's columns, which
/// is P itself (P = Pᵀ = P²), and |P e_c| = √P_cc. P = I where FᵀF is not positive definite (as
/// [`crate::geometry::kernel_projector`]).
fn kernel_columns(f: &DMatrix<f64>, count: usize) -> (Vec<usize>, Vec<f64>) {
    let (n, k) = f.shape();
    // L Lᵀ = FᵀF (row-major k × k), then B = L⁻¹ Fᵀ (k × n) and P = I − BᵀB.
    let mut l = vec![0.0; k * k];
    let mut definite = true;
    'chol: for a in 0..k {
        for b in 0..=a {
            let mut x: f64 = (0..n).map(|r| f[(r, a)] * f[(r, b)]).sum();
            for c in 0..b {
                x -= l[a * k + c] * l[b * k + c];
            }
            if a == b {
                if !(x > 0.0) {
                    definite = false;
                    break 'chol;
                }
                l[a * k + a] = x.sqrt();
            } else {
                l[a * k + b] = x / l[b * k + b];
            }
        }
    }
    let mut p = vec![0.0; n * n];
    for i in 0..n {
        p[i * n + i] = 1.0;
    }
    if definite {
        let mut bt = vec![0.0; n * k];
        for r in 0..n {
            for a in 0..k {
                let mut x = f[(r, a)];
                for c in 0..a {
                    x -= l[a * k + c] * bt[r * k + c];
                }
                bt[r * k + a] = x / l[a * k + a];
            }
        }
        for i in 0..n {
            for j in i..n {
                let x: f64 = (0..k).map(|a| bt[i * k + a] * bt[j * k + a]).sum();
                p[i * n + j] -= x;
                if i != j {
                    p[j * n + i] -= x;
                }
            }
        }
    }
    // Pivoted Cholesky of P: residual[c] = |P e_c|² minus its parts along the chosen columns.
    let mut residual: Vec<f64> = (0..n).map(|c| p[c * n + c]).collect();
    let mut u: Vec<Vec<f64>> = Vec::with_capacity(count);
    let mut cols = Vec::with_capacity(count);
    for _ in 0..count.min(n) {
        let mut best = (usize::MAX, -1.0);
        for c in (0..n).filter(|c| !cols.contains(c)) {
            let r = residual[c].max(0.0).sqrt();
            if r > best.1 {
                best = (c, r);
            }
        }
        let (c, r) = best;
        if c == usize::MAX {
            break;
        }
        let uc: Vec<f64> = (0..n).map(|x| (p[x * n + c] - u.iter().map(|v| v[x] * v[c]).sum::<f64>()) / r.max(1e-300)).collect();
        for (x, res) in residual.iter_mut().enumerate() {
            *res -= uc[x] * uc[x];
        }
        u.push(uc);
        cols.push(c);
    }
    let norms = cols.iter().map(|&c| p[c * n + c].max(0.0).sqrt()).collect();
    (cols, norms)
}

/// Components `cols` of P τ, P = I − F (FᵀF)⁻¹ Fᵀ the projector onto ker Fᵀ (F: n × k), by
/// Gaussian elimination on FᵀF (pivots chosen at the value); None where FᵀF is singular.
fn projected_components<T: Real>(f: &DMatrix<T>, tau: &[T], cols: &[usize]) -> Option<Vec<T>> {
    let (n, k) = f.shape();
    let mut g = vec![T::zero(); k * (k + 1)];
    for a in 0..k {
        for b in a..k {
            let mut x = T::zero();
            for r in 0..n {
                x += f[(r, a)] * f[(r, b)];
            }
            g[a * (k + 1) + b] = x;
            g[b * (k + 1) + a] = x;
        }
        let mut x = T::zero();
        for r in 0..n {
            x += f[(r, a)] * tau[r];
        }
        g[a * (k + 1) + k] = x;
    }
    // Row-major augmented [FᵀF | Fᵀτ].
    let w = k + 1;
    for c in 0..k {
        let p = (c..k).max_by(|&i, &j| g[i * w + c].re().abs().total_cmp(&g[j * w + c].re().abs()))?;
        let pivot = g[p * w + c].re().abs();
        if pivot.is_nan() || pivot <= 1e-300 {
            return None;
        }
        if p != c {
            for j in 0..w {
                g.swap(c * w + j, p * w + j);
            }
        }
        let inv = T::one() / g[c * w + c];
        for r in c + 1..k {
            let m = g[r * w + c] * inv;
            for j in c..w {
                let x = g[c * w + j];
                g[r * w + j] -= m * x;
            }
        }
    }
    let mut x = vec![T::zero(); k];
    for c in (0..k).rev() {
        let mut v = g[c * w + k];
        for j in c + 1..k {
            v -= g[c * w + j] * x[j];
        }
        x[c] = v / g[c * w + c];
    }
    Some(
        cols.iter()
            .map(|&c| {
                let mut v = tau[c];
                for (j, xj) in x.iter().enumerate() {
                    v -= f[(c, j)] * *xj;
                }
                v
            })
            .collect(),
    )
}

/// A basis N_i of ker Fᵀ (`d` vectors) as smooth functions of F: for d = 1 [`kernel_vector`];
/// otherwise the columns of the projector I − F (FᵀF)⁻¹ Fᵀ chosen at the value part.
#[cfg(test)]
fn kernel_basis<T: Real>(f: &DMatrix<T>, d: usize) -> Vec<Vec<T>> {
    if d == 1 {
        return vec![kernel_vector(f)];
    }
    let p = kernel_projector(f);
    crate::geometry::ukernel_columns(&f.map(|x| x.re()), d).into_iter().map(|c| p.column(c).iter().copied().collect()).collect()
}

/// x(t) = D(t)⁻¹ e(t) for jets: D (d × d, column-major) and e (d). One coordinate: the jet
/// quotient; more: the block Toeplitz recursion D0 x_k = e_k − Σ_{j ≥ 1} D_j x_{k−j}.
fn jet_solve(jac: &[Jet<3>], e: &[Jet<3>]) -> Option<Vec<Jet<3>>> {
    let d = e.len();
    if d == 1 {
        let den = jac[0];
        if den.c[0].is_nan() || den.c[0].abs() < 1e-12 {
            return None;
        }
        return Some(vec![e[0] / den]);
    }
    let dk = |k: usize| DMatrix::from_fn(d, d, |i, j| jac[j * d + i].c[k]);
    let regularity = regularity_of(jac, d);
    if !regularity.is_finite() || regularity < 1e-12 {
        return None;
    }
    let lu = dk(0).lu();
    let mut x: Vec<nalgebra::DVector<f64>> = Vec::with_capacity(3);
    for k in 0..3 {
        let mut rhs = nalgebra::DVector::from_fn(d, |i, _| e[i].c[k]);
        for j in 1..=k {
            rhs -= dk(j) * &x[k - j];
        }
        x.push(lu.solve(&rhs)?);
    }
    Some((0..d).map(|i| Jet::new([x[0][i], x[1][i], x[2][i]])).collect())
}

/// The smallest singular value of D(0) (|∂e/∂s| for d = 1; for d = 2 in closed form, |det| / σ_max
/// with σ_max² = (|D|²_F + √(|D|⁴_F − 4 det²)) / 2).
fn regularity_of(jac: &[Jet<3>], d: usize) -> f64 {
    if d == 1 {
        return jac[0].c[0].abs();
    }
    if d == 2 {
        let [a, c, b, e] = [jac[0].c[0], jac[1].c[0], jac[2].c[0], jac[3].c[0]];
        let frob2 = a * a + b * b + c * c + e * e;
        let det = a * e - b * c;
        let max2 = 0.5 * (frob2 + (frob2 * frob2 - 4.0 * det * det).max(0.0).sqrt());
        return if max2.is_nan() {
            f64::NAN
        } else if max2 > 0.0 {
            det.abs() / max2.sqrt()
        } else {
            0.0
        };
    }
    let m = DMatrix::from_fn(d, d, |i, j| jac[j * d + i].c[0]);
    m.singular_values().iter().fold(f64::INFINITY, |a, b| a.min(*b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::ukernel_columns;

    /// D(t)⁻¹ e(t) by the block Toeplitz recursion inverts the jet product e = D x, for d = 1 and 2.
    #[test]
    fn jet_solve_inverts_the_jet_product() {
        for d in [1usize, 2] {
            let mut k = 0.0;
            let mut next = || {
                k += 1.0;
                (k * 0.618f64).fract() - 0.5
            };
            let jac: Vec<Jet<3>> = (0..d * d)
                .map(|i| {
                    let diag = if i % (d + 1) == 0 { 2.0 } else { 0.0 };
                    Jet::new([diag + next(), next(), next()])
                })
                .collect();
            let x: Vec<Jet<3>> = (0..d).map(|_| Jet::new([next(), next(), next()])).collect();
            let e: Vec<Jet<3>> = (0..d).map(|i| (0..d).fold(Jet::constant(0.0), |acc, j| acc + jac[j * d + i] * x[j])).collect();
            let got = jet_solve(&jac, &e).unwrap();
            for (g, x) in got.iter().zip(&x) {
                for c in 0..3 {
                    assert!((g.c[c] - x.c[c]).abs() < 1e-13, "d = {d}: {:?} vs {:?}", g.c, x.c);
                }
            }
        }
    }

    /// The closed-form smallest singular value of a 2 × 2 D(0) equals the SVD's, also nearly
    /// singular and for a zero or non-finite matrix.
    #[test]
    fn regularity_of_two_by_two_is_the_smallest_singular_value() {
        let mut k = 0.0;
        let mut next = || {
            k += 1.0;
            (k * 0.618f64).fract() - 0.5
        };
        let mut cases: Vec<[f64; 4]> = (0..200).map(|_| [next(), next(), next(), next()]).collect();
        cases.push([1.0, 2.0, 2.0, 4.0 + 1e-9]);
        cases.push([3.0, 0.0, 0.0, 3.0]);
        for m in &cases {
            let jac: Vec<Jet<3>> = m.iter().map(|x| Jet::new([*x, 0.0, 0.0])).collect();
            let want = DMatrix::from_fn(2, 2, |i, j| m[j * 2 + i]).singular_values().min();
            let got = regularity_of(&jac, 2);
            assert!((got - want).abs() <= 1e-14 * (1.0 + want), "{m:?}: {got} vs {want}");
        }
        assert_eq!(regularity_of(&[Jet::constant(0.0); 4], 2), 0.0);
        assert!(regularity_of(&[Jet::constant(f64::NAN), Jet::constant(1.0), Jet::constant(0.0), Jet::constant(1.0)], 2).is_nan());
    }

    /// The inputs solve F u = τ: by the normal equations for independent inputs (the SVD's answer),
    /// and for a duplicated input the least-norm split (Cholesky of a singular FᵀF refused).
    #[test]
    fn inputs_solve_f_u_equals_tau_also_for_redundant_inputs() {
        let f = DMatrix::from_row_slice(4, 3, &[1.0, 0.2, 0.0, 0.3, 1.0, 0.1, 0.0, 0.4, 1.0, 0.5, 0.0, 0.2]);
        let u0 = nalgebra::DVector::from_vec(vec![0.7, -1.1, 2.0]);
        let tau = &f * &u0;
        let u = solve_inputs(&f, &tau).unwrap();
        assert!((&u - &u0).amax() < 1e-12, "{u}");
        // The first input twice: any split of 0.7 solves it; the least-norm one halves it.
        let f2 = DMatrix::from_fn(4, 4, |i, j| f[(i, j.saturating_sub(1))]);
        let u2 = solve_inputs(&f2, &tau).unwrap();
        assert!((&f2 * &u2 - &tau).amax() < 1e-12, "{u2}");
        assert!((u2[0] - 0.35).abs() < 1e-9 && (u2[1] - 0.35).abs() < 1e-9 && (u2[2] + 1.1).abs() < 1e-9, "{u2}");
    }

    /// The kernel columns and their norms are those of the projector formed explicitly
    /// (`ukernel_columns`, |P e_c|), for well-conditioned, nearly dependent and rank-deficient F.
    #[test]
    fn kernel_columns_are_the_projectors_spanning_columns() {
        // xorshift64: entries uniform in [−0.5, 0.5).
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for case in 0..60 {
            let (n, inputs, d) = [(8, 6, 2), (5, 3, 2), (4, 3, 1), (6, 3, 3)][case % 4];
            let mut f = DMatrix::from_fn(n, inputs, |_, _| next());
            if case % 5 == 4 {
                // Two nearly parallel inputs (κ(F) ~ 1e3: P to ~κ² ε ~ 1e-10 by either route).
                let c0 = f.column(0).into_owned();
                f.set_column(1, &(c0 + DMatrix::from_fn(n, 1, |_, _| 1e-3 * next())));
            }
            let (cols, norms) = kernel_columns(&f, d);
            assert_eq!(cols, ukernel_columns(&f, d), "case {case}");
            // |P e_c| from the SVD's left singular vectors: P = I − U Uᵀ.
            let u = f.clone().svd(true, false).u.unwrap();
            let p = DMatrix::identity(n, n) - &u * u.transpose();
            for (c, nc) in cols.iter().zip(&norms) {
                assert!((p.column(*c).norm() - nc).abs() < 1e-8, "case {case}: {} vs {nc}", p.column(*c).norm());
            }
        }
        // FᵀF singular: P = I, the first columns, unit norms.
        let f = DMatrix::from_fn(5, 2, |i, _| i as f64);
        assert_eq!(kernel_columns(&f, 2), (vec![0, 1], vec![1.0, 1.0]));
    }

    /// The d kernel vectors span ker Fᵀ (Fᵀ N = 0, N of rank d).
    #[test]
    fn kernel_basis_spans_the_kernel() {
        let f = DMatrix::from_row_slice(5, 3, &[1.0, 0.2, 0.0, 0.3, 1.0, 0.1, 0.0, 0.4, 1.0, 0.5, 0.0, 0.2, 0.1, 0.3, 0.7]);
        let n = kernel_basis(&f, 2);
        let nm = DMatrix::from_fn(5, 2, |i, j| n[j][i]);
        assert!((f.transpose() * &nm).amax() < 1e-14);
        assert_eq!(nm.rank(1e-9), 2);
        // N_iᵀ τ = (P τ)_{c_i}: the same residuals as from the basis.
        let tau = [0.3, -1.2, 0.7, 2.0, -0.4];
        let cols = ukernel_columns(&f, 2);
        let got = projected_components(&f, &tau, &cols).unwrap();
        for (g, n) in got.iter().zip(&n) {
            let want: f64 = n.iter().zip(&tau).map(|(a, b)| a * b).sum();
            assert!((g - want).abs() < 1e-14, "{g} vs {want}");
        }
    }
}
