// The farm's outputs: the JSON report of a job (the fields of the in-process report plus one
// entry per worker) and the files (linear EXR of the mean, PNG preview, report).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "coordinator/scheduler.h"

namespace lumenfarm {

nlohmann::json JobReport(const JobOutcome& outcome);

// Writes `out` (EXR), the PNG beside it and the report (beside it as .json when `report` is
// empty). `report_json` gets "outputs" added. Returns the report path.
std::string WriteJobOutputs(const FixedFilm& film, nlohmann::json report_json,
                            const std::string& out, const std::string& report);

}  // namespace lumenfarm
