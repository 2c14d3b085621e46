//! The ROS 2 shell: `--ros-args` ([`args`]), message types ([`msgs`]), what the node answers
//! ([`service`], pure functions of one map snapshot), the live flat-output stream ([`live`]) and the
//! node itself ([`node`], DDS wiring), with the REP-2011 type hashes its endpoints announce
//! ([`type_hash`]).

pub mod args;
pub mod live;
pub mod msgs;
pub mod node;
pub mod params;
pub mod rpc;
pub mod service;
pub mod type_hash;
