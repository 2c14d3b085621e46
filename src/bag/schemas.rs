//! ros2msg schema texts as rosbag2's MCAP plugin writes them: the type's .msg file, then for each
//! dependency (depth first, each set in sorted order, each type once) a newline, a line of 80 `=`,
//! `MSG: pkg/Type` and that .msg file. The .msg texts are those of ROS 2 Jazzy.

macro_rules! sep {
    ($t:literal) => {
        concat!("\n================================================================================\nMSG: ", $t, "\n")
    };
}

macro_rules! time_msg {
    () => {
        "# This message communicates ROS Time defined here:\n\
# https://design.ros2.org/articles/clock_and_time.html\n\
\n\
# The seconds component, valid over all int32 values.\n\
int32 sec\n\
\n\
# The nanoseconds component, valid in the range [0, 1e9), to be added to the seconds component. \n\
# e.g.\n\
# The time -1.7 seconds is represented as {sec: -2, nanosec: 3e8}\n\
# The time 1.7 seconds is represented as {sec: 1, nanosec: 7e8}\n\
uint32 nanosec\n"
    };
}

macro_rules! header_msg {
    () => {
        "# Standard metadata for higher-level stamped data types.\n\
# This is generally used to communicate timestamped data\n\
# in a particular coordinate frame.\n\
\n\
# Two-integer timestamp that is expressed as seconds and nanoseconds.\n\
builtin_interfaces/Time stamp\n\
\n\
# Transform frame with which this data is associated.\n\
string frame_id\n"
    };
}

macro_rules! point_msg {
    () => {
        "# This contains the position of a point in free space\n\
float64 x\n\
float64 y\n\
float64 z\n"
    };
}

macro_rules! quaternion_msg {
    () => {
        "# This represents an orientation in free space in quaternion form.\n\
\n\
float64 x 0\n\
float64 y 0\n\
float64 z 0\n\
float64 w 1\n"
    };
}

macro_rules! vector3_msg {
    () => {
        "# This represents a vector in free space.\n\
\n\
# This is semantically different than a point.\n\
# A vector is always anchored at the origin.\n\
# When a transform is applied to a vector, only the rotational component is applied.\n\
\n\
float64 x\n\
float64 y\n\
float64 z\n"
    };
}

macro_rules! pose_msg {
    () => {
        "# A representation of pose in free space, composed of position and orientation.\n\
\n\
Point position\n\
Quaternion orientation\n"
    };
}

macro_rules! pose_stamped_msg {
    () => {
        "# A Pose with reference coordinate frame and timestamp\n\
\n\
std_msgs/Header header\n\
Pose pose\n"
    };
}

macro_rules! transform_msg {
    () => {
        "# This represents the transform between two coordinate frames in free space.\n\
\n\
Vector3 translation\n\
Quaternion rotation\n"
    };
}

macro_rules! transform_stamped_msg {
    () => {
        "# This expresses a transform from coordinate frame header.frame_id\n\
# to the coordinate frame child_frame_id at the time of header.stamp\n\
#\n\
# This message is mostly used by the\n\
# <a href=\"https://docs.ros.org/en/rolling/p/tf2/\">tf2</a> package.\n\
# See its documentation for more information.\n\
#\n\
# The child_frame_id is necessary in addition to the frame_id\n\
# in the Header to communicate the full reference for the transform\n\
# in a self contained message.\n\
\n\
# The frame id in the header is used as the reference frame of this transform.\n\
std_msgs/Header header\n\
\n\
# The frame id of the child frame to which this transform points.\n\
string child_frame_id\n\
\n\
# Translation and rotation in 3-dimensions of child_frame_id from header.frame_id.\n\
Transform transform\n"
    };
}

/// geometry_msgs/msg/PoseStamped.
pub const POSE_STAMPED: &str = concat!(
    pose_stamped_msg!(),
    sep!("geometry_msgs/Pose"),
    pose_msg!(),
    sep!("geometry_msgs/Point"),
    point_msg!(),
    sep!("geometry_msgs/Quaternion"),
    quaternion_msg!(),
    sep!("std_msgs/Header"),
    header_msg!(),
    sep!("builtin_interfaces/Time"),
    time_msg!(),
);

/// tf2_msgs/msg/TFMessage.
pub const TF_MESSAGE: &str = concat!(
    "geometry_msgs/TransformStamped[] transforms\n",
    sep!("geometry_msgs/TransformStamped"),
    transform_stamped_msg!(),
    sep!("geometry_msgs/Transform"),
    transform_msg!(),
    sep!("geometry_msgs/Quaternion"),
    quaternion_msg!(),
    sep!("geometry_msgs/Vector3"),
    vector3_msg!(),
    sep!("std_msgs/Header"),
    header_msg!(),
    sep!("builtin_interfaces/Time"),
    time_msg!(),
);

/// The schema text of a type this module has, by its ROS name (`pkg/msg/Type`).
pub fn for_type(msg_type: &str) -> Option<&'static str> {
    match msg_type {
        "geometry_msgs/msg/PoseStamped" => Some(POSE_STAMPED),
        "tf2_msgs/msg/TFMessage" => Some(TF_MESSAGE),
        _ => None,
    }
}

/// RIHS01 type description hashes (ROS 2 Jazzy) of common types, which rosbag2 records as
/// `type_description_hash` / `topic_type_hash`.
pub fn type_hash(msg_type: &str) -> Option<&'static str> {
    Some(match msg_type {
        "std_msgs/msg/String" => "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
        "std_msgs/msg/Header" => "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
        "sensor_msgs/msg/JointState" => "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
        "nav_msgs/msg/Odometry" => "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
        "geometry_msgs/msg/Pose" => "RIHS01_d501954e9476cea2996984e812054b68026ae0bfae789d9a10b23daf35cc90fa",
        "geometry_msgs/msg/PoseStamped" => "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
        "geometry_msgs/msg/PoseArray" => "RIHS01_af0cc36d190e104d546d168d6b39df04fa4b4ccecf59cb4c9ed328d3d5004aa0",
        "geometry_msgs/msg/Twist" => "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
        "geometry_msgs/msg/TransformStamped" => "RIHS01_0a241f87d04668d94099cbb5ba11691d5ad32c2f29682e4eb5653424bd275206",
        "tf2_msgs/msg/TFMessage" => "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
        "trajectory_msgs/msg/JointTrajectory" => "RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e",
        "trajectory_msgs/msg/MultiDOFJointTrajectory" => "RIHS01_3a18fd095292a65cfde8833c72985a30af981f3ec44494655c6267262b443a4a",
        _ => return None,
    })
}
