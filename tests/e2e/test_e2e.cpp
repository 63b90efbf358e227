// The farm end to end with real processes on loopback: layouts give the same image, a
// worker killed or stopped mid-job changes neither the count nor the image, and a rogue
// client sending garbage changes nothing. Every wait is bounded.
#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "coordinator/checkpoint.h"
#include "core/image_io.h"
#include "e2e_util.h"
#include "net/dealer_transport.h"
#include "proto/codec.h"
#include "proto/fixed_film.h"

using namespace lumenfarm;
namespace fs = std::filesystem;
using nlohmann::json;
using test::Cores;
using test::MaxRelDiff;
using test::Proc;
using test::Run;
using test::Slurp;
using test::Tmp;

namespace {

const std::string kMixed = std::string(LUMENFARM_TEST_SCENES) + "/mixed.json";
const std::string kSize = " --width 64 --height 48 --seed 5 --no-progress ";

constexpr int kFarmIterations = 1500;

// The clean image of the standalone-farm tests, rendered once.
const ImageRGB& Reference() {
    static const ImageRGB ref = [] {
        const std::string out = Tmp("ref.exr");
        const int code =
            Run("render " + kMixed + kSize + "--iterations " +
                    std::to_string(kFarmIterations) + " --workers 1 --out " + out,
                Tmp("ref.log"));
        REQUIRE(code == 0);
        return ReadEXR(out);
    }();
    return ref;
}

// A standalone farm on an ipc socket: a coordinator with fast heartbeats and two workers.
struct StandaloneFarm {
    std::string addr = "ipc://" + Tmp("coord.sock");
    std::unique_ptr<Proc> coordinator;
    std::vector<std::unique_ptr<Proc>> workers;

    explicit StandaloneFarm(int n_workers) {
        coordinator = std::make_unique<Proc>(
            std::vector<std::string>{"coordinator", "--bind", addr, "--heartbeat-ms",
                                     "200", "--lease-ms", "3000", "--flush-ms", "200"},
            Tmp("coord.log"));
        const std::vector<int> cores = Cores();
        for (int k = 0; k < n_workers; ++k) {
            const std::string id = std::to_string(k);
            std::string name = "w", log = "worker";
            name.append(id);
            log.append(id).append(".log");
            workers.push_back(std::make_unique<Proc>(
                std::vector<std::string>{"worker", "--connect", addr, "--name", name,
                                         "--threads", "1", "--cores",
                                         std::to_string(cores[size_t(k) % cores.size()])},
                Tmp(log)));
        }
    }
    ~StandaloneFarm() {
        coordinator->Signal(SIGINT);
        coordinator->Wait(5);
        for (auto& w : workers) {
            w->Signal(SIGCONT);
            w->Signal(SIGTERM);
        }
        for (auto& w : workers) w->Wait(5);
    }
    std::unique_ptr<Proc> Submit(const std::string& out) {
        return std::make_unique<Proc>(
            std::vector<std::string>{"submit", "--coordinator", addr, kMixed, "--width",
                                     "64", "--height", "48", "--seed", "5",
                                     "--iterations", std::to_string(kFarmIterations),
                                     "--out", out},
            Tmp("submit.log"));
    }
};

}  // namespace

