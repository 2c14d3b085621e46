"""Independent truth for spatial robots (issue 10), computed with Pinocchio from PyPI on geoflat's URDFs.

Usage (each subcommand reads the URDF, and the problem YAML where needed, and writes one JSON object
to stdout; deterministic; a few seconds at most):

    python spatial_truth.py com  URDF [--grid N]
    python spatial_truth.py rank URDF YAML [--grid N]
    python spatial_truth.py fly  URDF YAML [--seconds 2] [--rate R] [--seed K] [--dt 0.001]
    python spatial_truth.py replay URDF YAML < PLAN.json

Needs pin (Pinocchio) and numpy, and ruamel.yaml (installed with rosbags by .ci/setup) to read the YAML.
Cost (a loaded 2-core machine): com 0.7 s at N = 48; rank about 20 ms per grid point (5 s at N = 16);
fly about 2 s plus 10 to 20 ms per sample (4 s at 2 s and 50 Hz); replay about 1 s per 1000 steps.

Model. The URDF's root link is the body of a spatial free-flyer (Pinocchio: a JointModelFreeFlyer
root). Conventions are geoflat's (`geoflat mass-matrix --spatial-free-flyer`):
- q = (free_flyer_x, _y, _z, _qx, _qy, _qz, _qw, then one angle per joint): the world position of
  the root link's origin (m), its orientation as a unit quaternion (x, y, z, w; world from body),
  the joint coordinates (rad, m). Continuous joints are angles here ((cos, sin) inside Pinocchio);
  along a flight they are unwrapped (continuous in time, not reduced to (-π, π]).
- v = (free_flyer_vx, _vy, _vz, _wx, _wy, _wz, joint rates): the root link's linear velocity (of its
  origin) and angular velocity, both in the root link's frame, then the joint rates. a = dv/dt
  componentwise (Pinocchio's ABA output; the "spatial", not the classical, acceleration of the root).
- The joints are listed in Pinocchio's (depth-first URDF) order; every output names its coordinates
  (`coordinates`, `velocities`), so a reader maps by name.
- World frame: z up; gravity from the YAML (`gravity`, default [0, 0, -9.81]) for `rank` and `fly`.
- Shape s: the joints' coordinates in that order (for the shipped robots s = (pan, tilt), rad).
- Inputs u, in the YAML's order, each actuator expanded into its components: a force actuator
  {link, point p (link frame, m), directions d_k (link frame)} gives one input per direction (N),
  the force u_k d_k applied at p; a torque actuator {link, axes a_k (link frame)} one input per axis
  (N m); a joint actuator one effort (N m or N). The input matrix F (nv x nu) has the generalized
  forces as columns: F_k = J_p^T d_k with J_p the link-frame linear-velocity Jacobian of p (from
  Pinocchio's LOCAL frame Jacobian: J_p = J_v - [p]x J_w), J_w^T a_k for torques, the unit vector
  of the joint's velocity for efforts. The equations of motion are M(q) a + h(q, v) = F(q) u with
  h = Coriolis + gravity (Pinocchio's RNEA at a = 0), M from Pinocchio's CRBA.

Subcommands and their outputs:
- `com`: for an N x N grid of shapes (a continuous joint: 2π i/N, i = 0..N-1; a bounded one: N
  points from lower to upper inclusive) with the root at the identity, `points[i].s` (rad) and
  `points[i].com[LINK]`: the system centre of mass expressed in LINK's frame (m), for every link;
  `total_mass` (kg), `link_masses`. The issue's check: geoflat's flat-output origin equals the
  system COM (this table, in base_link's frame) within 1e-9 m.
- `rank`: at every grid point (the root at a fixed generic pose, `base_pose`, to exercise SE(3)
  equivariance), the underactuation distribution Δ = span{X, ∇_Y X : X ∈ Γ(UQ), Y ∈ Γ(TQ)} of the
  paper, with UQ = coann F = {w : F^T w = 0} (vectors that no input force does work on) and ∇ the
  Levi-Civita connection of the kinetic-energy metric M. UQ is spanned by the smooth fields
  X_a(q) = P(q) w_a, P = I - M^-1 F (F^T M^-1 F)^-1 F^T (the M-orthogonal projector onto UQ), w_a a
  basis of UQ at the point; the span is basis-independent. ∇_{E_j} X_a is computed twice,
  independently:
    chart:  in the exponential chart ε -> q ⊕ ε (pin.integrate) with metric J^T M(q ⊕ ε) J,
            J = pin.dIntegrate(q, ε, ARG1), and the fields J^-1 X_a(q ⊕ ε): coordinate Christoffel
            symbols from 4th-order central differences (step 1e-3) of the chart metric;
    frame:  in the body frame {E_i} (left-invariant fields on SE(3), coordinate fields on the joints)
            by Koszul's formula with the frame's brackets [E_a, E_b] = [ξ_a, ξ_b] of se(3)
            ((v, ω) order: [(v1, ω1), (v2, ω2)] = (ω1 x v2 - ω2 x v1, ω1 x ω2)), derivatives along
            the flows q exp(t e_j).
  Per point: `sigma` = singular values of L^T V (M = L L^T, V the vectors X_a, ∇_{E_j} X_a each
  scaled to unit M-norm; so sigma² are the eigenvalues of the span's Gram matrix V^T M V, also
  given as `gram`), `gaps` σ_k/σ_{k+1}, `rank` = #{σ_k > 1e-6 σ_1}, `basis` (an M-orthonormal basis
  of Δ, columns in v components), `translation_residual` (the largest M-norm, relative, of a world
  translation's component M-orthogonal to Δ, and of a Δ vector's component orthogonal to the
  translations: 0 when Δ = the translations), `chart_vs_frame` (the largest entry of the difference
  of the two computations' M-orthogonal projectors onto Δ), `rank_F`, `dim_UQ`. Summary: min/max of
  the rank, the smallest σ_r/σ_{r+1} over the grid (r = rank), the largest residuals.
- `fly`: a simulated flight: Pinocchio ABA, RK4 in the exponential chart (Runge-Kutta-Munthe-Kaas:
  ε' = J(ε)^-1 v, fixed step dt) from the root at (0, 0, 1). The inputs are a smooth known function
  u(t, q, v) (stated in `controller`): thrust = the weight / (the thrust axis' vertical component)
  times (1 + a small sine) with a weak PD on the COM height; body torques = the thrust's moment about
  the system COM cancelled, plus a PD of the root's attitude to a reference rotation that wobbles by
  a few degrees; joint efforts = gravity compensation (Pinocchio's generalized gravity) plus a PD to
  a reference: the first continuous joint winds (θ0 + Ω t + a sine), the others oscillate about the
  middle of their range (π/2 for a continuous joint) by 0.5 rad, so that the tilt stays away from 0
  and π. Seeded (`--seed`) phases, amplitudes and start angle. Samples at t = k/R, k = 0..R·seconds:
  `t` (s), `q`, `v`, `a`, `jerk` = da/dt, `snap` = d²a/dt² (componentwise; 4th-order central
  differences of a along the exact flow through the sample, step 5e-4 s, by local RK4 steps),
  `u` (inputs, YAML order, names in `inputs`), `tau` = F(q) u (the generalized input force, v order),
  `M` (the mass matrix at q, v order), `h` (Coriolis + gravity), `s` (shape),
  `com` (world position, velocity, acceleration, jerk, snap of the system COM: m, m/s, ...; the
  first three Pinocchio's, the last two by the same differences), `links[LINK]` (world position,
  quaternion (x, y, z, w), angular velocity and its first three time derivatives, world frame).
  `integration_check`: an estimate of the integration error of the samples' q and v (Richardson:
  the largest difference from the same flight at 2 dt, over 15); the samples' (q, v, a, u) are
  consistent exactly anyway (a = ABA(q, v, F u)).
- `replay`: open-loop simulation under given inputs (a lifted plan's feed-forward). Reads one JSON
  object from stdin: `q0` (geoflat's q), `v0`, `dt` (s), `steps`, `u` (2 steps + 1 input vectors,
  YAML order, at t = k dt/2: the RK4 stage times; step i uses u[2i], u[2i+1] for both midpoint
  stages, u[2i+2]), and optionally `check` (a list of {q, v, a, u}: states whose acceleration a is
  compared with ABA(q, v, F(q) u)). The same RKMK4 as `fly` (the chart ε -> q ⊕ ε), from t = 0.
  Output: `q` and `v` at t = i dt, i = 0..steps (continuous joints unwrapped), `integration_check`
  (Richardson: the largest difference of q (chart) and v from the run at 2 dt (inputs u[4i],
  u[4i+2], u[4i+4]) at common times, over 15; steps even), and with `check`: `aba_residual`, the
  largest |ABA(q, v, F u) − a| (v units per s), and `aba_scale`, the largest |a| there.
"""
import argparse
import json
import math
import sys

