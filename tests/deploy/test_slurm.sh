#!/usr/bin/env bash
# deploy/slurm/lumenfarm.sbatch on a real Slurm cluster of two nodes on this machine.
#
# How two nodes run on one host: Debian 12's slurm-wlm 22.05 is built with multiple-slurmd
# support, so slurm.conf names two nodes n1 and n2 on this host (NodeHostname = this host,
# NodeAddr=127.0.0.1, each its own Port) and each gets its own `slurmd -N NAME` (its own
# spool, log and pid file). No namespaces, no cgroups: ProctrackType=proctrack/linuxproc,
# TaskPlugin=task/affinity (so --cpu-bind=sockets binds for real), select/cons_tres.
# munged runs with a key generated for the test; everything lives in one temporary folder
# with its own slurm.conf (SLURM_CONF), on loopback ports chosen free at the start.
#
# Three jobs through the batch script (sbatch --wait), each compared byte for byte with an
# in-process render of the same job (the EXR files are deterministic: exact sums):
#   1. a clean run: the image, and the clean end (workers said Bye, coordinator stopped, no
#      step had to be cancelled, the nodes idle again at once);
#   2. node n2's worker killed (SIGKILL) mid-job: the job still completes, bit-identical;
#   3. the whole job requeued mid-way (scontrol requeue): it restarts with the same id, the
#      coordinator resumes from its checkpoint (the report's iterations_from_checkpoint > 0)
#      and the image is bit-identical;
#   4. the same through the script's own time-limit path: SIGUSR1 to the batch shell (what
#      #SBATCH --signal=B:USR1@120 sends) makes it checkpoint and requeue itself.
# Every daemon it started and every process of the cluster (found by the SLURM_CONF in their
# environment) is stopped on exit, also on failure. Skips (exit 77) when not root or when
# Slurm or munge is not installed (deploy/install-deps.sh installs them).
#
#   LUMENFARM_BIN=build/ci/app/lumenfarm bash tests/deploy/test_slurm.sh
# Settings (environment): SLURM_TEST_TIMEOUT_S (60: the longest any one job may take),
# SLURM_TEST_KEEP=1 keeps the temporary folder.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
bin=$(realpath "${LUMENFARM_BIN:?set LUMENFARM_BIN to the lumenfarm binary}")
job_timeout=${SLURM_TEST_TIMEOUT_S:-60}

skip() {
  echo "SKIP: $*"
  exit 77
}
[ "$(id -u)" -eq 0 ] || skip "the Slurm test starts munged, slurmctld and slurmd: it needs root"
for c in munged slurmctld slurmd sbatch srun scontrol squeue scancel python3; do
  command -v "$c" > /dev/null || skip "$c is not installed (apt-get install slurm-wlm munge)"
done

tmp=$(mktemp -d /tmp/lumenfarm-slurm-test.XXXXXX)
chmod 755 "$tmp"  # munged wants its socket's folders searchable by everyone
export SLURM_CONF="$tmp/slurm.conf"
started=()  # pid files of the daemons

fail() {
  echo "FAIL: $*" >&2
  for f in "$tmp"/log/*.log "$tmp"/run*/job.out; do
    [ -f "$f" ] && { echo "--- $f (tail)" >&2; tail -n 30 "$f" >&2; }
  done
  exit 1
}

