// The worker session's cases on the fake transport, a fake device and a fake clock: the
// liveness protocol (heartbeats on time, a silent coordinator, back-off doubling to its
// cap), refusals of an older session, a session the coordinator ended (its lease
// expired), credits, flushes, Drain, and a clean stop. Each checks the exact messages the
// worker sends and the exact requests its device gets.
#include <catch2/catch.hpp>

#include "session_harness.h"

using namespace lumenfarm;
using test::Lines;
using test::Rig;
using test::TestJob;
using Code = msg::RefusalCode;

TEST_CASE("Hello first, then a Heartbeat whenever nothing was sent for one interval",
          "[session][liveness]") {
    Rig r;
    CHECK(r.Sent() == Lines{"Hello w @0"});
    r.Welcome(7, 200);
    r.Advance(195);
    CHECK(r.Sent().empty());
    CHECK(r.session->NextDeadline() == Approx(100.2));
    r.Advance(10);
    CHECK(r.Sent() == Lines{"Heartbeat @7"});
    // The coordinator keeps talking; the worker beats every 200 ms all the same, also
    // while an iteration renders for a whole second.
    r.Deliver(TestJob(1));
    r.Loaded();
    r.Deliver(msg::Assign{1, {0}});
    CHECK(r.Sent() == Lines{"JobReady 1 @7"});
    CHECK(r.dev.Log() == Lines{"load 1", "render 0"});
    for (int k = 0; k < 5; ++k) {
        r.Advance(100);
        r.Deliver(msg::Heartbeat{});
        r.Advance(100);
    }
    r.Advance(10);
    CHECK(r.Sent() == Lines(5, "Heartbeat @7"));
    // Anything sent counts: right after the Rendered, no heartbeat for an interval.
    r.Rendered();
    r.Advance(150);
    CHECK(r.Sent() == Lines{"Rendered 1 0 @7"});
    CHECK(r.reconnects == 0);
}

TEST_CASE(
    "a silent coordinator: after liveness missed heartbeats the worker drops its work, "
    "reconnects and says Hello afresh after the back-off",
    "[session][liveness]") {
    Rig r;
    r.JoinAndLoad(7, TestJob(1), 200);
    r.Deliver(msg::Assign{1, {0, 1}});
    CHECK(r.dev.Log() == Lines{"render 0"});
    r.Advance(50);
    r.Deliver(msg::Heartbeat{});  // heard last at +50 ms: dead after +650 ms
    r.Advance(590);
    CHECK(r.reconnects == 0);
    CHECK(r.Sent() == Lines{"Heartbeat @7", "Heartbeat @7", "Heartbeat @7"});
    r.Advance(20);
    CHECK(r.reconnects == 1);
    CHECK(r.dev.Log() == Lines{"drop"});
    CHECK(r.session->session_id() == 0);
    // During the back-off (1 s) nothing is sent, whatever arrives is ignored, and the
    // iteration that was in hand is never reported.
    r.Deliver(msg::Assign{1, {2}});
    r.Rendered();
    r.Advance(980);
    CHECK(r.Sent().empty());
    CHECK(r.dev.Log().empty());
    r.Advance(20);
    CHECK(r.Sent() == Lines{"Hello w @0"});
    // The fresh session starts from nothing: a Job is loaded again, nothing old is sent.
    r.Welcome(8, 200);
    r.Deliver(TestJob(1));
    r.Loaded();
    CHECK(r.Sent() == Lines{"JobReady 1 @8"});
    CHECK(r.dev.Log() == Lines{"load 1"});
    CHECK(r.reconnects == 1);
}

TEST_CASE("the reconnect back-off doubles up to its cap and starts again after a Welcome",
          "[session][liveness]") {
    WorkerSessionConfig cfg = test::Config();
    cfg.backoff_max_s = 4;
    Rig r(cfg);
    // The coordinator never answers: dead 3 s after the Hello (the default 1 s heartbeat,
    // 3 missed), then the back-off before the next Hello: 1, 2, 4, 4 s.
    std::vector<double> hellos = {r.now()};
    r.Sent();
    while (hellos.size() < 5 && r.ms < 200000) {
        r.Advance(1);
        for (const std::string& line : r.Sent())
            if (line.rfind("Hello", 0) == 0) hellos.push_back(r.now());
    }
    REQUIRE(hellos.size() == 5);
    CHECK(hellos[1] - hellos[0] == Approx(3 + 1).margin(0.005));
    CHECK(hellos[2] - hellos[1] == Approx(3 + 2).margin(0.005));
    CHECK(hellos[3] - hellos[2] == Approx(3 + 4).margin(0.005));
    CHECK(hellos[4] - hellos[3] == Approx(3 + 4).margin(0.005));
    CHECK(r.reconnects == 4);
    // A Welcome: the next silence backs off 1 s again.
    r.Welcome(9);
    CHECK(r.session->backoff_s() == 1);
    const double welcomed = r.now();
    while (r.reconnects == 4 && r.ms < 300000) r.Advance(1);
    const double silent = r.now();
    CHECK(silent - welcomed == Approx(3).margin(0.005));
    r.Sent();
    r.Advance(990);
    CHECK(r.Sent().empty());
    r.Advance(20);
    CHECK(r.Sent() == Lines{"Hello w @0"});
}

