//! Simulation of the full equations of motion M(q) q̈ + c(q, q̇) + ∂P/∂q = F(q) u under given
//! inputs: a fixed-step classical Runge–Kutta (RK4) integrator, and the Taylor expansion of the
//! motion at a state (for exact derivatives of a simulated trajectory).
//!
//! Conventions: q, q̇ in the model's coordinate order (free-flyer virtual joints first); `u` in the
//! order of [`Bundle::input_layout`] (actuators in problem order, each with its inputs); time in s.

use crate::bundle::Bundle;
use crate::error::{Error, Result};
use crate::jet::Jet;
use crate::real::Real;
use nalgebra::DVector;

/// A state of the robot at time `t`.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    /// Time (s).
    pub t: f64,
    /// Configuration (the model's coordinates).
    pub q: Vec<f64>,
    /// Velocity (the model's velocity coordinates).
    pub qd: Vec<f64>,
}

/// Integrates the equations of motion of one robot (immutable; cheap to create).
#[derive(Clone, Copy, Debug)]
pub struct Simulator<'a> {
    /// The robot and its actuation.
    pub bundle: &'a Bundle,
}

impl<'a> Simulator<'a> {
    /// A simulator of `bundle`'s robot.
    pub fn new(bundle: &'a Bundle) -> Simulator<'a> {
        Simulator { bundle }
    }

    /// q̈ at (q, q̇) under inputs `u`; an error if M(q) is not positive definite or `u` has the
    /// wrong length.
    pub fn acceleration<T: Real>(&self, q: &[T], qd: &[T], u: &[T]) -> Result<Vec<T>> {
        let b = self.bundle;
        if u.len() != b.n_inputs() || q.len() != b.nq() || qd.len() != b.nq() {
            return Err(Error::Input(format!(
                "state has {} / {} entries and {} inputs; the robot has {} coordinates and {} inputs",
                q.len(),
                qd.len(),
                u.len(),
                b.nq(),
                b.n_inputs()
            )));
        }
        let mut kin = b.model.kinematics(q);
        let tau = b.input_matrix(q) * DVector::from_column_slice(u);
        let qdd = b
            .model
            .forward_dynamics(&mut kin, qd, &tau, &b.gravity)
            .ok_or_else(|| Error::Numerical("the mass matrix is not positive definite at this configuration".into()))?;
        Ok(qdd.as_slice().to_vec())
    }

    /// One RK4 step of length `dt` from `x` with inputs `u(t)`.
    pub fn step(&self, x: &State, dt: f64, u: &dyn Fn(f64) -> Vec<f64>) -> Result<State> {
        let n = x.q.len();
        let axpy = |a: &[f64], k: &[f64], h: f64| -> Vec<f64> { (0..n).map(|i| a[i] + h * k[i]).collect() };
        let k1v = self.acceleration(&x.q, &x.qd, &u(x.t))?;
        let k1q = x.qd.clone();
        let (q2, v2) = (axpy(&x.q, &k1q, 0.5 * dt), axpy(&x.qd, &k1v, 0.5 * dt));
        let k2v = self.acceleration(&q2, &v2, &u(x.t + 0.5 * dt))?;
        let (q3, v3) = (axpy(&x.q, &v2, 0.5 * dt), axpy(&x.qd, &k2v, 0.5 * dt));
        let k3v = self.acceleration(&q3, &v3, &u(x.t + 0.5 * dt))?;
        let (q4, v4) = (axpy(&x.q, &v3, dt), axpy(&x.qd, &k3v, dt));
        let k4v = self.acceleration(&q4, &v4, &u(x.t + dt))?;
        let q = (0..n).map(|i| x.q[i] + dt / 6.0 * (k1q[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i])).collect();
        let qd = (0..n).map(|i| x.qd[i] + dt / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i])).collect();
        let next = State { t: x.t + dt, q, qd };
        if next.q.iter().chain(&next.qd).any(|v| !v.is_finite()) {
            return Err(Error::Numerical(format!("the state is not finite at t = {}", next.t)));
        }
        Ok(next)
    }

    /// Integrate from `x0` for `steps` steps of `dt`; returns every state, `x0` first.
    pub fn simulate(&self, x0: &State, dt: f64, steps: usize, u: &dyn Fn(f64) -> Vec<f64>) -> Result<Vec<State>> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::Input(format!("time step {dt} must be positive")));
        }
        let mut out = Vec::with_capacity(steps + 1);
        out.push(x0.clone());
        for k in 0..steps {
            let next = self.step(&out[k], dt, u)?;
            out.push(next);
        }
        Ok(out)
    }

    /// The Taylor expansion q(t₀ + τ) of the motion through (q, q̇) under inputs with Taylor
    /// expansion `u` (one jet per input), to the order of the jet: the coefficients of q̈ follow
    /// from the equations of motion evaluated on the jets, one order per pass.
    pub fn motion_jet<const N: usize>(&self, q: &[f64], qd: &[f64], u: &[Jet<N>]) -> Result<Vec<Jet<N>>> {
        let n = q.len();
        let mut qj: Vec<Jet<N>> = (0..n)
            .map(|i| {
                let mut c = [0.0; N];
                c[0] = q[i];
                if N > 1 {
                    c[1] = qd[i];
                }
                Jet::new(c)
            })
            .collect();
        for k in 0..N.saturating_sub(2) {
            let qdj: Vec<Jet<N>> = qj.iter().map(|x| x.shift()).collect();
            let qdd = self.acceleration(&qj, &qdj, u)?;
            for i in 0..n {
                // q̈ coefficient k equals (k + 1)(k + 2) times q's coefficient k + 2.
                qj[i].c[k + 2] = qdd[i].c[k] / ((k + 1) * (k + 2)) as f64;
            }
        }
        Ok(qj)
    }
}