TEST_CASE("farm layouts give one image, equal to the in-process one", "[e2e]") {
    const std::string common = "render " + kMixed + kSize + "--iterations 40 ";
    REQUIRE(Run(common + "--in-process --threads 2 --out " + Tmp("ip.exr"),
                Tmp("ip.log")) == 0);
    REQUIRE(Run(common + "--workers 1 --threads 2 --out " + Tmp("w1.exr"),
                Tmp("w1.log")) == 0);
    INFO(Slurp(Tmp("w2.log")));
    REQUIRE(Run(common + "--workers 2 --threads 1 --out " + Tmp("w2.exr"),
                Tmp("w2.log")) == 0);
    const ImageRGB ip = ReadEXR(Tmp("ip.exr")), w1 = ReadEXR(Tmp("w1.exr")),
                   w2 = ReadEXR(Tmp("w2.exr"));
    CHECK(w1.rgb == w2.rgb);  // bit-identical: exact fixed-point sums
    CHECK(MaxRelDiff(ip, w1) <= 1e-6);
    CHECK(fs::exists(Tmp("w2.png")));

    const json rep = json::parse(std::ifstream(Tmp("w2.json")));
    CHECK(rep["iterations"] == 40);
    CHECK(rep["interrupted"] == false);
    REQUIRE(rep["workers"].size() == 2);
    uint64_t done = 0;
    for (const auto& w : rep["workers"]) {
        done += w["iterations_done"].get<uint64_t>();
        CHECK(w["device_cores"].size() == 1);
        CHECK(w["threads"] == 1);
        CHECK(w["bytes_sent"].get<uint64_t>() > 0);
        CHECK(w["iterations_lost_and_redone"] == 0);
    }
    CHECK(done == 40);
    CHECK(rep["rays"].get<uint64_t>() >= 40u * 64 * 48);
}

TEST_CASE("a bidirectional integrator's splats reach the farm's sums as in-process",
          "[e2e]") {
    // VCM splats light-tracing paths into the film before its camera tiles; a worker
    // rounds each tile with the splats of its pixels (FlushFilm::AddTile).
    for (const char* algo : {"vcm", "bpt"}) {
        INFO(algo);
        const std::string common =
            "render " + kMixed + kSize + "--iterations 6 --algo " + algo + " ";
        REQUIRE(Run(common + "--in-process --threads 2 --out " + Tmp("vip.exr"),
                    Tmp("vip.log")) == 0);
        INFO(Slurp(Tmp("vw2.log")));
        REQUIRE(Run(common + "--workers 2 --threads 1 --out " + Tmp("vw2.exr"),
                    Tmp("vw2.log")) == 0);
        const ImageRGB ip = ReadEXR(Tmp("vip.exr")), w2 = ReadEXR(Tmp("vw2.exr"));
        CHECK(MaxRelDiff(ip, w2) <= 1e-6);
        double total = 0;
        for (const float v : ip.rgb) total += v;
        CHECK(total > 0);
    }
}

TEST_CASE("SIGKILL of one of two workers: exact count, same image", "[e2e][signal]") {
    const ImageRGB& ref = Reference();
    StandaloneFarm farm(2);
    const std::string out = Tmp("kill.exr");
    auto submit = farm.Submit(out);
    std::this_thread::sleep_for(std::chrono::milliseconds(900));
    farm.workers[0]->Signal(SIGKILL);
    const int code = submit->Wait(60);
    INFO(Slurp(Tmp("coord.log")));
    REQUIRE(code == 0);
    const json rep = json::parse(std::ifstream(Tmp("kill.json")));
    CHECK(rep["iterations"] == kFarmIterations);
    CHECK(ReadEXR(out).rgb == ref.rgb);
    uint64_t done = 0;
    for (const auto& w : rep["workers"]) done += w["iterations_done"].get<uint64_t>();
    CHECK(done == kFarmIterations);
    CHECK(rep["iterations_requeued"].get<uint64_t>() >= 1);
}

TEST_CASE("SIGSTOP past the lease, then SIGCONT: late work dropped, count exact",
          "[e2e][signal]") {
    const ImageRGB& ref = Reference();
    StandaloneFarm farm(2);
    const std::string out = Tmp("stop.exr");
    auto submit = farm.Submit(out);
    std::this_thread::sleep_for(std::chrono::milliseconds(700));
    farm.workers[0]->Signal(SIGSTOP);
    std::this_thread::sleep_for(
        std::chrono::milliseconds(1200));  // > 3 heartbeats of 200 ms
    farm.workers[0]->Signal(SIGCONT);
    const int code = submit->Wait(60);
    INFO(Slurp(Tmp("coord.log")));
    REQUIRE(code == 0);
    const json rep = json::parse(std::ifstream(Tmp("stop.json")));
    CHECK(rep["iterations"] == kFarmIterations);
    CHECK(ReadEXR(out).rgb == ref.rgb);
    uint64_t done = 0;
    for (const auto& w : rep["workers"]) done += w["iterations_done"].get<uint64_t>();
    CHECK(done == kFarmIterations);
    uint64_t lost = 0;
    for (const auto& w : rep["workers"])
        if (w["name"] == "w0") lost = w["iterations_lost_and_redone"].get<uint64_t>();
    CHECK(lost >= 1);
}