TEST_CASE("NAME_IN_USE: Hello again after the back-off on the same connection",
          "[session][liveness]") {
    Rig r;
    r.Sent();
    r.Deliver(msg::Refusal{Code::kNameInUse, "name w in use"});
    r.Advance(990);
    CHECK(r.Sent().empty());
    r.Advance(20);
    CHECK(r.Sent() == Lines{"Hello w @0"});
    r.Deliver(msg::Refusal{Code::kNameInUse, "name w in use"});
    r.Advance(1980);
    CHECK(r.Sent().empty());
    r.Advance(20);
    CHECK(r.Sent() == Lines{"Hello w @0"});
    CHECK(r.reconnects == 0);
    // Once joined, a late NAME_IN_USE (of the earlier Hello) is old news.
    r.Welcome(3);
    r.Deliver(msg::Refusal{Code::kNameInUse, "name w in use"});
    r.Advance(500);
    CHECK(r.Sent().empty());
    CHECK(r.session->session_id() == 3);
}

TEST_CASE("a refusal of an older session, or of no session, is ignored",
          "[session][refusal]") {
    Rig r;
    r.JoinAndLoad(7, TestJob(1));
    r.Deliver(msg::Assign{1, {4}});
    CHECK(r.dev.Log() == Lines{"render 4"});
    // Still in flight from the session before this one, or sent before any Welcome.
    r.Deliver(msg::Refusal{Code::kSessionEnded, "lease expired", 1}, 6);
    r.Deliver(msg::Refusal{Code::kUnknownSession, "unknown session"}, 0);
    // Not about the session at all: logged only.
    r.Deliver(msg::Refusal{Code::kWrongJob, "job 9 is not running", 9}, 7);
    CHECK(r.Sent().empty());
    CHECK(r.dev.Log().empty());
    CHECK(r.session->session_id() == 7);
    r.Rendered();
    CHECK(r.Sent() == Lines{"Rendered 1 4 @7"});
    // The current session's refusal resets it.
    r.Deliver(msg::Refusal{Code::kUnknownSession, "unknown session"}, 7);
    CHECK(r.Sent() == Lines{"Hello w @0"});
    CHECK(r.dev.Log() == Lines{"drop"});
}

TEST_CASE(
    "the coordinator took the iterations back (lease expired): the one in hand is "
    "never sent, the worker joins afresh",
    "[session][refusal]") {
    Rig r;
    r.JoinAndLoad(7, TestJob(1));
    r.Deliver(msg::Assign{1, {0, 1}});
    CHECK(r.dev.Log() == Lines{"render 0"});
    r.Deliver(msg::Refusal{Code::kSessionEnded, "lease of iteration 0 expired", 1}, 7);
    CHECK(r.Sent() == Lines{"Hello w @0"});
    CHECK(r.dev.Log() == Lines{"drop"});
    // The iteration finishes after all: no Rendered, no flush, and iteration 1 is not
    // started; an Assign for the job it no longer has is ignored.
    r.Rendered();
    r.Deliver(msg::Assign{1, {2}});
    r.Advance(1500);
    CHECK(r.dev.Log().empty());
    CHECK(r.Sent() == Lines{"Heartbeat @0"});
    r.Welcome(8);
    r.Deliver(TestJob(1));
    r.Loaded();
    r.Deliver(msg::Assign{1, {0}});
    CHECK(r.Sent() == Lines{"JobReady 1 @8"});
    CHECK(r.dev.Log() == Lines{"load 1", "render 0"});
}