import numpy as np
import pinocchio as pin

FREE_FLYER = "free_flyer"
RAMP = 0.5  # s, the references' smooth start
GENERIC_BASE = (np.array([0.3, -0.2, 1.1]), np.array([0.1, -0.2, 0.3, 0.9]))


def skew(p):
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


def fd4(f, h):
    """d/dx f(x) at 0 by the 4th-order central difference with step h."""
    return (8.0 * (f(h) - f(-h)) - (f(2.0 * h) - f(-2.0 * h))) / (12.0 * h)


def fd4_second(f0, fp1, fm1, fp2, fm2, h):
    """d²/dx² at 0 from values at 0, ±h, ±2h (4th order)."""
    return (-fp2 + 16.0 * fp1 - 30.0 * f0 + 16.0 * fm1 - fm2) / (12.0 * h * h)


def read_yaml(path):
    try:
        from ruamel.yaml import YAML
    except ImportError:
        raise SystemExit("spatial_truth.py needs ruamel.yaml to read the problem file (pip install ruamel.yaml)")
    with open(path) as f:
        return YAML(typ="safe", pure=True).load(f)


class Robot:
    """Pinocchio's model of a URDF with a free-flyer root, the shape joints and the YAML's inputs."""

    def __init__(self, urdf, problem=None):
        self.model = self._build(urdf)
        self.data = self.model.createData()
        m = self.model
        self.joints = []  # (name, joint id, continuous?, lower, upper)
        for jid in range(2, m.njoints):
            j = m.joints[jid]
            if j.nv != 1:
                raise SystemExit(f"joint {m.names[jid]}: only one-coordinate joints are supported beside the root")
            continuous = j.nq == 2
            lo, hi = (None, None) if continuous else (float(m.lowerPositionLimit[j.idx_q]), float(m.upperPositionLimit[j.idx_q]))
            self.joints.append((m.names[jid], jid, continuous, lo, hi))
        self.coordinates = [f"{FREE_FLYER}_{c}" for c in ("x", "y", "z", "qx", "qy", "qz", "qw")] + [j[0] for j in self.joints]
        self.velocities = [f"{FREE_FLYER}_{c}" for c in ("vx", "vy", "vz", "wx", "wy", "wz")] + [j[0] for j in self.joints]
        # the links that move (not a `world` fixed to the universe)
        self.links = [f.name for f in m.frames if f.type == pin.FrameType.BODY and f.parentJoint > 0]
        self.base_link = m.frames[m.getFrameId(self.links[0], pin.BODY)].name
        self.gravity = np.array([0.0, 0.0, -9.81])
        self.inputs, self.actuators = [], []
        if problem is not None:
            if problem.get("gravity") is not None:
                self.gravity = np.array(problem["gravity"], dtype=float)
            for act in problem.get("actuators") or []:
                name = act["name"]
                if "force" in act:
                    f = act["force"]
                    fid = self._frame(f["link"])
                    point = np.array(f.get("point", [0.0, 0.0, 0.0]), dtype=float)
                    dirs = [np.array(d, dtype=float) for d in f["directions"]]
                    self.actuators.append(("force", fid, point, dirs))
                    self.inputs += [f"{name}[{k}]" if len(dirs) > 1 else name for k in range(len(dirs))]
                elif "torque" in act:
                    t = act["torque"]
                    axes = [np.array(a, dtype=float) for a in t["axes"]]
                    self.actuators.append(("torque", self._frame(t["link"]), None, axes))
                    self.inputs += [f"{name}[{k}]" if len(axes) > 1 else name for k in range(len(axes))]
                elif "joint" in act:
                    jid = m.getJointId(act["joint"])
                    if jid >= m.njoints or jid < 2:
                        raise SystemExit(f"actuator {name}: no joint {act['joint']}")
                    self.actuators.append(("joint", jid, None, None))
                    self.inputs.append(name)
                else:
                    raise SystemExit(f"actuator {name}: neither force, torque nor joint")
        m.gravity.linear = self.gravity

    @staticmethod
    def _build(urdf):
        """A root link as the body gets a JointModelFreeFlyer root; a URDF with a floating root
        joint (from a `world` link, at the identity origin) is one already."""
        import xml.etree.ElementTree as ET
        root = ET.parse(urdf).getroot()
        floating = [j for j in root.iter("joint") if j.get("type") == "floating"]
        if not floating:
            return pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())
        o = floating[0].find("origin")
        if len(floating) > 1 or (o is not None and any(float(x) != 0.0 for k in ("xyz", "rpy") for x in (o.get(k) or "0 0 0").split())):
            raise SystemExit("one floating root joint at the identity origin is supported")
        return pin.buildModelFromUrdf(urdf)

    def _frame(self, link):
        fid = self.model.getFrameId(link, pin.BODY)
        if fid >= len(self.model.frames):
            raise SystemExit(f"no link {link}")
        return fid

    def to_pin(self, q):
        """geoflat's q (angles) -> Pinocchio's (continuous joints as (cos, sin))."""
        qp = np.zeros(self.model.nq)
        qp[:3] = q[:3]
        qp[3:7] = np.array(q[3:7]) / np.linalg.norm(q[3:7])
        for k, (_, jid, cont, _, _) in enumerate(self.joints):
            i = self.model.joints[jid].idx_q
            if cont:
                qp[i], qp[i + 1] = math.cos(q[7 + k]), math.sin(q[7 + k])
            else:
                qp[i] = q[7 + k]
        return qp

    def shape(self, qp, previous=None):
        """Joint angles of Pinocchio's q; continuous ones unwrapped next to `previous` if given."""
        s = []
        for k, (_, jid, cont, _, _) in enumerate(self.joints):
            i = self.model.joints[jid].idx_q
            x = math.atan2(qp[i + 1], qp[i]) if cont else float(qp[i])
            if cont and previous is not None:
                x += 2.0 * math.pi * round((previous[k] - x) / (2.0 * math.pi))
            s.append(x)
        return s

    def from_pin(self, qp, previous=None):
        return list(qp[:7]) + self.shape(qp, None if previous is None else previous[7:])

    def at_shape(self, s, base=None):
        p, quat = base if base is not None else (np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
        return self.to_pin(list(p) + list(quat) + list(s))

    def grid(self, n):
        axes = []
        for _, _, cont, lo, hi in self.joints:
            axes.append([2.0 * math.pi * i / n for i in range(n)] if cont else list(np.linspace(lo, hi, n)))
        pts = [[]]
        for ax in axes:
            pts = [p + [x] for p in pts for x in ax]
        return pts

    def mass_matrix(self, qp):
        M = pin.crba(self.model, self.data, qp)
        return np.triu(M) + np.triu(M, 1).T

    def input_matrix(self, qp):
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, qp)
        pin.updateFramePlacements(m, d)
        cols = []
        for kind, ident, point, vecs in self.actuators:
            if kind == "joint":
                e = np.zeros(m.nv)
                e[m.joints[ident].idx_v] = 1.0
                cols.append(e)
                continue
            J = pin.getFrameJacobian(m, d, ident, pin.ReferenceFrame.LOCAL)
            if kind == "force":
                Jp = J[:3] - skew(point) @ J[3:]
                cols += [Jp.T @ v for v in vecs]
            else:
                cols += [J[3:].T @ v for v in vecs]
        return np.array(cols).T

    def total_mass(self):
        return float(sum(I.mass for I in self.model.inertias))


