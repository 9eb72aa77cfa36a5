#!/bin/bash
# A twin study campaign on a real one-node Slurm (tests/slurm/start.sh):
# rows of the packing campaign on a tiny box as a job array, one task's
# twin killed with SIGKILL mid-run and requeued (scontrol requeue), then
# --collect: the table must equal that of the same rows run locally (every
# output but wall time, thread count and bag path; every bag message).
# Usage: tests/slurm/campaign.sh TWIN OUT_DIR
set -euo pipefail
twin=$(realpath "$1"); out=$(realpath -m "$2")
cd "$(dirname "$0")/../.."
rm -rf "$out"; mkdir -p "$out" out/ci/slurm
base=tests/slurm/tiny-campaign.toml
rows=1,2,8,9
# locally first: this also builds the rows' tiny beds, so that the tasks do
# not build them side by side and the kill below lands in a touchdown
"$twin" study packing --scenario $base --out "$out/local" --rows $rows > "$out/local.log" 2>&1 \
  || { cat "$out/local.log"; echo "the local rows failed"; exit 1; }
"$twin" study packing --scenario $base --out "$out/slurm" --rows $rows \
  --slurm --cpus-per-task 1 --time 00:10:00 | tee "$out/submit.txt"
job=$(grep -oE 'Submitted batch job [0-9]+' "$out/submit.txt" | grep -oE '[0-9]+$') \
  || { echo "no job id in twin study --slurm's output"; exit 1; }
log="$out/slurm/slurm/1.log"
# a touchdown progress line ("  20%  3s elapsed, ~9s left"), not yet done
mid='^ +[1-9]0% +[0-9]'
for i in $(seq 1 1200); do grep -qE "$mid" "$log" 2>/dev/null && break; sleep 0.1; done
grep -qE "$mid" "$log" && ! grep -q "done in" "$log" \
  || { echo "row 1 was not caught mid-run"; cat "$log" || true; exit 1; }
pkill -KILL -f -- "--rows 1 --no-table" \
  || { echo "row 1's twin was gone before the kill (it finished?)"; cat "$log"; exit 1; }
echo "killed row 1's twin mid-run (SIGKILL)"
sleep 2
scontrol requeue "${job}_1"
scontrol update jobid="${job}_1" StartTime=now   # a requeued job waits otherwise
for i in $(seq 1 300); do
  [ -z "$(squeue -h -j "$job" 2>/dev/null)" ] && break; sleep 1
done
[ -z "$(squeue -h -j "$job")" ] || { squeue; echo "the array did not finish"; exit 1; }
"$twin" study packing --scenario $base --out "$out/slurm" --collect > "$out/collect.txt"
python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
a = json.load(open(f"{out}/slurm/packing.json")); b = json.load(open(f"{out}/local/packing.json"))
strip = lambda r: {k: v for k, v in r.items() if k not in ("wall_s", "bag", "threads", "host")}
ids = [r["id"] for r in a["rows"]]
assert ids == [1, 2, 8, 9], ids
assert [strip(r) for r in a["rows"]] == [strip(r) for r in b["rows"]], "the Slurm table differs from the local one"
assert a["fits"] == b["fits"]
print("slurm table == local table:", ids)
PY
for r in 01 02 08 09; do "$twin" bag diff "$out/slurm/runs/$r.mcap" "$out/local/runs/$r.mcap"; done
[ "$(grep -c "done in" "$out/slurm/slurm/1.log")" = 1 ] \
  || { cat "$out/slurm/slurm/1.log"; echo "row 1 did not finish exactly once after its requeue"; exit 1; }
echo "row 1: killed once, requeued, finished"
