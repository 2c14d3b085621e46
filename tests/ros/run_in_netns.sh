#!/usr/bin/env bash
# Run a command inside a private network namespace, so that DDS discovery (multicast on every
# interface) never leaves the test: `unshare -n` (needs root), `lo` up with MULTICAST, Cyclone DDS
# bound to `lo`, a fixed ROS_DOMAIN_ID. RustDDS (the node) only sees `lo` in there.
#   bash tests/ros/run_in_netns.sh CMD [ARGS...]
# With GEOFLAT_IN_NETNS=1 (already inside such a namespace) the command is run directly, but only
# after the same check: the namespace must have no interface other than `lo`.
set -euo pipefail
if [ "$#" -eq 0 ]; then
  echo "usage: $0 CMD [ARGS...]" >&2
  exit 64
fi
export CYCLONEDDS_URI='<CycloneDDS><Domain id="any"><General><Interfaces><NetworkInterface name="lo" multicast="true"/></Interfaces><AllowMulticast>true</AllowMulticast></General></Domain></CycloneDDS>'
export ROS_DOMAIN_ID=42
export RUST_LOG="${GEOFLAT_RUST_LOG:-warn,rustdds=error}"
inner='
  set -euo pipefail
  others=$(ip -o link show | awk -F": " "{print \$2}" | grep -vx lo || true)
  if [ -n "$others" ]; then
    echo "run_in_netns.sh: refusing to run: this network namespace has interfaces besides lo:" $others >&2
    exit 70
  fi
  ip link set lo up multicast on
  exec "$@"
'
if [ "${GEOFLAT_IN_NETNS:-0}" = 1 ]; then
  exec bash -c "$inner" run_in_netns "$@"
fi
export GEOFLAT_IN_NETNS=1
exec unshare -n -- bash -c "$inner" run_in_netns "$@"