def cmd_com(args):
    r = Robot(args.urdf)
    m, d = r.model, r.data
    points = []
    for s in r.grid(args.grid):
        qp = r.at_shape(s)
        c = pin.centerOfMass(m, d, qp)
        pin.framesForwardKinematics(m, d, qp)
        com = {}
        for link in r.links:
            f = d.oMf[m.getFrameId(link, pin.BODY)]
            com[link] = list(f.rotation.T @ (c - f.translation))
        points.append({"s": s, "com": com})
    masses = {m.names[i]: float(m.inertias[i].mass) for i in range(1, m.njoints)}
    return {"urdf": args.urdf, "shape_joints": [j[0] for j in r.joints], "grid": args.grid, "base_link": r.base_link,
            "links": r.links, "total_mass": r.total_mass(), "body_masses_by_joint": masses, "points": points}


def uq_basis(F):
    """A basis (columns) of {w : F^T w = 0} and rank F."""
    _, sv, vt = np.linalg.svd(F.T)
    rank = int(np.sum(sv > 1e-10 * sv[0]))
    return vt[rank:].T, rank


def se3_bracket(a, b):
    """[ξa, ξb] of se(3), (v, ω) order."""
    va, wa, vb, wb = a[:3], a[3:6], b[:3], b[3:6]
    return np.concatenate([np.cross(wa, vb) - np.cross(wb, va), np.cross(wa, wb)])


