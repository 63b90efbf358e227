// The coordinator loop's side of the status page: turns the Scheduler's state into the
// plain values of a StatusBoard (http/status_board.h), which the HTTP threads serve.
//
// Update runs on the loop's thread, the only one that touches the Scheduler. At most
// every `interval_s` it publishes the status JSON (Scheduler::StatusJson with
// iterations/s per worker, the queued jobs, the jobs finished lately and their previews'
// URLs) and the metrics text; and at most every `preview_interval_s`, when the
// scheduler's version has changed, for each job whose done count moved, its mean image
// (the loop converts the exact sums; the board tone-maps and encodes only when the PNG is
// asked for). OnOutcome lists a finished job and publishes its final image, the one its
// client writes.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "coordinator/scheduler.h"
#include "http/status_board.h"

namespace lumenfarm {

struct PublisherConfig {
    double interval_s = 0.25;  // status and metrics at most this often
    // Running jobs' images at most this often: converting the exact sums of a 1920x1080
    // job to a mean image takes the loop some tens of milliseconds.
    double preview_interval_s = 1.0;
    double rate_window_s = 5;  // iterations/s per worker over this long
    size_t finished_jobs = 8;  // finished jobs listed (newest first)
};

class FarmPublisher {
  public:
    explicit FarmPublisher(StatusBoard& board, PublisherConfig config = {});

    void Update(const Scheduler& sched, double now);
    void OnOutcome(const JobOutcome& outcome);

    static std::string PreviewUrl(uint64_t job_id);

  private:
    struct Sample {
        double t;
        std::map<std::string, uint64_t> iterations;  // per worker, summed so far
    };
    std::map<std::string, double> WorkerRates(const FarmMetrics& m, double now);
    void PublishPreviews(const Scheduler& sched, double now);
    std::string StatusJson(const Scheduler& sched, double now,
                           const std::map<std::string, double>& rates) const;
    std::string MetricsText(const Scheduler& sched, const nlohmann::json& status,
                            std::map<std::string, double> rates) const;

    StatusBoard& board_;
    PublisherConfig cfg_;
    double last_publish_ = -1e300, last_preview_ = -1e300;
    uint64_t last_version_ = UINT64_MAX;
    std::map<uint64_t, uint64_t> published_done_;  // job id -> done count of its image
    std::deque<Sample> samples_;
    std::deque<nlohmann::json> finished_;  // newest first
};

}  // namespace lumenfarm
