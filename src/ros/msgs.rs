//! ROS 2 message types as serde structs (CDR field order = declaration order), matching the standard
//! definitions (ROS 2 Jazzy) and `msg/` (geoflat_msgs) field for field.

use crate::pose::{WorldPose, WorldTwist};
use ros2_client::Message;
use serde::{Deserialize, Serialize};

/// A flat output as the node and `geoflat replay` publish it: the pose in `world_frame`, and the
/// TF frame `child_frame` at the same stamp (the joint state's).
pub fn flat_output_messages(y: &crate::stream::FlatOutputSample, world_frame: &str, child_frame: &str) -> (PoseStamped, TfMessage) {
    let header = Header { stamp: Time::from_nanos(y.stamp), frame_id: world_frame.to_string() };
    let [x, yy, z] = y.position;
    let [qx, qy, qz, qw] = y.orientation;
    let pose = Pose { position: Point { x, y: yy, z }, orientation: Quaternion { x: qx, y: qy, z: qz, w: qw } };
    let transform = Transform { translation: pose.position, rotation: pose.orientation };
    let tf = TfMessage { transforms: vec![TransformStamped { header: header.clone(), child_frame_id: child_frame.to_string(), transform }] };
    (PoseStamped { header, pose }, tf)
}

/// The FlatOutputMap message's winding of a section's initial map: turns per shape coordinate
/// and the one unit rotation axis they turn about, in the reference link's frame (+y for planar
/// robots).
pub fn winding_fields(w: &crate::section::Winding) -> (Vec<i32>, [f64; 3]) {
    (w.turns.clone(), w.axis)
}

macro_rules! messages {
    ($($t:ident),* $(,)?) => { $(impl Message for $t {})* };
}

/// builtin_interfaces/Time and Duration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    pub fn from_secs(t: f64) -> Time {
        if !t.is_finite() {
            return Time::default();
        }
        let sec = t.floor();
        let nanosec = ((t - sec) * 1e9).round().min(999_999_999.0) as u32;
        Time { sec: sec.clamp(i32::MIN as f64, i32::MAX as f64) as i32, nanosec }
    }
    pub fn secs(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
    /// Nanoseconds since the epoch (exact).
    pub fn nanos(&self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }
    pub fn from_nanos(ns: i64) -> Time {
        Time { sec: ns.div_euclid(1_000_000_000) as i32, nanosec: ns.rem_euclid(1_000_000_000) as u32 }
    }
    pub fn now() -> Time {
        let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        Time { sec: d.as_secs() as i32, nanosec: d.subsec_nanos() }
    }
}

pub type Duration = Time;

/// std_msgs/Header.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// std_msgs/String.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StringMsg {
    pub data: String,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

pub type Vector3 = Point;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

impl Quaternion {
    /// Rotation by `angle` about +y.
    pub fn about_y(angle: f64) -> Quaternion {
        let [x, y, z, w] = crate::pose::about_y(angle);
        Quaternion { x, y, z, w }
    }
    pub fn to_array(&self) -> [f64; 4] {
        [self.x, self.y, self.z, self.w]
    }
}

/// geometry_msgs/Pose.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// geometry_msgs/Twist.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

impl Twist {
    /// Planar rates (x, z, angle about +y) as a world-frame twist.
    pub fn planar(v: [f64; 3]) -> Twist {
        Twist::from(WorldTwist::planar(v))
    }
    pub fn to_planar(&self) -> [f64; 3] {
        WorldTwist::from(*self).to_planar()
    }
    pub fn is_finite(&self) -> bool {
        [self.linear.x, self.linear.y, self.linear.z, self.angular.x, self.angular.y, self.angular.z].iter().all(|v| v.is_finite())
    }
}

impl Point {
    pub fn to_array(&self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
    pub fn from_array([x, y, z]: [f64; 3]) -> Point {
        Point { x, y, z }
    }
}

impl Quaternion {
    pub fn from_array([x, y, z, w]: [f64; 4]) -> Quaternion {
        Quaternion { x, y, z, w }
    }
}

impl From<WorldPose> for Pose {
    fn from(p: WorldPose) -> Pose {
        Pose { position: Point::from_array(p.position), orientation: Quaternion::from_array(p.orientation) }
    }
}

impl From<Pose> for WorldPose {
    fn from(p: Pose) -> WorldPose {
        WorldPose { position: p.position.to_array(), orientation: p.orientation.to_array() }
    }
}

impl From<WorldPose> for Transform {
    fn from(p: WorldPose) -> Transform {
        Transform { translation: Point::from_array(p.position), rotation: Quaternion::from_array(p.orientation) }
    }
}

impl From<Transform> for WorldPose {
    fn from(t: Transform) -> WorldPose {
        WorldPose { position: t.translation.to_array(), orientation: t.rotation.to_array() }
    }
}

impl From<WorldTwist> for Twist {
    fn from(t: WorldTwist) -> Twist {
        Twist { linear: Point::from_array(t.linear), angular: Point::from_array(t.angular) }
    }
}

impl From<Twist> for WorldTwist {
    fn from(t: Twist) -> WorldTwist {
        WorldTwist { linear: t.linear.to_array(), angular: t.angular.to_array() }
    }
}

/// geometry_msgs/Transform.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// geometry_msgs/PoseStamped.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

/// A fixed float64[36] (row-major 6x6), serialized as a tuple like every fixed-size array in CDR.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Covariance(pub [f64; 36]);

impl Default for Covariance {
    fn default() -> Self {
        Covariance([0.0; 36])
    }
}

impl Serialize for Covariance {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        let mut t = s.serialize_tuple(36)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Covariance {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Covariance;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 float64")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> std::result::Result<Covariance, A::Error> {
                let mut c = [0.0; 36];
                for (i, slot) in c.iter_mut().enumerate() {
                    *slot = seq.next_element()?.ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance(c))
            }
        }
        d.deserialize_tuple(36, V)
    }
}

