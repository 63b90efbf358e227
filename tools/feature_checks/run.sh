#!/usr/bin/env bash
# The new scene features against Mitsuba 3: PLY (ascii, both binary endiannesses), a
# serialized mesh, near/far clipping with focal_length, focal_length alone, and an RGBE
# envmap (RLE and flat). Each scene is made by the generators, converted, rendered by
# Mitsuba 3 (scalar_rgb, path, 2 x 2048 spp) and by lumenfarm (pt, 2 x 2048 iterations),
# and compared on a 4x4 grid (2 % tolerance, standard errors from the halves) and on a
# 16x12 grid. Needs Mitsuba 3 from PyPI in MI_PYTHON's environment
# (python3 -m venv V && V/bin/pip install mitsuba numpy); never run by the tests.
# usage: MI_PYTHON=V/bin/python LUMENFARM_BIN=build/release/app/lumenfarm \
#        bash tools/feature_checks/run.sh [CHECK_DIR]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
P="${MI_PYTHON:?set MI_PYTHON to a python with mitsuba installed}"
B="${LUMENFARM_BIN:-$root/build/release/app/lumenfarm}"
export CHECK_DIR="$(mkdir -p "${1:-feature_check}" && cd "${1:-feature_check}" && pwd)"
"$P" "$here/gen_meshes.py"
"$P" "$here/gen_sensor_envmap.py"
cd "$CHECK_DIR"
mkdir -p out
for sd in s1_ply:65 s2_serialized:65 s3a_clip:65 s3c_focal:65 s3b_hdr:8 s3d_hdrflat:8; do
  s="${sd%%:*}"; d="${sd##*:}"
  "$P" "$root/tools/mitsuba2json.py" "scenes/$s.xml" "scenes/$s.json"
  "$P" "$root/tools/render_mitsuba_ref.py" "scenes/$s.xml" --width 128 --height 96 --spp 4096 \
    --seed 0 --halves --threads 2 --out "out/mi_$s.exr"
  for k in 0 1; do
    "$B" render "scenes/$s.json" --algo pt --in-process --threads 2 --iterations 2048 \
      --width 128 --height 96 --max-depth "$d" --seed "$k" --no-progress --out "out/lf_${s}_$k.exr"
  done
  "$P" - "$s" <<'PY'
import sys, numpy as np, mitsuba as mi
mi.set_variant('scalar_rgb')
s = sys.argv[1]
a, b = (np.array(mi.Bitmap('out/lf_%s_%d.exr' % (s, k)))[..., :3] for k in (0, 1))
mi.Bitmap(np.ascontiguousarray(((a + b) / 2).astype(np.float32)),
          mi.Bitmap.PixelFormat.RGB).write('out/lf_%s.exr' % s)
PY
  echo "== $s"
  "$P" "$root/tools/compare_scene.py" "out/lf_$s.exr" "out/mi_$s.exr" --grid 4x4 --tol 0.02 \
    --a-halves "out/lf_${s}_0.exr" "out/lf_${s}_1.exr" --b-halves "out/mi_${s}_a.exr" "out/mi_${s}_b.exr"
  "$P" "$here/compare_grid.py" "out/lf_$s.exr" "out/mi_$s.exr" 16 12
done
