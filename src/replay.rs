//! Offline replay (`geoflat replay`): the flat output along a recorded flight. Reads a rosbag2 bag
//! (MCAP or sqlite3), takes the URDF from its robot_description (or the caller's), solves, runs the
//! recorded joint states and base poses through the same [`FlatOutputStream`] as the live node,
//! and writes the flat outputs and their TF frames to an MCAP bag or a CSV file.

use crate::bag::{BagMessage, BagReader, BagWriter, decode, encode, schemas};
use crate::error::{Error, Result, ShellError, ShellResult};
use crate::map::{FlatOutputMap, build_bundle};
use crate::problem::Problem;
use crate::ros::msgs::*;
use crate::section::Solver;
use crate::stream::{BaseKind, BaseSample, Dropped, FlatOutputSample, FlatOutputStream, JointSample, StreamEvent, StreamStats};
use std::path::Path;

/// Topic names and pairing (defaults as in the node).
#[derive(Clone, Debug)]
pub struct ReplayOptions {
    pub description_topic: String,
    pub joint_states_topic: String,
    pub base_topic: String,
    /// Pairing tolerance (s).
    pub tolerance: f64,
    pub output_topic: String,
    pub world_frame: String,
    pub child_frame: String,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions {
            description_topic: "/robot_description".into(),
            joint_states_topic: "/joint_states".into(),
            base_topic: "/odom".into(),
            tolerance: crate::stream::DEFAULT_TOLERANCE,
            output_topic: "/geoflat/flat_output".into(),
            world_frame: "world".into(),
            child_frame: "flat_output".into(),
        }
    }
}

/// What a replay produced.
pub struct Replay {
    pub map: FlatOutputMap,
    /// Flat outputs with the log time of their joint state.
    pub outputs: Vec<(u64, FlatOutputSample)>,
    pub dropped: Vec<Dropped>,
    pub warnings: Vec<String>,
    pub stats: StreamStats,
    pub messages: usize,
}

/// Progress of a replay, for the command line's progress bar.
pub enum ReplayProgress {
    Read { messages: usize },
    Solving { robot: String },
    Streaming { done: usize, total: usize },
}

const JOINT_STATE: &str = "sensor_msgs/msg/JointState";

fn expect_type(bag: &BagReader, topic: &str, allowed: &[&str]) -> Result<Option<String>> {
    match bag.topics().iter().find(|t| t.name == topic) {
        None => Ok(None),
        Some(t) if allowed.contains(&t.msg_type.as_str()) => Ok(Some(t.msg_type.clone())),
        Some(t) => Err(Error::Input(format!("topic {topic} has type {}, expected {}", t.msg_type, allowed.join(" or ")))),
    }
}

/// Replay a bag. `urdf` overrides the bag's robot_description.
pub fn replay(bag: &BagReader, urdf: Option<&str>, problem: &Problem, opts: &ReplayOptions, progress: &mut dyn FnMut(ReplayProgress)) -> Result<Replay> {
    let names: Vec<String> = bag.topics().iter().map(|t| format!("{} ({})", t.name, t.msg_type)).collect();
    expect_type(bag, &opts.description_topic, &["std_msgs/msg/String"])?;
    if expect_type(bag, &opts.joint_states_topic, &[JOINT_STATE])?.is_none() {
        return Err(Error::Input(format!("the bag has no {} topic (topics: {})", opts.joint_states_topic, names.join(", "))));
    }
    let base_type = expect_type(bag, &opts.base_topic, &["nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseStamped"])?;
    let topics = [opts.description_topic.as_str(), opts.joint_states_topic.as_str(), opts.base_topic.as_str()];
    let (messages, mut warnings) = bag.read(&topics);
    progress(ReplayProgress::Read { messages: messages.len() });

    let urdf = match urdf {
        Some(u) => u.to_string(),
        None => {
            let first = messages.iter().find(|m| m.topic == opts.description_topic);
            match first {
                None => {
                    return Err(Error::Input(format!(
                        "the bag has no {} message (topics: {}): give the URDF with --urdf",
                        opts.description_topic,
                        names.join(", ")
                    )));
                }
                Some(m) => decode::<StringMsg>(&m.data).map_err(|e| Error::Input(format!("{}: {e}", opts.description_topic)))?.data,
            }
        }
    };
    let bundle = build_bundle(&urdf, problem)?;
    progress(ReplayProgress::Solving { robot: bundle.model.name.clone() });
    let section = Solver::new(&bundle, &problem.solver)?.solve(&mut |_| {})?;
    let map = FlatOutputMap::new(&bundle, problem, &urdf, section);
    let ev = map.evaluator()?;
    if map.section.verdict.verdict == crate::section::VerdictKind::None {
        return Err(Error::Input(format!("robot '{}' has no geometric flat output ({}): nothing to replay", map.robot, map.section.verdict.reason)));
    }
    let mut stream = FlatOutputStream::new(&ev, opts.tolerance);
    if stream.needs_base() && base_type.is_none() {
        return Err(Error::Input(format!(
            "this robot has a free-flyer base, but the bag has no {} topic (topics: {}): give --base-topic",
            opts.base_topic,
            names.join(", ")
        )));
    }
    let base_kind = match base_type.as_deref() {
        Some("geometry_msgs/msg/PoseStamped") => BaseKind::PoseStamped,
        _ => BaseKind::Odometry,
    };
    let mut outputs = Vec::new();
    let mut dropped = Vec::new();
    let mut bad: usize = 0;
    let total = messages.len();
    let mut collect = |events: Vec<StreamEvent>, outputs: &mut Vec<(u64, FlatOutputSample)>| {
        for e in events {
            match e {
                StreamEvent::Output(y) => outputs.push((y.tag, y)),
                StreamEvent::Dropped(d) => dropped.push(d),
            }
        }
    };
    for (k, m) in messages.iter().enumerate() {
        if k % 4096 == 0 {
            progress(ReplayProgress::Streaming { done: k, total });
        }
        let events = if m.topic == opts.joint_states_topic {
            match decode::<JointState>(&m.data) {
                Ok(js) => stream.push_joints(&ev, JointSample { stamp: js.header.stamp.nanos(), names: js.name, positions: js.position, tag: m.log_time }),
                Err(e) => {
                    note_bad(&mut warnings, &mut bad, m, &e.to_string());
                    continue;
                }
            }
        } else if m.topic == opts.base_topic && stream.needs_base() {
            match base_sample(m, base_kind) {
                Ok(b) => stream.push_base(&ev, b),
                Err(e) => {
                    note_bad(&mut warnings, &mut bad, m, &e);
                    continue;
                }
            }
        } else {
            continue;
        };
        collect(events, &mut outputs);
    }
    collect(stream.flush(&ev), &mut outputs);
    progress(ReplayProgress::Streaming { done: total, total });
    if bad > 5 {
        warnings.push(format!("{} more message(s) could not be decoded", bad - 5));
    }
    Ok(Replay { map, outputs, dropped, warnings, stats: stream.stats, messages: total })
}

