#!/usr/bin/env bash
# bench/results.sh [--short] [--bin LUMENFARM] [--out DIR] [--no-run]: runs the study behind
# docs/results.md and writes docs/results.md and its figures (docs/results/*.png).
#   bench/results.json        the five scenes at 1024x768, about 10 minutes on 2 cores
#   --short                   bench/results-short.json: the same at 256x192 with shorter
#                             budgets, to check the pipeline (a few minutes)
# Needs LUMENFARM_ASSETS (e.g. /work/shared/scenes) for the scenes' meshes and textures,
# and Debian's python3-matplotlib. References are cached in OUT/references: a second run
# with the same plan reuses them. The default binary is build/release (else build/ci).
# --no-run writes the page from the study already in OUT/study (no render).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
plan=$root/bench/results.json
label="the full plan, bench/results.json"
bin=""
run=1
out=$root/build/results
while [ $# -gt 0 ]; do
  case $1 in
    --short) plan=$root/bench/results-short.json
             label="the SHORT plan, bench/results-short.json (pipeline check, not the figures to quote)"
             out=$root/build/results-short; shift ;;
    --bin) bin=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --no-run) run=0; shift ;;
    *) echo "usage: bench/results.sh [--short] [--bin LUMENFARM] [--out DIR] [--no-run]" >&2; exit 2 ;;
  esac
done
if [ -z "$bin" ]; then
  for b in "$root/build/release/app/lumenfarm" "$root/build/ci/app/lumenfarm"; do
    [ -x "$b" ] && { bin=$b; break; }
  done
fi
[ -n "$bin" ] || { echo "results.sh: build lumenfarm first (cmake --preset release)" >&2; exit 1; }
: "${LUMENFARM_ASSETS:?set LUMENFARM_ASSETS to the folder of the scene assets, e.g. /work/shared/scenes}"
export LUMENFARM_ASSETS
start=$(date -u +%s)
if [ $run = 1 ]; then
  rm -rf "$out/study"
  "$bin" study "$plan" --out "$out/study" --references "$out/references"
  minutes=$(( ($(date -u +%s) - start + 59) / 60 ))
  echo "$minutes" > "$out/study/minutes"
fi
minutes=$(cat "$out/study/minutes" 2>/dev/null || echo "?")
rev=$(git -C "$root" rev-parse --short HEAD 2>/dev/null || echo unknown)
images=$root/docs/results
rm -rf "$images"
mkdir -p "$images"
while read -r png; do cp "$out/study/$png" "$images/"; done < "$out/study/plots.txt"
cp "$out/study/runs.csv" "$out/study/errors.csv" "$images/"
py=/usr/bin/python3
[ -x "$py" ] || py=python3
cmdline="LUMENFARM_ASSETS=$LUMENFARM_ASSETS bash bench/results.sh"
note=""
if [ "$plan" = "$root/bench/results-short.json" ]; then
  cmdline="$cmdline --short"
  note="A short run checks the pipeline: budgets of about a second on a 2-core machine shared with other jobs give noisy timings, so the verdicts below (computed from these numbers) may flip on a quiet run of bench/results.json."
fi
"$py" "$root/bench/results_md.py" --study "$out/study" --plan "$plan" --images "$images" \
  --command "$cmdline" --note "$note" \
  --run-line "Produced by $label, run on $(date -u +%Y-%m-%d) at git $rev in about $minutes minute(s) (\`$cmdline\`)." \
  > "$root/docs/results.md"
echo "results.sh: wrote docs/results.md and $(wc -l < "$out/study/plots.txt") figure(s) in docs/results/"
