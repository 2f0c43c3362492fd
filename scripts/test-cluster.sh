#!/usr/bin/env bash
# make test-cluster: a real Slurm cluster on this machine, and a sweep through it.
#   test-cluster.sh [SMART_TAXI]       (default build/bin/smart-taxi)
# 1. installs Debian's slurm-wlm and munge when missing (scripts/install-deps.sh cluster);
# 2. writes a single-node configuration under a temporary folder (localhost, this machine's CPUs,
#    select/cons_tres, proctrack/linuxproc, no cgroups; its own munge key and socket, free ports)
#    and starts munged, slurmctld and slurmd, waiting for the node to be idle; if they do not
#    come up it fails with the reason from their logs;
# 3. runs the sweep in one process (the reference), then submits it with
#    `smart-taxi sweep ... --submit slurm --shards 4`: a 4-task array and its merge-and-report job,
#    waits, and checks that the merged store equals the reference run for run (scripts/
#    store_digest.py: config, summary, every episode and trip);
# 4. submits it again into a fresh store, cancels a task in flight (scancel), checks that the merge
#    job did not run, submits the same command again and checks complete and identical, and that
#    the resubmitted task took the runs finished before the cancel from its store;
# 5. stops every daemon it started (also on failure or Ctrl-C) and removes the folder
#    (CLUSTER_KEEP=1 keeps it).
# CLUSTER_SWEEP=ci (default: 128 runs of 8000 episodes) or 800 (the issue's check: 5 x 4 x 4 points
# x 10 seeds x 1000 episodes). Needs root (or sudo) for the daemons.
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$(pwd)
bin=$(realpath "${1:-build/bin/smart-taxi}")
python=/usr/bin/python3
size=${CLUSTER_SWEEP:-ci}
t_start=$SECONDS

say() { echo "== cluster: $*"; }
fail() {
  echo "== cluster: FAILED: $*" >&2
  exit 1
}

[ -x "$bin" ] || fail "no smart-taxi at '$bin' (make build first)"
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || fail "the Slurm daemons need root: run as root (or with sudo)"
  exec sudo -E "$0" "$@"
fi
./scripts/install-deps.sh cluster
for c in munged slurmctld slurmd sbatch squeue scancel scontrol sinfo; do
  command -v "$c" >/dev/null || [ -x "/usr/sbin/$c" ] || fail "$c is missing after installing slurm-wlm and munge"
done
export PATH="$PATH:/usr/sbin"

case "$size" in
  ci) sweep=(--algo sarsa --alpha 0.5,0.9 --gamma 0.9,0.99 --epsilon 0,0.1 --seeds 16 --episodes 8000)
      runs=128 ;;
  800) sweep=(--algo sarsa --alpha 0.1,0.3,0.5,0.7,0.9 --gamma 0.9,0.95,0.99,1 --epsilon 0,0.01,0.05,0.1 --seeds 10 --episodes 1000)
       runs=800 ;;
  *) fail "CLUSTER_SWEEP is ci or 800, not '$size'" ;;
esac
name=cluster-check

