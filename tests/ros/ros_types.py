"""ROS 2 message types as Cyclone DDS (Python) IDL structs, without a ROS install.

The standard messages are written by hand from the ROS 2 Jazzy definitions (field order and types as
in rcl_interfaces/common_interfaces). The geoflat_msgs types are generated at import time from the
interface package in <repo>/msg (msg/*.msg, srv/*.srv), so the harness always tests the contract as
written. Every type is @final: plain CDR (XCDR1) without DHEADERs, the only representation RustDDS
speaks. Service request/response types carry rmw_cyclonedds' 16-byte in-band header first
(`uint64 guid`, `int64 seq`), as the Cyclone service mapping puts it on the wire.

DDS type names follow rosidl: `<pkg>::msg::dds_::<Name>_`, `<pkg>::srv::dds_::<Srv>_Request_`.
"""

import dataclasses
import os
import re
from dataclasses import dataclass, field
from typing import Any, Dict, List, Tuple

from cyclonedds.idl import IdlStruct
from cyclonedds.idl import annotations as annotate
from cyclonedds.idl import types
from cyclonedds.idl._main import IdlMeta

# --------------------------------------------------------------------------------------------------
# Standard messages (ROS 2 Jazzy)


# builtin_interfaces/msg/Time: int32 sec, uint32 nanosec
@dataclass
@annotate.final
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: types.int32 = 0
    nanosec: types.uint32 = 0


# builtin_interfaces/msg/Duration: int32 sec, uint32 nanosec
@dataclass
@annotate.final
class Duration(IdlStruct, typename="builtin_interfaces::msg::dds_::Duration_"):
    sec: types.int32 = 0
    nanosec: types.uint32 = 0


# std_msgs/msg/Header: builtin_interfaces/Time stamp, string frame_id
@dataclass
@annotate.final
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


# std_msgs/msg/String: string data
@dataclass
@annotate.final
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str = ""


# geometry_msgs/msg/Point: float64 x, y, z
@dataclass
@annotate.final
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: types.float64 = 0.0
    y: types.float64 = 0.0
    z: types.float64 = 0.0


# geometry_msgs/msg/Quaternion: float64 x 0, y 0, z 0, w 1
@dataclass
@annotate.final
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: types.float64 = 0.0
    y: types.float64 = 0.0
    z: types.float64 = 0.0
    w: types.float64 = 1.0


# geometry_msgs/msg/Pose: Point position, Quaternion orientation
@dataclass
@annotate.final
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


# geometry_msgs/msg/Vector3: float64 x, y, z
@dataclass
@annotate.final
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: types.float64 = 0.0
    y: types.float64 = 0.0
    z: types.float64 = 0.0


# geometry_msgs/msg/Twist: Vector3 linear, Vector3 angular
@dataclass
@annotate.final
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


# geometry_msgs/msg/Transform: Vector3 translation, Quaternion rotation
@dataclass
@annotate.final
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


# sensor_msgs/msg/JointState: Header header, string[] name, float64[] position, velocity, effort
@dataclass
@annotate.final
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header = field(default_factory=Header)
    name: types.sequence[str] = field(default_factory=list)
    position: types.sequence[types.float64] = field(default_factory=list)
    velocity: types.sequence[types.float64] = field(default_factory=list)
    effort: types.sequence[types.float64] = field(default_factory=list)


# trajectory_msgs/msg/JointTrajectoryPoint: float64[] positions, velocities, accelerations, effort;
# builtin_interfaces/Duration time_from_start
@dataclass
@annotate.final
class JointTrajectoryPoint(IdlStruct, typename="trajectory_msgs::msg::dds_::JointTrajectoryPoint_"):
    positions: types.sequence[types.float64] = field(default_factory=list)
    velocities: types.sequence[types.float64] = field(default_factory=list)
    accelerations: types.sequence[types.float64] = field(default_factory=list)
    effort: types.sequence[types.float64] = field(default_factory=list)
    time_from_start: Duration = field(default_factory=Duration)


