// Real jobs survive (end to end, real processes on an ipc socket): jobs that outlast
// every timeout, a job no worker can take, a worker without the job's assets or memory, a
// job too large for the coordinator, signals with queued jobs, clients told what they
// wait for, and worker names that cannot be taken over. Every timeout is shrunk so that
// each test takes seconds; every wait is bounded.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <optional>

#include "core/image_io.h"
#include "e2e_util.h"
#include "net/dealer_transport.h"
#include "proto/codec.h"

using namespace lumenfarm;
using namespace lumenfarm::test;
using nlohmann::json;

namespace {

const std::string kMixed = std::string(LUMENFARM_TEST_SCENES) + "/mixed.json";

// Every timeout of the farm well under the jobs' length (each about 3-5 s here), and none
// so short that a loaded 2-core machine trips it (a peer is dead after 3 x 300 ms).
const std::vector<std::string> kShortTimeouts = {
    "--heartbeat-ms", "300", "--lease-ms",  "1500", "--flush-ms", "100",
    "--drain-s",      "0.5", "--refused-s", "0.5"};
constexpr double kLongestTimeout = 1.5;  // --lease-ms
constexpr int kLongIterations = 3000;

std::vector<std::string> Concat(std::vector<std::string> a,
                                const std::vector<std::string>& b) {
    a.insert(a.end(), b.begin(), b.end());
    return a;
}

std::vector<std::string> JobFlags(const std::string& scene, int iterations,
                                  const std::string& out) {
    return {scene,
            "--width",
            "64",
            "--height",
            "48",
            "--seed",
            "5",
            "--iterations",
            std::to_string(iterations),
            "--no-progress",
            "--out",
            out};
}

// A coordinator on a fresh ipc socket with the short timeouts, and its workers.
struct Farm {
    std::string addr;
    std::unique_ptr<Proc> coordinator;
    std::vector<std::unique_ptr<Proc>> workers;
    std::string tag;