def delta_vectors(r, q0, h=1e-3):
    """(M, [X_a], [[∇_{E_j} X_a]_j]_a by the chart], [... by the frame]) at Pinocchio configuration q0."""
    m = r.model
    nv = m.nv
    M0 = r.mass_matrix(q0)
    W, _ = uq_basis(r.input_matrix(q0))

    def fields(qp):
        M = r.mass_matrix(qp)
        F = r.input_matrix(qp)
        MiF = np.linalg.solve(M, F)
        P = np.eye(nv) - MiF @ np.linalg.solve(F.T @ MiF, F.T)
        return M, P @ W

    def chart(eps):
        qe = pin.integrate(m, q0, eps)
        J = pin.dIntegrate(m, q0, eps, pin.ArgumentPosition.ARG1)
        M, X = fields(qe)
        return np.concatenate([(J.T @ M @ J).ravel(), np.linalg.solve(J, X).ravel()])

    def frame(eps):
        M, X = fields(pin.integrate(m, q0, eps))
        return np.concatenate([M.ravel(), X.ravel()])

    X0 = fields(q0)[1]
    k = X0.shape[1]
    Minv = np.linalg.inv(M0)
    out = []
    for which, f in (("chart", chart), ("frame", frame)):
        dM, dX = [], []
        for j in range(nv):
            e = np.zeros(nv)
            e[j] = 1.0
            g = fd4(lambda t: f(t * e), h)
            dM.append(g[: nv * nv].reshape(nv, nv))
            dX.append(g[nv * nv:].reshape(nv, k))
        # lowered symbols L[l, j, i] = <∇_{E_j} E_i, E_l>
        L = np.zeros((nv, nv, nv))
        for j in range(nv):
            for i in range(nv):
                for l in range(nv):
                    L[l, j, i] = 0.5 * (dM[j][i, l] + dM[i][j, l] - dM[l][i, j])
        if which == "frame":
            C = np.zeros((nv, nv, nv))  # C[:, a, b] = [E_a, E_b]
            for a in range(6):
                for b in range(6):
                    C[:6, a, b] = se3_bracket(np.eye(6)[a], np.eye(6)[b])
            for j in range(nv):
                for i in range(nv):
                    for l in range(nv):
                        L[l, j, i] += 0.5 * (C[:, j, i] @ M0[:, l] - C[:, j, l] @ M0[:, i] - C[:, i, l] @ M0[:, j])
        Gam = np.einsum("kl,lji->kji", Minv, L)  # ∇_{E_j} E_i = Γ[:, j, i]
        nab = [[dX[j][:, a] + Gam[:, j, :] @ X0[:, a] for j in range(nv)] for a in range(k)]
        out.append(nab)
    return M0, X0, out[0], out[1]


def span_analysis(M, fields, derivatives, tol=1e-6):
    """Singular values, numeric rank and an M-orthonormal basis of span(fields, derivatives): the
    fields scaled to unit M-norm, the derivatives by one common factor (the largest to unit M-norm),
    so that finite-difference noise in a vanishing derivative stays at its relative size."""
    L = np.linalg.cholesky(M)
    norm = lambda v: math.sqrt(max(v @ M @ v, 0.0))
    cols = [v / norm(v) for v in fields]
    big = max(norm(v) for v in derivatives)
    cols += [v / big for v in derivatives] if big > 0 else []
    V = np.array(cols).T
    B = L.T @ V
    U, sv, _ = np.linalg.svd(B, full_matrices=False)
    rank = int(np.sum(sv > tol * sv[0]))
    basis = np.linalg.solve(L.T, U[:, :rank])  # M-orthonormal
    return sv, rank, basis


