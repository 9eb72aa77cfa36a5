#!/usr/bin/env bash
# DDS test of `twin estimate` beside `twin node` with a Cyclone DDS peer reading the estimates,
# ONLY inside a private network namespace with nothing but loopback (as tests/ros/interop.sh).
# Needs root (unshare --net), a built target/debug/twin (or $TWIN) and .venv with
# tests/ros/requirements.txt.
#
#   tests/ros/estimate.sh [OUTDIR]       # default out/ci/estimate
#
# What it checks:
# 1. `twin node` publishes the flight-like touchdown of scenarios/tag_flight.toml (the shipped
#    bag's) in real time; `twin estimate` (default site, as for a flight bag) finds contact
#    and publishes at least 5 live estimates (their latency reported; the median under 2 s, a
#    bound that holds under load: about 0.8 s on a quiet machine), narrowing, and a final one
#    whose 90% interval of the drag product holds the true tan(phi) P rho_g; a reader that
#    joins late gets the final (peer.py estimates). `twin replay` of the estimator's bag
#    (closed on Ctrl-C) gives the final estimate's numbers exactly.
# 2. `twin estimate` and a Cyclone peer beside `twin replay bags/tag.mcap --play --clock`: the
#    peer gets every odometry message with the bag's values and /clock with its times; the
#    final estimate is `twin replay bags/tag.mcap` exactly.
# 3. `twin replay bags/tag.mcap --publish`: a reader that joins late gets the estimate.
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$PWD
out=${1:-out/ci/estimate}

