// `lumenfarm jobs` and `lumenfarm cancel`: a client asks the coordinator once and prints
// the answer (PROTOCOL.md, "Job control"). Data on stdout, logs on stderr.
#pragma once

#include <cstdint>
#include <string>

namespace lumenfarm {

// Prints the coordinator's job list: a table, or its JSON with `json`. Returns the exit
// code; throws when no answer comes within `timeout_s`.
int RunJobs(const std::string& coordinator, bool json, double timeout_s = 5,
            const std::string& curve_keys = "");

// Cancels job `id` and prints what the coordinator did. 0 when it did, 1 when there was
// no such queued or running job.
int RunCancel(const std::string& coordinator, uint64_t id, double timeout_s = 5,
              const std::string& curve_keys = "");

}  // namespace lumenfarm
