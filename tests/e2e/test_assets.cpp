// Scenes shipped to workers (PROTOCOL.md, "Assets"), end to end with real processes: a
// worker with an empty cache and none of the files renders living-room-2 from what the
// coordinator sends it (on TCP loopback), bit-identical to a farm reading the files
// itself and to the in-process image, and fetches nothing for the next job;
// a cached file altered on disk is fetched again; a worker that has the files renders
// without any transfer; a client or a coordinator without a file the scene names is
// told which. Every wait is bounded.
#include <netinet/in.h>
#include <sys/socket.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <nlohmann/json.hpp>
#include <regex>

#include "core/image_io.h"
#include "e2e_util.h"
#include "proto/content_hash.h"

using namespace lumenfarm;
using namespace lumenfarm::test;
using nlohmann::json;

namespace {

const std::string kMixed = std::string(LUMENFARM_TEST_SCENES) + "/mixed.json";
const std::string kRepoScenes = std::string(LUMENFARM_TEST_SCENES) + "/../../scenes";

// The folder of LUMENFARM_ASSETS that holds living-room-2's files ("" : none).
std::string SharedAssets() {
    const char* env = std::getenv("LUMENFARM_ASSETS");
    std::stringstream ss(env ? env : "");
    std::string root;
    while (std::getline(ss, root, ':'))
        if (!root.empty() && fs::is_directory(root + "/living-room-2/textures"))
            return root;
    return "";
}

// A free TCP port on 127.0.0.1 (the kernel's pick, released for the coordinator).
std::string LoopbackAddress() {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    REQUIRE(fd >= 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    REQUIRE(bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    socklen_t len = sizeof a;
    REQUIRE(getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0);
    close(fd);
    return "tcp://127.0.0.1:" + std::to_string(ntohs(a.sin_port));
}

bool WaitFor(const std::string& path, const std::string& needle, size_t count = 1,
             double seconds = 20) {
    for (double t = 0; t < seconds; t += 0.02) {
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

// A coordinator that reads the files (`coordinator_env`), and workers started by the
// test with their own flags and environment.
struct ShipFarm {
    std::string tag, addr;
    std::unique_ptr<Proc> coordinator;
    std::vector<std::unique_ptr<Proc>> workers;

    ShipFarm(const std::string& t, const std::string& address,
             const std::vector<std::string>& extra = {})
        : tag(t), addr(address) {
        std::vector<std::string> args = {
            "coordinator", "--bind", addr, "--heartbeat-ms", "300", "--refused-s", "1"};
        args.insert(args.end(), extra.begin(), extra.end());
        coordinator = std::make_unique<Proc>(args, Tmp(tag + "_coord.log"));
    }
    // A worker that can read nothing of the job's (only `served`, no LUMENFARM_ASSETS).
    void AddWorker(const std::string& name, const std::vector<std::string>& extra,
                   const std::vector<std::pair<std::string, std::string>>& env) {
        std::vector<std::string> args = {"worker", "--connect", addr, "--name",
                                         name,     "--threads", "2"};
        args.insert(args.end(), extra.begin(), extra.end());
        workers.push_back(
            std::make_unique<Proc>(args, Tmp(tag + "_" + name + ".log"), env));
    }
    int Submit(const std::string& scene, const std::string& out, const std::string& size,
               int iterations, const std::string& log,
               const std::vector<std::pair<std::string, std::string>>& env = {}) {
        const size_t x = size.find('x');
        Proc p(
            {"submit", "--coordinator", addr, "--wait-s", "30", scene, "--width",
             size.substr(0, x), "--height", size.substr(x + 1), "--seed", "5",
             "--iterations", std::to_string(iterations), "--no-progress", "--out", out},
            Tmp(log), env);
        return p.Wait(120);
    }
    std::string Log(const std::string& name) {
        return Slurp(Tmp(tag + "_" + name + ".log"));
    }
    ~ShipFarm() {
        coordinator->Signal(SIGINT);
        coordinator->Wait(5);
        for (auto& w : workers) w->Signal(SIGTERM);
        for (auto& w : workers) w->Wait(5);
    }
};

// "fetched N file(s), B bytes, in S s" from a worker's log: the last one's B and S.
std::pair<uint64_t, double> LastFetch(const std::string& log) {
    static const std::regex re(R"(fetched (\d+) file\(s\), (\d+) bytes, in ([0-9.]+) s)");
    std::pair<uint64_t, double> out{0, -1};
    for (auto it = std::sregex_iterator(log.begin(), log.end(), re);
         it != std::sregex_iterator(); ++it)
        out = {std::stoull((*it)[2]), std::stod((*it)[3])};
    return out;
}

// An empty folder for a worker to serve, and a fresh cache.
std::vector<std::string> NoFilesFlags(const std::string& tag) {
    const std::string served = Tmp(tag + "_served"), cache = Tmp(tag + "_cache");
    fs::remove_all(cache);
    fs::create_directories(served);
    return {"--serve", served, "--cache", cache};
}

// A copy of the test scene naming one mesh, kept in a folder of its own (`assets`).
std::string SceneWithMesh(const std::string& tag, const std::string& mesh,
                          const std::string& assets) {
    const std::string dir = Tmp(tag + "_scene");
    fs::create_directories(dir);
    if (!assets.empty()) {
        fs::create_directories(assets);
        std::ofstream(assets + "/" + mesh) << "v -1 0 -1\nv 1 0 -1\nv 0 0 1\nf 1 2 3\n";
    }
    json scene = json::parse(std::ifstream(kMixed));
    scene["shapes"].push_back({{"type", "obj"}, {"file", mesh}, {"material", "White"}});
    const std::string path = dir + "/scene.json";
    std::ofstream(path) << scene.dump(2);
    return path;
}

}  // namespace

TEST_CASE(
    "living-room-2 shipped to a worker without its files: the same image, then "
    "a cache hit",
    "[e2e][assets]") {
    const std::string assets = SharedAssets();
    if (assets.empty()) {
        WARN("LUMENFARM_ASSETS holds no living-room-2: skipped");
        return;
    }
    const std::string scene = kRepoScenes + "/living-room-2.json";
    const std::string size =
        " --width 48 --height 27 --seed 5 --iterations 1 --no-progress ";
    // The references: a farm whose worker reads the files itself, and in-process.
    REQUIRE(Run("render " + scene + size + "--workers 1 --threads 2 --out " +
                    Tmp("lr2_ref.exr"),
                Tmp("lr2_ref.log")) == 0);
    REQUIRE(Run("render " + scene + size + "--in-process --threads 2 --out " +
                    Tmp("lr2_ip.exr"),
                Tmp("lr2_ip.log")) == 0);

    ShipFarm farm("lr2", LoopbackAddress(), {"--assets", assets});
    farm.AddWorker("bare", NoFilesFlags("lr2"), {{"LUMENFARM_ASSETS", ""}});
    REQUIRE(WaitFor(Tmp("lr2_coord.log"), "joined as session"));
    const int first = farm.Submit(scene, Tmp("lr2_a.exr"), "48x27", 1, "lr2_s1.log",
                                  {{"LUMENFARM_ASSETS", ""}});
    INFO(farm.Log("coord"));
    INFO(farm.Log("bare"));
    INFO(Slurp(Tmp("lr2_s1.log")));
    // The client (given no assets) names the first file it cannot find.
    CHECK(first == 1);
    CHECK(Slurp(Tmp("lr2_s1.log")).find("living-room-2/") != std::string::npos);
    REQUIRE(farm.Submit(scene, Tmp("lr2_a.exr"), "48x27", 1, "lr2_s1.log") == 0);
    const auto [bytes, seconds] = LastFetch(farm.Log("bare"));
    CHECK(bytes > 40'000'000u);  // 13 textures and 179 meshes: 44 MB
    WARN("living-room-2 shipped to a fresh worker over TCP loopback: "
         << bytes << " bytes in " << seconds << " s");
    const ImageRGB ref = ReadEXR(Tmp("lr2_ref.exr")), ip = ReadEXR(Tmp("lr2_ip.exr"));
    const ImageRGB a = ReadEXR(Tmp("lr2_a.exr"));
    CHECK(a.rgb == ref.rgb);  // bit-identical to the farm that read its own files
    CHECK(a.rgb == ip.rgb);   // and to the in-process render

    // The second job finds every file in the cache: nothing is fetched.
    const auto t0 = std::chrono::steady_clock::now();
    REQUIRE(farm.Submit(scene, Tmp("lr2_b.exr"), "48x27", 1, "lr2_s2.log") == 0);
    const double second =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const std::string log = farm.Log("bare");
    CHECK(LastFetch(log).first == bytes);  // no second fetch line
    CHECK(log.find("job 2: all 193 file(s) verified (0 here, 193 in the cache") !=
          std::string::npos);
    static const std::regex hit(R"(job 2: all .* nothing to fetch, in ([0-9.]+) s)");
    std::smatch m;
    REQUIRE(std::regex_search(log, m, hit));
    WARN("second job: 0 bytes fetched, its 193 cached files verified in "
         << m[1] << " s; the whole job took " << second << " s");
    CHECK(ReadEXR(Tmp("lr2_b.exr")).rgb == ref.rgb);
}

TEST_CASE(
    "a cached file altered on disk is fetched again; a worker with the files "
    "fetches nothing",
    "[e2e][assets]") {
    const std::string assets = Tmp("alter_assets");
    const std::string scene = SceneWithMesh("alter", "lf_ship_tri.obj", assets);
    ShipFarm farm("alter", "ipc://" + Tmp("alter.sock"), {"--assets", assets});
    std::vector<std::string> bare = NoFilesFlags("alter");
    farm.AddWorker("bare", bare, {{"LUMENFARM_ASSETS", ""}});
    REQUIRE(WaitFor(Tmp("alter_coord.log"), "joined as session"));
    const std::vector<std::pair<std::string, std::string>> env = {
        {"LUMENFARM_ASSETS", assets}};
    REQUIRE(farm.Submit(scene, Tmp("alter_a.exr"), "32x24", 20, "alter_s1.log", env) ==
            0);
    INFO(farm.Log("bare"));
    CHECK(farm.Log("bare").find("job 1: fetched 2 file(s)") != std::string::npos);

    // Alter the cached mesh: the next job's check finds it and fetches it again.
    const std::string object =
        bare[3] + "/objects/" + DigestHex(Sha256File(assets + "/lf_ship_tri.obj"));
    REQUIRE(fs::is_regular_file(object));
    std::ofstream(object, std::ios::app) << "f 1 3 2\n";
    REQUIRE(farm.Submit(scene, Tmp("alter_b.exr"), "32x24", 20, "alter_s2.log", env) ==
            0);
    const std::string log = farm.Log("bare");
    CHECK(log.find("cached lf_ship_tri.obj") != std::string::npos);
    CHECK(log.find("was altered on disk: fetching it again") != std::string::npos);
    CHECK(log.find("job 2: fetched 1 file(s)") != std::string::npos);
    CHECK(ReadEXR(Tmp("alter_a.exr")).rgb == ReadEXR(Tmp("alter_b.exr")).rgb);

    // A worker that reads the same files itself (a shared filesystem) fetches nothing.
    farm.workers.front()->Signal(SIGTERM);
    farm.workers.front()->Wait(5);
    farm.AddWorker("shared", {"--cache", Tmp("alter_cache2")}, env);
    REQUIRE(WaitFor(Tmp("alter_coord.log"), "joined as session", 2));
    REQUIRE(farm.Submit(scene, Tmp("alter_c.exr"), "32x24", 20, "alter_s3.log", env) ==
            0);
    const std::string shared = farm.Log("shared");
    CHECK(shared.find("all 2 file(s) verified (2 here, 0 in the cache") !=
          std::string::npos);
    CHECK(shared.find("fetching") == std::string::npos);
    CHECK(ReadEXR(Tmp("alter_c.exr")).rgb == ReadEXR(Tmp("alter_a.exr")).rgb);
}

TEST_CASE("a client or a coordinator without a file the scene names is told which",
          "[e2e][assets]") {
    ShipFarm farm("lack", "ipc://" + Tmp("lack.sock"));
    // The client lacks the mesh: it says so before sending anything.
    const std::string missing = SceneWithMesh("lack1", "lf_nobody_has.obj", "");
    REQUIRE(farm.Submit(missing, Tmp("lack_a.exr"), "32x24", 4, "lack_s1.log") == 1);
    const std::string s1 = Slurp(Tmp("lack_s1.log"));
    INFO(s1);
    CHECK(s1.find("shapes[") != std::string::npos);
    CHECK(s1.find("file 'lf_nobody_has.obj' not found") != std::string::npos);
    CHECK(farm.Log("coord").find("job submitted") == std::string::npos);
    // The client has it, the coordinator (which serves the workers) does not.
    const std::string only = Tmp("lack_client_assets");
    const std::string scene = SceneWithMesh("lack2", "lf_client_only.obj", only);
    REQUIRE(farm.Submit(scene, Tmp("lack_b.exr"), "32x24", 4, "lack_s2.log",
                        {{"LUMENFARM_ASSETS", only}}) == 1);
    const std::string s2 = Slurp(Tmp("lack_s2.log"));
    INFO(s2);
    CHECK(s2.find(
              "refused the job: the coordinator cannot find file 'lf_client_only.obj'") !=
          std::string::npos);
}
