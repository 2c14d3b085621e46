"""Write a rosbag2 bag with the `rosbags` package from a JSON spec.

    python write_bag.py SPEC.json OUT_DIR --storage mcap|sqlite3

SPEC: {"topics": [{"name": "/joint_states", "type": "sensor_msgs/msg/JointState",
                   "latched": false}],
       "messages": [{"topic": "/joint_states", "time": 1700000000000000000,
                     "msg": {"header": {"stamp": {"sec": 1, "nanosec": 2}}, "name": ["j1"], ...}}]}
Types are built with the ROS 2 Jazzy typestore (std_msgs/msg/String, sensor_msgs/msg/JointState,
nav_msgs/msg/Odometry, geometry_msgs/msg/PoseStamped and any other type it knows); a message
dict lists fields (missing ones take their defaults). Messages are written in spec order.
"""

import argparse
import json
import sys
from pathlib import Path

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer

from rosmsg_json import from_json, typestore

INFINITE = QosTime(9223372036, 854775807)


def qos(latched):
    return Qos(
        QosHistory.UNKNOWN, 0, QosReliability.RELIABLE,
        QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
        INFINITE, INFINITE, QosLiveliness.AUTOMATIC, INFINITE, False,
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('spec')
    ap.add_argument('out')
    ap.add_argument('--storage', choices=['mcap', 'sqlite3'], default='mcap')
    args = ap.parse_args()
    spec = json.loads(Path(args.spec).read_text())
    ts = typestore()
    plugin = StoragePlugin.MCAP if args.storage == 'mcap' else StoragePlugin.SQLITE3
    with Writer(Path(args.out), version=9, storage_plugin=plugin) as w:
        conns = {}
        for t in spec['topics']:
            if t['type'] not in ts.types:
                sys.exit(f"write_bag.py: type {t['type']} is not in the ROS 2 Jazzy typestore")
            conns[t['name']] = w.add_connection(
                t['name'], t['type'], typestore=ts, offered_qos_profiles=[qos(t.get('latched', False))])
        for i, m in enumerate(spec['messages']):
            conn = conns.get(m['topic'])
            if conn is None:
                sys.exit(f"write_bag.py: messages[{i}] is on topic {m['topic']}, which is not in topics")
            msg = from_json(ts, conn.msgtype, m.get('msg', {}), f'messages[{i}]')
            w.write(conn, int(m['time']), ts.serialize_cdr(msg, conn.msgtype))


if __name__ == '__main__':
    main()
