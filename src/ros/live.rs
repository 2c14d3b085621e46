//! The node's live flat-output stream: parameters, the buffer for messages that arrive before a
//! map, and the per-map [`FlatOutputStream`] (the same pairing as `geoflat replay`).

use super::args::{ParamValue, RosArgs};
use super::msgs::{JointState, Pose};
use super::service::Served;
use crate::error::{Error, Result};
use crate::stream::{BaseKind, BaseSample, DEFAULT_TOLERANCE, FlatOutputSample, FlatOutputStream, JointSample, StreamEvent};

/// Settings of the live flat-output stream (parameters).
#[derive(Clone, Debug)]
pub struct LiveSettings {
    pub joint_states_topic: String,
    pub base_topic: String,
    pub base_kind: BaseKind,
    pub tolerance: f64,
    pub child_frame: String,
    /// Subscribe joint states and base poses reliably (else best effort).
    pub reliable_inputs: bool,
}

impl LiveSettings {
    pub fn from_params(ros: &RosArgs, node: &str) -> Result<LiveSettings> {
        let string = |name: &str, default: &str| -> Result<String> {
            match ros.param(node, name) {
                None => Ok(default.to_string()),
                Some(ParamValue::String(v)) => Ok(v.clone()),
                Some(other) => Err(Error::Input(format!("parameter `{name}` must be a string, got {other:?}"))),
            }
        };
        let base_kind = match string("base_pose_type", "odometry")?.as_str() {
            "odometry" | "nav_msgs/msg/Odometry" => BaseKind::Odometry,
            "pose_stamped" | "geometry_msgs/msg/PoseStamped" => BaseKind::PoseStamped,
            other => {
                return Err(Error::Input(format!(
                    "parameter `base_pose_type` is '{other}': use `odometry` (nav_msgs/Odometry) or `pose_stamped` (geometry_msgs/PoseStamped)"
                )));
            }
        };
        let tolerance = match ros.param(node, "pairing_tolerance") {
            None => DEFAULT_TOLERANCE,
            Some(ParamValue::Double(v)) if *v >= 0.0 && v.is_finite() => *v,
            Some(ParamValue::Integer(v)) if *v >= 0 => *v as f64,
            Some(other) => return Err(Error::Input(format!("parameter `pairing_tolerance` must be a non-negative number of seconds, got {other:?}"))),
        };
        let reliable_inputs = match string("input_reliability", "reliable")?.as_str() {
            "reliable" => true,
            "best_effort" => false,
            other => return Err(Error::Input(format!("parameter `input_reliability` is '{other}': use `reliable` or `best_effort`"))),
        };
        Ok(LiveSettings {
            reliable_inputs,
            joint_states_topic: string("joint_states_topic", "/joint_states")?,
            base_topic: string("base_pose_topic", "/odom")?,
            base_kind,
            tolerance,
            child_frame: string("flat_output_frame", "flat_output")?,
        })
    }
}

pub fn joint_sample(js: &JointState) -> JointSample {
    JointSample { stamp: js.header.stamp.nanos(), names: js.name.clone(), positions: js.position.clone(), tag: 0 }
}

pub fn base_sample(stamp: i64, p: &Pose) -> BaseSample {
    BaseSample { stamp, position: [p.position.x, p.position.y, p.position.z], orientation: p.orientation.to_array() }
}

pub enum Incoming {
    Joints(JointSample),
    Base(BaseSample),
}

pub enum LiveEvent {
    Output(FlatOutputSample),
    Status(String),
}

/// Messages that arrive before a map is ready are buffered (up to this many), then replayed.
const MAX_BUFFERED: usize = 10_000;

/// The live stream's state across maps.
#[derive(Default)]
pub struct LiveState {
    generation: u32,
    stream: Option<FlatOutputStream>,
    buffer: std::collections::VecDeque<Incoming>,
    buffer_dropped: u64,
    last_base: Option<std::time::Instant>,
    /// Since when joint states have been waiting for base poses (set at the first tick that sees
    /// them pending).
    pending_since: Option<std::time::Instant>,
    reported_drops: u64,
    /// Whether the last published flat output's shape was inside the map's singular set.
    in_singular: bool,
}

