#!/usr/bin/env bash
# The service benchmark of both mappings (README, "ROS 2 service benchmark"): 1000 ToFlatOutput
# calls with a 100-configuration batch (planar aerial manipulator), median and p99 round trip
#   - from rclpy (ROS 2 Kilted, Fast DDS: the Fast DDS mapping), message objects included,
#   - from Cyclone DDS Python (the Cyclone mapping), message objects included, and pre-serialized,
# each in a private network namespace, then the node-side time without DDS (benches/services.rs).
# Needs `bash .ci/setup --tests` (the two venvs) and a release build.
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release --bins -q
prefix="$PWD/target/rclpy_msgs"
LD_LIBRARY_PATH="$prefix/lib" PYTHONPATH="$prefix/lib/python3.11/site-packages" \
  bash tests/ros/run_in_netns.sh .venv-rclpy/bin/python tests/ros/test_rclpy.py --geoflat target/release/geoflat --repo . bench \
  | grep '^bench' | sed 's/^bench:/rclpy (Fast DDS):/'
bash tests/ros/run_in_netns.sh .venv/bin/python tests/ros/harness.py --geoflat target/release/geoflat --repo . bench \
  | grep '^bench' | sed 's/^bench:/Cyclone DDS Python:/'
cargo bench -q --bench services 2>/dev/null | grep '^services'
