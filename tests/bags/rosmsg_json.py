"""ROS 2 messages <-> JSON dicts with the rosbags typestore (ROS 2 Jazzy), for write_bag.py and
read_bag.py. A message is a dict of its fields; missing fields take their defaults, unknown
fields are an error. Numeric arrays and sequences are lists."""

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_typestore

NUMPY = {
    'bool': np.bool_, 'byte': np.uint8, 'char': np.uint8, 'octet': np.uint8,
    'int8': np.int8, 'uint8': np.uint8, 'int16': np.int16, 'uint16': np.uint16,
    'int32': np.int32, 'uint32': np.uint32, 'int64': np.int64, 'uint64': np.uint64,
    'float32': np.float32, 'float64': np.float64,
}
FLOATS = {'float32', 'float64'}


def typestore():
    return get_typestore(Stores.ROS2_JAZZY)


def _base(t, v):
    if t == 'string' or t == 'wstring':
        return str(v)
    if t in FLOATS:
        return float(v)
    if t == 'bool':
        return bool(v)
    return int(v)


def _default_base(t):
    return '' if t in ('string', 'wstring') else (0.0 if t in FLOATS else (False if t == 'bool' else 0))


def _value(ts, node, v, where):
    kind, detail = node
    if kind == Nodetype.BASE:
        return _base(detail[0], v)
    if kind == Nodetype.NAME:
        return from_json(ts, detail, v, where)
    sub, n = detail
    items = list(v)
    if kind == Nodetype.ARRAY and len(items) != n:
        raise ValueError(f'{where}: fixed array of {n}, got {len(items)} items')
    if sub[0] == Nodetype.BASE and sub[1][0] not in ('string', 'wstring'):
        return np.array([_base(sub[1][0], x) for x in items], dtype=NUMPY[sub[1][0]])
    return [_value(ts, sub, x, f'{where}[{i}]') for i, x in enumerate(items)]


def _default(ts, node):
    kind, detail = node
    if kind == Nodetype.BASE:
        return _default_base(detail[0])
    if kind == Nodetype.NAME:
        return {}
    sub, n = detail
    if kind == Nodetype.ARRAY:
        return [_default(ts, sub) for _ in range(n)]
    return []


def from_json(ts, typename, d, where=None):
    """The typestore message of `typename` from a dict of fields."""
    where = where or typename
    _, fields = ts.fielddefs[typename]
    names = {f for f, _ in fields}
    if unknown := set(d) - names:
        raise ValueError(f'{where}: unknown fields {sorted(unknown)} (fields: {[f for f, _ in fields]})')
    kwargs = {}
    for fname, node in fields:
        v = d.get(fname, _default(ts, node))
        kwargs[fname] = _value(ts, node, v, f'{where}.{fname}')
    return ts.types[typename](**kwargs)


def _json(ts, node, v):
    kind, detail = node
    if kind == Nodetype.BASE:
        return _base(detail[0], v)
    if kind == Nodetype.NAME:
        return to_json(ts, detail, v)
    sub, _ = detail
    if isinstance(v, np.ndarray):
        return v.tolist()
    return [_json(ts, sub, x) for x in v]


def to_json(ts, typename, msg):
    """A dict of the fields of a typestore message."""
    _, fields = ts.fielddefs[typename]
    return {fname: _json(ts, node, getattr(msg, fname)) for fname, node in fields}


def qos_json(q):
    return {
        'history': q.history.name.lower(), 'depth': q.depth,
        'reliability': q.reliability.name.lower(), 'durability': q.durability.name.lower(),
        'deadline': [q.deadline.sec, q.deadline.nsec], 'lifespan': [q.lifespan.sec, q.lifespan.nsec],
        'liveliness': q.liveliness.name.lower(),
        'liveliness_lease_duration': [q.liveliness_lease_duration.sec, q.liveliness_lease_duration.nsec],
        'avoid_ros_namespace_conventions': q.avoid_ros_namespace_conventions,
    }
