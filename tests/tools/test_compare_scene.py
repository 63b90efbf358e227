#!/usr/bin/env python3
"""Tests for tools/compare_scene.py's grid and standard-error estimator (stdlib unittest). They
need numpy (a dev dependency of the compare tools) and are skipped without it.

Run: python3 tests/tools/test_compare_scene.py   (or through CTest: ctest -R tools.)
"""

import math
import os
import sys
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
sys.dont_write_bytecode = True
sys.path.insert(0, os.path.join(REPO, "tools"))

try:
    import numpy as np
except ImportError:
    np = None
else:
    import compare_scene as cs  # noqa: E402


@unittest.skipIf(np is None, "numpy is not installed")
class CompareScene(unittest.TestCase):
    def test_grid_cells(self):
        grid_cells(self.check)

    def test_se_estimator(self):
        se_estimator(self.check)

    def check(self, cond, msg):
        # every check is reported (a failing one does not stop the test)
        with self.subTest(msg):
            self.assertTrue(cond, msg)


def grid_cells(check):
    cells = cs.cells(128, 72, 4, 3)
    check(len(cells) == 13 and cells[-1] == ("image", 0, 128, 0, 72), "12 cells and the image")
    check(cells[0] == ("r0c0", 0, 32, 0, 24) and cells[11] == ("r2c3", 96, 128, 48, 72),
          "cell bounds: r0c0 top-left, r2c3 bottom-right")
    odd = cs.cells(10, 7, 3, 2)
    covered = sum((x1 - x0) * (y1 - y0) for _, x0, x1, y0, y1 in odd[:-1])
    check(covered == 70, "cells tile an image whose size the grid does not divide")


def se_estimator(check):
    # Two halves with per-pixel noise of known sigma: the mean image's region mean has
    # SE = sigma / sqrt(2 N). Averaged over many trials the estimate must match (its own
    # relative spread is about 1/sqrt(2 * tiles) per trial).
    rng = np.random.default_rng(7)
    h, w, sigma = 24, 32, 0.3
    cell = ("c", 0, w, 0, h)
    n = h * w
    want = sigma / math.sqrt(2 * n)
    ests = []
    for _ in range(200):
        h1 = 1.0 + sigma * rng.standard_normal((h, w, 3))
        h2 = 1.0 + sigma * rng.standard_normal((h, w, 3))
        ests.append(cs.region_se(h1, h2, cell)[0])
    ratio = float(np.sqrt(np.mean(np.square(ests)))) / want
    # 200 trials x 12 tiles: the mean of SE^2 is good to ~2 %
    check(abs(ratio - 1.0) < 0.06, "independent pixels: SE estimate / truth = %.3f" % ratio)

    # Neighbour-correlated noise (each sample splatted with a 2x2 box, like a radius-1
    # tent's reach): per-pixel estimates would be too small, tiles must still be right.
    def blurred():
        z = rng.standard_normal((h + 1, w + 1, 3))
        return 1.0 + sigma * 0.5 * (z[:-1, :-1] + z[1:, :-1] + z[:-1, 1:] + z[1:, 1:])
    ests, means = [], []
    for _ in range(300):
        h1, h2 = blurred(), blurred()
        ests.append(cs.region_se(h1, h2, cell)[0])
        means.append(float((0.5 * (h1 + h2))[:, :, 0].mean()))
    truth = float(np.std(means))
    ratio = float(np.sqrt(np.mean(np.square(ests)))) / truth
    check(abs(ratio - 1.0) < 0.15, "correlated pixels: SE estimate / empirical SE = %.3f" % ratio)
    # and it can fail: a per-pixel estimate (tile of 1 pixel) underestimates it
    old = cs.TILE
    cs.TILE = 1
    try:
        ests1 = [cs.region_se(blurred(), blurred(), cell)[0] for _ in range(100)]
    finally:
        cs.TILE = old
    ratio1 = float(np.sqrt(np.mean(np.square(ests1)))) / truth
    check(ratio1 < 0.8, "per-pixel estimate is too small there (%.3f): the tiles matter"
          % ratio1)


if __name__ == "__main__":
    unittest.main(verbosity=2)
