#!/usr/bin/env python3
"""A stand-in for `ros2 bag play` over Cyclone DDS Python: reads a rosbag2 bag (MCAP or sqlite3) with
the `rosbags` package and publishes every message on its topic at its recorded relative time
(log-time differences from the first message). Topics recorded with a transient_local offer
(robot_description) get a latched writer (reliable, transient_local, KeepLast 1); all others
reliable, volatile, KeepAll.

Two ways to publish:
  raw      the bag's CDR bytes as they are (what `ros2 bag play` does: it never decodes)
  decoded  rosbags' decoded message converted to the ros_types dataclass and written with it
Either way every message is first checked to encode with ros_types to exactly the bag's bytes
(`encode_mismatches`), so the dataclasses are tested against rosbags' own serializer.

    bash tests/ros/run_in_netns.sh .venv/bin/python tests/ros/bag_player.py BAG [--mode raw|decoded]

Every DDS participant must live in a private network namespace (tests/ros/run_in_netns.sh); this
module's entry point refuses to run otherwise, and the harness imports it only after its own check.
"""
import dataclasses
import os
import sys
import threading
import time
from pathlib import Path

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

import numpy as np  # noqa: E402
from rosbags.interfaces import QosDurability  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

import ros_types as rt  # noqa: E402


def ros_class(msgtype):
    """'sensor_msgs/msg/JointState' -> the ros_types dataclass (KeyError if there is none)."""
    pkg, _, name = msgtype.split("/")
    return rt.REGISTRY.types[f"{pkg}/{name}"]


def to_dataclass(msg):
    """A rosbags (typestore) message -> the ros_types dataclass with the same field values."""
    cls = ros_class(msg.__msgtype__)
    kwargs = {}
    for f in dataclasses.fields(cls):
        kwargs[f.name] = _convert(getattr(msg, f.name))
    return cls(**kwargs)


