#!/usr/bin/env python3
"""Independent DDS test harness for `geoflat node` (Cyclone DDS Python as the ROS 2 peer).

    bash tests/ros/run_in_netns.sh .venv/bin/python tests/ros/harness.py \
        --geoflat target/release/geoflat --repo . all          # or: a b c ... | bench | selftest

Every DDS participant (this process and the node it starts) must live in a private network
namespace: run through tests/ros/run_in_netns.sh; the harness refuses to start otherwise.

Scenarios (one line per check, `ok` / `FAIL`; exit 1 if any check failed):
  a  robot_description latched before the node starts; late-joining map subscriber; status
  b  100-configuration ToFlatOutput batches vs `geoflat eval` (aerial manipulator, rocket), 1e-12
  c  LiftTrajectory vs `geoflat lift` (derivatives given; timed poses only), 1e-9
  d  swap of two URDFs under continuous calls: every answer is one map's, never a mix
  d     ... then unsolvable URDFs: status failed, the old map keeps serving
  e  bad requests, no map yet, joint-base refusals, cart-pole (verdict none, the node's own --urdf)
  f  SIGTERM / SIGINT: exit code 0 within 3 s (serving, waiting, just started; `geoflat --ros-args`)
  g  parameters: `problem` text from a --params-file, world_frame; a missing problem_file
  s  a spatial robot (SE(3), tilt-limited aerial manipulator at 4 elements): map fields, 3-D
     ToFlatOutput vs `geoflat eval`, 3-D LiftTrajectory vs `geoflat lift`, bad points flagged
  bench     1000 ToFlatOutput calls with a 100-configuration batch: median / p99 round trip
  selftest  the client against an in-process Python server stand-in (no node; debugging only)
  bag_live (h) [--problem P] [--mode raw|decoded] BAG...   (takes the rest of the command line)
            the live stream: a bag played (tests/ros/bag_player.py) into a node started without
            --urdf; /geoflat/flat_output and /tf recorded and compared message for message with
            `geoflat replay` of the same bag
"""
import os
import random
import struct
import sys
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import scenarios as S  # noqa: E402  (no DDS import in there)

S.ensure_isolated()

from cyclonedds.core import InstanceState, Policy, Qos, ReadCondition, SampleState, ViewState, WaitSet  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402
from cyclonedds._clayer import ddspy_take, ddspy_write  # noqa: E402

import ros_types as rt  # noqa: E402
from scenarios import qy  # noqa: E402

DOMAIN = int(os.environ.get("ROS_DOMAIN_ID", "42"))
ANY = SampleState.Any | ViewState.Any | InstanceState.Any

# --------------------------------------------------------------------------------------------------
# DDS plumbing


def latched_qos(depth=1):
    return Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(depth),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )


def stream_qos(depth=None):
    """The live stream's topics: reliable, volatile; KeepAll unless a depth is given (a recorder
    must not lose anything)."""
    return Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.Volatile,
        Policy.History.KeepAll if depth is None else Policy.History.KeepLast(depth),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )


def service_qos():
    # rmw_qos_profile_services_default is reliable, volatile, keep last 10; keep all is safe on our side.
    return Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.Volatile,
        Policy.History.KeepAll,
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )


