// The coordinator's counters since it started, across jobs: what /metrics exposes
// (http/metrics_text.h turns them into the Prometheus text format; README.md lists each
// metric). The scheduler counts them where the events happen; nothing here is reset when
// a job ends, so every counter only grows.
#pragma once

#include <cstdint>
#include <map>
#include <string>

namespace lumenfarm {

struct FarmMetrics {
    uint64_t jobs_submitted = 0;    // accepted by Submit or taken back by Resume
    uint64_t jobs_done = 0;         // finished with every iteration (or its time budget)
    uint64_t jobs_interrupted = 0;  // stopped with part of it summed (a signal, refusals)
    uint64_t jobs_failed = 0;       // ended with an error, or never run (shutdown)
    uint64_t jobs_cancelled = 0;    // ended by `lumenfarm cancel` (queued or running)
    uint64_t iterations_summed = 0;    // into a job's film, from accepted flushes
    uint64_t iterations_requeued = 0;  // leased, then handed out again (redone)
    uint64_t leases_expired = 0;       // sessions ended because a lease ran out
    uint64_t sessions_timed_out = 0;   // sessions ended after missed heartbeats
    uint64_t flushes_accepted = 0;
    uint64_t flush_bytes_received = 0;  // header and pixel frame of every flush
    uint64_t frames_summed = 0;         // accepted flushes that carried a pixel frame
    double receive_seconds = 0;         // checking, decoding and summing those frames
    // Messages and flushes dropped, by reason (the labels are listed in README.md).
    std::map<std::string, uint64_t> dropped;
    // Iterations summed per worker name (the rate per worker is computed from these).
    std::map<std::string, uint64_t> worker_iterations;
};

}  // namespace lumenfarm
