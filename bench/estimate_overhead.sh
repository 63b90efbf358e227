#!/usr/bin/env bash
# The cost of the live error estimate's half-sums and of snapshots, in iterations/s:
# an old build (without them) against this one, with and without snapshots, interleaved
# (old, new, new+snapshots, ...) round by round so that a change in the machine's load
# hits all alike, in-process and on the embedded farm.
#
#   bench/estimate_overhead.sh OLD_BUILD NEW_BUILD [ROUNDS] [SECONDS] [WIDTH HEIGHT]
#       (OLD_BUILD, NEW_BUILD: a build folder or the lumenfarm binary; defaults: 5 rounds,
#        6 s per run, 512x384, the Cornell box with PT; BENCH_SCENE and BENCH_ALGO override)
#
# "snapshots" writes a snapshot every half second (--snapshot-at 0.5,1,1.5,...): far more
# than a study's 2^k s, so an upper bound on their cost. Prints every run, then per figure
# the medians and new/old as the median of the per-round ratios, in iterations per wall
# second and per CPU second (user + system of the render and its workers); the target is
# >= 0.98.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
find_bin() {
  if [ -f "$1" ]; then realpath "$1"; return; fi
  local f
  f=$(find "$1" -type f -name lumenfarm -perm -u+x | head -n1)
  [ -n "$f" ] || { echo "estimate_overhead: no lumenfarm under $1" >&2; exit 1; }
  realpath "$f"
}
old=$(find_bin "$1") new=$(find_bin "$2")
rounds="${3:-5}" seconds="${4:-6}" width="${5:-512}" height="${6:-384}"
scene="${BENCH_SCENE:-$here/scenes/cornell-box.json}" algo="${BENCH_ALGO:-pt}"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
times=$(/usr/bin/python3 -c "print(','.join(str(0.5*i) for i in range(1, int(2*$seconds))))")
rows=()
run() {  # round, label, binary, layout flags, extra flags
  local out="$work/$2.exr"
  rm -rf "$work/snaps"
  # Iterations per wall second and per CPU second of the render and its workers (children
  # it waits for): the second is far less sensitive to other load on a shared machine.
  local line
  line=$(/usr/bin/python3 - "$work/$2" "$3" render "$scene" --algo "$algo" --width "$width" \
    --height "$height" --time "$seconds" --seed 1 --no-progress --out "$out" $4 $5 <<'PY'
import json, resource, subprocess, sys
log = open(sys.argv[1] + ".log", "w")
r = subprocess.run(sys.argv[2:], stdout=log, stderr=log)
if r.returncode:
    sys.exit("failed: " + " ".join(sys.argv[2:]))
u = resource.getrusage(resource.RUSAGE_CHILDREN)
rep = json.load(open(sys.argv[1] + ".json"))
print(rep["iterations_per_second"], rep["iterations"] / (u.ru_utime + u.ru_stime))
PY
  ) || { echo "estimate_overhead: $2 failed" >&2; cat "$work/$2.log" >&2; exit 1; }
  rows+=("$1,$2 it/s,${line% *}" "$1,$2 it/cpu-s,${line#* }")
  echo "round $1 $2: ${line% *} it/s, ${line#* } it per CPU second"
}
for ((k = 1; k <= rounds; ++k)); do
  for layout in in-process farm; do
    if [ "$layout" = in-process ]; then flags="--in-process --threads 2"; else flags="--workers 2 --threads 1"; fi
    run "$k" "$layout-old" "$old" "$flags" ""
    run "$k" "$layout-new" "$new" "$flags" ""
    run "$k" "$layout-new+snapshots" "$new" "$flags" "--snapshot-at $times --snapshot-dir $work/snaps"
  done
done
/usr/bin/python3 - "${rows[@]}" <<'PY'
import statistics as st, sys
rows = [l.split(",") for l in sys.argv[1:]]
val = {(r[0], r[1]): float(r[2]) for r in rows}
rounds = sorted({r[0] for r in rows})
print("\nfigure, old median, new median, new/old (median of per-round ratios), rounds")
for unit in ("it/s", "it/cpu-s"):
    for layout in ("in-process", "farm"):
        o = [val[(k, f"{layout}-old {unit}")] for k in rounds]
        for which in ("new", "new+snapshots"):
            n = [val[(k, f"{layout}-{which} {unit}")] for k in rounds]
            ratios = [b / a for a, b in zip(o, n)]
            print(f"{layout} {which} {unit}, {st.median(o):.4g}, {st.median(n):.4g}, "
                  f"{st.median(ratios):.3f} (per-round {min(ratios):.3f}-{max(ratios):.3f}), "
                  f"{len(ratios)}")
PY
