// Coordinator checkpoints on the fake transport: a job saved mid-run and resumed by a
// fresh scheduler (a restarted coordinator) ends with exactly the requested iterations
// and the same sums as a run never interrupted; damaged files are refused; a client's
// repeated Submit is recognised, and after the job is finished answered from the kept
// result.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>

#include "coordinator/checkpoint.h"
#include "scheduler_harness.h"

using namespace lumenfarm;
using test::CheckExact;
using test::Farm;
using test::MakePacket;
namespace fs = std::filesystem;

namespace {

std::string TmpDir(const std::string& name) {
    const fs::path dir =
        fs::temp_directory_path() / ("lf_ckpt_" + std::to_string(getpid())) / name;
    fs::remove_all(dir);
    fs::create_directories(dir);
    return dir.string();
}

JobPlan Plan(uint64_t n, const std::string& client) {
    JobPlan p;
    p.job.scene_path = "/s.json";
    p.job.settings.width = test::kW;
    p.job.settings.height = test::kH;
    p.iterations = n;
    p.client = client;
    return p;
}

// Finishes the running job with one worker flushing `k` iterations at a time.
void FinishWith(Farm& f, Farm::Worker& w, size_t k) {
    for (int round = 0; round < 200 && f.sched.HasJob(); ++round) f.RenderAndFlush(w, k);
}

}  // namespace

TEST_CASE("a checkpointed job resumes exactly in a new scheduler", "[checkpoint]") {
    const std::string dir = TmpDir("resume");
    constexpr uint64_t kN = 37;
    {
        Farm f;
        f.sched.Submit(Plan(kN, "client-1"), f.now);
        auto a = f.Join("A"), b = f.Join("B");
        for (int round = 0; round < 5; ++round) {
            f.RenderAndFlush(a, 2);
            f.RenderAndFlush(b, 1);
        }
        // Some leases are rendered but unflushed: they are lost with the coordinator.
        for (const uint64_t i : a.assigned) f.Send(a, msg::Rendered{f.job_id, i, 0.01});
        REQUIRE(f.sched.done_count() == 15);
        CheckpointStore store(dir);
        store.Save(f.sched, f.now);
        // The coordinator dies here: nothing more of it is kept.
    }
    REQUIRE(fs::exists(fs::path(dir) / "job-1.lfck"));
    REQUIRE_FALSE(fs::exists(fs::path(dir) / "job-1.lfck.tmp"));
    CheckpointStore store(dir);
    std::vector<JobState> jobs = store.LoadJobs();
    REQUIRE(jobs.size() == 1);
    CHECK(jobs[0].done_count == 15);
    CHECK(jobs[0].film.iterations() == 15);
    // The error estimate's second half-sum is kept, part of the film's 15.
    CHECK(jobs[0].half_b.iterations() > 0);
    CHECK(jobs[0].half_b.iterations() < 15);
    const bool old_format = GENERATE(false, true);
    INFO("a checkpoint without the half-sum (older format): " << old_format);
    if (old_format) jobs[0].half_b = FixedFilm();
    CHECK(jobs[0].plan.client == "client-1");
    CHECK(jobs[0].plan.iterations == kN);

    Farm g;
    g.sched.Resume(std::move(jobs[0]), g.now);
    REQUIRE(g.sched.HasJob());
    CHECK(g.sched.done_count() == 15);
    auto c = g.Join("C");
    CHECK(g.job_id == 1);  // the job keeps its id
    FinishWith(g, c, 3);
    REQUIRE_FALSE(g.sched.HasJob());
    const auto o = g.sched.TakeOutcome();
    REQUIRE(o);
    CheckExact(*o, kN);  // every iteration once, sums bit-identical to a clean run
    CHECK(o->iterations_from_checkpoint == 15);
    // The estimate exists either way (an old checkpoint's: the halves start again).
    REQUIRE(o->error_estimate);
    CHECK(o->error_estimate->iterations_a + o->error_estimate->iterations_b == kN);
    CHECK(o->workers.size() == 1);
    CHECK(o->workers[0].iterations_done == kN - 15);
    // A job submitted after the restart gets a fresh id.
    CHECK(g.sched.Submit(Plan(3, ""), g.now) == 2);
}

