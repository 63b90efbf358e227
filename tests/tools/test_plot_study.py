"""tools/plot_study.py's arithmetic: the log-log slope fit, the Pareto front, the time to
reach a target error, and the K-best rate; and a plot of a tiny CSV pair end to end."""
import csv
import os
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "tools"))
try:
    import plot_study  # needs matplotlib (Debian's python3-matplotlib)
except ImportError as e:  # pragma: no cover
    print("matplotlib is not installed: %s" % e)
    sys.exit(0)


class Arithmetic(unittest.TestCase):
    def test_slope_of_a_power_law(self):
        xs = [1, 2, 4, 8, 16]
        b, se = plot_study.fit_slope(xs, [3.0 * x ** -0.75 for x in xs])
        self.assertAlmostEqual(b, -0.75, places=9)
        self.assertLess(se, 1e-9)

    def test_slope_needs_three_points(self):
        b, _ = plot_study.fit_slope([1, 2], [1, 0.5])
        self.assertNotEqual(b, b)  # nan

    def test_pareto_front(self):
        pts = [(1, 5), (2, 2), (3, 3), (4, 1), (2, 6)]
        self.assertEqual(plot_study.pareto(pts), [0, 1, 3])

    def test_time_to_target_interpolates_in_log_log(self):
        t = plot_study.time_to([(1, 1.0), (4, 0.25)], 0.5)
        self.assertAlmostEqual(t, 2.0, places=9)
        self.assertIsNone(plot_study.time_to([(1, 1.0), (2, 0.9)], 0.1))

    def test_kbest_rate(self):
        rows = [{"iterations_per_s": "10", "selected": "true"},
                {"iterations_per_s": "12", "selected": "false"},
                {"iterations_per_s": "11", "selected": "true"}]
        self.assertEqual(plot_study.rate_of(rows), (10.5, True))
        for r in rows:
            r["selected"] = "false"
        self.assertEqual(plot_study.rate_of(rows), (12.0, False))


class EndToEnd(unittest.TestCase):
    def test_error_and_trade_plots(self):
        runs_cols = ["experiment", "scene", "algorithm", "layout", "devices", "threads",
                     "varied", "budget_s", "iterations", "seconds", "iterations_per_s",
                     "rel_mse", "emulated", "kbest", "selected", "machine"]
        with tempfile.TemporaryDirectory() as d:
            runs = os.path.join(d, "runs.csv")
            errors = os.path.join(d, "errors.csv")
            with open(runs, "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(runs_cols)
                for v, it, e in (("base", 10, 0.1), ("max_depth=3", 20, 0.3)):
                    w.writerow(["trade", "box", "pt", "1p", "0-1", "2", v, "1", it, "1",
                                it, e, "false", "", "", "test machine"])
            with open(errors, "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(["scene", "algorithm", "seconds", "iterations", "rmse", "rel_mse",
                            "estimate", "reference_rel_mse", "reference_rmse",
                            "target_rel_mse", "budget_s"])
                for s in (1, 2, 4, 8):
                    w.writerow(["box", "pt", s, 10 * s, 0.1 / s ** 0.5, 0.1 / s, "", 1e-6,
                                1e-3, 0.02, s])
            self.assertEqual(plot_study.main(["--out", d, runs, errors]), 0)
            listed = open(os.path.join(d, "plots.txt")).read().split()
            self.assertEqual(listed, ["error_time_box.png", "efficiency_box.png",
                                      "trade_box.png"])
            summary = open(os.path.join(d, "summary.md")).read()
            self.assertIn("-1.00 +- 0.00", summary)  # rel. MSE ~ 1/t
            self.assertIn("5 s", summary)  # 0.1/t reaches 0.02 at t = 5


if __name__ == "__main__":
    unittest.main()
