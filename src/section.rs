//! The search for an orthogonal section: transcription over the mesh, iterative re-linearization of
//! the exponential map (Gauss–Newton on the spline coefficients), candidates (reference links and,
//! for rotation groups on S^1, initial maps winding 0, +1, -1 times), the gauge, and the verdict.
//!
//! Parametrization: φ(s) = φ0(s) · exp(ζ(s)) in the reference trivialization, φ0(s) = exp(k s e_ω)
//! (winding k), ζ a C² Lie-algebra spline. The flat output is y = g · φ(s)⁻¹ · h (pitfall 1), with
//! h the gauge (a constant group element applied on the right).

use crate::bundle::{Bundle, ShapeDomain, planar_pose};
use crate::error::{Error, Result};
use crate::fem::Mesh;
use crate::geometry::{ShapeGeometry, kernel_projector, ukernel_column};
use crate::lie::{Group, Planar};
use crate::problem::{Cost, Gauge, SolverOptions};
use crate::qp::solve_step;
use crate::real::Real;
use nalgebra::{DMatrix, DVector};
use num_dual::Dual64;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// The verdict word.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VerdictKind {
    Flat,
    Approximate,
    None,
}

/// Threshold on C/∫√G below which a section counts as orthogonal.
pub const FLAT_C: f64 = 1e-6;
/// Threshold on C/∫√G below which a regular section is an approximate flat output.
pub const APPROX_C: f64 = 1e-2;
/// Minimum regularity for a valid lift.
pub const MIN_REGULARITY: f64 = 1e-3;

/// What the solve found, for one candidate or the chosen one.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Verdict {
    pub verdict: VerdictKind,
    pub reason: String,
    /// True C of the group-valued section divided by ∫√G ds (0 = orthogonal, 1 = Δ = TQ).
    pub constraint_residual: f64,
    pub constraint: f64,
    pub shape_length: f64,
    pub cost: f64,
    /// Rank of Δ at the quadrature points (min, max).
    pub rank_delta: usize,
    pub rank_delta_max: usize,
    /// Shapes where rank Δ differs from its typical value (sampled).
    pub rank_changes: Vec<f64>,
    /// Minimum over S of the lift's regularity (see `regularity`).
    pub min_regularity: f64,
    pub min_regularity_at: f64,
    pub iterations: usize,
    pub converged: bool,
}