TEST_CASE("a damaged checkpoint is refused, never half-used", "[checkpoint]") {
    const std::string dir = TmpDir("damaged");
    {
        Farm f;
        f.sched.Submit(Plan(10, "c"), f.now);
        auto a = f.Join("A");
        f.RenderAndFlush(a, 2);
        CheckpointStore(dir).Save(f.sched, f.now);
    }
    const std::string path = (fs::path(dir) / "job-1.lfck").string();
    CHECK(ReadJobCheckpoint(path).done_count == 2);
    std::string bytes;
    {
        std::ifstream in(path, std::ios::binary);
        bytes.assign(std::istreambuf_iterator<char>(in), {});
    }
    SECTION("one flipped bit in the film") {
        bytes[bytes.size() - 100] ^= 4;
        std::ofstream(path, std::ios::binary) << bytes;
        CHECK_THROWS_AS(ReadJobCheckpoint(path), CheckpointError);
        CheckpointStore store(dir);
        CHECK(store.LoadJobs().empty());
        CHECK(fs::exists(path + ".bad"));
    }
    SECTION("truncated") {
        std::ofstream(path, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
        CHECK_THROWS_AS(ReadJobCheckpoint(path), CheckpointError);
    }
    SECTION("not a checkpoint") {
        std::ofstream(path, std::ios::binary) << "hello";
        CHECK_THROWS_AS(ReadJobCheckpoint(path), CheckpointError);
    }
}

TEST_CASE("a client's repeated Submit finds its job, then its kept result",
          "[checkpoint]") {
    const std::string dir = TmpDir("archive");
    CheckpointStore store(dir);
    Farm f;
    f.sched.SetArchive(&store);
    msg::Submit sub{Plan(4, "").job, 4, 0};
    const auto accepted = [&](const std::string& peer) {
        uint64_t id = 0;
        for (auto& [m, p] : f.net.Take(peer))
            if (const auto* a = std::get_if<msg::Accepted>(&m.body)) id = a->job_id;
        return id;
    };
    f.sched.OnPacket(MakePacket("client-x", 0, sub), f.now);
    CHECK(accepted("client-x") == 1);
    f.sched.OnPacket(MakePacket("client-x", 0, sub), f.now);  // sent again: the same job
    CHECK(accepted("client-x") == 1);
    auto a = f.Join("A");
    FinishWith(f, a, 2);
    REQUIRE_FALSE(f.sched.HasJob());
    REQUIRE(f.sched.TakeOutcome());
    REQUIRE_FALSE(f.sched.TakeOutcome());  // only one job ran
    std::string first_frame;
    for (auto& [m, p] : f.net.Take("client-x"))
        if (std::holds_alternative<msg::Result>(m.body)) first_frame = p.frame;
    REQUIRE_FALSE(first_frame.empty());
    CHECK(fs::exists(fs::path(dir) / "result-1.lfck"));

    // After a restart (a new store on the same folder) the same client asks again.
    CheckpointStore again(dir);
    Farm g;
    g.sched.SetArchive(&again);
    g.sched.OnPacket(MakePacket("client-x", 0, sub), g.now);
    CHECK_FALSE(g.sched.HasJob());
    bool got = false;
    for (auto& [m, p] : g.net.Take("client-x"))
        if (const auto* r = std::get_if<msg::Result>(&m.body)) {
            got = true;
            CHECK(r->iterations == 4);
            CHECK(p.frame == first_frame);
        }
    CHECK(got);
    // Another client's identical Submit is a new job.
    g.sched.OnPacket(MakePacket("client-y", 0, sub), g.now);
    CHECK(g.sched.HasJob());
}