# Every process that runs with this cluster's slurm.conf in its environment: the daemons'
# slurmstepd and the job's tasks (not the daemons themselves: they got it on the command line).
cluster_pids() {
  local f p
  for f in $(grep -lzxF "SLURM_CONF=$SLURM_CONF" /proc/[0-9]*/environ 2> /dev/null); do
    p=${f#/proc/}
    p=${p%/environ}
    [ "$p" = "$$" ] || [ "$p" = "$BASHPID" ] || echo "$p"
  done
  return 0
}

cleanup() {
  local rc=$? f p i
  trap - EXIT
  if [ -f "$tmp/slurmctld.pid" ]; then
    timeout 10 scancel --quiet --full --signal=KILL --state=RUNNING --user=root 2> /dev/null || true
    timeout 10 scancel --quiet --user=root 2> /dev/null || true
  fi
  for f in "${started[@]}"; do
    p=$(cat "$f" 2> /dev/null || true)
    [ -n "$p" ] && kill "$p" 2> /dev/null || true
  done
  for i in $(seq 50); do  # up to 5 s for the daemons to go
    local alive=0
    for f in "${started[@]}"; do
      p=$(cat "$f" 2> /dev/null || true)
      [ -n "$p" ] && kill -0 "$p" 2> /dev/null && alive=1
    done
    [ "$alive" -eq 0 ] && break
    sleep 0.1
  done
  for f in "${started[@]}"; do
    p=$(cat "$f" 2> /dev/null || true)
    [ -n "$p" ] && kill -KILL "$p" 2> /dev/null || true
  done
  for p in $(cluster_pids); do kill -KILL "$p" 2> /dev/null || true; done
  if [ -n "${SLURM_TEST_KEEP:-}" ]; then echo "kept $tmp"; else rm -rf "$tmp"; fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

free_ports() {
  python3 -c 'import socket,sys
s=[socket.socket() for _ in range(int(sys.argv[1]))]
[x.bind(("127.0.0.1", 0)) for x in s]
print(*[x.getsockname()[1] for x in s])' "$1"
}

# Polls "$@" every 0.1 s for up to $1 s; false if it never succeeded.
wait_for() {
  local deadline=$((SECONDS + $1))
  shift
  until "$@"; do
    [ "$SECONDS" -lt "$deadline" ] || return 1
    sleep 0.1
  done
}

start_cluster() {
  mkdir -p "$tmp/munge" "$tmp/state" "$tmp/spool/n1" "$tmp/spool/n2" "$tmp/log"
  chmod 755 "$tmp/munge"
  head -c 1024 /dev/urandom > "$tmp/munge/munge.key"
  chmod 600 "$tmp/munge/munge.key"
  munged --socket="$tmp/munge/munge.socket" --key-file="$tmp/munge/munge.key" \
    --pid-file="$tmp/munge/munged.pid" --log-file="$tmp/log/munged.log" \
    --seed-file="$tmp/munge/munged.seed" || fail "munged did not start"
  started+=("$tmp/munge/munged.pid")
  local host ports ctld_port n1_port n2_port
  host=$(hostname -s)
  ports=$(free_ports 3)
  read -r ctld_port n1_port n2_port <<< "$ports"
  cat > "$SLURM_CONF" << EOF
ClusterName=lumenfarmtest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$tmp/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool/%n
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd-%n.pid
SlurmctldLogFile=$tmp/log/slurmctld.log
SlurmdLogFile=$tmp/log/slurmd-%n.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/affinity
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
SwitchType=switch/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SchedulerParameters=sched_min_interval=100000
InactiveLimit=0
KillWait=5
MinJobAge=30
NodeName=n1 NodeHostname=$host NodeAddr=127.0.0.1 Port=$n1_port CPUs=$cpus Sockets=1 CoresPerSocket=$cpus ThreadsPerCore=1 State=UNKNOWN
NodeName=n2 NodeHostname=$host NodeAddr=127.0.0.1 Port=$n2_port CPUs=$cpus Sockets=1 CoresPerSocket=$cpus ThreadsPerCore=1 State=UNKNOWN
PartitionName=test Nodes=n1,n2 Default=YES MaxTime=10 State=UP
EOF
  slurmctld -f "$SLURM_CONF" || fail "slurmctld did not start"
  started+=("$tmp/slurmctld.pid")
  for n in n1 n2; do
    slurmd -f "$SLURM_CONF" -N "$n" || fail "slurmd -N $n did not start"
    started+=("$tmp/slurmd-$n.pid")
  done
  nodes_idle() { [ "$(sinfo --noheader --states=idle --format=%D 2> /dev/null)" = 2 ]; }
  wait_for 30 nodes_idle || fail "the two nodes did not come up idle: $(sinfo 2>&1)"
  echo "cluster up: slurmctld on :$ctld_port, slurmd n1 on :$n1_port, n2 on :$n2_port"
}

# The job's settings: the same for the farm and the in-process reference.
render_flags=(--width 64 --height 48 --seed 7 --no-progress)

# Renders the reference of $1 iterations in-process into $2.
reference() {
  "$bin" render "$repo/tests/scenes/mixed.json" --in-process "${render_flags[@]}" \
    --iterations "$1" --out "$2" > /dev/null 2>&1 || fail "the in-process render failed"
}

# Submits the batch script with $2 iterations in run folder $1; sets $job_id and $job_port.
# (`sbatch --wait` works too, but it polls the job at growing intervals, up to tens of
# seconds: finish_job polls it every 0.2 s instead.)
submit_job() {
  local run=$1
  mkdir -p "$run"
  job_port=$(free_ports 1)
  job_id=$(
    cd "$run"
    LUMENFARM_BIN="$bin" LUMENFARM_PORT="$job_port" LUMENFARM_BIND="tcp://127.0.0.1:$job_port" \
      LUMENFARM_STATE="$run/state" LUMENFARM_STOP_S=10 LUMENFARM_KEEP_STATE=1 \
      LUMENFARM_COORDINATOR_FLAGS="--heartbeat-ms 200 --lease-ms 2000 --flush-ms 200 --checkpoint-s 0.3 --drain-s 5" \
      LUMENFARM_WORKER_FLAGS="--threads 1 --stop-s 5" \
      timeout 30 sbatch --parsable --nodes=2 --time=5 --output="$run/job.out" \
      "$repo/deploy/slurm/lumenfarm.sbatch" "$repo/tests/scenes/mixed.json" "$run/farm.exr" \
      "${render_flags[@]}" --iterations "$2"
  ) || fail "sbatch failed"
  job_id=${job_id%%;*}
  echo "  job $job_id"
}

job_field() {  # field $2 of job $1 (scontrol show job)
  scontrol show job --oneliner "$1" 2> /dev/null | tr ' ' '\n' | sed -n "s/^$2=//p"
}
job_ended() {
  case "$(job_field "$1" JobState)" in
    COMPLETED | FAILED | CANCELLED | TIMEOUT | NODE_FAIL | OUT_OF_MEMORY | BOOT_FAIL | DEADLINE) return 0 ;;
    *) return 1 ;;
  esac
}