class Dds:
    """One participant; close() deletes it (and with it every writer's latched data)."""

    def __init__(self):
        self.dp = DomainParticipant(DOMAIN)
        self.topics = {}
        self.players = []
        self._pub_reader = None
        self._pub_topics = set()

    def topic(self, name, typ):
        key = (name, typ.__idl_typename__)
        if key not in self.topics:
            self.topics[key] = Topic(self.dp, name, typ)
        return self.topics[key]

    def latched_writer(self, topic, typ):
        return DataWriter(self.dp, self.topic("rt" + topic, typ), qos=latched_qos(1))

    def sub(self, topic, typ, depth=20):
        return Sub(self, "rt" + topic, typ, depth)

    def stream_sub(self, topic, typ, depth=None):
        """A recorder: reliable, volatile, KeepAll (or KeepLast depth); .seen, .stamps (arrival times)."""
        return Sub(self, "rt" + topic, typ, depth, qos=stream_qos(depth))

    def wait_publications(self, topics, timeout_s=15.0):
        """True once this participant has discovered (SEDP) a writer on every ROS topic in `topics`.
        A reader created after that is matched to a proxy writer Cyclone already knows, so the
        writer's first heartbeat is not dropped as coming from an unknown writer (see
        scenario bag_live)."""
        from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication

        if self._pub_reader is None:
            self._pub_reader = BuiltinDataReader(self.dp, BuiltinTopicDcpsPublication)
        want = {"rt" + t for t in topics}
        end = time.monotonic() + timeout_s
        while True:
            for s in self._pub_reader.take(N=200):
                if getattr(s, "topic_name", None):
                    self._pub_topics.add(s.topic_name)
            if want <= self._pub_topics:
                return True
            if time.monotonic() > end:
                return False
            time.sleep(0.02)

    def bag_player(self, bag, mode="raw", topics=None):
        """A `ros2 bag play` stand-in in a participant of its own (tests/ros/bag_player.py)."""
        import bag_player

        p = bag_player.BagPlayer(bag, mode=mode, domain=DOMAIN, topics=topics)
        self.players.append(p)
        return p

    def client(self, service, srv, depth=None):
        """depth: accepted for the rclpy transport's signature; this client's reply reader always
        keeps all (service_qos)."""
        req_t, resp_t = rt.REGISTRY.services[f"geoflat_msgs/{srv}"]
        return Client(self, service, req_t, resp_t)

    def opaque_writer(self, service, srv, n):
        """An OpaqueWriter of n-byte request payloads for `service`."""
        return OpaqueWriter(service, srv, n)

    def close(self):
        for p in self.players:
            p.close()
        self.players = []
        dp, self.dp = self.dp, None
        self.topics = {}
        if dp is not None:
            dp.__del__()  # dds_delete on the participant: its endpoints go away now, not at GC


class OpaqueWriter:
    """A request writer that sends any n bytes as the payload: a type named like the service's
    request type whose only member is a uint8 array of n, which Cyclone serializes verbatim, in a
    participant of its own (the real type keeps its name in the main one). The binding's writer of
    the real type checks what it sends, so payloads that are not valid requests (truncated, counts
    past the end) can only be sent this way."""

    def __init__(self, service, srv, n):
        import dataclasses

        from cyclonedds.idl import types

        req_t, _ = rt.REGISTRY.services[f"geoflat_msgs/{srv}"]
        self.n = n
        self.typ = rt._idl_struct(f"Opaque{n}", req_t.__idl_typename__.replace(".", "::"), [("raw", types.array[types.uint8, n], dataclasses.field())])
        self.dp = DomainParticipant(DOMAIN)
        self.writer = DataWriter(self.dp, Topic(self.dp, f"rq{service}Request", self.typ), qos=service_qos())

    def wait_matched(self, timeout_s=10.0):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self.writer.get_matched_subscriptions():
                return True
            time.sleep(0.02)
        return False

    def write(self, payload):
        if len(payload) != self.n:
            raise ValueError(f"payload of {len(payload)} bytes for a writer of {self.n}")
        self.writer.write(self.typ(raw=bytes(payload)))

    def close(self):
        dp, self.dp = self.dp, None
        if dp is not None:
            dp.__del__()


