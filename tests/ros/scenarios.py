"""The scenarios of the geoflat node tests, independent of the DDS binding.

Used by harness.py (Cyclone DDS Python, the independent peer; what CI runs) and test_rclpy.py (rclpy on
a machine with ROS 2 and geoflat_msgs). No DDS import here: a *transport* supplies the plumbing and
`M` the message classes (constructed with keyword arguments only, so that both the Cyclone IDL
dataclasses of ros_types.py and rclpy's generated classes fit):

  transport.open() -> session with
    latched_writer(topic, type) -> .write(msg)                        reliable, transient_local, depth 1
    sub(topic, type, depth=20) -> .poll(timeout_s), .wait_for(pred, timeout_s), .seen   (same QoS)
    client(service, "ToFlatOutput" | "LiftTrajectory") -> .wait_matched(timeout_s), .call(req, timeout_s)
                                                           (response or None), .describe()
    close()
    optional (scenario bag_live / h only):
    stream_sub(topic, type, depth=None) -> like sub, reliable, volatile, KeepAll; .matched(), .arrivals
    bag_player(bag, mode) -> .items, .encode_mismatches, .wait_matched(topics, timeout_s), .describe(),
                             .start(), .done(), .published, .error, .max_late, .wait_for_acks(s), .duration_s()
  M: Time Duration Header String Point Quaternion Pose Vector3 Twist Transform JointState
     JointTrajectoryPoint JointTrajectory MultiDOFJointTrajectoryPoint MultiDOFJointTrajectory
     FlatOutputMap LiftPoint ToFlatOutput_Request ToFlatOutput_Response LiftTrajectory_Request
     LiftTrajectory_Response; for bag_live also PoseStamped TFMessage
"""
import argparse
import json
import math
import os
import random
import shutil
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
import traceback

M = None  # the message classes; set by the entry point (harness.py, test_rclpy.py)


def ensure_isolated():
    """Refuse to create a DDS participant outside a private network namespace with only `lo`."""
    me = os.path.basename(sys.argv[0] or "harness")
    if os.environ.get("GEOFLAT_IN_NETNS") != "1":
        sys.exit(f"{me}: refusing to start DDS outside the test namespace: run it through tests/ros/run_in_netns.sh")
    try:
        out = subprocess.run(["ip", "-o", "link", "show"], capture_output=True, text=True, check=True).stdout
    except Exception as e:  # noqa: BLE001
        sys.exit(f"{me}: cannot list network interfaces ({e}); refusing to start DDS")
    names = [ln.split(":")[1].strip().split("@")[0] for ln in out.splitlines() if ln.strip()]
    if names != ["lo"]:
        sys.exit(f"{me}: refusing to start DDS: interfaces {names} (expected only lo): not in a private namespace")
    if "CYCLONEDDS_URI" not in os.environ or os.environ.get("ROS_DOMAIN_ID") != "42":
        sys.exit(f"{me}: CYCLONEDDS_URI / ROS_DOMAIN_ID=42 not set: run it through tests/ros/run_in_netns.sh")


