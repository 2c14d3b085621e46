#!/usr/bin/env python3
"""The geoflat node scenarios (tests/ros/scenarios.py: a..g, bench) over rclpy, for a machine with
ROS 2 (Jazzy) and geoflat_msgs built from msg/:

    source /opt/ros/jazzy/setup.bash
    colcon build --base-paths msg && source install/setup.bash      # geoflat_msgs
    bash tests/ros/run_in_netns.sh python3 tests/ros/test_rclpy.py \
        --geoflat target/release/geoflat --repo . all

The same checks as harness.py (Cyclone DDS Python), with rclpy's publishers, subscriptions and
service clients instead: the node as a ROS 2 user sees it. The node speaks the Cyclone service
mapping, so rclpy runs on rmw_cyclonedds_cpp (set here unless RMW_IMPLEMENTATION says otherwise,
which then is reported). Like harness.py it only starts DDS inside the private network namespace of
tests/ros/run_in_netns.sh. Without rclpy it prints "skipped: rclpy not available" and exits 0.
"""
import os
import sys
import threading
import time
import types

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp")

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

if os.environ["RMW_IMPLEMENTATION"] != "rmw_cyclonedds_cpp":
    print(f"note: RMW_IMPLEMENTATION={os.environ['RMW_IMPLEMENTATION']}: the node's services use the Cyclone "
          "service mapping; other RMWs' clients may never get an answer", flush=True)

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
    def __init__(self, node, service, srv):
        self.service = service
        self.cli = node.create_client(SERVICES[srv], service)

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

    def client(self, service, srv):
        return Client(self.node, service, srv)

    def close(self):
        self.executor.shutdown(timeout_sec=2.0)
        self.thread.join(2.0)
        self.node.destroy_node()


class Transport:
    name = "rclpy"

    def open(self):
        return Session()


def main():
    rclpy.init(args=None)
    try:
        return S.run(Transport(), M, description=__doc__)
    finally:
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
