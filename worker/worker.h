// A worker process: one device, one job at a time, one iteration at a time.
//
// Two threads. The I/O thread owns the socket and runs the protocol (worker/session.h:
// the Hello, heartbeats both ways even while an iteration renders, a silent coordinator
// noticed after `liveness` missed heartbeats and a reconnect with exponential back-off, 1
// s doubling to 32 s, zguide's Paranoid Pirate; credits, flushes, Drain). Its loop waits
// on the socket until the session's next deadline, then hands the session what came:
// packets, the device's answers, the time. The device thread (the CPU device loop) does
// what the session asks, one request at a time: it loads the scene once per job (checking
// its FNV-1a hash against the job's), renders iterations in a oneTBB arena of the
// device's threads, rounds each into the local exact sum (FlushFilm) and packs that sum
// into flush frames.
//
// Anything that ends the session's work (Refusal, JobEnd, a reconnect) bumps a generation
// number; a device answer of an older generation is thrown away, never sent.
#pragma once

#include <atomic>
#include <string>
#include <vector>

#include "worker/device.h"

namespace lumenfarm {

struct WorkerOptions {
    std::string connect;  // the coordinator's endpoint
    std::string name;     // routing identity; "" : host:pid
    DeviceBinding device;
    int threads = 0;       // 0: one per device core
    uint32_t credits = 2;  // assignments it is willing to hold
    double backoff_initial_s = 1, backoff_max_s = 32;
    std::string assets;  // LUMENFARM_ASSETS-style mesh search path
    // The folders whose files it may open (the scene and every asset; symlinks resolved).
    // Empty: the job's scene folder and the folders of `assets` (or LUMENFARM_ASSETS).
    std::vector<std::string> serve;
    std::string curve_keys;            // CURVE key folder (dealer_transport.h); "" : none
    uint64_t memory_budget_bytes = 0;  // a job whose buffers need more is refused; 0: all
                                       // the machine has (util/memory.h)
    double stop_timeout_s = 10;        // on SIGINT/SIGTERM, how long to wait for the
                                       // iteration in hand and the final flush
    // Where files fetched from the coordinator are kept (worker/asset_cache.h); "" : the
    // default, $XDG_CACHE_HOME/lumenfarm or ~/.cache/lumenfarm.
    std::string cache_dir;
    double fetch_stall_s = 30;  // a fetch with no chunk for this long refuses the job
};

// Set from a signal handler: finish the iteration in hand, flush, say Bye, return.
extern std::atomic<bool> g_worker_stop;

// Runs until the coordinator sends JobEnd with shutdown, or g_worker_stop. Returns the
// exit code.
int RunWorker(const WorkerOptions& options);

}  // namespace lumenfarm