def _die_with_parent():
    """In the child before exec: SIGKILL it if the harness dies (no orphaned nodes)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except Exception:  # noqa: BLE001
        pass


def node_fqn(ns, name):
    return f"{ns.rstrip('/')}/{name}"


# --------------------------------------------------------------------------------------------------
# The node process


class Waiting:
    """For subscribers of either transport: `self.seen` (samples so far) and `self.poll(timeout)`
    (new samples) give `wait_for`."""

    def wait_for(self, pred, timeout_s):
        for s in self.seen:
            if pred(s):
                return s
        end = time.monotonic() + timeout_s
        while True:
            left = end - time.monotonic()
            for s in self.poll(max(0.0, min(left, 0.2))):
                if pred(s):
                    return s
            if left <= 0:
                return None


class Node:
    def __init__(self, h, name="geoflat", ns="/", problem_file=None, urdf=None, problem_flag=None,
                 extra_params=(), subcommand=True, remap=True, world_frame="world", extra_ros_args=()):
        self.h = h
        self.name, self.ns = name, ns
        self.fqn = node_fqn(ns, name)
        args = [h.geoflat]
        if subcommand:
            args.append("node")
        if urdf:
            args += ["--urdf", urdf]
        if problem_flag:
            args += ["--problem", problem_flag]
        args.append("--ros-args")
        if remap:
            args += ["-r", f"__node:={name}", "-r", f"__ns:={ns}"]
        if problem_file:
            args += ["-p", f"problem_file:={problem_file}"]
        if world_frame is not None:
            args += ["-p", f"world_frame:={world_frame}"]
        for p in extra_params:
            args += ["-p", p]
        args += list(extra_ros_args)
        self.args = args
        self.log_path = os.path.join(h.tmp, f"node-{name}-{len(h.nodes)}.log")
        self.log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(args, cwd=h.repo, stdout=self.log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                     preexec_fn=_die_with_parent)
        self.started = time.monotonic()
        h.nodes.append(self)

    def alive(self):
        return self.proc.poll() is None

    def stop(self, sig=signal.SIGTERM, timeout_s=3.0):
        """(exit code or None if it had to be killed, seconds to exit)."""
        if self.proc.poll() is not None:
            return self.proc.returncode, 0.0
        t0 = time.monotonic()
        self.proc.send_signal(sig)
        try:
            rc = self.proc.wait(timeout_s)
            return rc, time.monotonic() - t0
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            return None, time.monotonic() - t0

    def tail(self, n=25):
        self.log.flush()
        try:
            with open(self.log_path, "rb") as f:
                lines = f.read().decode("utf-8", "replace").splitlines()
        except OSError:
            return ""
        return "\n".join("      | " + ln for ln in lines[-n:])

    def log_text(self):
        self.log.flush()
        with open(self.log_path, "rb") as f:
            return f.read().decode("utf-8", "replace")


# --------------------------------------------------------------------------------------------------
# Checks and the CLI reference


class Failed(Exception):
    pass


def close(a, b, tol):
    if a is None or b is None:
        return a is None and b is None
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return abs(a - b) <= tol * max(1.0, abs(b))


def quat_close(q, ref, tol):
    """q and -q are the same rotation."""
    return all(close(x, y, tol) for x, y in zip(q, ref)) or all(close(-x, y, tol) for x, y in zip(q, ref))


def qy(a):
    return M.Quaternion(x=0.0, y=math.sin(a / 2), z=0.0, w=math.cos(a / 2))


def finite_or_none(x):
    return x if math.isfinite(x) else None


class Harness:
    def __init__(self, transport, geoflat, repo, verbose=False):
        self.transport = transport
        self.geoflat = os.path.abspath(geoflat)
        self.repo = os.path.abspath(repo)
        self.verbose = verbose
        self.tmp = tempfile.mkdtemp(prefix="geoflat-ros-")
        self.nodes = []
        self.failures = []
        self.scenario = "-"
        self.dds = None

    # ---- reporting
    def check(self, cond, what, detail=""):
        cond = bool(cond)
        line = f"{'ok  ' if cond else 'FAIL'} [{self.scenario}] {what}"
        if detail and (not cond or self.verbose):
            line += f" -- {detail}"
        print(line, flush=True)
        if not cond:
            self.failures.append(f"[{self.scenario}] {what}" + (f" -- {detail}" if detail else ""))
        return cond

    def require(self, cond, what, detail=""):
        if not self.check(cond, what, detail):
            raise Failed(what)

    def info(self, msg):
        print(f"     [{self.scenario}] {msg}", flush=True)

    # ---- files and CLI
    def path(self, rel):
        return os.path.join(self.repo, rel)

    def read(self, rel):
        with open(self.path(rel)) as f:
            return f.read()

    def write_tmp(self, name, text):
        p = os.path.join(self.tmp, name)
        with open(p, "w") as f:
            f.write(text)
        return p

    def cli(self, args, stdin):
        r = subprocess.run([self.geoflat] + args, input=stdin, capture_output=True, text=True, cwd=self.repo, timeout=60)
        return r.returncode, r.stdout, r.stderr

    def cli_eval(self, map_json, lines):
        mp = self.write_tmp(f"map-{abs(hash(map_json)) % 10**8}.json", map_json)
        code, out, err = self.cli(["eval", mp], "".join(json.dumps(ln) + "\n" for ln in lines))
        if code != 0:
            raise Failed(f"geoflat eval exited {code}: {err.strip()}")
        return [json.loads(x) for x in out.splitlines() if x.strip()]

    def cli_lift(self, map_json, request, seed=None):
        mp = self.write_tmp(f"map-{abs(hash(map_json)) % 10**8}.json", map_json)
        args = ["lift", mp, "-q"] + (["--seed", json.dumps(seed)] if seed else [])
        code, out, err = self.cli(args, json.dumps(request))
        return code, (json.loads(out) if code == 0 and out.strip() else None), err

    # ---- DDS session per scenario
    def open(self):
        self.dds = self.transport.open()
        return self.dds

    def teardown(self, check_exit=True):
        for n in list(self.nodes):
            if n.alive():
                rc, dt = n.stop(signal.SIGTERM, 3.0)
                if check_exit:
                    self.check(rc == 0, f"node {n.fqn} exits with code 0 on SIGTERM at teardown", f"rc={rc} after {dt:.2f} s")
            text = n.log_text()
            if "panicked" in text:
                self.check(False, f"node {n.fqn} log has no panic", n.tail(40))
            n.log.close()
            self.nodes.remove(n)
        if self.dds is not None:
            self.dds.close()
            self.dds = None

    # ---- node helpers
    def wait_status(self, status_sub, pred, timeout_s, node, what):
        s = status_sub.wait_for(lambda m: pred(m.data), timeout_s)
        seen = [m.data for m in status_sub.seen]
        if s is None:
            alive = node.alive()
            self.require(False, what, f"statuses seen {seen}; node alive={alive}\n{node.tail()}")
        return s.data

    def wait_map(self, map_sub, pred, timeout_s, node, what):
        m = map_sub.wait_for(pred, timeout_s)
        if m is None:
            seen = [(x.robot, x.generation, x.verdict) for x in map_sub.seen]
            self.require(False, what, f"maps seen {seen}; node alive={node.alive()}\n{node.tail()}")
        return m

    def serving_node(self, urdf_text, problem_file, name, ns="/harness", map_depth=10, extra_params=()):
        """Publish URDF latched, start a node, wait for 'serving' and the map; returns (node, status, map sub, map)."""
        d = self.dds
        desc = d.latched_writer("/robot_description", M.String)
        desc.write(M.String(data=urdf_text))
        node = Node(self, name=name, ns=ns, problem_file=problem_file, extra_params=extra_params)
        status = d.sub(node.fqn + "/status", M.String)
        maps = d.sub(node.fqn + "/flat_output_map", M.FlatOutputMap, depth=map_depth)
        self.wait_status(status, lambda s: s.startswith("serving"), 30, node, f"{node.fqn} status reaches 'serving ...'")
        m = self.wait_map(maps, lambda m: True, 10, node, f"{node.fqn} publishes a map")
        return node, desc, status, maps, m

    def clients(self, node):
        d = self.dds
        tfo = d.client(node.fqn + "/to_flat_output", "ToFlatOutput")
        lift = d.client(node.fqn + "/lift_trajectory", "LiftTrajectory")
        self.require(tfo.wait_matched(15), f"{node.fqn}/to_flat_output request writer and reply reader matched",
                     f"{tfo.describe()}\n{node.tail()}")
        self.require(lift.wait_matched(15), f"{node.fqn}/lift_trajectory request writer and reply reader matched",
                     f"{lift.describe()}\n{node.tail()}")
        return tfo, lift

    def call(self, client, req, what, timeout_s=10.0):
        t0 = time.perf_counter()
        r = client.call(req, timeout_s)
        dt = time.perf_counter() - t0
        if r is None:
            alive = [n.alive() for n in self.nodes]
            self.require(False, f"{what}: a reply within {timeout_s} s", f"no reply (node alive={alive})\n" + "\n".join(n.tail() for n in self.nodes))
        return r, dt


# --------------------------------------------------------------------------------------------------
# Requests and their CLI equivalents

AM = "robots/planar_aerial_manipulator"
ROCKET = "robots/planar_rocket"
CARTPOLE = "robots/cartpole"


def heavy_am_urdf(text):
    """A second, different aerial manipulator: heavier, longer arm, another robot name."""
    t = text.replace('<robot name="planar_aerial_manipulator">', '<robot name="planar_aerial_manipulator_heavy">')
    t = t.replace('<mass value="0.3"/>', '<mass value="0.6"/>')
    t = t.replace('<origin xyz="0 0 -0.25" rpy="0 0 0"/>', '<origin xyz="0 0 -0.35" rpy="0 0 0"/>')
    assert t.count("planar_aerial_manipulator_heavy") == 1 and '<mass value="0.6"/>' in t and "-0.35" in t, "URDF edit failed"
    return t


def random_configs(rng, kind, n):
    """(ROS JointStates, base Poses, eval JSON lines)."""
    confs, poses, lines = [], [], []
    for _ in range(n):
        if kind == "am":
            psi = rng.uniform(-math.pi, math.pi)
            x, z, a = rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi)
            q = qy(a)
            js = M.JointState(name=["arm_joint"], position=[psi])
            pose = M.Pose(position=M.Point(x=x, y=0.0, z=z), orientation=q)
            confs.append(js)
            poses.append(pose)
            lines.append({"base": {"position": [x, 0.0, z], "orientation": [q.x, q.y, q.z, q.w]}, "joints": {"arm_joint": psi}})
        elif kind == "rocket":
            j = {"base_x": rng.uniform(-5, 5), "base_z": rng.uniform(-5, 5), "base_pitch": rng.uniform(-math.pi, math.pi)}
            names = list(j)
            rng.shuffle(names)  # any order: by name
            confs.append(M.JointState(name=names, position=[j[k] for k in names]))
            lines.append({"joints": j})
        else:
            raise ValueError(kind)
    return confs, poses, lines


def poses_match(poses, ref, tol):
    if len(poses) != len(ref):
        return False
    for p, r in zip(poses, ref):
        pos = [p.position.x, p.position.y, p.position.z]
        q = [p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
        if "error" in r or not (all(close(a, b, tol) for a, b in zip(pos, r["position"])) and quat_close(q, r["orientation"], tol)):
            return False
    return True


def compare_poses(h, what, poses, ref, tol):
    h.require(len(poses) == len(ref), f"{what}: one flat output per configuration", f"{len(poses)} vs {len(ref)}")
    worst, bad = 0.0, []
    for i, (p, r) in enumerate(zip(poses, ref)):
        if "error" in r:
            raise Failed(f"geoflat eval refused configuration {i}: {r['error']}")
        pos = [p.position.x, p.position.y, p.position.z]
        q = [p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
        e = max(abs(a - b) for a, b in zip(pos, r["position"]))
        eq = min(max(abs(a - b) for a, b in zip(q, r["orientation"])), max(abs(-a - b) for a, b in zip(q, r["orientation"])))
        worst = max(worst, e, eq)
        if not (all(close(a, b, tol) for a, b in zip(pos, r["position"])) and quat_close(q, r["orientation"], tol)):
            bad.append(f"#{i}: node {pos} {q} vs eval {r['position']} {r['orientation']}")
    return h.check(not bad, f"{what}: flat outputs agree with `geoflat eval` to {tol:g}",
                   f"worst |diff| {worst:.3g}; " + "; ".join(bad[:3]) + (f" (+{len(bad) - 3} more)" if len(bad) > 3 else "")), worst


def smooth_plan(n, kind, dt=0.02, with_derivs=True):
    """ROS request pieces for a smooth flat-output curve: (points, jerks, snaps)."""
    pts, jerks, snaps = [], [], []
    for k in range(n):
        ns = 20_000_000 * k if dt == 0.02 else int(round(dt * k * 1e9))
        t = ns // 1_000_000_000 + (ns % 1_000_000_000) * 1e-9
        # x = 0.5 t + 0.1 sin(2t + 0.5), z = 1 + 0.05 cos 3t, angle = 0.2 sin t (SE2 only). The phase keeps
        # the horizontal acceleration nonzero at t = 0 (at exactly 0 the rocket's flipped root sits on
        # the seam of S^1 and `geoflat lift` does not find it: a library matter, not the node's).
        u = 2 * t + 0.5
        x = [0.5 * t + 0.1 * math.sin(u), 0.5 + 0.2 * math.cos(u), -0.4 * math.sin(u), -0.8 * math.cos(u), 1.6 * math.sin(u)]
        z = [1 + 0.05 * math.cos(3 * t), -0.15 * math.sin(3 * t), -0.45 * math.cos(3 * t), 1.35 * math.sin(3 * t), 4.05 * math.cos(3 * t)]
        a = [0.2 * math.sin(t), 0.2 * math.cos(t), -0.2 * math.sin(t), -0.2 * math.cos(t), 0.2 * math.sin(t)] if kind == "SE2" else [0.0] * 5
        tw = [M.Twist(linear=M.Vector3(x=x[i], y=0.0, z=z[i]), angular=M.Vector3(x=0.0, y=a[i], z=0.0)) for i in range(5)]
        p = M.MultiDOFJointTrajectoryPoint(
            transforms=[M.Transform(translation=M.Vector3(x=x[0], y=0.0, z=z[0]), rotation=qy(a[0]) if kind == "SE2" else M.Quaternion())],
            velocities=[tw[1]] if with_derivs else [],
            accelerations=[tw[2]] if with_derivs else [],
            time_from_start=M.Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
        )
        pts.append(p)
        if with_derivs:
            jerks.append(tw[3])
            snaps.append(tw[4])
    return pts, jerks, snaps


def free_fall_plan(n, dt_ns=20_000_000):
    """The flat output falling freely (acceleration -g): no force to orient the robot."""
    pts, jerks, snaps = [], [], []
    zero = M.Twist(linear=M.Vector3(x=0.0, y=0.0, z=0.0), angular=M.Vector3(x=0.0, y=0.0, z=0.0))
    for k in range(n):
        t = k * dt_ns * 1e-9
        pts.append(M.MultiDOFJointTrajectoryPoint(
            transforms=[M.Transform(translation=M.Vector3(x=0.1 * t, y=0.0, z=1.0 - 4.905 * t * t), rotation=M.Quaternion())],
            velocities=[M.Twist(linear=M.Vector3(x=0.1, y=0.0, z=-9.81 * t), angular=M.Vector3(x=0.0, y=0.0, z=0.0))],
            accelerations=[M.Twist(linear=M.Vector3(x=0.0, y=0.0, z=-9.81), angular=M.Vector3(x=0.0, y=0.0, z=0.0))],
            time_from_start=M.Duration(sec=0, nanosec=k * dt_ns)))
        jerks.append(zero)
        snaps.append(zero)
    return pts, jerks, snaps


def lift_request(points, jerks=(), snaps=(), seed=None):
    return M.LiftTrajectory_Request(
        trajectory=M.MultiDOFJointTrajectory(header=M.Header(frame_id="world"), joint_names=["flat_output"], points=list(points)),
        jerks=list(jerks), snaps=list(snaps),
        seed=M.JointState(name=list(seed), position=list(seed.values())) if seed else M.JointState(),
    )


def lift_request_json(req, group):
    """The `geoflat lift` stdin equivalent of a LiftTrajectory request (NaN -> null, as the CLI
    reads non-finite numbers)."""
    f = finite_or_none

    def vec(tw):
        v = [f(tw.linear.x), f(tw.linear.z)]
        return v + [f(tw.angular.y)] if group == "SE2" else v

    samples = []
    for i, p in enumerate(req.trajectory.points):
        s = {"t": f(p.time_from_start.sec + p.time_from_start.nanosec * 1e-9)}
        if p.transforms:
            tr = p.transforms[0]
            s["pose"] = {"position": [f(tr.translation.x), f(tr.translation.y), f(tr.translation.z)],
                         "orientation": [f(tr.rotation.x), f(tr.rotation.y), f(tr.rotation.z), f(tr.rotation.w)]}
        if p.velocities:
            s["velocity"] = vec(p.velocities[0])
        if p.accelerations:
            s["acceleration"] = vec(p.accelerations[0])
        if len(req.jerks) == len(req.trajectory.points):
            s["jerk"] = vec(req.jerks[i])
        if len(req.snaps) == len(req.trajectory.points):
            s["snap"] = vec(req.snaps[i])
        samples.append(s)
    seed = dict(zip(req.seed.name, req.seed.position)) if req.seed.name else None
    return {"samples": samples}, seed


def input_names_of(problem):
    names = []
    for a in problem["actuators"]:
        if "force" in a:
            k = len(a["force"]["directions"])
        elif "torque" in a:
            k = len(a["torque"]["axes"])
        else:
            k = 1
        names += [f"{a['name']}[{i}]" for i in range(k)]
    return names


def compare_lift(h, what, resp, req, cli_out, mapd, tol=1e-9):
    """Node LiftTrajectory response vs `geoflat lift` output. Returns the worst difference."""
    n = len(req.trajectory.points)
    samples = cli_out["samples"]
    free_flyer = mapd["problem"]["base"] == {"free_flyer": "planar"} or "free_flyer" in mapd["problem"]["base"]
    spatial = mapd["problem"]["base"] == {"free_flyer": "spatial"}
    h.require(resp.success, f"{what}: success", f"message {resp.message!r}")
    h.check(resp.robot == mapd["robot"], f"{what}: robot names the map", f"{resp.robot!r} vs {mapd['robot']!r}")
    h.check(resp.generation >= 1, f"{what}: generation >= 1", f"{resp.generation}")
    exp_inputs = input_names_of(mapd["problem"])
    h.check(list(resp.input_names) == exp_inputs, f"{what}: input_names in the problem's actuator order", f"{list(resp.input_names)} vs {exp_inputs}")
    h.require(len(resp.points) == n and len(resp.joint_trajectory.points) == n,
              f"{what}: one LiftPoint and one joint trajectory point per request point",
              f"points {len(resp.points)}, joint_trajectory.points {len(resp.joint_trajectory.points)}, request {n}")
    if free_flyer:
        h.require(len(resp.base_trajectory.points) == n, f"{what}: free-flyer base_trajectory has one point per request point",
                  f"{len(resp.base_trajectory.points)} vs {n}")
    else:
        h.check(len(resp.base_trajectory.points) == 0, f"{what}: joint base: base_trajectory empty", f"{len(resp.base_trajectory.points)} points")
    ok_sample = next((s for s in samples if s.get("ok") and "joints" in s), None)
    if ok_sample is not None:
        exp_joints = set(ok_sample["joints"])
        h.check(set(resp.joint_trajectory.joint_names) == exp_joints and len(resp.joint_trajectory.joint_names) == len(exp_joints),
                f"{what}: joint_trajectory.joint_names are the lifted joints", f"{list(resp.joint_trajectory.joint_names)} vs {sorted(exp_joints)}")
    names = list(resp.joint_trajectory.joint_names)
    worst = 0.0
    bad = []

    def cmp(label, a, b):
        nonlocal worst
        if b is None:
            return
        if a is None or not close(a, b, tol):
            bad.append(f"{label}: node {a!r} vs cli {b!r}")
        else:
            worst = max(worst, abs(a - b))

    for i, (s, lp, jp) in enumerate(zip(samples, resp.points, resp.joint_trajectory.points)):
        rq = req.trajectory.points[i].time_from_start
        if (jp.time_from_start.sec, jp.time_from_start.nanosec) != (rq.sec, rq.nanosec):
            bad.append(f"#{i} time_from_start {jp.time_from_start} vs request {rq}")
        if "error" in s:
            if lp.ok or not lp.message:
                bad.append(f"#{i}: cli error {s['error']!r}, node ok={lp.ok} message={lp.message!r}")
            if jp.positions or jp.velocities or jp.accelerations:
                bad.append(f"#{i}: not lifted but joint point has data ({len(jp.positions)} positions)")
            continue
        if lp.ok != s["ok"]:
            bad.append(f"#{i}: ok node {lp.ok} vs cli {s['ok']} (node message {lp.message!r}, cli {s.get('message')!r})")
        if not lp.ok and not lp.message:
            bad.append(f"#{i}: ok=false without a message")
        for field, arr in (("joints", jp.positions), ("joint_velocities", jp.velocities), ("joint_accelerations", jp.accelerations)):
            if len(arr) != len(names):
                bad.append(f"#{i} {field}: {len(arr)} values for {len(names)} joint names")
                continue
            for nm, v in zip(names, arr):
                cmp(f"#{i} {field}[{nm}]", v, s.get(field, {}).get(nm))
        flat_in = {}
        for k, vs in s.get("inputs", {}).items():
            for j, v in enumerate(vs):
                flat_in[f"{k}[{j}]"] = v
        if s.get("inputs") is not None:
            if len(lp.inputs) != len(resp.input_names):
                bad.append(f"#{i} inputs: {len(lp.inputs)} values for {len(resp.input_names)} names")
            else:
                for nm, v in zip(resp.input_names, lp.inputs):
                    cmp(f"#{i} input {nm}", v, flat_in.get(nm))
        for k in ("residual", "regularity", "input_residual"):
            cmp(f"#{i} {k}", getattr(lp, k), s.get(k))
        if free_flyer:
            bp = resp.base_trajectory.points[i]
            if not bp.transforms or not bp.velocities or not bp.accelerations:
                bad.append(f"#{i} base point: transforms {len(bp.transforms)}, velocities {len(bp.velocities)}, accelerations {len(bp.accelerations)}")
                continue
            tr = bp.transforms[0]
            for lab, a, b in zip("xyz", (tr.translation.x, tr.translation.y, tr.translation.z), s["base"]["position"]):
                cmp(f"#{i} base.position.{lab}", a, b)
            q = [tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w]
            if not quat_close(q, s["base"]["orientation"], tol):
                bad.append(f"#{i} base.orientation node {q} vs cli {s['base']['orientation']}")
            if spatial:
                # the CLI gives the body twist (v, w) and its rate; the service the world frame:
                # R v, R w, R (dv + w x v), R dw
                R = quat_matrix(s["base"]["orientation"])
                v, w = s["base_velocity"][:3], s["base_velocity"][3:]
                dv, dw = s["base_acceleration"][:3], s["base_acceleration"][3:]
                world = {"base_velocity": (mat_vec(R, v), mat_vec(R, w)),
                         "base_acceleration": (mat_vec(R, [a + b for a, b in zip(dv, cross(w, v))]), mat_vec(R, dw))}
                for lab, tw in (("base_velocity", bp.velocities[0]), ("base_acceleration", bp.accelerations[0])):
                    lin, ang = world[lab]
                    for c, (a, b) in enumerate(zip((tw.linear.x, tw.linear.y, tw.linear.z), lin)):
                        cmp(f"#{i} {lab}.linear[{c}] (world)", a, b)
                    for c, (a, b) in enumerate(zip((tw.angular.x, tw.angular.y, tw.angular.z), ang)):
                        cmp(f"#{i} {lab}.angular[{c}] (world)", a, b)
            else:
                for lab, tw, ref in (("base_velocity", bp.velocities[0], s["base_velocity"]), ("base_acceleration", bp.accelerations[0], s["base_acceleration"])):
                    cmp(f"#{i} {lab}.x", tw.linear.x, ref[0])
                    cmp(f"#{i} {lab}.z", tw.linear.z, ref[1])
                    cmp(f"#{i} {lab}.pitch", tw.angular.y, ref[2])
            if (bp.time_from_start.sec, bp.time_from_start.nanosec) != (rq.sec, rq.nanosec):
                bad.append(f"#{i} base time_from_start {bp.time_from_start} vs request {rq}")
    h.check(not bad, f"{what}: agrees with `geoflat lift` to {tol:g} (positions, velocities, accelerations, inputs, ok, diagnostics"
            + (", base trajectory)" if free_flyer else ")"),
            f"worst |diff| {worst:.3g}; {len(bad)} mismatches: " + "; ".join(bad[:4]))
    return worst


# ---- 3-D helpers (quaternions x, y, z, w)

def quat_matrix(q):
    x, y, z, w = q
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]


def mat_vec(R, v):
    return [sum(R[i][j] * v[j] for j in range(3)) for i in range(3)]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return [aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz]


def hover_yaw_plan(p0, q0, n, dt_ns=20_000_000):
    """A feasible 3-D flat-output plan: the flat output of a level hover (p0, q0) moved along a
    smooth 3-D curve (0.03-0.05 m sines) and turned about world z by 0.2 sin(0.7 t), every world
    derivative exact: (LiftTrajectory points, jerks, snaps, `geoflat lift` 3-D samples)."""
    w, amp, ph = (1.1, 0.9, 1.3), (0.05, 0.04, 0.03), (0.0, 0.3, 0.6)
    pts, jerks, snaps, samples = [], [], [], []
    for k in range(n):
        ns = dt_ns * k
        t = ns * 1e-9
        pos = []
        for d in range(5):
            v = []
            for i in range(3):
                sn, cs = math.sin(w[i] * t + ph[i]), math.cos(w[i] * t + ph[i])
                v.append(p0[i] + amp[i] * (sn - math.sin(ph[i])) if d == 0 else amp[i] * w[i] ** d * (sn, cs, -sn, -cs)[d % 4])
            pos.append(v)
        sn, cs = math.sin(0.7 * t), math.cos(0.7 * t)
        th = [0.2 * 0.7 ** d * (sn, cs, -sn, -cs)[d % 4] for d in range(5)]
        q = quat_mul([0.0, 0.0, math.sin(th[0] / 2), math.cos(th[0] / 2)], q0)
        ang = [[0.0, 0.0, th[d + 1]] for d in range(4)]

        def tw(d):
            return M.Twist(linear=M.Vector3(x=pos[d][0], y=pos[d][1], z=pos[d][2]), angular=M.Vector3(x=ang[d - 1][0], y=ang[d - 1][1], z=ang[d - 1][2]))

        pts.append(M.MultiDOFJointTrajectoryPoint(
            transforms=[M.Transform(translation=M.Vector3(x=pos[0][0], y=pos[0][1], z=pos[0][2]), rotation=M.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))],
            velocities=[tw(1)], accelerations=[tw(2)], time_from_start=M.Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)))
        jerks.append(tw(3))
        snaps.append(tw(4))
        samples.append({"t": t, "pose": {"position": pos[0], "orientation": q}, "velocity": pos[1], "acceleration": pos[2], "jerk": pos[3],
                        "snap": pos[4], "angular_velocity": ang[0], "angular_acceleration": ang[1], "angular_jerk": ang[2], "angular_snap": ang[3]})
    return pts, jerks, snaps, samples


def random_spatial_configs(rng, n):
    """(ROS JointStates, base Poses, eval JSON lines) of the spatial aerial manipulator: any
    attitude, the tilt inside [0.2, pi - 0.2]."""
    confs, poses, lines = [], [], []
    for _ in range(n):
        axis = [rng.uniform(-1, 1) for _ in range(3)]
        norm = math.sqrt(sum(a * a for a in axis)) or 1.0
        ang = rng.uniform(0, 2.5)
        q = [a / norm * math.sin(ang / 2) for a in axis] + [math.cos(ang / 2)]
        p = [rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(0, 3)]
        pan, tilt = rng.uniform(-math.pi, math.pi), rng.uniform(0.3, math.pi - 0.3)
        confs.append(M.JointState(name=["tilt_joint", "pan_joint"], position=[tilt, pan]))
        poses.append(M.Pose(position=M.Point(x=p[0], y=p[1], z=p[2]), orientation=M.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])))
        lines.append({"base": {"position": p, "orientation": q}, "joints": {"pan_joint": pan, "tilt_joint": tilt}})
    return confs, poses, lines


def map_group_name(mapd):
    return {"Se2": "SE2", "Translation2": "R2", "Translation1": "R1"}.get(mapd["group"]["kind"], mapd["group"]["kind"])


def check_map_shape_fields(h, m, mapd):
    """The map message's shape, winding and singular-set fields against map_json."""
    sec = mapd["section"]
    joints = mapd.get("shape_joints") or [mapd["shape_joint"]]
    h.check(m.shape_dimension == len(joints) and list(m.shape_joints) == joints, "shape_dimension and shape_joints match map_json",
            f"{m.shape_dimension} {list(m.shape_joints)} vs {joints}")
    w = sec.get("winding")
    # a number (d = 1) or a list of turns about +y, or {turns, axis} for another axis
    turns, axis = (w["turns"], w["axis"]) if isinstance(w, dict) else ([w] if isinstance(w, int) else list(w), [0.0, 1.0, 0.0])
    h.check(m.reference_link == sec.get("reference_link") and list(m.winding_turns) == turns and len(turns) == len(joints),
            "reference_link and winding_turns match map_json", f"{m.reference_link!r}/{list(m.winding_turns)} vs {sec.get('reference_link')!r}/{w}")
    h.check(list(m.winding_axis) == list(axis), "winding_axis matches map_json (+y when it writes no axis)", f"{list(m.winding_axis)} vs {w}")
    ss = sec["verdict"].get("singular_set")
    if ss is None:
        h.check(m.singular_fraction == 0.0 and len(m.singular_points) == 0 and math.isnan(m.singular_min_regularity_elsewhere)
                and math.isnan(m.singular_median_regularity_elsewhere), "no singular set: fraction 0, no points, NaN regularities",
                f"{m.singular_fraction}, {len(m.singular_points)} values, {m.singular_min_regularity_elsewhere}, {m.singular_median_regularity_elsewhere}")
    else:
        pts = [x for p in ss["points"] for x in (p if isinstance(p, list) else [p])]
        h.check(m.singular_fraction == ss["fraction"] and list(m.singular_points) == pts and len(pts) % len(joints) == 0
                and m.singular_min_regularity_elsewhere == ss["min_regularity_elsewhere"]
                and m.singular_median_regularity_elsewhere == ss["median_regularity_elsewhere"],
                "the singular set matches map_json (points flattened, shape_dimension values each)",
                f"{m.singular_fraction} vs {ss['fraction']}; {len(m.singular_points)} vs {len(pts)} values")


# --------------------------------------------------------------------------------------------------
# Scenarios


