#!/usr/bin/env python3
"""Plots of a `lumenfarm study` run, from its two CSV files only.

    plot_study.py --out DIR RUNS.csv ERRORS.csv

Writes into DIR, for the experiments the CSVs hold:
  throughput.png          iterations/s per scene, algorithm and layout (K-best mean)
  thread_scaling.png      speedup against threads inside one device
  sockets.png             2p against 1p (one process per socket against one for all)
  device_scaling.png      speedup as devices are added
  heterogeneous.png       unequal devices against 1p and 2p on the same cores
  error_time_SCENE.png    relative MSE and RMSE against seconds per algorithm, with the
                          reference's own noise and the target; fitted slopes
  efficiency_SCENE.png    1 / (relative MSE x seconds) against seconds
  trade_SCENE.png         seconds per iteration against relative MSE at a fixed budget
                          for every setting varied, with the Pareto front
  plots.txt               the PNGs written, one a line
  summary.md              the numbers behind the plots as Markdown tables
Layouts whose devices split one socket's cores are marked "(emulated)" in the plots.
"""
import argparse
import csv
import math
import os
import sys
from collections import OrderedDict, defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ALGO_COLORS = {"pt": "tab:blue", "bpt": "tab:orange", "vcm": "tab:green",
               "lt": "tab:red", "bpm": "tab:purple"}


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def num(v):
    return float(v) if v not in ("", None) else float("nan")


def mean(xs):
    xs = list(xs)
    return sum(xs) / len(xs) if xs else float("nan")


def rate_of(rows):
    """The K-best mean of iterations/s where runs agreed, else the best run's."""
    sel = [num(r["iterations_per_s"]) for r in rows if r["selected"] == "true"]
    if sel:
        return mean(sel), True
    return max(num(r["iterations_per_s"]) for r in rows), False


def fit_slope(xs, ys):
    """Least-squares slope of log y on log x and its standard error."""
    pts = [(math.log(x), math.log(y)) for x, y in zip(xs, ys) if x > 0 and y > 0]
    if len(pts) < 3:
        return float("nan"), float("nan")
    n = len(pts)
    mx = sum(p[0] for p in pts) / n
    my = sum(p[1] for p in pts) / n
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    if sxx == 0:
        return float("nan"), float("nan")
    b = sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx
    rss = sum((p[1] - my - b * (p[0] - mx)) ** 2 for p in pts)
    return b, math.sqrt(rss / (n - 2) / sxx)


class Out:
    def __init__(self, folder):
        self.folder = folder
        self.pngs = []
        self.md = []

    def save(self, fig, name):
        path = os.path.join(self.folder, name)
        fig.tight_layout()
        fig.savefig(path, dpi=100)
        plt.close(fig)
        self.pngs.append(name)

    def table(self, title, header, rows):
        self.md.append("### " + title + "\n")
        self.md.append("| " + " | ".join(header) + " |")
        self.md.append("|" + "---|" * len(header))
        for r in rows:
            self.md.append("| " + " | ".join(str(c) for c in r) + " |")
        self.md.append("")


def emulated_note(rows):
    return " (emulated devices: one socket's cores split)" if any(
        r["emulated"] == "true" for r in rows) else ""


