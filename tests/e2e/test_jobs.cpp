// Job control end to end with real processes on ipc: three jobs of different priorities
// submitted before any worker joined run in priority order; `jobs` lists them with their
// states; a fourth is cancelled while queued (its client is told); the first is cancelled
// mid-way and its client writes its partial image with the exact count its report
// states, bit-identical to a farm render of that many iterations; the other two finish
// bit-identical to a farm render of their count. Every wait is bounded.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>

#include "core/image_io.h"
#include "e2e_util.h"

using namespace lumenfarm;
using nlohmann::json;
using test::Proc;
using test::Run;
using test::Slurp;
using test::Tmp;

namespace {

const std::string kScene = std::string(LUMENFARM_TEST_SCENES) + "/mixed.json";
constexpr int kIterations = 400;

// `lumenfarm jobs --json` of the coordinator at addr; null when it did not answer.
json Jobs(const std::string& addr) {
    const std::string out = Tmp("jobs.json");
    if (Run("jobs --coordinator " + addr + " --json --wait-s 2", out) != 0)
        return nullptr;
    // stdout and stderr share the file: the JSON is the only thing on stdout.
    const std::string text = Slurp(out);
    const size_t at = text.find('{');
    return at == std::string::npos ? json()
                                   : json::parse(text.substr(at), nullptr, false);
}

// The job of the given priority in a jobs document (each test job has its own).
json JobOf(const json& doc, int priority) {
    for (const auto& j : doc["jobs"])
        if (j["priority"] == priority) return j;
    return nullptr;
}

// Polls `jobs` until `ok` holds of the document (at most `seconds`).
json WaitJobs(const std::string& addr, double seconds,
              const std::function<bool(const json&)>& ok) {
    json doc;
    for (double t = 0; t < seconds; t += 0.05) {
        doc = Jobs(addr);
        if (doc.is_object() && doc.contains("jobs") && ok(doc)) return doc;
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return doc;
}

// A farm render of `n` iterations of the test image, as reference.
ImageRGB FarmRender(uint64_t n, const std::string& name) {
    const std::string out = Tmp(name + ".exr");
    REQUIRE(Run("render " + kScene +
                    " --width 48 --height 32 --seed 9 --no-progress --workers 1 "
                    "--threads 1 --iterations " +
                    std::to_string(n) + " --out " + out,
                Tmp(name + ".log")) == 0);
    return ReadEXR(out);
}

}  // namespace

TEST_CASE("jobs of three priorities run in order; a cancelled one keeps its exact part",
          "[e2e][jobs]") {
    const std::string addr = "ipc://" + Tmp("jobs.sock");
    Proc coordinator({"coordinator", "--bind", addr, "--heartbeat-ms", "200",
                      "--flush-ms", "100", "--lease-ms", "3000"},
                     Tmp("jobs_coord.log"));
    // The job to be cancelled asks for many more iterations than it will get, so that it
    // is still running when the cancel arrives, however slow the machine.
    const auto submit = [&](int priority) {
        const int n = priority == 5 ? 50 * kIterations : kIterations;
        const std::string name = "jobs_p" + std::to_string(priority + 10);
        return std::make_unique<Proc>(
            std::vector<std::string>{"submit", "--coordinator", addr, kScene, "--width",
                                     "48", "--height", "32", "--seed", "9",
                                     "--iterations", std::to_string(n), "--priority",
                                     std::to_string(priority), "--progress-s", "0.2",
                                     "-o", Tmp(name + ".exr")},
            Tmp(name + ".log"));
    };
    // Submitted at once, before any worker: 0, then 5, then -3.
    auto low = submit(-3), mid = submit(0), high = submit(5);
    json doc = WaitJobs(addr, 20, [](const json& d) { return d["jobs"].size() == 3; });
    INFO(Slurp(Tmp("jobs_coord.log")));
    REQUIRE(doc["jobs"].size() == 3);
    // The order they will run in: the highest first (it holds the running slot, not yet
    // started), then 0, then -3.
    CHECK(doc["jobs"][0]["priority"] == 5);
    CHECK(doc["jobs"][0]["state"] == "running");
    CHECK(doc["jobs"][1]["priority"] == 0);
    CHECK(doc["jobs"][1]["state"] == "queued");
    CHECK(doc["jobs"][2]["priority"] == -3);
    CHECK(doc["jobs"][2]["state"] == "queued");
    const uint64_t high_id = JobOf(doc, 5)["id"].get<uint64_t>();
    // The table lists them too.
    REQUIRE(Run("jobs --coordinator " + addr, Tmp("jobs_table.txt")) == 0);
    CHECK_THAT(Slurp(Tmp("jobs_table.txt")),
               Catch::Contains("PRIORITY") && Catch::Contains("queued"));
    // A fourth job, cancelled while queued: removed, and its client told (exit 3).
    auto last = submit(-8);
    doc = WaitJobs(addr, 20, [](const json& d) { return d["jobs"].size() == 4; });
    REQUIRE(doc["jobs"].size() == 4);
    CHECK(doc["jobs"][3]["priority"] == -8);
    REQUIRE(Run("cancel " + std::to_string(doc["jobs"][3]["id"].get<uint64_t>()) +
                    " --coordinator " + addr,
                Tmp("jobs_cancel_queued.log")) == 0);
    CHECK(last->Wait(10) == 3);
    CHECK_THAT(Slurp(Tmp("jobs_p2.log")), Catch::Contains("cancelled before it ran"));

    Proc worker(
        {"worker", "--connect", addr, "--name", "jw", "--threads", "1", "--credits", "1"},
        Tmp("jobs_worker.log"));
    // Cancel the first job once part of it is summed.
    doc = WaitJobs(addr, 30, [](const json& d) {
        const json j = JobOf(d, 5);
        return j.is_object() && j["done"].get<uint64_t>() >= 20;
    });
    REQUIRE(JobOf(doc, 5)["state"] == "running");
    CHECK(JobOf(doc, 0)["state"] == "queued");
    REQUIRE(Run("cancel " + std::to_string(high_id) + " --coordinator " + addr,
                Tmp("jobs_cancel.log")) == 0);
    CHECK(high->Wait(30) == 3);  // cancelled, its part written
    CHECK(mid->Wait(60) == 0);
    CHECK(low->Wait(60) == 0);
    INFO(Slurp(Tmp("jobs_p15.log")));
    // A second cancel of a finished job is refused.
    CHECK(Run("cancel " + std::to_string(high_id) + " --coordinator " + addr,
              Tmp("jobs_cancel2.log")) == 1);

    // Finished newest first: the run order was 5, 0, -3 (-8 was cancelled before).
    doc = Jobs(addr);
    REQUIRE(doc["jobs"].size() == 4);
    CHECK(doc["jobs"][0]["priority"] == -3);
    CHECK(doc["jobs"][1]["priority"] == 0);
    CHECK(doc["jobs"][2]["priority"] == 5);
    CHECK(doc["jobs"][3]["priority"] == -8);
    CHECK(doc["jobs"][3]["state"] == "cancelled");
    CHECK(doc["jobs"][3]["done"] == 0);
    CHECK(JobOf(doc, 5)["state"] == "cancelled");
    CHECK(JobOf(doc, 0)["state"] == "done");
    CHECK(JobOf(doc, -3)["state"] == "done");

    const json rep = json::parse(std::ifstream(Tmp("jobs_p15.json")));
    CHECK(rep["cancelled"] == true);
    CHECK(rep["interrupted"] == true);
    const uint64_t part = rep["iterations"].get<uint64_t>();
    CHECK(part >= 20);
    CHECK(part < uint64_t(50 * kIterations));
    CHECK(JobOf(doc, 5)["done"].get<uint64_t>() == part);
    const ImageRGB partial = ReadEXR(Tmp("jobs_p15.exr"));
    CHECK(std::all_of(partial.rgb.begin(), partial.rgb.end(),
                      [](float v) { return std::isfinite(v); }));
    CHECK(partial.rgb == FarmRender(part, "jobs_ref_part").rgb);
    const ImageRGB full = FarmRender(kIterations, "jobs_ref_full");
    CHECK(ReadEXR(Tmp("jobs_p10.exr")).rgb == full.rgb);
    CHECK(ReadEXR(Tmp("jobs_p7.exr")).rgb == full.rgb);
    // The submit clients printed progress lines of the documented format.
    CHECK_THAT(Slurp(Tmp("jobs_p7.log")),
               Catch::Matches("(.|\n)*progress: job=[0-9]+ state=(queued|running) "
                              "iterations=[0-9]+/400 \\([0-9.]+%\\) it/s=[0-9.]+ "
                              "eta=([0-9]+s|\\?)(.|\n)*"));
    coordinator.Signal(SIGINT);
    CHECK(coordinator.Wait(10) == 130);
    worker.Signal(SIGTERM);
    worker.Wait(5);
}
