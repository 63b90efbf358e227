#!/usr/bin/env python3
"""Compare two linear-RGB EXR renders region by region.

Usage: python3 tools/compare_regions.py A.exr B.exr [--regions FILE.json] [--tol 0.01]

For each named rectangle, prints the per-channel mean of A and of B and the relative difference
|A - B| / |B| (B is the reference), and exits 1 if any channel of any region differs by more
than --tol. Exit status 2 means it could not compare (bad arguments, unreadable image, empty
region).

Dev-only check tool: it reads EXR files with the `mitsuba` Python package (pip install mitsuba),
which the product does not depend on.

Regions are rectangles [x0, y0, x1, y1] in fractions of the image width and height (x to the
right, y down, (0, 0) the top-left corner). A pixel belongs to a region when its whole area
lies inside the rectangle. The defaults are for scenes/cornell-box.json (fov 45 along x) and
were chosen on a 160x120 render: each rectangle lies on a single face of the box with a margin
of 1 to 1.5 pixels at 160x120 (the light is one pixel row there). They hold at any resolution
of the reference aspect 4:3 (checked at 160x120, 200x150, 320x240, 480x360 and 640x480) and,
because the cornell camera's fov is horizontal, at other aspects too: for an image of aspect
w/h != "aspect", the vertical fractions are remapped about the image centre,
y' = 0.5 + (y - 0.5) * (w/h) / aspect (checked at 1920x1080 and 640x360). Below about 120 rows
the one-pixel-high light region can be empty, which is an error.

A and B must have the same size: which pixels a rectangle takes in changes with the resolution,
and the shading varies across each face, so region means are only comparable on one pixel grid.

A --regions file is JSON: {"aspect": 1.3333333333333333, "regions": {"name": [x0, y0, x1, y1],
...}}; without "aspect" the image must have the aspect the fractions were meant for (no
remapping is done).
"""

import argparse
import json
import math
import sys

REFERENCE_ASPECT = 4.0 / 3.0

# Cornell box (scenes/cornell-box.json, converted from shared/scenes/cornell-box/scene_mitsuba3.xml).
DEFAULT_REGIONS = {
    "left_red_wall":    [0.3016, 0.3053, 0.3359, 0.6947],
    "right_green_wall": [0.6641, 0.3063, 0.6984, 0.6937],
    "back_wall":        [0.3547, 0.3063, 0.6453, 0.4395],
    "floor":            [0.3258, 0.7480, 0.4851, 0.7687],
    "ceiling":          [0.3274, 0.2313, 0.6726, 0.2541],
    "light":            [0.4712, 0.2645, 0.5270, 0.2751],
    "short_box_front":  [0.5008, 0.6188, 0.5968, 0.7458],
    "tall_box_front":   [0.4149, 0.4657, 0.4820, 0.7218],
}


class CompareError(Exception):
    pass


def load_exr(path):
    """Returns (width, height, pixels) with pixels a height x width x 3 float64 numpy array."""
    try:
        import mitsuba as mi
    except ImportError:
        raise CompareError("reading EXR files needs the mitsuba Python package: "
                           "pip install mitsuba  (a dev-only dependency of this check tool)")
    variants = mi.variants()
    if mi.variant() is None:
        mi.set_variant("scalar_rgb" if "scalar_rgb" in variants else variants[0])
    try:
        bmp = mi.Bitmap(path)
    except Exception as e:
        raise CompareError("%s: cannot read: %s" % (path, e))
    fmt = bmp.pixel_format()
    if fmt not in (mi.Bitmap.PixelFormat.RGB, mi.Bitmap.PixelFormat.RGBA):
        raise CompareError("%s: pixel format %s, expected RGB or RGBA" % (path, fmt))
    if bmp.srgb_gamma():
        raise CompareError("%s: not linear (sRGB gamma)" % path)
    bmp = bmp.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, False)
    try:
        import numpy as np
    except ImportError:
        raise CompareError("reading EXR pixels needs numpy: pip install numpy")
    arr = np.array(bmp, dtype=np.float64)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise CompareError("%s: unexpected image shape %s" % (path, arr.shape))
    height, width = arr.shape[0], arr.shape[1]
    return width, height, arr


def pixel_span(lo, hi, n):
    """Indices of the pixels (out of n) whose whole extent [i/n, (i+1)/n] lies in [lo, hi]."""
    eps = 1e-9
    first = max(0, math.ceil(lo * n - eps))
    last = min(n, math.floor(hi * n + eps))   # exclusive
    return range(first, last)


