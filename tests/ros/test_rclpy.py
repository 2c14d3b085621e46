#!/usr/bin/env python3
"""The geoflat node scenarios (tests/ros/scenarios.py: a..g, bench) over real rclpy, with its default
RMW (Fast DDS on Humble, Jazzy and Kilted). With the ROS 2 Kilted pip wheels and geoflat_msgs built
from msg/ (tests/ros/build_rclpy_env.sh, which .ci/setup runs):

    LD_LIBRARY_PATH=target/rclpy_msgs/lib PYTHONPATH=target/rclpy_msgs/lib/python3.11/site-packages \
      bash tests/ros/run_in_netns.sh .venv-rclpy/bin/python tests/ros/test_rclpy.py \
        --geoflat target/release/geoflat --repo . all

(or, on a ROS 2 installation: source it, `colcon build --base-paths msg`, source install/setup.bash
and run python3). The same checks as harness.py (Cyclone DDS Python), with rclpy's publishers,
subscriptions and service clients instead: the node as a ROS 2 user sees it; the node answers each
request in the service mapping it came in, so any RMW works. Like harness.py it only starts DDS
inside the private network namespace of tests/ros/run_in_netns.sh. Without rclpy it prints
"skipped: rclpy not available" and exits 0 (tests/ros_node.rs requires it to run when
GEOFLAT_RCLPY_PYTHON names a Python with rclpy, as .ci/test does).
"""
import os
import sys
import threading
import time
import types

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

try:
    import rclpy
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
except ImportError as e:
    print(f"skipped: rclpy not available ({e})")
    sys.exit(0)

try:
    from builtin_interfaces.msg import Duration, Time
    from geometry_msgs.msg import Point, Pose, Quaternion, Transform, Twist, Vector3
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Header, String
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
except ImportError as e:
    print(f"skipped: ROS 2 message packages not available ({e})")
    sys.exit(0)

try:
    from geoflat_msgs.msg import FlatOutputMap, LiftPoint
    from geoflat_msgs.srv import LiftTrajectory, ToFlatOutput
except ImportError as e:
    print(f"skipped: geoflat_msgs not available ({e}): build msg/ with colcon and source install/setup.bash")
    sys.exit(0)

import scenarios as S  # noqa: E402

S.ensure_isolated()

print(f"rclpy: RMW {rclpy.get_rmw_implementation_identifier() if hasattr(rclpy, 'get_rmw_implementation_identifier') else os.environ.get('RMW_IMPLEMENTATION', 'default')}", flush=True)

M = types.SimpleNamespace(
    Time=Time, Duration=Duration, Header=Header, String=String, Point=Point, Quaternion=Quaternion, Pose=Pose,
    Vector3=Vector3, Twist=Twist, Transform=Transform, JointState=JointState, JointTrajectoryPoint=JointTrajectoryPoint,
    JointTrajectory=JointTrajectory, MultiDOFJointTrajectoryPoint=MultiDOFJointTrajectoryPoint,
    MultiDOFJointTrajectory=MultiDOFJointTrajectory, FlatOutputMap=FlatOutputMap, LiftPoint=LiftPoint,
    ToFlatOutput_Request=ToFlatOutput.Request, ToFlatOutput_Response=ToFlatOutput.Response,
    LiftTrajectory_Request=LiftTrajectory.Request, LiftTrajectory_Response=LiftTrajectory.Response,
)
SERVICES = {"ToFlatOutput": ToFlatOutput, "LiftTrajectory": LiftTrajectory}


def latched_qos(depth=1):
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Writer:
    def __init__(self, node, topic, typ):
        self.pub = node.create_publisher(typ, topic, latched_qos(1))

    def write(self, msg):
        self.pub.publish(msg)


class Sub(S.Waiting):
    """Keeps everything received (`seen`, filled by poll) and can wait for a message."""

    def __init__(self, node, topic, typ, depth):
        self.seen = []
        self._new = []
        self._cond = threading.Condition()
        self.sub = node.create_subscription(typ, topic, self._cb, latched_qos(depth))

    def _cb(self, msg):
        with self._cond:
            self._new.append(msg)
            self._cond.notify_all()

    def poll(self, timeout_s=0.0):
        with self._cond:
            if not self._new and timeout_s > 0:
                self._cond.wait(timeout_s)
            new, self._new = self._new, []
        self.seen.extend(new)
        return new