/// geometry_msgs/PoseWithCovariance.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    pub covariance: Covariance,
}

/// geometry_msgs/TwistWithCovariance.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    pub covariance: Covariance,
}

/// nav_msgs/Odometry.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}

/// geometry_msgs/TransformStamped.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

/// tf2_msgs/TFMessage.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}

/// sensor_msgs/JointState.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// trajectory_msgs/JointTrajectoryPoint.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectoryPoint {
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
    pub accelerations: Vec<f64>,
    pub effort: Vec<f64>,
    pub time_from_start: Duration,
}

/// trajectory_msgs/JointTrajectory.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectory {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub points: Vec<JointTrajectoryPoint>,
}

/// trajectory_msgs/MultiDOFJointTrajectoryPoint.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiDofJointTrajectoryPoint {
    pub transforms: Vec<Transform>,
    pub velocities: Vec<Twist>,
    pub accelerations: Vec<Twist>,
    pub time_from_start: Duration,
}

/// trajectory_msgs/MultiDOFJointTrajectory.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiDofJointTrajectory {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub points: Vec<MultiDofJointTrajectoryPoint>,
}

/// geoflat_msgs/FlatOutputMap.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FlatOutputMapMsg {
    pub header: Header,
    pub robot: String,
    pub generation: u32,
    pub verdict: String,
    pub reason: String,
    pub constraint_residual: f64,
    pub cost: f64,
    pub min_regularity: f64,
    /// The singular set of a `flat_except` map: fraction of S (0 without one).
    pub singular_fraction: f64,
    /// Its points, `shape_dimension` values each (empty without one).
    pub singular_points: Vec<f64>,
    /// Min and median regularity on the rest of S (NaN without a singular set).
    pub singular_min_regularity_elsewhere: f64,
    pub singular_median_regularity_elsewhere: f64,
    /// m and rad; NaN without an estimate.
    pub error_estimate_position: f64,
    pub error_estimate_angle: f64,
    pub group: String,
    pub shape_dimension: u32,
    pub shape_joints: Vec<String>,
    pub coordinates: Vec<String>,
    pub reference_link: String,
    /// Turns of the initial map per shape coordinate, about `winding_axis` (reference frame).
    pub winding_turns: Vec<i32>,
    pub winding_axis: [f64; 3],
    pub elements: u32,
    pub coefficients: Vec<f64>,
    pub map_json: String,
}

/// geoflat_msgs/LiftPoint.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LiftPoint {
    pub ok: bool,
    pub message: String,
    pub residual: f64,
    pub regularity: f64,
    pub input_residual: f64,
    pub inputs: Vec<f64>,
}

/// geoflat_msgs/srv/ToFlatOutput request.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ToFlatOutputRequest {
    pub configurations: Vec<JointState>,
    pub base_poses: Vec<Pose>,
}

/// geoflat_msgs/srv/ToFlatOutput response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ToFlatOutputResponse {
    pub success: bool,
    pub message: String,
    pub robot: String,
    pub generation: u32,
    pub frame_id: String,
    pub flat_outputs: Vec<Pose>,
}

/// geoflat_msgs/srv/LiftTrajectory request.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LiftTrajectoryRequest {
    pub trajectory: MultiDofJointTrajectory,
    pub jerks: Vec<Twist>,
    pub snaps: Vec<Twist>,
    pub seed: JointState,
}

/// geoflat_msgs/srv/LiftTrajectory response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LiftTrajectoryResponse {
    pub success: bool,
    pub message: String,
    pub robot: String,
    pub generation: u32,
    pub input_names: Vec<String>,
    pub joint_trajectory: JointTrajectory,
    pub base_trajectory: MultiDofJointTrajectory,
    pub points: Vec<LiftPoint>,
}

messages!(
    StringMsg,
    PoseStamped,
    Odometry,
    TfMessage,
    JointState,
    FlatOutputMapMsg,
    ToFlatOutputRequest,
    ToFlatOutputResponse,
    LiftTrajectoryRequest,
    LiftTrajectoryResponse
);