def cmd_rank(args):
    r = Robot(args.urdf, read_yaml(args.yaml))
    m = r.model
    points = []
    base = GENERIC_BASE
    R = pin.Quaternion(base[1][3], *base[1][:3]).normalized().toRotationMatrix()
    for s in r.grid(args.grid):
        q0 = r.at_shape(s, base)
        F = r.input_matrix(q0)
        W, rank_f = uq_basis(F)
        M, X, chart, frame = delta_vectors(r, q0)
        res = {}
        for name, nab in (("chart", chart), ("frame", frame)):
            res[name] = span_analysis(M, [X[:, a] for a in range(X.shape[1])], [v for row in nab for v in row])
        sv, rank, D = res["chart"]
        proj = lambda B: B @ B.T @ M  # the M-orthogonal projector onto span(B), B M-orthonormal
        # null when the two computations disagree on the rank (the summary then reports it)
        chart_vs_frame = float(np.abs(proj(res["chart"][2]) - proj(res["frame"][2])).max()) if res["chart"][1] == res["frame"][1] else None
        T = np.zeros((m.nv, 3))
        T[:3, :] = R.T  # the world translations e_i in body-frame velocity components
        Tb = np.linalg.solve(np.linalg.cholesky(T.T @ M @ T), T.T).T  # M-orthonormal
        mnorm = lambda x: math.sqrt(max(x @ M @ x, 0.0))
        resid = max([mnorm(t - proj(D) @ t) for t in Tb.T] + [mnorm(d - proj(Tb) @ d) for d in D.T])
        # σ_k/σ_(k+1); null where σ_(k+1) is exactly 0
        gaps = [float(sv[i] / sv[i + 1]) if sv[i + 1] > 0 else None for i in range(len(sv) - 1)]
        points.append({"s": s, "rank_F": rank_f, "dim_UQ": W.shape[1], "sigma": list(map(float, sv)), "gram": list(map(float, sv**2)),
                       "gaps": gaps, "rank": rank, "rank_frame": res["frame"][1], "basis": D.tolist(),
                       "translation_residual": resid, "chart_vs_frame": chart_vs_frame})
    ranks = [p["rank"] for p in points]
    gap_at_rank = [p["gaps"][p["rank"] - 1] for p in points if p["rank"] - 1 < len(p["gaps"]) and p["gaps"][p["rank"] - 1] is not None]
    agree = [p["chart_vs_frame"] for p in points]
    summary = {"points": len(points), "rank_min": min(ranks), "rank_max": max(ranks), "min_gap_at_rank": min(gap_at_rank) if gap_at_rank else None,
               "ranks_agree": all(p["rank"] == p["rank_frame"] for p in points),
               "max_translation_residual": max(p["translation_residual"] for p in points),
               "max_chart_vs_frame": max(agree) if all(a is not None for a in agree) else None,
               "min_sigma_r_over_sigma_1": min(p["sigma"][p["rank"] - 1] / p["sigma"][0] for p in points)}
    return {"urdf": args.urdf, "yaml": args.yaml, "shape_joints": [j[0] for j in r.joints], "velocities": r.velocities,
            "inputs": r.inputs, "grid": args.grid, "base_pose": {"position": list(base[0]), "orientation": list(base[1] / np.linalg.norm(base[1]))},
            "summary": summary, "points": points}


