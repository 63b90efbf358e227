#!/usr/bin/env bash
# Two builds side by side on this machine, interleaved (old, new, old, new, ...), so that a
# change in the machine's load hits both alike:
#   - bench_vcm's PT, BPT and VCM iterations/s with T threads, per scene;
#   - bench/farm_bench.sh's farm / in-process ratios (one round of it per build and round).
# Prints every run, then per figure the median of each build and new/old (median of the
# per-round ratios). A refactoring should leave every ratio within run-to-run noise of 1.
#
#   bench/compare_builds.sh OLD_BUILD_DIR NEW_BUILD_DIR [ROUNDS] [WIDTH HEIGHT] [FARM_SECONDS]
#       (defaults: 5 rounds, 256x192, 4 s; scenes: BENCH_SCENES, default the Cornell box
#        and the Living Room, the latter needing LUMENFARM_ASSETS)
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
old="$(realpath "$1")" new="$(realpath "$2")"
rounds="${3:-5}" width="${4:-256}" height="${5:-192}" farm_s="${6:-4}"
threads=2
scenes=(${BENCH_SCENES:-$here/scenes/cornell-box.json $here/scenes/living-room.json})
find_bin() {  # build dir, name: the binary wherever the build's layout put it
  local f
  f=$(find "$1" -type f -name "$2" -perm -u+x | head -n1)
  [ -n "$f" ] || { echo "compare_builds: no $2 under $1" >&2; exit 1; }
  echo "$f"
}
rows=()
for ((k = 1; k <= rounds; ++k)); do
  for which in old new; do
    dir=${!which}
    vcm=$(find_bin "$dir" bench_vcm)
    for scene in "${scenes[@]}"; do
      name=$(basename "$scene" .json)
      while IFS=, read -r measure algo t median _; do
        [ "$measure" = iterations_per_s ] && [ "$t" = "$threads" ] || continue
        rows+=("$k,$which,$name $algo it/s,$median")
        echo "round $k $which $name $algo: $median it/s"
      done < <("$vcm" --scene "$scene" --width "$width" --height "$height" --threads $threads \
                 --repeats 1)
    done
    lf=$(find_bin "$dir" lumenfarm)
    while read -r line; do
      case "$line" in
        "ratio "*)
          layout=$(echo "$line" | cut -d' ' -f2)
          value=$(echo "$line" | sed 's/.*median per round \([0-9.]*\),.*/\1/')
          rows+=("$k,$which,farm $layout / in-process,$value")
          echo "round $k $which farm $layout / in-process: $value" ;;
      esac
    done < <(bash "$here/bench/farm_bench.sh" "$lf" "$farm_s" 1 "$width" "$height")
  done
done
/usr/bin/python3 - "${rows[@]}" <<'PY'
import statistics as st, sys
rows = [l.split(",") for l in sys.argv[1:]]
figures = list(dict.fromkeys(r[2] for r in rows))
print("\nfigure, old median, new median, new/old (median of per-round ratios), rounds")
for f in figures:
    val = {(r[0], r[1]): float(r[3]) for r in rows if r[2] == f}
    ks = sorted({k for k, _ in val})
    ratios = [val[(k, "new")] / val[(k, "old")] for k in ks if (k, "new") in val and (k, "old") in val]
    o = st.median(v for (k, w), v in val.items() if w == "old")
    n = st.median(v for (k, w), v in val.items() if w == "new")
    spread = f" (per-round {min(ratios):.3f}-{max(ratios):.3f})" if ratios else ""
    print(f"{f}, {o:.4g}, {n:.4g}, {st.median(ratios):.3f}{spread}, {len(ratios)}")
PY
