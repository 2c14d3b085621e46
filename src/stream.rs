//! The flat output along recorded or live motion: joint states (and, for a free-flyer, base poses)
//! in, time-stamped flat-output poses out. Pure logic, shared by the ROS node (live) and
//! `geoflat replay` (offline), so both give the same answer for the same messages.
//!
//! Pairing rule (documented in the README): a joint state at stamp t is paired with the base pose
//! whose stamp is nearest to t, among those within `tolerance` (s). It is decided once a base pose
//! stamped at or after t + tolerance has arrived, or at [`FlatOutputStream::flush`] (end of a bag,
//! or when the live stream has been quiet); so the answer does not depend on how the two topics
//! interleave. Joint states with no base pose within the tolerance are dropped (never paired with a
//! stale pose); joint states missing a model joint, non-finite ones and ones not newer than the last
//! output are dropped, each with a reason. Names the model does not know are ignored (joint_states
//! often carry joints of other parts).

use crate::map::Evaluator;
use crate::pose::WorldPose;
use std::collections::VecDeque;

/// Default pairing tolerance between joint states and base poses (s).
pub const DEFAULT_TOLERANCE: f64 = 0.005;

/// Where a free-flyer's base pose comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BaseKind {
    /// nav_msgs/Odometry (pose.pose).
    Odometry,
    /// geometry_msgs/PoseStamped.
    PoseStamped,
}

/// Seconds of a nanosecond stamp, exactly (for messages).
fn secs(ns: i64) -> String {
    let frac = format!("{:09}", ns.rem_euclid(1_000_000_000));
    let frac = frac.trim_end_matches('0');
    format!("{}.{}", ns.div_euclid(1_000_000_000), if frac.is_empty() { "0" } else { frac })
}

/// Joint states held while waiting for base poses, at most.
pub const MAX_PENDING: usize = 10_000;

/// Base poses kept for pairing, at most.
pub const MAX_BASES: usize = 10_000;

/// A joint state: stamp (ns, as in the message header) and positions by name.
#[derive(Clone, Debug, PartialEq)]
pub struct JointSample {
    pub stamp: i64,
    pub names: Vec<String>,
    pub positions: Vec<f64>,
    /// The caller's tag (e.g. the bag log time), handed back with the result.
    pub tag: u64,
}

/// A base pose: stamp (ns), world position and orientation [qx, qy, qz, qw] (planar robots: a
/// rotation about +y, any norm; spatial robots: a unit quaternion, see [`WorldPose::write_base`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaseSample {
    pub stamp: i64,
    pub position: [f64; 3],
    pub orientation: [f64; 4],
}

/// A flat output at the joint state's stamp (ns; world frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlatOutputSample {
    pub stamp: i64,
    /// The joint state's tag.
    pub tag: u64,
    pub position: [f64; 3],
    pub orientation: [f64; 4],
    /// The shape is inside the singular set of a `flat_except` map: y is defined there and
    /// published, but the lift is singular (the services refuse such configurations).
    pub singular: bool,
}

/// Why a joint state gave no flat output.
#[derive(Clone, Debug, PartialEq)]
pub struct Dropped {
    pub stamp: i64,
    pub reason: String,
}

/// Counts for status lines and summaries.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StreamStats {
    pub published: u64,
    pub dropped: u64,
    pub out_of_order: u64,
    pub unpaired: u64,
    pub incomplete: u64,
    /// Published flat outputs whose shape is inside the map's singular set.
    pub singular: u64,
}

/// The pairing state for one map (mutable data beside the immutable evaluator).
pub struct FlatOutputStream {
    /// Pairing tolerance (ns).
    tolerance: i64,
    free_flyer: bool,
    /// Joint states waiting for their base pose (free-flyer only), in arrival order.
    pending: VecDeque<JointSample>,
    /// Base poses, sorted by stamp, trimmed behind the oldest pending joint state.
    bases: Vec<BaseSample>,
    newest_base: i64,
    /// Newest joint-state stamp seen (later ones are newer, or out of order).
    newest_joints: i64,
    last_output: i64,
    pub stats: StreamStats,
}

/// One result of feeding the stream.
#[derive(Clone, Debug, PartialEq)]
pub enum StreamEvent {
    Output(FlatOutputSample),
    Dropped(Dropped),
}

impl FlatOutputStream {
    /// A stream for the robot of `ev` (the evaluator is passed to every call, so the caller keeps
    /// ownership of the map).
    /// `tolerance` in seconds.
    pub fn new(ev: &Evaluator, tolerance: f64) -> FlatOutputStream {
        let free_flyer = ev.bundle.model.has_free_flyer();
        FlatOutputStream {
            tolerance: (tolerance * 1e9).round() as i64,
            free_flyer,
            pending: VecDeque::new(),
            bases: Vec::new(),
            newest_base: i64::MIN,
            newest_joints: i64::MIN,
            last_output: i64::MIN,
            stats: StreamStats::default(),
        }
    }

    pub fn needs_base(&self) -> bool {
        self.free_flyer
    }

    /// Joint states waiting for a base pose.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Feed a joint state.
    pub fn push_joints(&mut self, ev: &Evaluator, j: JointSample) -> Vec<StreamEvent> {
        let mut out = Vec::new();
        if !self.free_flyer {
            out.push(self.evaluate(ev, &j, None));
            return out;
        }
        self.newest_joints = self.newest_joints.max(j.stamp);
        self.pending.push_back(j);
        self.decide(ev, false, &mut out);
        // No base poses at all (wrong topic?): do not hold joint states forever.
        while self.pending.len() > MAX_PENDING {
            if let Some(old) = self.pending.pop_front() {
                self.stats.unpaired += 1;
                out.push(self.drop_with(
                    old.stamp,
                    format!(
                        "no base pose arrived for the joint state at t = {} ({MAX_PENDING} joint states waiting): check the base pose topic",
                        secs(old.stamp)
                    ),
                ));
            }
        }
        out
    }

