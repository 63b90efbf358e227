// The job list as `lumenfarm jobs` prints it (a table, or JSON with --json) and as the
// JobsReply message carries it (PROTOCOL.md, "Job control"):
//
//   {"jobs": [{"id": 3, "state": "running", "priority": 5, "done": 120, "asked": 1024,
//              "budget_s": 0, "elapsed_s": 29.3, "it_per_s": 4.1, "eta_s": 220.5,
//              "client": "client-123-456", "scene": "/abs/scene.json", "error": ""},
//              ...]}
//
// in Scheduler::Jobs order: the running job, the queued ones in the order they will run,
// then the finished ones, newest first. `eta_s` is null while unknown; `error_estimate`
// appears only where one exists.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "coordinator/progress.h"
#include "coordinator/scheduler.h"

namespace lumenfarm {

nlohmann::json JobsJson(const std::vector<JobSummary>& jobs);
// The table of a JobsJson document, one line per job under a header line.
std::string JobsTable(const nlohmann::json& jobs);
// What a progress line shows of a job.
ProgressFacts FactsOf(const JobSummary& job);

}  // namespace lumenfarm