# trajectory_msgs/msg/JointTrajectory: Header header, string[] joint_names, JointTrajectoryPoint[] points
@dataclass
@annotate.final
class JointTrajectory(IdlStruct, typename="trajectory_msgs::msg::dds_::JointTrajectory_"):
    header: Header = field(default_factory=Header)
    joint_names: types.sequence[str] = field(default_factory=list)
    points: types.sequence[JointTrajectoryPoint] = field(default_factory=list)


# trajectory_msgs/msg/MultiDOFJointTrajectoryPoint: geometry_msgs/Transform[] transforms,
# geometry_msgs/Twist[] velocities, geometry_msgs/Twist[] accelerations, Duration time_from_start
@dataclass
@annotate.final
class MultiDOFJointTrajectoryPoint(IdlStruct, typename="trajectory_msgs::msg::dds_::MultiDOFJointTrajectoryPoint_"):
    transforms: types.sequence[Transform] = field(default_factory=list)
    velocities: types.sequence[Twist] = field(default_factory=list)
    accelerations: types.sequence[Twist] = field(default_factory=list)
    time_from_start: Duration = field(default_factory=Duration)


# trajectory_msgs/msg/MultiDOFJointTrajectory: Header header, string[] joint_names,
# MultiDOFJointTrajectoryPoint[] points
@dataclass
@annotate.final
class MultiDOFJointTrajectory(IdlStruct, typename="trajectory_msgs::msg::dds_::MultiDOFJointTrajectory_"):
    header: Header = field(default_factory=Header)
    joint_names: types.sequence[str] = field(default_factory=list)
    points: types.sequence[MultiDOFJointTrajectoryPoint] = field(default_factory=list)


# geometry_msgs/msg/PoseStamped: Header header, Pose pose
@dataclass
@annotate.final
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


# geometry_msgs/msg/PoseWithCovariance: Pose pose, float64[36] covariance (a fixed array: no length)
@dataclass
@annotate.final
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose = field(default_factory=Pose)
    covariance: types.array[types.float64, 36] = field(default_factory=lambda: [0.0] * 36)


# geometry_msgs/msg/TwistWithCovariance: Twist twist, float64[36] covariance
@dataclass
@annotate.final
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist = field(default_factory=Twist)
    covariance: types.array[types.float64, 36] = field(default_factory=lambda: [0.0] * 36)


# nav_msgs/msg/Odometry: Header header, string child_frame_id, PoseWithCovariance pose,
# TwistWithCovariance twist
@dataclass
@annotate.final
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)


# geometry_msgs/msg/TransformStamped: Header header, string child_frame_id, Transform transform
@dataclass
@annotate.final
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = field(default_factory=Transform)


# tf2_msgs/msg/TFMessage: geometry_msgs/TransformStamped[] transforms
@dataclass
@annotate.final
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: types.sequence[TransformStamped] = field(default_factory=list)


KNOWN: Dict[str, type] = {
    "builtin_interfaces/Time": Time,
    "builtin_interfaces/Duration": Duration,
    "std_msgs/Header": Header,
    "std_msgs/String": String,
    "geometry_msgs/Point": Point,
    "geometry_msgs/Quaternion": Quaternion,
    "geometry_msgs/Pose": Pose,
    "geometry_msgs/Vector3": Vector3,
    "geometry_msgs/Twist": Twist,
    "geometry_msgs/Transform": Transform,
    "sensor_msgs/JointState": JointState,
    "trajectory_msgs/JointTrajectoryPoint": JointTrajectoryPoint,
    "trajectory_msgs/JointTrajectory": JointTrajectory,
    "trajectory_msgs/MultiDOFJointTrajectoryPoint": MultiDOFJointTrajectoryPoint,
    "trajectory_msgs/MultiDOFJointTrajectory": MultiDOFJointTrajectory,
    "geometry_msgs/PoseStamped": PoseStamped,
    "geometry_msgs/PoseWithCovariance": PoseWithCovariance,
    "geometry_msgs/TwistWithCovariance": TwistWithCovariance,
    "nav_msgs/Odometry": Odometry,
    "geometry_msgs/TransformStamped": TransformStamped,
    "tf2_msgs/TFMessage": TFMessage,
}

# --------------------------------------------------------------------------------------------------
# A small .msg / .srv parser and type generator

