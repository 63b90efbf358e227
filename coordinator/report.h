// The farm's outputs: the JSON report of a job (the fields of the in-process report plus one
// entry per worker) and the files (linear EXR of the mean, PNG preview, report).
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "coordinator/outputs.h"
#include "coordinator/scheduler.h"

namespace lumenfarm {

nlohmann::json JobReport(const JobOutcome& outcome);

// Writes the planned files (outputs.h: the images, then the report with "outputs" set)
// and returns the files written, for the log line. Throws OutputWriteError if one failed.
std::vector<std::string> WriteJobOutputs(const FixedFilm& film,
                                         nlohmann::json report_json,
                                         const OutputPlan& plan);
// The same from the names (--out, --report: "" for beside the image); returns the report
// path. Kept for callers that have no plan yet; prefer the plan made before the work.
std::string WriteJobOutputs(const FixedFilm& film, nlohmann::json report_json,
                            const std::string& out, const std::string& report);

}  // namespace lumenfarm