def plot_throughput(runs, out):
    rows = [r for r in runs if r["experiment"] == "throughput"]
    if not rows:
        return
    groups = OrderedDict()
    for r in rows:
        groups.setdefault((r["scene"], r["algorithm"]), OrderedDict()).setdefault(
            r["layout"], []).append(r)
    layouts = list(OrderedDict.fromkeys(r["layout"] for r in rows))
    fig, ax = plt.subplots(figsize=(max(6, 1.2 * len(groups)), 4))
    width = 0.8 / len(layouts)
    table = []
    for li, layout in enumerate(layouts):
        xs, ys = [], []
        for gi, (key, by_layout) in enumerate(groups.items()):
            if layout not in by_layout:
                continue
            rate, agreed = rate_of(by_layout[layout])
            xs.append(gi + li * width)
            ys.append(rate)
            taken = by_layout[layout][0]["kbest"]
            table.append([key[0], key[1], layout, "%.1f" % rate,
                          taken + ("" if agreed else " (no k agreed: best run)"),
                          by_layout[layout][0]["budget_s"]])
        ax.bar(xs, ys, width, label=layout)
    ax.set_xticks([i + 0.4 - width / 2 for i in range(len(groups))])
    ax.set_xticklabels(["%s\n%s" % k for k in groups], fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("iterations / s")
    ax.set_title("Fixed-time throughput (K-best)" + emulated_note(rows), fontsize=9)
    ax.legend()
    out.save(fig, "throughput.png")
    out.table("Fixed-time throughput", ["scene", "algorithm", "layout", "iterations/s",
                                        "runs taken/agreeing", "budget (s)"], table)


def speedup_plot(runs, experiment, xkey, name, title, xlabel, out):
    rows = [r for r in runs if r["experiment"] == experiment]
    if not rows:
        return
    series = OrderedDict()
    for r in rows:
        series.setdefault((r["scene"], r["algorithm"]), []).append(r)
    fig, ax = plt.subplots(figsize=(6, 4))
    table = []
    top = 1
    for (scene, algo), rs in series.items():
        pts = sorted((xkey(r), num(r["iterations_per_s"])) for r in rs)
        base = pts[0][1] / pts[0][0]
        xs = [p[0] for p in pts]
        ys = [p[1] / base / 1.0 for p in pts]
        top = max(top, max(xs))
        ax.plot(xs, ys, "o-", color=ALGO_COLORS.get(algo), label="%s %s" % (scene, algo))
        table.append([scene, algo, ", ".join("%g: %.2f" % (x, y) for x, y in zip(xs, ys))])
    ax.plot([1, top], [1, top], "k--", lw=0.8, label="ideal")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("speedup over one")
    ax.set_title(title + emulated_note(rows), fontsize=9)
    ax.legend(fontsize=7)
    out.save(fig, name)
    out.table(title, ["scene", "algorithm", xlabel + ": speedup"], table)


def plot_ratio(runs, experiment, name, title, out):
    rows = [r for r in runs if r["experiment"] == experiment]
    if not rows:
        return
    by = OrderedDict()
    for r in rows:
        by.setdefault((r["scene"], r["algorithm"]), OrderedDict())[r["layout"]] = num(
            r["iterations_per_s"])
    layouts = list(OrderedDict.fromkeys(r["layout"] for r in rows))
    fig, ax = plt.subplots(figsize=(max(6, 1.2 * len(by)), 4))
    width = 0.8 / len(layouts)
    table = []
    for li, layout in enumerate(layouts):
        xs = [gi + li * width for gi, k in enumerate(by) if layout in by[k]]
        ys = [by[k][layout] / by[k][layouts[0]] for k in by if layout in by[k]]
        ax.bar(xs, ys, width, label=layout)
    for k, v in by.items():
        table.append([k[0], k[1], ", ".join(
            "%s %.1f it/s (%.2fx)" % (l, v[l], v[l] / v[layouts[0]])
            for l in layouts if l in v)])
    ax.axhline(1, color="k", lw=0.8)
    ax.set_xticks([i + 0.4 - width / 2 for i in range(len(by))])
    ax.set_xticklabels(["%s\n%s" % k for k in by], fontsize=8)
    ax.set_ylabel("iterations/s relative to " + layouts[0])
    ax.set_title(title + emulated_note(rows), fontsize=9)
    ax.legend()
    out.save(fig, name)
    out.table(title, ["scene", "algorithm", "layouts"], table)


def time_to(points, target):
    """First time the curve (sorted by seconds) reaches `target`, interpolated in log-log."""
    prev = None
    for s, e in points:
        if e <= target:
            if prev is None or prev[1] <= 0 or e <= 0 or prev[0] <= 0:
                return s
            t = (math.log(target) - math.log(prev[1])) / (math.log(e) - math.log(prev[1]))
            return math.exp(math.log(prev[0]) + t * (math.log(s) - math.log(prev[0])))
        prev = (s, e)
    return None


def plot_errors(errors, out):
    if not errors:
        return
    table = []
    for scene in OrderedDict.fromkeys(e["scene"] for e in errors):
        rows = [e for e in errors if e["scene"] == scene]
        noise = num(rows[0]["reference_rel_mse"])
        noise_rmse = num(rows[0]["reference_rmse"])
        target = num(rows[0]["target_rel_mse"])
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        fig2, ax2 = plt.subplots(figsize=(6, 4))
        for algo in OrderedDict.fromkeys(e["algorithm"] for e in rows):
            pts = sorted((num(e["seconds"]), num(e["rel_mse"]), num(e["rmse"]),
                          num(e["iterations"])) for e in rows if e["algorithm"] == algo)
            # The curve stops where it reaches the reference's own noise.
            # The fits take the reference's noise out (the two errors add).
            above = [p for p in pts if p[1] > 2 * noise] or pts[:1]
            slope, se = fit_slope([p[0] for p in above], [p[1] - noise for p in above])
            nslope, nse = fit_slope([p[3] for p in above], [p[1] - noise for p in above])
            c = ALGO_COLORS.get(algo)
            axes[0].loglog([p[0] for p in pts], [p[1] for p in pts], ":", color=c, lw=0.8)
            axes[0].loglog([p[0] for p in above], [p[1] for p in above], "o-", color=c,
                           label="%s (slope %.2f)" % (algo, slope))
            axes[1].loglog([p[0] for p in pts], [p[2] for p in pts], "o-", color=c,
                           label=algo)
            ax2.loglog([p[0] for p in pts], [1 / (p[1] * p[0]) for p in pts], "o-",
                       color=c, label=algo)
            t = time_to([(p[0], p[1]) for p in pts], target)
            best = min(pts, key=lambda p: p[1])
            table.append([scene, algo, "%.2f +- %.2f" % (slope, se),
                          "%.2f +- %.2f" % (nslope, nse),
                          "%.3g s" % t if t else "not reached",
                          "%.3g at %.3g s" % (best[1], best[0]),
                          "%.3g" % max(1 / (p[1] * p[0]) for p in pts)])
        axes[0].axhline(noise, color="gray", ls="--", lw=0.8, label="reference noise")
        axes[0].axhline(target, color="red", ls=":", lw=0.8, label="target")
        axes[1].axhline(noise_rmse, color="gray", ls="--", lw=0.8, label="reference noise")
        for ax, what in ((axes[0], "relative MSE"), (axes[1], "RMSE")):
            ax.set_xlabel("seconds")
            ax.set_ylabel(what)
            ax.legend(fontsize=7)
        axes[0].set_title("%s: error over time" % scene, fontsize=9)
        out.save(fig, "error_time_%s.png" % scene)
        ax2.set_xlabel("seconds")
        ax2.set_ylabel("efficiency 1 / (relative MSE x seconds)")
        ax2.set_title("%s: efficiency" % scene, fontsize=9)
        ax2.legend(fontsize=7)
        out.save(fig2, "efficiency_%s.png" % scene)
    out.table("Error over time", ["scene", "algorithm", "slope of rel. MSE on seconds",
                                  "slope on iterations", "time to target",
                                  "lowest rel. MSE", "best efficiency"], table)


def pareto(points):
    """Indices of the points no other point beats in both coordinates (lower is better)."""
    front = []
    for i, (x, y) in enumerate(points):
        if not any((x2 <= x and y2 <= y) and (x2 < x or y2 < y) for x2, y2 in points):
            front.append(i)
    return sorted(front, key=lambda i: points[i][0])


def plot_trade(runs, out):
    rows = [r for r in runs if r["experiment"] == "trade" and r["rel_mse"] != ""]
    table = []
    for scene in OrderedDict.fromkeys(r["scene"] for r in rows):
        rs = [r for r in rows if r["scene"] == scene]
        pts = [(num(r["seconds"]) / max(1.0, num(r["iterations"])), num(r["rel_mse"]))
               for r in rs]
        fig, ax = plt.subplots(figsize=(7, 5))
        for r, (x, y) in zip(rs, pts):
            ax.scatter([x], [y], color=ALGO_COLORS.get(r["algorithm"]))
            ax.annotate("%s %s" % (r["algorithm"], r["varied"]), (x, y), fontsize=6)
        front = pareto(pts)
        ax.plot([pts[i][0] for i in front], [pts[i][1] for i in front], "k--", lw=0.8,
                label="Pareto front")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("seconds per iteration")
        ax.set_ylabel("relative MSE at %s s" % rs[0]["budget_s"])
        ax.set_title("%s: the trade of each setting" % scene, fontsize=9)
        ax.legend(fontsize=7)
        out.save(fig, "trade_%s.png" % scene)
        for i, (r, (x, y)) in enumerate(zip(rs, pts)):
            table.append([scene, r["algorithm"], r["varied"], "%.3g" % x, "%.3g" % y,
                          "yes" if i in front else ""])
    if table:
        out.table("The trade of each setting", ["scene", "algorithm", "setting",
                                                "s/iteration", "rel. MSE", "Pareto"], table)


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("runs")
    ap.add_argument("errors")
    a = ap.parse_args(argv)
    runs, errors = read_csv(a.runs), read_csv(a.errors)
    out = Out(a.out)
    if runs:
        out.md.append("Machine: " + runs[0]["machine"] + "\n")
    plot_throughput(runs, out)
    speedup_plot(runs, "threads", lambda r: num(r["threads"]), "thread_scaling.png",
                 "Thread scaling inside one device", "threads", out)
    plot_ratio(runs, "sockets", "sockets.png", "1p against 2p", out)
    speedup_plot(runs, "devices", lambda r: len(r["devices"].split("|")),
                 "device_scaling.png", "Speedup as devices are added", "devices", out)
    plot_ratio(runs, "heterogeneous", "heterogeneous.png", "Unequal devices", out)
    plot_errors(errors, out)
    plot_trade(runs, out)
    with open(os.path.join(a.out, "plots.txt"), "w") as f:
        f.write("".join(p + "\n" for p in out.pngs))
    with open(os.path.join(a.out, "summary.md"), "w") as f:
        f.write("\n".join(out.md) + "\n")
    print("plot_study: wrote %d plot(s) in %s" % (len(out.pngs), a.out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