def scenario_a(h):
    """robot_description latched before the node starts; late-joining map subscriber; status."""
    d = h.open()
    urdf = h.read(AM + ".urdf")
    desc = d.latched_writer("/robot_description", M.String)
    desc.write(M.String(data=urdf))
    time.sleep(0.3)
    h.info("robot_description written (latched); starting the node with default name and namespace")
    node = Node(h, remap=False, problem_file=h.path(AM + ".yaml"))
    h.check(node.fqn == "/geoflat", "default node name", node.fqn)
    status = d.sub("/geoflat/status", M.String)
    st = h.wait_status(status, lambda s: s.startswith("serving"), 30, node, "status reaches 'serving ...'")
    h.check(True, "status says serving", repr(st))
    h.info(f"statuses seen: {[m.data for m in status.seen]}")
    time.sleep(0.5)
    h.info("subscribing to /geoflat/flat_output_map after it was published")
    t0 = time.monotonic()
    maps = d.sub("/geoflat/flat_output_map", M.FlatOutputMap)
    m = h.wait_map(maps, lambda m: True, 10, node, "late subscriber receives the latched map")
    h.check(True, "late subscriber receives the latched map", f"after {1000 * (time.monotonic() - t0):.0f} ms")
    h.check(m.verdict == "flat", "verdict flat", repr(m.verdict))
    try:
        mapd = json.loads(m.map_json)
        h.check(True, "map_json parses")
    except Exception as e:  # noqa: BLE001
        h.require(False, "map_json parses", f"{e}: {m.map_json[:200]!r}")
    h.check(m.generation >= 1, "generation >= 1", str(m.generation))
    h.check(m.generation == 1, "first map has generation 1", str(m.generation))
    h.check(m.robot == "planar_aerial_manipulator" == mapd.get("robot"), "robot name", f"{m.robot!r}, map_json {mapd.get('robot')!r}")
    h.check(m.header.frame_id == "world", "header.frame_id is the world frame", repr(m.header.frame_id))
    h.check(m.header.stamp.sec > 1_600_000_000, "header.stamp is a wall-clock time", f"{m.header.stamp}")
    sec = mapd.get("section", {})
    v = sec.get("verdict", {})
    h.check(m.verdict == v.get("verdict") and m.reason == v.get("reason"), "verdict/reason match map_json", f"{m.verdict!r}/{m.reason!r} vs {v.get('verdict')!r}/{v.get('reason')!r}")
    for k in ("constraint_residual", "cost", "min_regularity"):
        h.check(getattr(m, k) == v.get(k), f"{k} matches map_json", f"{getattr(m, k)!r} vs {v.get(k)!r}")
    est = sec.get("error_estimate") or {}
    h.check(m.error_estimate_position == est.get("position") and m.error_estimate_angle == est.get("angle"), "error estimate matches map_json", f"{m.error_estimate_position!r}, {m.error_estimate_angle!r} vs {est}")
    h.check(0.0 < m.error_estimate_position < 1e-4 and 0.0 <= m.error_estimate_angle < 1.0, "error estimate is present and small", f"{m.error_estimate_position!r} m, {m.error_estimate_angle!r} rad")
    h.check(m.group == map_group_name(mapd) == "SE2", "group", f"{m.group!r} (map_json {mapd['group']})")
    h.check(list(m.shape_joints) == [mapd["shape_joint"]], "shape_joints", f"{list(m.shape_joints)} vs {mapd['shape_joint']!r}")
    h.check(list(m.coordinates) == mapd["coordinates"], "coordinates in model order", f"{list(m.coordinates)} vs {mapd['coordinates']}")
    check_map_shape_fields(h, m, mapd)
    h.check(m.elements == sec.get("mesh", {}).get("elements"), "elements match map_json", f"{m.elements} vs {sec.get('mesh')}")
    h.check(list(m.coefficients) == sec.get("coefficients"), "coefficients match map_json", f"{len(m.coefficients)} vs {len(sec.get('coefficients', []))}")
    # The map the node serves must be the one `geoflat solve` finds for the same inputs.
    code, out, err = h.cli(["solve", h.path(AM + ".urdf"), h.path(AM + ".yaml"), "-q", "--out", os.path.join(h.tmp, "a_solve.json")], "")
    if code == 0:
        with open(os.path.join(h.tmp, "a_solve.json")) as f:
            ref = json.load(f)
        same = ref["section"]["coefficients"] == sec.get("coefficients") and ref["section"]["reference_link"] == sec.get("reference_link")
        h.check(same, "served section equals `geoflat solve` of the same URDF and problem",
                f"reference {ref['section']['reference_link']} vs {sec.get('reference_link')}")
    else:
        h.check(False, "`geoflat solve` runs", err)
    # Only one robot_description subscriber: the node (the harness's own map reader is not one).
    h.check(node.alive(), "node still running")


def scenario_b(h):
    """100-configuration ToFlatOutput batches agree with `geoflat eval`."""
    rng = random.Random(20240601)
    for robot, kind in ((AM, "am"), (ROCKET, "rocket")):
        h.open()
        node, desc, status, maps, m = h.serving_node(h.read(robot + ".urdf"), h.path(robot + ".yaml"), f"gf_b_{kind}")
        tfo, _ = h.clients(node)
        for rep in range(3):
            confs, poses, lines = random_configs(rng, kind, 100)
            ref = h.cli_eval(m.map_json, lines)
            r, dt = h.call(tfo, M.ToFlatOutput_Request(configurations=confs, base_poses=poses), f"{kind} batch {rep}")
            h.require(r.success, f"{kind} batch {rep}: success", repr(r.message))
            h.check(r.robot == m.robot and r.generation == m.generation, f"{kind} batch {rep}: robot/generation name the map",
                    f"{r.robot!r}/{r.generation} vs {m.robot!r}/{m.generation}")
            h.check(r.frame_id == "world", f"{kind} batch {rep}: frame_id world", repr(r.frame_id))
            _, worst = compare_poses(h, f"{kind} batch {rep} ({dt * 1000:.1f} ms)", r.flat_outputs, ref, 1e-12)
            if kind == "rocket":
                h.check(all((p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w) == (0.0, 0.0, 0.0, 1.0) for p in r.flat_outputs),
                        f"{kind} batch {rep}: identity orientation for a translation group")
            h.check(all(p.position.y == 0.0 for p in r.flat_outputs), f"{kind} batch {rep}: flat outputs in the x-z plane (y = 0)")
        # Two clients (two participants) calling at once: each gets the answers to its own requests.
        # Both keep all replies: every client's reply reader receives every client's replies (one
        # reply topic per service; rmw_fastrtps's servers send them to all readers too), so with
        # rclpy's default keep-last-10 a client whose executor stalls while the other makes ~10
        # calls loses its own reply from its history (seen once in CI under load): a property of
        # ROS 2 clients sharing a reply topic, not of the node (see scenario_mixed).
        other = h.transport.open()
        try:
            c1 = h.dds.client(node.fqn + "/to_flat_output", "ToFlatOutput", depth=0)
            c2 = other.client(node.fqn + "/to_flat_output", "ToFlatOutput", depth=0)
            h.require(c1.wait_matched(15), f"{kind}: a keep-all client matched", c1.describe())
            h.require(c2.wait_matched(15), f"{kind}: a second client matched", c2.describe())
            batches = [random_configs(rng, kind, 10) for _ in range(2)]
            refs = [h.cli_eval(m.map_json, b[2]) for b in batches]
            reqs = [M.ToFlatOutput_Request(configurations=b[0], base_poses=b[1]) for b in batches]
            results = [[], []]

            def caller(i, c):
                for _ in range(30):
                    results[i].append(c.call(reqs[i], 10.0))

            ths = [threading.Thread(target=caller, args=(i, c)) for i, c in enumerate((c1, c2))]
            for t in ths:
                t.start()
            for t in ths:
                t.join(60)
            bad = [(i, k, "no reply" if r is None else "failed: " + r.message if not r.success else "wrong poses")
                   for i in range(2) for k, r in enumerate(results[i])
                   if r is None or not r.success or not poses_match(r.flat_outputs, refs[i], 1e-12)]
            h.check(len(results[0]) == len(results[1]) == 30 and not bad, f"{kind}: two clients at once each get their own answers",
                    f"{len(results[0])}/{len(results[1])} answers; wrong: {bad[:5]}")
            h.info(f"replies each client ignored as the other's: {getattr(c1, 'foreign', '?')}, {getattr(c2, 'foreign', '?')}")
        finally:
            other.close()
        # An empty batch is a valid request with an empty answer.
        r, _ = h.call(tfo, M.ToFlatOutput_Request(), f"{kind} empty batch")
        h.check(r.success and len(r.flat_outputs) == 0, f"{kind} empty batch: success with no flat outputs", f"success={r.success} message={r.message!r} n={len(r.flat_outputs)}")
        h.teardown()


def scenario_c(h):
    """LiftTrajectory agrees with `geoflat lift`."""
    for robot, kind in ((AM, "SE2"), (ROCKET, "R2")):
        h.open()
        node, desc, status, maps, m = h.serving_node(h.read(robot + ".urdf"), h.path(robot + ".yaml"), f"gf_c_{kind.lower()}")
        mapd = json.loads(m.map_json)
        _, lift = h.clients(node)
        shape = mapd["shape_joint"]
        cases = [
            ("derivatives given, seeded", smooth_plan(50, kind, with_derivs=True), {shape: 0.0}),
            ("timed poses only (spline)", smooth_plan(50, kind, with_derivs=False), None),
        ]
        if kind == "R2":
            cases.append(("derivatives given, other branch seed", smooth_plan(50, kind, with_derivs=True), {shape: 3.0}))
        else:
            cases.append(("free fall (near-singular: ok=false, lifted anyway)", free_fall_plan(10), {shape: 0.0}))
        first_shape = {}
        for label, (pts, jerks, snaps), seed in cases:
            req = lift_request(pts, jerks, snaps, seed)
            rq_json, seed_json = lift_request_json(req, kind)
            code, out, err = h.cli_lift(m.map_json, rq_json, seed_json)
            h.require(code == 0, f"{kind} {label}: `geoflat lift` runs", err)
            r, dt = h.call(lift, req, f"{kind} {label}")
            n_ok = sum(1 for p in r.points if p.ok)
            compare_lift(h, f"{kind} {label} ({dt * 1000:.1f} ms, {n_ok}/{len(r.points)} ok)", r, req, out, mapd)
            if label.startswith("free fall"):
                h.check(n_ok == 0 and all(p.message for p in r.points), f"{kind} {label}: every point flagged with a message",
                        f"{n_ok} ok; messages {[p.message for p in r.points][:2]}")
            else:
                h.check(n_ok == len(pts) == sum(1 for s in out["samples"] if s.get("ok")), f"{kind} {label}: every point lifted",
                        f"node {n_ok}, cli {sum(1 for s in out['samples'] if s.get('ok'))} of {len(pts)}")
            names = list(r.joint_trajectory.joint_names)
            if shape in names and r.joint_trajectory.points and r.joint_trajectory.points[0].positions:
                first_shape[label] = r.joint_trajectory.points[0].positions[names.index(shape)]
        if kind == "R2":
            a, b = first_shape.get("derivatives given, seeded"), first_shape.get("derivatives given, other branch seed")
            h.check(a is not None and b is not None and abs(a - b) > 1.0, "R2: the seed picks the other branch (the rocket upside down)",
                    f"{shape} at the first point: seed 0 -> {a}, seed 3 -> {b}")
        h.teardown()


SPATIAL = "robots/spatial_aerial_manipulator_tilt_limited"


def scenario_s(h):
    """A spatial robot (SE(3), S = S^1 x interval) at 4 elements: map fields, ToFlatOutput vs `geoflat eval`, LiftTrajectory vs `geoflat lift`."""
    h.open()
    node, desc, status, maps, m = h.serving_node(h.read(SPATIAL + ".urdf"), h.path(SPATIAL + ".yaml"), "gf_s", extra_params=["elements:=4"])
    mapd = json.loads(m.map_json)
    h.check(m.verdict == "flat" and m.group == "SE3" and m.elements == 4, "the tilt-limited robot: flat, SE3, 4 elements",
            f"{m.verdict!r} {m.group!r} {m.elements}")
    h.check(m.min_regularity >= 0.1 and m.min_regularity == mapd["section"]["verdict"]["min_regularity"], "min_regularity >= 0.1 and = map_json's",
            f"{m.min_regularity}")
    check_map_shape_fields(h, m, mapd)
    h.check(list(m.coordinates) == mapd["coordinates"] and list(m.coordinates[:7]) == [f"free_flyer_{c}" for c in ("x", "y", "z", "qx", "qy", "qz", "qw")],
            "coordinates: the floating base's 7, then the joints", f"{list(m.coordinates)}")
    tfo, lift = h.clients(node)

    # ToFlatOutput: any attitude, the full 3-D pose back
    rng = random.Random(20261215)
    confs, poses, lines = random_spatial_configs(rng, 40)
    ref = h.cli_eval(m.map_json, lines)
    r, dt = h.call(tfo, M.ToFlatOutput_Request(configurations=confs, base_poses=poses), "spatial batch")
    h.require(r.success, "spatial batch: success", repr(r.message))
    compare_poses(h, f"spatial batch ({dt * 1000:.1f} ms)", r.flat_outputs, ref, 1e-12)
    h.check(max(abs(p.position.y) for p in r.flat_outputs) > 0.1 and max(abs(p.orientation.x) for p in r.flat_outputs) > 0.1,
            "spatial batch: the flat outputs leave the x-z plane (y and qx not 0)")
    q = poses[0].orientation
    bad_q = M.Pose(position=poses[0].position, orientation=M.Quaternion(x=q.x, y=q.y, z=q.z, w=q.w * 1.01 + 0.01))
    expect_refusal(h, tfo, M.ToFlatOutput_Request(configurations=[confs[0], confs[1]], base_poses=[poses[1], bad_q]),
                   "spatial batch with a non-unit quaternion", must_contain=("configuration 1", "a unit quaternion is required"))
    expect_refusal(h, tfo, M.ToFlatOutput_Request(configurations=[confs[0]], base_poses=[M.Pose(position=M.Point(x=float("nan"), y=0.0, z=0.0))]),
                   "spatial batch with a NaN position", must_contain=("configuration 0", "not finite"))

    # LiftTrajectory: a hover with yaw and a 3-D wobble, every derivative given
    seed = {"pan_joint": 0.4, "tilt_joint": 1.2}
    y0 = h.cli_eval(m.map_json, [{"base": {"position": [0.0, 0.0, 1.0], "orientation": [0.0, 0.0, 0.0, 1.0]}, "joints": seed}])[0]
    pts, jerks, snaps, samples = hover_yaw_plan(y0["position"], y0["orientation"], 50)
    req = lift_request(pts, jerks, snaps, seed)
    code, out, err = h.cli_lift(m.map_json, {"samples": samples}, seed)
    h.require(code == 0 and out is not None, "`geoflat lift` lifts the 3-D plan", err)
    r, dt = h.call(lift, req, "spatial lift")
    n_ok = sum(1 for p in r.points if p.ok)
    compare_lift(h, f"spatial lift ({dt * 1000:.1f} ms, {n_ok}/{len(r.points)} ok)", r, req, out, mapd)
    h.check(n_ok == len(pts) == sum(1 for x in out["samples"] if x.get("ok")), "spatial lift: every point lifted", f"{n_ok} of {len(pts)}")
    h.check(list(r.joint_trajectory.joint_names) == ["pan_joint", "tilt_joint"] and list(r.base_trajectory.joint_names) == ["base_link"]
            and list(r.input_names) == ["thrust[0]", "body_torque[0]", "body_torque[1]", "body_torque[2]", "pan[0]", "tilt[0]"],
            "spatial lift: joint, base and input names", f"{list(r.joint_trajectory.joint_names)} {list(r.base_trajectory.joint_names)} {list(r.input_names)}")
    # round trip: the lifted configurations' flat outputs (geoflat eval) are the plan's poses
    back = []
    for bp, jp in zip(r.base_trajectory.points, r.joint_trajectory.points):
        tr = bp.transforms[0]
        back.append({"base": {"position": [tr.translation.x, tr.translation.y, tr.translation.z],
                              "orientation": [tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w]},
                     "joints": dict(zip(r.joint_trajectory.joint_names, jp.positions))})
    ev = h.cli_eval(m.map_json, back)
    plan = [M.Pose(position=M.Point(x=p.transforms[0].translation.x, y=p.transforms[0].translation.y, z=p.transforms[0].translation.z),
                   orientation=p.transforms[0].rotation) for p in pts]
    rt = [{"position": [p.position.x, p.position.y, p.position.z], "orientation": [p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]} for p in plan]
    compare_poses(h, "spatial lift round trip (lifted configurations through `geoflat eval` = the plan)", [M.Pose(position=M.Point(x=e["position"][0], y=e["position"][1], z=e["position"][2]),
                  orientation=M.Quaternion(x=e["orientation"][0], y=e["orientation"][1], z=e["orientation"][2], w=e["orientation"][3])) for e in ev], rt, 1e-9)
    # point-level problems flag their point with the reason; the others are lifted
    pts2, jerks2, snaps2, _ = hover_yaw_plan(y0["position"], y0["orientation"], 20)
    rq = pts2[4].transforms[0].rotation
    pts2[4].transforms[0].rotation = M.Quaternion(x=rq.x, y=rq.y, z=rq.z, w=rq.w * 1.2)
    pts2[8].velocities = []
    a8 = pts2[11].accelerations[0]
    pts2[11].accelerations = [M.Twist(linear=a8.linear, angular=M.Vector3(x=float("nan"), y=0.0, z=0.0))]
    r, _ = h.call(lift, lift_request(pts2, jerks2, snaps2, seed), "spatial lift with bad points")
    want = {4: "a unit quaternion is required", 8: "velocity is missing", 11: "acceleration is not finite"}
    got = {i: p.message for i, p in enumerate(r.points) if not p.ok}
    h.check(r.success and set(got) == set(want) and all(f"point {i}" in got[i] and want[i] in got[i] for i in want),
            "spatial lift: a non-unit quaternion, a missing velocity and a NaN angular acceleration flag their points only, with the reason",
            f"success={r.success} flagged {got}")
    h.check(node.alive(), "node still running")


