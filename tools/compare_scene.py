#!/usr/bin/env python3
"""Compare two linear-RGB EXR renders of any scene on a fixed grid of regions (dev-only tool).

Usage:
  python3 tools/compare_scene.py A.exr B.exr [--grid 4x3] [--a-halves A1.exr A2.exr]
                                 [--b-halves B1.exr B2.exr] [--tol T]

For each cell of a COLSxROWS grid (cell (c, r): columns c*W/COLS .. (c+1)*W/COLS, rounded down,
r counted from the top) and for the whole image, it prints the per-channel means of A and B,
the relative difference (A - B) / B, and, when half renders are given, the standard error of
that difference and the difference in standard errors (z = (A - B) / SE). B is the reference.

Standard error from two independent half renders H1, H2 of an image I = (H1 + H2) / 2: the
difference D = H1 - H2 has mean 0 and, per pixel, twice the variance of a half, so
Var(mean of I over a region) = Var(mean of D) / 4. Neighbouring pixels are correlated when
the reconstruction filter is wider than a pixel (Mitsuba's tent splats a sample into up to 4
pixels), so D is summed over tiles of 8x8 pixels (tiles are nearly uncorrelated) and
SE^2 = sum over tiles of (tile sum of D)^2 / (4 N^2), N the region's pixel count. The estimate
has as many degrees of freedom as the region has tiles (12 for a 4x3 grid at 128x72), i.e.
it is good to about 20 %, and it misses the correlation across tile borders (about 8 % low
for noise spread over 2x2 pixels; tests/tools/test_compare_scene.py). A and B's errors add: SE(A - B)^2 = SE_A^2 + SE_B^2.

Exit status: 0, or 1 when --tol is given and some |relative difference| exceeds it, 2 when it
cannot compare. Reads EXRs with the `mitsuba` package (tools/compare_regions.py's loader).
"""

import argparse
import math
import os
import sys

sys.dont_write_bytecode = True
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from compare_regions import CompareError, load_exr  # noqa: E402

TILE = 8


def cells(width, height, cols, rows):
    """[(name, x0, x1, y0, y1)] of the grid, then the whole image."""
    out = []
    for r in range(rows):
        for c in range(cols):
            out.append(("r%dc%d" % (r, c), c * width // cols, (c + 1) * width // cols,
                        r * height // rows, (r + 1) * height // rows))
    out.append(("image", 0, width, 0, height))
    return out


def region_means(arr, cell):
    _, x0, x1, y0, y1 = cell
    return [float(v) for v in arr[y0:y1, x0:x1, :].mean(axis=(0, 1))]


def region_se(h1, h2, cell):
    """Per-channel standard error of the region mean of (h1 + h2) / 2 (see the file doc)."""
    _, x0, x1, y0, y1 = cell
    d = h1[y0:y1, x0:x1, :] - h2[y0:y1, x0:x1, :]
    n = d.shape[0] * d.shape[1]
    total = [0.0, 0.0, 0.0]
    for ty in range(0, d.shape[0], TILE):
        for tx in range(0, d.shape[1], TILE):
            s = d[ty:ty + TILE, tx:tx + TILE, :].sum(axis=(0, 1))
            for ch in range(3):
                total[ch] += float(s[ch]) ** 2
    return [math.sqrt(t / (4.0 * n * n)) for t in total]


def load_same(paths, size):
    imgs = []
    for p in paths:
        w, h, arr = load_exr(p)
        if (w, h) != size:
            raise CompareError("%s is %dx%d, expected %dx%d" % (p, w, h, size[0], size[1]))
        imgs.append(arr)
    return imgs


def main(argv=None):
    ap = argparse.ArgumentParser(description="Region means of two EXRs on a fixed grid.")
    ap.add_argument("a", metavar="A.exr", help="image under test")
    ap.add_argument("b", metavar="B.exr", help="reference image")
    ap.add_argument("--grid", default="4x3", help="COLSxROWS (default 4x3)")
    ap.add_argument("--a-halves", nargs=2, metavar="A_HALF.exr")
    ap.add_argument("--b-halves", nargs=2, metavar="B_HALF.exr")
    ap.add_argument("--tol", type=float, help="fail if any |relative difference| exceeds it")
    args = ap.parse_args(argv)
    try:
        cols, rows = (int(v) for v in args.grid.lower().split("x"))
        assert cols > 0 and rows > 0
    except (ValueError, AssertionError):
        ap.error("--grid must be COLSxROWS, e.g. 4x3")
    try:
        wa, ha, a = load_exr(args.a)
        wb, hb, b = load_exr(args.b)
        if (wa, ha) != (wb, hb):
            raise CompareError("the images differ in size (%dx%d vs %dx%d)" % (wa, ha, wb, hb))
        if cols > wa or rows > ha:
            raise CompareError("grid %dx%d is finer than the image" % (cols, rows))
        ah = load_same(args.a_halves, (wa, ha)) if args.a_halves else None
        bh = load_same(args.b_halves, (wa, ha)) if args.b_halves else None
    except CompareError as e:
        print("compare_scene: error: %s" % e, file=sys.stderr)
        return 2
    print("A: %s  B (reference): %s  (%dx%d, grid %dx%d)" % (args.a, args.b, wa, ha, cols, rows))
    have_se = ah is not None or bh is not None
    print("%-6s %-29s %-29s %-23s%s" % ("region", "mean A (r g b)", "mean B (r g b)",
                                        "(A-B)/B (r g b)",
                                        " SE/B (r g b)            z (r g b)" if have_se else ""))
    worst = None   # (|rel|, name, channel, rel, se_rel)
    for cell in cells(wa, ha, cols, rows):
        ma, mb = region_means(a, cell), region_means(b, cell)
        se = [0.0, 0.0, 0.0]
        if ah is not None:
            se = [s * s for s in region_se(ah[0], ah[1], cell)]
        if bh is not None:
            sb = region_se(bh[0], bh[1], cell)
            se = [x + s * s for x, s in zip(se, sb)]
        se = [math.sqrt(x) for x in se]
        rel, se_rel, z = [], [], []
        for ch in range(3):
            if mb[ch] == 0.0:
                rel.append(0.0 if ma[ch] == 0.0 else math.inf)
                se_rel.append(math.inf if se[ch] else 0.0)
            else:
                rel.append((ma[ch] - mb[ch]) / abs(mb[ch]))
                se_rel.append(se[ch] / abs(mb[ch]))
            if se[ch] > 0:
                z.append((ma[ch] - mb[ch]) / se[ch])
            else:   # both exactly equal and noiseless (e.g. black everywhere): 0, else inf
                z.append(0.0 if ma[ch] == mb[ch] else math.copysign(math.inf, ma[ch] - mb[ch]))
        line = "%-6s %-29s %-29s %-23s" % (cell[0], " ".join("%.5g" % v for v in ma),
                                           " ".join("%.5g" % v for v in mb),
                                           " ".join("%+.4f" % v for v in rel))
        if have_se:
            line += " %-23s %s" % (" ".join("%.4f" % v for v in se_rel),
                                   " ".join("%+.1f" % v for v in z))
        print(line)
        for ch in range(3):
            if worst is None or abs(rel[ch]) > worst[0]:
                worst = (abs(rel[ch]), cell[0], "rgb"[ch], rel[ch], se_rel[ch])
    msg = "worst: %s %s (A-B)/B = %+.4f" % (worst[1], worst[2], worst[3])
    if have_se:
        msg += ", SE/B = %.4f" % worst[4]
    print(msg)
    if args.tol is not None and worst[0] > args.tol:
        print("FAILED: beyond --tol %g" % args.tol)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
