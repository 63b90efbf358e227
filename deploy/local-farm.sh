#!/usr/bin/env bash
# A farm of separate processes on this machine: one coordinator on loopback and one worker
# per NUMA node (or N workers splitting the allowed cores), then one submitted job. The
# embedded `lumenfarm render --workers N` does the same in one command; this script shows
# the pieces a cluster runs on its own.
#
#   deploy/local-farm.sh SCENE.json OUT.exr [N_WORKERS] [render flags...]
set -euo pipefail
bin="${LUMENFARM_BIN:-lumenfarm}"
scene=$1; out=$2; n=${3:-0}; shift $(( $# < 3 ? $# : 3 ))
addr="ipc://${TMPDIR:-/tmp}/lumenfarm-$$.sock"
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT

"$bin" coordinator --bind "$addr" & pids+=($!)
if [ "$n" -le 0 ]; then
  nodes=$(hwloc-calc --number-of numanode machine:0 2>/dev/null || echo 1)
  for k in $(seq 0 $((nodes - 1))); do "$bin" worker --connect "$addr" --numa-node "$k" & pids+=($!); done
else
  cores=($(taskset -cp $$ | sed 's/.*: //' | tr ',' '\n' | awk -F- '{ if (NF==2) for (i=$1;i<=$2;i++) print i; else print $1 }'))
  per=$(( ${#cores[@]} / n )); [ "$per" -ge 1 ] || per=1
  for k in $(seq 0 $((n - 1))); do
    list=$(printf '%s\n' "${cores[@]:$((k * per)):$per}" | paste -sd, -)
    "$bin" worker --connect "$addr" --cores "${list:-${cores[0]}}" & pids+=($!)
  done
fi
"$bin" submit --coordinator "$addr" "$scene" --out "$out" "$@"
