#!/usr/bin/env bash
# Farm overhead: iterations completed in a fixed wall time by the in-process renderer with 2
# threads, one farm worker with 2 threads, and two farm workers with 1 thread each, on
# scenes/cornell-box.json (path tracing) at 480x270 (a quarter of its 1920x1080 per side, so
# one flush frame is 6.2 MB and the farm's per-flush cost shows without dominating).
#
#   bench/farm_bench.sh [LUMENFARM_BIN] [SECONDS]     (defaults: build/release/.../lumenfarm, 10)
#
# Prints one CSV line per layout and the ratios to the in-process run. The time budget of
# the in-process run starts after the scene is loaded; that of the farm when the first worker
# is ready, so both count rendering time only.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
bin="${1:-$here/build/release/coordinator/lumenfarm}"
secs="${2:-10}"
scene="$here/scenes/cornell-box.json"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
common=(render "$scene" --algo pt --width 480 --height 270 --seed 1 --time "$secs" --no-progress)

run() {  # name, flags...
  local name=$1; shift
  "$bin" "${common[@]}" "$@" --out "$out/$name.exr" > "$out/$name.log" 2>&1 || {
    echo "$name failed:"; cat "$out/$name.log"; exit 1; }
  python3 - "$out/$name.json" "$name" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
print(f"{sys.argv[2]},{r['iterations']},{r['wall_seconds']:.3f},{r['iterations_per_second']:.3f}")
PY
}

echo "layout,iterations,wall_seconds,iterations_per_second"
a=$(run inprocess_t2 --in-process --threads 2); echo "$a"
b=$(run farm_w1_t2 --workers 1 --threads 2); echo "$b"
c=$(run farm_w2_t1 --workers 2 --threads 1); echo "$c"
python3 - "$a" "$b" "$c" <<'PY'
import sys
rows = [l.split(",") for l in sys.argv[1:]]
base = float(rows[0][3])
for name, it, wall, ips in rows[1:]:
    print(f"ratio {name} / inprocess_t2 (iterations/s): {float(ips) / base:.3f}")
PY