def scenario_d(h):
    """Swap two aerial-manipulator URDFs while calls run: every answer is exactly one map's."""
    h.open()
    urdf_a = h.read(AM + ".urdf")
    urdf_b = heavy_am_urdf(urdf_a)
    # 32 elements (the node's `elements` parameter) make a solve take a few hundred ms: a window in
    # which the old map must keep answering
    node, desc, status, maps, m1 = h.serving_node(urdf_a, h.path(AM + ".yaml"), "gf_d", extra_params=["elements:=32"])
    h.info(f"map 1: {m1.elements} elements; {[x.data for x in status.seen][-1]}")
    tfo, _ = h.clients(node)
    rng = random.Random(7)
    confs, poses, lines = random_configs(rng, "am", 20)
    req = M.ToFlatOutput_Request(configurations=confs, base_poses=poses)
    answers = []
    errors = []
    stop = threading.Event()

    def caller():
        try:
            while not stop.is_set():
                r = tfo.call(req, 10.0)
                if r is None:
                    errors.append("no reply within 10 s")
                    return
                answers.append((time.monotonic(), r))
        except Exception as e:  # noqa: BLE001
            errors.append(repr(e))

    th = threading.Thread(target=caller, daemon=True)
    th.start()
    time.sleep(0.5)
    t_pub = time.monotonic()
    h.info(f"{len(answers)} answers before publishing robot B; publishing it")
    desc.write(M.String(data=urdf_b))
    m2 = maps.wait_for(lambda m: m.generation != m1.generation, 30)
    # keep calling a while after the new map is published
    end = time.monotonic() + 1.0
    while time.monotonic() < end and th.is_alive():
        time.sleep(0.05)
    stop.set()
    th.join(15)
    h.check(not errors, "continuous calls never time out", "; ".join(errors))
    h.require(m2 is not None, "a new map is published for robot B", f"maps {[(x.robot, x.generation) for x in maps.seen]}\n{node.tail()}")
    h.check(m2.generation == m1.generation + 1, "the new map's generation is the old one + 1", f"{m1.generation} -> {m2.generation}")
    h.check(m2.robot == "planar_aerial_manipulator_heavy", "the new map names robot B", repr(m2.robot))
    status.poll(0.3)
    last = status.seen[-1].data if status.seen else None
    h.check(last is not None and last.startswith("serving"), "status after the swap says serving", repr(last))
    h.info(f"statuses seen: {[x.data for x in status.seen]}")
    by_gen = {m1.generation: m1, m2.generation: m2}
    ref = {g: h.cli_eval(mm.map_json, lines) for g, mm in by_gen.items()}
    diff = max(abs(a - b) for ra, rb in zip(ref[m1.generation], ref[m2.generation]) for a, b in zip(ra["position"] + ra["orientation"], rb["position"] + rb["orientation"]))
    h.check(diff > 1e-3, "robots A and B have different flat outputs (the test can tell the maps apart)", f"max diff {diff:.3g}")
    n = len(answers)
    h.info(f"{n} answers in total, {sum(1 for _, r in answers if r.generation == m2.generation)} from the new map")
    h.check(n >= 20, "enough answers during the swap", str(n))
    bad_success = [(i, r.message) for i, (_, r) in enumerate(answers) if not r.success]
    h.check(not bad_success, "every answer during the swap succeeds (the old map serves until the new one is ready)", str(bad_success[:3]))
    t_new = next((t for t, r in answers if r.generation == m2.generation), None)
    old_during = sum(1 for t, r in answers if t_pub <= t and (t_new is None or t < t_new) and r.generation == m1.generation)
    h.info(f"{old_during} answers from the old map between publishing B and the first answer from B's map "
           f"({(t_new - t_pub) * 1000 if t_new else float('nan'):.0f} ms)")
    h.check(old_during > 0, "the old map answers while the new one is being solved", str(old_during))
    mixed, unknown, worst = [], [], 0.0
    for i, (t, r) in enumerate(answers):
        if not r.success:
            continue
        mm = by_gen.get(r.generation)
        if mm is None or mm.robot != r.robot:
            unknown.append(f"#{i}: robot {r.robot!r} generation {r.generation}")
            continue
        for p, e in zip(r.flat_outputs, ref[r.generation]):
            pos = [p.position.x, p.position.y, p.position.z]
            q = [p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
            if not (all(close(a, b, 1e-12) for a, b in zip(pos, e["position"])) and quat_close(q, e["orientation"], 1e-12)):
                mixed.append(f"#{i} (gen {r.generation}): {pos} vs {e['position']}")
                break
            worst = max(worst, max(abs(a - b) for a, b in zip(pos, e["position"])))
        if len(r.flat_outputs) != len(lines):
            mixed.append(f"#{i}: {len(r.flat_outputs)} outputs")
    h.check(not unknown, "every answer's robot/generation names a published map", "; ".join(unknown[:3]))
    h.check(not mixed, "every answer equals `geoflat eval` of the map it names (never a mix)", f"worst {worst:.3g}; " + "; ".join(mixed[:3]))
    gens = [r.generation for _, r in answers if r.success]
    h.check(gens == sorted(gens), "generations never go back", str(sorted(set(gens))))
    h.check(any(g == m1.generation for g in gens) and any(g == m2.generation for g in gens), "answers from both maps were seen", str(sorted(set(gens))))
    tail = gens[-5:]
    h.check(tail and all(g == m2.generation for g in tail), "answers after the swap carry the new generation", str(tail))
    # the swap back to robot A gives generation 3 and A's outputs again
    desc.write(M.String(data=urdf_a))
    m3 = maps.wait_for(lambda m: m.generation == m2.generation + 1, 30)
    h.require(m3 is not None, "publishing robot A again gives a third map", f"maps {[(x.robot, x.generation) for x in maps.seen]}")
    r = None
    end = time.monotonic() + 5
    while time.monotonic() < end:
        r = tfo.call(req, 10.0)
        if r is not None and r.generation == m3.generation:
            break
        time.sleep(0.05)
    h.check(r is not None and r.success and r.generation == m3.generation and r.robot == "planar_aerial_manipulator",
            "after the swap back answers carry generation 3 and robot A", f"{r and (r.success, r.robot, r.generation, r.message)}")
    if r is not None and r.success:
        compare_poses(h, "after the swap back", r.flat_outputs, ref[m1.generation], 1e-12)
    # URDFs that cannot be solved: status "failed: ...", the current map keeps serving
    for what, text in (("a malformed URDF", '<robot name="broken"><link name="base_link">'),
                       ("the cart-pole URDF (does not fit the aerial-manipulator problem)", h.read(CARTPOLE + ".urdf"))):
        n_status = len(status.seen)
        desc.write(M.String(data=text))
        st = status.wait_for(lambda x: any(y is x for y in status.seen[n_status:]) and x.data.startswith("failed"), 15)
        h.check(st is not None, f"{what}: status says 'failed: ...'", f"statuses after it: {[x.data for x in status.seen[n_status:]]}")
        r = tfo.call(req, 10.0)
        h.check(r is not None and r.success and r.generation == m3.generation and r.robot == "planar_aerial_manipulator",
                f"{what}: the previous map (generation {m3.generation}) keeps serving", f"{r and (r.success, r.robot, r.generation, r.message)}")
        if r is not None and r.success:
            compare_poses(h, f"{what}: answers", r.flat_outputs, ref[m1.generation], 1e-12)
        newer = [(x.robot, x.generation, x.verdict) for x in maps.poll(0.1)]
        h.check(not newer, f"{what}: no map is published for it", str(newer))
        h.check(node.alive(), f"{what}: the node is still running")
    # and a good URDF after the failures is served again
    desc.write(M.String(data=urdf_b))
    m4 = maps.wait_for(lambda m: m.generation > m3.generation, 30)
    h.check(m4 is not None and m4.robot == "planar_aerial_manipulator_heavy", "a good URDF after the failures gives a new map",
            f"{m4 and (m4.robot, m4.generation)}")
    if m4 is not None:
        h.check(m4.generation == m3.generation + 1, "failed URDFs do not use up generations", f"{m3.generation} -> {m4.generation}")
        # a late subscriber gets the current map only (depth 1), not the history
        # (Seen with RustDDS 0.15.1: a writer keeps acknowledged samples until its cache cleaning,
        # every 6 s, and replays all of them to a transient_local late joiner, whatever KeepLast says.)
        late_session = h.transport.open()  # a participant of its own, as a new process would be
        late = late_session.sub(node.fqn + "/flat_output_map", M.FlatOutputMap, depth=10)
        late_status = late_session.sub(node.fqn + "/status", M.String, depth=10)
        late.wait_for(lambda m: True, 10)
        late_status.wait_for(lambda m: True, 10)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            late.poll(0.05)
            late_status.poll(0.05)
        late_session.close()
        h.check([x.generation for x in late.seen] == [m4.generation], "a late subscriber receives only the current map (depth 1)",
                f"received {[(x.robot, x.generation) for x in late.seen]}")
        h.check(len(late_status.seen) == 1 and late_status.seen[0].data.startswith("serving"), "a late status subscriber receives only the current status (depth 1)",
                f"received {[x.data[:40] for x in late_status.seen]}")


def expect_refusal(h, client, req, what, must_contain=(), good=None):
    r, _ = h.call(client, req, what)
    h.check(not r.success and r.message.strip() != "", f"{what}: success=false with a message", f"success={r.success} message={r.message!r}")
    for s in must_contain:
        h.check(s in r.message, f"{what}: message names {s!r}", repr(r.message))
    if good is not None:
        g, _ = h.call(client, good, f"{what} (good request after it)")
        h.check(g.success, f"{what}: a good request still succeeds afterwards", repr(g.message))
    return r


def lift_point_error(h, client, req, what, idx, mapd, m, kind):
    """A bad point: either success=false with a message, or success with points[idx].ok=false and a
    message (and then everything else as `geoflat lift` has it)."""
    r, _ = h.call(client, req, what)
    if not r.success:
        h.check(r.message.strip() != "", f"{what}: refused with a message", repr(r.message))
        h.info(f"{what}: whole request refused: {r.message!r}")
    else:
        h.check(len(r.points) == len(req.trajectory.points) and not r.points[idx].ok and r.points[idx].message.strip() != "",
                f"{what}: point {idx} ok=false with a message",
                f"points {len(r.points)}; point {idx}: {r.points[idx].ok if idx < len(r.points) else None} {r.points[idx].message if idx < len(r.points) else ''!r}")
        rq_json, seed = lift_request_json(req, kind)
        code, out, err = h.cli_lift(m.map_json, rq_json, seed)
        if code == 0:
            compare_lift(h, f"{what} (the other points)", r, req, out, mapd)
        else:
            h.info(f"`geoflat lift` refuses the equivalent JSON: {err.strip()}")
    return r


def scenario_e(h):
    """Bad requests; no map yet; cart-pole (verdict none) with the node's own --urdf."""
    d = h.open()
    node = Node(h, name="gf_e", ns="/harness", problem_file=h.path(AM + ".yaml"))
    status = d.sub(node.fqn + "/status", M.String)
    maps = d.sub(node.fqn + "/flat_output_map", M.FlatOutputMap)
    st = h.wait_status(status, lambda s: s != "", 15, node, "a status before any robot_description")
    h.check(st.startswith("waiting for /robot_description"), "status: waiting for /robot_description", repr(st))
    tfo, lift = h.clients(node)
    rng = random.Random(3)
    confs, poses, lines = random_configs(rng, "am", 3)
    good = M.ToFlatOutput_Request(configurations=confs, base_poses=poses)
    pts, jerks, snaps = smooth_plan(10, "SE2")
    good_lift = lift_request(pts, jerks, snaps, {"arm_joint": 0.0})
    r = expect_refusal(h, tfo, good, "ToFlatOutput before any map")
    h.check(r.message.startswith("no map yet"), "ToFlatOutput before any map: 'no map yet ...'", repr(r.message))
    r = expect_refusal(h, lift, good_lift, "LiftTrajectory before any map")
    h.check(r.message.startswith("no map yet"), "LiftTrajectory before any map: 'no map yet ...'", repr(r.message))
    h.check(len(maps.poll(0.2)) == 0 and not maps.seen, "no map is published before a robot_description", str([(x.robot, x.generation) for x in maps.seen]))

    desc = d.latched_writer("/robot_description", M.String)
    desc.write(M.String(data=h.read(AM + ".urdf")))
    h.wait_status(status, lambda s: s.startswith("serving"), 30, node, "status reaches 'serving ...'")
    m = h.wait_map(maps, lambda m: True, 10, node, "map published")
    mapd = json.loads(m.map_json)
    g, _ = h.call(tfo, good, "good ToFlatOutput")
    h.require(g.success, "good ToFlatOutput succeeds", repr(g.message))

    def conf(names, positions):
        return M.JointState(name=names, position=positions)

    base = poses[0]
    nonplanar = M.Pose(position=M.Point(x=0.0, y=0.0, z=1.0), orientation=M.Quaternion(x=math.sin(0.15), y=0.0, z=0.0, w=math.cos(0.15)))
    bad = [
        ("unknown joint", M.ToFlatOutput_Request(configurations=[conf(["arm_joint", "wrist_joint"], [0.1, 0.2])], base_poses=[base]), ["wrist_joint"]),
        ("missing joint", M.ToFlatOutput_Request(configurations=[conf([], [])], base_poses=[base]), ["arm_joint"]),
        ("missing joint in configuration 2 of 3", M.ToFlatOutput_Request(configurations=[confs[0], confs[1], conf([], [])], base_poses=poses), ["2", "arm_joint"]),
        ("wrong base_poses length (2 configurations, 1 pose)", M.ToFlatOutput_Request(configurations=confs[:2], base_poses=poses[:1]), []),
        ("no base_poses for a free-flyer", M.ToFlatOutput_Request(configurations=confs[:2], base_poses=[]), []),
        ("NaN joint position", M.ToFlatOutput_Request(configurations=[conf(["arm_joint"], [float("nan")])], base_poses=[base]), []),
        ("infinite joint position", M.ToFlatOutput_Request(configurations=[conf(["arm_joint"], [float("inf")])], base_poses=[base]), []),
        ("NaN base position", M.ToFlatOutput_Request(configurations=[confs[0]], base_poses=[M.Pose(position=M.Point(x=float("nan"), y=0.0, z=0.0), orientation=qy(0.1))]), []),
        ("non-planar base orientation", M.ToFlatOutput_Request(configurations=[confs[0]], base_poses=[nonplanar]), []),
        ("name/position length mismatch", M.ToFlatOutput_Request(configurations=[conf(["arm_joint"], [0.1, 0.2])], base_poses=[base]), []),
        ("duplicate joint name", M.ToFlatOutput_Request(configurations=[conf(["arm_joint", "arm_joint"], [0.1, 0.2])], base_poses=[base]), []),
    ]
    for what, req, contain in bad:
        expect_refusal(h, tfo, req, f"ToFlatOutput {what}", contain, good)
    # the CLI agrees these are errors (so the spec and the reference are consistent)
    ref = h.cli_eval(m.map_json, [{"base": {"position": [0, 0, 1], "orientation": [math.sin(0.15), 0, 0, math.cos(0.15)]}, "joints": {"arm_joint": 0.1}},
                                  {"base": {"position": [0, 0, 1], "orientation": [0, 0, 0, 1]}, "joints": {"arm_joint": 0.1, "wrist_joint": 0.2}}])
    if not all("error" in x for x in ref):  # not the node's business: reported, not failed
        h.info(f"note: `geoflat eval` does not reject all of these (the node must): {ref}")

    # lift: per-point problems
    def bad_lift(mutate):
        p, j, s = smooth_plan(10, "SE2")
        req = lift_request(p, j, s, {"arm_joint": 0.0})
        mutate(req)
        return req

    def decreasing(req):
        req.trajectory.points[4].time_from_start = M.Duration(sec=0, nanosec=10_000_000)

    def nan_vel(req):
        req.trajectory.points[3].velocities[0].linear.x = float("nan")

    def nan_pose(req):
        req.trajectory.points[5].transforms[0].translation.z = float("nan")

    def nonplanar_pose(req):
        req.trajectory.points[6].transforms[0].rotation = M.Quaternion(x=math.sin(0.15), y=0.0, z=0.0, w=math.cos(0.15))

    lift_point_error(h, lift, bad_lift(decreasing), "LiftTrajectory decreasing time at point 4", 4, mapd, m, "SE2")
    g, _ = h.call(lift, good_lift, "good lift")
    h.check(g.success and all(p.ok for p in g.points), "a good lift still succeeds", repr(g.message))
    lift_point_error(h, lift, bad_lift(nan_vel), "LiftTrajectory NaN velocity at point 3", 3, mapd, m, "SE2")
    lift_point_error(h, lift, bad_lift(nan_pose), "LiftTrajectory NaN position at point 5", 5, mapd, m, "SE2")
    lift_point_error(h, lift, bad_lift(nonplanar_pose), "LiftTrajectory non-planar orientation at point 6", 6, mapd, m, "SE2")
    g, _ = h.call(lift, good_lift, "good lift")
    h.check(g.success and all(p.ok for p in g.points), "a good lift still succeeds", repr(g.message))

    # lift: malformed requests as a whole
    def jerks_wrong(req):
        req.jerks = req.jerks[:3]

    def no_transform(req):
        req.trajectory.points[2].transforms = []

    def unknown_seed(req):
        req.seed = M.JointState(name=["wrist_joint"], position=[0.0])

    def nan_seed(req):
        req.seed = M.JointState(name=["arm_joint"], position=[float("nan")])

    expect_refusal(h, lift, bad_lift(jerks_wrong), "LiftTrajectory jerks length 3 for 10 points", [], good_lift)
    for what, mut, idx in (("point without a transform", no_transform, 2),):
        lift_point_error(h, lift, bad_lift(mut), f"LiftTrajectory {what}", idx, mapd, m, "SE2")
    expect_refusal(h, lift, bad_lift(unknown_seed), "LiftTrajectory seed with an unknown joint", ["wrist_joint"], good_lift)
    expect_refusal(h, lift, bad_lift(nan_seed), "LiftTrajectory NaN seed", [], good_lift)
    # fewer than 6 timed poses without derivatives: the CLI flags every sample
    p, _, _ = smooth_plan(3, "SE2", with_derivs=False)
    req = lift_request(p)
    r, _ = h.call(lift, req, "LiftTrajectory 3 timed poses without derivatives")
    h.check((not r.success and r.message) or (r.success and len(r.points) == 3 and not any(x.ok for x in r.points) and all(x.message for x in r.points)),
            "LiftTrajectory 3 timed poses without derivatives: refused or every point ok=false with a message",
            f"success={r.success} message={r.message!r} points={[(x.ok, x.message) for x in r.points]}")
    g, _ = h.call(lift, good_lift, "good lift")
    h.check(g.success and all(p.ok for p in g.points), "a good lift still succeeds after the malformed ones", repr(g.message))
    g, _ = h.call(tfo, good, "good ToFlatOutput")
    h.check(g.success, "a good ToFlatOutput still succeeds at the end", repr(g.message))
    h.check(node.alive(), "the node never died")
    h.teardown()

    # joint base (rocket): base joints are joints; base_poses must be empty
    h.open()
    node, desc, status, maps, m = h.serving_node(h.read(ROCKET + ".urdf"), h.path(ROCKET + ".yaml"), "gf_e_rocket")
    tfo, _ = h.clients(node)
    confs, _, _ = random_configs(random.Random(4), "rocket", 2)
    good = M.ToFlatOutput_Request(configurations=confs, base_poses=[])
    g, _ = h.call(tfo, good, "rocket good ToFlatOutput")
    h.require(g.success, "rocket: good ToFlatOutput succeeds", repr(g.message))
    pose = M.Pose(position=M.Point(x=0.0, y=0.0, z=0.0), orientation=M.Quaternion())
    expect_refusal(h, tfo, M.ToFlatOutput_Request(configurations=confs, base_poses=[pose, pose]), "rocket ToFlatOutput base_poses for a joint base", [], good)
    part = M.JointState(name=["base_x", "base_pitch"], position=[0.1, 0.2])
    expect_refusal(h, tfo, M.ToFlatOutput_Request(configurations=[part]), "rocket ToFlatOutput missing base joint", ["base_z"], good)
    h.check(node.alive(), "rocket node still running")
    h.teardown()

    # cart-pole: --urdf (the node publishes it) and --problem
    d = h.open()
    node = Node(h, name="gf_e_cartpole", ns="/harness", urdf=h.path(CARTPOLE + ".urdf"), problem_flag=h.path(CARTPOLE + ".yaml"))
    status = d.sub(node.fqn + "/status", M.String)
    maps = d.sub(node.fqn + "/flat_output_map", M.FlatOutputMap)
    descs = d.sub("/robot_description", M.String, depth=5)
    m = h.wait_map(maps, lambda m: True, 30, node, "cart-pole: a map is published")
    h.check(m.verdict == "none", "cart-pole: verdict none", repr(m.verdict))
    h.check(m.reason.strip() != "", "cart-pole: the map gives the reason", repr(m.reason))
    h.check(m.robot == "cartpole" or m.robot != "", "cart-pole: robot name", repr(m.robot))
    st = status.wait_for(lambda s: not s.data.startswith(("waiting", "solving")), 5)
    h.info(f"cart-pole statuses: {[x.data for x in status.seen]}")
    dsc = descs.wait_for(lambda s: True, 5)
    h.check(dsc is not None and dsc.data == h.read(CARTPOLE + ".urdf"), "--urdf: the node publishes the URDF on /robot_description (latched)",
            "nothing received" if dsc is None else f"{len(dsc.data)} chars")
    tfo, lift = h.clients(node)
    js = M.JointState(name=["base_x", "pole_joint"], position=[0.1, 0.2])
    r = expect_refusal(h, tfo, M.ToFlatOutput_Request(configurations=[js]), "cart-pole ToFlatOutput")
    h.check(m.reason in r.message, "cart-pole ToFlatOutput: the message gives the map's reason", repr(r.message))
    pts, _, _ = smooth_plan(10, "R2")
    r = expect_refusal(h, lift, lift_request(pts), "cart-pole LiftTrajectory")
    h.check(m.reason in r.message, "cart-pole LiftTrajectory: the message gives the map's reason", repr(r.message))
    h.check(node.alive(), "cart-pole node still running")


def scenario_f(h):
    """SIGTERM and SIGINT: exit code 0 within 3 s (serving, and while waiting for a description)."""
    urdf = h.read(AM + ".urdf")
    for sig, form in ((signal.SIGTERM, "node"), (signal.SIGINT, "node"), (signal.SIGTERM, "plain")):
        d = h.open()
        name = f"gf_f_{sig.name.lower()}_{form}"
        desc = d.latched_writer("/robot_description", M.String)
        desc.write(M.String(data=urdf))
        node = Node(h, name=name, ns="/harness", problem_file=h.path(AM + ".yaml"), subcommand=(form == "node"))
        status = d.sub(node.fqn + "/status", M.String)
        h.wait_status(status, lambda s: s.startswith("serving"), 30, node, f"`geoflat {'node ' if form == 'node' else ''}--ros-args ...` serves")
        tfo, _ = h.clients(node)
        confs, poses, _ = random_configs(random.Random(1), "am", 5)
        r, _ = h.call(tfo, M.ToFlatOutput_Request(configurations=confs, base_poses=poses), "a call before the signal")
        h.check(r.success, f"{name}: call succeeds", repr(r.message))
        rc, dt = node.stop(sig, 3.0)
        h.check(rc == 0 and dt < 3.0, f"{sig.name} while serving ({form} form): exit code 0 within 3 s",
                f"rc={rc} (None = had to be killed) after {dt:.2f} s\n{node.tail()}")
        h.info(f"{sig.name}: exited in {dt * 1000:.0f} ms")
        h.teardown(check_exit=False)
    # while waiting for a robot_description (nothing published)
    for sig in (signal.SIGTERM, signal.SIGINT):
        d = h.open()
        node = Node(h, name=f"gf_f_wait_{sig.name.lower()}", ns="/harness", problem_file=h.path(AM + ".yaml"))
        status = d.sub(node.fqn + "/status", M.String)
        h.wait_status(status, lambda s: s.startswith("waiting"), 15, node, "status waiting")
        rc, dt = node.stop(sig, 3.0)
        h.check(rc == 0 and dt < 3.0, f"{sig.name} while waiting for /robot_description: exit code 0 within 3 s",
                f"rc={rc} after {dt:.2f} s\n{node.tail()}")
        h.teardown(check_exit=False)
    # right after start (participant being set up)
    node = Node(h, name="gf_f_early", ns="/harness", problem_file=h.path(AM + ".yaml"))
    time.sleep(0.1)
    rc, dt = node.stop(signal.SIGTERM, 3.0)
    h.check(rc == 0 and dt < 3.0, "SIGTERM 100 ms after start: exit code 0 within 3 s", f"rc={rc} after {dt:.2f} s\n{node.tail()}")
    h.teardown(check_exit=False)


def scenario_g(h):
    """Parameters: `problem` as YAML text from a params file, world_frame; a bad problem_file."""
    h.open()
    name, ns = "gf_g", "/harness"
    problem_text = h.read(AM + ".yaml")
    params = h.write_tmp("g_params.yaml", f"{node_fqn(ns, name)}:\n  ros__parameters:\n    world_frame: odom\n    problem: |\n"
                         + "".join(f"      {ln}\n" for ln in problem_text.splitlines()))
    d = h.dds
    desc = d.latched_writer("/robot_description", M.String)
    desc.write(M.String(data=h.read(AM + ".urdf")))
    node = Node(h, name=name, ns=ns, world_frame=None, extra_ros_args=["--params-file", params])
    status = d.sub(node.fqn + "/status", M.String)
    maps = d.sub(node.fqn + "/flat_output_map", M.FlatOutputMap)
    h.wait_status(status, lambda s: s.startswith("serving"), 30, node, "`problem` from a params file: status reaches 'serving ...'")
    m = h.wait_map(maps, lambda m: True, 10, node, "a map is published")
    h.check(m.header.frame_id == "odom", "world_frame from the params file: map header.frame_id", repr(m.header.frame_id))
    h.check(json.loads(m.map_json)["problem"]["solver"]["cost"] == "momentum" and m.verdict == "flat", "the problem text was used", m.verdict)
    tfo, _ = h.clients(node)
    confs, poses, lines = random_configs(random.Random(5), "am", 10)
    r, _ = h.call(tfo, M.ToFlatOutput_Request(configurations=confs, base_poses=poses), "ToFlatOutput")
    h.check(r.success and r.frame_id == "odom", "ToFlatOutput answers in world_frame", f"success={r.success} frame_id={r.frame_id!r} {r.message!r}")
    if r.success:
        compare_poses(h, "ToFlatOutput (problem from a params file)", r.flat_outputs, h.cli_eval(m.map_json, lines), 1e-12)
    h.teardown()

    # a problem_file that does not exist: status failed, services refuse, the node lives and exits cleanly
    d = h.open()
    desc = d.latched_writer("/robot_description", M.String)
    desc.write(M.String(data=h.read(AM + ".urdf")))
    node = Node(h, name="gf_g_bad", ns=ns, problem_file=os.path.join(h.tmp, "no_such_problem.yaml"))
    status = d.sub(node.fqn + "/status", M.String)
    st = status.wait_for(lambda s: s.data.startswith("failed"), 15)
    h.check(st is not None, "missing problem_file: status says 'failed: ...'", f"statuses {[x.data for x in status.seen]}\n{node.tail()}")
    h.check(node.alive(), "missing problem_file: the node keeps running", node.tail())
    if node.alive():
        tfo, _ = h.clients(node)
        r, _ = h.call(tfo, M.ToFlatOutput_Request(configurations=confs, base_poses=poses), "ToFlatOutput without a problem")
        h.check(not r.success and r.message.strip() != "", "missing problem_file: ToFlatOutput refuses with a message", f"success={r.success} {r.message!r}")
        h.info(f"statuses: {[x.data for x in status.seen]}")
        h.check("problem" in r.message, "missing problem_file: the refusal gives the cause (the problem), not just 'no map yet'", repr(r.message))


def scenario_bench(h, calls=1000, batch=100):
    """1000 ToFlatOutput calls with a 100-configuration batch: round-trip median and p99."""
    h.open()
    node, desc, status, maps, m = h.serving_node(h.read(AM + ".urdf"), h.path(AM + ".yaml"), "gf_bench")
    tfo, _ = h.clients(node)
    confs, poses, _ = random_configs(random.Random(11), "am", batch)
    req = M.ToFlatOutput_Request(configurations=confs, base_poses=poses)
    for _ in range(20):  # warm-up
        h.call(tfo, req, "warm-up")
    ts = []
    for i in range(calls):
        r, dt = h.call(tfo, req, f"bench call {i}")
        if not r.success:
            h.require(False, "bench calls succeed", r.message)
        ts.append(dt * 1000)
    def summary(ts):
        ts = sorted(ts)
        return statistics.median(ts), ts[min(len(ts) - 1, int(math.ceil(0.99 * len(ts))) - 1)], ts[0], ts[-1]

    med, p99, lo, hi = summary(ts)
    print(f"bench: {calls} ToFlatOutput calls x {batch} configurations, full client (message objects, "
          f"{getattr(h.transport, 'name', 'client')} codec included): median {med:.3f} ms, p99 {p99:.3f} ms, min {lo:.3f}, max {hi:.3f}", flush=True)
    raw = getattr(tfo, "call_raw", None)
    if raw is not None:  # the node and DDS only: pre-serialized request, reply header parsed only
        template = req.serialize(use_version_2=False)
        data = raw(template)
        h.require(data is not None, "raw call answered")
        first = type(r).deserialize(data)
        h.check(first.success and len(first.flat_outputs) == batch, "raw call: the reply decodes and succeeds", repr(first.message))
        ts2 = []
        for i in range(calls):
            t0 = time.perf_counter()
            data = raw(template)
            ts2.append((time.perf_counter() - t0) * 1000)
            if data is None:
                h.require(False, f"raw bench call {i} answered")
        med2, p992, lo2, hi2 = summary(ts2)
        print(f"bench: {calls} ToFlatOutput calls x {batch} configurations, pre-serialized request (node + DDS round trip): "
              f"median {med2:.3f} ms, p99 {p992:.3f} ms, min {lo2:.3f}, max {hi2:.3f}", flush=True)
    h.check(True, f"bench: median {med:.3f} ms, p99 {p99:.3f} ms")


# --------------------------------------------------------------------------------------------------
# h / bag_live: a bag played into the node vs `geoflat replay` of the same bag


def bag_summary(bag):
    """What the scenario needs to know about a bag (read with rosbags, not DDS): messages per
    topic, the robot_description text and log time, the first joint state's log time."""
    from pathlib import Path

    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    out = {"counts": {}, "urdf": None, "desc_time": None, "first_js": None, "js_before_desc": 0, "types": {}}
    with Reader(Path(bag)) as r:
        out["types"] = {c.topic: c.msgtype for c in r.connections}
        for conn, t, raw in r.messages():
            out["counts"][conn.topic] = out["counts"].get(conn.topic, 0) + 1
            if conn.topic == "/robot_description" and out["urdf"] is None:
                out["urdf"] = ts.deserialize_cdr(raw, conn.msgtype).data
                out["desc_time"] = t
            elif conn.topic == "/joint_states":
                if out["first_js"] is None:
                    out["first_js"] = t
                if out["urdf"] is None:
                    out["js_before_desc"] += 1
    return out


def read_replay_bag(path, pose_topic="/geoflat/flat_output"):
    """The PoseStamped and TFMessage streams of `geoflat replay --out` (rosbags decodes them)."""
    from pathlib import Path

    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    poses, tfs, types = [], [], {}
    with Reader(Path(path)) as r:
        types = {c.topic: c.msgtype for c in r.connections}
        for conn, _, raw in r.messages():
            m = ts.deserialize_cdr(raw, conn.msgtype)
            if conn.topic == pose_topic:
                poses.append(pose_fields(m))
            elif conn.topic == "/tf":
                tfs.append(tf_fields(m))
    return poses, tfs, types


def _stamp_fields(prefix, header):
    return [(f"{prefix}header.stamp.sec", int(header.stamp.sec)), (f"{prefix}header.stamp.nanosec", int(header.stamp.nanosec)),
            (f"{prefix}header.frame_id", str(header.frame_id))]


def pose_fields(m):
    """A geometry_msgs/PoseStamped (any binding with the ROS field names) as [(field, value)]."""
    p, o = m.pose.position, m.pose.orientation
    return _stamp_fields("", m.header) + [
        ("pose.position.x", float(p.x)), ("pose.position.y", float(p.y)), ("pose.position.z", float(p.z)),
        ("pose.orientation.x", float(o.x)), ("pose.orientation.y", float(o.y)), ("pose.orientation.z", float(o.z)),
        ("pose.orientation.w", float(o.w))]


def tf_fields(m):
    """A tf2_msgs/TFMessage as [(field, value)], every transform."""
    out = [("len(transforms)", len(m.transforms))]
    for i, t in enumerate(m.transforms):
        pre = f"transforms[{i}]."
        tr, r = t.transform.translation, t.transform.rotation
        out += _stamp_fields(pre, t.header) + [(pre + "child_frame_id", str(t.child_frame_id))] + [
            (pre + "transform.translation.x", float(tr.x)), (pre + "transform.translation.y", float(tr.y)),
            (pre + "transform.translation.z", float(tr.z)), (pre + "transform.rotation.x", float(r.x)),
            (pre + "transform.rotation.y", float(r.y)), (pre + "transform.rotation.z", float(r.z)),
            (pre + "transform.rotation.w", float(r.w))]
    return out


def _stamp_of(fields):
    d = dict(fields)
    for k in ("header.stamp.sec", "transforms[0].header.stamp.sec"):
        if k in d:
            return (d[k], d[k.replace(".sec", ".nanosec")])
    return None


def _fmt_stamp(s):
    return "none" if s is None else f"{s[0]}.{s[1]:09d}"


def compare_streams(h, what, live, ref, tol=1e-12):
    """Message for message: the same count, every field equal (floats to tol, relative above 1).
    Reports the first differing message in full; returns True if all agree."""
    import struct

    ok = h.check(len(live) == len(ref), f"{what}: the same number of messages live and replayed", f"live {len(live)}, replay {len(ref)}")
    if len(live) != len(ref):
        ls, rs = [_stamp_of(x) for x in live], [_stamp_of(x) for x in ref]
        missing = [s for s in rs if s not in set(ls)]
        extra = [s for s in ls if s not in set(rs)]
        dup = len(ls) - len(set(ls))
        h.info(f"{what}: stamps replayed but not live: {len(missing)} {[_fmt_stamp(s) for s in missing[:8]]}; "
               f"live but not replayed: {len(extra)} {[_fmt_stamp(s) for s in extra[:8]]}; duplicate live stamps: {dup}; "
               f"live first/last {_fmt_stamp(ls[0] if ls else None)}/{_fmt_stamp(ls[-1] if ls else None)}, "
               f"replay first/last {_fmt_stamp(rs[0] if rs else None)}/{_fmt_stamp(rs[-1] if rs else None)}")
    first, bad, worst, floats, identical = None, 0, 0.0, 0, 0
    for i, (a, b) in enumerate(zip(live, ref)):
        diffs = []
        if [k for k, _ in a] != [k for k, _ in b]:
            diffs.append(f"fields {[k for k, _ in a]} vs {[k for k, _ in b]}")
        else:
            for (k, x), (_, y) in zip(a, b):
                if isinstance(y, float):
                    floats += 1
                    if struct.pack("<d", x) == struct.pack("<d", y):
                        identical += 1
                        continue
                    err = abs(x - y) if math.isfinite(x) and math.isfinite(y) else math.inf
                    worst = max(worst, err)
                    if not close(x, y, tol):
                        diffs.append(f"{k}: live {x!r} vs replay {y!r} (diff {x - y:.3e})")
                elif x != y:
                    diffs.append(f"{k}: live {x!r} vs replay {y!r}")
        if diffs:
            bad += 1
            if first is None:
                first = (i, diffs, a, b)
    detail = ""
    if first is not None:
        i, diffs, a, b = first
        detail = (f"{bad} of {min(len(live), len(ref))} compared messages differ; first: #{i} (stamp live {_fmt_stamp(_stamp_of(a))}, "
                  f"replay {_fmt_stamp(_stamp_of(b))}): " + "; ".join(diffs[:12])
                  + f"\n        live   #{i}: {dict(a)}\n        replay #{i}: {dict(b)}")
    ok = h.check(first is None, f"{what}: every message equal to `geoflat replay`'s (stamps, frames exactly; numbers to {tol:g})", detail) and ok
    if floats:
        h.info(f"{what}: {identical} of {floats} numbers bit-identical, largest difference {worst:.1e}")
    return ok


def parse_bag_live(argv):
    ap = argparse.ArgumentParser(prog="harness.py --geoflat G --repo R bag_live",
                                 description="Play bags into the node (started without --urdf; the description comes from the bag) and "
                                             "compare /geoflat/flat_output and /tf with `geoflat replay` of the same bag.")
    ap.add_argument("bags", nargs="+", help="rosbag2 bags (directories or files), each played into a fresh node")
    ap.add_argument("--problem", help="problem file (default: robots/<robot name of the bag's robot_description>.yaml)")
    ap.add_argument("--mode", choices=["raw", "decoded"], default="raw",
                    help="publish the bag's CDR bytes (raw, like ros2 bag play) or rosbags-decoded messages via ros_types (decoded)")
    ap.add_argument("--quiet", type=float, default=1.5, help="after playback, wait until no new output for this long (s)")
    ap.add_argument("--tol", type=float, default=1e-12, help="tolerance on poses (relative above 1)")
    ap.add_argument("--early-recorder", action="store_true",
                    help="create the recorder before the node starts instead of after its writers are discovered: "
                         "reproduces the loss of samples of the node's first burst (Cyclone's first-heartbeat rule, see the scenario)")
    return ap.parse_args(argv)


def scenario_bag_live(h, args):
    """Bags played into the node vs `geoflat replay`: /geoflat/flat_output and /tf message for message."""
    for k, bag in enumerate(args.bags):
        try:
            _bag_live_one(h, os.path.abspath(bag), args, k)
        except Failed as e:
            h.info(f"{bag}: aborted after: {e}")
        finally:
            h.teardown()


def _bag_live_one(h, bag, args, k):
    import re

    label = f"{os.path.basename(bag.rstrip('/'))}"
    d = h.open()
    if not hasattr(d, "bag_player") or not hasattr(d, "stream_sub"):
        h.require(False, f"{label}: the transport {getattr(h.transport, 'name', '?')} can play bags (bag_player, stream_sub)")
    info = bag_summary(bag)
    h.require(info["urdf"] is not None, f"{label}: the bag has a /robot_description message", f"topics {info['counts']}")
    m = re.search(r'<robot\s+name\s*=\s*"([^"]+)"', info["urdf"])
    robot = m.group(1) if m else "?"
    problem = os.path.abspath(args.problem) if args.problem else h.path(f"robots/{robot}.yaml")
    h.require(os.path.exists(problem), f"{label}: problem file for robot '{robot}'", problem)
    base_topic = "/odom" if "/odom" in info["counts"] else None
    desc_at = (info["desc_time"] - info["first_js"]) / 1e9 if info["first_js"] is not None else float("nan")
    h.info(f"{label}: robot '{robot}', {info['counts']}; robot_description at {desc_at:+.3f} s from the first joint state "
           f"({info['js_before_desc']} joint states before it); problem {os.path.relpath(problem, h.repo)}; mode {args.mode}")

    # The recorder subscribes once the node's writers are known to this participant (as a
    # `ros2 bag record` started after the node would). Created earlier (--early-recorder), a
    # Cyclone reader can lose samples of the node's first burst: RustDDS's initial heartbeat
    # reaches it before the writer is discovered and is dropped; RustDDS sends no periodic
    # heartbeat while all is acknowledged; its next heartbeat goes out ahead of DATA still queued
    # (it sends control traffic first), and Cyclone takes the first heartbeat it processes from a
    # non-Cyclone writer as the start of live data for a volatile reader: DATA numbered up to that
    # heartbeat's lastSN that arrive after it are discarded.
    status = d.sub("/geoflat/status", M.String, depth=100)
    if args.early_recorder:
        poses = d.stream_sub("/geoflat/flat_output", M.PoseStamped)
        tfs = d.stream_sub("/tf", M.TFMessage)
    node = Node(h, name="geoflat", ns="/", problem_file=problem)
    player = d.bag_player(bag, mode=args.mode)
    n_msgs = len(player.items)
    h.check(not player.encode_mismatches, f"{label}: ros_types encode all {n_msgs} bag messages to rosbags' exact bytes",
            "; ".join(f"#{i} {t}: {x}" for i, t, x in player.encode_mismatches[:5]) + f" ({len(player.encode_mismatches)} in all)")
    if not args.early_recorder:
        h.require(d.wait_publications(["/geoflat/flat_output", "/tf"], 15), f"{label}: the node's /geoflat/flat_output and /tf writers are discovered",
                  f"node alive={node.alive()}\n{node.tail()}")
        poses = d.stream_sub("/geoflat/flat_output", M.PoseStamped)
        tfs = d.stream_sub("/tf", M.TFMessage)
    end = time.monotonic() + 15
    while time.monotonic() < end and not (poses.matched() and tfs.matched()):
        time.sleep(0.02)
    h.require(poses.matched() and tfs.matched(), f"{label}: the recorder is matched with the node's /geoflat/flat_output and /tf writers",
              f"matched writers: flat_output {poses.matched()}, tf {tfs.matched()}; node alive={node.alive()}\n{node.tail()}")
    time.sleep(0.3)  # the node's side of the match (it sends nothing to a reader it has not matched yet)
    played = [t for t in ("/robot_description", "/joint_states", base_topic) if t]
    h.require(player.wait_matched(played, 15), f"{label}: the node subscribes {', '.join(played)} (the player's writers are matched)",
              f"{player.describe()}; node alive={node.alive()}\n{node.tail()}")

    player.start()
    while not player.done():
        poses.poll(0.05)
        tfs.poll(0.0)
        status.poll(0.0)
    play_end = time.monotonic()
    h.check(player.error is None, f"{label}: the player published all {n_msgs} messages", f"{player.published} published; error {player.error}")
    # wait until the node has been quiet for args.quiet s (free-flyer: the last ones come ~0.5 s after the end)
    deadline = play_end + 20.0
    while True:
        poses.poll(0.05)
        tfs.poll(0.0)
        status.poll(0.0)
        last = max([play_end] + poses.arrivals[-1:] + tfs.arrivals[-1:])
        now = time.monotonic()
        if now - last >= args.quiet or now > deadline:
            break
    tail_s = max(poses.arrivals[-1:] + tfs.arrivals[-1:] + [play_end]) - play_end
    acked = player.wait_for_acks(5.0)
    h.info(f"{label}: played {player.published} messages over {player.duration_s():.3f} s (worst lateness {player.max_late * 1000:.1f} ms; "
           f"all acknowledged by the node: {acked})")
    h.info(f"{label}: received {len(poses.seen)} PoseStamped and {len(tfs.seen)} TFMessage; the last {tail_s:.3f} s after the end of playback")
    statuses = [s.data for s in status.seen]
    h.info(f"{label}: node statuses: {statuses[:12]}" + (f" ... ({len(statuses)} in all)" if len(statuses) > 12 else ""))
    h.check(node.alive(), f"{label}: the node is still running", node.tail())
    if info["js_before_desc"] > 0:
        h.check(any("buffer" in s for s in statuses),
                f"{label}: the node reports buffering the {info['js_before_desc']} joint states that came before the robot_description",
                f"statuses {statuses}")

    # the same bag offline
    out_dir = os.path.join(h.tmp, f"replay-{k}-{label}")
    code, _, err = h.cli(["replay", bag, "--problem", problem, "--out", out_dir, "-q"], None)
    h.require(code == 0, f"{label}: `geoflat replay --out` succeeds", f"exit {code}: {err.strip()}")
    ref_poses, ref_tfs, out_types = read_replay_bag(out_dir)
    h.info(f"{label}: geoflat replay: {len(ref_poses)} PoseStamped, {len(ref_tfs)} TFMessage ({err.strip().splitlines()[-1] if err.strip() else 'no summary'})")
    h.check(out_types.get("/geoflat/flat_output") == "geometry_msgs/msg/PoseStamped" and out_types.get("/tf") == "tf2_msgs/msg/TFMessage",
            f"{label}: the replayed bag has /geoflat/flat_output (PoseStamped) and /tf (TFMessage)", repr(out_types))
    n_js = info["counts"].get("/joint_states", 0)
    if len(ref_poses) != n_js:
        h.info(f"{label}: note: {n_js} joint states in the bag, {len(ref_poses)} flat outputs replayed")
    live_poses = [pose_fields(x) for x in poses.seen]
    live_tfs = [tf_fields(x) for x in tfs.seen]
    ok = compare_streams(h, f"{label} /geoflat/flat_output", live_poses, ref_poses, args.tol)
    ok = compare_streams(h, f"{label} /tf", live_tfs, ref_tfs, args.tol) and ok
    if not ok:  # where the difference comes from
        ref_st = [_stamp_of(x) for x in ref_poses]
        lp, lt = {_stamp_of(x) for x in live_poses}, {_stamp_of(x) for x in live_tfs}
        both = [x for x in ref_st if x not in lp and x not in lt]
        one = [x for x in ref_st if (x in lp) != (x in lt)]
        if one:
            h.info(f"{label}: {len(one)} output(s) arrived on only one of the two topics (the node computed them; lost in delivery): "
                   f"{[(_fmt_stamp(x), 'PoseStamped missing' if x not in lp else 'TFMessage missing') for x in one[:8]]}")
        if both:
            h.info(f"{label}: {len(both)} replayed output(s) on neither live topic (the node did not produce them): "
                   f"{[_fmt_stamp(x) for x in both[:8]]}; node drops reported: {[x for x in statuses if 'dropped' in x][:3]}")


scenario_bag_live.parse = parse_bag_live


# --------------------------------------------------------------------------------------------------
# Large messages (issue 13): replies and the map from 1 KB to tens of MB; no wedged service.
# Big requests are encoded and big replies decoded here with plain struct/numpy (XCDR1, little
# endian) instead of the binding's per-field codec, which would take minutes for 10^6 poses; the
# transport only sends and receives the bytes (client.call_raw).


class CdrOut:
    """A little-endian XCDR1 (plain CDR) writer; alignment relative to the start of the body."""

    def __init__(self):
        self.b = bytearray()

    def align(self, n):
        self.b += b"\0" * (-len(self.b) % n)

    def u32(self, v):
        self.align(4)
        self.b += struct.pack("<I", v)

    def u64(self, v):
        self.align(8)
        self.b += struct.pack("<Q", v)

    def string(self, text):
        data = text.encode() + b"\0"
        self.u32(len(data))
        self.b += data

    def f64s(self, vs):
        self.u32(len(vs))
        if vs:
            self.align(8)
            self.b += struct.pack(f"<{len(vs)}d", *vs)


ROCKET_JOINTS = ("base_x", "base_z", "base_pitch")


def rocket_pool(rng, n):
    """n random rocket configurations (joint base: x, z, pitch) and their `geoflat eval` lines."""
    pool = [(rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi)) for _ in range(n)]
    return pool, [{"joints": dict(zip(ROCKET_JOINTS, c))} for c in pool]