class Sub(S.Waiting):
    """A reader that keeps everything it received (`seen`) and can wait for a sample."""

    def __init__(self, dds, dds_topic, typ, depth, qos=None):
        self.reader = DataReader(dds.dp, dds.topic(dds_topic, typ), qos=latched_qos(depth) if qos is None else qos)
        self.ws = WaitSet(dds.dp)
        self.rc = ReadCondition(self.reader, ANY)
        self.ws.attach(self.rc)
        self.seen = []
        self.arrivals = []  # monotonic time each sample of `seen` was taken

    def poll(self, timeout_s=0.0):
        if timeout_s > 0:
            self.ws.wait(duration(seconds=timeout_s))
        new = [s for s in self.reader.take(N=1000) if getattr(s, "sample_info", None) is not None and s.sample_info.valid_data]
        self.seen.extend(new)
        now = time.monotonic()
        self.arrivals.extend(now for _ in new)
        return new


    def matched(self):
        return len(self.reader.get_matched_publications())


class Client:
    """A ROS 2 service client over the Cyclone service mapping: request header (guid, seq) first,
    replies matched on it."""

    def __init__(self, dds, service, req_t, resp_t, reader=True):
        """reader=False: no reply reader until `attach_reader` (a client that asks before the node
        can have matched its reader: scenario n)."""
        self.service = service
        self.req_t, self.resp_t = req_t, resp_t
        self._dds = dds
        self.writer = DataWriter(dds.dp, dds.topic(f"rq{service}Request", req_t), qos=service_qos())
        self.reader = None
        if reader:
            self.attach_reader()
        self.guid = random.getrandbits(63) | 1
        self.seq = 0
        self.foreign = 0  # replies for other clients / old requests (ignored)

    def attach_reader(self):
        self.reader = DataReader(self._dds.dp, self._dds.topic(f"rr{self.service}Reply", self.resp_t), qos=service_qos())
        self.ws = WaitSet(self._dds.dp)
        self.rc = ReadCondition(self.reader, ANY)
        self.ws.attach(self.rc)

    def describe(self):
        return (f"request writer matched {len(self.writer.get_matched_subscriptions())} reader(s), "
                f"reply reader matched {len(self.reader.get_matched_publications())} writer(s)")

    def wait_matched(self, timeout_s=10.0):
        """True once the request writer and (if there is one) the reply reader are matched."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self.writer.get_matched_subscriptions() and (self.reader is None or self.reader.get_matched_publications()):
                return True
            time.sleep(0.02)
        return False

    def call_raw(self, template, timeout_s=10.0):
        """A call with a pre-serialized request (`template`: req.serialize(use_version_2=False)):
        only the header is patched and only the reply's header parsed, so the round trip measures
        the node and DDS rather than Python's CDR codec. Returns the reply's bytes or None."""
        self.send_raw(template)
        return self._await_raw(timeout_s)

    def send_raw(self, template):
        """Write a request like call_raw without waiting for its reply; returns its sequence number
        (the replies of several outstanding requests: take_raw)."""
        self.seq += 1
        buf = bytearray(template)
        buf += b"\0" * (-len(buf) % 4)
        struct.pack_into("<Qq" if buf[1] == 1 else ">Qq", buf, 4, self.guid, self.seq)
        ddspy_write(self.writer._ref, bytes(buf))
        return self.seq

    def take_raw(self, timeout_s=0.0):
        """The replies to this client's requests that arrived (waiting up to timeout_s for one):
        a list of (sequence number, reply bytes)."""
        if timeout_s > 0:
            self.ws.wait(duration(seconds=timeout_s))
        ret = ddspy_take(self.reader._ref, ANY, 1000)
        if isinstance(ret, int):
            raise RuntimeError(f"dds take failed: {ret}")
        mine = []
        for data, info in ret:
            if not info.valid_data:
                continue
            g, q = struct.unpack_from("<Qq" if data[1] == 1 else ">Qq", data, 4)
            if g == self.guid:
                mine.append((q, data))
            else:
                self.foreign += 1
        return mine

    def await_reply(self, timeout_s):
        """The bytes of the reply to the last request sent (send_raw), or None after timeout_s."""
        return self._await_raw(timeout_s)

    def _await_raw(self, timeout_s):
        """The bytes of the reply to request self.seq, or None after timeout_s."""
        end = time.monotonic() + timeout_s
        while True:
            ret = ddspy_take(self.reader._ref, ANY, 100)
            if isinstance(ret, int):
                raise RuntimeError(f"dds take failed: {ret}")
            for data, info in ret:
                if not info.valid_data:
                    continue
                g, q = struct.unpack_from("<Qq" if data[1] == 1 else ">Qq", data, 4)
                if g == self.guid and q == self.seq:
                    return data
                self.foreign += 1
            left = end - time.monotonic()
            if left <= 0:
                return None
            self.ws.wait(duration(seconds=min(left, 0.5)))

    def call_opaque(self, raw_writer, body, timeout_s=10.0):
        """Send `body` (the request payload after the encapsulation, its first 16 bytes the header,
        patched here) through an OpaqueWriter; returns the reply's bytes or None. A body shorter
        than a header is sent as it is and no reply is awaited (None)."""
        self.seq += 1
        buf = bytearray(body)
        if len(buf) < 16:
            raw_writer.write(bytes(buf))
            return None
        struct.pack_into("<Qq", buf, 0, self.guid, self.seq)
        raw_writer.write(bytes(buf))
        return self._await_raw(timeout_s)

    def call(self, req, timeout_s=10.0):
        """Send req, return the matching response or None on timeout."""
        self.seq += 1
        req.guid, req.seq = self.guid, self.seq
        self.writer.write(req)
        end = time.monotonic() + timeout_s
        while True:
            for s in self.reader.take(N=100):
                if getattr(s, "sample_info", None) is None or not s.sample_info.valid_data:
                    continue
                if s.guid == self.guid and s.seq == self.seq:
                    return s
                self.foreign += 1
            left = end - time.monotonic()
            if left <= 0:
                return None
            self.ws.wait(duration(seconds=min(left, 0.5)))


class Transport:
    name = "Cyclone DDS Python"

    def open(self):
        return Dds()


def scenario_selftest(h):
    """The client and the types against an in-process Python server stand-in (debugging only)."""
    d = h.open()
    req_r = DataReader(d.dp, d.topic("rq/standin/to_flat_outputRequest", rt.ToFlatOutput_Request), qos=service_qos())
    rep_w = DataWriter(d.dp, d.topic("rr/standin/to_flat_outputReply", rt.ToFlatOutput_Response), qos=service_qos())
    stop = threading.Event()

    def server():
        while not stop.is_set():
            for s in req_r.take(N=10):
                if not s.sample_info.valid_data:
                    continue
                out = [rt.Pose(position=rt.Point(x=sum(c.position), y=0.0, z=float(len(c.name))), orientation=qy(0.1)) for c in s.configurations]
                rep_w.write(rt.ToFlatOutput_Response(guid=s.guid, seq=s.seq, success=True, message="", robot="standin", generation=1,
                                                     frame_id="world", flat_outputs=out))
            time.sleep(0.001)

    th = threading.Thread(target=server, daemon=True)
    th.start()
    c = d.client("/standin/to_flat_output", "ToFlatOutput")
    h.require(c.wait_matched(5), "stand-in matched")
    for k in range(5):
        confs = [rt.JointState(name=["a", "b"], position=[k, 0.5])]
        r = c.call(rt.ToFlatOutput_Request(configurations=confs), 5)
        h.check(r is not None and r.seq == c.seq and abs(r.flat_outputs[0].position.x - (k + 0.5)) < 1e-15, f"stand-in call {k}")
    stop.set()
    th.join()
    # the latched topic between two participants
    d2 = Dds()
    w = d2.latched_writer("/standin_latched", rt.String)
    w.write(rt.String(data="hello"))
    time.sleep(0.2)
    s = d.sub("/standin_latched", rt.String)
    got = s.wait_for(lambda m: True, 5)
    h.check(got is not None and got.data == "hello", "latched sample reaches a late subscriber")
    d2.close()


if __name__ == "__main__":
    sys.exit(S.run(Transport(), rt, extra={"selftest": scenario_selftest}, description=__doc__))
