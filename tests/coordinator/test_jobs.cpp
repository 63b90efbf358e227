// Job control on the fake transport: the queue's priority rule (strict priority, first
// come first served within one, a started job never preempted, a not-yet-started one
// yielding), cancel of a queued and of a running job (its client gets exactly what was
// summed, marked cancelled), the job list with its bounded history, priority through a
// checkpoint, and the progress line's format.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>

#include "coordinator/checkpoint.h"
#include "coordinator/job_list.h"
#include "coordinator/progress.h"
#include "coordinator/scheduler.h"
#include "scheduler_harness.h"

using namespace lumenfarm;
using test::Farm;
using test::kH;
using test::kW;

namespace {

JobPlan Plan(uint64_t n, int32_t priority, const std::string& client) {
    JobPlan p;
    p.job.scene_path = "/s.json";
    p.job.settings.width = kW;
    p.job.settings.height = kH;
    p.iterations = n;
    p.priority = priority;
    p.client = client;
    return p;
}

std::vector<uint64_t> Ids(const std::vector<JobSummary>& jobs) {
    std::vector<uint64_t> out;
    for (const JobSummary& j : jobs) out.push_back(j.id);
    return out;
}

// Renders jobs to the end with worker `w`, answering each new Job with JobReady; returns
// the ids in the order they finished. `between` runs after the first flush of each job.
std::vector<uint64_t> RunAll(
    Farm& f, Farm::Worker& w, const std::function<void()>& between = [] {}) {
    std::vector<uint64_t> order;
    uint64_t ready_for = f.job_id;
    for (int round = 0; round < 200 && f.sched.HasJob(); ++round) {
        f.Pump(w);
        if (f.job_id != ready_for) {
            f.Send(w, msg::JobReady{f.job_id, 0.1});
            ready_for = f.job_id;
            f.Pump(w);
        }
        f.RenderAndFlush(w, 1);
        between();
        while (auto o = f.sched.TakeOutcome()) order.push_back(o->plan.job.job_id);
    }
    while (auto o = f.sched.TakeOutcome()) order.push_back(o->plan.job.job_id);
    return order;
}

// The Result the client `peer` was sent, if any.
std::optional<msg::Result> ResultOf(Farm& f, const std::string& peer) {
    std::optional<msg::Result> r;
    for (auto& [m, p] : f.net.Take(peer))
        if (const auto* res = std::get_if<msg::Result>(&m.body)) r = *res;
    return r;
}

}  // namespace

TEST_CASE("jobs run by priority, first come first served within one; no preemption",
          "[scheduler][jobs]") {
    Farm f;
    // No worker yet: the first job is not started, so a higher one goes before it.
    const uint64_t a = f.sched.Submit(Plan(2, 0, "cA"), f.now);
    const uint64_t b = f.sched.Submit(Plan(2, 5, "cB"), f.now);
    const uint64_t c = f.sched.Submit(Plan(2, 5, "cC"), f.now);
    const uint64_t d = f.sched.Submit(Plan(2, -1, "cD"), f.now);
    std::vector<JobSummary> jobs = f.sched.Jobs(f.now);
    CHECK(Ids(jobs) == std::vector<uint64_t>{b, c, a, d});
    CHECK(jobs[0].state == JobStateKind::kRunning);
    CHECK(jobs[1].state == JobStateKind::kQueued);
    CHECK(jobs[0].priority == 5);
    CHECK(jobs[0].client == "cB");
    CHECK_FALSE(jobs[0].error_estimate);  // never invented

    auto w = f.Join("W", 1);
    uint64_t e = 0;
    const auto order = RunAll(f, w, [&] {
        // Once B runs, a job of the highest priority waits for it to end.
        if (e == 0) e = f.sched.Submit(Plan(2, 100, "cE"), f.now);
    });
    CHECK(order == std::vector<uint64_t>{b, e, c, a, d});
    jobs = f.sched.Jobs(f.now);
    REQUIRE(jobs.size() == 5);
    CHECK(Ids(jobs) == std::vector<uint64_t>{d, a, c, e, b});  // newest first
    for (const JobSummary& j : jobs) {
        CHECK(j.state == JobStateKind::kDone);
        CHECK(j.done == 2);
    }
    CHECK_THROWS_AS(f.sched.Submit(Plan(2, 1001, "cF"), f.now), std::invalid_argument);
}