tmp=$(mktemp -d /tmp/smarttaxi-cluster.XXXXXX)
chmod 755 "$tmp"
pids=()
cleanup() {
  local status=$?
  set +e
  if [ -n "${SLURM_CONF:-}" ] && [ -f "$SLURM_CONF" ] && [ ${#pids[@]} -gt 0 ]; then
    # Jobs first (their steps must not outlive slurmd), then the daemons, newest first.
    scancel --full --quiet --user root 2>/dev/null
    for _ in $(seq 1 50); do
      [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break
      sleep 0.2
    done
  fi
  local i
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do kill -TERM "${pids[i]}" 2>/dev/null; done
  for _ in $(seq 1 50); do
    local alive=0
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
    [ $alive -eq 0 ] && break
    sleep 0.2
  done
  for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && kill -KILL "$p" 2>/dev/null; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null; done
  if [ ${#pids[@]} -gt 0 ]; then say "stopped the daemons it started (pids ${pids[*]})"; fi
  if [ "${CLUSTER_KEEP:-0}" = 1 ] || [ $status -ne 0 ]; then
    say "kept $tmp (logs in $tmp/log)"
  else
    rm -rf "$tmp"
  fi
  exit $status
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# --- the cluster -----------------------------------------------------------------------------
mkdir -p "$tmp"/{state,spool,log,munge,work}
chmod 700 "$tmp/munge"
# Its own munge key, socket and daemon: nothing of the machine's munge is used or changed.
dd if=/dev/urandom of="$tmp/munge/munge.key" bs=1024 count=1 status=none
chmod 600 "$tmp/munge/munge.key"
read -r ctld_port slurmd_port < <("$python" -c '
import socket
s = [socket.socket() for _ in range(2)]
for x in s: x.bind(("127.0.0.1", 0))
print(*[x.getsockname()[1] for x in s])')
cpus=$(nproc)
export SLURM_CONF="$tmp/slurm.conf"
cat >"$SLURM_CONF" <<EOF
# A single-node Slurm cluster for make test-cluster (scripts/test-cluster.sh).
ClusterName=smarttaxi-test
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$tmp/munge/munge.socket
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/log/slurmctld.log
SlurmdLogFile=$tmp/log/slurmd.log
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SchedulerType=sched/backfill
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
MinJobAge=3600
KillWait=10
NodeName=localhost CPUs=$cpus RealMemory=1000 State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
say "config $SLURM_CONF (ports $ctld_port, $slurmd_port; $cpus CPUs)"

daemon_logs() {
  local f
  for f in "$tmp"/log/*; do
    echo "--- $f (errors and last lines)"
    { grep -iE 'error|fatal|fail' "$f" | tail -5; tail -3 "$f"; } || true
  done
}
# The line of the daemons' logs that says why (a fatal error first; not the harmless pmix and
# MailProg complaints of a minimal install).
log_reason() {
  local files=("$tmp"/log/*) r
  r=$(grep -hiE 'fatal' "${files[@]}" 2>/dev/null | tail -1 || true)
  [ -n "$r" ] || r=$(grep -hiE 'error' "${files[@]}" 2>/dev/null | grep -v -e pmix -e MailProg | tail -1 || true)
  echo "${r:-no error in the logs}"
}
start_daemon() {  # name, command...: in the foreground of a background job, so its pid is ours
  local what=$1
  shift
  "$@" >"$tmp/log/$what.out" 2>&1 &
  pids+=($!)
  sleep 0.5
  if ! kill -0 $! 2>/dev/null; then
    daemon_logs >&2
    fail "$what did not start: $(log_reason)"
  fi
}
t0=$SECONDS
start_daemon munged /usr/sbin/munged --foreground --force --socket="$tmp/munge/munge.socket" --key-file="$tmp/munge/munge.key" \
  --pid-file="$tmp/munge/munged.pid" --log-file="$tmp/log/munged.log" --seed-file="$tmp/munge/munged.seed"
start_daemon slurmctld /usr/sbin/slurmctld -D -i -f "$SLURM_CONF"
start_daemon slurmd /usr/sbin/slurmd -D -f "$SLURM_CONF"
state=""
for _ in $(seq 1 150); do
  state=$(sinfo -h -n localhost -o %t 2>/dev/null || true)
  [ "$state" = idle ] && break
  sleep 0.2
done
if [ "$state" != idle ]; then
  daemon_logs >&2
  fail "the node did not become idle in 30 s (state '${state:-none}'): $(log_reason)"
fi
say "munged, slurmctld, slurmd up (pids ${pids[*]}), node idle after $((SECONDS - t0)) s"
sinfo

# --- helpers ---------------------------------------------------------------------------------
# Waits until none of the jobs (ids) is in the queue.
wait_jobs() {
  local deadline=$((SECONDS + ${WAIT_SECONDS:-1800})) ids=" $* " q
  while :; do
    q=$(squeue -h -o '%F %i' | awk -v ids="$ids" 'index(ids, " " $1 " ") || index(ids, " " $2 " ")')
    [ -z "$q" ] && return 0
    [ $SECONDS -gt $deadline ] && fail "jobs $* still queued after ${WAIT_SECONDS:-1800} s: $q"
    sleep 0.5
  done
}
# One line per job (and array task): id, state, exit code, run time, start and end.
job_table() {
  local id
  for id in "$@"; do
    scontrol -o show job "$id" | awk '{
      delete f
      for (i = 1; i <= NF; i++) { k = index($i, "="); if (k) f[substr($i, 1, k - 1)] = substr($i, k + 1) }
      job = ("ArrayJobId" in f) ? f["ArrayJobId"] : f["JobId"]
      task = ("ArrayTaskId" in f) ? f["ArrayTaskId"] : "-"
      split(f["StartTime"], s, "T"); split(f["EndTime"], e, "T")
      printf "   job %-6s task %-4s %-16s %-10s exit %-5s run %s (%s -> %s)\n", job, task, f["JobName"], f["JobState"], f["ExitCode"], f["RunTime"], s[2], e[2]
    }'
  done
}
# The states of a job's tasks (or the job), one per line.
job_states() { scontrol -o show job "$1" | grep -o 'JobState=[A-Z_]*' | cut -d= -f2; }
submit() {  # db, out: submits the sweep; sets array_id and merge_id
  local out
  out=$("$bin" sweep "${sweep[@]}" --name "$name" --db "$1" --out "$2" --no-plots -q \
    --submit slurm --shards 4 --max-concurrent "${3:-2}")
  echo "$out" | sed 's/^/   /'
  array_id=$(echo "$out" | sed -n 's/^  array job \([0-9]*\):.*/\1/p')
  merge_id=$(echo "$out" | sed -n 's/^  merge job \([0-9]*\):.*/\1/p')
  [ -n "$array_id" ] && [ -n "$merge_id" ] || fail "no job ids in the submission's output"
}
compare() {  # db: the merged store equals the reference, run for run
  if ! "$python" "$repo/scripts/store_digest.py" --compare "$1" "$work/ref.db" "$name" "$runs" | sed 's/^/   /'; then
    fail "the merged store $1 differs from the one-process sweep"
  fi
}
work="$tmp/work"
cd "$work"

# --- the reference: the same sweep in one process ---------------------------------------------
say "the sweep in one process: ${sweep[*]} ($runs runs)"
t0=$SECONDS
"$bin" sweep "${sweep[@]}" --name "$name" --db ref.db --out ref --no-plots -q >ref.out
head -1 ref.out | sed 's/^/   /'
t_ref=$((SECONDS - t0))

# --- the same sweep through Slurm -------------------------------------------------------------
say "submitting it as a 4-task array with its merge job"
t0=$SECONDS
submit main.db cluster 2
wait_jobs "$array_id" "$merge_id"
t_cluster=$((SECONDS - t0))
job_table "$array_id" "$merge_id"
for s in $(job_states "$array_id") $(job_states "$merge_id"); do
  [ "$s" = COMPLETED ] || { tail -5 cluster/slurm/logs/*.log >&2; fail "a job ended $s (logs above)"; }
done
head -3 cluster/slurm/logs/merge-job"$merge_id".log | sed 's/^/   merge log: /'
compare main.db
say "Slurm sweep: array job $array_id and merge job $merge_id in $t_cluster s (one process: $t_ref s)"

# --- a task cancelled in flight, then the same command again ----------------------------------
say "again into a fresh store, one task at a time; cancelling task 3 in flight"
t0=$SECONDS
submit again.db again 1
shard="again/shards/shard-3-of-4.db"
# Cancel task 3 as soon as it has finished two runs (it is running then); Python polls the shard
# store read-only.
cancelled=$("$python" - "$shard" "$array_id" <<'EOF'
import sqlite3, subprocess, sys, time
path, job = sys.argv[1], sys.argv[2]
deadline = time.time() + 1800
while time.time() < deadline:
    try:
        db = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=1)
        n = db.execute("SELECT count(*) FROM runs WHERE status='finished'").fetchone()[0]
        db.close()
    except sqlite3.Error:
        n = 0
    if n >= 2:
        subprocess.run(["scancel", f"{job}_3"], check=True)
        print(n)
        sys.exit(0)
    time.sleep(0.05)
sys.exit("task 3 never finished two runs")
EOF
)
say "scancel ${array_id}_3 after $cancelled runs of its shard had finished"
wait_jobs "$array_id" "$merge_id"
job_table "$array_id" "$merge_id"
task3=$(scontrol -o show job "${array_id}_3" | grep -o 'JobState=[A-Z_]*' | cut -d= -f2)
[ "$task3" = CANCELLED ] || fail "task 3 ended $task3 before the cancel reached it: nothing was cancelled (a slower sweep is needed)"
merge_state=$(job_states "$merge_id")
[ "$merge_state" != COMPLETED ] || fail "the merge job ran although a task was cancelled"
[ ! -f again.db ] || [ "$("$python" -c "import sqlite3,sys; print(sqlite3.connect(sys.argv[1]).execute('select count(*) from runs').fetchone()[0])" again.db)" = 0 ] ||
  fail "the store has runs although the merge did not run"
before=$("$python" -c "import sqlite3,sys; print(sqlite3.connect(sys.argv[1]).execute(\"select count(*) from runs where status='finished'\").fetchone()[0])" "$shard")
say "task 3 CANCELLED with $before runs finished in its store; merge job $merge_id $merge_state; submitting the same command again"
first_array=$array_id
submit again.db again 2
wait_jobs "$array_id" "$merge_id"
t_again=$((SECONDS - t0))
job_table "$array_id" "$merge_id"
for s in $(job_states "$array_id") $(job_states "$merge_id"); do
  [ "$s" = COMPLETED ] || fail "a resubmitted job ended $s"
done
log3=again/slurm/logs/shard-3-job"$array_id".log
grep -q "$before taken from the store" "$log3" || { cat "$log3" >&2; fail "task 3 did not take its $before finished runs from its store"; }
sed -n 's/^sweep /   task 3 again: sweep /p' "$log3"
compare again.db
say "cancel and resubmit: array jobs $first_array (task 3 cancelled) and $array_id, merge job $merge_id, in $t_again s"
say "passed in $((SECONDS - t_start)) s: one process $t_ref s, Slurm $t_cluster s, cancel + resubmit $t_again s ($runs runs, CLUSTER_SWEEP=$size)"