def region_mean(img, rect, aspect):
    width, height, rows = img
    x0, y0, x1, y1 = rect
    if aspect is not None:
        k = (width / height) / aspect
        y0, y1 = 0.5 + (y0 - 0.5) * k, 0.5 + (y1 - 0.5) * k
    xs, ys = pixel_span(x0, x1, width), pixel_span(y0, y1, height)
    count = len(xs) * len(ys)
    if count == 0:
        return None, 0
    block = rows[ys.start:ys.stop, xs.start:xs.stop, :]
    return [float(v) for v in block.mean(axis=(0, 1))], count


def load_regions(path):
    if path is None:
        return DEFAULT_REGIONS, REFERENCE_ASPECT
    try:
        with open(path) as f:
            data = json.load(f)
    except (OSError, ValueError) as e:
        raise CompareError("%s: %s" % (path, e))
    aspect = None
    if isinstance(data, dict) and "regions" in data:
        extra = set(data) - {"regions", "aspect"}
        if extra:
            raise CompareError("%s: unknown keys %s" % (path, sorted(extra)))
        aspect = data.get("aspect")
        data = data["regions"]
    if not isinstance(data, dict) or not data:
        raise CompareError("%s: expected a non-empty map of name -> [x0, y0, x1, y1]" % path)
    for name, rect in data.items():
        ok = (isinstance(rect, list) and len(rect) == 4
              and all(isinstance(v, (int, float)) for v in rect)
              and 0 <= rect[0] < rect[2] <= 1 and 0 <= rect[1] < rect[3] <= 1)
        if not ok:
            raise CompareError("%s: region %r must be [x0, y0, x1, y1] with 0 <= x0 < x1 <= 1 "
                               "and 0 <= y0 < y1 <= 1" % (path, name))
    return data, aspect


def main(argv=None):
    ap = argparse.ArgumentParser(description="Compare two linear RGB EXRs region by region.")
    ap.add_argument("a", metavar="A.exr", help="image under test")
    ap.add_argument("b", metavar="B.exr", help="reference image")
    ap.add_argument("--regions", metavar="FILE.json",
                    help="regions to compare (default: the cornell box regions)")
    ap.add_argument("--tol", type=float, default=0.01,
                    help="largest allowed relative difference per channel (default 0.01)")
    args = ap.parse_args(argv)
    try:
        regions, aspect = load_regions(args.regions)
        img_a = load_exr(args.a)
        img_b = load_exr(args.b)
    except CompareError as e:
        print("compare_regions: error: %s" % e, file=sys.stderr)
        return 2
    if (img_a[0], img_a[1]) != (img_b[0], img_b[1]):
        # The pixels a rectangle takes in change with the resolution, and the shading varies
        # across each face, so region means are comparable only on the same pixel grid.
        print("compare_regions: error: the images differ in size (%dx%d vs %dx%d); render "
              "both at the same resolution" % (img_a[0], img_a[1], img_b[0], img_b[1]),
              file=sys.stderr)
        return 2
    print("A: %s (%dx%d)" % (args.a, img_a[0], img_a[1]))
    print("B: %s (%dx%d)  [reference]" % (args.b, img_b[0], img_b[1]))
    print("relative difference = |A - B| / |B| per channel, tolerance %g" % args.tol)
    header = "%-17s %6s  %-32s %-32s %-26s %s" % ("region", "pixels", "mean A (r g b)",
                                                  "mean B (r g b)", "rel diff (r g b)", "")
    print(header)
    worst = 0.0
    failed = []
    for name, rect in regions.items():
        mean_a, n_a = region_mean(img_a, rect, aspect)
        mean_b, n_b = region_mean(img_b, rect, aspect)
        if mean_a is None or mean_b is None:
            print("compare_regions: error: region %s has no whole pixel at this resolution"
                  % name, file=sys.stderr)
            return 2
        rel = []
        for a, b in zip(mean_a, mean_b):
            if not (math.isfinite(a) and math.isfinite(b)):
                rel.append(math.inf)
            elif a == b:
                rel.append(0.0)
            elif b == 0.0:
                rel.append(math.inf)
            else:
                rel.append(abs(a - b) / abs(b))
        bad = max(rel) > args.tol
        worst = max(worst, max(rel))
        if bad:
            failed.append(name)
        pixels = str(n_a) if n_a == n_b else "%d/%d" % (n_a, n_b)
        print("%-17s %6s  %-32s %-32s %-26s %s" % (
            name, pixels,
            " ".join("%.6g" % v for v in mean_a),
            " ".join("%.6g" % v for v in mean_b),
            " ".join("%.4f" % v for v in rel),
            "FAIL" if bad else "ok"))
    if failed:
        print("FAILED: %d of %d regions differ by more than %g (worst %.4g): %s"
              % (len(failed), len(regions), args.tol, worst, ", ".join(failed)))
        return 1
    print("OK: all %d regions within %g (worst %.4g)" % (len(regions), args.tol, worst))
    return 0


if __name__ == "__main__":
    sys.exit(main())
