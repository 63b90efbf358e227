#include "http/metrics_text.h"

#include <cinttypes>
#include <cstdio>

namespace lumenfarm {

const char* const kDropReasons[] = {
    "malformed",         // a header that does not decode
    "frame_mismatch",    // a pixel frame where none belongs, or none where one does
    "name_in_use",       // a Hello with the name of another live worker
    "unknown_session",   // from a session that ended (or never was)
    "wrong_job",         // a flush for a job that is not running
    "unexpected",        // a message a worker may not send
    "flush_not_ready",   // a flush from a session not rendering the job
    "wrong_size_flush",  // a flush of another size than the job's
    "malformed_frame",   // a pixel frame that does not parse
    "late_or_duplicate_flush",  // iterations not (or no longer) leased to its sender
    "out_of_memory",            // no memory to sum it; its iterations are redone
    nullptr,
};

std::string EscapeLabel(const std::string& value) {
    std::string out;
    for (const char c : value) {
        if (c == '\\')
            out += "\\\\";
        else if (c == '"')
            out += "\\\"";
        else if (c == '\n')
            out += "\\n";
        else
            out += c;
    }
    return out;
}

namespace {

class Writer {
  public:
    void Family(const char* name, const char* type, const char* help) {
        name_ = name;
        text_ += std::string("# HELP ") + name + " " + help + "\n";
        text_ += std::string("# TYPE ") + name + " " + type + "\n";
    }
    void Sample(uint64_t v, const std::string& labels = "") {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%" PRIu64, v);
        Line(labels, buf);
    }
    void Real(double v, const std::string& labels = "") {
        char buf[40];
        std::snprintf(buf, sizeof buf, "%.9g", v);
        Line(labels, buf);
    }
    static std::string Label(const char* key, const std::string& value) {
        return std::string("{") + key + "=\"" + EscapeLabel(value) + "\"}";
    }
    std::string text() && { return std::move(text_); }

  private:
    void Line(const std::string& labels, const char* value) {
        text_ += name_ + labels + " " + value + "\n";
    }
    std::string name_, text_;
};

void JobMetrics(Writer& w, const FarmMetrics& c, const FarmGauges& g) {
    w.Family("lumenfarm_jobs", "gauge", "Jobs queued and running now.");
    w.Sample(g.jobs_queued, Writer::Label("state", "queued"));
    w.Sample(g.jobs_running, Writer::Label("state", "running"));
    w.Family("lumenfarm_jobs_submitted_total", "counter",
             "Jobs accepted (submitted, or resumed from a checkpoint).");
    w.Sample(c.jobs_submitted);
    w.Family("lumenfarm_jobs_finished_total", "counter",
             "Jobs that ended, by how: done, interrupted (part summed), cancelled, "
             "failed.");
    w.Sample(c.jobs_done, Writer::Label("state", "done"));
    w.Sample(c.jobs_interrupted, Writer::Label("state", "interrupted"));
    w.Sample(c.jobs_cancelled, Writer::Label("state", "cancelled"));
    w.Sample(c.jobs_failed, Writer::Label("state", "failed"));
}

void WorkerMetrics(Writer& w, const FarmMetrics& c, const FarmGauges& g) {
    w.Family("lumenfarm_workers", "gauge", "Worker sessions connected now, by state.");
    for (const char* state : {"idle", "loading", "ready", "draining", "out"}) {
        const auto it = g.workers_by_state.find(state);
        w.Sample(it == g.workers_by_state.end() ? 0 : it->second,
                 Writer::Label("state", state));
    }
    w.Family("lumenfarm_worker_iterations_per_second", "gauge",
             "Iterations summed per second from each connected worker, over the last "
             "few seconds.");
    for (const auto& [name, rate] : g.worker_rates)
        w.Real(rate, Writer::Label("worker", name));
    w.Family("lumenfarm_worker_iterations_total", "counter",
             "Iterations summed from each worker since the coordinator started.");
    for (const auto& [name, n] : c.worker_iterations)
        w.Sample(n, Writer::Label("worker", name));
}

void WorkMetrics(Writer& w, const FarmMetrics& c, const FarmGauges& g) {
    w.Family("lumenfarm_iterations_summed_total", "counter",
             "Iterations summed into jobs' images, from accepted flushes.");
    w.Sample(c.iterations_summed);
    w.Family("lumenfarm_iterations_requeued_total", "counter",
             "Iterations handed out again after their lease was lost (redone).");
    w.Sample(c.iterations_requeued);
    w.Family("lumenfarm_leases", "gauge", "Iteration leases held by workers now.");
    w.Sample(g.leases_held);
    w.Family("lumenfarm_leases_expired_total", "counter",
             "Worker sessions ended because a lease ran out.");
    w.Sample(c.leases_expired);
    w.Family("lumenfarm_sessions_timed_out_total", "counter",
             "Worker sessions ended after missed heartbeats.");
    w.Sample(c.sessions_timed_out);
    w.Family("lumenfarm_flushes_accepted_total", "counter",
             "Flushes whose iterations were summed.");
    w.Sample(c.flushes_accepted);
    w.Family("lumenfarm_flush_received_bytes_total", "counter",
             "Bytes of flush messages received (header and pixel frame).");
    w.Sample(c.flush_bytes_received);
    w.Family("lumenfarm_frames_summed_total", "counter",
             "Pixel frames of accepted flushes summed.");
    w.Sample(c.frames_summed);
    w.Family("lumenfarm_receive_sum_seconds_total", "counter",
             "Seconds spent checking and summing the pixel frames of accepted flushes.");
    w.Real(c.receive_seconds);
    w.Family("lumenfarm_dropped_messages_total", "counter",
             "Messages and flushes dropped, by reason.");
    std::map<std::string, uint64_t> dropped = c.dropped;
    for (const char* const* r = kDropReasons; *r; ++r) dropped.try_emplace(*r, 0);
    for (const auto& [reason, n] : dropped) w.Sample(n, Writer::Label("reason", reason));
}

}  // namespace

std::string MetricsText(const FarmMetrics& counters, const FarmGauges& gauges) {
    Writer w;
    JobMetrics(w, counters, gauges);
    WorkerMetrics(w, counters, gauges);
    WorkMetrics(w, counters, gauges);
    return std::move(w).text();
}

}  // namespace lumenfarm