    explicit Farm(const std::string& t, std::vector<std::string> extra = {}) : tag(t) {
        addr = "ipc://" + Tmp(tag + ".sock");
        coordinator = std::make_unique<Proc>(
            Concat(Concat({"coordinator", "--bind", addr}, kShortTimeouts), extra),
            Tmp(tag + "_coord.log"));
    }
    Proc& AddWorker(const std::string& name, std::vector<std::string> extra = {}) {
        const std::vector<int> cores = Cores();
        const std::string core = std::to_string(cores[workers.size() % cores.size()]);
        // A cache of its own, empty (a later --cache in `extra` wins).
        const std::string cache = Tmp(tag + "_" + name + "_cache");
        fs::remove_all(cache);
        workers.push_back(std::make_unique<Proc>(
            Concat({"worker", "--connect", addr, "--name", name, "--threads", "1",
                    "--cores", core, "--cache", cache},
                   extra),
            Tmp(tag + "_" + name + ".log")));
        return *workers.back();
    }
    std::unique_ptr<Proc> Submit(const std::string& name,
                                 std::vector<std::string> flags) {
        return std::make_unique<Proc>(
            Concat(Concat({"submit", "--coordinator", addr, "--wait-s", "20"}, flags),
                   {}),
            Tmp(tag + "_" + name + ".log"));
    }
    std::string Log(const std::string& name) {
        return Slurp(Tmp(tag + "_" + name + ".log"));
    }
    ~Farm() {
        coordinator->Signal(SIGINT);
        coordinator->Wait(5);
        for (auto& w : workers) w->Signal(SIGTERM);
        for (auto& w : workers) w->Wait(5);
    }
};

// Waits up to 20 s until the file holds `needle` at least `count` times.
bool WaitForLog(const std::string& path, const std::string& needle, size_t count = 1) {
    for (int k = 0; k < 1000; ++k) {
        const std::string text = Slurp(path);
        size_t n = 0;
        for (size_t at = text.find(needle); at != std::string::npos;
             at = text.find(needle, at + 1))
            ++n;
        if (n >= count) return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
}

// A copy of the test scene in a folder of its own, so that a test may change it.
std::string SceneCopy(const std::string& name) {
    const std::string dir = Tmp(name + "_dir");
    fs::create_directories(dir);
    const std::string path = dir + "/scene.json";
    fs::copy_file(kMixed, path, fs::copy_options::overwrite_existing);
    return path;
}

}  // namespace

// The workers' side of a long job (heartbeats while iterations render, flushes on time,
// no reconnect while the coordinator answers) is tests/worker/test_session.cpp's; here
// the real processes, with every timeout shrunk, in both shapes of farm.
TEST_CASE(
    "the embedded farm (past its readiness timeout many times) and a coordinator with "
    "two "
    "workers and submit finish a job longer than every timeout, with one image",
    "[e2e][survive][timers]") {
    const std::string emb = Tmp("long_embedded.exr");
    std::vector<std::string> args =
        Concat({"render"}, JobFlags(kMixed, kLongIterations, emb));
    args = Concat(Concat(args, kShortTimeouts),
                  {"--ready-s", "1", "--workers", "2", "--threads", "1"});
    Proc render(args, Tmp("long_embedded.log"));
    const int render_code = render.Wait(120);
    INFO(Slurp(Tmp("long_embedded.log")));
    REQUIRE(render_code == 0);
    const json emb_rep = json::parse(std::ifstream(Tmp("long_embedded.json")));
    CHECK(emb_rep["iterations"] == kLongIterations);
    CHECK(emb_rep["wall_seconds"].get<double>() >
          kLongestTimeout);  // past --ready-s and all

    Farm farm("long");
    farm.AddWorker("w0");
    farm.AddWorker("w1");
    const std::string out = Tmp("long_farm.exr");
    auto submit = farm.Submit(
        "submit", Concat(JobFlags(kMixed, kLongIterations, out), {"--hint-s", "0.3"}));
    const int code = submit->Wait(120);
    INFO(farm.Log("coord"));
    INFO(farm.Log("submit"));
    REQUIRE(code == 0);
    const json rep = json::parse(std::ifstream(Tmp("long_farm.json")));
    CHECK(rep["iterations"] == kLongIterations);
    CHECK(rep["wall_seconds"].get<double>() > kLongestTimeout);  // past every timeout
    // Bit-identical (exact sums: the layout does not matter); that a farm's image is the
    // in-process one is test_e2e.cpp's first test.
    CHECK(ReadEXR(out).rgb == ReadEXR(emb).rgb);
}

TEST_CASE(
    "a job whose scene changed before any worker loaded it fails; the next one runs",
    "[e2e][survive][refusal]") {
    Farm farm("wedge");
    const std::string scene = SceneCopy("wedge");
    const std::string coord_log = Tmp("wedge_coord.log");
    auto first = farm.Submit("first", JobFlags(scene, 20, Tmp("wedge1.exr")));
    REQUIRE(WaitForLog(coord_log, "job submitted by a client"));  // hashed and sent
    auto second = farm.Submit("second", JobFlags(kMixed, 20, Tmp("wedge2.exr")));
    REQUIRE(WaitForLog(coord_log, "job submitted by a client", 2));
    // Its content hash no longer matches: the worker's copy differs, and the coordinator
    // will not ship a file that changed since the job was submitted.
    std::ofstream(scene, std::ios::app) << "\n";
    farm.AddWorker("w0");
    const int code1 = first->Wait(30);
    const int code2 = second->Wait(30);
    INFO(farm.Log("coord"));
    INFO(farm.Log("first"));
    INFO(farm.Log("second"));
    CHECK(code1 == 1);
    const std::string log1 = farm.Log("first");
    CHECK(log1.find("no worker can take job 1") != std::string::npos);
    CHECK(log1.find("worker w0: scene.json: the coordinator cannot send it: " +
                    fs::weakly_canonical(scene).string() +
                    " changed since the job was submitted") != std::string::npos);
    CHECK(code2 == 0);
    CHECK(fs::exists(Tmp("wedge2.exr")));
}

TEST_CASE(
    "a worker without the job's memory sits it out; one without its asset gets it "
    "shipped",
    "[e2e][survive][refusal]") {
    // A scene whose mesh lives in an assets folder that the client, the coordinator and
    // only one worker are given.
    const std::string dir = Tmp("assets_scene");
    const std::string assets = Tmp("assets_root");
    fs::create_directories(dir);
    fs::create_directories(assets);
    std::ofstream(assets + "/lf_tri_only_here.obj")
        << "v -1 0 -1\nv 1 0 -1\nv 0 0 1\nf 1 2 3\n";
    json scene = json::parse(std::ifstream(kMixed));
    scene["shapes"].push_back(
        {{"type", "obj"}, {"file", "lf_tri_only_here.obj"}, {"material", "White"}});
    const std::string path = dir + "/scene.json";
    std::ofstream(path) << scene.dump(2);

    Farm farm("assets", {"--assets", assets});
    fs::remove_all(Tmp("assets_cache"));
    farm.AddWorker("lacks",
                   {"--assets", Tmp("assets_empty"), "--cache", Tmp("assets_cache")});
    farm.AddWorker("small", {"--assets", assets, "--memory-budget-mib", "1"});
    farm.AddWorker("has", {"--assets", assets});
    REQUIRE(WaitForLog(Tmp("assets_coord.log"), "joined as session", 3));
    const std::string out = Tmp("assets.exr");
    // 160x120: the job's buffers need 2.6 MiB at a worker, more than "small" may use.
    std::vector<std::string> flags = JobFlags(path, 200, out);
    flags[2] = "160";
    flags[4] = "120";
    auto submit = std::make_unique<Proc>(
        Concat({"submit", "--coordinator", farm.addr, "--wait-s", "20"}, flags),
        Tmp("assets_submit.log"),
        std::vector<std::pair<std::string, std::string>>{{"LUMENFARM_ASSETS", assets}});
    const int code = submit->Wait(60);
    INFO(farm.Log("coord"));
    INFO(farm.Log("submit"));
    INFO(farm.Log("lacks"));
    REQUIRE(code == 0);
    const json rep = json::parse(std::ifstream(Tmp("assets.json")));
    CHECK(rep["iterations"] == 200);
    std::map<std::string, json> by_name;
    for (const auto& w : rep["workers"]) by_name[w["name"]] = w;
    CHECK(by_name["lacks"]["refusal"] == "");
    CHECK(farm.Log("lacks").find("job 1: fetched 1 file(s)") != std::string::npos);
    CHECK(by_name["lacks"]["iterations_done"].get<int>() +
              by_name["has"]["iterations_done"].get<int>() ==
          200);
    CHECK(by_name["small"]["refusal"].get<std::string>().find("memory budget") !=
          std::string::npos);
}

TEST_CASE(
    "a job too large for the coordinator is refused up front; the coordinator goes on",
    "[e2e][survive][memory]") {
    Farm farm("huge", {"--memory-budget-mib", "8192"});  // the same on any machine
    farm.AddWorker("w0");
    auto huge = farm.Submit("huge", {kMixed, "--width", "32768", "--height", "32768",
                                     "--iterations", "1", "--out", Tmp("huge.exr")});
    const int code = huge->Wait(30);
    INFO(farm.Log("coord"));
    const std::string log = farm.Log("huge");
    INFO(log);
    CHECK(code == 1);
    CHECK(log.find("32768x32768") != std::string::npos);
    CHECK(log.find("128849018880 bytes") != std::string::npos);  // 32768^2 * 120
    CHECK(log.find("the memory budget is 8589934592 bytes") != std::string::npos);
    auto ok = farm.Submit("ok", JobFlags(kMixed, 10, Tmp("huge_ok.exr")));
    CHECK(ok->Wait(30) == 0);
}

TEST_CASE(
    "one SIGINT to a coordinator with queued jobs: the running job keeps its sums, the "
    "queued one is told, exit 130",
    "[e2e][survive][signal]") {
    Farm farm("sigint");
    farm.AddWorker("w0");
    auto running = farm.Submit("running", JobFlags(kMixed, 200000, Tmp("sigint1.exr")));
    REQUIRE(WaitForLog(Tmp("sigint_coord.log"), "job submitted by a client"));
    auto queued = farm.Submit("queued", JobFlags(kMixed, 10, Tmp("sigint2.exr")));
    REQUIRE(WaitForLog(Tmp("sigint_coord.log"), "job submitted by a client", 2));
    REQUIRE(WaitForLog(Tmp("sigint_coord.log"), "joined as session"));
    std::this_thread::sleep_for(std::chrono::milliseconds(1000));  // something is summed
    farm.coordinator->Signal(SIGINT);
    const int coord = farm.coordinator->Wait(20);
    const int c1 = running->Wait(20), c2 = queued->Wait(20);
    INFO(farm.Log("coord"));
    INFO(farm.Log("running"));
    INFO(farm.Log("queued"));
    CHECK(coord == 130);
    CHECK(c1 == 130);  // its job was stopped with part of it summed
    const json rep = json::parse(std::ifstream(Tmp("sigint1.json")));
    CHECK(rep["interrupted"] == true);
    CHECK(rep["iterations"].get<uint64_t>() > 0);
    CHECK(c2 == 1);
    CHECK(farm.Log("queued").find(
              "job 2 was not run: the coordinator was stopped by SIGINT") !=
          std::string::npos);
    CHECK_FALSE(fs::exists(Tmp("sigint2.exr")));
}

TEST_CASE(
    "SIGTERM: a render exits 143 with what is summed, a checkpointing coordinator 143",
    "[e2e][survive][signal]") {
    const std::string out = Tmp("sigterm.exr");
    Proc render(Concat({"render"}, JobFlags(kMixed, 1000000, out)), Tmp("sigterm.log"));
    REQUIRE(WaitForLog(Tmp("sigterm.log"), "joined as session"));
    std::this_thread::sleep_for(std::chrono::milliseconds(1000));  // something is summed
    render.Signal(SIGTERM);
    const int code = render.Wait(30);
    INFO(Slurp(Tmp("sigterm.log")));
    CHECK(code == 143);
    CHECK(fs::exists(out));

    Farm farm("sigterm", {"--checkpoint", Tmp("sigterm_ckpt")});
    REQUIRE(WaitForLog(Tmp("sigterm_coord.log"), "coordinator listening"));
    farm.coordinator->Signal(SIGTERM);
    CHECK(farm.coordinator->Wait(10) == 143);
}

TEST_CASE("submit says what it waits for when nothing answers, then gives up",
          "[e2e][survive][client]") {
    const std::string addr = "ipc://" + Tmp("nobody.sock");
    Proc submit({"submit", "--coordinator", addr, kMixed, "--iterations", "1", "--out",
                 Tmp("nobody.exr"), "--hint-s", "0.3", "--wait-s", "1.5"},
                Tmp("nobody.log"));
    const int code = submit.Wait(20);
    const std::string log = Slurp(Tmp("nobody.log"));
    INFO(log);
    CHECK(code == 1);
    CHECK(log.find("no answer from a coordinator at " + addr + " after 0.3 s") !=
          std::string::npos);
    CHECK(log.find("--curve-keys") != std::string::npos);
    CHECK(log.find("no word from the coordinator at " + addr + " for 1.5 s (--wait-s)") !=
          std::string::npos);
}

TEST_CASE("a second worker with a live worker's name does not take its place",
          "[e2e][survive][identity]") {
    Farm farm("names");
    farm.AddWorker("same");
    REQUIRE(WaitForLog(Tmp("names_coord.log"), "joined as session"));
    farm.AddWorker("same");
    REQUIRE(WaitForLog(Tmp("names_coord.log"), "refused a second worker named same"));
    const std::string out = Tmp("names.exr");
    auto submit = farm.Submit("submit", JobFlags(kMixed, 300, out));
    const int code = submit->Wait(60);
    INFO(farm.Log("coord"));
    REQUIRE(code == 0);
    const std::string coord = farm.Log("coord");
    CHECK(coord.find("refused a second worker named same") != std::string::npos);
    CHECK(coord.find("came back on a new connection") == std::string::npos);
    const json rep = json::parse(std::ifstream(Tmp("names.json")));
    REQUIRE(rep["workers"].size() == 1);
    CHECK(rep["workers"][0]["iterations_done"] == 300);
    CHECK(rep["iterations_requeued"] == 0);  // the first one was never displaced
}

namespace {
// Sends `sub` as a client would, and waits up to `seconds` for its Result.
std::optional<msg::Result> SubmitRaw(const std::string& addr, const msg::Submit& sub,
                                     double seconds) {
    DealerTransport client(addr, "raw-client-" + std::to_string(getpid()));
    client.Send(Packet{"", codec::Encode(msg::Message{0, sub}), "", false});
    const auto until =
        std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < until) {
        auto p = client.Receive(0.1);
        if (!p) continue;
        const msg::Message m = codec::Decode(p->header);
        if (const auto* r = std::get_if<msg::Result>(&m.body)) return *r;
    }
    return std::nullopt;
}

msg::Submit RawJob(const std::string& scene) {
    msg::Submit sub;
    sub.job.scene_path = scene;
    sub.job.scene_hash = 1;
    sub.job.settings.width = 32;
    sub.job.settings.height = 24;
    sub.iterations = 4;
    return sub;
}
}  // namespace