netns_name=estimate
source tests/ros/netns.sh
export ROS_DOMAIN_ID=23
twin=${TWIN:-$root/target/debug/twin}
py=$root/.venv/bin/python
scenario=scenarios/tag_flight.toml
mkdir -p "$out"
rm -f "$out"/*.mcap "$out"/*.json "$out"/*.log

truth=$("$py" - "$scenario" <<'PY'
import math, sys, tomllib
r = tomllib.load(open(sys.argv[1], "rb"))["regolith"]
print(math.tan(math.radians(r["friction_angle_deg"])) * r["packing_fraction"] * r["grain_density_kg_m3"])
PY
)
echo "== twin estimate beside twin node ($scenario, real time; true D $truth kg/m^3; netns, lo only)"
"$twin" estimate --localhost-only --record "$out/estimate.mcap" --duration 120 \
  --json >"$out/estimate.json" 2>"$out/estimate.log" &
est=$!
trap 'kill -9 $est 2>/dev/null || true; kill -9 ${peer:-} 2>/dev/null || true' EXIT
timeout 120 "$py" tests/ros/peer.py estimates --domain "$ROS_DOMAIN_ID" --truth-d "$truth" \
  --timeout 80 --out "$out/peer.json" >"$out/peer.out" 2>&1 &
peer=$!
sleep 1
"$twin" node "$scenario" --localhost-only --duration 12 --record "$out/node.mcap" --json \
  >"$out/node.json" 2>"$out/node.log"
rc=0
wait $peer || rc=$?
cat "$out/peer.out"
if [[ $rc != 0 ]]; then echo "estimate: peer failed ($rc); estimator log tail:" >&2; tail -20 "$out/estimate.log" >&2; exit 1; fi
# the peer has the final (and a late reader got it): stop the estimator as a user would
kill -0 $est 2>/dev/null || { echo "estimate: twin estimate died" >&2; tail -20 "$out/estimate.log" >&2; exit 1; }
kill -INT $est
est_rc=0
timeout 20 tail --pid=$est -f /dev/null || { echo "estimate: twin estimate did not stop on SIGINT" >&2; exit 1; }
wait $est || est_rc=$?
trap - EXIT
[[ $est_rc == 130 ]] || { echo "estimate: twin estimate exit $est_rc, expected 130 (interrupted)" >&2; tail -20 "$out/estimate.log" >&2; exit 1; }
grep -E '^(tick|final)' "$out/estimate.log"
if grep -E 'panicked|ERROR twin' "$out/estimate.log"; then echo "estimate: estimator errors" >&2; exit 1; fi

echo "== twin replay of the estimator's bag: the final estimate again"
"$twin" replay "$out/estimate.mcap" --json >"$out/replay.json"
"$py" - "$out/estimate.json" "$out/replay.json" <<'PY'
import json, sys
e, r = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
final = [x for x in e["estimates"] if x["is_final"]]
assert len(final) == 1, f"{len(final)} final estimates"
f = final[0]
for q in ["packing_fraction", "friction_angle_deg", "cohesion_pa", "drag_product_kg_m3"]:
    got, want = f[q], [r[q]["median"], r[q]["lo"], r[q]["hi"]]
    assert got == want, f"{q}: final {got}, replay {want}"
assert f["regime"] == r["regime"], (f["regime"], r["regime"])
assert e["ticks"] >= 5 and e["publish_errors"] == 0, e
print(f"final estimate = twin replay of the bag: D {f['drag_product_kg_m3'][0]:.1f} "
      f"[{f['drag_product_kg_m3'][1]:.1f}, {f['drag_product_kg_m3'][2]:.1f}] kg/m^3; "
      f"{e['ticks']} live ticks, {e['ticks_skipped']} skipped, latency median {e['latency_ms']['median']:.0f} ms, max {e['latency_ms']['max']:.0f} ms")
PY

echo "== twin estimate beside twin replay bags/tag.mcap --play --clock: the final estimate is twin replay of the bag"
"$twin" replay bags/tag.mcap --json >"$out/tag-replay.json"
"$twin" estimate --localhost-only --exit-after-final --duration 120 --json \
  >"$out/play-estimate.json" 2>"$out/play-estimate.log" &
est=$!
trap 'kill -9 $est 2>/dev/null || true' EXIT
"$py" tests/ros/peer.py play-odom --domain "$ROS_DOMAIN_ID" --bag bags/tag.mcap >"$out/play-peer.out" 2>&1 &
peer=$!
sleep 2   # the peer's readers up before the player's first message
"$twin" replay bags/tag.mcap --play --clock --localhost-only --json >"$out/play.json" 2>"$out/play.log"
wait $peer || { echo "estimate: the Cyclone peer did not get the played odometry" >&2; cat "$out/play-peer.out" >&2; exit 1; }
cat "$out/play-peer.out"
timeout 90 tail --pid=$est -f /dev/null || { echo "estimate: no final estimate after the bag was played" >&2; exit 1; }
est_rc=0; wait $est || est_rc=$?
trap - EXIT
[[ $est_rc == 0 ]] || { echo "estimate: twin estimate exit $est_rc" >&2; tail -20 "$out/play-estimate.log" >&2; exit 1; }
"$py" - "$out/play.json" "$out/play-estimate.json" "$out/tag-replay.json" <<'PY'
import json, sys
play, e, r = (json.load(open(f)) for f in sys.argv[1:4])
assert play["publish_errors"] == 0 and play["per_topic"]["/spacecraft/odom"] == 601, play
assert e["kept"]["/spacecraft/odom"] == 601, f"odometry received: {e['kept']}"
f = [x for x in e["estimates"] if x["is_final"]][-1]
for q in ["packing_fraction", "friction_angle_deg", "cohesion_pa", "drag_product_kg_m3"]:
    got, want = f[q], [r[q]["median"], r[q]["lo"], r[q]["hi"]]
    assert got == want, f"{q}: final {got}, twin replay bags/tag.mcap {want}"
print(f"played {play['messages']} messages + {play['clock_messages']} /clock; {e['ticks']} live ticks; "
      f"final = twin replay bags/tag.mcap: D {f['drag_product_kg_m3'][0]:.1f} [{f['drag_product_kg_m3'][1]:.1f}, {f['drag_product_kg_m3'][2]:.1f}]")
PY

echo "== twin replay bags/tag.mcap --publish: a late reader gets the estimate"
"$twin" replay bags/tag.mcap --publish --localhost-only >"$out/publish.out" 2>"$out/publish.log" &
pub=$!
trap 'kill -9 $pub 2>/dev/null || true' EXIT
timeout 60 bash -c "until grep -q 'publishing the estimate' '$out/publish.log'; do sleep 0.2; done" \
  || { echo "estimate: --publish did not start publishing" >&2; cat "$out/publish.log" >&2; exit 1; }
sleep 2
"$py" tests/ros/peer.py one-estimate --domain "$ROS_DOMAIN_ID" >"$out/published.json"
kill -INT $pub
pub_rc=0; wait $pub || pub_rc=$?
trap - EXIT
[[ $pub_rc == 130 ]] || { echo "estimate: --publish exit $pub_rc, expected 130" >&2; exit 1; }
"$py" - "$out/published.json" "$out/tag-replay.json" <<'PY'
import json, sys
m, r = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
assert m["is_final"] and m["regime"] == r["regime"], m
for q in ["packing_fraction", "friction_angle_deg", "cohesion_pa", "drag_product_kg_m3"]:
    got, want = [m[f"{q}_median"], m[f"{q}_lo"], m[f"{q}_hi"]], [r[q]["median"], r[q]["lo"], r[q]["hi"]]
    assert got == want, f"{q}: published {got}, replay {want}"
print(f"--publish: a late reader got D {m['drag_product_kg_m3_median']:.1f} (= twin replay --json)")
PY
echo "estimate: ok ($out)"
