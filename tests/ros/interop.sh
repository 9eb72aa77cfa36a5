#!/usr/bin/env bash
# DDS interop test of `twin node` against a real peer (Eclipse Cyclone DDS, PyPI
# `cyclonedds`), run ONLY inside a private network namespace that has nothing but
# loopback (multicast routed to lo), so nothing can reach any other address
# (interop-notes B.1). Needs root (unshare --net), a built target/debug/twin (or
# $TWIN) and .venv with tests/ros/requirements.txt and tests/python/requirements.txt
# (mcap-ros2-support reads the node's bag); .ci/run installs both.
#
#   tests/ros/interop.sh [OUTDIR]        # default out/ci/ros
#   RATE=500 tests/ros/interop.sh      # another publishing rate (the timings assume RTF=1)
#
# What it checks (peer.py test): the node's topics decode with the right frames and
# stamps; /twin/reset restarts the touchdown while /clock keeps counting; a velocity
# command shows up in /spacecraft/odom and in the wrench before the scheduled
# back-away could; thrust steps show up in /spacecraft/imu (latency measured); bad
# commands are rejected with a log line naming the field while publishing goes on; a
# 10 kHz, 5 s command flood is survived. Then: the node's report and log, and its bag.
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$PWD
out=${1:-out/ci/ros}

netns_name=interop
source tests/ros/netns.sh
export ROS_DOMAIN_ID=17          # not 0: the node must read it (ros2-client does not)
rate=${RATE:-1000}
rtf=${RTF:-1}
twin=${TWIN:-$root/target/debug/twin}
py=$root/.venv/bin/python
mkdir -p "$out"
rm -f "$out"/node.mcap "$out"/node.json "$out"/node.log "$out"/peer.json

echo "== twin node at $rate Hz, real-time factor $rtf, domain $ROS_DOMAIN_ID (netns, lo only)"
"$twin" node --localhost-only --rate "$rate" --real-time-factor "$rtf" \
  --duration 120 --record "$out/node.mcap" --json >"$out/node.json" 2>"$out/node.log" &
node=$!
trap 'kill -9 $node 2>/dev/null || true' EXIT

rc=0
timeout 90 "$py" tests/ros/peer.py test --domain "$ROS_DOMAIN_ID" --rate "$rate" --rtf "$rtf" --out "$out/peer.json" || rc=$?
kill -0 $node 2>/dev/null || { echo "interop: the node died during the test" >&2; tail -20 "$out/node.log" >&2; exit 1; }
kill -INT $node
node_rc=0
timeout 20 tail --pid=$node -f /dev/null || { echo "interop: the node did not stop on SIGINT" >&2; exit 1; }
wait $node || node_rc=$?
trap - EXIT
if [[ $rc != 0 ]]; then echo "interop: peer failed ($rc); node log tail:" >&2; tail -20 "$out/node.log" >&2; exit 1; fi
[[ $node_rc == 130 ]] || { echo "interop: node exit $node_rc, expected 130 (interrupted)" >&2; tail -20 "$out/node.log" >&2; exit 1; }

echo "== the node's report and log"
cat "$out/node.json"
"$py" - "$out/node.json" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1]))
assert r["interrupted"] and r["resets"] == 1, r
# the flood sends 45 000 good and 5 000 bad commands; a reliable keep-last-10 reader may
# lose some when the peer outruns it, but most must get through and be judged
assert r["commands_rejected"] >= 4 + 2500, f"bad commands rejected: {r['commands_rejected']}"
assert r["commands_accepted"] >= 100 + 22500, f"commands accepted: {r['commands_accepted']}"
assert r["publish_errors"] == 0, r["publish_errors"]
assert r["commands_applied"] == r["commands_accepted"] - r["commands_dropped"], r
assert r["command_latency_ms"]["n"] == r["commands_applied"], r["command_latency_ms"]
EOF
for field in '`velocity_mps.z` is NaN' '`mode` is 7' '`force_n.z` is 1000000000' '`force_n.x` is inf' \
             '`mode` is 9' '`velocity_mps.x/y` ignored' \
             '/spacecraft/cmd_vel: `twist.linear.z` is NaN' '/spacecraft/cmd_thrust: `wrench.force.z` is 1000000000'; do
  grep -qF "$field" "$out/node.log" || { echo "interop: no log line naming $field" >&2; exit 1; }
done
if grep -E 'panicked|ERROR twin' "$out/node.log"; then echo "interop: node errors" >&2; exit 1; fi

echo "== the node's bag"
"$py" tests/ros/peer.py check-bag "$out/node.mcap" --report "$out/node.json"
echo "== lockstep: twin node --paused, driven by its services"
"$twin" node --localhost-only --paused --rate 100 --duration 120 --json \
  >"$out/lockstep.json" 2>"$out/lockstep.log" &
node=$!
trap 'kill -9 $node 2>/dev/null || true' EXIT
rc=0
timeout 90 "$py" tests/ros/peer.py lockstep --domain "$ROS_DOMAIN_ID" --rate 100 || rc=$?
kill -INT $node
wait $node || true
trap - EXIT
if [[ $rc != 0 ]]; then echo "interop: lockstep peer failed ($rc); node log tail:" >&2; tail -20 "$out/lockstep.log" >&2; exit 1; fi
grep -qF '/twin/step: `samples` is 0' "$out/lockstep.log" || { echo "interop: no log line for the refused step" >&2; exit 1; }
if grep -E 'panicked|ERROR twin' "$out/lockstep.log"; then echo "interop: node errors (lockstep)" >&2; exit 1; fi
echo "== twin node on a DEM scenario: the grains as PointCloud2 on /dem/grains"
# the CI's small porous bed (.ci/run builds it first; built here on first use otherwise)
"$twin" node scenarios/dem_porous_p30.toml --localhost-only --real-time-factor 0 --duration 120 \
  --set regolith.bed=../out/ci/porous_ci.bed --set 'regolith.build.box_m=[0.4,0.4,0.15]' \
  --set dem.grains_hz=20 --json >"$out/dem.json" 2>"$out/dem.log" &
node=$!
trap 'kill -9 $node 2>/dev/null || true' EXIT
rc=0
# the grain count of that bed, from the CI's run on it (.ci/run), if there was one
grains=$("$py" -c 'import json,sys; print(json.load(open(sys.argv[1]))["grains"])' out/ci/dem_porous.json 2>/dev/null || echo 0)
timeout 110 "$py" tests/ros/peer.py grains --domain "$ROS_DOMAIN_ID" --hz 20 --clouds 3 --timeout 100 --grains "$grains" || rc=$?
kill -INT $node
wait $node || true
trap - EXIT
if [[ $rc != 0 ]]; then echo "interop: grains peer failed ($rc); node log tail:" >&2; tail -20 "$out/dem.log" >&2; exit 1; fi
if grep -E 'panicked|ERROR twin' "$out/dem.log"; then echo "interop: node errors (DEM)" >&2; exit 1; fi
echo "interop: ok ($out)"
