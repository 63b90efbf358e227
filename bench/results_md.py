#!/usr/bin/env python3
"""Writes docs/results.md from a `lumenfarm study` run (its CSVs, plots and summary.md):
the figures, the machine, the budgets, the command behind each figure, and a plain
reading of each plot against the paper's findings, computed from the numbers (nothing
here is typed from a run). Run by bench/results.sh.

    results_md.py --study DIR --plan PLAN.json --images DOCS_IMAGE_DIR --run-line TEXT
"""
import argparse
import csv
import json
import os
import sys
from collections import OrderedDict, defaultdict


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def num(v):
    return float(v) if v not in ("", None) else float("nan")


def sections(plan, key):
    s = plan.get(key)
    if s is None:
        return []
    return s if isinstance(s, list) else [s]


def budgets(plan):
    out = ["- references: %s, %g s in two halves (cached by scene, settings and budget)"
           % (plan.get("reference", {}).get("algorithm", "vcm"),
              plan.get("reference", {}).get("budget_s", 60))]
    for t in sections(plan, "throughput"):
        out.append("- throughput (%s; %s; layouts %s): `--time %g` s per run, K-best k=%d "
                   "of at most %d runs within %g %%" % (
                       ", ".join(t.get("scenes", ["all scenes"])),
                       ", ".join(t.get("algorithms", plan.get("algorithms", []))),
                       ", ".join(t.get("layouts", ["1p", "2p"])), t.get("budget_s", 300),
                       t.get("k", 3), t.get("max_runs", 10), 100 * t.get("agree", 0.03)))
    for c in sections(plan, "scaling"):
        parts = [k for k in ("threads", "sockets", "devices", "heterogeneous")
                 if c.get(k, True)]
        out.append("- scaling (%s; %s; %s): `--time %g` s, one run per layout" % (
            ", ".join(c.get("scenes", ["all scenes"])),
            ", ".join(c.get("algorithms", plan.get("algorithms", []))), ", ".join(parts),
            c.get("budget_s", 10)))
    for e in sections(plan, "error"):
        pts = e.get("seconds") or e.get("iterations")
        how = ("one render per curve (`--time` the last point), its running image "
               "snapshotted (`--snapshot-at`) at" if e.get("snapshots") and e.get("seconds")
               else "one render per point at")
        out.append("- error over time (%s): %s %s %s" % (
            ", ".join(e.get("scenes", ["all scenes"])), how,
            ", ".join("%g" % p for p in pts), "s" if e.get("seconds") else "iterations"))
    for t in sections(plan, "trade"):
        out.append("- trade of settings (%s; %s): `--time %g` s per setting" % (
            ", ".join(t.get("scenes", ["all scenes"])),
            ", ".join(t.get("algorithms", plan.get("algorithms", []))),
            t.get("budget_s", 5)))
    return out


def speedups(runs, experiment, key):
    """(scene, algorithm) -> (largest x, speedup there over the smallest x)."""
    series = defaultdict(list)
    for r in runs:
        if r["experiment"] == experiment:
            series[(r["scene"], r["algorithm"])].append((key(r), num(r["iterations_per_s"])))
    out = OrderedDict()
    for k, pts in series.items():
        pts.sort()
        out[k] = (pts[-1][0], pts[-1][1] / pts[0][1] * pts[0][0])
    return out


def read_threads(runs):
    s = speedups(runs, "threads", lambda r: num(r["threads"]))
    if not s:
        return None
    by_algo = OrderedDict((a, v[1]) for (sc, a), v in s.items())
    best = max(by_algo, key=by_algo.get)
    text = ", ".join("%s %.2fx" % (a, v) for a, v in by_algo.items())
    top = int(max(v[0] for v in s.values()))
    verdict = ("PT scales best, as in the paper; BPT and VCM, which share their light "
               "vertices and photon grid across threads, scale less" if best == "pt" else
               "%s scales best here, unlike the paper (PT best)" % best.upper())
    return ("Speedup from 1 to %d threads in one device: %s. %s. With only %d cores and "
            "a machine shared with other jobs, these are small, noisy steps." % (
                top, text, verdict, top))


