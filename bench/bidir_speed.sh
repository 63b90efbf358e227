#!/usr/bin/env bash
# BPT and VCM iterations per second of two builds side by side, interleaved (old, new,
# old, new, ...) round by round, in-process at 1024x768: the Cornell box (4 iterations)
# and living-room-2 (1 iteration, needs LUMENFARM_ASSETS), with 2 threads, plus the new
# build's Cornell box with 1 thread for its thread scaling. Seconds are the report's
# render time (iterations / iterations_per_second: scene loading excluded).
#
#   bench/bidir_speed.sh OLD_LUMENFARM NEW_LUMENFARM [ROUNDS]     (default 3 rounds)
#
# Prints every run, then per figure the medians, new/old as the median of the per-round
# ratios, VCM/BPT cost per iteration and 1 -> 2 thread scaling of the new build.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
old=$(realpath "$1") new=$(realpath "$2") rounds="${3:-3}"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
rows=()
run() {  # round, build label, binary, scene, algo, iterations, threads
  local out="$work/$2-$4-$5-$7.exr" rate
  "$3" render "$here/scenes/$4.json" --algo "$5" --in-process --threads "$7" --width 1024 \
    --height 768 --iterations "$6" --seed 1 --no-progress --out "$out" \
    > "$work/log" 2>&1 || { echo "bidir_speed: $3 failed" >&2; cat "$work/log" >&2; exit 1; }
  rate=$(/usr/bin/python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['iterations_per_second'])" "${out%.exr}.json")
  rows+=("$1,$2,$4 $5 t$7,$rate")
  echo "round $1 $2 $4 $5 threads $7: $rate it/s"
}
for ((k = 1; k <= rounds; ++k)); do
  for algo in bpt vcm; do
    for which in old new; do
      run "$k" "$which" "${!which}" cornell-box "$algo" 4 2
      run "$k" "$which" "${!which}" living-room-2 "$algo" 1 2
    done
    run "$k" new "$new" cornell-box "$algo" 2 1
  done
done
/usr/bin/python3 - "${rows[@]}" <<'PY'
import statistics as st, sys
rows = [l.split(",") for l in sys.argv[1:]]
val = {}
for k, which, fig, v in rows:
    val.setdefault((fig, which), {})[k] = float(v)
def med(fig, which):
    return st.median(val[(fig, which)].values())
print("\nfigure, old median it/s, new median it/s, new/old (median of per-round ratios)")
for fig in dict.fromkeys(r[2] for r in rows):
    if (fig, "old") not in val:
        continue
    o, n = val[(fig, "old")], val[(fig, "new")]
    ratios = [n[k] / o[k] for k in o if k in n]
    print(f"{fig}, {med(fig, 'old'):.4g}, {med(fig, 'new'):.4g}, {st.median(ratios):.3f} "
          f"(per-round {min(ratios):.3f}-{max(ratios):.3f})")
for scene in ("cornell-box", "living-room-2"):
    for which in ("old", "new"):
        c = med(f"{scene} bpt t2", which) / med(f"{scene} vcm t2", which)
        print(f"VCM / BPT cost per iteration, {scene}, {which}: {c:.3f}")
for algo in ("bpt", "vcm"):
    s = med(f"cornell-box {algo} t2", "new") / med(f"cornell-box {algo} t1", "new")
    print(f"1 -> 2 threads, cornell-box {algo}, new: {s:.3f}x")
PY