# rosidl builtin types -> (IDL type for cyclonedds, default value)
BUILTIN: Dict[str, Tuple[Any, Any]] = {
    "bool": (bool, False),
    "byte": (types.byte, 0),
    "char": (types.uint8, 0),  # rosidl maps ROS 2 `char` to uint8
    "float32": (types.float32, 0.0),
    "float64": (types.float64, 0.0),
    "int8": (types.int8, 0),
    "uint8": (types.uint8, 0),
    "int16": (types.int16, 0),
    "uint16": (types.uint16, 0),
    "int32": (types.int32, 0),
    "uint32": (types.uint32, 0),
    "int64": (types.int64, 0),
    "uint64": (types.uint64, 0),
    "string": (str, ""),
    "wstring": (str, ""),
}

_FIELD = re.compile(
    r"^(?P<type>[A-Za-z_][A-Za-z0-9_]*(?:/[A-Za-z_][A-Za-z0-9_]*)?)"
    r"(?P<bound><=\d+)?"  # bounded string
    r"(?P<array>\[(?:<=)?\d*\])?"
    r"\s+(?P<name>[a-z][a-z0-9_]*)"
    r"(?P<rest>.*)$"
)


@dataclass
class FieldSpec:
    name: str
    base: str  # builtin name or "pkg/Type"
    array: str  # "" | "[]" | "[N]" | "[<=N]"
    string_bound: str  # "" | "<=N"


def _strip_comment(line: str) -> str:
    # A '#' inside a string default/constant would be mis-cut; the interface files here have none.
    return line.split("#", 1)[0].strip()


def parse_fields(text: str, package: str, where: str) -> List[FieldSpec]:
    """Fields of a .msg body (constants are skipped: they are not on the wire)."""
    out: List[FieldSpec] = []
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = _strip_comment(raw)
        if not line:
            continue
        m = _FIELD.match(line)
        if not m:
            raise ValueError(f"{where}:{lineno}: cannot parse field line {raw!r}")
        rest = m.group("rest").strip()
        if rest.startswith("="):
            continue  # constant: TYPE NAME=VALUE
        base = m.group("type")
        if base not in BUILTIN and "/" not in base:
            if base == "Header":  # ROS 1 legacy shorthand, still accepted by rosidl
                base = "std_msgs/Header"
            else:
                base = f"{package}/{base}"
        out.append(FieldSpec(m.group("name"), base, m.group("array") or "", m.group("bound") or ""))
    return out


def _idl_struct(class_name: str, typename: str, fields: List[Tuple[str, Any, Any]]) -> type:
    """An @final dataclass IdlStruct with defaults, like the hand-written ones above."""
    bases = (IdlStruct,)
    namespace = IdlMeta.__prepare__(class_name, bases, typename=typename)
    namespace["__module__"] = __name__
    for fname, ftype, default in fields:
        namespace["__annotations__"][fname] = ftype
        namespace[fname] = default
    cls = IdlMeta(class_name, bases, namespace, typename=typename)
    cls = annotate.final(cls)
    return dataclass(cls)


