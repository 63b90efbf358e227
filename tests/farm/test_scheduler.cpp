// The scheduler's hard cases on the fake transport and a fake clock: a worker that dies
// mid-lease, a late flush after its lease was reassigned, a duplicate flush, a worker saying
// Hello again from the same identity, credits, rogue messages, and stop rules. In every case
// each iteration is counted exactly once and the sum is bit-identical to the clean one.
#include <catch2/catch.hpp>

#include <random>

#include "coordinator/scheduler.h"
#include "fake_transport.h"
#include "scheduler_harness.h"

using namespace lumenfarm;
using test::MakePacket;

using test::CheckExact;
using test::Expected;
using test::Farm;
using test::kH;
using test::kW;

TEST_CASE("two workers: every iteration is counted exactly once", "[scheduler]") {
    Farm f;
    f.SubmitCount(21);
    auto a = f.Join("A"), b = f.Join("B");
    CHECK(a.assigned.size() == 2);
    CHECK(b.assigned.size() == 2);
    for (int round = 0; round < 50 && f.sched.HasJob(); ++round) {
        f.RenderAndFlush(a, 1);
        f.RenderAndFlush(b, 2);
    }
    REQUIRE_FALSE(f.sched.HasJob());
    const auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CheckExact(*o, 21);
    REQUIRE(o->workers.size() == 2);
    CHECK(o->workers[0].iterations_done + o->workers[1].iterations_done == 21);
    CHECK(o->flushes_dropped == 0);
    CHECK(a.Count(10) == 1);  // one JobEnd each (index of JobEnd in msg::Body)
}

TEST_CASE("a worker that dies mid-lease has its iterations redone", "[scheduler]") {
    Farm f;
    f.SubmitCount(10);
    auto a = f.Join("A"), b = f.Join("B");
    REQUIRE(a.assigned == std::vector<uint64_t>{0, 1});
    f.RenderAndFlush(b, 2);
    // A goes silent; B keeps beating. After 3 missed heartbeats A's leases return.
    f.Advance(3.5, {&b});
    CHECK(f.sched.sessions() == 1);
    for (int round = 0; round < 20 && f.sched.HasJob(); ++round) f.RenderAndFlush(b, 2);
    const auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CheckExact(*o, 10);
    CHECK(o->workers[0].iterations_lost == 2);
    CHECK(o->workers[1].iterations_done == 10);
}

TEST_CASE("a late flush after the lease was reassigned is dropped", "[scheduler]") {
    SchedulerConfig cfg = Farm::Config();
    cfg.lease_s = 2;
    Farm f(cfg);
    f.SubmitCount(30);
    auto a = f.Join("A"), b = f.Join("B");
    const auto a_its = a.assigned;
    const Packet late = f.FlushPacket(a, a_its);
    // A keeps answering heartbeats but its render loop hangs: the lease expires, while B
    // keeps rendering and is handed A's iterations.
    for (int step = 0; step < 6; ++step) {
        f.now += 0.5;
        f.Beat(a);
        f.RenderAndFlush(b, 2);
        f.sched.Tick(f.now);
        f.Pump(a);
        f.Pump(b);
    }
    CHECK(a.HasRefusal(msg::RefusalCode::kSessionEnded));
    REQUIRE(f.sched.HasJob());
    f.sched.OnPacket(late, f.now);  // A's late flush
    f.Pump(a);
    CHECK(a.HasRefusal(msg::RefusalCode::kUnknownSession));
    for (int round = 0; round < 40 && f.sched.HasJob(); ++round) f.RenderAndFlush(b, 2);
    const auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CheckExact(*o, 30);
    CHECK(o->flushes_dropped == 1);
    CHECK(o->workers[0].iterations_lost == 2);
}

TEST_CASE("a duplicate flush is dropped whole", "[scheduler]") {
    Farm f;
    f.SubmitCount(4);
    auto a = f.Join("A", 2);
    const auto its = a.assigned;
    const Packet p = f.FlushPacket(a, its);
    f.sched.OnPacket(p, f.now);
    f.sched.OnPacket(p, f.now);  // delivered twice
    f.Pump(a);
    size_t acks = 0, accepted = 0;
    for (const auto& b : a.inbox)
        if (const auto* ack = std::get_if<msg::FlushAck>(&b)) {
            ++acks;
            accepted += ack->accepted;
        }
    CHECK(acks == 2);
    CHECK(accepted == 1);
    CHECK(f.sched.done_count() == 2);
    a.assigned.erase(a.assigned.begin(), a.assigned.begin() + 2);
    for (int round = 0; round < 20 && f.sched.HasJob(); ++round) f.RenderAndFlush(a, 2);
    const auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CheckExact(*o, 4);
    CHECK(o->flushes_dropped == 1);
}

TEST_CASE("a worker reconnecting with the same identity starts a new session", "[scheduler]") {
    Farm f;
    f.SubmitCount(5);
    auto a = f.Join("A");
    const uint64_t old_session = a.session;
    const Packet stale = f.FlushPacket(a, a.assigned);
    a.assigned.clear();
    auto a2 = f.Join("A");  // same routing id, a fresh Hello
    CHECK(a2.session != old_session);
    CHECK(a2.assigned == std::vector<uint64_t>{0, 1});  // the old leases, handed out again
    f.sched.OnPacket(stale, f.now);
    CHECK(f.sched.done_count() == 0);
    for (int round = 0; round < 20 && f.sched.HasJob(); ++round) f.RenderAndFlush(a2, 1);
    const auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CheckExact(*o, 5);
    REQUIRE(o->workers.size() == 1);
    CHECK(o->workers[0].iterations_lost == 2);
}

