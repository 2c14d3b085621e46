#!/usr/bin/env bash
# Run the geoflat node alone on a shipped robot: it publishes the URDF on /robot_description itself
# (latched), solves it and serves /geoflat/to_flat_output and /geoflat/lift_trajectory.
#   launch_scripts/run_node.sh [planar_aerial_manipulator|planar_rocket|cartpole] [extra --ros-args ...]
# ROS_DOMAIN_ID is honoured. Stop with Ctrl-C (clean DDS shutdown).
set -euo pipefail
cd "$(dirname "$0")/.."
robot="${1:-planar_aerial_manipulator}"
shift || true
[ -f "robots/$robot.urdf" ] || { echo "unknown robot '$robot' (robots/: $(ls robots | sed -n 's/\.urdf$//p' | tr '\n' ' '))" >&2; exit 2; }
cargo build --release --quiet --bin geoflat
export RUST_LOG="${RUST_LOG:-warn,rustdds=error}"
exec target/release/geoflat node --urdf "robots/$robot.urdf" --ros-args -p "problem_file:=robots/$robot.yaml" "$@"
