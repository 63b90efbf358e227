// `lumenfarm study PLAN.json --out DIR`: runs an experiment plan (study_plan.h,
// docs/study.md) and writes
//   DIR/runs.csv    one row per render (columns: kRunColumns in study.cpp, docs/study.md)
//   DIR/errors.csv  one row per point of the error-over-time curves
//   DIR/*.png       the plots of tools/plot_study.py, fed by the two CSVs only
//   DIR/runs/       each run's JSON report and log (images too with keep_images)
// Every render is this binary's own `render` run as a child process, exactly as a user
// runs it, and read back from its JSON report; the study prints a progress line per run
// with an estimate of the time left. References are long renders cached by a hash of
// (scene content, resolution, settings, algorithm, budget) in the references folder.
// SIGINT/SIGTERM stop after the current run, keep the CSVs written so far, exit 130/143.
#pragma once

#include <string>
#include <vector>

namespace lumenfarm {

// Returns the exit code. `references`: "" for the plan's folder or DIR/../references.
// `self` is the binary to run; the plot script is $LUMENFARM_PLOT_SCRIPT or the source
// tree's tools/plot_study.py ("none": no plots).
// `dry_run`: print the runs planned and their budgets, render nothing.
int RunStudy(const std::string& plan_path, const std::string& out_dir,
             const std::string& references, bool dry_run = false,
             const std::string& self = "/proc/self/exe");

// Error of an image against a reference of the same size: RMSE over every channel,
// relative MSE (per channel (x - r)^2 / (r^2 + 0.01), averaged), the largest |x - r|.
struct ImageErrors {
    double rmse = 0, rel_mse = 0, max_abs = 0;
};
ImageErrors CompareImages(const std::vector<float>& image, const std::vector<float>& ref);

}  // namespace lumenfarm