def read_sockets(runs):
    rows = [r for r in runs if r["experiment"] == "sockets"]
    if not rows:
        return None
    by = defaultdict(dict)
    for r in rows:
        by[r["algorithm"]][r["layout"]] = num(r["iterations_per_s"])
    ratios = OrderedDict((a, v["2p"] / v["1p"]) for a, v in by.items() if "1p" in v and "2p" in v)
    wins = [a for a, x in ratios.items() if x > 1]
    emulated = any(r["emulated"] == "true" for r in rows)
    text = ", ".join("%s %.2fx" % (a, x) for a, x in ratios.items())
    verdict = ("2p beats 1p for every algorithm, as in the paper" if len(wins) == len(ratios)
               else "2p beats 1p for %s only" % (", ".join(wins) or "none"))
    note = (" The devices are emulated (one socket's cores split in two): the paper's gain "
            "comes from NUMA-local memory, which one socket cannot show; here 2p measures "
            "two processes of one thread each against one process of two threads, i.e. "
            "what sharing one process's data costs." if emulated else "")
    return "2p over 1p (iterations/s): %s. %s.%s" % (text, verdict, note)


def read_devices(runs):
    s = speedups(runs, "devices", lambda r: float(len(r["devices"].split("|"))))
    if not s:
        return None
    text = ", ".join("%s %s %.2fx with %d devices" % (sc, a, v[1], v[0])
                     for (sc, a), v in s.items())
    return ("Speedup as devices are added: %s (ideal: the device count). Each device is a "
            "worker process with its own copy of the scene." % text)


def read_throughput(runs):
    rows = [r for r in runs if r["experiment"] == "throughput"]
    if not rows:
        return None
    best = defaultdict(dict)
    for r in rows:
        k = (r["scene"], r["layout"])
        best[k][r["algorithm"]] = max(best[k].get(r["algorithm"], 0), num(r["iterations_per_s"]))
    parts = []
    for (scene, layout), v in best.items():
        if len(v) > 1 and "pt" in v:
            parts.append("%s (%s): PT %.1fx BPT's and %.1fx VCM's iterations/s" % (
                scene, layout, v["pt"] / v.get("bpt", float("nan")),
                v["pt"] / v.get("vcm", float("nan"))))
    agreed = sum(1 for r in rows if r["selected"] == "true")
    return ("Fixed-time throughput, one iteration being one path per pixel for every "
            "algorithm: %s. %d of %d runs fall in an agreeing K-best group; where none "
            "agreed (budgets of a few iterations, where one iteration more is tens of per cent, or a machine shared with other jobs), the table shows the best run." % (
                "; ".join(parts) or "one algorithm per scene", agreed, len(rows)))


def read_errors(errors, plan):
    if not errors:
        return None
    out = []
    for scene in OrderedDict.fromkeys(e["scene"] for e in errors):
        rows = [e for e in errors if e["scene"] == scene]
        noise = num(rows[0]["reference_rel_mse"])
        # The curve's points in the plan's order: the i-th budget of every algorithm.
        by_algo = OrderedDict()
        for e in rows:
            by_algo.setdefault(e["algorithm"], []).append(e)
        for pts in by_algo.values():
            pts.sort(key=lambda e: num(e.get("budget_s") or e["seconds"]))
        n = min(len(p) for p in by_algo.values())
        winners = []
        for i in range(n):
            # An image of no iteration yet (black) is not a contender, whatever its error.
            at = {a: num(p[i]["rel_mse"]) for a, p in by_algo.items()
                  if num(p[i].get("iterations") or 1) > 0}
            budget = next(iter(by_algo.values()))[i].get("budget_s")
            if not budget:  # a study from before errors.csv had budget_s
                sec = [e for e in sections(plan, "error")
                       if scene in e.get("scenes", [scene])]
                pts = sec[0].get("seconds") or sec[0].get("iterations") if sec else []
                budget = "%g" % pts[i] if i < len(pts) else "?"
            if not at:
                continue
            w = min(at, key=at.get)
            noisy = " (within 2x the reference's noise)" if at[w] < 2 * noise else ""
            winners.append((budget, w, at[w], noisy))
        if not winners:
            out.append("**%s**: no algorithm finished an iteration by the last budget." % scene)
            continue
        text = ", ".join("%s s: %s (%.3g)%s" % w for w in winners)
        changes = [winners[0]] + [w for k, w in enumerate(winners[1:], 1)
                                  if w[1] != winners[k - 1][1]]
        lead = "; ".join("%s leads from %s s" % (w[1].upper(), w[0]) for w in changes)
        out.append("**%s**: lowest relative MSE at each budget: %s. So %s. The reference's "
                   "own noise is %.3g." % (scene, text, lead, noise))
    return ("Which algorithm wins where, and after how long (relative MSE against the "
            "reference, same budget for each; the paper: PT wins on simple diffuse scenes "
            "at short times, the bidirectional methods on scenes lit through caustics or "
            "glass, VCM once merging's lower variance pays for its cost per iteration). " +
            " ".join(out))