    /// Feed a base pose (free-flyer).
    pub fn push_base(&mut self, ev: &Evaluator, b: BaseSample) -> Vec<StreamEvent> {
        let mut out = Vec::new();
        if !self.free_flyer {
            return out;
        }
        let at = self.bases.partition_point(|x| x.stamp <= b.stamp);
        self.bases.insert(at, b);
        self.newest_base = self.newest_base.max(b.stamp);
        self.decide(ev, false, &mut out);
        out
    }

    /// Decide every pending joint state with what has arrived (end of a bag, or a quiet stream).
    pub fn flush(&mut self, ev: &Evaluator) -> Vec<StreamEvent> {
        let mut out = Vec::new();
        self.decide(ev, true, &mut out);
        out
    }

    fn decide(&mut self, ev: &Evaluator, all: bool, out: &mut Vec<StreamEvent>) {
        while let Some(j) = self.pending.front() {
            if !all && self.newest_base < j.stamp.saturating_add(self.tolerance) {
                break;
            }
            let Some(j) = self.pending.pop_front() else { break };
            if j.stamp <= self.last_output {
                let e = self.out_of_order(&j);
                out.push(e);
                continue;
            }
            let best = self.bases.iter().filter(|b| b.stamp.abs_diff(j.stamp) <= self.tolerance as u64).min_by_key(|b| b.stamp.abs_diff(j.stamp)).copied();
            let ev = match best {
                Some(b) => self.evaluate(ev, &j, Some(&b)),
                None => {
                    self.stats.unpaired += 1;
                    self.drop_with(j.stamp, format!("no base pose within {} s of the joint state at t = {}", secs(self.tolerance), secs(j.stamp)))
                }
            };
            out.push(ev);
        }
        // Base poses older than every window a joint state can still need are dropped: pending
        // ones, and future ones (newer than every joint state seen, or else out of order). Base
        // poses may run ahead of the joint states; at most MAX_BASES are kept.
        let oldest_needed = self.pending.front().map_or(self.newest_joints, |j| j.stamp.min(self.newest_joints));
        let horizon = oldest_needed.saturating_sub(self.tolerance);
        let mut keep_from = self.bases.partition_point(|b| b.stamp < horizon);
        keep_from = keep_from.max(self.bases.len().saturating_sub(MAX_BASES));
        self.bases.drain(..keep_from);
    }

    fn out_of_order(&mut self, j: &JointSample) -> StreamEvent {
        self.stats.out_of_order += 1;
        let last = secs(self.last_output);
        self.drop_with(j.stamp, format!("joint state at t = {} is not newer than the last flat output (t = {last}): out of order, skipped", secs(j.stamp)))
    }

    fn drop_with(&mut self, stamp: i64, reason: String) -> StreamEvent {
        self.stats.dropped += 1;
        StreamEvent::Dropped(Dropped { stamp, reason })
    }

    fn evaluate(&mut self, ev: &Evaluator, j: &JointSample, base: Option<&BaseSample>) -> StreamEvent {
        if j.stamp <= self.last_output {
            return self.out_of_order(j);
        }
        match Self::configuration(ev, j, base) {
            Err(reason) => {
                self.stats.incomplete += 1;
                self.drop_with(j.stamp, reason)
            }
            Ok(q) => {
                let y = ev.flat_output(&q);
                let WorldPose { position, orientation } = ev.pose(&y);
                self.last_output = j.stamp;
                self.stats.published += 1;
                let singular = ev.check_regular(&q).is_err();
                self.stats.singular += u64::from(singular);
                StreamEvent::Output(FlatOutputSample { stamp: j.stamp, tag: j.tag, position, orientation, singular })
            }
        }
    }

    fn configuration(ev: &Evaluator, j: &JointSample, base: Option<&BaseSample>) -> Result<Vec<f64>, String> {
        let m = &ev.bundle.model;
        if j.names.len() != j.positions.len() {
            return Err(format!("joint state at t = {}: {} names but {} positions", secs(j.stamp), j.names.len(), j.positions.len()));
        }
        let mut q = vec![f64::NAN; m.nq()];
        for (n, p) in j.names.iter().zip(&j.positions) {
            if let Some(c) = m.coord_of_joint(n) {
                if m.joints[m.coords[c]].is_virtual {
                    continue;
                }
                q[c] = *p;
            }
        }
        if let Some(b) = base {
            let pose = WorldPose { position: b.position, orientation: b.orientation };
            pose.write_base(m, &mut q).map_err(|e| format!("base pose at t = {}: {e}", secs(b.stamp)))?;
        }
        let missing: Vec<&str> = (0..m.nq()).filter(|&c| q[c].is_nan()).map(|c| m.coord_name(c)).collect();
        if !missing.is_empty() {
            return Err(format!("joint state at t = {} lacks {}: skipped (a flat output needs every joint)", secs(j.stamp), missing.join(", ")));
        }
        if q.iter().any(|v| !v.is_finite()) {
            return Err(format!("joint state at t = {} is not finite", secs(j.stamp)));
        }
        Ok(q)
    }
}