/// Solver result: the section and how it was found.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Section {
    pub reference_link: String,
    pub winding: i32,
    pub mesh: Mesh,
    pub quadrature: usize,
    /// Lie-algebra spline coefficients, index dof * dim G + k.
    pub coefficients: Vec<f64>,
    /// Gauge h: y = g φ⁻¹ h.
    pub gauge: Planar<f64>,
    pub verdict: Verdict,
    pub candidates: Vec<CandidateSummary>,
    pub timings_ms: Timings,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Timings {
    pub geometry: f64,
    pub assembly: f64,
    pub qp: f64,
    pub verification: f64,
    pub total: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CandidateSummary {
    pub reference_link: String,
    pub winding: i32,
    pub constraint_residual: f64,
    pub cost: f64,
    pub min_regularity: f64,
    pub verdict: VerdictKind,
}

/// Progress events for long solves.
#[derive(Clone, Debug)]
pub enum Progress {
    Geometry { reference: String, points: usize },
    Iteration { reference: String, winding: i32, iteration: usize, step: f64, constraint_residual: f64 },
    Candidate { reference: String, winding: i32, verdict: VerdictKind, constraint_residual: f64, cost: f64 },
}

/// Quadrature point data for one reference trivialization.
struct QuadPoint {
    s: f64,
    /// c_q / sqrt(G(s_q))
    weight: f64,
    sqrt_g_weight: f64,
    geo: ShapeGeometry,
    /// Connection in the cost (mechanical, or the chosen frame's flat connection).
    cost_connection: Vec<f64>,
}

/// Transition map φ(s) = φ0(s) exp(ζ(s)) and its body velocity.
pub fn transition<T: Real>(group: &Group, mesh: &Mesh, w: &[f64], winding: i32, s: T) -> Planar<T> {
    let (z, _) = mesh.eval(w, group.dim(), s);
    let e = group.exp(&z);
    if winding != 0 {
        let phi0 = Planar { angle: s * T::c(winding as f64), t: [T::zero(), T::zero()] };
        phi0.compose(&e)
    } else {
        e
    }
}

fn omega0(group: &Group, winding: i32) -> Vec<f64> {
    let mut o = vec![0.0; group.dim()];
    if winding != 0 && group.has_rotation() {
        o[2] = winding as f64;
    }
    o
}

/// Exact Ω at a point and its Jacobian with respect to (ζ, ζ').
fn omega_jacobian(group: &Group, z: &[f64], dz: &[f64], o0: &[f64]) -> (Vec<f64>, DMatrix<f64>, DMatrix<f64>) {
    let d = group.dim();
    let om = group.omega(z, dz, o0);
    let mut jz = DMatrix::zeros(d, d);
    let mut jdz = DMatrix::zeros(d, d);
    for k in 0..2 * d {
        let zd: Vec<Dual64> = (0..d).map(|i| Dual64::new(z[i], if k == i { 1.0 } else { 0.0 })).collect();
        let dzd: Vec<Dual64> = (0..d).map(|i| Dual64::new(dz[i], if k == d + i { 1.0 } else { 0.0 })).collect();
        let od = group.omega(&zd, &dzd, o0);
        for r in 0..d {
            if k < d {
                jz[(r, k)] = od[r].eps;
            } else {
                jdz[(r, k - d)] = od[r].eps;
            }
        }
    }
    (om, jz, jdz)
}

fn quad_c(q: &QuadPoint, om: &[f64]) -> f64 {
    let d = om.len();
    let mut v = DVector::zeros(d + 1);
    v[0] = 1.0;
    for k in 0..d {
        v[k + 1] = om[k];
    }
    v.dot(&(&q.geo.k * &v))
}

fn quad_j(q: &QuadPoint, om: &[f64]) -> f64 {
    let v = DVector::from_iterator(om.len(), om.iter().zip(&q.cost_connection).map(|(a, b)| a + b));
    v.dot(&(&q.geo.locked_inertia * &v))
}

struct CandidateResult {
    reference: usize,
    winding: i32,
    w: Vec<f64>,
    verdict: Verdict,
}

/// The solver: a bundle and options.
pub struct Solver<'a> {
    pub bundle: &'a Bundle,
    pub options: SolverOptions,
    pub cost: Cost,
}