impl LiveState {
    pub fn feed(&mut self, served: Option<&Served>, live: &LiveSettings, m: Incoming) -> Vec<LiveEvent> {
        let mut out = Vec::new();
        self.buffer.push_back(m);
        if self.buffer.len() > MAX_BUFFERED {
            self.buffer.pop_front();
            self.buffer_dropped += 1;
        }
        self.drain(served, live, &mut out);
        out
    }

    /// Run the buffered messages through the stream of the current map; without a usable map keep
    /// them (and say so once).
    fn drain(&mut self, served: Option<&Served>, live: &LiveSettings, out: &mut Vec<LiveEvent>) {
        let ev = match served.map(|s| (s.generation, s.evaluator())) {
            Some((g, Ok(ev))) => {
                if self.generation != g || self.stream.is_none() {
                    self.generation = g;
                    self.stream = Some(FlatOutputStream::new(ev, live.tolerance));
                    if self.buffer.len() > 1 {
                        out.push(LiveEvent::Status(format!("streaming: replaying {} message(s) buffered before the map was ready", self.buffer.len())));
                    }
                }
                ev
            }
            _ => {
                if self.buffer.len() == 1 {
                    out.push(LiveEvent::Status("buffering joint states until a flat-output map is ready".into()));
                }
                return;
            }
        };
        let Some(stream) = self.stream.as_mut() else { return };
        let mut events = Vec::new();
        for m in self.buffer.drain(..) {
            events.extend(match m {
                Incoming::Joints(j) => stream.push_joints(ev, j),
                Incoming::Base(b) => {
                    self.last_base = Some(std::time::Instant::now());
                    stream.push_base(ev, b)
                }
            });
        }
        self.collect(events, out);
    }

    /// Periodic work: replay buffered messages once a map is ready (even if nothing new comes),
    /// and decide joint states whose base pose is overdue: no base pose for half a second while
    /// they waited. The clock starts when joint states are first seen waiting, not at start-up, so
    /// base poses that start (or stay) late by less than that, e.g. while their writer is being
    /// discovered, still pair.
    pub fn tick(&mut self, served: Option<&Served>, live: &LiveSettings) -> Vec<LiveEvent> {
        let mut out = Vec::new();
        if !self.buffer.is_empty() {
            self.drain(served, live, &mut out);
        }
        let (Some(stream), Some(Ok(ev))) = (self.stream.as_mut(), served.map(|s| s.evaluator())) else { return out };
        if stream.pending() == 0 {
            self.pending_since = None;
            return out;
        }
        let since = *self.pending_since.get_or_insert_with(std::time::Instant::now);
        let quiet_from = self.last_base.map_or(since, |b| b.max(since));
        if quiet_from.elapsed().as_millis() >= 500 {
            let events = stream.flush(ev);
            self.pending_since = None;
            self.collect(events, &mut out);
        }
        out
    }

    fn collect(&mut self, events: Vec<StreamEvent>, out: &mut Vec<LiveEvent>) {
        for e in events {
            match e {
                StreamEvent::Output(y) => {
                    // Say so where the shape enters and leaves the singular set, not per message.
                    if y.singular != self.in_singular {
                        self.in_singular = y.singular;
                        out.push(LiveEvent::Status(if y.singular {
                            format!("streaming: the shape entered the map's singular set at stamp {} ns: the flat output is published, but its lift is singular there", y.stamp)
                        } else {
                            format!("streaming: the shape left the map's singular set at stamp {} ns", y.stamp)
                        }));
                    }
                    out.push(LiveEvent::Output(y))
                }
                StreamEvent::Dropped(d) => {
                    // Report the first drop and then every 100th, not every one.
                    self.reported_drops += 1;
                    if self.reported_drops == 1 || self.reported_drops.is_multiple_of(100) {
                        out.push(LiveEvent::Status(format!("streaming: {} joint state(s) dropped so far; latest: {}", self.reported_drops, d.reason)));
                    }
                }
            }
        }
    }
}
