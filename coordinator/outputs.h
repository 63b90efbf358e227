// A job's output files, decided and checked before any work is done, then written exactly
// as planned.
//
// Formats come from --out's extension, as pbrt-v4 and Mitsuba 3 do it (the file you name
// is the file you get):
//   .exr  linear-RGB OpenEXR of the mean (the product) and a tone-mapped PNG preview
//   beside
//         it (same name, .png);
//   .png  the tone-mapped PNG only (no EXR is written);
// any other extension is refused. The JSON report goes to --report (which must end in
// .json) or beside the image as NAME.json.
//
// PlanOutputs checks, for every file: its folder exists and a file can be created there
// (it creates and removes one), an existing file there is a regular file we may write (a
// device such as /dev/full, a folder or a FIFO is refused), no two outputs are the same
// file (canonical paths, so through symlinks, and st_dev/st_ino for hard links) and none
// is the scene file. A failed check is a UsageError naming the flag and the file.
//
// WriteOutputs writes each file to a temporary file beside it, checks it (the images are
// read back, so a short write or a lost final flush is caught; the report's write, fsync
// and close are checked), and renames it into place; a symlinked output is written
// through the link. A failed file is never reported as written: the images that did
// succeed are kept and listed, and OutputWriteError says which file failed and why.
#pragma once

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/film.h"

namespace lumenfarm {

struct RenderJob;

struct OutputPlan {
    std::string exr;     // "" : no EXR (--out NAME.png)
    std::string png;     // the PNG preview beside the EXR, or the product itself
    std::string report;  // the JSON report
    // The files in the order they are written: images first, the report last.
    std::vector<std::string> files() const;
};

// Decides and checks the outputs of `job` (its out, report and scene_path). Throws
// UsageError (util/usage_error.h) naming the flag and file. Cheap: call it before loading
// the scene.
OutputPlan PlanOutputs(const RenderJob& job);
// The same from the names alone (`scene_path` "": no scene to protect).
OutputPlan PlanOutputs(const std::string& out, const std::string& report,
                       const std::string& scene_path = "");
// Only the formats and names, no file-system checks (for writing a plan made earlier).
OutputPlan PlanOutputNames(const std::string& out, const std::string& report);

class OutputWriteError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

// The one writer of a render's files, in-process and farm alike (the farm converts its
// exact sums with FixedFilm::ToFilm first): writes the planned images of the mean of
// `film` and then the report (report.h, with "outputs" set to the files actually
// written, the report included). Returns the files written, in order. Throws
// OutputWriteError after writing what it could if any file failed.
std::vector<std::string> WriteOutputs(const OutputPlan& plan, const Film& film,
                                      nlohmann::json report);

// "a.exr, a.png, a.json" for the log line.
std::string JoinPaths(const std::vector<std::string>& paths);

}  // namespace lumenfarm
