#!/usr/bin/env bash
# One lumenfarm job on a Slurm allocation: the coordinator on the first node, one worker per
# socket (NUMA node) on every node, bound by Slurm to that socket's cores (the worker reads
# its CPU set with sched_getaffinity and binds its memory to the node), then the job.
#
#   sbatch --nodes=4 --ntasks-per-node=2 --cpus-per-task=<cores per socket> \
#          deploy/slurm/lumenfarm.sbatch SCENE.json OUT.exr [render flags...]
#
# The scene must be on a shared filesystem at the same path on every node (workers check its
# content hash). The coordinator listens on the cluster network (--public): until CURVE keys
# are implemented, run this only on a trusted network.
#SBATCH --job-name=lumenfarm
#SBATCH --exclusive
set -euo pipefail
bin="${LUMENFARM_BIN:-lumenfarm}"
scene=$(realpath "$1"); out=$2; shift 2
port=${LUMENFARM_PORT:-5555}
head=$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n1)
addr="tcp://$head:$port"

srun --nodes=1 --ntasks=1 --nodelist="$head" --overlap --cpu-bind=none \
  "$bin" coordinator --bind "tcp://0.0.0.0:$port" --public &
coord=$!
sleep 1
# One task per socket; Slurm's binding gives each the cores of one socket.
srun --cpu-bind=sockets --distribution=block:block \
  bash -c "exec \"$bin\" worker --connect \"$addr\" --name \"\$(hostname):\$SLURM_LOCALID\"" &
workers=$!
"$bin" submit --coordinator "$addr" "$scene" --out "$out" "$@"
kill -INT "$coord" 2>/dev/null || true
kill "$workers" 2>/dev/null || true
wait || true
