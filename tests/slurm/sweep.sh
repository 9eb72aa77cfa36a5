#!/bin/bash
# A twin sweep on a real one-node Slurm (tests/slurm/start.sh): a 4-case
# sweep of the tiny DEM touchdown (tests/slurm/tiny.toml) as a job array;
# case 1's twin killed with SIGKILL mid-run and requeued (scontrol
# requeue: it starts over); case 2's task sent SIGTERM mid-run, as Slurm
# does 2 minutes before a time limit (its twin checkpoints, the task
# requeues itself and goes on from the checkpoint); then `twin sweep
# collect` must give exactly the table of the same sweep run locally (every
# output but wall time, host, threads and the bag's path; every bag
# message). Then one case's results are deleted and `collect --resubmit`
# must send that case alone, and the table must come back the same.
# Usage: tests/slurm/sweep.sh TWIN OUT_DIR
set -euo pipefail
twin=$(realpath "$1"); out=$(realpath -m "$2")
cd "$(dirname "$0")/../.."
# nothing left from an earlier run of this check (a requeued task would run into $out)
scancel --name=twin-sweep-tiny 2>/dev/null || true
rm -rf "$out"; mkdir -p "$out" out/ci/slurm
base=tests/slurm/tiny.toml
set="approach.speed_mps=0.02,0.03,0.04,0.05 --set duration_s=1.0,1.0,1.0,1.0"   # ~4 s a case
wait_array() {
  for i in $(seq 1 300); do
    [ -z "$(squeue -h -j "$1" 2>/dev/null)" ] && return 0; sleep 1
  done
  squeue; echo "job $1 did not finish"; exit 1
}
# locally first: this also builds the tiny bed, so that the tasks do not
# build it side by side and the kill below lands in a touchdown
"$twin" sweep $base --set $set --fit --out-dir "$out/local" --json > "$out/local.json" 2> "$out/local.log"
"$twin" sweep $base --set $set --fit --slurm "$out/slurm" --cpus-per-task 1 --time 00:10:00 \
  | tee "$out/submit.txt"
job=$(grep -oE 'Submitted batch job [0-9]+' "$out/submit.txt" | grep -oE '[0-9]+$')
# wait for a touchdown progress line ("  20%  3s elapsed, ~9s left") of case $1
mid_run() {
  local log="$out/slurm/cases/$1/slurm.log" mid='^ +[1-9]0% +[0-9]'
  for i in $(seq 1 1200); do grep -qE "$mid" "$log" 2>/dev/null && break; sleep 0.1; done
  grep -qE "$mid" "$log" && ! grep -q "done in" "$log" \
    || { echo "case $1 was not caught mid-run"; cat "$log" || true; exit 1; }
}
log="$out/slurm/cases/1/slurm.log"; log2="$out/slurm/cases/2/slurm.log"
mid_run 1
pkill -KILL -f -- "sweep run $out/slurm --cases 1 " \
  || { echo "case 1's twin was gone before the kill (it finished?)"; cat "$log"; exit 1; }
echo "killed case 1's twin mid-run (SIGKILL)"
mid_run 2
# SIGTERM to the task's batch shell, as --signal=B:TERM@120 sends it before a time limit
shell=$(ps -o ppid= -p "$(pgrep -f -- "sweep run $out/slurm --cases 2 ")" | tr -d ' ')
kill -TERM "$shell"
echo "sent case 2's batch shell SIGTERM mid-run (as Slurm does before a time limit)"
sleep 2
scontrol requeue "${job}_1"
scontrol update jobid="${job}_1" StartTime=now   # a requeued job waits otherwise
for i in $(seq 1 100); do grep -q "requeueing" "$log2" && break; sleep 0.2; done
grep -q "checkpointed on SIGTERM: requeueing" "$log2" || { cat "$log2"; echo "case 2 did not requeue itself"; exit 1; }
for i in $(seq 1 100); do squeue -h -t PD -j "${job}_2" 2>/dev/null | grep -q . && break; sleep 0.2; done
scontrol update jobid="${job}_2" StartTime=now
wait_array "$job"
"$twin" sweep collect "$out/slurm" --json > "$out/collect.json"
cmp() {
python3 - "$1" "$2" <<'PY'
import json, sys
a = json.load(open(sys.argv[1])); b = json.load(open(sys.argv[2]))
strip = lambda r: {k: v for k, v in r.items() if k not in ("wall_s", "host", "threads", "bag")}
ids = [r["case"] for r in a["runs"]]
assert ids == [1, 2, 3, 4], ids
assert a["missing"] == [] and b["missing"] == [], (a["missing"], b["missing"])
assert [strip(r) for r in a["runs"]] == [strip(r) for r in b["runs"]], "the Slurm table differs from the local one"
assert a["fit"] == b["fit"], (a["fit"], b["fit"])
print("slurm table == local table:", ids, "fit exponent", a["fit"]["exponent"])
PY
}
cmp "$out/collect.json" "$out/local.json"
for k in 1 2 3 4; do "$twin" bag diff "$out/slurm/cases/$k/run.mcap" "$out/local/cases/$k/run.mcap"; done
# two sittings of case 1: the killed one and the requeued one, which finished
[ "$(grep -c '^sweep 1/4: ' "$log")" = 2 ] && [ "$(grep -c 'done in' "$log")" = 1 ] \
  || { cat "$log"; echo "case 1: expected a killed sitting and one that finished"; exit 1; }
echo "case 1: killed once, requeued, finished"
grep -q "checkpoint at t = " "$log2" && grep -q "going on from its checkpoint" "$log2" \
  && [ "$(grep -c 'done in' "$log2")" = 1 ] \
  || { cat "$log2"; echo "case 2: expected a checkpoint on SIGTERM and a sitting that went on from it"; exit 1; }
echo "case 2: SIGTERM, checkpoint, requeued itself, went on from the checkpoint, finished"
# --resubmit sends only what is missing
rm "$out/slurm/cases/3/summary.json" "$out/slurm/cases/3/run.mcap"
"$twin" sweep collect "$out/slurm" --resubmit | tee "$out/resubmit.txt"
grep -q "1 tasks: 3)" "$out/resubmit.txt" || { echo "resubmit did not send case 3 alone"; exit 1; }
job2=$(grep -oE 'Submitted batch job [0-9]+' "$out/resubmit.txt" | grep -oE '[0-9]+$')
wait_array "$job2"
"$twin" sweep collect "$out/slurm" --json > "$out/collect2.json"
cmp "$out/collect2.json" "$out/local.json"
echo "case 3: deleted, resubmitted alone, the same table again"