class Client:
    def __init__(self, node, service, srv, depth=None):
        self.service = service
        if depth is None:  # rclpy's default service QoS (reliable, volatile, keep last 10)
            self.cli = node.create_client(SERVICES[srv], service)
        else:  # depth 0: keep all
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST if depth else HistoryPolicy.KEEP_ALL, depth=depth or 1,
                             reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
            self.cli = node.create_client(SERVICES[srv], service, qos_profile=qos)

    def describe(self):
        return f"rclpy client {self.service}: service_is_ready={self.cli.service_is_ready()}"

    def wait_matched(self, timeout_s=10.0):
        return self.cli.wait_for_service(timeout_sec=timeout_s)

    def call(self, req, timeout_s=10.0):
        done = threading.Event()
        fut = self.cli.call_async(req)
        fut.add_done_callback(lambda _f: done.set())
        if not done.wait(timeout_s):
            try:
                self.cli.remove_pending_request(fut)
            except Exception:  # noqa: BLE001
                pass
            return None
        return fut.result()


class Session:
    count = 0

    def __init__(self):
        Session.count += 1
        self.node = rclpy.create_node(f"geoflat_rclpy_test_{os.getpid()}_{Session.count}")
        self.executor = MultiThreadedExecutor(num_threads=4)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def latched_writer(self, topic, typ):
        return Writer(self.node, topic, typ)

    def sub(self, topic, typ, depth=20):
        return Sub(self.node, topic, typ, depth)

    def client(self, service, srv, depth=None):
        return Client(self.node, service, srv, depth)

    def close(self):
        self.executor.shutdown(timeout_sec=2.0)
        self.thread.join(2.0)
        self.node.destroy_node()


class Transport:
    name = "rclpy"

    def open(self):
        return Session()


def scenario_mixed(h, calls=1000):
    """A Fast DDS client (rclpy) and a Cyclone DDS client (Cyclone DDS Python) call one node at the
    same time, 1000 ToFlatOutput calls each: every answer is the right one for its own request."""
    import random

    import harness as cyclone  # the Cyclone DDS Python transport of tests/ros/harness.py
    import ros_types as rt

    rng = random.Random(20261215)
    h.open()
    node, _desc, _status, _maps, m = h.serving_node(h.read(S.AM + ".urdf"), h.path(S.AM + ".yaml"), "gf_mixed")
    # Every client's reply reader receives every client's replies (one reply topic per service, in
    # both mappings) and drops those of others only when it takes them. With rclpy's default depth
    # (keep last 10) a Fast DDS client whose Python executor falls behind a busy co-client loses
    # its own reply from its reader's history (measured: one call of the first ~80 lost in 4 of 4
    # runs; also with depth 100; none with 1000): a property of ROS 2 clients sharing a reply
    # topic, not of the node, so this client keeps all (as the Cyclone client of harness.py does).
    fast = h.dds.client(node.fqn + "/to_flat_output", "ToFlatOutput", depth=0)
    h.require(fast.wait_matched(15), "an rclpy (Fast DDS) client matched", fast.describe())
    cy = cyclone.Transport().open()
    try:
        cyc = cy.client(node.fqn + "/to_flat_output", "ToFlatOutput")
        h.require(cyc.wait_matched(15), "a Cyclone DDS client matched too", cyc.describe())
        # Each client cycles through batches of its own; the references come from `geoflat eval`.
        batches = {}
        for who, types in (("fast", M), ("cyclone", rt)):
            S.M = types  # random_configs builds the messages of the module-level M
            try:
                bs = [S.random_configs(rng, "am", 10) for _ in range(4)]
            finally:
                S.M = M
            batches[who] = [(types.ToFlatOutput_Request(configurations=b[0], base_poses=b[1]), h.cli_eval(m.map_json, b[2])) for b in bs]
        results = {"fast": [], "cyclone": []}
        wrong = {"fast": [], "cyclone": []}
        start = threading.Barrier(2)

        def caller(who, client):
            start.wait()
            for k in range(calls):
                req, ref = batches[who][k % 4]
                r = client.call(req, 10.0)
                ok = r is not None and r.success and r.robot == m.robot and S.poses_match(r.flat_outputs, ref, 1e-12)
                results[who].append(ok)
                if not ok:
                    wrong[who].append((k, "no reply" if r is None else f"success={r.success} {r.message!r} n={len(r.flat_outputs)}"))

        t0 = time.monotonic()
        ths = [threading.Thread(target=caller, args=a) for a in (("fast", fast), ("cyclone", cyc))]
        for t in ths:
            t.start()
        for t in ths:
            t.join(300)
        dt = time.monotonic() - t0
        for who in ("fast", "cyclone"):
            good = sum(results[who])
            h.check(len(results[who]) == calls and good == calls, f"{who} client: {calls} concurrent calls, every answer right",
                    f"{good} right of {len(results[who])} answered; wrong: {wrong[who][:5]}")
        h.info(f"{2 * calls} calls from both clients at once in {dt:.1f} s; replies the Cyclone client saw for others: {getattr(cyc, 'foreign', '?')}")
    finally:
        cy.close()