class Registry:
    """Types by "pkg/Name" (messages) and "pkg/Srv" -> (Request, Response) (services)."""

    def __init__(self, interface_dir: str, package: str = "geoflat_msgs"):
        self.dir = interface_dir
        self.package = package
        self.types: Dict[str, type] = dict(KNOWN)
        self.specs: Dict[str, List[FieldSpec]] = {}
        self.services: Dict[str, Tuple[type, type]] = {}
        msg_dir = os.path.join(interface_dir, "msg")
        srv_dir = os.path.join(interface_dir, "srv")
        self._pending: Dict[str, str] = {}
        for f in sorted(os.listdir(msg_dir)) if os.path.isdir(msg_dir) else []:
            if f.endswith(".msg"):
                with open(os.path.join(msg_dir, f)) as fh:
                    self._pending[f"{package}/{f[:-4]}"] = fh.read()
        for key in list(self._pending):
            self._resolve(key, [])
        for f in sorted(os.listdir(srv_dir)) if os.path.isdir(srv_dir) else []:
            if f.endswith(".srv"):
                with open(os.path.join(srv_dir, f)) as fh:
                    self._service(f[:-4], fh.read(), os.path.join(srv_dir, f))

    def _field_type(self, spec: FieldSpec, chain: List[str]) -> Tuple[Any, Any]:
        if spec.base in BUILTIN:
            t, d = BUILTIN[spec.base]
            if spec.string_bound:
                t = types.bounded_str[int(spec.string_bound[2:])]
            default: Any = dataclasses.field(default=d)
        else:
            t = self._resolve(spec.base, chain)
            default = dataclasses.field(default_factory=t)
        if spec.array:
            inner = spec.array[1:-1]
            if inner == "":
                t = types.sequence[t]
                default = dataclasses.field(default_factory=list)
            elif inner.startswith("<="):
                t = types.sequence[t, int(inner[2:])]
                default = dataclasses.field(default_factory=list)
            else:
                n = int(inner)
                elem_default = BUILTIN[spec.base][1] if spec.base in BUILTIN else None
                t = types.array[t, n]
                if elem_default is not None:
                    default = dataclasses.field(default_factory=lambda n=n, d=elem_default: [d] * n)
                else:
                    default = dataclasses.field(default_factory=lambda n=n, c=t: [c() for _ in range(n)])
        return t, default

    def _resolve(self, key: str, chain: List[str]) -> type:
        if key in self.types:
            return self.types[key]
        if key in chain:
            raise ValueError(f"recursive message definition: {' -> '.join(chain + [key])}")
        if key not in self._pending:
            raise ValueError(f"unknown message type {key!r} (known: {sorted(set(self.types) | set(self._pending))})")
        pkg, name = key.split("/")
        specs = parse_fields(self._pending[key], pkg, key)
        self.specs[key] = specs
        fields = [(s.name, *self._field_type(s, chain + [key])) for s in specs]
        cls = _idl_struct(name, f"{pkg}::msg::dds_::{name}_", fields)
        self.types[key] = cls
        return cls

    def _service(self, name: str, text: str, where: str) -> None:
        parts = re.split(r"^---\s*$", text, flags=re.M)
        if len(parts) != 2:
            raise ValueError(f"{where}: a service has exactly one '---' separator")
        out = []
        for part, suffix in zip(parts, ("Request", "Response")):
            specs = parse_fields(part, self.package, f"{where} ({suffix})")
            self.specs[f"{self.package}/{name}_{suffix}"] = specs
            header = [
                ("guid", types.uint64, dataclasses.field(default=0)),
                ("seq", types.int64, dataclasses.field(default=0)),
            ]
            for s in specs:
                if s.name in ("guid", "seq"):
                    raise ValueError(f"{where}: field name {s.name!r} clashes with the request header")
            fields = header + [(s.name, *self._field_type(s, [])) for s in specs]
            cls = _idl_struct(f"{name}_{suffix}", f"{self.package}::srv::dds_::{name}_{suffix}_", fields)
            self.types[f"{self.package}/{name}_{suffix}"] = cls
            out.append(cls)
        self.services[f"{self.package}/{name}"] = (out[0], out[1])


def _default_interface_dir() -> str:
    here = os.path.dirname(os.path.abspath(__file__))
    return os.environ.get("GEOFLAT_MSG_DIR", os.path.normpath(os.path.join(here, "..", "..", "msg")))


REGISTRY = Registry(_default_interface_dir())
FlatOutputMap = REGISTRY.types["geoflat_msgs/FlatOutputMap"]
LiftPoint = REGISTRY.types["geoflat_msgs/LiftPoint"]
ToFlatOutput_Request, ToFlatOutput_Response = REGISTRY.services["geoflat_msgs/ToFlatOutput"]
LiftTrajectory_Request, LiftTrajectory_Response = REGISTRY.services["geoflat_msgs/LiftTrajectory"]


if __name__ == "__main__":  # print the generated layout
    for key, specs in REGISTRY.specs.items():
        t = REGISTRY.types[key]
        print(f"{t.__idl_typename__}:")
        for f in dataclasses.fields(t):
            print(f"  {f.name}: {f.type}")
