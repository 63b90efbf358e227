#!/usr/bin/env python3
"""Checks a `lumenfarm study` output folder: runs.csv and errors.csv have their columns
(docs/study.md), every row is filled as its experiment requires, and every plot the CSVs
call for is a non-empty PNG listed in plots.txt.

    check_study.py DIR [--experiments a,b,...] [--scenes a,b]
"""
import argparse
import csv
import os
import re
import sys

RUN_COLUMNS = [
    "experiment", "scene", "algorithm", "layout", "devices", "threads", "max_depth",
    "rr_depth", "radius", "alpha", "varied", "width", "height", "budget_s", "iterations",
    "seconds", "iterations_per_s", "rays_per_s", "peak_rss_bytes", "rmse", "rel_mse",
    "estimate_rel_mse", "emulated", "kbest", "selected", "repeat", "machine"]
ERROR_COLUMNS = ["scene", "algorithm", "seconds", "iterations", "rmse", "rel_mse",
                 "estimate", "reference_rel_mse", "reference_rmse", "target_rel_mse",
                 "budget_s"]
PNG = b"\x89PNG\r\n\x1a\n"


def fail(msg):
    print("check_study: " + msg, file=sys.stderr)
    sys.exit(1)


def read(path, columns):
    with open(path, newline="") as f:
        r = csv.reader(f)
        header = next(r)
        if header != columns:
            fail("%s: columns %s, expected %s" % (path, header, columns))
        rows = [dict(zip(header, row)) for row in r]
        for i, row in enumerate(rows):
            if len(row) != len(columns):
                fail("%s: row %d has %d fields" % (path, i + 2, len(row)))
        return rows


def check_runs(runs, want):
    seen = {r["experiment"] for r in runs}
    for e in want:
        if e not in seen:
            fail("runs.csv has no %s rows" % e)
    for i, r in enumerate(runs):
        where = "runs.csv row %d (%s)" % (i + 2, r["experiment"])
        for key in ("scene", "algorithm", "layout", "devices", "machine", "width"):
            if not r[key]:
                fail("%s: empty %s" % (where, key))
        if float(r["iterations"]) < 1 or float(r["iterations_per_s"]) <= 0:
            fail("%s: no iterations" % where)
        if float(r["peak_rss_bytes"]) <= 0 or float(r["rays_per_s"]) <= 0:
            fail("%s: no rays/s or peak RSS" % where)
        if r["emulated"] not in ("true", "false"):
            fail("%s: emulated is %r" % (where, r["emulated"]))
        if r["devices"] != "in-process" and not re.fullmatch(
                r"\d+-\d+(,\d+-\d+)*(\|\d+-\d+(,\d+-\d+)*)*", r["devices"]):
            fail("%s: devices %r" % (where, r["devices"]))
        if r["experiment"] == "throughput":
            m = re.fullmatch(r"(\d+)/(\d+)", r["kbest"])
            if not m or int(m.group(2)) > int(m.group(1)):
                fail("%s: kbest %r" % (where, r["kbest"]))
        if r["experiment"] in ("error", "trade") and (not r["rel_mse"] or not r["rmse"]):
            fail("%s: no error against the reference" % where)


def check_plots(folder, runs, errors):
    with open(os.path.join(folder, "plots.txt")) as f:
        listed = [l.strip() for l in f if l.strip()]
    want = set()
    names = {"throughput": "throughput.png", "threads": "thread_scaling.png",
             "sockets": "sockets.png", "devices": "device_scaling.png",
             "heterogeneous": "heterogeneous.png"}
    for r in runs:
        if r["experiment"] in names:
            want.add(names[r["experiment"]])
        if r["experiment"] == "trade":
            want.add("trade_%s.png" % r["scene"])
    for e in errors:
        want.add("error_time_%s.png" % e["scene"])
        want.add("efficiency_%s.png" % e["scene"])
    if want - set(listed):
        fail("plots missing from plots.txt: %s" % sorted(want - set(listed)))
    on_disk = {n for n in os.listdir(folder) if n.endswith(".png")}
    if on_disk != set(listed):
        fail("plots.txt %s and the PNGs on disk %s differ" % (sorted(listed), sorted(on_disk)))
    for name in listed:
        path = os.path.join(folder, name)
        with open(path, "rb") as f:
            head = f.read(8)
        if os.path.getsize(path) < 100 or head != PNG:
            fail("%s is not a PNG" % path)
    if not os.path.getsize(os.path.join(folder, "summary.md")):
        fail("summary.md is empty")
    return listed


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--experiments", default="reference,throughput,threads,sockets,"
                    "devices,error,trade")
    ap.add_argument("--error-points", type=int, default=0,
                    help="rows errors.csv must have (0: any)")
    a = ap.parse_args()
    runs = read(os.path.join(a.dir, "runs.csv"), RUN_COLUMNS)
    errors = read(os.path.join(a.dir, "errors.csv"), ERROR_COLUMNS)
    check_runs(runs, a.experiments.split(","))
    if a.error_points and len(errors) != a.error_points:
        fail("errors.csv has %d rows, expected %d" % (len(errors), a.error_points))
    for e in errors:
        if not e["rel_mse"] or float(e["rel_mse"]) <= 0:
            fail("errors.csv: a point without an error: %s" % e)
    plots = check_plots(a.dir, runs, errors)
    print("check_study: %d run(s), %d error point(s), %d plot(s): OK"
          % (len(runs), len(errors), len(plots)))


if __name__ == "__main__":
    main()