# Waits (SLURM_TEST_TIMEOUT_S) for job $job_id of run folder $1; fails unless it completed
# with exit code 0 and the batch script ended cleanly.
finish_job() {
  wait_for "$job_timeout" job_ended "$job_id" || fail "job $job_id did not end in ${job_timeout}s"
  local state code
  state=$(job_field "$job_id" JobState)
  code=$(job_field "$job_id" ExitCode)
  [ "$state" = COMPLETED ] && [ "$code" = 0:0 ] || fail "job $job_id: $state, exit code $code"
  grep -q "lumenfarm.sbatch: done (exit 0)" "$1/job.out" || fail "the batch script did not end cleanly ($1)"
}

# The iterations the coordinator of the current job has summed (0 if unknown).
done_iterations() {
  local keys="$1/state/$job_id/keys"
  [ -f "$keys/client.key" ] || { echo 0; return; }
  timeout 5 "$bin" status --coordinator "tcp://127.0.0.1:$job_port" --curve-keys "$keys" \
    --wait-s 1 2> /dev/null |
    awk '/"job": [{]/ { job = 1 } job && /"iterations_done"/ { gsub(/[^0-9]/, ""); n = $0; exit }
         END { print n + 0 }'
}
progressed() { [ "$(done_iterations "$1")" -ge "$2" ]; }


same_image() {
  cmp -s "$1/farm.exr" "$2" || fail "$1/farm.exr differs from the in-process render $2"
  echo "  bit-identical to the in-process render"
}

worker_pid_on() {  # the lumenfarm worker task of node $1
  local p
  for p in $(cluster_pids); do
    grep -qzx "SLURMD_NODENAME=$1" "/proc/$p/environ" 2> /dev/null || continue
    tr '\0' ' ' 2> /dev/null < "/proc/$p/cmdline" | grep -q "^$bin worker " && echo "$p"
  done
  return 0
}

cpus=$(nproc)
start_cluster
t0=$SECONDS

