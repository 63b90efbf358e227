// The scheduler's hard cases on the fake transport and a fake clock: a worker that dies
// mid-lease, a late flush after its lease was reassigned, a duplicate flush, a worker
// saying Hello again from the same identity, credits, rogue messages, and stop rules. In
// every case each iteration is counted exactly once and the sum is bit-identical to the
// clean one.
#include <catch2/catch.hpp>
#include <random>

#include "coordinator/scheduler.h"
#include "scheduler_harness.h"
#include "tests/common/fake_transport.h"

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

TEST_CASE("a worker reconnecting with the same identity starts a new session",
          "[scheduler]") {
    Farm f;
    f.SubmitCount(5);
    auto a = f.Join("A");
    const uint64_t old_session = a.session;
    const Packet stale = f.FlushPacket(a, a.assigned);
    a.assigned.clear();
    auto a2 = f.Join("A");  // same routing id, a fresh Hello
    CHECK(a2.session != old_session);
    CHECK(a2.assigned ==
          std::vector<uint64_t>{0, 1});  // the old leases, handed out again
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
    // Garbage bytes from a stranger, a frame on a heartbeat, a flush from an unknown
    // session.
    f.sched.OnPacket(Packet{"rogue", "\x01\x02garbage", "", false}, f.now);
    f.sched.OnPacket(MakePacket("rogue", 0, msg::Heartbeat{}, "xx", true), f.now);
    Farm::Worker rogue{"rogue"};
    rogue.session = a.session;  // a stolen session id from another identity
    f.sched.OnPacket(f.FlushPacket(rogue, {0, 1}), f.now);
    // A rogue with its own session claiming A's iterations: dropped, A's leases
    // untouched.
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

TEST_CASE("a stop request drains the workers and keeps every summed iteration",
          "[scheduler]") {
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

TEST_CASE("the time budget stops the job", "[scheduler]") {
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

namespace {
// A worker that says Hello and refuses the job it is offered.
Farm::Worker JoinAndRefuse(Farm& f, const std::string& name, msg::RefusalCode code,
                           const std::string& why) {
    Farm::Worker w{name};
    msg::Hello h;
    h.worker_name = name;
    h.device.threads = 1;
    f.sched.OnPacket(MakePacket(w.peer, 0, h), f.now);
    f.Pump(w);
    f.Send(w, msg::Refusal{code, why, f.job_id});
    f.Pump(w);
    return w;
}

// A client's Submit of `iterations` at w x h, handed to the scheduler, and its answers
// pumped into the client's inbox.
void SubmitAs(Farm& f, Farm::Worker& client, uint64_t iterations, int w = kW,
              int h = kH) {
    msg::Submit sub;
    sub.job.scene_path = "/s.json";
    sub.job.settings.width = w;
    sub.job.settings.height = h;
    sub.iterations = iterations;
    f.sched.OnPacket(MakePacket(client.peer, 0, sub), f.now);
    f.Pump(client);
}

const msg::Result* ResultIn(const Farm::Worker& w) {
    for (const auto& b : w.inbox)
        if (const auto* r = std::get_if<msg::Result>(&b)) return r;
    return nullptr;
}
}  // namespace

TEST_CASE("a job that every worker refuses fails after --refused-s; the next job runs",
          "[scheduler][refusal]") {
    SchedulerConfig cfg = Farm::Config();
    cfg.refused_timeout_s = 5;
    Farm f(cfg);
    Farm::Worker client{std::string("client")};
    JobPlan p;
    p.job.scene_path = "/s.json";
    p.job.scene_hash = 0;  // what a fuzzed Submit may carry: no worker's file matches it
    p.job.settings.width = kW;
    p.job.settings.height = kH;
    p.iterations = 3;
    p.client = client.peer;
    f.sched.Submit(p, f.now);
    f.SubmitCount(4);  // queued behind it
    auto a = JoinAndRefuse(f, "A", msg::RefusalCode::kHashMismatch, "hash 0 differs");
    auto b =
        JoinAndRefuse(f, "B", msg::RefusalCode::kCannotLoad, "mesh.obj: no such file");
    f.Advance(4, {&a, &b});
    CHECK(f.sched.HasJob());  // within --refused-s, another worker may still come
    CHECK_FALSE(f.sched.TakeOutcome());
    f.Advance(1.5, {&a, &b});
    auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CHECK(o->error.find("no worker can take job 1") != std::string::npos);
    CHECK(o->error.find("worker A: hash 0 differs") != std::string::npos);
    CHECK(o->error.find("worker B: mesh.obj: no such file") != std::string::npos);
    f.Pump(client);
    const msg::Result* r = ResultIn(client);
    REQUIRE(r);
    CHECK(r->error == o->error);
    // The next job is offered to the same workers, and runs.
    f.Pump(a);
    f.Send(a, msg::JobReady{f.job_id, 0.1});
    f.Pump(a);
    for (int round = 0; round < 20 && f.sched.HasJob(); ++round) f.RenderAndFlush(a, 2);
    o = f.sched.TakeOutcome();
    REQUIRE(o);
    CheckExact(*o, 4);
}

TEST_CASE("a worker that joins before --refused-s runs out takes the job",
          "[scheduler][refusal]") {
    SchedulerConfig cfg = Farm::Config();
    cfg.refused_timeout_s = 5;
    Farm f(cfg);
    f.SubmitCount(3);
    auto a = JoinAndRefuse(f, "A", msg::RefusalCode::kCannotLoad, "out of memory");
    f.Advance(4, {&a});
    auto b = f.Join("B");
    f.Advance(3, {&a, &b});  // past the first refusal's --refused-s: B is taking it
    for (int round = 0; round < 20 && f.sched.HasJob(); ++round) f.RenderAndFlush(b, 2);
    const auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CheckExact(*o, 3);
}

TEST_CASE("a worker that lacks the job's assets sits it out while another renders it",
          "[scheduler][refusal]") {
    Farm f;
    f.SubmitCount(6);
    auto b = f.Join("B");
    f.RenderAndFlush(b, 1);
    // A arrives later and cannot load the scene (a mesh missing on its machine): a
    // refusal of a BAD_JOB or CANNOT_LOAD kind no longer fails a job that B is rendering.
    auto a = JoinAndRefuse(f, "A", msg::RefusalCode::kBadJob, "chair.obj: no such file");
    CHECK(f.sched.HasJob());
    for (int round = 0; round < 20 && f.sched.HasJob(); ++round) f.RenderAndFlush(b, 2);
    f.Pump(a);
    CHECK(a.assigned.empty());
    const auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CheckExact(*o, 6);
    REQUIRE(o->workers.size() == 2);
    CHECK(o->workers[1].refusal == "chair.obj: no such file");
}

TEST_CASE("the embedded farm's job fails at once when each of its workers refused",
          "[scheduler][refusal]") {
    SchedulerConfig cfg = Farm::Config();
    cfg.expected_workers = 2;
    Farm f(cfg);
    f.SubmitCount(3);
    auto a =
        JoinAndRefuse(f, "A", msg::RefusalCode::kBadJob, "scene.json:3: unknown key");
    CHECK(f.sched.HasJob());
    auto b =
        JoinAndRefuse(f, "B", msg::RefusalCode::kBadJob, "scene.json:3: unknown key");
    const auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CHECK(o->error.find("scene.json:3: unknown key") != std::string::npos);
}

TEST_CASE("a job larger than the coordinator's memory budget is refused at Submit",
          "[scheduler][memory]") {
    SchedulerConfig cfg = Farm::Config();
    cfg.memory_budget_bytes = uint64_t(1) << 20;
    Farm f(cfg);
    Farm::Worker client{std::string("client")};
    SubmitAs(f, client, 4, 1024, 768);  // 1024 x 768 x 120 B > 1 MiB
    CHECK_FALSE(f.sched.HasJob());
    REQUIRE(client.HasRefusal(msg::RefusalCode::kBadJob));
    const auto& r = std::get<msg::Refusal>(client.inbox.front());
    CHECK(r.reason.find("1024x768") != std::string::npos);
    CHECK(r.reason.find("94371840 bytes") != std::string::npos);  // 1024*768*120
    CHECK(r.reason.find("1048576 bytes") != std::string::npos);
    // The coordinator goes on: a job that fits runs.
    f.SubmitCount(2);
    auto a = f.Join("A");
    f.RenderAndFlush(a, 2);
    const auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CheckExact(*o, 2);
}

TEST_CASE(
    "a second worker with a live worker's name is refused; its own process comes back",
    "[scheduler][identity]") {
    Farm f;
    f.SubmitCount(4);
    Farm::Worker a{std::string("A#1")};
    msg::Hello h;
    h.worker_name = "node1";
    h.pid = 100;
    h.device.host = "h1";
    h.device.threads = 1;
    f.sched.OnPacket(MakePacket(a.peer, 0, h), f.now);
    f.Pump(a);
    f.Send(a, msg::JobReady{f.job_id, 0.1});
    f.Pump(a);
    REQUIRE(a.assigned.size() == 2);
    // Another process calls itself node1: refused, and A keeps its session and leases.
    Farm::Worker imp{std::string("A#2")};
    msg::Hello h2 = h;
    h2.pid = 200;
    f.sched.OnPacket(MakePacket(imp.peer, 0, h2), f.now);
    f.Pump(imp);
    CHECK(imp.HasRefusal(msg::RefusalCode::kNameInUse));
    CHECK(imp.session == 0);
    CHECK(f.sched.sessions() == 1);
    f.RenderAndFlush(a, 2);
    CHECK(f.sched.done_count() == 2);
    // The same process (host and pid) on a new connection replaces its old session.
    Farm::Worker back{std::string("A#3")};
    f.sched.OnPacket(MakePacket(back.peer, 0, h), f.now);
    f.Pump(back);
    CHECK(back.session != 0);
    CHECK(f.sched.sessions() == 1);
}

TEST_CASE(
    "an iteration queued behind another gets its full lease once that one is rendered",
    "[scheduler][timers]") {
    SchedulerConfig cfg = Farm::Config();
    cfg.lease_s = 4;
    Farm f(cfg);
    f.SubmitCount(2);
    auto a = f.Join("A");
    REQUIRE(a.assigned == std::vector<uint64_t>{0, 1});
    // Iteration 0 takes 3 s, iteration 1 another 3 s: each within its 4 s lease, but the
    // second ends 6 s after both were handed out.
    f.Advance(3, {&a});
    f.Send(a, msg::Rendered{f.job_id, 0, 3});
    f.Advance(3, {&a});
    f.Send(a, msg::Rendered{f.job_id, 1, 3});
    CHECK_FALSE(a.HasRefusal(msg::RefusalCode::kSessionEnded));
    f.sched.OnPacket(f.FlushPacket(a, {0, 1}), f.now);
    const auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    CheckExact(*o, 2);
    CHECK(o->iterations_requeued == 0);
}

TEST_CASE("clients hear from the coordinator every second whatever the heartbeat",
          "[scheduler][timers]") {
    SchedulerConfig cfg = Farm::Config();
    cfg.heartbeat_s = 120;  // workers' interval: longer than submit's --wait-s
    Farm f(cfg);
    Farm::Worker client{std::string("client")};
    SubmitAs(f, client, 4);
    client.inbox.clear();
    for (int k = 0; k < 10; ++k) {
        f.now += 0.5;
        f.sched.Tick(f.now);
    }
    f.Pump(client);
    // Progress of its job (index 22 in msg::Body), else Heartbeat (8): one a second.
    CHECK(client.Count(8) + client.Count(22) >= 4);
    CHECK(client.Count(22) >= 4);
}

TEST_CASE(
    "shutdown: the running job keeps its sums, queued clients hear they were not run",
    "[scheduler][signal]") {
    Farm f;
    Farm::Worker c1{std::string("c1")}, c2{std::string("c2")};
    for (auto* c : {&c1, &c2}) {
        SubmitAs(f, *c, 100);
    }
    auto a = f.Join("A");
    f.RenderAndFlush(a, 2);
    f.sched.Shutdown(f.now, "the coordinator was stopped by SIGINT");
    f.Pump(c2);
    const msg::Result* r2 = ResultIn(c2);
    REQUIRE(r2);
    CHECK(r2->error == "job 2 was not run: the coordinator was stopped by SIGINT");
    f.Pump(a);
    CHECK(a.Count(9) == 1);  // Drain
    f.sched.OnPacket(f.FlushPacket(a, {}, true), f.now);
    CHECK_FALSE(f.sched.HasJob());  // and job 2 did not start
    f.Pump(c1);
    const msg::Result* r1 = ResultIn(c1);
    REQUIRE(r1);
    CHECK(r1->error.empty());
    CHECK(r1->interrupted);
    CHECK(r1->iterations == 2);
    // A new Submit is refused while shutting down.
    Farm::Worker c3{std::string("c3")};
    SubmitAs(f, c3, 1);
    CHECK(c3.HasRefusal(msg::RefusalCode::kBadJob));
}

TEST_CASE("a job stopped before any iteration finished tells its client so",
          "[scheduler][signal]") {
    Farm f;
    Farm::Worker c{std::string("c")};
    SubmitAs(f, c, 10);
    f.sched.RequestStop(f.now);
    f.Pump(c);
    const msg::Result* r = ResultIn(c);
    REQUIRE(r);
    CHECK(r->iterations == 0);
    CHECK(r->error ==
          "the job was stopped before any iteration finished: nothing to write");
}