class Flight:
    """The controller u(t, q, v) and the flow of the closed loop."""

    def __init__(self, r, seed):
        self.r = r
        m = r.model
        rng = np.random.default_rng(seed)
        kinds = [a[0] for a in r.actuators]
        if kinds.count("force") != 1 or kinds.count("torque") != 1:
            raise SystemExit("fly: needs exactly one force actuator (the thrust) and one torque actuator (body torques)")
        self.force = next(a for a in r.actuators if a[0] == "force")
        self.torque = next(a for a in r.actuators if a[0] == "torque")
        base_fid = m.getFrameId(r.base_link, pin.BODY)
        if self.force[1] != base_fid or self.torque[1] != base_fid or len(self.force[3]) != 1 or len(self.torque[3]) != 3:
            raise SystemExit("fly: the thrust (one direction) and the three body torques must act on the root link")
        self.thrust_dir = self.force[3][0] / np.linalg.norm(self.force[3][0])
        self.torque_axes = np.array(self.torque[3]).T  # columns: axes
        actuated = {a[1] for a in r.actuators if a[0] == "joint"}
        if actuated != {j[1] for j in r.joints}:
            raise SystemExit("fly: every joint must have an effort actuator")
        up = -r.gravity / np.linalg.norm(r.gravity)
        # hover attitude: the thrust direction along "up"
        self.R0 = pin.Quaternion.FromTwoVectors(self.thrust_dir, up).toRotationMatrix()
        self.up = up
        self.mass = r.total_mass()
        self.g = float(np.linalg.norm(r.gravity))
        # references
        self.att_amp = rng.uniform(0.02, 0.05, 3)
        self.att_w = 2.0 * math.pi * rng.uniform(0.3, 0.8, 3)
        self.att_ph = rng.uniform(0, 2 * math.pi, 3)
        self.thrust_amp, self.thrust_w, self.thrust_ph = rng.uniform(0.01, 0.03), 2 * math.pi * rng.uniform(0.4, 0.9), rng.uniform(0, 2 * math.pi)
        self.ref = []  # per joint: (mid, rate, amp, w, phase)
        first_cont = True
        for name, jid, cont, lo, hi in r.joints:
            if cont and first_cont:
                self.ref.append((rng.uniform(0, 2 * math.pi), math.pi / 2.0, 0.3, 2 * math.pi * rng.uniform(0.5, 1.0), rng.uniform(0, 2 * math.pi)))
                first_cont = False
            else:
                mid = math.pi / 2.0 if cont else 0.5 * (lo + hi)
                amp = 0.5 if cont else min(0.5, 0.5 * (hi - lo) - 0.3)
                self.ref.append((mid, 0.0, amp, 2 * math.pi * rng.uniform(0.4, 0.9), rng.uniform(0, 2 * math.pi)))
        # gains from the effective (free-floating) inertias 1/(M^-1)_ii at the start: bandwidth 1 Hz,
        # damping 0.9 (smooth flight: the closed loop's fastest time scale stays near 0.15 s)
        wc, zeta = 2 * math.pi * 1.0, 0.9
        q0, _ = self.initial()
        Ieff = 1.0 / np.diag(np.linalg.inv(r.mass_matrix(q0)))
        self.Ij = [Ieff[m.joints[jid].idx_v] for _, jid, _, _, _ in r.joints]
        self.kp = [I * wc**2 for I in self.Ij]
        self.kd = [2 * zeta * I * wc for I in self.Ij]
        Ia = Ieff[3:6]
        self.kR, self.kw = Ia * wc**2, 2 * zeta * Ia * wc
        self.kz, self.dz = self.mass * (2 * math.pi * 0.5) ** 2, 2 * 0.8 * self.mass * (2 * math.pi * 0.5)
        self.com0 = pin.centerOfMass(m, r.data, q0).copy()

    def ramp(self, t):
        """β(t) = 1 - exp(-(t/τ)²), τ = RAMP: the references leave the hover equilibrium smoothly."""
        e = math.exp(-((t / RAMP) ** 2))
        return 1.0 - e, 2.0 * t / RAMP**2 * e, (2.0 / RAMP**2 - 4.0 * t * t / RAMP**4) * e

    def joint_ref(self, k, t):
        """r_k(t) = ρ(0) + β(t) (ρ(t) - ρ(0)), ρ(t) = mid + rate t + amp sin(w t + φ), and r', r''."""
        mid, rate, amp, w, ph = self.ref[k]
        rho = lambda x: mid + rate * x + amp * math.sin(w * x + ph)
        d1, d2 = rate + amp * w * math.cos(w * t + ph), -amp * w * w * math.sin(w * t + ph)
        b, b1, b2 = self.ramp(t)
        D = rho(t) - rho(0.0)
        return rho(0.0) + b * D, b1 * D + b * d1, b2 * D + 2.0 * b1 * d1 + b * d2

    def initial(self):
        """At rest in the hover equilibrium: the root at (0, 0, 1) with the thrust axis up, the
        joints at their references' start."""
        s0 = [self.joint_ref(k, 0.0)[0] for k in range(len(self.r.joints))]
        quat = pin.Quaternion(self.R0)
        q = self.r.to_pin([0.0, 0.0, 1.0, quat.x, quat.y, quat.z, quat.w] + s0)
        return q, np.zeros(self.r.model.nv)

    def describe(self):
        return {
            "thrust": "T = (m g - kz ((c - c0)·up) - dz (ċ·up)) / (up · R d) + β(t) m g a_T sin(w_T t + φ_T), R d the world thrust axis, c the system COM, β(t) = 1 - exp(-(t/ramp)²)",
            "body_torques": "solve(A, τ), τ = -(p - c_b) x T d - kR ∘ e_R - kω ∘ ω, e_R = ½ vee(R_ref^T R - R^T R_ref), R_ref = R0 Exp(β(t) a_i sin(w_i t + φ_i)), c_b the COM in the root frame, A the torque axes",
            "joints": "u_j = g_j(q) + I_j r_j''(t) + kp_j (r_j(t) - θ_j) + kd_j (r_j'(t) - θ_j'), g = Pinocchio's generalized gravity, r_j = ρ(0) + β(t) (ρ(t) - ρ(0)), ρ(t) = mid + rate t + amp sin(w t + φ), I_j = 1/(M^-1)_jj at the start",
            "params": {"ramp": RAMP, "m": self.mass, "g": self.g, "up": list(self.up), "R0": self.R0.tolist(), "c0": list(self.com0), "kz": self.kz, "dz": self.dz,
                       "a_T": self.thrust_amp, "w_T": self.thrust_w, "phi_T": self.thrust_ph, "kR": list(self.kR), "kw": list(self.kw),
                       "att_amp": list(self.att_amp), "att_w": list(self.att_w), "att_phase": list(self.att_ph),
                       "joint_refs": [dict(zip(("mid", "rate", "amp", "w", "phase"), x)) for x in self.ref], "I": self.Ij, "kp": self.kp, "kd": self.kd},
        }

    def control(self, t, qp, v):
        r, m, d = self.r, self.r.model, self.r.data
        c = pin.centerOfMass(m, d, qp, v)
        cdot = d.vcom[0].copy()
        c = c.copy()
        R = pin.Quaternion(qp[6], qp[3], qp[4], qp[5]).normalized().toRotationMatrix()
        p = qp[:3]
        axis = R @ self.thrust_dir
        T = (self.mass * self.g - self.kz * (c - self.com0) @ self.up - self.dz * cdot @ self.up) / (self.up @ axis)
        beta = self.ramp(t)[0]
        T += beta * self.mass * self.g * self.thrust_amp * math.sin(self.thrust_w * t + self.thrust_ph)
        cb = R.T @ (c - p)
        tau_ff = -np.cross(self.force[2] - cb, T * self.thrust_dir)
        wob = beta * self.att_amp * np.sin(self.att_w * t + self.att_ph)
        Rref = self.R0 @ pin.exp3(wob)
        E = Rref.T @ R - R.T @ Rref
        eR = 0.5 * np.array([E[2, 1], E[0, 2], E[1, 0]])
        tau = tau_ff - self.kR * eR - self.kw * v[3:6]
        ub = np.linalg.solve(self.torque_axes, tau)
        grav = pin.computeGeneralizedGravity(m, d, qp)
        s = r.shape(qp)
        uj = {}
        for k, (_, jid, _, _, _) in enumerate(r.joints):
            iv = m.joints[jid].idx_v
            ref, dref, ddref = self.joint_ref(k, t)
            # the angle nearest the reference (continuous joints)
            e = ref - s[k]
            if r.joints[k][2]:
                e -= 2 * math.pi * round(e / (2 * math.pi))
            uj[jid] = grav[iv] + self.Ij[k] * ddref + self.kp[k] * e + self.kd[k] * (dref - v[iv])
        u = []
        for kind, ident, _, vecs in r.actuators:
            if kind == "force":
                u.append(T)
            elif kind == "torque":
                u += list(ub)
            else:
                u.append(uj[ident])
        return np.array(u)

    def accel(self, t, qp, v):
        u = self.control(t, qp, v)
        tau = self.r.input_matrix(qp) @ u
        return pin.aba(self.r.model, self.r.data, qp, v, tau).copy(), u, tau

    def step(self, t, q, v, dt):
        """One RKMK4 step in the chart ε -> q ⊕ ε."""
        m = self.r.model
        def f(tt, eps, vv):
            qe = pin.integrate(m, q, eps)
            J = pin.dIntegrate(m, q, eps, pin.ArgumentPosition.ARG1)
            return np.linalg.solve(J, vv), self.accel(tt, qe, vv)[0]
        z = np.zeros(m.nv)
        k1 = f(t, z, v)
        k2 = f(t + dt / 2, dt / 2 * k1[0], v + dt / 2 * k1[1])
        k3 = f(t + dt / 2, dt / 2 * k2[0], v + dt / 2 * k2[1])
        k4 = f(t + dt, dt * k3[0], v + dt * k3[1])
        eps = dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        return pin.integrate(m, q, eps), v + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])

    def run(self, seconds, every, dt):
        q, v = self.initial()
        out = [(0.0, q.copy(), v.copy())]
        n = int(round(seconds / dt))
        for i in range(n):
            q, v = self.step(i * dt, q, v, dt)
            if (i + 1) % every == 0:
                out.append(((i + 1) * dt, q.copy(), v.copy()))
        return out