fn note_bad(warnings: &mut Vec<String>, bad: &mut usize, m: &BagMessage, e: &str) {
    *bad += 1;
    if *bad <= 5 {
        warnings.push(format!("{} message at log time {} ns skipped: {e}", m.topic, m.log_time));
    }
}

fn base_sample(m: &BagMessage, kind: BaseKind) -> std::result::Result<BaseSample, String> {
    let (stamp, p) = match kind {
        BaseKind::Odometry => {
            let o: Odometry = decode(&m.data).map_err(|e| e.to_string())?;
            (o.header.stamp, o.pose.pose)
        }
        BaseKind::PoseStamped => {
            let o: PoseStamped = decode(&m.data).map_err(|e| e.to_string())?;
            (o.header.stamp, o.pose)
        }
    };
    Ok(BaseSample { stamp: stamp.nanos(), position: [p.position.x, p.position.y, p.position.z], orientation: p.orientation.to_array() })
}

/// Write the flat outputs (and /tf) to a new MCAP bag directory.
pub fn write_bag(dir: &Path, r: &Replay, opts: &ReplayOptions) -> ShellResult<()> {
    let io = |e: crate::bag::BagError| ShellError::Write { path: dir.display().to_string(), source: std::io::Error::other(e.to_string()) };
    let mut w = BagWriter::create(dir).map_err(io)?;
    let pose = w.add_topic(&opts.output_topic, "geometry_msgs/msg/PoseStamped", schemas::POSE_STAMPED).map_err(io)?;
    let tf = w.add_topic("/tf", "tf2_msgs/msg/TFMessage", schemas::TF_MESSAGE).map_err(io)?;
    for (log_time, y) in &r.outputs {
        let (p, t) = flat_output_messages(y, &opts.world_frame, &opts.child_frame);
        w.write(pose, *log_time, &encode(&p).map_err(io)?).map_err(io)?;
        w.write(tf, *log_time, &encode(&t).map_err(io)?).map_err(io)?;
    }
    w.finish().map_err(io)
}

/// Write the flat outputs as CSV: stamp (sec, nanosec), position, orientation, and `singular` (1
/// where the shape is inside the map's singular set, else 0).
pub fn write_csv(path: &Path, r: &Replay) -> ShellResult<()> {
    let mut s = String::from("stamp_sec,stamp_nanosec,x,y,z,qx,qy,qz,qw,singular\n");
    for (_, y) in &r.outputs {
        let t = Time::from_nanos(y.stamp);
        let p = y.position;
        let q = y.orientation;
        s.push_str(&format!("{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{}\n", t.sec, t.nanosec, p[0], p[1], p[2], q[0], q[1], q[2], q[3], u8::from(y.singular)));
    }
    std::fs::write(path, s).map_err(|e| ShellError::Write { path: path.display().to_string(), source: e })
}
