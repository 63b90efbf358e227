// The coordinator's metrics in the Prometheus text exposition format (version 0.0.4):
// what /metrics serves. Every metric, its type and meaning is listed in README.md
// ("Status page and metrics"); `promtool check metrics` accepts the output (tested in
// tests/http/).
#pragma once

#include <cstdint>
#include <map>
#include <string>

#include "coordinator/farm_metrics.h"

namespace lumenfarm {

// What the counters do not hold: the state now.
struct FarmGauges {
    uint64_t jobs_running = 0, jobs_queued = 0;
    uint64_t leases_held = 0;
    std::map<std::string, uint64_t> workers_by_state;  // idle, loading, ready, ...
    // Iterations/s over the last few seconds, per connected worker (by name).
    std::map<std::string, double> worker_rates;
};

// The reasons a message or flush is dropped (the `reason` label of
// lumenfarm_dropped_messages_total); each is exposed, at 0 until it happens.
extern const char* const kDropReasons[];

std::string MetricsText(const FarmMetrics& counters, const FarmGauges& gauges);

// A label value as the text format quotes it: backslash, double quote and newline
// escaped.
std::string EscapeLabel(const std::string& value);

}  // namespace lumenfarm
