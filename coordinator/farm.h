// The farm's commands: `render` with local workers (the embedded default), `coordinator`,
// `submit` and `status`. Each wires a Scheduler to a RouterTransport (or a client to a
// DealerTransport) and runs its loop; the logic lives in scheduler.cpp.
#pragma once

#include <string>

#include "coordinator/local_render.h"
#include "coordinator/scheduler.h"

namespace lumenfarm {

// The job plan of a render job: absolute scene path, its content hash, the resolution.
JobPlan MakeJobPlan(const RenderJob& job);

// Starts a coordinator on a free loopback port and `workers` child processes of this binary
// (`lumenfarm worker`), each bound to its share of the allowed cores (workers <= 0: one per
// NUMA node), renders, and writes the same outputs as RunLocalRender plus per-worker entries.
// `threads` > 0 sets each worker's thread count. `self` is the binary to run.
RenderOutcome RunFarmRender(const RenderJob& job, int workers, const SchedulerConfig& config,
                            const std::string& self = "/proc/self/exe");

// `lumenfarm coordinator`: serves jobs from `submit` clients until SIGINT/SIGTERM.
int RunCoordinator(const std::string& bind, const SchedulerConfig& config);

// `lumenfarm submit`: sends the job, waits for its result and writes the outputs. Returns the
// exit code (130 if the job was interrupted).
int RunSubmit(const std::string& coordinator, const RenderJob& job);

// `lumenfarm status`: prints the coordinator's status JSON.
int RunStatus(const std::string& coordinator, double timeout_s = 5);

}  // namespace lumenfarm