def figure(name, images, title, command, reading, out):
    out.append("### " + title + "\n")
    out.append("![%s](results/%s)\n" % (title, name))
    out.append("Reproduce: `%s`\n" % command)
    if reading:
        out.append(reading + "\n")


def main(argv):
    ap = argparse.ArgumentParser()
    ap.add_argument("--study", required=True)
    ap.add_argument("--plan", required=True)
    ap.add_argument("--images", required=True)
    ap.add_argument("--run-line", required=True)
    ap.add_argument("--command", required=True)
    ap.add_argument("--note", default="", help="a line under the run line")
    a = ap.parse_args(argv)
    plan = json.load(open(a.plan))
    runs = read_csv(os.path.join(a.study, "runs.csv"))
    errors = read_csv(os.path.join(a.study, "errors.csv"))
    plots = [l.strip() for l in open(os.path.join(a.study, "plots.txt")) if l.strip()]
    cmd = a.command
    replot = "python3 tools/plot_study.py --out DIR DIR/runs.csv DIR/errors.csv"
    out = ["# Results", "",
           "> " + a.run_line, ""] + (["> " + a.note, ""] if a.note else []) + [
           "Generated by `bench/results.sh` from one `lumenfarm study` run "
           "(`bench/results_md.py` writes this page from its CSVs: edit the plan or the "
           "script, not this file). Every figure below comes from that run; `%s` runs it "
           "all (DIR = its study folder), `%s` redraws the figures from the CSVs." % (cmd, replot),
           "",
           "**Machine**: " + (runs[0]["machine"] if runs else "unknown"), "",
           "**Resolution**: %sx%s. **Budgets** (wall-clock, `render --time`):" % (
               plan.get("width", "scene"), plan.get("height", "scene")), ""]
    out += budgets(plan)
    out += ["",
            "**Scenes**: " + ", ".join(s["name"] if isinstance(s, dict) else
                                       os.path.splitext(os.path.basename(s))[0]
                                       for s in plan["scenes"]) +
            ". Sponza is Marko Dabrovic's Sponza atrium under a Preetham sky, not the "
            "paper's Crytek Sponza (see `scenes/sponza.md`); its figures are not the "
            "paper's scene. Living Room 2 is Jay-Artist's White Room, the paper's Living "
            "Room.", ""]
    out.append("## Figures\n")
    readings = {
        "throughput.png": ("Fixed-time throughput (K-best)", read_throughput(runs)),
        "thread_scaling.png": ("Thread scaling inside one device (the paper's Fig. 4)",
                               read_threads(runs)),
        "sockets.png": ("1p against 2p (the paper's Figs. 6-7)", read_sockets(runs)),
        "device_scaling.png": ("Speedup as devices are added", read_devices(runs)),
        "heterogeneous.png": ("Unequal devices", None),
    }
    for name in plots:
        if name in readings:
            title, reading = readings[name]
        elif name.startswith("error_time_"):
            scene = name[len("error_time_"):-4]
            title, reading = "Error over time: %s (the paper's Fig. 3)" % scene, None
        elif name.startswith("efficiency_"):
            title, reading = "Efficiency 1/(error x time): %s" % name[11:-4], None
        elif name.startswith("trade_"):
            title = "The trade of each setting: %s" % name[6:-4]
            reading = ("Each point is one setting changed from the base at a fixed budget; "
                       "the dashed line joins the settings no other beats in both time per "
                       "iteration and error (the Pareto front, listed in the table below).")
        else:
            title, reading = name, None
        figure(name, a.images, title, cmd, reading, out)
    er = read_errors(errors, plan)
    if er:
        out.append("### Reading the error curves\n")
        out.append(er + "\n")
    out.append("## Numbers\n")
    out.append(open(os.path.join(a.study, "summary.md")).read())
    sys.stdout.write("\n".join(out) + "\n")


if __name__ == "__main__":
    main(sys.argv[1:])