TEST_CASE("a worker opens only regular files under the folders it serves",
          "[e2e][survive][files]") {
    const std::string served = Tmp("served");
    fs::create_directories(served);
    Farm farm("files");
    farm.AddWorker("w0", {"--serve", served});
    REQUIRE(WaitForLog(Tmp("files_coord.log"), "joined as session"));
    // A Submit naming /dev/zero: the worker refuses without reading it, the job fails.
    auto r = SubmitRaw(farm.addr, RawJob("/dev/zero"), 20);
    INFO(farm.Log("coord"));
    INFO(farm.Log("w0"));
    REQUIRE(r);
    CHECK(r->error.find("worker w0: /dev/zero") != std::string::npos);
    CHECK(r->error.find("not a regular file") != std::string::npos);
    // A real scene outside the served folder is refused, naming the folders served.
    r = SubmitRaw(farm.addr, RawJob(kMixed), 20);
    REQUIRE(r);
    CHECK(r->error.find("outside the folders this process serves") != std::string::npos);
    CHECK(r->error.find(fs::canonical(served).string()) != std::string::npos);
    // And the client's own side refuses a device before hashing it.
    const int code = Run("submit --coordinator " + farm.addr +
                             " /dev/zero --iterations 1 --out " + Tmp("files.exr"),
                         Tmp("files_submit.log"));
    CHECK(code == 1);
    CHECK(Slurp(Tmp("files_submit.log")).find("/dev/zero: not a regular file") !=
          std::string::npos);
}