TEST_CASE("cancel: a queued job is removed and its client told", "[scheduler][jobs]") {
    Farm f;
    f.sched.Submit(Plan(3, 0, "cA"), f.now);
    const uint64_t b = f.sched.Submit(Plan(3, -1, "cB"), f.now);
    CHECK_THAT(f.sched.Cancel(b, f.now), Catch::Contains("removed"));
    const auto r = ResultOf(f, "cB");
    REQUIRE(r);
    CHECK(r->cancelled);
    CHECK(r->job_id == b);
    CHECK_THAT(r->error, Catch::Contains("cancelled before it ran"));
    CHECK_THROWS_AS(f.sched.Cancel(b, f.now), std::invalid_argument);
    CHECK_THROWS_AS(f.sched.Cancel(99, f.now), std::invalid_argument);
    const auto jobs = f.sched.Jobs(f.now);
    REQUIRE(jobs.size() == 2);
    CHECK(jobs[1].state == JobStateKind::kCancelled);
    // A client asks over the wire: JobsRequest and Cancel are answered like
    // StatusRequest.
    f.sched.OnPacket(test::MakePacket("ctl", 0, msg::Cancel{b}), f.now);
    f.sched.OnPacket(test::MakePacket("ctl", 0, msg::JobsRequest{}), f.now);
    bool refused = false, listed = false;
    for (auto& [m, p] : f.net.Take("ctl")) {
        if (const auto* c = std::get_if<msg::CancelReply>(&m.body)) refused = !c->ok;
        if (const auto* j = std::get_if<msg::JobsReply>(&m.body)) {
            const auto doc = nlohmann::json::parse(j->json);
            listed = doc["jobs"].size() == 2 && doc["jobs"][1]["state"] == "cancelled";
        }
    }
    CHECK(refused);
    CHECK(listed);
}

TEST_CASE(
    "cancel: a running job stops like a stop request, its client gets what is summed",
    "[scheduler][jobs]") {
    Farm f;
    const uint64_t a = f.sched.Submit(Plan(10, 0, "cA"), f.now);
    const uint64_t b = f.sched.Submit(Plan(2, 0, "cB"), f.now);
    auto w = f.Join("W");
    f.RenderAndFlush(w, 2);
    f.RenderAndFlush(w, 1);
    f.Advance(1, {&w});
    // The client hears its job's progress every second.
    bool progressed = false;
    for (auto& [m, p] : f.net.Take("cA"))
        if (const auto* pr = std::get_if<msg::Progress>(&m.body))
            progressed = pr->job_id == a && pr->done == 3 && pr->asked == 10 &&
                         pr->state == "running";
    CHECK(progressed);
    CHECK_THAT(f.sched.Cancel(a, f.now), Catch::Contains("stopping"));
    f.Pump(w);
    CHECK(w.Count(9) == 1);  // Drain
    CHECK(f.sched.Jobs(f.now)[0].state == JobStateKind::kRunning);
    const uint64_t last = w.assigned.front();
    f.sched.OnPacket(f.FlushPacket(w, {last}, true), f.now);
    auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CHECK(o->cancelled);
    CHECK(o->interrupted);
    test::CheckExact(*o, 4);
    const auto r = ResultOf(f, "cA");
    REQUIRE(r);
    CHECK(r->cancelled);
    CHECK(r->iterations == 4);
    CHECK(r->error.empty());
    CHECK(nlohmann::json::parse(r->report_json)["cancelled"] == true);
    // The next job runs.
    REQUIRE(f.sched.HasJob());
    CHECK(f.sched.Jobs(f.now)[0].id == b);
    const auto jobs = f.sched.Jobs(f.now);
    CHECK(jobs.back().state == JobStateKind::kCancelled);
    CHECK(jobs.back().done == 4);
}