TEST_CASE("a rogue client's garbage and wrong-size films change nothing",
          "[e2e][security]") {
    const ImageRGB& ref = Reference();
    StandaloneFarm farm(1);
    const std::string out = Tmp("rogue.exr");
    auto submit = farm.Submit(out);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    {
        DealerTransport rogue(farm.addr, "rogue");
        auto send = [&](std::string header, std::string frame, bool has_frame) {
            rogue.Send(Packet{"", std::move(header), std::move(frame), has_frame});
        };
        send("\x08\x01 not protobuf at all", "", false);
        send(std::string(200000, 'x'), "", false);  // oversized header
        msg::Hello h;
        h.worker_name = "rogue";
        h.device.threads = 1;
        send(codec::Encode({0, h}), "", false);
        uint64_t session = 0, job = 0;
        for (int i = 0; i < 50 && (!session || !job); ++i) {
            if (auto p = rogue.Receive(0.05)) {
                const msg::Message m = codec::Decode(p->header);
                if (auto* w = std::get_if<msg::Welcome>(&m.body)) session = w->session;
                if (auto* j = std::get_if<msg::Job>(&m.body)) job = j->job_id;
            }
        }
        REQUIRE(session);
        REQUIRE(job);
        msg::Flush f;
        f.job_id = job;
        f.iterations = {0, 1};
        f.width = 64;
        f.height = 48;
        // A frame of the wrong size, one full of out-of-range values, and a forged job
        // id.
        send(codec::Encode({session, f}), std::string(100, '\0'), true);
        send(codec::Encode({0, h}), "", false);
        send(codec::Encode({session, f}),
             std::string(FixedFilm::MaxFrameBytes(64, 48), '\x7f'), true);
        f.job_id = job + 100;
        send(codec::Encode({session, f}),
             std::string(FixedFilm::MaxFrameBytes(64, 48), '\0'), true);
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    const int code = submit->Wait(60);
    INFO(Slurp(Tmp("coord.log")));
    REQUIRE(code == 0);
    const json rep = json::parse(std::ifstream(Tmp("rogue.json")));
    CHECK(rep["iterations"] == kFarmIterations);
    CHECK(ReadEXR(out).rgb == ref.rgb);
    CHECK(rep["messages_dropped"].get<uint64_t>() >= 2);
    // The coordinator still answers.
    CHECK(Run("status --coordinator " + farm.addr, Tmp("status.log")) == 0);
    CHECK(Slurp(Tmp("status.log")).find("\"workers\"") != std::string::npos);
}

TEST_CASE(
    "SIGKILL of the coordinator mid-job: a restart with --checkpoint finishes it exactly",
    "[e2e][signal][checkpoint]") {
    const ImageRGB& ref = Reference();
    const std::string dir = Tmp("ckpt");
    fs::remove_all(dir);
    const std::string ckpt = dir + "/job-1.lfck";
    const std::vector<std::string> flags = {
        "--checkpoint", dir,          "--checkpoint-s", "0.2",        "--heartbeat-ms",
        "200",          "--lease-ms", "3000",           "--flush-ms", "200"};
    const auto start_coordinator = [&](const std::string& bind, const std::string& log) {
        std::vector<std::string> args = {"coordinator", "--bind", bind};
        args.insert(args.end(), flags.begin(), flags.end());
        return std::make_unique<Proc>(args, Tmp(log));
    };
    // A loopback TCP port chosen by the first coordinator, bound again by the second.
    auto coordinator = start_coordinator("tcp://127.0.0.1:*", "ckpt_coord1.log");
    std::string addr;
    for (int i = 0; i < 250 && addr.empty(); ++i) {
        const std::string log = Slurp(Tmp("ckpt_coord1.log"));
        const size_t at = log.find("listening on ");
        if (at != std::string::npos && log.find('\n', at) != std::string::npos)
            addr = log.substr(at + 13, log.find('\n', at) - at - 13);
        else
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    REQUIRE(addr.rfind("tcp://127.0.0.1:", 0) == 0);
    const std::vector<int> cores = Cores();
    std::vector<std::unique_ptr<Proc>> workers;
    for (int k = 0; k < 2; ++k)
        workers.push_back(std::make_unique<Proc>(
            std::vector<std::string>{"worker", "--connect", addr, "--name",
                                     "cw" + std::to_string(k), "--threads", "1",
                                     "--cores",
                                     std::to_string(cores[size_t(k) % cores.size()])},
            Tmp("ckpt_worker" + std::to_string(k) + ".log")));
    const std::string out = Tmp("ckpt.exr");
    Proc submit(
        {"submit", "--coordinator", addr, kMixed, "--width", "64", "--height", "48",
         "--seed", "5", "--iterations", std::to_string(kFarmIterations), "--out", out},
        Tmp("ckpt_submit.log"));
    // Kill it once a checkpoint holds some, but not all, of the iterations.
    uint64_t saved = 0;
    for (int i = 0; i < 1000 && saved == 0; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
        if (!fs::exists(ckpt)) continue;
        try {
            saved = ReadJobCheckpoint(ckpt).done_count;
        } catch (const CheckpointError&) {
        }
    }
    coordinator->Signal(SIGKILL);
    coordinator->Wait(5);
    INFO(Slurp(Tmp("ckpt_coord1.log")));
    REQUIRE(saved > 0);
    const uint64_t at_kill = ReadJobCheckpoint(ckpt).done_count;
    CHECK(at_kill < uint64_t(kFarmIterations));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));

    auto restarted = start_coordinator(addr, "ckpt_coord2.log");
    const int code = submit.Wait(60);
    INFO(Slurp(Tmp("ckpt_coord2.log")));
    INFO(Slurp(Tmp("ckpt_submit.log")));
    REQUIRE(code == 0);
    const json rep = json::parse(std::ifstream(Tmp("ckpt.json")));
    CHECK(rep["iterations"] == kFarmIterations);
    CHECK(ReadEXR(out).rgb == ref.rgb);  // bit-identical to the clean run
    const uint64_t resumed = rep["iterations_from_checkpoint"].get<uint64_t>();
    CHECK(resumed >= at_kill);
    uint64_t done = 0;
    for (const auto& w : rep["workers"]) done += w["iterations_done"].get<uint64_t>();
    CHECK(done + resumed == uint64_t(kFarmIterations));
    CHECK_FALSE(fs::exists(ckpt));              // the finished job's checkpoint is gone
    CHECK(fs::exists(dir + "/result-1.lfck"));  // its result is kept
    restarted->Signal(SIGINT);
    CHECK(restarted->Wait(10) == 130);  // 128 + SIGINT
    for (auto& w : workers) w->Signal(SIGTERM);
    for (auto& w : workers) w->Wait(5);
}

