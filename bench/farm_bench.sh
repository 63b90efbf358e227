#!/usr/bin/env bash
# Farm overhead: iterations completed in a fixed wall time by the in-process renderer with 2
# threads, one farm worker with 2 threads, and two farm workers with 1 thread each, on
# scenes/cornell-box.json (path tracing) at 1024x768. Goal: both farm layouts
# reach >= 97% of the in-process iterations/s.
#
#   bench/farm_bench.sh [LUMENFARM_BIN] [SECONDS] [REPEATS] [WIDTH HEIGHT]
#                       (defaults: build/release/app/lumenfarm, 10, 5, 1024 768)
#
# The three layouts run in turn, REPEATS rounds of them (interleaved, so a change in the
# machine's load hits all three alike). One CSV line per run, then per layout the medians,
# and the ratios to the in-process run: of the median iterations/s, and the median of the
# per-round ratios. Columns:
#   iterations, wall_seconds, iterations_per_second: from the report. The time budget of
#     the in-process run starts after the scene is loaded; that of the farm when the first
#     worker is ready, so both count rendering time only (the farm's includes its drain).
#   cpu_ms_per_iteration: user + system CPU time of the whole run (coordinator and workers,
#     loading and writing included) per iteration. On a busy machine this is the steadier
#     figure: its ratio is what the iterations/s ratio would be with the cores to ourselves.
#   flushes, receive_ms_per_flush: accepted flushes, and the coordinator's time to validate
#     a flush's frame and add it to the job's exact sum (coordinator_receive_ms_per_flush).
#   MB_per_s_per_worker, frame_MB: what each worker sent per second of the job (mean over
#     workers) and per flush (frames are 18.9 MB at 1024x768 when every block is narrow).
#   convert_ms_per_iteration: a worker's time rounding an iteration into its exact sum.
#   pack_ms_per_flush: a worker's time writing a flush's frame (and clearing its sum).
#   wait_ms: time the workers' render threads waited with no assignment in hand (summed).
# The load average is printed before and after: other work on the machine skews all figures.
# FARM_FLAGS adds flags to the two farm layouts (e.g. FARM_FLAGS="--flush-ms 2000").
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
bin="${1:-$here/build/release/app/lumenfarm}"
secs="${2:-10}"
repeats="${3:-5}"
width="${4:-1024}"
height="${5:-768}"
scene="$here/scenes/cornell-box.json"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
common=(render "$scene" --algo pt --width "$width" --height "$height" --seed 1 --time "$secs" --no-progress)

run() {  # name, flags...
  local name=$1; shift
  local cpu
  cpu=$( { TIMEFORMAT='%U %S'; time "$bin" "${common[@]}" "$@" --out "$out/$name.exr" \
           > "$out/$name.log" 2>&1; } 2>&1 ) || { echo "$name failed:"; cat "$out/$name.log"; exit 1; }
  python3 - "$out/$name.json" "$name" "$cpu" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
user, sys_ = (float(x) for x in sys.argv[3].split())
ws = r.get("workers", [])
it = r["iterations"]
cols = [sys.argv[2], str(it), f"{r['wall_seconds']:.3f}", f"{r['iterations_per_second']:.3f}",
        f"{1000 * (user + sys_) / it:.1f}"]
if ws:
    flushes = r["coordinator_frames_summed"]
    sent = sum(w["bytes_sent"] for w in ws)
    conv = sum(w.get("convert_seconds", 0) for w in ws)
    pack = sum(w.get("pack_seconds", 0) for w in ws)
    wait = sum(w.get("wait_seconds", 0) for w in ws)
    cols += [str(flushes), f"{r['coordinator_receive_ms_per_flush']:.2f}",
             f"{sum(w['bytes_per_second'] for w in ws) / len(ws) / 1e6:.2f}",
             f"{sent / max(1, flushes) / 1e6:.2f}", f"{1000 * conv / it:.2f}",
             f"{1000 * pack / max(1, flushes):.2f}", f"{1000 * wait:.1f}"]
else:
    cols += [""] * 7
print(",".join(cols))
PY
}

echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"
header="layout,iterations,wall_seconds,iterations_per_second,cpu_ms_per_iteration,flushes,receive_ms_per_flush,MB_per_s_per_worker,frame_MB,convert_ms_per_iteration,pack_ms_per_flush,wait_ms"
echo "$header"
rows=()
for ((k = 1; k <= repeats; ++k)); do
  for layout in "inprocess_t2 --in-process --threads 2" \
                "farm_w1_t2 --workers 1 --threads 2 ${FARM_FLAGS:-}" \
                "farm_w2_t1 --workers 2 --threads 1 ${FARM_FLAGS:-}"; do
    # shellcheck disable=SC2086
    line=$(run $layout)
    echo "$line"
    rows+=("$line")
  done
done
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
python3 - "$header" "${rows[@]}" <<'PY'
import statistics as st, sys
names = sys.argv[1].split(",")
rows = [dict(zip(names, l.split(","))) for l in sys.argv[2:]]
layouts = list(dict.fromkeys(r["layout"] for r in rows))
med = lambda xs: st.median(xs) if xs else float("nan")
def col(layout, c):
    return [float(r[c]) for r in rows if r["layout"] == layout and r[c] != ""]
print("median," + ",".join(names[1:]))
for l in layouts:
    print(l + "," + ",".join(f"{med(col(l, c)):.3f}" if col(l, c) else "" for c in names[1:]))
base = layouts[0]
rounds = [rows[i:i + len(layouts)] for i in range(0, len(rows), len(layouts))]
for l in layouts[1:]:
    ips = med(col(l, "iterations_per_second")) / med(col(base, "iterations_per_second"))
    per_round = med([float(next(r for r in g if r["layout"] == l)["iterations_per_second"]) /
                     float(next(r for r in g if r["layout"] == base)["iterations_per_second"])
                     for g in rounds])
    cpu = med(col(base, "cpu_ms_per_iteration")) / med(col(l, "cpu_ms_per_iteration"))
    print(f"ratio {l} / {base}: iterations/s of medians {ips:.3f}, median per round "
          f"{per_round:.3f}, CPU per iteration (base/farm) {cpu:.3f}")
PY