impl<'a> Solver<'a> {
    pub fn new(bundle: &'a Bundle, options: &SolverOptions) -> Result<Solver<'a>> {
        if let Cost::Frame { frame } = &options.cost {
            bundle.model.link_index(frame).ok_or_else(|| Error::UnknownName {
                kind: "link",
                name: frame.clone(),
                hint: format!(" in solver.cost.frame{}", crate::error::known_names(bundle.model.links.iter().map(|l| l.name.as_str()))),
            })?;
        }
        if options.reference_link != "auto" && bundle.model.link_index(&options.reference_link).is_none() {
            return Err(Error::UnknownName {
                kind: "link",
                name: options.reference_link.clone(),
                hint: format!(" in solver.reference_link (or auto){}", crate::error::known_names(bundle.model.links.iter().map(|l| l.name.as_str()))),
            });
        }
        if let Some(l) = bundle.model.link_index(&options.reference_link)
            && !bundle.is_rigidly_moved(l)
        {
            return Err(Error::Problem(format!(
                "solver.reference_link '{}' is not carried rigidly by the symmetry (it is not below the last symmetry joint), so it induces no trivialization",
                options.reference_link
            )));
        }
        if let (Gauge::Pinned { shape, .. }, ShapeDomain::Interval { lower, upper }) = (&options.gauge, bundle.domain)
            && (*shape < lower || *shape > upper)
        {
            return Err(Error::Problem(format!("solver.gauge.shape = {shape} is outside the shape space [{lower}, {upper}]")));
        }
        Ok(Solver { bundle, options: options.clone(), cost: options.cost.clone() })
    }

    /// `auto`: one link per rigid body carried by G (links welded by fixed joints induce the same
    /// section up to the gauge, so only the body's first link is tried).
    fn reference_candidates(&self) -> Vec<usize> {
        if self.options.reference_link == "auto" {
            let m = &self.bundle.model;
            let welded = |l: usize| {
                m.links[l].parent_joint.is_some_and(|j| m.joints[j].kind == crate::model::JointKind::Fixed && self.bundle.is_rigidly_moved(m.joints[j].parent))
            };
            (0..m.links.len()).filter(|&l| self.bundle.is_rigidly_moved(l) && !welded(l)).collect()
        } else {
            self.bundle.model.link_index(&self.options.reference_link).into_iter().collect()
        }
    }

    fn windings(&self) -> Vec<i32> {
        if self.bundle.group.has_rotation() && self.bundle.domain == ShapeDomain::Circle { vec![0, 1, -1] } else { vec![0] }
    }

    fn quad_points(&self, mesh: &Mesh, reference: usize) -> Vec<QuadPoint> {
        let frame = match &self.cost {
            Cost::Frame { frame } => self.bundle.model.link_index(frame),
            Cost::Momentum => None,
        };
        mesh.quadrature(self.options.quadrature)
            .into_iter()
            .map(|(s, c)| {
                let geo = self.bundle.geometry(s, reference);
                let sg = geo.shape_metric.max(1e-300).sqrt();
                let cost_connection = match frame {
                    Some(l) => self.bundle.frame_connection(s, reference, l).1,
                    None => geo.connection.iter().cloned().collect(),
                };
                QuadPoint { s, weight: c / sg, sqrt_g_weight: c * sg, geo, cost_connection }
            })
            .collect()
    }

    /// Solve: try the candidates, keep the best.
    pub fn solve(&self, progress: &mut dyn FnMut(Progress)) -> Result<Section> {
        let t0 = Instant::now();
        let mesh = Mesh::new(self.bundle.domain, self.options.elements);
        let mut timings = Timings::default();
        let mut results = Vec::new();
        for reference in self.reference_candidates() {
            let rname = self.bundle.model.links[reference].name.clone();
            progress(Progress::Geometry { reference: rname.clone(), points: mesh.elements * self.options.quadrature });
            let tg = Instant::now();
            let quads = self.quad_points(&mesh, reference);
            timings.geometry += tg.elapsed().as_secs_f64() * 1e3;
            if quads.iter().any(|q| !(q.geo.shape_metric > 0.0) || q.geo.k.iter().any(|x| !x.is_finite())) {
                return Err(Error::Numerical(format!("degenerate geometry in the trivialization of '{rname}' (horizontal shape metric not positive)")));
            }
            for winding in self.windings() {
                let r = self.solve_candidate(&mesh, &quads, reference, winding, &mut timings, progress)?;
                progress(Progress::Candidate {
                    reference: rname.clone(),
                    winding,
                    verdict: r.verdict.verdict,
                    constraint_residual: r.verdict.constraint_residual,
                    cost: r.verdict.cost,
                });
                results.push(r);
            }
        }
        if results.is_empty() {
            return Err(Error::Model("no reference link to try".into()));
        }
        let rank = |v: &Verdict| match v.verdict {
            VerdictKind::Flat => 0,
            VerdictKind::Approximate => 1,
            VerdictKind::None => 2,
        };
        let best = (0..results.len())
            .min_by(|&a, &b| {
                let (va, vb) = (&results[a].verdict, &results[b].verdict);
                rank(va).cmp(&rank(vb)).then_with(|| {
                    if va.verdict == VerdictKind::Flat { va.cost.total_cmp(&vb.cost) } else { va.constraint_residual.total_cmp(&vb.constraint_residual) }
                })
            })
            .unwrap_or(0);
        let candidates = results
            .iter()
            .map(|r| CandidateSummary {
                reference_link: self.bundle.model.links[r.reference].name.clone(),
                winding: r.winding,
                constraint_residual: r.verdict.constraint_residual,
                cost: r.verdict.cost,
                min_regularity: r.verdict.min_regularity,
                verdict: r.verdict.verdict,
            })
            .collect();
        let chosen = results.swap_remove(best);
        let gauge = self.gauge(&mesh, chosen.reference, chosen.winding, &chosen.w)?;
        timings.total = t0.elapsed().as_secs_f64() * 1e3;
        Ok(Section {
            reference_link: self.bundle.model.links[chosen.reference].name.clone(),
            winding: chosen.winding,
            mesh,
            quadrature: self.options.quadrature,
            coefficients: chosen.w,
            gauge,
            verdict: chosen.verdict,
            candidates,
            timings_ms: timings,
        })
    }

    fn solve_candidate(
        &self,
        mesh: &Mesh,
        quads: &[QuadPoint],
        reference: usize,
        winding: i32,
        timings: &mut Timings,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<CandidateResult> {
        let group = self.bundle.group;
        let d = group.dim();
        let nw = mesh.scalar_dofs() * d;
        let o0 = omega0(&group, winding);
        let shape_length: f64 = quads.iter().map(|q| q.sqrt_g_weight).sum();
        let mut w = vec![0.0; nw];
        let mut iterations = 0;
        let mut converged = false;
        let rname = self.bundle.model.links[reference].name.clone();
        let max_it = if group.is_abelian() { 2 } else { self.options.max_iterations.max(1) };
        for it in 0..max_it {
            let ta = Instant::now();
            let mut dm = DMatrix::zeros(nw, nw);
            let mut ev = DVector::zeros(nw);
            let mut am = DMatrix::zeros(nw, nw);
            let mut bv = DVector::zeros(nw);
            for q in quads {
                let basis = mesh.basis(q.s);
                let (z, dz) = mesh.eval(&w, d, q.s);
                let (om, jz, jdz) = omega_jacobian(&group, &z, &dz, &o0);
                // Local Jacobian of Ω w.r.t. the 6 d local coefficients.
                let mut bl = DMatrix::zeros(d, 6 * d);
                let mut idx = Vec::with_capacity(6 * d);
                for i in 0..6 {
                    for k in 0..d {
                        let col = i * d + k;
                        for r in 0..d {
                            bl[(r, col)] = jz[(r, k)] * basis.value[i] + jdz[(r, k)] * basis.deriv[i];
                        }
                        idx.push(basis.dofs[i] * d + k);
                    }
                }
                let omv = DVector::from_column_slice(&om);
                let kgg = q.geo.k.view((1, 1), (d, d));
                let ksg = q.geo.k.view((1, 0), (d, 1));
                let grad_c = bl.transpose() * (ksg.column(0) + kgg * &omv) * (2.0 * q.weight);
                let hess_c = bl.transpose() * kgg * &bl * (2.0 * q.weight);
                let a = DVector::from_column_slice(&q.cost_connection);
                let grad_j = bl.transpose() * (&q.geo.locked_inertia * (&omv + a)) * (2.0 * q.weight);
                let hess_j = bl.transpose() * &q.geo.locked_inertia * &bl * (2.0 * q.weight);
                for (li, &gi) in idx.iter().enumerate() {
                    ev[gi] += grad_c[li];
                    bv[gi] += grad_j[li];
                    for (lj, &gj) in idx.iter().enumerate() {
                        dm[(gi, gj)] += hess_c[(li, lj)];
                        am[(gi, gj)] += hess_j[(li, lj)];
                    }
                }
            }
            // Gauge of the step: keep φ(s0) (node 0 values) fixed.
            let free: Vec<usize> = (d..nw).collect();
            let sub = |m: &DMatrix<f64>| DMatrix::from_fn(free.len(), free.len(), |i, j| m[(free[i], free[j])]);
            let subv = |v: &DVector<f64>| DVector::from_fn(free.len(), |i, _| v[free[i]]);
            let (dr, er, ar, br) = (sub(&dm), subv(&ev), sub(&am), subv(&bv));
            timings.assembly += ta.elapsed().as_secs_f64() * 1e3;
            let tq = Instant::now();
            let step = solve_step(&dr, &er, &ar, &br, self.options.null_tolerance)?;
            timings.qp += tq.elapsed().as_secs_f64() * 1e3;
            let mut smax: f64 = 0.0;
            for (i, &gi) in free.iter().enumerate() {
                w[gi] += step.delta[i];
                smax = smax.max(step.delta[i].abs());
            }
            iterations = it + 1;
            let (c, _) = self.true_functionals(mesh, quads, &w, &o0);
            progress(Progress::Iteration { reference: rname.clone(), winding, iteration: iterations, step: smax, constraint_residual: c / shape_length });
            let wmax = w.iter().fold(0.0f64, |a, b| a.max(b.abs())).max(1.0);
            if smax <= 1e-8 * wmax {
                converged = true;
                break;
            }
            if !w.iter().all(|x| x.is_finite()) {
                return Err(Error::Numerical("re-linearization diverged".into()));
            }
        }
        let tv = Instant::now();
        let (c, j) = self.true_functionals(mesh, quads, &w, &o0);
        let ranks: Vec<usize> = quads.iter().map(|q| q.geo.rank_delta).collect();
        let rank_min = *ranks.iter().min().unwrap_or(&0);
        let rank_max = *ranks.iter().max().unwrap_or(&0);
        let rank_changes = self.rank_changes(reference);
        let (reg, reg_at) = self.regularity(mesh, reference, winding, &w);
        let cr = c / shape_length;
        let n = self.bundle.nq();
        let (kind, reason) = if cr <= FLAT_C && reg >= MIN_REGULARITY {
            (VerdictKind::Flat, format!("orthogonal section (C/∫√G = {cr:.2e}) with a regular lift (min regularity {reg:.3})"))
        } else if cr <= FLAT_C {
            (VerdictKind::None, format!("the section is orthogonal (C/∫√G = {cr:.2e}) but its lift is singular at s = {reg_at:.4} (regularity {reg:.2e})"))
        } else if cr <= APPROX_C && reg >= MIN_REGULARITY {
            (VerdictKind::Approximate, format!("no exactly orthogonal section on this mesh: C/∫√G = {cr:.2e} (small but not zero)"))
        } else if rank_max == n {
            (VerdictKind::None, format!("Δ has full rank {n} = dim Q (almost everywhere): no section can be orthogonal to it, C/∫√G = {cr:.3}"))
        } else {
            (VerdictKind::None, format!("the best section found is not orthogonal: C/∫√G = {cr:.3e}"))
        };
        timings.verification += tv.elapsed().as_secs_f64() * 1e3;
        Ok(CandidateResult {
            reference,
            winding,
            w,
            verdict: Verdict {
                verdict: kind,
                reason,
                constraint_residual: cr,
                constraint: c,
                shape_length,
                cost: j,
                rank_delta: rank_min,
                rank_delta_max: rank_max,
                rank_changes,
                min_regularity: reg,
                min_regularity_at: reg_at,
                iterations,
                converged,
            },
        })
    }

    /// True (nonlinear) C and J of the group-valued section.
    fn true_functionals(&self, mesh: &Mesh, quads: &[QuadPoint], w: &[f64], o0: &[f64]) -> (f64, f64) {
        let d = self.bundle.group.dim();
        let mut c = 0.0;
        let mut j = 0.0;
        for q in quads {
            let (z, dz) = mesh.eval(w, d, q.s);
            let om = self.bundle.group.omega(&z, &dz, o0);
            c += q.weight * quad_c(q, &om);
            j += q.weight * quad_j(q, &om);
        }
        (c, j)
    }

    /// Shapes (on a dense grid) where rank Δ differs from its most common value.
    fn rank_changes(&self, reference: usize) -> Vec<f64> {
        let mesh = Mesh::new(self.bundle.domain, 1);
        let n = 64;
        let samples: Vec<(f64, usize)> = (0..n)
            .map(|i| {
                let s = mesh.lower() + mesh.length() * i as f64 / n as f64;
                (s, self.bundle.geometry(s, reference).rank_delta)
            })
            .collect();
        let mut counts = std::collections::HashMap::new();
        for (_, r) in &samples {
            *counts.entry(*r).or_insert(0) += 1;
        }
        let typical = counts.into_iter().max_by_key(|(_, c)| *c).map(|(r, _)| r).unwrap_or(0);
        samples.into_iter().filter(|(_, r)| *r != typical).map(|(s, _)| s).collect()
    }

    /// Regularity of the lift over S (minimum, and where). At rest, the unactuated equations at shape
    /// s read b(s) · f = 0, with b = (momentum Jacobian · X) the balance direction and f the
    /// specific force of the flat output (|f| = |g| in the plane for two translations; f = a u - g
    /// for one). Regularity(s) = |b'(s) · f*| / (|b| |f*|) at the solution f*: for two translations
    /// the rate at which the balance direction turns with the shape (rad/rad), which for the aerial
    /// manipulator is d(output angle)/dψ. A sign change over S means a singular lift (0).
    pub fn regularity(&self, mesh: &Mesh, reference: usize, winding: i32, w: &[f64]) -> (f64, f64) {
        let b = self.bundle;
        let n = 256;
        let mut min = (f64::INFINITY, 0.0);
        let mut prev: Option<(f64, f64)> = None;
        let mut first: Option<(f64, f64)> = None;
        for i in 0..n {
            let s = mesh.lower() + mesh.length() * (i as f64 + 0.5) / n as f64;
            let Some(rate) = self.balance_rate(mesh, reference, winding, w, s) else { continue };
            if rate.abs() < min.0 {
                min = (rate.abs(), s);
            }
            if let Some((ps, pr)) = prev
                && pr * rate < 0.0
            {
                let z = ps + (s - ps) * pr / (pr - rate);
                return (0.0, z);
            }
            if first.is_none() {
                first = Some((s, rate));
            }
            prev = Some((s, rate));
        }
        if let (Some((_, fr)), Some((_, lr)), ShapeDomain::Circle) = (first, prev, b.domain)
            && fr * lr < 0.0
        {
            return (0.0, 0.0);
        }
        if min.0.is_finite() { min } else { (0.0, 0.0) }
    }

    fn balance_rate(&self, mesh: &Mesh, reference: usize, winding: i32, w: &[f64], s: f64) -> Option<f64> {
        let b = self.bundle;
        let sd = crate::real::variable(s);
        let phi = transition(&b.group, mesh, w, winding, sd);
        let q1 = b.configuration_at(sd, &phi, reference);
        let q1r: Vec<f64> = q1.iter().map(|x| x.re).collect();
        let col = ukernel_column(&b.input_matrix(&q1r));
        let f = b.input_matrix(&q1);
        let x = kernel_projector(&f).column(col).into_owned();
        let kin = b.model.kinematics(&q1);
        let bm = b.model.momentum_jacobian(&kin) * x;
        let bv = [bm[0].re, bm[2].re];
        let bd = [bm[0].eps, bm[2].eps];
        let nb = (bv[0] * bv[0] + bv[1] * bv[1]).sqrt();
        if nb < 1e-12 {
            return None;
        }
        let g = [b.gravity.x, b.gravity.z];
        let fstar = match b.group {
            Group::Translation1 { axis } => {
                let den = bv[0] * axis[0] + bv[1] * axis[1];
                if den.abs() < 1e-12 * nb {
                    return None;
                }
                let a = (bv[0] * g[0] + bv[1] * g[1]) / den;
                [a * axis[0] - g[0], a * axis[1] - g[1]]
            }
            _ => {
                let gn = (g[0] * g[0] + g[1] * g[1]).sqrt().max(1.0);
                [-bv[1] / nb * gn, bv[0] / nb * gn]
            }
        };
        let nf = (fstar[0] * fstar[0] + fstar[1] * fstar[1]).sqrt();
        if nf < 1e-12 {
            return None;
        }
        Some((bd[0] * fstar[0] + bd[1] * fstar[1]) / (nb * nf))
    }

    /// The gauge h (y = g φ⁻¹ h): pinned by the user, or the default of pitfall 9 made intrinsic:
    /// flat-output origin at the √G-weighted mean of the COM over S, and zero mean rotation relative
    /// to the link whose orientation varies least (without winding) relative to the flat output.
    fn gauge(&self, mesh: &Mesh, reference: usize, winding: i32, w: &[f64]) -> Result<Planar<f64>> {
        let b = self.bundle;
        let group = b.group;
        if let Gauge::Pinned { shape, position, angle } = &self.options.gauge {
            let phi = transition(&group, mesh, w, winding, *shape);
            let p = group.project(&Planar { angle: *angle, t: [position[0], position[2]] });
            return Ok(phi.compose(&p));
        }
        let quads = mesh.quadrature(self.options.quadrature);
        let mut wsum = 0.0;
        let mut com = [0.0, 0.0];
        let nl = b.model.links.len();
        let mut angles: Vec<Vec<f64>> = vec![Vec::new(); nl];
        let mut weights = Vec::new();
        for (s, c) in &quads {
            let geo_g = b.geometry(*s, reference).shape_metric.max(0.0).sqrt();
            let wt = c * geo_g;
            let phi = transition(&group, mesh, w, winding, *s);
            let q1 = b.configuration_at(*s, &phi, reference);
            let kin = b.model.kinematics(&q1);
            let cm = b.model.com(&kin);
            com[0] += wt * cm.x;
            com[1] += wt * cm.z;
            wsum += wt;
            for (l, a) in angles.iter_mut().enumerate() {
                a.push(planar_pose(&kin.rot[l], &kin.pos[l]).angle);
            }
            weights.push(wt);
        }
        if !(wsum > 0.0) {
            return Err(Error::Numerical("zero shape length".into()));
        }
        let t = [com[0] / wsum, com[1] / wsum];
        let mut angle = 0.0;
        if group.has_rotation() {
            let mut best = (f64::INFINITY, 0.0);
            for l in 0..nl {
                if b.model.links[l].mass <= 0.0 {
                    continue;
                }
                // unwrap and reject winding
                let mut un = Vec::with_capacity(angles[l].len());
                let mut prev = angles[l][0];
                let mut acc = prev;
                for &a in &angles[l] {
                    acc += crate::real::wrap_angle(a - prev);
                    prev = a;
                    un.push(acc);
                }
                let closing = crate::real::wrap_angle(angles[l][0] - prev);
                let total = acc + closing - un[0];
                if b.domain == ShapeDomain::Circle && total.abs() > 1.0 {
                    continue;
                }
                let mean = un.iter().zip(&weights).map(|(a, w)| a * w).sum::<f64>() / wsum;
                let var = un.iter().zip(&weights).map(|(a, w)| (a - mean).powi(2) * w).sum::<f64>() / wsum;
                if var < best.0 {
                    best = (var, mean);
                }
            }
            angle = best.1;
        }
        Ok(group.project(&Planar { angle, t }))
    }
}
