#include "http/farm_publisher.h"

#include <set>

#include "coordinator/job_list.h"
#include "http/metrics_text.h"

namespace lumenfarm {

FarmPublisher::FarmPublisher(StatusBoard& board, PublisherConfig config)
    : board_(board), cfg_(config) {}

std::string FarmPublisher::PreviewUrl(uint64_t job_id) {
    return "/jobs/" + std::to_string(job_id) + "/preview.png";
}

void FarmPublisher::Update(const Scheduler& sched, double now) {
    if (now - last_publish_ < cfg_.interval_s) return;
    last_publish_ = now;
    if (sched.version() != last_version_ &&
        now - last_preview_ >= cfg_.preview_interval_s) {
        PublishPreviews(sched, now);
        last_version_ = sched.version();
        last_preview_ = now;
    }
    const std::map<std::string, double> rates = WorkerRates(sched.metrics(), now);
    std::string status = StatusJson(sched, now, rates);
    std::string metrics = MetricsText(sched, nlohmann::json::parse(status), rates);
    board_.PublishText(std::move(status), std::move(metrics));
}

void FarmPublisher::OnOutcome(const JobOutcome& o) {
    const uint64_t id = o.plan.job.job_id;
    const char* state = o.cancelled        ? "cancelled"
                        : !o.error.empty() ? "failed"
                        : o.interrupted    ? "interrupted"
                                           : "done";
    nlohmann::json j = {{"id", id},
                        {"scene", o.plan.job.scene_path},
                        {"state", state},
                        {"iterations_requested", o.plan.iterations},
                        {"time_budget_s", o.plan.time_budget_s},
                        {"iterations_done", o.film.iterations()},
                        {"seconds", o.seconds},
                        {"error", o.error.empty() ? o.stopped_because : o.error}};
    if (o.film.iterations() > 0 && o.film.values()) {
        const Film film = o.film.ToFilm();
        board_.PublishPreview(id, o.film.iterations(), film.width(), film.height(),
                              film.MeanRGB());
        published_done_[id] = o.film.iterations();
    }
    finished_.push_front(std::move(j));
    while (finished_.size() > cfg_.finished_jobs) finished_.pop_back();
    last_publish_ = -1e300;  // the next Update publishes at once
}

// Each job whose done count moved since its last image: its mean image now.
void FarmPublisher::PublishPreviews(const Scheduler& sched, double now) {
    std::set<uint64_t> seen;
    sched.ForEachJob(now, [&](const JobView& v) {
        const uint64_t id = v.plan.job.job_id;
        seen.insert(id);
        if (!v.film || v.done_count == 0) return;
        auto [it, fresh] = published_done_.try_emplace(id, 0);
        if (!fresh && it->second == v.done_count) return;
        it->second = v.done_count;
        const Film film = v.film->ToFilm();
        board_.PublishPreview(id, v.done_count, film.width(), film.height(),
                              film.MeanRGB());
    });
    // Forget the counts of jobs that are gone (their images stay on the board).
    for (auto it = published_done_.begin(); it != published_done_.end();)
        it = seen.count(it->first) ? std::next(it) : published_done_.erase(it);
}

std::map<std::string, double> FarmPublisher::WorkerRates(const FarmMetrics& m,
                                                         double now) {
    samples_.push_back(Sample{now, m.worker_iterations});
    // Keep one sample at or before the window's start as the baseline.
    while (samples_.size() > 2 && samples_[1].t <= now - cfg_.rate_window_s)
        samples_.pop_front();
    std::map<std::string, double> rates;
    const Sample& first = samples_.front();
    const double dt = now - first.t;
    for (const auto& [name, n] : m.worker_iterations) {
        const auto it = first.iterations.find(name);
        const uint64_t before = it == first.iterations.end() ? 0 : it->second;
        rates[name] = dt > 0 ? double(n - before) / dt : 0.0;
    }
    return rates;
}

std::string FarmPublisher::StatusJson(const Scheduler& sched, double now,
                                      const std::map<std::string, double>& rates) const {
    nlohmann::json j = nlohmann::json::parse(sched.StatusJson(now));
    double total = 0;
    for (nlohmann::json& w : j["workers"]) {
        const auto it = rates.find(w.value("name", ""));
        const double rate = it == rates.end() ? 0.0 : it->second;
        w["iterations_per_s"] = rate;
        total += rate;
    }
    j["iterations_per_s"] = total;
    const uint64_t running = j["job"].is_object() ? j["job"].value("id", uint64_t(0)) : 0;
    nlohmann::json queued = nlohmann::json::array();
    sched.ForEachJob(now, [&](const JobView& v) {
        if (v.plan.job.job_id == running) return;
        queued.push_back({{"id", v.plan.job.job_id},
                          {"scene", v.plan.job.scene_path},
                          {"iterations_requested", v.plan.iterations},
                          {"time_budget_s", v.plan.time_budget_s},
                          {"iterations_done", v.done_count}});
    });
    j["queued"] = std::move(queued);
    // The job list of `lumenfarm jobs` (coordinator/job_list.h): states, priorities,
    // ETAs.
    j["jobs"] = JobsJson(sched.Jobs(now))["jobs"];
    j["finished"] = nlohmann::json(finished_);
    nlohmann::json previews = nlohmann::json::object();
    const auto add_preview = [&](nlohmann::json& job) {
        const uint64_t id = job.value("id", uint64_t(0));
        const uint64_t version = board_.preview_version(id);
        if (version == 0) return;
        job["preview"] = PreviewUrl(id);
        previews[std::to_string(id)] = {{"url", PreviewUrl(id)}, {"version", version}};
    };
    if (j["job"].is_object()) add_preview(j["job"]);
    for (nlohmann::json& f : j["finished"]) add_preview(f);
    for (nlohmann::json& job : j["jobs"]) add_preview(job);
    j["previews"] = std::move(previews);
    return j.dump();
}

std::string FarmPublisher::MetricsText(const Scheduler& sched,
                                       const nlohmann::json& status,
                                       std::map<std::string, double> rates) const {
    FarmGauges g;
    std::set<std::string> connected;
    for (const nlohmann::json& w : status["workers"]) {
        ++g.workers_by_state[w.value("state", "")];
        g.leases_held += w.value("leases", uint64_t(0));
        connected.insert(w.value("name", ""));
    }
    for (auto it = rates.begin(); it != rates.end();)
        it = connected.count(it->first) ? std::next(it) : rates.erase(it);
    for (const std::string& name : connected) rates.try_emplace(name, 0.0);
    g.worker_rates = std::move(rates);
    g.jobs_running = sched.HasJob() ? 1 : 0;
    g.jobs_queued = status["queued"].size();
    return lumenfarm::MetricsText(sched.metrics(), g);
}

}  // namespace lumenfarm