TEST_CASE(
    "credits: one iteration on the device at a time, each reported as rendered; one "
    "flush in flight until its FlushAck",
    "[session][credits]") {
    Rig r;
    r.JoinAndLoad(7, TestJob(1, 1000));
    r.Deliver(msg::Assign{1, {0, 1}});
    CHECK(r.dev.Log() == Lines{"render 0"});
    r.Advance(300);
    r.Rendered();
    CHECK(r.dev.Log() == Lines{"render 1"});
    r.Deliver(msg::Assign{1, {2}});  // the credit Rendered returned
    r.Advance(300);
    r.Rendered();
    r.Advance(300);
    r.Rendered();
    CHECK(r.dev.Log() == Lines{"render 2"});
    CHECK(r.Sent() == Lines{"Rendered 1 0 @7", "Rendered 1 1 @7", "Rendered 1 2 @7"});
    // Nothing assigned for 50 ms (the flush interval is not yet up): a flush.
    r.Advance(45);
    CHECK(r.dev.Log().empty());
    r.Advance(10);
    CHECK(r.dev.Log() == Lines{"flush"});
    r.Packed();
    CHECK(r.Sent() == Lines{"Flush 1 [0,1,2] +frame @7"});
    // Without the FlushAck no second flush, however long it waits.
    r.Deliver(msg::Assign{1, {3}});
    r.Rendered();
    for (int k = 0; k < 5; ++k) {
        r.Advance(500);
        r.Deliver(msg::Heartbeat{});
    }
    CHECK(r.dev.Log() == Lines{"render 3"});
    r.Deliver(msg::FlushAck{1, true});
    CHECK(r.dev.Log() == Lines{"flush"});
    r.Packed();
    CHECK(r.Sent() == Lines{"Rendered 1 3 @7", "Heartbeat @7", "Heartbeat @7",
                            "Flush 1 [3] +frame @7"});
    CHECK(r.dev.most_in_hand == 1);
}

TEST_CASE("a due flush goes before the next assigned iteration", "[session][credits]") {
    Rig r;
    r.JoinAndLoad(7, TestJob(1, 200));
    r.Deliver(msg::Assign{1, {0, 1}});
    r.Advance(250);
    r.Rendered();  // the flush interval has passed, iteration 1 waits
    CHECK(r.dev.Log() == Lines{"render 0", "flush"});
    r.Packed();
    CHECK(r.dev.Log() == Lines{"render 1"});
    CHECK(r.Sent() == Lines{"Rendered 1 0 @7", "Flush 1 [0] +frame @7"});
}

TEST_CASE(
    "Drain: the iteration in hand is finished and flushed as final, the rest not "
    "started",
    "[session][drain]") {
    Rig r;
    r.JoinAndLoad(7, TestJob(1));
    r.Deliver(msg::Assign{1, {0, 1}});
    r.Deliver(msg::Drain{2});  // another job's: ignored
    r.Deliver(msg::Drain{1});
    r.Rendered();
    CHECK(r.dev.Log() == Lines{"render 0", "flush"});
    r.Packed();
    CHECK(r.Sent() == Lines{"Rendered 1 0 @7", "Flush 1 [0] final +frame @7"});
    r.Advance(500);
    CHECK(r.dev.Log().empty());
    // Drained before anything was rendered: a final flush of the statistics only.
    Rig q;
    q.JoinAndLoad(7, TestJob(1));
    q.Deliver(msg::Drain{1});
    CHECK(q.dev.Log() == Lines{"flush (stats only)"});
    q.Packed();
    CHECK(q.Sent() == Lines{"Flush 1 [] final @7"});
}

TEST_CASE("stop: the iteration in hand is finished and flushed, then a clean Bye",
          "[session][stop]") {
    Rig r;
    r.JoinAndLoad(7, TestJob(1));
    r.Deliver(msg::Assign{1, {0, 1}});
    r.Deliver(msg::Assign{1, {2}});
    r.Stop();
    r.Deliver(TestJob(2));  // no new job while stopping
    r.Advance(500);
    CHECK_FALSE(r.session->finished());
    CHECK(r.dev.Log() == Lines{"render 0"});
    r.Rendered();
    CHECK(r.dev.Log() == Lines{"flush"});
    CHECK_FALSE(r.session->finished());
    r.Packed();
    CHECK(r.session->finished());
    CHECK(r.Sent() == Lines{"Rendered 1 0 @7", "Flush 1 [0] final +frame @7", "Bye @7"});
    REQUIRE(r.packets.size() >= 2);
    CHECK(r.packets[r.packets.size() - 2].frame_bytes() == "PIXELS");  // the device's own
    r.Advance(1000);
    CHECK(r.Sent().empty());
}

TEST_CASE(
    "stop: a flush in flight is acknowledged first; no job means Bye at once; an "
    "iteration that never ends is waited for only until the stop timeout",
    "[session][stop]") {
    {
        Rig r;
        r.JoinAndLoad(7, TestJob(1));
        r.Deliver(msg::Assign{1, {0}});
        r.Rendered();
        r.Advance(60);
        r.Packed();
        CHECK(r.Sent() == Lines{"Rendered 1 0 @7", "Flush 1 [0] +frame @7"});
        r.Stop();
        CHECK(r.dev.Log() == Lines{"render 0", "flush"});
        r.Advance(500);
        CHECK(r.Sent().empty());
        r.Deliver(msg::FlushAck{1, true});
        CHECK(r.dev.Log() == Lines{"flush (stats only)"});
        r.Packed();
        CHECK(r.Sent() == Lines{"Flush 1 [] final @7", "Bye @7"});
        CHECK(r.session->finished());
    }
    {
        Rig r;
        r.Welcome(7);
        r.Sent();
        r.Stop();
        CHECK(r.session->finished());
        CHECK(r.Sent() == Lines{"Bye @7"});
    }
    {
        WorkerSessionConfig cfg = test::Config();
        cfg.stop_timeout_s = 2.5;
        Rig r(cfg);
        r.JoinAndLoad(7, TestJob(1));
        r.Deliver(msg::Assign{1, {0}});
        r.Stop();
        for (int k = 0; k < 5; ++k) {
            r.Advance(490);
            r.Deliver(msg::Heartbeat{});
        }
        CHECK_FALSE(r.session->finished());
        r.Advance(100);
        CHECK(r.session->finished());
        CHECK(r.Sent() == Lines{"Heartbeat @7", "Heartbeat @7", "Bye @7"});
    }
}

