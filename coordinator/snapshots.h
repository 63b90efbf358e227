// Snapshots of a running job's image at chosen times, without stopping it (the
// error-over-time curves of the study): `render` and `submit` take
// `--snapshot-at T1,T2,...|pow2:K` and `--snapshot-dir DIR`.
//
// At the first check at or after each time (seconds since the job's start: the farm's
// first ready worker, or the in-process render's first iteration), the mean radiance of
// exactly what is summed then is written as DIR/snapshot-NNN.exr (NNN = 000, 001, ...),
// and DIR/snapshots.json, a JSON array with one entry per snapshot written, is rewritten:
//   {"index": 0, "seconds": 1.02, "requested_seconds": 1, "iterations": 37,
//    "file": "snapshot-000.exr", "error_estimate_rel_mse": 0.013 | null,
//    "error_estimate_rmse": 0.021 | null}
// (seconds: when it was taken; the estimate: error_metrics.h, null before each half has
// two iterations). When one check passes several times at once, one snapshot is written
// for the latest of them. Both files are written to a temporary name and renamed into
// place, so a reader sees whole files. The farm checks after every tick of the
// coordinator's loop (about every 20 ms) and the in-process render after every iteration,
// so a snapshot is late by at most one iteration. A failed write is logged and the job
// goes on (no summed work is lost for a snapshot). A job resumed from a checkpoint keeps
// the entries already in snapshots.json and goes on numbering after them.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/error_metrics.h"
#include "core/film.h"

namespace lumenfarm {

// "T1,T2,..." (seconds, each > 0 and below 1e9, strictly ascending) or "pow2:K" (1, 2, 4,
// ..., 2^K seconds, K in [0, 29]). Throws std::invalid_argument saying what is wrong.
std::vector<double> ParseSnapshotTimes(const std::string& spec);

// Makes DIR if it is missing and checks a file can be created in it (creates and removes
// one). Throws std::invalid_argument naming DIR and the reason.
void CheckSnapshotDir(const std::string& dir);

class SnapshotWriter {
  public:
    SnapshotWriter(std::string dir, std::vector<double> times, double elapsed_before = 0);

    // A requested time is at or before `seconds` and not yet written.
    bool Due(double seconds) const {
        return next_ < times_.size() && times_[next_] <= seconds;
    }
    // Writes the snapshot of `film`'s mean taken at `seconds` (see above). Returns false
    // (and logs) if a file could not be written.
    bool Write(double seconds, const Film& film, const std::optional<ErrorEstimate>& est);
    size_t written() const { return entries_.size(); }
    const std::string& dir() const { return dir_; }

  private:
    std::string dir_;
    std::vector<double> times_;
    size_t next_ = 0;                                   // first time not yet passed
    nlohmann::json entries_ = nlohmann::json::array();  // snapshots.json
};

}  // namespace lumenfarm
