#!/usr/bin/env bash
# Farm overhead: iterations completed in a fixed wall time by the in-process renderer with 2
# threads, one farm worker with 2 threads, and two farm workers with 1 thread each, on
# scenes/cornell-box.json (path tracing) at 1024x768 (issue 4; one flush frame is 37.7 MB).
# Goal: both farm layouts reach >= 97% of the in-process iterations/s.
#
#   bench/farm_bench.sh [LUMENFARM_BIN] [SECONDS] [WIDTH HEIGHT]
#                                   (defaults: build/release/.../lumenfarm, 10, 1024 768)
#
# Prints one CSV line per layout and the ratios to the in-process run. For the farm layouts
# also the coordinator's receive-and-sum time per accepted flush (validating the frame and
# adding it to the job's exact sum, from the report's coordinator_receive_ms_per_flush), the
# number of flushes, and the bytes per second each worker sent (mean over workers). The time
# budget of the in-process run starts after the scene is loaded; that of the farm when the
# first worker is ready, so both count rendering time only.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
bin="${1:-$here/build/release/coordinator/lumenfarm}"
secs="${2:-10}"
width="${3:-1024}"
height="${4:-768}"
scene="$here/scenes/cornell-box.json"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
common=(render "$scene" --algo pt --width "$width" --height "$height" --seed 1 --time "$secs" --no-progress)

run() {  # name, flags...
  local name=$1; shift
  "$bin" "${common[@]}" "$@" --out "$out/$name.exr" > "$out/$name.log" 2>&1 || {
    echo "$name failed:"; cat "$out/$name.log"; exit 1; }
  python3 - "$out/$name.json" "$name" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
ws = r.get("workers", [])
flushes = r.get("coordinator_frames_summed", "")
ms = f"{r['coordinator_receive_ms_per_flush']:.2f}" if ws else ""
bps = f"{sum(w['bytes_per_second'] for w in ws) / len(ws) / 1e6:.2f}" if ws else ""
print(f"{sys.argv[2]},{r['iterations']},{r['wall_seconds']:.3f},"
      f"{r['iterations_per_second']:.3f},{flushes},{ms},{bps}")
PY
}

echo "layout,iterations,wall_seconds,iterations_per_second,flushes,receive_ms_per_flush,MB_per_s_per_worker"
a=$(run inprocess_t2 --in-process --threads 2); echo "$a"
b=$(run farm_w1_t2 --workers 1 --threads 2); echo "$b"
c=$(run farm_w2_t1 --workers 2 --threads 1); echo "$c"
python3 - "$a" "$b" "$c" <<'PY'
import sys
rows = [l.split(",") for l in sys.argv[1:]]
base = float(rows[0][3])
for name, it, wall, ips, *_ in rows[1:]:
    print(f"ratio {name} / inprocess_t2 (iterations/s): {float(ips) / base:.3f}")
PY
