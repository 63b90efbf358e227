#!/usr/bin/env bash
# Quick start: install the packages, build (release preset), and render the default scene,
# the Cornell box, with the embedded default to out.exr, out.png and out.json.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/install-deps.sh
cmake --preset release > /dev/null
cmake --build --preset release
./build/release/app/lumenfarm render scenes/cornell-box.json \
  --width 512 --height 384 --iterations 256 --out out.exr "$@"