echo "1. clean run"
reference 60 "$tmp/ref-60.exr"
run="$tmp/run1"
submit_job "$run" 60
finish_job "$run"
same_image "$run" "$tmp/ref-60.exr"
grep -q "coordinator stopped" "$run/job.out" || fail "the coordinator did not stop on SIGINT"
[ "$(grep -c "said Bye" "$run/job.out")" -eq 2 ] || fail "not both workers said Bye"
! grep -q "cancelling them" "$run/job.out" || fail "a step had to be cancelled"
[ -z "$(squeue --noheader)" ] || fail "the job is still in the queue: $(squeue)"
nodes_free() { [ "$(sinfo --noheader --states=idle --format=%D)" = 2 ]; }
wait_for 5 nodes_free || fail "the nodes were not released: $(sinfo)"
end=$(date -d "$(job_field "$job_id" EndTime)" +%s)
image=$(stat -c %Y "$run/farm.exr")
[ $((end - image)) -le 5 ] || fail "the allocation ended $((end - image)) s after the image was written"
echo "  clean end: workers said Bye, coordinator stopped, allocation released $((end - image)) s after the image"
# Each worker kept the CPU set its task was bound to (--cpu-bind=sockets: here the one
# socket, all of this machine's CPUs).
allowed=$(python3 -c 'import os; print(",".join(map(str, sorted(os.sched_getaffinity(0)))))')
for n in n1 n2; do
  grep -q "worker $n:0: cores $allowed," "$run/job.out" || fail "worker $n did not take its Slurm CPU set ($allowed)"
done

slow=1500
reference "$slow" "$tmp/ref-slow.exr"

echo "2. node n2's worker killed mid-job"
run="$tmp/run2"
submit_job "$run" "$slow"
wait_for "$job_timeout" progressed "$run" 30 || fail "the job made no progress"
victim=$(worker_pid_on n2)
[ -n "$victim" ] || fail "no worker found on n2"
[ ! -e "$run/farm.exr" ] || fail "the job ended before the worker could be killed"
kill -KILL "$victim"
echo "  killed worker pid $victim at $(done_iterations "$run") iterations"
finish_job "$run"
same_image "$run" "$tmp/ref-slow.exr"

# Requeues the job of run folder $1 mid-way: $2 is "scontrol" (scontrol requeue, as an
# admin or a preemption would) or "timelimit" (SIGUSR1 to the batch shell, what
# --signal=B:USR1@120 sends before the time limit: the script checkpoints and requeues
# itself); then the job must finish, resumed from its checkpoint, bit-identical.
requeue_midway() {
  local run=$1 how=$2 id from
  submit_job "$run" "$slow"
  id=$job_id
  wait_for "$job_timeout" progressed "$run" 30 || fail "the job made no progress"
  [ ! -e "$run/farm.exr" ] || fail "the job ended before it could be requeued"
  echo "  requeue job $id ($how) at $(done_iterations "$run") iterations"
  if [ "$how" = scontrol ]; then
    scontrol requeue "$id" || fail "scontrol requeue $id failed"
  else
    scancel --batch --signal=USR1 "$id" || fail "scancel --batch --signal=USR1 $id failed"
  fi
  # A requeued job waits (BeginTime, 2 minutes) before it may start again; make it
  # eligible once its first run has left the nodes, and not in the second slurmd revoked
  # its credential (slurmd compares whole seconds: "Job credential revoked").
  pending() { squeue --noheader --jobs "$id" --format %T 2> /dev/null | grep -q PENDING; }
  wait_for 30 pending || fail "job $id did not go back to the queue"
  wait_for 30 nodes_free || fail "the nodes were not released after the requeue: $(sinfo)"
  sleep 2
  scontrol update JobId="$id" StartTime=now || fail "could not release job $id"
  finish_job "$run"
  same_image "$run" "$tmp/ref-slow.exr"
  grep -q "(restart 1)" "$run/job.out" || fail "job $id did not run a second time"
  from=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["iterations_from_checkpoint"])' "$run/farm.json")
  [ "$from" -gt 0 ] || fail "iterations_from_checkpoint is $from: the job did not resume"
  echo "  resumed with $from iteration(s) from the checkpoint"
}

echo "3. the whole job requeued mid-way"
requeue_midway "$tmp/run3" scontrol
echo "4. the time limit near: the script checkpoints and requeues itself"
requeue_midway "$tmp/run4" timelimit
grep -q "time limit near: checkpointing and requeueing" "$tmp/run4/job.out" ||
  fail "the batch script's USR1 trap did not run"
echo "PASS in $((SECONDS - t0)) s after the cluster started"
