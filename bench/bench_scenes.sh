#!/usr/bin/env bash
# The real scenes, one process each: load time, BVH build time and memory, then
# iterations/s of PT, BPT and VCM at 1024x768 with 2 threads, with a NaN/Inf check of every
# film; with --agree, also PT/BPT/VCM region means at a low resolution (worst difference in
# combined standard errors, each iteration one sample).
#
#   bench/bench_scenes.sh [BENCH_SCENE_BIN] [--seconds S] [--agree W H N] [SCENE.json ...]
#        (defaults: build/release/bench/bench_scene, 20 s per algorithm, the five scenes)
#
# Needs LUMENFARM_ASSETS pointing at the assets (../shared/scenes); sets it if unset.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
bin="$here/build/release/bench/bench_scene"
if [[ $# -gt 0 && -x "$1" && "$1" != *.json ]]; then bin="$1"; shift; fi
seconds=20
agree=()
scenes=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --agree) agree=(--agree "$2" "$3" "$4"); shift 4 ;;
    *) scenes+=("$1"); shift ;;
  esac
done
if [[ ${#scenes[@]} -eq 0 ]]; then
  for s in cornell-box veach-bidir living-room living-room-2 sponza; do
    scenes+=("$here/scenes/$s.json")
  done
fi
export LUMENFARM_ASSETS="${LUMENFARM_ASSETS:-$here/../shared/scenes}"
echo "# $(date -u +%FT%TZ) $(nproc) cores, load: $(cut -d' ' -f1-3 /proc/loadavg)"
status=0
for s in "${scenes[@]}"; do
  echo "## $(basename "$s")"
  "$bin" "$s" --width 1024 --height 768 --threads 2 --seconds "$seconds" "${agree[@]}" || status=1
done
exit $status
