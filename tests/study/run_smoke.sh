#!/usr/bin/env bash
# run_smoke.sh LUMENFARM OUT PYTHON: runs the smoke plan into OUT (fresh, references
# included, so nothing is taken from an earlier run's cache) and checks it.
set -euo pipefail
bin=$1 out=$2 py=${3:-python3}
here=$(cd "$(dirname "$0")" && pwd)
rm -rf "$out"
mkdir -p "$out"
"$bin" study "$here/smoke.json" --out "$out/study" --references "$out/references"
"$py" "$here/check_study.py" "$out/study" --error-points 9
