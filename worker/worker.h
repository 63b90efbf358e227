// A worker process: one device, one job at a time, one iteration at a time.
//
// Two threads. The I/O thread owns the socket: it says Hello, answers the coordinator,
// sends heartbeats every interval even while an iteration renders, notices a silent
// coordinator (liveness missed heartbeats) and reconnects with exponential back-off
// (1 s doubling to 32 s, zguide's Paranoid Pirate). The render thread loads the scene once
// per job (checking its FNV-1a hash against the job's), renders assigned iterations in a
// oneTBB arena of the device's threads, rounds each into the local exact sum (FlushFilm) and
// flushes it about once per flush interval, whenever it runs out of assignments, and on
// Drain (final). It holds at most one unacknowledged flush (the flush credit).
//
// Anything that ends the session (Refusal, JobEnd, a reconnect) bumps a generation number;
// work of an older generation is thrown away, never sent.
#pragma once

#include <atomic>
#include <string>
#include <vector>

#include "worker/device.h"

namespace lumenfarm {

struct WorkerOptions {
    std::string connect;              // the coordinator's endpoint
    std::string name;                 // routing identity; "" : host:pid
    DeviceBinding device;
    int threads = 0;                  // 0: one per device core
    uint32_t credits = 2;             // assignments it is willing to hold
    double backoff_initial_s = 1, backoff_max_s = 32;
    std::string assets;               // LUMENFARM_ASSETS-style mesh search path
    // The folders whose files it may open (the scene and every asset; symlinks resolved).
    // Empty: the job's scene folder and the folders of `assets` (or LUMENFARM_ASSETS).
    std::vector<std::string> serve;
    std::string curve_keys;           // CURVE key folder (dealer_transport.h); "" : none
    uint64_t memory_budget_bytes = 0;  // a job whose buffers need more is refused; 0: all
                                       // the machine has (util/memory.h)
    double stop_timeout_s = 10;        // on SIGINT/SIGTERM, how long to wait for the
                                       // iteration in hand and the final flush
};

// Set from a signal handler: finish the iteration in hand, flush, say Bye, return.
extern std::atomic<bool> g_worker_stop;

// Runs until the coordinator sends JobEnd with shutdown, or g_worker_stop. Returns the exit
// code.
int RunWorker(const WorkerOptions& options);

}  // namespace lumenfarm
