// One job rendered in-process (RunLocalRender) and through the embedded farm (the
// lumenfarm binary, `render --workers 1`): the two reports must have the same keys,
// except the ones only a farm has (listed here), and the same settings; the in-process
// device entry must have a farm worker entry's keys, except the ones only a worker over
// the wire has. The keys themselves are documented in coordinator/report.h.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "coordinator/local_render.h"
#include "core/image_io.h"
#include "tests/coordinator/cli.h"

using namespace lumenfarm;
using namespace lumenfarm::test;

namespace {

// Every key of `j` as a path ("settings.radius"); the elements of an array of objects
// share one path ("workers[].name").
void KeyPaths(const nlohmann::json& j, const std::string& prefix,
              std::set<std::string>& out) {
    if (j.is_object()) {
        for (const auto& [k, v] : j.items()) {
            out.insert(prefix + k);
            KeyPaths(v, prefix + k + ".", out);
        }
    } else if (j.is_array()) {
        for (const auto& e : j)
            KeyPaths(e, prefix.substr(0, prefix.size() - 1) + "[].", out);
    }
}

std::set<std::string> KeyPaths(const nlohmann::json& j) {
    std::set<std::string> out;
    KeyPaths(j, "", out);
    return out;
}

// Drops the keys in `drop` and everything below them.
std::set<std::string> Without(const std::set<std::string>& keys,
                              const std::set<std::string>& drop) {
    std::set<std::string> out;
    for (const std::string& k : keys) {
        bool dropped = false;
        for (const std::string& d : drop)
            if (k == d || k.rfind(d + ".", 0) == 0 || k.rfind(d + "[].", 0) == 0)
                dropped = true;
        if (!dropped) out.insert(k);
    }
    return out;
}

// What only a farm report has: its workers and the coordinator's counters.
const std::set<std::string> kFarmOnly = {"workers",
                                         "coordinator_peak_rss_bytes",
                                         "coordinator_frames_summed",
                                         "coordinator_receive_seconds",
                                         "coordinator_receive_ms_per_flush",
                                         "flushes_dropped",
                                         "messages_dropped",
                                         "iterations_requeued",
                                         "iterations_from_checkpoint",
                                         "job_id",
                                         "priority",
                                         "cancelled"};
// What only the in-process report has: its one device.
const std::set<std::string> kInProcessOnly = {"device"};
// What a worker entry has that the in-process device has not: the wire and the leases.
const std::set<std::string> kWorkerOnly = {"iterations_lost_and_redone",
                                           "bytes_sent",
                                           "bytes_per_second",
                                           "flushes_accepted",
                                           "flushes_dropped",
                                           "convert_seconds",
                                           "pack_seconds",
                                           "pack_ms_per_flush",
                                           "wait_seconds",
                                           "refusal"};

// The keys in one set and not the other, named by the set they are in ({} : the same).
std::vector<std::string> Difference(const std::set<std::string>& a, const char* a_name,
                                    const std::set<std::string>& b, const char* b_name) {
    std::vector<std::string> out;
    for (const std::string& k : a)
        if (!b.count(k)) out.push_back(k + " (only " + a_name + ")");
    for (const std::string& k : b)
        if (!a.count(k)) out.push_back(k + " (only " + b_name + ")");
    return out;
}

nlohmann::json ReadJson(const std::string& path) {
    std::ifstream in(path);
    return nlohmann::json::parse(in);
}

}  // namespace

TEST_CASE("the in-process and the farm report have the same keys and settings",
          "[report]") {
    for (const char* algo : {"pt", "vcm"}) {
        INFO(algo);
        const std::string local_out =
            Tmp(std::string("lf_report_local_") + algo + ".exr");
        const std::string farm_out = Tmp(std::string("lf_report_farm_") + algo + ".exr");
        const std::string local_json =
            Tmp(std::string("lf_report_local_") + algo + ".json");
        const std::string farm_json =
            Tmp(std::string("lf_report_farm_") + algo + ".json");

        RenderJob job;
        job.scene_path = kMixed;
        job.settings.algorithm = ParseAlgorithm(algo);
        job.settings.width = 16;
        job.settings.height = 12;
        job.settings.seed = 7;
        job.settings.radius = 0.05f;
        job.iterations = 2;
        job.threads = 1;
        job.out = local_out;
        job.progress = false;
        REQUIRE(RunLocalRender(job).iterations == 2);

        const Result r =
            Run("render " + kMixed + " --algo " + algo +
                " --width 16 --height 12 --seed 7 --radius 0.05 --iterations 2 "
                "--workers 1 --threads 1 --no-progress --out " +
                farm_out);
        INFO(r.output);
        REQUIRE(r.code == 0);

        const nlohmann::json local = ReadJson(local_json), farm = ReadJson(farm_json);
        INFO("in-process: " << local.dump(2));
        INFO("farm: " << farm.dump(2));
        CHECK(Difference(Without(KeyPaths(local), kInProcessOnly), "in-process",
                         Without(KeyPaths(farm), kFarmOnly),
                         "farm") == std::vector<std::string>{});
        CHECK(local.value("settings", nlohmann::json()).dump() ==
              farm.value("settings", nlohmann::json()).dump());
        CHECK(local.value("mode", "") == "in-process");
        CHECK(farm.value("mode", "") == "farm");
        for (const char* key : {"scene_hash", "iterations", "rays", "samples"}) {
            INFO(key);
            CHECK(local.value(key, nlohmann::json()) ==
                  farm.value(key, nlohmann::json()));
        }

        // The in-process device is shaped as a farm worker entry.
        REQUIRE(local.contains("device"));
        REQUIRE(farm.at("workers").size() == 1);
        const nlohmann::json& device = local.at("device");
        const nlohmann::json& worker = farm.at("workers").at(0);
        CHECK(Difference(KeyPaths(device), "in-process device",
                         Without(KeyPaths(worker), kWorkerOnly),
                         "farm worker") == std::vector<std::string>{});
        CHECK(device.value("threads", 0) == worker.value("threads", -1));
        CHECK(device.value("iterations_done", 0) == worker.value("iterations_done", -1));

        // One writer: the same image from either path.
        CHECK(ReadEXR(local_out).rgb == ReadEXR(farm_out).rgb);
    }
}
