// The in-process render loop behind `lumenfarm render --in-process`: load the scene, run
// iterations on one device (a oneTBB arena of T threads) until the stop rule says so, and
// write the outputs. The default `render`, the embedded farm (app/farm.cpp), takes the
// same options and writes the same outputs and report (coordinator/report.h).
#pragma once

#include <atomic>
#include <cstdint>
#include <string>

#include "core/integrator.h"

namespace lumenfarm {

struct RenderJob {
    std::string scene_path;
    RenderSettings settings;
    uint64_t iterations = 0;  // stop after this many (0: no count limit)
    double time_budget =
        0;            // stop starting new iterations after this many seconds (0: none)
    int threads = 0;  // 0: all cores this process may use
    std::string out = "out.exr";
    std::string report;     // JSON report path ("" : beside the EXR as .json)
    bool progress = true;   // progress lines on stderr (coordinator/progress.h)
    double progress_s = 0;  // their interval; 0: 1 s on a terminal, 5 s otherwise
    uint64_t memory_budget_bytes =
        0;                 // in-process: the job must fit (0: what the machine has)
    int32_t priority = 0;  // submit: higher runs first (PROTOCOL.md, "Job control")
};

struct RenderOutcome {
    uint64_t iterations = 0;
    double seconds = 0;
    bool interrupted = false;
};

// Set from a signal handler to stop after the current iteration; every finished iteration
// is kept and written.
extern std::atomic<bool> g_stop_requested;
// The last stop signal received (SIGINT, SIGTERM; 0: none): a command stopped by it exits
// with 128 + its number (130, 143), the shells' convention.
extern std::atomic<int> g_stop_signal;

RenderOutcome RunLocalRender(const RenderJob& job);

}  // namespace lumenfarm