TEST_CASE("credits are never exceeded", "[scheduler]") {
    Farm f;
    f.SubmitCount(200);
    auto a = f.Join("A", 1), b = f.Join("B", 2), c = f.Join("C", 5);
    std::mt19937 rng(5);
    std::vector<Farm::Worker*> ws{&a, &b, &c};
    const std::vector<size_t> cap{1, 2, 2};  // min(config credits, Hello's)
    std::vector<std::vector<uint64_t>> rendered(3);
    for (int step = 0; step < 5000 && f.sched.HasJob(); ++step) {
        const size_t k = rng() % 3;
        Farm::Worker& w = *ws[k];
        CHECK(w.assigned.size() <= cap[k]);
        if (!w.assigned.empty() && rng() % 2) {
            const uint64_t i = w.assigned.front();
            w.assigned.erase(w.assigned.begin());
            f.Send(w, msg::Rendered{f.job_id, i, 0.01});
            rendered[k].push_back(i);
            f.Pump(w);
        } else if (!rendered[k].empty()) {
            f.sched.OnPacket(f.FlushPacket(w, rendered[k]), f.now);
            rendered[k].clear();
            f.Pump(w);
        }
    }
    const auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CheckExact(*o, 200);
}

TEST_CASE("garbage, wrong-size films and forged flushes change nothing", "[scheduler]") {
    Farm f;
    f.SubmitCount(6);
    auto a = f.Join("A");
    // Garbage bytes from a stranger, a frame on a heartbeat, a flush from an unknown session.
    f.sched.OnPacket(Packet{"rogue", "\x01\x02garbage", "", false}, f.now);
    f.sched.OnPacket(MakePacket("rogue", 0, msg::Heartbeat{}, "xx", true), f.now);
    Farm::Worker rogue{"rogue"};
    rogue.session = a.session;  // a stolen session id from another identity
    f.sched.OnPacket(f.FlushPacket(rogue, {0, 1}), f.now);
    // A rogue with its own session claiming A's iterations: dropped, A's leases untouched.
    auto r = f.Join("rogue2", 1);
    f.sched.OnPacket(f.FlushPacket(r, a.assigned), f.now);
    CHECK(f.sched.done_count() == 0);
    // A wrong-size frame from a real session ends that session; its leases are redone.
    Packet bad = f.FlushPacket(r, r.assigned);
    bad.frame.resize(bad.frame.size() - 16);
    f.sched.OnPacket(bad, f.now);
    CHECK(f.sched.sessions() == 1);
    for (int round = 0; round < 20 && f.sched.HasJob(); ++round) f.RenderAndFlush(a, 2);
    const auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CheckExact(*o, 6);
    CHECK(o->messages_dropped >= 3);
}

TEST_CASE("a stop request drains the workers and keeps every summed iteration", "[scheduler]") {
    Farm f;
    JobPlan p;
    p.job.scene_path = "/s.json";
    p.job.settings.width = kW;
    p.job.settings.height = kH;
    p.time_budget_s = 1000;
    f.sched.Submit(p, f.now);
    auto a = f.Join("A");
    f.RenderAndFlush(a, 2);
    f.RenderAndFlush(a, 1);
    f.sched.RequestStop(f.now);
    f.Pump(a);
    CHECK(a.Count(9) == 1);  // Drain
    // The worker finishes the iteration in hand and sends it as its final flush.
    const uint64_t last = a.assigned.front();
    f.sched.OnPacket(f.FlushPacket(a, {last}, true), f.now);
    REQUIRE_FALSE(f.sched.HasJob());
    const auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CHECK(o->interrupted);
    CHECK(o->film.iterations() == 4);
}

TEST_CASE("the time budget stops the job and a bad job fails it", "[scheduler]") {
    Farm f;
    JobPlan p;
    p.job.scene_path = "/s.json";
    p.job.settings.width = kW;
    p.job.settings.height = kH;
    p.time_budget_s = 2;
    f.sched.Submit(p, f.now);
    auto a = f.Join("A");
    f.RenderAndFlush(a, 1);
    f.Advance(2.5, {&a});
    CHECK(a.Count(9) == 1);  // Drain
    f.sched.OnPacket(f.FlushPacket(a, {}, true), f.now);
    auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CHECK_FALSE(o->interrupted);
    CHECK(o->film.iterations() == 1);

    f.SubmitCount(3);
    auto b = f.Join("B");
    (void)b;
    f.Send(a, msg::Refusal{msg::RefusalCode::kBadJob, "--algo vcm: not implemented", f.job_id});
    o = f.sched.TakeOutcome();
    REQUIRE(o);
    CHECK(o->error.find("not implemented") != std::string::npos);
}

TEST_CASE("a worker with a different scene file sits the job out", "[scheduler]") {
    Farm f;
    f.SubmitCount(4);
    Farm::Worker a{std::string("A")};
    msg::Hello h;
    h.worker_name = a.peer;
    h.device.threads = 1;
    f.sched.OnPacket(MakePacket(a.peer, 0, h), f.now);
    f.Pump(a);
    f.Send(a, msg::Refusal{msg::RefusalCode::kHashMismatch, "hash differs", f.job_id});
    CHECK(f.sched.HasJob());  // not a failure of the job
    auto b = f.Join("B");
    for (int round = 0; round < 20 && f.sched.HasJob(); ++round) f.RenderAndFlush(b, 2);
    f.Pump(a);
    CHECK(a.assigned.empty());
    const auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CheckExact(*o, 4);
    CHECK(o->workers[0].refusal == "hash differs");
}