TEST_CASE("the job history is bounded", "[scheduler][jobs]") {
    Farm f;
    for (size_t k = 0; k < Scheduler::kJobHistory + 5; ++k)
        f.sched.Cancel(f.sched.Submit(Plan(1, 0, "c" + std::to_string(k)), f.now), f.now);
    const auto jobs = f.sched.Jobs(f.now);
    CHECK(jobs.size() == Scheduler::kJobHistory);
    CHECK(jobs.front().id == Scheduler::kJobHistory + 5);  // the newest first
}

TEST_CASE("a job's priority survives a checkpoint", "[checkpoint][jobs]") {
    const std::string path = (std::filesystem::temp_directory_path() /
                              ("lf_prio_" + std::to_string(getpid()) + ".lfck"))
                                 .string();
    JobPlan plan = Plan(5, -7, "client-x");
    plan.job.job_id = 4;
    WriteJobCheckpoint(path, JobView{plan, nullptr, nullptr, 0, 0, 0});
    const JobState s = ReadJobCheckpoint(path);
    CHECK(s.plan.priority == -7);
    CHECK(s.plan.job.job_id == 4);
    std::filesystem::remove(path);
    // Resumed jobs queue by priority too.
    Farm f;
    JobState low = s, high = s;
    low.plan.job.job_id = 1;
    high.plan.job.job_id = 2;
    high.plan.priority = 3;
    f.sched.Resume(low, f.now);
    f.sched.Resume(high, f.now);
    CHECK(Ids(f.sched.Jobs(f.now)) == std::vector<uint64_t>{2, 1});
}

TEST_CASE("progress lines have one format", "[jobs][progress]") {
    ProgressFacts p;
    p.job_id = 3;
    p.done = 120;
    p.asked = 1024;
    p.it_per_s = 4.1;
    p.eta_s = 219.6;
    CHECK(ProgressLine(p) ==
          "progress: job=3 state=running iterations=120/1024 (11.7%) it/s=4.10 eta=220s");
    p.asked = 0;
    p.budget_s = 60;
    p.elapsed_s = 12;
    p.eta_s = 48;
    p.error_estimate = 0.0125;
    CHECK(ProgressLine(p) ==
          "progress: job=3 state=running seconds=12.0/60 (20.0%) iterations=120 "
          "it/s=4.10 eta=48s error=0.0125");
    p.queued = true;
    p.eta_s = -1;
    p.error_estimate.reset();
    CHECK_THAT(ProgressLine(p),
               Catch::Contains("state=queued") && Catch::EndsWith("eta=?"));
    ProgressPacer tty(true, 0, true), pipe(true, 0, false), off(false, 0, true);
    CHECK_FALSE(tty.Due(0.5));
    CHECK(tty.Due(1.0));
    CHECK_FALSE(pipe.Due(4.9));
    CHECK(pipe.Due(5.0));
    CHECK_FALSE(off.Due(100));
}

TEST_CASE("the job list as JSON and as a table", "[jobs]") {
    JobSummary j;
    j.id = 7;
    j.state = JobStateKind::kRunning;
    j.priority = 2;
    j.done = 5;
    j.asked = 10;
    j.client = "client-1";
    const nlohmann::json doc = JobsJson({j});
    CHECK(doc["jobs"][0]["state"] == "running");
    CHECK(doc["jobs"][0]["eta_s"].is_null());
    CHECK_FALSE(doc["jobs"][0].contains("error_estimate"));
    const std::string table = JobsTable(doc);
    CHECK_THAT(table, Catch::StartsWith("ID") && Catch::Contains("5/10") &&
                          Catch::Contains("client-1"));
}