def tfo_raw_request(pool, n):
    """A serialized ToFlatOutput request (encapsulation + 16-byte header placeholder + body) of n
    rocket configurations, configuration k = pool[k % len(pool)]."""
    w = CdrOut()
    w.u64(0)
    w.u64(0)
    w.u32(n)
    for k in range(n):
        c = pool[k % len(pool)]
        w.u32(0)  # header.stamp.sec
        w.u32(0)  # header.stamp.nanosec
        w.string("")  # header.frame_id
        w.u32(3)
        for name in ROCKET_JOINTS:
            w.string(name)
        w.f64s(c)
        w.f64s(())  # velocity
        w.f64s(())  # effort
    w.u32(0)  # base_poses
    return b"\x00\x01\x00\x00" + bytes(w.b)


def tfo_raw_reply(data):
    """Decode a serialized ToFlatOutput reply: (success, message, robot, generation, frame_id, poses
    as an (n, 7) array of x y z qx qy qz qw)."""
    import numpy as np

    if data[:2] != b"\x00\x01":
        raise ValueError(f"not little-endian plain CDR: {bytes(data[:4])!r}")
    body = memoryview(data)[4:]
    off = 16
    success = bool(body[off])
    off += 1

    def string(off):
        off += -off % 4
        (ln,) = struct.unpack_from("<I", body, off)
        return bytes(body[off + 4:off + 4 + ln - 1]).decode(), off + 4 + ln

    message, off = string(off)
    robot, off = string(off)
    off += -off % 4
    (generation,) = struct.unpack_from("<I", body, off)
    frame_id, off = string(off + 4)
    off += -off % 4
    (n,) = struct.unpack_from("<I", body, off)
    off += 4
    off += -off % 8
    poses = np.frombuffer(body, dtype="<f8", count=7 * n, offset=off).reshape(n, 7) if n else np.zeros((0, 7))
    return success, message, robot, generation, frame_id, poses


