#!/usr/bin/env bash
# Renders every scene in scenes/ with PT, BPT and VCM at a small size (in-process, and the
# embedded farm for the Cornell box) and prints one SHA-256 of each EXR per render.
# Run it with an old and a new build and diff the two outputs: a refactoring must leave
# every line unchanged.
#
#   tools/check_images.sh BUILD/coordinator/lumenfarm OUTDIR > hashes.txt
#
# Scenes whose meshes live in the shared scenes (Sponza) need LUMENFARM_ASSETS; without it
# their lines say FAILED in both outputs.
set -euo pipefail
bin="$(realpath "$1")"
out="$2"
root="$(cd "$(dirname "$0")/.." && pwd)"
mkdir -p "$out"
w=48 h=32 n=2 seed=7
pixels_sha() { sha256sum "$1" | cut -d" " -f1; }
for scene in "$root"/scenes/*.json; do
  name="$(basename "$scene" .json)"
  for algo in pt bpt vcm; do
    img="$out/$name-$algo.exr"
    if ! "$bin" render "$scene" --algo "$algo" --in-process --threads 2 --width $w --height $h \
        --iterations $n --seed $seed --out "$img" --no-progress >"$out/$name-$algo.log" 2>&1; then
      echo "$name $algo in-process FAILED (see $out/$name-$algo.log)"
      continue
    fi
    echo "$name $algo in-process $(pixels_sha "$img")"
  done
done
for algo in pt bpt vcm; do
  img="$out/cornell-box-$algo-farm.exr"
  if "$bin" render "$root/scenes/cornell-box.json" --algo "$algo" --workers 2 --threads 1 \
      --width $w --height $h --iterations 4 --seed $seed --out "$img" --no-progress \
      >"$out/cornell-box-$algo-farm.log" 2>&1; then
    echo "cornell-box $algo farm $(pixels_sha "$img")"
  else
    echo "cornell-box $algo farm FAILED (see $out/cornell-box-$algo-farm.log)"
  fi
done