def cmd_fly(args):
    r = Robot(args.urdf, read_yaml(args.yaml))
    m, d = r.model, r.data
    fl = Flight(r, args.seed)
    every = args.dt * args.rate
    if abs(1.0 / every - round(1.0 / every)) > 1e-9:
        raise SystemExit("fly: 1/(rate dt) must be an integer")
    every = int(round(1.0 / every))
    states = fl.run(args.seconds, every, args.dt)
    # Richardson: the same flight at 2 dt, compared at common times; error(dt) ≈ |x_dt - x_2dt| / 15
    if every % 2 == 0:
        coarse, fine = fl.run(args.seconds, every // 2, 2 * args.dt), states
    else:
        coarse, fine = fl.run(args.seconds, every, 2 * args.dt), states[::2]
    int_err = max(max(np.abs(pin.difference(m, a[1], b[1])).max(), np.abs(a[2] - b[2]).max()) for a, b in zip(fine, coarse)) / 15.0
    h = 5e-4
    samples = []
    prev = None
    for t, q, v in states:
        a, u, tau = fl.accel(t, q, v)
        # a, the COM's acceleration and the links' angular accelerations along the flow at t ± h, ± 2h
        def observe(tt, qq, vv):
            aa = fl.accel(tt, qq, vv)[0]
            pin.forwardKinematics(m, d, qq, vv, aa)
            pin.updateFramePlacements(m, d)
            pin.centerOfMass(m, d, qq, vv, aa)
            ang = []
            for link in r.links:
                fid = m.getFrameId(link, pin.BODY)
                ang.append(pin.getFrameAcceleration(m, d, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).angular.copy())
            return aa, d.acom[0].copy(), ang
        obs = {0: observe(t, q, v)}
        for sgn in (1, -1):
            qq, vv = q, v
            for k in (1, 2):
                qq, vv = fl.step(t + sgn * (k - 1) * h, qq, vv, sgn * h)
                obs[sgn * k] = observe(t + sgn * k * h, qq, vv)
        def deriv(i):
            return fd4(lambda x: np.array(obs[int(round(x / h))][i]), h)

        def deriv2(i):
            g = lambda k: np.array(obs[k][i])
            return fd4_second(g(0), g(1), g(-1), g(2), g(-2), h)

        pin.forwardKinematics(m, d, q, v, a)
        pin.updateFramePlacements(m, d)
        pin.centerOfMass(m, d, q, v, a)
        com = {"position": list(d.com[0]), "velocity": list(d.vcom[0]), "acceleration": list(d.acom[0]),
               "jerk": list(deriv(1)), "snap": list(deriv2(1))}
        dalpha, ddalpha = deriv(2), deriv2(2)
        links = {}
        for li, link in enumerate(r.links):
            fid = m.getFrameId(link, pin.BODY)
            f = d.oMf[fid]
            quat = pin.Quaternion(f.rotation).coeffs()  # (x, y, z, w)
            links[link] = {"position": list(f.translation), "orientation": list(quat),
                           "angular_velocity": list(pin.getFrameVelocity(m, d, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).angular),
                           "angular_acceleration": list(obs[0][2][li]), "angular_jerk": list(dalpha[li]), "angular_snap": list(ddalpha[li])}
        M = r.mass_matrix(q)
        hq = pin.rnea(m, d, q, v, np.zeros(m.nv))
        gq = r.from_pin(q, prev)
        prev = gq
        samples.append({"t": t, "q": gq, "v": list(v), "a": list(a), "jerk": list(deriv(0)), "snap": list(deriv2(0)), "u": list(u),
                        "tau": list(tau), "M": M.tolist(), "h": list(hq), "s": gq[7:], "com": com, "links": links})
    return {"urdf": args.urdf, "yaml": args.yaml, "coordinates": r.coordinates, "velocities": r.velocities, "inputs": r.inputs,
            "shape_joints": [j[0] for j in r.joints], "gravity": list(r.gravity), "total_mass": r.total_mass(), "dt": args.dt,
            "rate": args.rate, "seed": args.seed, "controller": fl.describe(), "integration_check": float(int_err),
            "samples": samples}


def rkmk4(r, q, v, dt, u0, um, u1):
    """One RKMK4 step in the chart ε -> q ⊕ ε under inputs u0 (start), um (both midpoint stages), u1 (end)."""
    m, d = r.model, r.data

    def f(eps, vv, u):
        qe = pin.integrate(m, q, eps)
        J = pin.dIntegrate(m, q, eps, pin.ArgumentPosition.ARG1)
        return np.linalg.solve(J, vv), pin.aba(m, d, qe, vv, r.input_matrix(qe) @ u).copy()

    k1 = f(np.zeros(m.nv), v, u0)
    k2 = f(dt / 2 * k1[0], v + dt / 2 * k1[1], um)
    k3 = f(dt / 2 * k2[0], v + dt / 2 * k2[1], um)
    k4 = f(dt * k3[0], v + dt * k3[1], u1)
    eps = dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
    return pin.integrate(m, q, eps), v + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])