TEST_CASE("JobEnd drops the job; with shutdown the worker says Bye and ends",
          "[session][job]") {
    Rig r;
    r.JoinAndLoad(7, TestJob(1));
    r.Deliver(msg::Assign{1, {0}});
    r.Deliver(msg::JobEnd{1, false});
    CHECK(r.dev.Log() == Lines{"render 0", "drop"});
    r.Rendered();  // of the ended job: not sent
    r.Deliver(msg::Assign{1, {1}});
    CHECK(r.dev.Log().empty());
    CHECK(r.Sent().empty());
    r.Deliver(msg::JobEnd{1, true});
    CHECK(r.session->finished());
    CHECK(r.Sent() == Lines{"Bye @7"});
}

TEST_CASE("a job the device cannot load is refused with its reason and sat out",
          "[session][job]") {
    Rig r;
    r.Welcome(7);
    r.Deliver(TestJob(3));
    r.Answer(device::Refused{Code::kHashMismatch, "/scene.json: content hash differs"});
    r.Deliver(msg::Assign{3, {0}});
    CHECK(r.dev.Log() == Lines{"load 3"});
    CHECK(r.Sent() ==
          Lines{"Hello w @0", "Refusal 5 3 /scene.json: content hash differs @7"});
    // Nothing to flush: a stop says Bye at once.
    r.Stop();
    CHECK(r.Sent() == Lines{"Bye @7"});
}

TEST_CASE("an iteration that fails: CANNOT_LOAD with the iteration, the job sat out",
          "[session][job]") {
    Rig r;
    r.JoinAndLoad(7, TestJob(1));
    r.Deliver(msg::Assign{1, {0, 1}});
    r.Rendered();
    r.Answer(device::IterationFailed{1, "out of memory"});
    CHECK(r.dev.Log() == Lines{"render 0", "render 1", "drop"});
    r.Advance(2500);
    CHECK(r.dev.Log().empty());
    CHECK(r.Sent() == Lines{"Rendered 1 0 @7",
                            "Refusal 10 1 iteration 1: out of memory @7", "Heartbeat @7",
                            "Heartbeat @7"});
}

TEST_CASE("an iteration with NaN: the unflushed work is void and the job loaded again",
          "[session][job]") {
    Rig r;
    r.JoinAndLoad(7, TestJob(1));
    r.Deliver(msg::Assign{1, {0, 1, 2}});
    r.Rendered();
    r.Answer(device::NotFinite{1});
    CHECK(r.dev.Log() == Lines{"render 0", "render 1", "load 1"});
    r.Loaded();
    r.Rendered();
    r.Advance(60);
    r.Packed();
    CHECK(r.dev.Log() == Lines{"render 2", "flush"});
    CHECK(r.Sent() == Lines{"Rendered 1 0 @7", "JobReady 1 @7", "Rendered 1 2 @7",
                            "Flush 1 [2] +frame @7"});
}

TEST_CASE("a new Job replaces the old one; the old one's answers are never sent",
          "[session][job]") {
    Rig r;
    r.JoinAndLoad(7, TestJob(1));
    r.Deliver(msg::Assign{1, {0}});
    r.Deliver(TestJob(2));
    CHECK(r.dev.Log() == Lines{"render 0", "load 2"});
    r.Rendered();  // job 1's
    r.Loaded();
    r.Deliver(msg::Assign{1, {5}});  // job 1's: ignored
    r.Deliver(msg::Assign{2, {6}});
    CHECK(r.dev.Log() == Lines{"render 6"});
    CHECK(r.Sent() == Lines{"JobReady 2 @7"});
    // A malformed message is dropped, but it shows that the coordinator is alive.
    r.Advance(2900, 100);
    Packet junk;
    junk.header = "not protobuf";
    r.session->OnPacket(junk, r.now());
    r.Advance(2900, 100);
    CHECK(r.reconnects == 0);
    CHECK(r.session->session_id() == 7);
}
