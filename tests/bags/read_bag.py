"""Print a rosbag2 bag (directory) as JSON, read with the `rosbags` package.

    python read_bag.py BAG

Output: {"storage": ..., "message_count": ..., "start_time": ..., "duration": ..., "ros_distro": ...,
         "topics": [{"name", "type", "count", "digest", "serialization_format",
                     "qos": [...] (metadata.yaml), "storage_qos": [...] (storage file),
                     "msgdef_format", "msgdef_parses": bool,
                     "msgdef_matches_typestore": bool}],
         "messages": [{"topic", "time", "msg": {fields}}]}   (messages in log-time order)
"""

import json
import sys
from pathlib import Path

from rosbags.interfaces import MessageDefinitionFormat
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_types_from_msg

from rosmsg_json import qos_json, to_json, typestore


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    ts = typestore()
    with Reader(Path(sys.argv[1])) as r:
        storages = getattr(r.storage, 'storages', [])
        storage_conns = {c.topic: c for s in storages for c in s.connections}
        topics = []
        for c in r.connections:
            sc = storage_conns.get(c.topic)
            entry = {
                'name': c.topic, 'type': c.msgtype, 'count': c.msgcount, 'digest': c.digest,
                'serialization_format': c.ext.serialization_format,
                'qos': [qos_json(q) for q in c.ext.offered_qos_profiles],
                'storage_qos': [qos_json(q) for q in sc.ext.offered_qos_profiles] if sc else None,
                'msgdef_format': c.msgdef.format.name.lower(),
            }
            if c.msgdef.format == MessageDefinitionFormat.MSG:
                try:
                    parsed = get_types_from_msg(c.msgdef.data, c.msgtype)
                    entry['msgdef_parses'] = True
                    entry['msgdef_matches_typestore'] = all(
                        ts.fielddefs.get(name) == defn for name, defn in parsed.items())
                except Exception as exc:  # noqa: BLE001
                    entry['msgdef_parses'] = False
                    entry['msgdef_error'] = str(exc)
            topics.append(entry)
        messages = []
        for conn, t, raw in r.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            messages.append({'topic': conn.topic, 'time': t, 'msg': to_json(ts, conn.msgtype, msg)})
        out = {
            'storage': storages[0].__class__.__name__ if storages else None,
            'message_count': r.message_count, 'start_time': r.start_time,
            'duration': r.duration, 'ros_distro': r.ros_distro,
            'topics': topics, 'messages': messages,
        }
    json.dump(out, sys.stdout)
    print()


if __name__ == '__main__':
    main()