TEST_CASE("CURVE keys: authorised workers and clients are served, others are not",
          "[e2e][security][curve]") {
    const std::string server = Tmp("curve_server"), ok = Tmp("curve_ok"),
                      bad = Tmp("curve_bad");
    for (const auto& d : {server, ok, bad}) fs::remove_all(d);
    REQUIRE(Run("keygen " + server + " --name coordinator", Tmp("keygen1.log")) == 0);
    REQUIRE(Run("keygen " + ok, Tmp("keygen2.log")) == 0);
    REQUIRE(Run("keygen " + bad, Tmp("keygen3.log")) == 0);
    CHECK(Run("keygen " + ok, Tmp("keygen4.log")) != 0);  // never overwrites a key
    CHECK((fs::status(ok + "/client.key").permissions() & fs::perms::others_read) ==
          fs::perms::none);
    fs::copy_file(server + "/coordinator.pub", ok + "/coordinator.pub");
    fs::copy_file(server + "/coordinator.pub", bad + "/coordinator.pub");
    fs::copy_file(ok + "/client.pub", server + "/authorized/ok.pub");

    const std::string addr = "ipc://" + Tmp("curve.sock");
    Proc coordinator({"coordinator", "--bind", addr, "--curve-keys", server,
                      "--heartbeat-ms", "200", "--flush-ms", "200"},
                     Tmp("curve_coord.log"));
    Proc worker({"worker", "--connect", addr, "--name", "cw", "--threads", "1",
                 "--curve-keys", ok},
                Tmp("curve_worker.log"));
    // Does a StatusRequest over this transport get an answer within `seconds`?
    const auto answered = [&](DealerTransport& t, double seconds) {
        t.Send(Packet{"", codec::Encode({0, msg::StatusRequest{}}), "", false});
        for (double waited = 0; waited < seconds; waited += 0.05)
            if (auto p = t.Receive(0.05))
                if (std::holds_alternative<msg::StatusReply>(
                        codec::Decode(p->header).body))
                    return true;
        return false;
    };
    {
        DealerTransport authorised(addr, "status-ok", ok);
        CHECK(answered(authorised, 5));
        DealerTransport intruder(addr, "intruder", bad);
        msg::Hello h;
        h.worker_name = "intruder";
        h.device.threads = 1;
        intruder.Send(Packet{"", codec::Encode({0, h}), "", false});
        CHECK_FALSE(answered(intruder, 1.0));
        DealerTransport plain(addr, "plain");
        CHECK_FALSE(answered(plain, 0.5));
    }
    const std::string out = Tmp("curve.exr");
    CHECK(Run("submit --coordinator " + addr + " " + kMixed + kSize +
                  "--iterations 40 --curve-keys " + ok + " --out " + out,
              Tmp("curve_submit.log")) == 0);
    // A client without keys is not left in silence: it is told what to check.
    CHECK(Run("submit --coordinator " + addr + " " + kMixed + kSize +
                  "--iterations 1 --hint-s 0.3 --wait-s 1 --out " +
                  Tmp("curve_nokeys.exr"),
              Tmp("curve_nokeys.log")) == 1);
    const std::string nokeys = Slurp(Tmp("curve_nokeys.log"));
    INFO(nokeys);
    CHECK(nokeys.find("no answer from a coordinator at " + addr + " after 0.3 s") !=
          std::string::npos);
    CHECK(nokeys.find("whether it uses CURVE (then give --curve-keys DIR)") !=
          std::string::npos);
    const std::string log = Slurp(Tmp("curve_coord.log"));
    INFO(log);
    CHECK(log.find("not authorised") != std::string::npos);
    CHECK(log.find("intruder") ==
          std::string::npos);  // its Hello never reached the scheduler
    const json rep = json::parse(std::ifstream(Tmp("curve.json")));
    CHECK(rep["iterations"] == 40);
    REQUIRE(rep["workers"].size() == 1);
    CHECK(rep["workers"][0]["name"] == "cw");
    // Job control goes through the same door: an authorised client lists and cancels, a
    // client without keys gets no answer.
    CHECK(Run("jobs --coordinator " + addr + " --json --curve-keys " + ok,
              Tmp("curve_jobs.log")) == 0);
    CHECK_THAT(Slurp(Tmp("curve_jobs.log")), Catch::Contains("\"state\": \"done\""));
    CHECK(Run("cancel 1 --coordinator " + addr + " --curve-keys " + ok,
              Tmp("curve_cancel.log")) == 1);  // answered: job 1 is over
    CHECK(Run("jobs --coordinator " + addr + " --wait-s 0.5",
              Tmp("curve_jobs_nokeys.log")) == 1);
    CHECK(Run("cancel 1 --coordinator " + addr + " --wait-s 0.5 --curve-keys " + bad,
              Tmp("curve_cancel_bad.log")) == 1);
    CHECK_THAT(Slurp(Tmp("curve_cancel_bad.log")), Catch::Contains("no answer"));
    coordinator.Signal(SIGINT);
    CHECK(coordinator.Wait(10) == 130);  // 128 + SIGINT
    worker.Signal(SIGTERM);
    worker.Wait(5);
}
