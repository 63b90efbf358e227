#!/usr/bin/env bash
# One lumenfarm job on a Slurm allocation (deploy/slurm/README.md):
#   - the coordinator on the first node (CURVE keys made for the job, a checkpoint folder
#     that outlives the allocation, so a requeued job resumes exactly where it was);
#   - one worker per socket on every node (`--ntasks-per-socket=1 --cpu-bind=sockets
#     --mem-bind=local`), each handed the CPU set Slurm bound it to as --cores;
#   - `lumenfarm submit` of the job; when its image is written the workers and the
#     coordinator are stopped (scancel --signal=INT on their steps) and the allocation
#     ends at once.
#
#   sbatch --nodes=4 deploy/slurm/lumenfarm.sbatch SCENE.json OUT.exr [render flags...]
#
# The scene, its files and OUT's folder must be on a filesystem every node sees at the same
# path, and so must LUMENFARM_STATE (default: $SLURM_SUBMIT_DIR/.lumenfarm), where the job
# keeps its keys and checkpoint under the job id (kept across requeues, removed at the end).
#
# Preemption and requeue (scontrol requeue, PreemptMode=REQUEUE): Slurm sends SIGTERM to
# every step; the coordinator (it runs with --checkpoint) writes its checkpoint and exits
# 143; the job starts again with the same id, the coordinator resumes from the checkpoint,
# `submit` sends the same job again and gets the exact image an uninterrupted run gives.
# Near the time limit (--signal=B:USR1@120) the script checkpoints and requeues itself.
#
# Environment (all optional): LUMENFARM_BIN (lumenfarm), LUMENFARM_PORT (5555),
# LUMENFARM_BIND (tcp://0.0.0.0:PORT), LUMENFARM_STATE, LUMENFARM_COORDINATOR_FLAGS and
# LUMENFARM_WORKER_FLAGS (extra flags, e.g. "--heartbeat-ms 200 --lease-ms 2000"),
# LUMENFARM_STOP_S (30: how long the clean end waits for the steps before killing them).
#SBATCH --job-name=lumenfarm
#SBATCH --exclusive
#SBATCH --mem=0
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --signal=B:USR1@120
set -euo pipefail
if [ $# -lt 2 ] || [ -z "${SLURM_JOB_ID:-}" ]; then
  echo "usage: sbatch [--nodes=N] $0 SCENE.json OUT.exr [render flags...]" >&2
  exit 2
fi
bin="${LUMENFARM_BIN:-lumenfarm}"
scene=$(realpath "$1")
out=$(realpath -m "$2")
shift 2
port=${LUMENFARM_PORT:-5555}
bind=${LUMENFARM_BIND:-tcp://0.0.0.0:$port}
stop_s=${LUMENFARM_STOP_S:-30}
read -r -a coordinator_flags <<< "${LUMENFARM_COORDINATOR_FLAGS:-}"
read -r -a worker_flags <<< "${LUMENFARM_WORKER_FLAGS:-}"
state="${LUMENFARM_STATE:-${SLURM_SUBMIT_DIR:-$PWD}/.lumenfarm}/$SLURM_JOB_ID"
keys="$state/keys"
log() { echo "lumenfarm.sbatch: $*" >&2; }
log "job $SLURM_JOB_ID on $SLURM_JOB_NODELIST (restart ${SLURM_RESTART_COUNT:-0}), state in $state"

# CURVE keys for this job, made once (a requeued job keeps them): the coordinator's pair and
# one client pair that the workers and `submit` share, authorised by the coordinator.
if [ ! -f "$keys/coordinator.key" ]; then
  mkdir -p "$state"
  fresh=$(mktemp -d "$state/keys.XXXXXX")
  "$bin" keygen "$fresh" --name coordinator > /dev/null
  "$bin" keygen "$fresh" --name client > /dev/null
  mkdir -p "$fresh/authorized"
  cp "$fresh/client.pub" "$fresh/authorized/client.pub"
  chmod -R go-rwx "$fresh"
  rm -rf "$keys"
  mv "$fresh" "$keys"
fi

# The coordinator's address as the workers reach it: the first node's NodeAddr.
head=$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n1)
head_addr=$(scontrol show node "$head" -o | tr ' ' '\n' | sed -n 's/^NodeAddr=//p')
addr="tcp://${head_addr:-$head}:$port"

# One worker per socket: the sockets of every node of the job.
ntasks=0
for node in $(scontrol show hostnames "$SLURM_JOB_NODELIST"); do
  sockets=$(scontrol show node "$node" -o | tr ' ' '\n' | sed -n 's/^Sockets=//p')
  ntasks=$((ntasks + ${sockets:-1}))
done

# The id of this job's step named $1 (the steps are named with srun --job-name).
step_id() {
  squeue --steps --noheader --jobs "$SLURM_JOB_ID" --format '%i %j' 2>/dev/null |
    awk -v n="$1" '$2 == n { print $1; exit }'
}
# Sends signal $1 to the tasks of the step named $2 (srun itself would not forward one
# SIGINT: it prints the tasks' status instead).
signal_step() {
  local id
  id=$(step_id "$2")
  [ -n "$id" ] && scancel --quiet --signal="$1" "$id" 2>/dev/null || true
}
# Waits up to $1 s for the pids that follow; true if they all ended.
wait_pids() {
  local deadline=$((SECONDS + $1)) p
  shift
  for p in "$@"; do
    while kill -0 "$p" 2>/dev/null; do
      [ "$SECONDS" -lt "$deadline" ] || return 1
      sleep 0.2
    done
  done
}

srun --nodes=1 --ntasks=1 --nodelist="$head" --overlap --cpu-bind=none \
  --job-name=lumenfarm-coordinator --kill-on-bad-exit=0 \
  "$bin" coordinator --bind "$bind" --public --curve-keys "$keys" \
  --checkpoint "$state/checkpoint" "${coordinator_flags[@]}" &
coordinator=$!
# One task per socket; --cpu-bind=sockets gives each the cores of its socket, and the
# worker takes exactly that set (Cpus_allowed_list) as its device. The memory is bound to
# the socket's node by Slurm (--mem-bind=local).
srun --ntasks="$ntasks" --ntasks-per-socket=1 --cpu-bind=sockets --mem-bind=local --distribution=block:block \
  --job-name=lumenfarm-workers --kill-on-bad-exit=0 \
  bash -c 'cores=$(sed -n "s/^Cpus_allowed_list:[[:space:]]*//p" /proc/self/status)
exec "$0" worker --connect "$1" --curve-keys "$2" --cores "$cores" \
  --name "$SLURMD_NODENAME:$SLURM_LOCALID" "${@:3}"' \
  "$bin" "$addr" "$keys" "${worker_flags[@]}" &
workers=$!

# Near the time limit: checkpoint (SIGTERM to the coordinator) and requeue this job.
on_time_limit() {
  log "time limit near: checkpointing and requeueing"
  signal_step TERM lumenfarm-coordinator
  wait_pids "$stop_s" "$coordinator" || true
  scontrol requeue "$SLURM_JOB_ID" || log "scontrol requeue failed: the checkpoint stays in $state/checkpoint"
}
trap on_time_limit USR1

# `submit` in the background so that a trapped signal runs at once; it sends the job again
# while the coordinator is silent, so it may start before the coordinator is up. Its
# --client-id is the job's: after a requeue the resumed coordinator hands the new submit
# the checkpointed job (or its kept result) instead of starting the render again.
"$bin" submit --coordinator "$addr" --curve-keys "$keys" --client-id "slurm-$SLURM_JOB_ID" \
  "$scene" --out "$out" "$@" &
submit=$!
rc=0
while true; do
  wait "$submit" && rc=0 || rc=$?
  kill -0 "$submit" 2>/dev/null || break  # else a trap interrupted the wait
done
trap - USR1
log "submit exited $rc; stopping the workers and the coordinator"

# The clean end: SIGINT to both steps' tasks (workers finish their iteration and leave;
# the coordinator, with no job left, exits), then wait for the sruns; a step still there
# after LUMENFARM_STOP_S is killed.
signal_step INT lumenfarm-workers
signal_step INT lumenfarm-coordinator
if ! wait_pids "$stop_s" "$workers" "$coordinator"; then
  log "steps still running after ${stop_s}s: cancelling them"
  signal_step KILL lumenfarm-workers
  signal_step KILL lumenfarm-coordinator
fi
wait "$workers" "$coordinator" 2>/dev/null || true
# A finished job leaves nothing behind; an unfinished one keeps its checkpoint for a rerun.
if [ "$rc" -eq 0 ] && [ -z "${LUMENFARM_KEEP_STATE:-}" ]; then rm -rf "$state"; fi
log "done (exit $rc)"
exit "$rc"