def configs_for_reply(nbytes):
    """Rocket configurations whose ToFlatOutput reply is at least nbytes (56 bytes a pose + ~100)."""
    return max(1, -(-(nbytes - 100) // 56))


def check_big_reply(h, client, pool, ref, n, what, timeout_s=120.0, expect_success=True):
    """One ToFlatOutput of n configurations through call_raw; checks every pose against the
    `geoflat eval` reference of the pool (1e-12). Returns (reply bytes, seconds) or None."""
    import numpy as np

    req = tfo_raw_request(pool, n)
    t0 = time.perf_counter()
    data = client.call_raw(req, timeout_s)
    dt = time.perf_counter() - t0
    if not h.check(data is not None, f"{what}: a reply within {timeout_s:.0f} s", f"request {len(req)} B; node alive={[x.alive() for x in h.nodes]}\n" + "\n".join(x.tail() for x in h.nodes)):
        return None
    success, message, robot, gen, frame, poses = tfo_raw_reply(data)
    if not expect_success:
        return data, dt, success, message
    h.check(success and len(poses) == n, f"{what}: success with {n} poses ({len(data)} B reply, {len(req)} B request, {dt:.2f} s)",
            f"success={success} message={message!r} poses={len(poses)}")
    if success and len(poses) == n:
        refa = np.array([[r["position"][0], r["position"][1], r["position"][2], *r["orientation"]] for r in ref])
        want = refa[np.arange(n) % len(ref)]
        err = float(np.max(np.abs(poses - want))) if n else 0.0
        h.check(err <= 1e-12, f"{what}: every pose equals `geoflat eval` (max |diff| {err:.1e})")
    return data, dt, success, message


def scenario_i(h):
    """Large messages: replies of 1 KB .. 64 MB, the map of a 64 MiB URDF (latched, late joiner), and
    no wedge: a reply over max_reply_bytes, a vanished client, then 100 good calls all answered."""
    d = h.open()
    rng = random.Random(1313)
    node, desc, status, maps, m = h.serving_node(h.read(ROCKET + ".urdf"), h.path(ROCKET + ".yaml"), "gf_i",
                                                 extra_params=("max_batch:=2000000", "max_reply_bytes:=2000000"))
    tfo, _ = h.clients(node)
    if not hasattr(tfo, "call_raw"):
        h.info("skipped: this transport's client has no call_raw (raw-bytes calls)")
        return
    pool, lines = rocket_pool(rng, 500)
    ref = h.cli_eval(m.map_json, lines)
    h.require(all("position" in r for r in ref), "geoflat eval answers the 500 reference configurations", str(ref[:2]))
    for label, nbytes in (("1 KB", 1000), ("100 KB", 100_000), ("1 MB", 1_000_000)):
        check_big_reply(h, tfo, pool, ref, configs_for_reply(nbytes), f"reply of {label}")
    # over max_reply_bytes (2 MB here): refused with the limit named, and the service goes on
    n = configs_for_reply(3_000_000)
    got = check_big_reply(h, tfo, pool, ref, n, "reply of 3 MB over max_reply_bytes = 2000000", expect_success=False)
    if got:
        _, _, success, message = got
        h.check(not success and "max_reply_bytes" in message and "2000000" in message,
                "reply over max_reply_bytes: success=false naming the limit", repr(message))
    # a client that vanishes right after asking for a 1.5 MB reply
    other = h.transport.open()
    c2 = other.client(node.fqn + "/to_flat_output", "ToFlatOutput")
    h.require(c2.wait_matched(15), "a second client matched", c2.describe())
    c2.call_raw(tfo_raw_request(pool, configs_for_reply(1_500_000)), 0.0)
    other.close()
    bad = []
    t0 = time.perf_counter()
    for k in range(100):
        r = tfo.call(M.ToFlatOutput_Request(configurations=[M.JointState(name=list(ROCKET_JOINTS), position=list(pool[k]))]), 10.0)
        want = ref[k]["position"]
        if r is None or not r.success or len(r.flat_outputs) != 1 or abs(r.flat_outputs[0].position.x - want[0]) > 1e-12:
            bad.append((k, None if r is None else (r.success, r.message)))
    h.check(not bad, f"after an oversized reply and a vanished client: 100 good calls all answered right ({time.perf_counter() - t0:.2f} s)", str(bad[:5]))
    h.teardown()

    # 10 MB and 64 MB (under the default max_reply_bytes, 64 MiB; max_batch raised for it)
    d = h.open()
    node, desc, status, maps, m = h.serving_node(h.read(ROCKET + ".urdf"), h.path(ROCKET + ".yaml"), "gf_i_64mb",
                                                 extra_params=("max_batch:=1200000",))
    tfo, _ = h.clients(node)
    for label, nbytes in (("10 MB", 10_000_000), ("64 MB", 64_000_000)):
        check_big_reply(h, tfo, pool, ref, configs_for_reply(nbytes), f"reply of {label}")
        r = tfo.call(M.ToFlatOutput_Request(configurations=[M.JointState(name=list(ROCKET_JOINTS), position=list(pool[0]))]), 10.0)
        h.check(r is not None and r.success, f"a small call after the {label} reply is answered")
    h.teardown()

    # the map of a large URDF: the rocket with a comment making it ~LARGE_URDF_BYTES
    big = int(os.environ.get("GEOFLAT_LARGE_URDF_BYTES", 64 * 1024 * 1024))
    text = h.read(ROCKET + ".urdf")
    pad = big - len(text)
    line = "x" * 99 + "\n"
    urdf = text.replace("<robot ", "<!-- " + line * (pad // 100) + " -->\n<robot ", 1)
    d = h.open()
    t0 = time.monotonic()
    node, desc, status, maps, m = h.serving_node(urdf, h.path(ROCKET + ".yaml"), "gf_i_map", map_depth=1)
    t_map = time.monotonic() - t0
    h.check(len(m.map_json) > big and json.loads(m.map_json).get("urdf") == urdf,
            f"map of a {len(urdf) / 1e6:.1f} MB URDF received ({len(m.map_json) / 1e6:.1f} MB map_json, {t_map:.1f} s from start) and embeds the URDF exactly")
    late = d.sub(node.fqn + "/flat_output_map", M.FlatOutputMap, depth=1)
    t0 = time.monotonic()
    m2 = late.wait_for(lambda x: True, 60)
    h.check(m2 is not None and m2.map_json == m.map_json, f"a late subscriber receives the same large map ({time.monotonic() - t0:.1f} s)")
    h.teardown()


def scenario_j(h):
    """Every request gets an answer: undecodable requests whose header reads (truncated, huge
    counts, invalid UTF-8, header only) get success=false with the reason, logged rate-limited; a
    request too short for a header is logged and the service goes on; max_batch and
    max_lift_points refuse with the limit named, before any work; a 10^6 batch against the default."""
    d = h.open()
    rng = random.Random(1414)
    node, desc, status, maps, m = h.serving_node(h.read(ROCKET + ".urdf"), h.path(ROCKET + ".yaml"), "gf_j",
                                                 extra_params=("max_batch:=50", "max_lift_points:=20"))
    tfo, lift = h.clients(node)
    if not hasattr(tfo, "call_raw") or not hasattr(d, "opaque_writer"):
        h.info("skipped: this transport cannot send raw request bytes")
        return
    pool, lines = rocket_pool(rng, 50)
    good = tfo_raw_request(pool, 50)

    def reply_fields(data):
        # success and message are the first fields of both replies
        (ln,) = struct.unpack_from("<I", data, 4 + 20)
        return bool(data[4 + 16]), bytes(data[4 + 24:4 + 24 + ln - 1]).decode(errors="replace")

    def judge(data, what, must, success):
        if not h.check(data is not None, f"{what}: answered", "no reply; node alive=" + str(node.alive()) + "\n" + node.tail()):
            return None
        ok, message = reply_fields(data)
        h.check(ok == success and (success or message.strip()), f"{what}: success={success}" + ("" if success else " with a reason"), repr(message[:300]))
        for s_ in must:
            h.check(s_ in message, f"{what}: the reason names {s_!r}", repr(message[:300]))
        return message

    def expect(client, payload, what, must=(), success=False, timeout_s=10.0):
        return judge(client.call_raw(payload, timeout_s), what, must, success)

    writers = {}

    def opaque(service, srv, client, body, what, must=("undecodable request",)):
        """`body` (payload after the encapsulation) sent verbatim; its reply judged."""
        key = (service, len(body))
        if key not in writers:
            writers[key] = d.opaque_writer(node.fqn + service, srv, len(body))
            h.require(writers[key].wait_matched(15), f"an opaque {len(body)}-byte request writer matched")
        return judge(client.call_opaque(writers[key], body, 10.0), what, must, False)

    def good_call(what):
        data = tfo.call_raw(good, 10.0)
        ok = data is not None and tfo_raw_reply(data)[0] and len(tfo_raw_reply(data)[5]) == 50
        h.check(ok, f"{what}: a good 50-configuration call still succeeds")

    try:
        expect(tfo, good, "50 configurations (= max_batch)", success=True)
        expect(tfo, tfo_raw_request(pool, 51), "51 configurations", ["max_batch = 50", "51"])
        # undecodable payloads (the 16-byte request header reads)
        body = good[4:]
        cut = body[:len(body) // 2]
        opaque("/to_flat_output", "ToFlatOutput", tfo, cut, f"a request truncated at {len(cut)} of {len(body)} bytes")
        good_call("after the truncated one")
        w = CdrOut()
        w.u64(0)
        w.u64(0)
        w.u32(0xFFFFFFF0)  # configurations: 4 billion, then nothing
        opaque("/to_flat_output", "ToFlatOutput", tfo, bytes(w.b), "a configuration count of 4294967280 with no data")
        def one_joint_state():
            """The Cyclone header (client 0, sequence 0), one configuration, its JointState header
            (stamp 0, frame ""): what follows is the joint names."""
            w = CdrOut()
            w.u64(0)
            w.u64(0)
            w.u32(1)
            w.u32(0)
            w.u32(0)
            w.string("")
            return w

        w = one_joint_state()
        w.u32(0x7FFFFFFF)  # names: 2^31 - 1 strings
        w.u32(6)
        w.b += b"base_x\0\0"
        opaque("/to_flat_output", "ToFlatOutput", tfo, bytes(w.b), "a joint-name count of 2147483647")
        w = one_joint_state()
        w.u32(3)
        w.u32(5)
        w.b += b"\xff\xfe\xfd\xfc\0"  # a joint name that is not UTF-8
        w.string("base_z")
        w.string("base_pitch")
        w.f64s((0.0, 0.0, 0.0))
        w.f64s(())
        w.f64s(())
        w.u32(0)
        expect(tfo, b"\x00\x01\x00\x00" + bytes(w.b), "a joint name of invalid UTF-8", ["undecodable request", "UTF-8"])
        opaque("/to_flat_output", "ToFlatOutput", tfo, bytes(16), "a request header without a body")
        good_call("after the undecodable ones")
        # a burst of 30 undecodable requests: each answered, the log rate-limited
        before = node.log_text().count("refused a request")
        answered = 0
        for _ in range(30):
            answered += tfo.call_opaque(writers[("/to_flat_output", len(cut))], cut, 10.0) is not None
        h.check(answered == 30, "a burst of 30 truncated requests: all 30 answered", f"{answered}")
        time.sleep(1.1)
        opaque("/to_flat_output", "ToFlatOutput", tfo, cut, "one more truncated request after a second")
        lines_ = [x for x in node.log_text().splitlines() if "refused a request" in x]
        h.check(1 <= len(lines_) - before <= 4 and any("more like it not logged" in x for x in lines_),
                f"refusals logged rate-limited: {len(lines_) - before} line(s) for 31 refusals, with the count of the others",
                "\n".join(lines_[-5:]))
        # too short for a header: not answerable; logged; the service goes on
        w8 = d.opaque_writer(node.fqn + "/to_flat_output", "ToFlatOutput", 8)
        writers[("short", 8)] = w8
        h.require(w8.wait_matched(15), "an opaque 8-byte request writer matched")
        tfo.call_opaque(w8, bytes(8))
        time.sleep(0.5)
        h.check("without a readable header" in node.log_text(), "a request too short for its header is logged", node.tail(5))
        good_call("after a request without a header")
        # lift: max_lift_points and an undecodable lift request
        pts, jerks, snaps = smooth_plan(21, "R2")
        t = lift_request(pts, jerks, snaps).serialize(use_version_2=False)
        expect(lift, t, "LiftTrajectory of 21 points", ["max_lift_points = 20", "21"])
        opaque("/lift_trajectory", "LiftTrajectory", lift, t[4:len(t) - 40], "LiftTrajectory truncated by 40 bytes")
        pts, jerks, snaps = smooth_plan(20, "R2")
        expect(lift, lift_request(pts, jerks, snaps).serialize(use_version_2=False), "LiftTrajectory of 20 points (= max_lift_points)", success=True)
        h.check(node.alive(), "the node never died")
    finally:
        for w_ in writers.values():
            w_.close()
    h.teardown()

    # a batch of 10^6 against the default max_batch (100000): refused before any work
    d = h.open()
    node, desc, status, maps, m = h.serving_node(h.read(ROCKET + ".urdf"), h.path(ROCKET + ".yaml"), "gf_j_default")
    tfo, lift = h.clients(node)
    big = tfo_raw_request(pool, 1_000_000)
    t0 = time.perf_counter()
    expect(tfo, big, f"a batch of 1000000 configurations ({len(big) / 1e6:.0f} MB)", ["max_batch = 100000", "1000000"], timeout_s=60)
    h.info(f"refused in {time.perf_counter() - t0:.2f} s (transfer and decoding included)")
    expect(tfo, tfo_raw_request(pool, 100_000), "a batch of 100000 (= the default max_batch)", success=True, timeout_s=60)
    h.teardown()


def scenario_bench_large(h):
    """Round trips of large ToFlatOutput replies (1 KB .. 64 MB) and the delivery time of a 64 MiB
    latched map: median (min, max) of repeated calls, rocket, pre-serialized requests."""
    h.open()
    node, desc, status, maps, m = h.serving_node(h.read(ROCKET + ".urdf"), h.path(ROCKET + ".yaml"), "gf_bench_large",
                                                 extra_params=("max_batch:=1200000",))
    tfo, _ = h.clients(node)
    if not hasattr(tfo, "call_raw"):
        h.info("skipped: this transport's client has no call_raw")
        return
    pool, _ = rocket_pool(random.Random(5), 500)
    for label, nbytes, reps in (("1 KB", 1000, 50), ("100 KB", 100_000, 20), ("1 MB", 1_000_000, 10),
                                ("10 MB", 10_000_000, 5), ("64 MB", 64_000_000, 3)):
        req = tfo_raw_request(pool, configs_for_reply(nbytes))
        ts = []
        for _ in range(reps):
            t0 = time.perf_counter()
            data = tfo.call_raw(req, 120.0)
            ts.append(time.perf_counter() - t0)
            h.require(data is not None and tfo_raw_reply(data)[0], f"bench {label}: answered")
        print(f"bench_large: reply {label} ({len(data)} B, request {len(req)} B), {reps} calls: median {statistics.median(ts) * 1000:.1f} ms "
              f"(min {min(ts) * 1000:.1f}, max {max(ts) * 1000:.1f})", flush=True)
    h.teardown()
    text = h.read(ROCKET + ".urdf")
    urdf = text.replace("<robot ", "<!-- " + ("x" * 99 + "\n") * ((64 * 1024 * 1024 - len(text)) // 100) + " -->\n<robot ", 1)
    ts = []
    for k in range(3):
        d = h.open()
        desc = d.latched_writer("/robot_description", M.String)
        desc.write(M.String(data=urdf))
        node = Node(h, name=f"gf_bench_map{k}", ns="/harness", problem_file=h.path(ROCKET + ".yaml"))
        st = d.sub(node.fqn + "/status", M.String)
        mp = d.sub(node.fqn + "/flat_output_map", M.FlatOutputMap, depth=1)
        h.wait_status(st, lambda s: s.startswith("serving"), 60, node, "serving")
        t0 = time.monotonic()
        got = h.wait_map(mp, lambda x: True, 120, node, "the 64 MiB map")
        ts.append(time.monotonic() - t0)
        h.require(len(got.map_json) > len(urdf), "the whole map")
        h.teardown()
    print(f"bench_large: 64 MiB-URDF map, from 'serving' to received, 3 nodes: median {statistics.median(ts) * 1000:.0f} ms "
          f"(min {min(ts) * 1000:.0f}, max {max(ts) * 1000:.0f})", flush=True)


SOAK_NODE = "/harness/gf_k"


def long_rocket_urdf(text):
    """A second rocket: twice the pitch inertia, another name (its flat output sits elsewhere)."""
    t = text.replace('<robot name="planar_rocket">', '<robot name="planar_rocket_long">')
    t = t.replace('iyy="0.015"', 'iyy="0.03"')
    assert "planar_rocket_long" in t and 'iyy="0.03"' in t, "URDF edit failed"
    return t


def duration_s(x):
    """A Cyclone duration (nanoseconds) of x seconds."""
    return int(x * 1e9)


def scenario_soak_victim(h):
    """(run by scenario k as a separate process, then killed with SIGKILL) calls SOAK_NODE's
    to_flat_output with 1 MB replies, forever."""
    d = h.open()
    c = d.client(SOAK_NODE + "/to_flat_output", "ToFlatOutput")
    h.require(c.wait_matched(15), "victim matched")
    req = tfo_raw_request(rocket_pool(random.Random(os.getpid()), 500)[0], configs_for_reply(1_000_000))
    print("victim calling", flush=True)
    while True:
        c.call_raw(req, 30.0)


def scenario_k(h, seconds=None):
    """Soak: 3 clients calling continuously, a 4th sending undecodable and oversized requests, the
    robot swapped every 2 s, client processes killed with SIGKILL mid-reply: 0 lost, 0 wrong."""
    seconds = float(os.environ.get("GEOFLAT_SOAK_SECONDS", "20")) if seconds is None else seconds
    d = h.open()
    urdf_a = h.read(ROCKET + ".urdf")
    urdf_b = long_rocket_urdf(urdf_a)
    max_batch = 20000
    node, desc, status, maps, m1 = h.serving_node(urdf_a, h.path(ROCKET + ".yaml"), SOAK_NODE.rsplit("/", 1)[1],
                                                  map_depth=100, extra_params=(f"max_batch:={max_batch}",))
    probe, _ = h.clients(node)
    if not hasattr(probe, "call_raw") or not hasattr(d, "opaque_writer"):
        h.info("skipped: this transport cannot send raw request bytes")
        return
    pool, lines = rocket_pool(random.Random(1515), 200)
    batch = 20
    reqs = [tfo_raw_request(pool[k:k + batch], batch) for k in range(0, len(pool), batch)]
    stop = threading.Event()
    records = [[] for _ in range(3)]  # (request index, success, message, robot, generation, poses)
    slowest = [0.0] * 3  # seconds, the slowest answered call of each good client
    lost = [[] for _ in range(4)]
    wrong_refusals = []
    refusals = [0]
    sessions = [h.transport.open() for _ in range(4)]

    def good_client(i):
        c = sessions[i].client(node.fqn + "/to_flat_output", "ToFlatOutput")
        if not c.wait_matched(15):
            lost[i].append("never matched")
            return
        k = i
        while not stop.is_set():
            t_call = time.monotonic()
            data = c.call_raw(reqs[k % len(reqs)], 10.0)
            if data is None:
                late = c._await_raw(20.0)
                lost[i].append(f"call {len(records[i])} at {t_call - t_start:.2f} s: no reply within 10 s"
                               + (f" (it came {time.monotonic() - t_call:.1f} s after the call)" if late is not None else " nor within 30 s")
                               + f" [request writer {getattr(c.writer, 'guid', '?')}, write #{c.seq}"
                               + (f", acknowledged by the node: {c.writer.wait_for_acks(duration_s(1.0))}" if hasattr(c.writer, "wait_for_acks") else "")
                               + "]")
                return
            slowest[i] = max(slowest[i], time.monotonic() - t_call)
            records[i].append((k % len(reqs),) + tfo_raw_reply(data)[:4] + (tfo_raw_reply(data)[5],))
            k += 1

    def bad_client():
        sess = sessions[3]
        c = sess.client(node.fqn + "/to_flat_output", "ToFlatOutput")
        if not c.wait_matched(15):
            lost[3].append("never matched")
            return
        cut = reqs[0][4:len(reqs[0]) // 2]
        w = sess.opaque_writer(node.fqn + "/to_flat_output", "ToFlatOutput", len(cut))
        if not w.wait_matched(15):
            lost[3].append("opaque writer never matched")
            return
        over = tfo_raw_request(pool, max_batch + 1)
        k = 0
        while not stop.is_set():
            undecodable = k % 2 == 0
            data = c.call_opaque(w, cut, 10.0) if undecodable else c.call_raw(over, 10.0)
            if data is None:
                lost[3].append(f"bad call {k}: no reply within 10 s")
                return
            ok, message = tfo_raw_reply(data)[:2]
            want = "undecodable request" if undecodable else f"max_batch = {max_batch}"
            if ok or want not in message:
                wrong_refusals.append((k, ok, message[:120]))
            refusals[0] += 1
            k += 1
            time.sleep(0.05)

    ths = [threading.Thread(target=good_client, args=(i,), daemon=True) for i in range(3)]
    if os.environ.get("GEOFLAT_SOAK_BAD", "1") == "1":
        ths.append(threading.Thread(target=bad_client, daemon=True))
    t_start = time.monotonic()
    for t in ths:
        t.start()
    victims, kills, swaps = [], 0, 0
    urdfs = [urdf_a, urdf_b]
    next_swap = t_start + 2.0
    next_victim = t_start + 1.0
    try:
        while time.monotonic() - t_start < seconds:
            now = time.monotonic()
            if now >= next_swap and os.environ.get("GEOFLAT_SOAK_SWAPS", "1") == "1":
                swaps += 1
                desc.write(M.String(data=urdfs[swaps % 2]))
                next_swap = now + 2.0
            if now >= next_victim and os.environ.get("GEOFLAT_SOAK_VICTIMS", "1") == "1":
                for v in victims:
                    if v.poll() is None:
                        v.kill()  # SIGKILL, mid-call (it calls back to back with 1 MB replies)
                        v.wait(5)
                        kills += 1
                victims = [subprocess.Popen([sys.executable, os.path.abspath(sys.argv[0]), "--geoflat", h.geoflat, "--repo", h.repo, "soak_victim"],
                                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=_die_with_parent)]
                next_victim = now + 2.5
            if not all(t.is_alive() for t in ths):
                break
            time.sleep(0.05)
    finally:
        stop.set()
        for v in victims:
            if v.poll() is None:
                v.kill()
                v.wait(5)
                kills += 1
        for t in ths:
            t.join(45)
    hung = sum(t.is_alive() for t in ths)
    if hung:
        lost.append([f"{hung} client thread(s) still waiting for a reply 45 s after the end"])
    elapsed = time.monotonic() - t_start
    maps.poll(0.5)
    by_gen = {x.generation: x for x in maps.seen}
    refs = {}
    for g, mm in by_gen.items():
        refs[g] = h.cli_eval(mm.map_json, lines)
    n_calls = sum(len(r) for r in records)
    wrong, unknown = [], []
    import numpy as np

    for i, recs in enumerate(records):
        for n, (k, ok, message, robot, gen, poses) in enumerate(recs):
            mm = by_gen.get(gen)
            if not ok:
                wrong.append(f"client {i} call {n}: refused: {message[:100]}")
                continue
            if mm is None or mm.robot != robot:
                unknown.append(f"client {i} call {n}: {robot!r} generation {gen}")
                continue
            ref = refs[gen][k * batch:(k + 1) * batch]
            want = np.array([[r["position"][0], r["position"][1], r["position"][2], *r["orientation"]] for r in ref])
            if poses.shape != want.shape or float(np.max(np.abs(poses - want))) > 1e-12:
                wrong.append(f"client {i} call {n} (generation {gen}): differs from `geoflat eval` of that map")
    gens = sorted(by_gen)
    robots_served = {by_gen[g].robot for g in gens}
    h.check(not any(lost), "soak: no call lost (every request of a live client answered within 10 s)", str(lost))
    # A client killed mid-call must not hold up the others until its lease runs out (RustDDS
    # patches 7 and 8: the reply writer used to wait for its acknowledgements, calls took 4-6 s).
    h.check(max(slowest) < 3.0, f"soak: every answered call within 3 s (slowest {max(slowest):.2f} s)", str(slowest))
    h.check(not wrong and not unknown, f"soak: 0 wrong answers in {n_calls} good calls", "; ".join((wrong + unknown)[:5]))
    h.check(not wrong_refusals and refusals[0] > 0, f"soak: {refusals[0]} undecodable / oversized requests all refused with the right reason",
            str(wrong_refusals[:3]))
    h.check(swaps >= seconds // 2 - 1 and len(gens) >= swaps and robots_served == {"planar_rocket", "planar_rocket_long"},
            f"soak: {swaps} robot swaps, {len(gens)} maps ({sorted(robots_served)})", str([(by_gen[g].robot, g) for g in gens]))
    per_gen = {}
    for recs in records:
        for rec in recs:
            per_gen[rec[4]] = per_gen.get(rec[4], 0) + 1
    h.check(sum(1 for g in per_gen if g in by_gen) >= 3, "soak: answers came from at least 3 maps", str(per_gen))
    h.check(kills >= 3, f"soak: {kills} client processes killed with SIGKILL mid-call", str(kills))
    h.check(node.alive(), "soak: the node is alive at the end")
    r = probe.call_raw(reqs[0], 10.0)
    h.check(r is not None and tfo_raw_reply(r)[0], "soak: a fresh call after the soak is answered")
    print(f"soak: {elapsed:.1f} s, {n_calls} good calls ({', '.join(str(len(x)) for x in records)} per client, "
          f"{n_calls / elapsed:.0f}/s, slowest {max(slowest):.2f} s), {refusals[0]} refused bad requests, {swaps} swaps ({len(gens)} maps), {kills} clients killed; "
          f"lost {sum(len(x) for x in lost)}, wrong {len(wrong) + len(unknown) + len(wrong_refusals)}", flush=True)
    for sess in sessions:
        sess.close()
    h.teardown()


def scenario_l(h):
    """Large replies through the transport's own typed client (with rclpy: Fast DDS, where scenario
    i's raw calls are not available): ToFlatOutput replies of 1 KB .. 10 MB equal `geoflat eval`,
    and a small call after each one is answered."""
    d = h.open()
    rng = random.Random(1717)
    node, desc, status, maps, m = h.serving_node(h.read(ROCKET + ".urdf"), h.path(ROCKET + ".yaml"), "gf_l", extra_params=("max_batch:=2000000",))
    tfo, _ = h.clients(node)
    pool, lines = rocket_pool(rng, 500)
    ref = h.cli_eval(m.map_json, lines)
    h.require(all("position" in r for r in ref), "geoflat eval answers the 500 reference configurations", str(ref[:2]))
    for label, nbytes in (("1 KB", 1000), ("100 KB", 100_000), ("1 MB", 1_000_000), ("10 MB", 10_000_000)):
        n = configs_for_reply(nbytes)
        req = M.ToFlatOutput_Request(configurations=[M.JointState(name=list(ROCKET_JOINTS), position=list(pool[k % len(pool)])) for k in range(n)])
        t0 = time.perf_counter()
        r = tfo.call(req, 180.0)
        dt = time.perf_counter() - t0
        bad = None
        if r is None or not r.success or len(r.flat_outputs) != n:
            bad = "no answer" if r is None else f"success={r.success}, {len(r.flat_outputs)} flat outputs, message {r.message!r}"
        else:
            for k in range(n):
                want, got = ref[k % len(pool)]["position"], r.flat_outputs[k].position
                if abs(got.x - want[0]) > 1e-12 or abs(got.z - want[2]) > 1e-12:
                    bad = f"flat output {k}: ({got.x}, {got.z}) vs {want}"
                    break
        h.check(bad is None, f"typed reply of {label} ({n} flat outputs, round trip {dt:.2f} s) equals `geoflat eval`", str(bad))
        r = tfo.call(M.ToFlatOutput_Request(configurations=[M.JointState(name=list(ROCKET_JOINTS), position=list(pool[0]))]), 10.0)
        h.check(r is not None and r.success, f"a small call after the {label} reply is answered")
    h.teardown()


def scenario_m(h, seconds=None):
    """Fairness between clients (issue 13, the soak's lost calls): one client keeps a window of
    requests outstanding, so that the node always has one of its requests waiting, while three
    others call one at a time. Every call of the three is answered: the busy client is not served
    first (its request writer has the lowest GUID of the four, which RustDDS's reliable reader
    used to serve first whenever it had a sample), and their requests are not evicted from the
    node's request history (depth 200) while they wait."""
    seconds = float(os.environ.get("GEOFLAT_FAIRNESS_SECONDS", "6")) if seconds is None else seconds
    h.open()
    node, desc, status, maps, m = h.serving_node(h.read(ROCKET + ".urdf"), h.path(ROCKET + ".yaml"), "gf_m")
    probe, _ = h.clients(node)
    if not hasattr(probe, "call_raw") or not hasattr(probe, "send_raw"):
        h.info("skipped: this transport cannot send raw request bytes")
        return
    sessions = [h.transport.open() for _ in range(4)]
    clients = [s.client(node.fqn + "/to_flat_output", "ToFlatOutput") for s in sessions]
    h.require(all(c.wait_matched(15) for c in clients), "fairness: 4 clients matched")
    # served first by a reader that goes through its writers in GUID order
    clients.sort(key=lambda c: c.writer.guid)
    busy, calm = clients[0], clients[1:]
    pool, _ = rocket_pool(random.Random(1616), 200)
    heavy = tfo_raw_request(pool, 200)  # some work for the node per request
    light = tfo_raw_request(pool, 1)
    window = 50  # well inside the node's request history (200)
    stop = threading.Event()
    busy_stats = {"answered": 0, "outstanding": set()}
    calm_stats = [{"answered": 0, "lost": [], "worst": 0.0} for _ in calm]

    def flood():
        out = busy_stats["outstanding"]
        while not stop.is_set():
            while len(out) < window:
                out.add(busy.send_raw(heavy))
            for q, _data in busy.take_raw(0.5):
                if q in out:
                    out.discard(q)
                    busy_stats["answered"] += 1
        end = time.monotonic() + 10.0
        while out and time.monotonic() < end:
            for q, _data in busy.take_raw(0.5):
                if q in out:
                    out.discard(q)
                    busy_stats["answered"] += 1

    def calm_client(i):
        c, st = calm[i], calm_stats[i]
        while not stop.is_set():
            t0 = time.monotonic()
            data = c.call_raw(light, 10.0)
            dt = time.monotonic() - t0
            if data is None or not tfo_raw_reply(data)[0]:
                st["lost"].append(f"call {st['answered']} at {t0 - t_start:.2f} s: " + ("no reply within 10 s" if data is None else "refused"))
                return
            st["answered"] += 1
            st["worst"] = max(st["worst"], dt)
            time.sleep(0.005)

    ths = [threading.Thread(target=flood, daemon=True)] + [threading.Thread(target=calm_client, args=(i,), daemon=True) for i in range(len(calm))]
    t_start = time.monotonic()
    for t in ths:
        t.start()
    while time.monotonic() - t_start < seconds and all(t.is_alive() for t in ths):
        time.sleep(0.05)
    stop.set()
    for t in ths:
        t.join(30)
    lost = [x for st in calm_stats for x in st["lost"]]
    h.check(not lost and all(st["answered"] > 0 for st in calm_stats),
            f"fairness: every call of the 3 calm clients answered ({', '.join(str(st['answered']) for st in calm_stats)} calls, "
            f"slowest {max(st['worst'] for st in calm_stats):.2f} s) beside a client with {window} requests always outstanding",
            str(lost))
    h.check(not busy_stats["outstanding"] and busy_stats["answered"] > 0,
            f"fairness: the busy client's {busy_stats['answered']} requests all answered", f"{len(busy_stats['outstanding'])} unanswered")
    for sess in sessions:
        sess.close()
    h.teardown()


def scenario_n(h, trials=5, delay_s=0.25):
    """A request that arrives before the node has matched the client's reply reader is answered
    once that reader appears, not written to nobody: each trial's client writes its request as
    soon as its request writer is matched and creates its reply reader `delay_s` later (inside
    the node's 500 ms match wait). The reply must come, and be the right one."""
    h.open()
    node, desc, status, maps, m = h.serving_node(h.read(ROCKET + ".urdf"), h.path(ROCKET + ".yaml"), "gf_n")
    probe, _ = h.clients(node)
    if not hasattr(probe, "send_raw"):
        h.info("skipped: this transport cannot send raw request bytes")
        return
    import ros_types as rt
    from harness import Client

    pool, lines = rocket_pool(random.Random(1717), 1)
    import numpy as np

    ref = h.cli_eval(m.map_json, lines)[0]
    want = np.array([*ref["position"], *ref["orientation"]])
    req = tfo_raw_request(pool, 1)
    req_t, resp_t = rt.REGISTRY.services["geoflat_msgs/ToFlatOutput"]
    answered = 0
    for trial in range(trials):
        session = h.transport.open()
        c = Client(session, node.fqn + "/to_flat_output", req_t, resp_t, reader=False)
        h.require(c.wait_matched(15), f"late reader {trial}: request writer matched")
        c.send_raw(req)
        time.sleep(delay_s)
        c.attach_reader()
        data = c.await_reply(5.0)
        if data is not None:
            ok, msg, _robot, _gen, _frame, poses = tfo_raw_reply(data)
            h.require(ok and len(poses) == 1, f"late reader {trial}: the reply is a success with one pose", msg)
            h.require(float(np.max(np.abs(poses[0] - want))) <= 1e-12, f"late reader {trial}: the pose agrees with `geoflat eval`",
                      f"{poses[0]} vs {want}")
            answered += 1
        session.close()
    h.require(answered == trials, f"{answered} of {trials} requests asked before the reply reader existed were answered")
    # A bystander: while one client's reply waits for its reader, a ready client is answered at
    # once (the wait does not hold up the service), and the waiting reply still reaches its reader
    # when that appears. Were the service to wait in line, the bystander's answer would come only
    # when the 500 ms wait had run out, and the late reply would have gone to nobody.
    session = h.transport.open()
    late = Client(session, node.fqn + "/to_flat_output", req_t, resp_t, reader=False)
    h.require(late.wait_matched(15), "bystander: the late client's request writer matched")
    late.send_raw(req)
    # acknowledged: the node holds the late request before the bystander's
    from cyclonedds.util import duration
    h.require(late.writer.wait_for_acks(duration(seconds=5)), "bystander: the late request was acknowledged by the node")
    t0 = time.monotonic()
    data = probe.call_raw(req, 5.0)
    waited = time.monotonic() - t0
    h.require(data is not None and tfo_raw_reply(data)[0], "bystander: a ready client is answered while another reply waits for its reader")
    h.info(f"bystander answered in {waited * 1e3:.0f} ms while a reply waited for its reader")
    late.attach_reader()
    data = late.await_reply(5.0)
    h.require(data is not None and tfo_raw_reply(data)[0], "bystander: the waiting reply reaches its reader once it appears",
              f"the bystander waited {waited * 1e3:.0f} ms")
    session.close()


SCENARIOS = {"a": scenario_a, "b": scenario_b, "c": scenario_c, "d": scenario_d, "e": scenario_e, "f": scenario_f, "g": scenario_g,
             "i": scenario_i, "j": scenario_j, "k": scenario_k, "l": scenario_l, "m": scenario_m, "n": scenario_n,
             "s": scenario_s}
EXTRA = {"bench": scenario_bench, "bench_large": scenario_bench_large, "soak_victim": scenario_soak_victim}
# Scenarios that take the rest of the command line as their own arguments (fn.parse(argv)).
WITH_ARGS = {"bag_live": scenario_bag_live, "h": scenario_bag_live}


def _split_argv(argv):
    """(the harness's arguments, the scenario taking arguments or None, its arguments)."""
    i = 0
    while i < len(argv):
        t = argv[i]
        if t in ("--geoflat", "--repo"):
            i += 2
            continue
        if t in WITH_ARGS:
            return argv[:i], t, argv[i + 1:]
        i += 1
    return argv, None, []


def run(transport, messages, extra=None, description=None):
    """Parse the command line, run the scenarios, return the exit code."""
    global M
    M = messages
    extra = dict(EXTRA, **(extra or {}))
    ap = argparse.ArgumentParser(description=description or __doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--geoflat", required=True, help="the geoflat binary")
    ap.add_argument("--repo", required=True, help="the repository root (robots/, msg/)")
    ap.add_argument("-v", "--verbose", action="store_true", help="print details of passing checks too")
    ap.add_argument("scenarios", nargs="*", help=f"{', '.join(SCENARIOS)}, all, {', '.join(extra)}; "
                    f"last, with its own arguments: {' | '.join(WITH_ARGS)} ARGS... (see `bag_live --help`)")
    own, with_args, rest = _split_argv(sys.argv[1:])
    a = ap.parse_args(own)
    scenario_args = {}
    if with_args is not None:
        scenario_args[with_args] = WITH_ARGS[with_args].parse(rest)
    if not a.scenarios and with_args is None:
        ap.error("no scenario given")
    names = []
    for s in a.scenarios:
        if s == "all":
            names += list(SCENARIOS)
        elif s in SCENARIOS or s in extra:
            names.append(s)
        else:
            ap.error(f"unknown scenario {s!r}")
    if with_args is not None:
        names.append(with_args)
    h = Harness(transport, a.geoflat, a.repo, a.verbose)
    times = {}
    for name in names:
        h.scenario = name
        fn = SCENARIOS.get(name) or extra.get(name) or WITH_ARGS[name]
        print(f"=== {name}: {(fn.__doc__ or name).strip().splitlines()[0]}", flush=True)
        t0 = time.monotonic()
        try:
            if name in scenario_args:
                fn(h, scenario_args[name])
            else:
                fn(h)
        except Failed as e:
            print(f"     [{name}] scenario aborted after: {e}", flush=True)
        except Exception:  # noqa: BLE001
            h.check(False, "scenario ran without a harness exception", traceback.format_exc())
        finally:
            try:
                h.teardown()
            except Exception:  # noqa: BLE001
                h.check(False, "teardown", traceback.format_exc())
        times[name] = time.monotonic() - t0
        print(f"=== {name}: {times[name]:.1f} s", flush=True)
    print()
    if h.failures:
        print(f"FAILED: {len(h.failures)} check(s):")
        for f in h.failures:
            print("  " + f.splitlines()[0][:400])
        print(f"(node logs and maps kept in {h.tmp})")
        return 1
    shutil.rmtree(h.tmp, ignore_errors=True)
    print(f"all checks passed ({', '.join(f'{k} {v:.1f} s' for k, v in times.items())})")
    return 0