def cmd_replay(args):
    r = Robot(args.urdf, read_yaml(args.yaml))
    m, d = r.model, r.data
    req = json.load(sys.stdin)
    dt, steps = float(req["dt"]), int(req["steps"])
    u = [np.array(x, dtype=float) for x in req["u"]]
    if len(u) != 2 * steps + 1:
        raise SystemExit(f"replay: {len(u)} input vectors for {steps} steps (need 2 steps + 1)")
    if any(len(x) != len(r.inputs) for x in u):
        raise SystemExit(f"replay: input vectors must have {len(r.inputs)} entries ({r.inputs})")
    q0, v0 = r.to_pin(req["q0"]), np.array(req["v0"], dtype=float)

    def run(h, stride):
        q, v = q0.copy(), v0.copy()
        out = [(q, v)]
        for i in range(steps // (stride // 2)):
            k = i * stride
            q, v = rkmk4(r, q, v, h, u[k], u[k + stride // 2], u[k + stride])
            out.append((q, v))
        return out

    fine = run(dt, 2)
    coarse = run(2 * dt, 4) if steps % 2 == 0 else None
    int_err = None
    if coarse is not None:
        int_err = max(max(np.abs(pin.difference(m, a[0], b[0])).max(), np.abs(a[1] - b[1]).max()) for a, b in zip(fine[::2], coarse)) / 15.0
    qs, prev = [], list(req["q0"])
    for q, _ in fine:
        prev = r.from_pin(q, prev)
        qs.append(prev)
    out = {"urdf": args.urdf, "yaml": args.yaml, "coordinates": r.coordinates, "velocities": r.velocities, "inputs": r.inputs, "dt": dt,
           "steps": steps, "q": qs, "v": [list(v) for _, v in fine], "integration_check": None if int_err is None else float(int_err)}
    if req.get("check"):
        res, scale = 0.0, 0.0
        for c in req["check"]:
            qp = r.to_pin(c["q"])
            a = pin.aba(m, d, qp, np.array(c["v"], dtype=float), r.input_matrix(qp) @ np.array(c["u"], dtype=float))
            res = max(res, float(np.abs(a - np.array(c["a"], dtype=float)).max()))
            scale = max(scale, float(np.abs(a).max()))
        out["aba_residual"], out["aba_scale"] = res, scale
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("com")
    c.add_argument("urdf")
    c.add_argument("--grid", type=int, default=16)
    k = sub.add_parser("rank")
    k.add_argument("urdf")
    k.add_argument("yaml")
    k.add_argument("--grid", type=int, default=8)
    f = sub.add_parser("fly")
    f.add_argument("urdf")
    f.add_argument("yaml")
    f.add_argument("--seconds", type=float, default=2.0)
    f.add_argument("--rate", type=float, default=100.0)
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--dt", type=float, default=1e-3)
    p = sub.add_parser("replay")
    p.add_argument("urdf")
    p.add_argument("yaml")
    a = ap.parse_args()
    out = {"com": cmd_com, "rank": cmd_rank, "fly": cmd_fly, "replay": cmd_replay}[a.cmd](a)
    json.dump(out, sys.stdout, allow_nan=False)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