def _convert(v):
    if hasattr(v, "__msgtype__"):
        return to_dataclass(v)
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (list, tuple)):
        return [_convert(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


class BagPlayer:
    """Plays one bag from its own participant (like a separate `ros2 bag play` process).

    prepare (constructor): read and check every message; writers are created at once, so
    wait_matched() can wait for the subscribers before start(). start() plays in a thread;
    join() waits for the end; close() deletes the participant.
    """

    def __init__(self, bag, mode="raw", domain=None, topics=None):
        from cyclonedds.core import Policy, Qos
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.topic import Topic
        from cyclonedds.util import duration

        if mode not in ("raw", "decoded"):
            raise ValueError(f"mode {mode!r}: raw or decoded")
        self.bag = str(bag)
        self.mode = mode
        ts = get_typestore(Stores.ROS2_JAZZY)
        self.items = []  # (log_time ns, topic, raw bytes, dataclass or None)
        self.topics = {}  # name -> (msgtype, latched)
        self.encode_mismatches = []  # (index, topic, detail)
        self.counts = {}
        with Reader(Path(self.bag)) as r:
            for c in r.connections:
                latched = any(q.durability == QosDurability.TRANSIENT_LOCAL for q in c.ext.offered_qos_profiles)
                self.topics[c.topic] = (c.msgtype, latched)
            for i, (conn, t, raw) in enumerate(r.messages()):
                if topics is not None and conn.topic not in topics:
                    continue
                raw = bytes(raw)
                obj = to_dataclass(ts.deserialize_cdr(raw, conn.msgtype))
                enc = obj.serialize(use_version_2=False)
                if enc != raw:
                    k = next((j for j, (a, b) in enumerate(zip(enc, raw)) if a != b), min(len(enc), len(raw)))
                    self.encode_mismatches.append((i, conn.topic, f"ros_types {len(enc)} bytes vs bag {len(raw)} bytes, first difference at byte {k}"))
                self.items.append((t, conn.topic, raw, obj if mode == "decoded" else None))
                self.counts[conn.topic] = self.counts.get(conn.topic, 0) + 1
        self.items.sort(key=lambda x: x[0])  # Reader yields log-time order already; be sure
        self.dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "42")) if domain is None else domain)
        self.writers = {}
        for name, (msgtype, latched) in self.topics.items():
            if topics is not None and name not in topics:
                continue
            cls = ros_class(msgtype)
            if latched:
                qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal, Policy.History.KeepLast(1),
                          Policy.DataRepresentation(use_cdrv0_representation=True))
            else:
                qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile, Policy.History.KeepAll,
                          Policy.DataRepresentation(use_cdrv0_representation=True))
            self.writers[name] = DataWriter(self.dp, Topic(self.dp, "rt" + name, cls), qos=qos)
        self.thread = None
        self.started_at = None  # monotonic time of the first message
        self.finished_at = None
        self.published = 0
        self.max_late = 0.0  # worst lateness against the schedule (s)
        self.error = None
        self._stop = threading.Event()

    # ---- before playing
    def matched(self, name):
        return len(self.writers[name].get_matched_subscriptions())

    def wait_matched(self, names, timeout_s=15.0):
        """True once every writer in `names` (that the bag has) has a matched subscription."""
        names = [n for n in names if n in self.writers]
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if all(self.matched(n) for n in names):
                return True
            time.sleep(0.02)
        return False

    def describe(self):
        return ", ".join(f"{n} ({self.topics[n][0]}{', latched' if self.topics[n][1] else ''}): "
                         f"{self.counts.get(n, 0)} msgs, {self.matched(n)} matched" for n in self.writers)

    def duration_s(self):
        return (self.items[-1][0] - self.items[0][0]) / 1e9 if self.items else 0.0

    # ---- playing
    def start(self):
        self.thread = threading.Thread(target=self._run, name="bag-player", daemon=True)
        self.thread.start()

    def _run(self):
        from cyclonedds._clayer import ddspy_write

        try:
            if not self.items:
                return
            t_first = self.items[0][0]
            t0 = time.monotonic()
            self.started_at = t0
            for t, topic, raw, obj in self.items:
                if self._stop.is_set():
                    return
                due = t0 + (t - t_first) / 1e9
                while True:
                    left = due - time.monotonic()
                    if left <= 0:
                        break
                    time.sleep(left - 0.0005 if left > 0.002 else 0)
                self.max_late = max(self.max_late, time.monotonic() - due)
                w = self.writers[topic]
                if obj is None:
                    ddspy_write(w._ref, raw)
                else:
                    w.write(obj)
                self.published += 1
        except Exception as e:  # noqa: BLE001
            self.error = repr(e)
        finally:
            self.finished_at = time.monotonic()

    def done(self):
        return self.thread is not None and not self.thread.is_alive()

    def join(self, timeout_s=None):
        if self.thread is not None:
            self.thread.join(timeout_s)
        return self.done()

    def wait_for_acks(self, timeout_s=5.0):
        """True when every volatile writer's data was acknowledged by its readers."""
        from cyclonedds.util import duration

        ok = True
        for name, w in self.writers.items():
            if not self.topics[name][1]:
                ok = bool(w.wait_for_acks(duration(seconds=timeout_s))) and ok
        return ok

    def close(self):
        self._stop.set()
        if self.thread is not None:
            self.thread.join(5)
        dp, self.dp = self.dp, None
        self.writers = {}
        if dp is not None:
            dp.__del__()


def main():
    import argparse

    import scenarios as S

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bag")
    ap.add_argument("--mode", choices=["raw", "decoded"], default="raw")
    ap.add_argument("--wait", default="", help="comma-separated topics to wait for a subscriber on before playing")
    a = ap.parse_args()
    S.ensure_isolated()
    p = BagPlayer(a.bag, a.mode)
    print(f"bag {a.bag}: {len(p.items)} messages over {p.duration_s():.3f} s; {len(p.encode_mismatches)} ros_types encoding mismatches")
    if a.wait and not p.wait_matched([t for t in a.wait.split(",") if t], 30):
        sys.exit(f"no subscriber: {p.describe()}")
    p.start()
    p.join()
    print(f"published {p.published}, worst lateness {p.max_late * 1000:.2f} ms" + (f", error {p.error}" if p.error else ""))
    time.sleep(0.5)
    p.close()
    return 1 if p.error else 0


if __name__ == "__main__":
    sys.exit(main())