def scenario_discovery(h, trials=30, burst=20):
    """Nothing lost at discovery (Fast DDS writers): a latched robot_description published before
    the node starts is solving within 0.5 s of its start; a 20-message burst of joint states from
    a new writer, published as soon as it sees the node's reader, arrives whole (30 of 30)."""
    from geometry_msgs.msg import PoseStamped

    urdf = h.read(S.ROCKET + ".urdf")
    h.open()
    desc = h.dds.latched_writer("/robot_description", String)
    desc.write(String(data=urdf))
    time.sleep(0.3)
    delays = []
    for k in range(5):
        node = S.Node(h, name=f"gf_disc_{k}", ns="/harness", problem_file=h.path(S.ROCKET + ".yaml"))
        dt = None
        while time.monotonic() - node.started < 5.0:
            if "solving" in node.log_text():
                dt = time.monotonic() - node.started
                break
            time.sleep(0.005)
        delays.append(dt)
        node.stop()
    h.check(all(d is not None and d <= 0.5 for d in delays), "latched robot_description published before the node: solving within 0.5 s of its start (5 starts)",
            f"seconds: {[None if d is None else round(d, 3) for d in delays]}")
    h.info(f"start -> solving: {', '.join('-' if d is None else f'{d:.3f} s' for d in delays)}")
    h.teardown()

    h.open()
    node = S.Node(h, name="gf_burst", ns="/harness", urdf=h.path(S.ROCKET + ".urdf"), problem_file=h.path(S.ROCKET + ".yaml"))
    status = h.dds.sub(node.fqn + "/status", String)
    h.wait_status(status, lambda t: t.startswith("serving"), 30, node, "burst node serving")
    got, cond = [], threading.Condition()

    def on_output(msg):
        with cond:
            got.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
            cond.notify_all()

    rn = h.dds.node
    out_sub = rn.create_subscription(PoseStamped, node.fqn + "/flat_output", on_output,
                                     QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                                durability=DurabilityPolicy.VOLATILE))
    t0 = time.monotonic()
    while out_sub.get_publisher_count() < 1 and time.monotonic() - t0 < 10:
        time.sleep(0.01)
    complete, within_2s, counts = 0, 0, []
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
    for trial in range(trials):
        pub = rn.create_publisher(JointState, "/joint_states", qos)
        t0 = time.monotonic()
        while pub.get_subscription_count() < 1 and time.monotonic() - t0 < 10:
            time.sleep(0.0005)
        stamps = []
        for i in range(burst):
            ns_ = (1000 + trial) * 10**9 + i * 10**7
            stamps.append(ns_)
            js = JointState(name=["base_x", "base_z", "base_pitch"], position=[0.01 * i, 1.0, 0.1])
            js.header.stamp = Time(sec=ns_ // 10**9, nanosec=ns_ % 10**9)
            pub.publish(js)
        want = set(stamps)
        sent = time.monotonic()
        end = sent + 5.0
        fast = False
        with cond:
            while len(want & set(got)) < burst and time.monotonic() < end:
                cond.wait(0.05)
            n = len(want & set(got))
            fast = n == burst and time.monotonic() - sent <= 2.0
        counts.append(n)
        complete += n == burst
        within_2s += fast
        rn.destroy_publisher(pub)
    # Whole within 5 s (nothing lost); within 2 s, i.e. before Fast DDS's 3 s periodic heartbeat,
    # is reported: under load about 1 trial in 30 still waits for it (a discovery race, open).
    h.check(complete == trials, f"a {burst}-message burst from a new Fast DDS writer arrives whole ({trials} trials)",
            f"{complete} of {trials} whole; received per trial: {counts}")
    h.info(f"bursts whole: {complete} of {trials}; whole within 2 s: {within_2s} of {trials}")
    rn.destroy_subscription(out_sub)
    h.teardown()

    # Base poses late by a bounded amount (here 0.3 s behind the joint states, from the very first
    # one): every joint state still pairs.
    from nav_msgs.msg import Odometry

    h.open()
    rn = h.dds.node
    node, _desc, _status, _maps, m = h.serving_node(h.read(S.AM + ".urdf"), h.path(S.AM + ".yaml"), "gf_late_base")
    got.clear()
    out_sub = rn.create_subscription(PoseStamped, node.fqn + "/flat_output", on_output,
                                     QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                                durability=DurabilityPolicy.VOLATILE))
    js_pub = rn.create_publisher(JointState, "/joint_states", qos)
    odom_pub = rn.create_publisher(Odometry, "/odom", qos)
    t0 = time.monotonic()
    while (js_pub.get_subscription_count() < 1 or odom_pub.get_subscription_count() < 1 or out_sub.get_publisher_count() < 1) and time.monotonic() - t0 < 10:
        time.sleep(0.01)
    n_js = 10
    stamps = [(2000 * 10**9) + k * 2 * 10**7 for k in range(n_js)]
    for st in stamps:
        js = JointState(name=["arm_joint"], position=[0.3])
        js.header.stamp = Time(sec=st // 10**9, nanosec=st % 10**9)
        js_pub.publish(js)
        time.sleep(0.02)
    time.sleep(0.3 - 0.02 * n_js if 0.3 > 0.02 * n_js else 0.0)
    for st in stamps + [stamps[-1] + 10**8]:  # one more, past the tolerance, decides the last
        o = Odometry()
        o.header.stamp = Time(sec=st // 10**9, nanosec=st % 10**9)
        o.header.frame_id = "world"
        o.pose.pose.position.z = 1.0
        o.pose.pose.orientation.w = 1.0
        odom_pub.publish(o)
        time.sleep(0.02)
    end = time.monotonic() + 3.0
    with cond:
        while len(set(stamps) & set(got)) < n_js and time.monotonic() < end:
            cond.wait(0.05)
        n = len(set(stamps) & set(got))
    h.check(n == n_js, f"joint states whose base poses come 0.3 s late all pair ({n_js})", f"{n} of {n_js} flat outputs; node:\n{node.tail(8)}")


def scenario_params(h):
    """Parameter services (rcl_interfaces, from rclpy): list, get, get_types, describe; setting
    `elements` re-solves and swaps the map and is announced on /parameter_events; invalid values
    and read-only parameters are refused with the reason and nothing changes."""
    from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType, ParameterValue
    from rcl_interfaces.srv import DescribeParameters, GetParameters, GetParameterTypes, ListParameters, SetParameters, SetParametersAtomically

    h.open()
    node, _desc, _status, maps, m = h.serving_node(h.read(S.AM + ".urdf"), h.path(S.AM + ".yaml"), "gf_params")
    rn = h.dds.node
    events, cond = [], threading.Condition()

    def on_event(e):
        with cond:
            if e.node == node.fqn:
                events.append(e)
                cond.notify_all()

    rn.create_subscription(ParameterEvent, "/parameter_events", on_event,
                           QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                      durability=DurabilityPolicy.VOLATILE))

    def call(srv, name, req):
        cli = rn.create_client(srv, node.fqn + "/" + name)
        h.require(cli.wait_for_service(timeout_sec=15.0), f"~/{name} available")
        done = threading.Event()
        fut = cli.call_async(req)
        fut.add_done_callback(lambda _f: done.set())
        h.require(done.wait(10.0), f"~/{name} answers")
        return fut.result()

    def value(**kw):
        return ParameterValue(**kw)

    want = {node.fqn + "/" + n for n in ("to_flat_output", "lift_trajectory", "list_parameters", "get_parameters",
                                          "get_parameter_types", "describe_parameters", "set_parameters", "set_parameters_atomically")}
    by_node = set()
    t0 = time.monotonic()
    while not want <= by_node and time.monotonic() - t0 < 5:
        by_node = {n for n, _ in rn.get_service_names_and_types_by_node("gf_params", "/harness")}
        time.sleep(0.1)
    h.check(want <= by_node, "the graph lists the node's services under its name (get_service_names_and_types_by_node)",
            f"missing {sorted(want - by_node)}")
    names = call(ListParameters, "list_parameters", ListParameters.Request()).result.names
    h.check({"problem_file", "problem", "elements", "world_frame"} <= set(names), "list_parameters names the node's parameters", repr(names))
    got = call(GetParameters, "get_parameters", GetParameters.Request(names=["world_frame", "elements", "nope"])).values
    h.check([v.type for v in got] == [ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_NOT_SET, ParameterType.PARAMETER_NOT_SET]
            and got[0].string_value == "world", "get_parameters: world_frame 'world', elements and an unknown name not set",
            repr([(v.type, v.string_value) for v in got]))
    types = call(GetParameterTypes, "get_parameter_types", GetParameterTypes.Request(names=["problem_file"])).types
    h.check(list(types) == [ParameterType.PARAMETER_STRING], "get_parameter_types: problem_file is a string", repr(types))
    d = call(DescribeParameters, "describe_parameters", DescribeParameters.Request(names=["world_frame", "elements"])).descriptors
    h.check(d[0].read_only and not d[1].read_only and d[1].integer_range[0].to_value == 512, "describe_parameters: world_frame read-only, elements settable in 1..512")

    before = len(maps.seen)
    r = call(SetParameters, "set_parameters", SetParameters.Request(parameters=[
        Parameter(name="elements", value=value(type=ParameterType.PARAMETER_INTEGER, integer_value=0)),
        Parameter(name="world_frame", value=value(type=ParameterType.PARAMETER_STRING, string_value="map"))]))
    h.check(not r.results[0].successful and "1..=512" in r.results[0].reason, "elements := 0 refused with the reason", repr(r.results[0].reason))
    h.check(not r.results[1].successful and "read-only" in r.results[1].reason, "world_frame refused: read-only", repr(r.results[1].reason))
    r = call(SetParametersAtomically, "set_parameters_atomically", SetParametersAtomically.Request(parameters=[
        Parameter(name="elements", value=value(type=ParameterType.PARAMETER_INTEGER, integer_value=10)),
        Parameter(name="problem_file", value=value(type=ParameterType.PARAMETER_STRING, string_value="/nonexistent/p.yaml"))]))
    h.check(not r.result.successful and "/nonexistent/p.yaml" in r.result.reason, "atomic set with a missing problem_file refused", repr(r.result.reason))
    got = call(GetParameters, "get_parameters", GetParameters.Request(names=["elements"])).values
    time.sleep(0.5)
    maps.poll(0.1)
    h.check(got[0].type == ParameterType.PARAMETER_NOT_SET and len(maps.seen) == before and not events,
            "refusals change nothing (no value, no new map, no event)", f"elements type {got[0].type}, maps {len(maps.seen) - before}, events {len(events)}")

    r = call(SetParameters, "set_parameters", SetParameters.Request(parameters=[
        Parameter(name="elements", value=value(type=ParameterType.PARAMETER_INTEGER, integer_value=12))]))
    h.check(r.results[0].successful, "elements := 12 accepted", repr(r.results[0].reason))
    m2 = h.wait_map(maps, lambda x: x.generation == m.generation + 1, 30, node, "a new map after elements := 12")
    h.check(m2.elements == 12 and m2.robot == m.robot, "the new map has 12 elements, same robot", f"{m2.robot} {m2.elements}")
    with cond:
        cond.wait_for(lambda: events, 5.0)
    ev = events[0] if events else None
    h.check(ev is not None and [p.name for p in ev.new_parameters + ev.changed_parameters] == ["elements"]
            and (ev.new_parameters + ev.changed_parameters)[0].value.integer_value == 12, "/parameter_events announces elements = 12",
            repr(ev))
    tfo, _ = h.clients(node)
    confs, poses, lines = S.random_configs(__import__("random").Random(3), "am", 10)
    ref = h.cli_eval(m2.map_json, lines)
    r, _ = h.call(tfo, M.ToFlatOutput_Request(configurations=confs, base_poses=poses), "after the swap")
    h.check(r.success and r.generation == m2.generation and S.poses_match(r.flat_outputs, ref, 1e-12), "answers come from the new map")

    # The same parameter services in the Cyclone mapping (16-byte header), from Cyclone DDS Python.
    from dataclasses import dataclass, field
    from cyclonedds.idl import IdlStruct, types
    from cyclonedds.idl import annotations as annotate
    import harness as cyclone

    @dataclass
    @annotate.final
    class ParameterValue_(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
        type: types.uint8 = 0
        bool_value: bool = False
        integer_value: types.int64 = 0
        double_value: types.float64 = 0.0
        string_value: str = ""
        byte_array_value: types.sequence[types.uint8] = field(default_factory=list)
        bool_array_value: types.sequence[bool] = field(default_factory=list)
        integer_array_value: types.sequence[types.int64] = field(default_factory=list)
        double_array_value: types.sequence[types.float64] = field(default_factory=list)
        string_array_value: types.sequence[str] = field(default_factory=list)

    @dataclass
    @annotate.final
    class GetParameters_Request_(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Request_"):
        guid: types.uint64 = 0
        seq: types.int64 = 0
        names: types.sequence[str] = field(default_factory=list)

    @dataclass
    @annotate.final
    class GetParameters_Response_(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Response_"):
        guid: types.uint64 = 0
        seq: types.int64 = 0
        values: types.sequence[ParameterValue_] = field(default_factory=list)

    cy = cyclone.Transport().open()
    try:
        c = cyclone.Client(cy, node.fqn + "/get_parameters", GetParameters_Request_, GetParameters_Response_)
        h.require(c.wait_matched(15), "a Cyclone DDS client of ~/get_parameters matched", c.describe())
        r = c.call(GetParameters_Request_(names=["elements", "world_frame"]), 10.0)
        h.check(r is not None and [(v.type, v.integer_value, v.string_value) for v in r.values] == [(2, 12, ""), (4, 0, "world")],
                "get_parameters in the Cyclone mapping: elements 12, world_frame 'world'", repr(r))
    finally:
        cy.close()


def scenario_type_hashes(h):
    """REP-2011 type hashes: every endpoint of the node (topics, the service request and reply
    topics, /parameter_events, /rosout) announces the hash rclpy's own endpoint of the same type
    has (rosidl's), none INVALID; tf2_msgs/TFMessage (no wheel) against rosidl run over its .msg."""
    import json
    import subprocess
    from nav_msgs.msg import Odometry
    from geometry_msgs.msg import PoseStamped
    from rcl_interfaces.msg import Log, ParameterEvent
    from rcl_interfaces.srv import DescribeParameters, GetParameters, GetParameterTypes, ListParameters, SetParameters, SetParametersAtomically

    h.open()
    node, _desc, _status, _maps, _m = h.serving_node(h.read(S.AM + ".urdf"), h.path(S.AM + ".yaml"), "gf_hash")
    rn = h.dds.node
    probe_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE)

    def endpoints(topic, kind, dds=False):
        get = rn.get_publishers_info_by_topic if kind == "pub" else rn.get_subscriptions_info_by_topic
        return get(topic, no_mangle=dds)

    # The node's participant: the GUID prefix (first 12 bytes of the endpoint GID) of its status
    # writer. Every endpoint of that participant counts, also those ros2-client does not list
    # under the node's name (its own /parameter_events writer, ros_discovery_info).
    status_eps = [e for e in endpoints(node.fqn + "/status", "pub") if e.node_name == node.name]
    h.require(status_eps, "the node's status writer is in rclpy's graph", repr(endpoints(node.fqn + "/status", "pub")))
    participant = bytes(status_eps[0].endpoint_gid[:12])

    def node_hashes(topic, kind, dds=False, want=1, timeout_s=5.0):
        """The hashes (str) of the node's endpoints of `kind` on `topic`, waiting for `want` of them."""
        end = time.monotonic() + timeout_s
        while True:
            mine = [str(e.topic_type_hash) for e in endpoints(topic, kind, dds) if bytes(e.endpoint_gid[:12]) == participant]
            if len(mine) >= want or time.monotonic() > end:
                return mine
            time.sleep(0.1)

    def rclpy_hash(typ, probe):
        """The hash rclpy's own publisher of `typ` announces (a probe topic of this node)."""
        rn.create_publisher(typ, probe, probe_qos)
        infos = [e for e in rn.get_publishers_info_by_topic(probe) if e.node_name == rn.get_name()]
        return str(infos[0].topic_type_hash) if infos else "none"

    # rosidl's hash of tf2_msgs/TFMessage: its generator run over the upstream definition
    share = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(sys.executable))), "share")
    gen = subprocess.run([sys.executable, os.path.join(HERE, "rosidl_type_hash.py"), share, "tf2_msgs/msg/TFMessage"],
                         input="geometry_msgs/TransformStamped[] transforms\n", capture_output=True, text=True, timeout=60)
    tf_hash = json.loads(gen.stdout)["type_hashes"][0]["hash_string"] if gen.returncode == 0 else f"rosidl failed: {gen.stderr[-300:]}"

    # The live stream's endpoints exist once the node has matched nothing yet: subscriptions at
    # start, the flat output and /tf publishers too.
    f = node.fqn
    topics = [
        ("/robot_description", "sub", String, "String"),
        (f + "/status", "pub", String, "String"),
        (f + "/flat_output_map", "pub", FlatOutputMap, "FlatOutputMap"),
        ("/joint_states", "sub", JointState, "JointState"),
        ("/odom", "sub", Odometry, "Odometry"),
        (f + "/flat_output", "pub", PoseStamped, "PoseStamped"),
        ("/parameter_events", "pub", ParameterEvent, "ParameterEvent"),
        ("/rosout", "pub", Log, "Log"),
    ]
    for topic, kind, typ, label in topics:
        want = rclpy_hash(typ, f"/type_hash_probe/{label}")
        # /parameter_events: ros2-client's own writer and the node's
        got = node_hashes(topic, kind, want=2 if label == "ParameterEvent" else 1)
        h.check(want.startswith("RIHS01_") and got and all(g == want for g in got),
                f"{topic} ({label}, the node's {'publishers' if kind == 'pub' else 'subscription'}): type hash = rclpy's {want[:18]}...",
                f"node's {got}, rclpy's {want}")
    got = node_hashes("/tf", "pub")
    h.check(tf_hash.startswith("RIHS01_") and got and all(g == tf_hash for g in got),
            f"/tf (TFMessage): type hash = rosidl's {tf_hash[:18]}...", f"node's {got}, rosidl's {tf_hash}")
    # ros_discovery_info (rmw_dds_common/ParticipantEntitiesInfo): rclpy's participant writes it too
    ours = [str(e.topic_type_hash) for e in endpoints("ros_discovery_info", "pub", True) if bytes(e.endpoint_gid[:12]) != participant]
    got = node_hashes("ros_discovery_info", "pub", True)
    h.check(ours and ours[0].startswith("RIHS01_") and got and all(g == ours[0] for g in got),
            "ros_discovery_info (ParticipantEntitiesInfo): type hash = rclpy's participant's", f"node's {got}, rclpy's {ours}")

    # Services: the request reader carries the request type's hash, the reply writer the
    # response type's, as rclpy's own client's request writer and reply reader do.
    services = [("to_flat_output", ToFlatOutput), ("lift_trajectory", LiftTrajectory), ("list_parameters", ListParameters),
                ("get_parameters", GetParameters), ("get_parameter_types", GetParameterTypes),
                ("describe_parameters", DescribeParameters), ("set_parameters", SetParameters),
                ("set_parameters_atomically", SetParametersAtomically)]
    for name, srv in services:
        cli = rn.create_client(srv, f + "/" + name)
        h.require(cli.wait_for_service(timeout_sec=15.0), f"~/{name} available")
        rq, rr = "rq" + f + "/" + name + "Request", "rr" + f + "/" + name + "Reply"
        ours_rq = [str(e.topic_type_hash) for e in endpoints(rq, "pub", True) if e.node_name == rn.get_name()]
        ours_rr = [str(e.topic_type_hash) for e in endpoints(rr, "sub", True) if e.node_name == rn.get_name()]
        got_rq, got_rr = node_hashes(rq, "sub", True), node_hashes(rr, "pub", True)
        h.check(ours_rq and ours_rq[0].startswith("RIHS01_") and got_rq == ours_rq[:1] and ours_rr and got_rr == ours_rr[:1]
                and ours_rq[0] != ours_rr[0],
                f"~/{name} ({srv.__name__}): request reader and reply writer hashes = rclpy's client's (request, response types)",
                f"node's {got_rq} / {got_rr}, rclpy client's {ours_rq} / {ours_rr}")


def main():
    rclpy.init(args=None)
    try:
        return S.run(Transport(), M, extra={"mixed": scenario_mixed, "discovery": scenario_discovery, "params": scenario_params,
                                           "type_hashes": scenario_type_hashes}, description=__doc__)
    finally:
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
