// The farm's commands: `render` with local workers (the embedded default), `coordinator`,
// `submit` and `status`. Each wires a Scheduler to a RouterTransport (or a client to a
// DealerTransport) and runs its loop; the logic lives in scheduler.cpp.
#pragma once

#include <atomic>
#include <string>
#include <vector>

#include "coordinator/local_render.h"
#include "coordinator/scheduler.h"

namespace lumenfarm {

// The job plan of a render job: absolute scene path, its content hash, the resolution.
JobPlan MakeJobPlan(const RenderJob& job);

// Starts a coordinator on a free loopback port and `workers` child processes of this
// binary
// (`lumenfarm worker`), each bound to its share of the allowed cores (workers <= 0: one
// per NUMA node), renders, and writes the same outputs as RunLocalRender plus per-worker
// entries. `threads` > 0 sets each worker's thread count. `self` is the binary to run.
// `http` (HOST:PORT, "" for none) serves the status page while it renders (http/).
RenderOutcome RunFarmRender(const RenderJob& job, int workers,
                            const SchedulerConfig& config,
                            const std::string& self = "/proc/self/exe",
                            const std::string& http = "");
// The same with one worker per given device, each a list of OS cores (`render
// --devices`): devices of unequal core counts are a layout like any other.
RenderOutcome RunFarmRenderOn(const RenderJob& job,
                              const std::vector<std::vector<int>>& devices,
                              const SchedulerConfig& config,
                              const std::string& self = "/proc/self/exe",
                              const std::string& http = "");

struct CoordinatorOptions {
    std::string bind = "tcp://127.0.0.1:5555";
    std::string checkpoint_dir;  // "" : no checkpoints
    double checkpoint_s = 5;     // how often a changed job is written
    std::string curve_keys;      // "" : no CURVE (see router_transport.h)
    std::string http;            // "" : no status page; else HOST:PORT (http/)
};

// Set from a signal handler (SIGTERM with --checkpoint): write the checkpoints and exit
// without finishing the jobs; a coordinator started later with the same folder resumes
// them.
extern std::atomic<bool> g_suspend_requested;

// `lumenfarm coordinator`: serves jobs from `submit` clients until SIGINT/SIGTERM. With a
// checkpoint folder it first resumes the unfinished jobs found there, writes the running
// and queued jobs every `checkpoint_s` (when they changed) and keeps finished results.
int RunCoordinator(const CoordinatorOptions& options, const SchedulerConfig& config);

// `submit`'s exit code when its job was cancelled (`lumenfarm cancel`): its partial
// result, if any, is written.
inline constexpr int kCancelledExit = 3;

// `lumenfarm submit`: sends the job, waits for its result and writes the outputs. Returns
// the exit code (130 if the job was interrupted). While the coordinator is silent
// (restarting) it sends the same Submit again every 2 s; it gives up after `wait_s` of
// silence. After `hint_s` of silence it says, once, what it is waiting for and what to
// check. `client_id` is its routing id (default: a fresh one); a client that comes back
// with the same id (a requeued batch job) gets its job back, not a second one.
int RunSubmit(const std::string& coordinator, const RenderJob& job, double wait_s = 60,
              const std::string& curve_keys = "", double hint_s = 5,
              const std::string& client_id = "");

// `lumenfarm status`: prints the coordinator's status JSON.
int RunStatus(const std::string& coordinator, double timeout_s = 5,
              const std::string& curve_keys = "");

}  // namespace lumenfarm
