// The worker's side of shipped job files (PROTOCOL.md, "Assets"): the fetcher against a
// coordinator played from memory (window and chunk bounds, files verified into the cache,
// a wrong byte or an error refused with the file's name), the cache's check before use,
// where each file of a job comes from, and the session's fetch between two Loads.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <map>

#include "proto/content_hash.h"
#include "session_harness.h"
#include "worker/asset_cache.h"
#include "worker/asset_fetch.h"

using namespace lumenfarm;
using namespace lumenfarm::test;
namespace fs = std::filesystem;

namespace {

std::string TmpDir(const std::string& name) {
    const fs::path d = fs::temp_directory_path() /
                       ("lf_worker_assets_" + std::to_string(getpid())) / name;
    fs::remove_all(d);
    fs::create_directories(d);
    return d.string();
}

msg::AssetFile FileOf(const std::string& path, const std::string& bytes) {
    return msg::AssetFile{path, bytes.size(), Sha256Of(bytes)};
}

// The coordinator's side, from memory: answers each request with its bytes.
struct FakeServer {
    std::map<Sha256Digest, std::string> files;
    msg::AssetChunk Answer(const msg::AssetRequest& r, std::string& bytes) const {
        const std::string& f = files.at(r.sha256);
        bytes = f.substr(size_t(r.offset), r.length);
        return msg::AssetChunk{r.job_id, r.sha256, r.offset, f.size(), ""};
    }
};

}  // namespace

TEST_CASE("the fetcher keeps its window, fills the cache and verifies each file",
          "[assets][fetch]") {
    AssetCache cache(TmpDir("fetch"));
    AssetFetcher fetcher(cache, FetchConfig{3, 1000});
    const std::string big(10500, 'b'), small = "tiny", empty;
    FakeServer server;
    for (const std::string* s : {&big, &small, &empty}) server.files[Sha256Of(*s)] = *s;
    std::vector<msg::AssetRequest> queue =
        fetcher.Begin(5, {FileOf("a/big.bin", big), FileOf("small", small),
                          FileOf("empty", empty), FileOf("same-as-small", small)});
    size_t most = queue.size(), requests = 0;
    while (!queue.empty()) {
        // Answer the oldest; at most `window` are ever in flight, each within the chunk.
        const msg::AssetRequest r = queue.front();
        queue.erase(queue.begin());
        ++requests;
        CHECK(r.length <= 1000);
        CHECK(r.job_id == 5);
        std::string bytes;
        const msg::AssetChunk c = server.Answer(r, bytes);
        for (const auto& next : fetcher.OnChunk(c, bytes)) queue.push_back(next);
        most = std::max(most, queue.size());
    }
    CHECK(most == 3);
    CHECK(requests == 11 + 1);  // 10500 bytes in 1000-byte chunks, "tiny" in one
    REQUIRE(fetcher.error().empty());
    CHECK(fetcher.done());
    CHECK(fetcher.bytes_received() == big.size() + small.size());
    CHECK(fetcher.files() == 3);  // the duplicate by hash is fetched once
    for (const std::string* s : {&big, &small, &empty})
        CHECK(cache.Verify(FileOf("x", *s)));
    CHECK(fs::is_empty(cache.dir() + "/tmp"));
}

TEST_CASE("a wrong byte or a chunk with an error ends the fetch, naming the file",
          "[assets][fetch]") {
    AssetCache cache(TmpDir("wrong"));
    const std::string data(2500, 'd');
    {
        AssetFetcher fetcher(cache, FetchConfig{4, 1000});
        auto reqs = fetcher.Begin(1, {FileOf("tex/wood.jpg", data)});
        REQUIRE(reqs.size() == 3);
        for (const auto& r : reqs) {
            std::string bytes = data.substr(size_t(r.offset), r.length);
            if (r.offset == 1000) bytes[7] = 'x';  // corrupted on the way
            fetcher.OnChunk({1, r.sha256, r.offset, data.size(), ""}, bytes);
        }
        CHECK_THAT(
            fetcher.error(),
            Catch::Contains("tex/wood.jpg: the downloaded file (2500 bytes, SHA-256") &&
                Catch::Contains("differs from the job's"));
        CHECK_FALSE(fetcher.done());
        CHECK_FALSE(cache.Verify(FileOf("x", data)));
        CHECK(fs::is_empty(cache.dir() + "/tmp"));  // the bad download is gone
    }
    AssetFetcher fetcher(cache);
    auto reqs = fetcher.Begin(1, {FileOf("mesh.obj", data)});
    fetcher.OnChunk({1, reqs[0].sha256, 0, 0, "the coordinator cannot open /x/mesh.obj"},
                    "");
    CHECK(fetcher.error() ==
          "mesh.obj: the coordinator cannot send it: the coordinator cannot open "
          "/x/mesh.obj");
    // A chunk nobody asked for (a cancelled fetch's) changes nothing.
    AssetFetcher other(cache);
    other.Begin(2, {FileOf("mesh.obj", data)});
    CHECK(other.OnChunk({2, reqs[0].sha256, 123, data.size(), ""}, "zz").empty());
    CHECK(other.error().empty());
}

TEST_CASE(
    "a job's files: this worker's own where they match, else the cache, else fetched",
    "[assets][cache]") {
    const std::string root = TmpDir("plan");
    const std::string scenes = root + "/scenes", assets = root + "/assets";
    fs::create_directories(scenes);
    fs::create_directories(assets + "/tex");
    const std::string scene_text = "{}", mesh = "v 0 0 0\n", tex = "texels";
    std::ofstream(scenes + "/s.json") << scene_text;
    std::ofstream(assets + "/tex/a.png") << tex;
    std::ofstream(assets + "/m.obj") << "v 9 9 9\n";  // here, but other bytes
    msg::Job job;
    job.job_id = 4;
    job.scene_path = scenes + "/s.json";
    job.manifest = {FileOf("s.json", scene_text), FileOf("m.obj", mesh),
                    FileOf("tex/a.png", tex)};
    AssetCache cache(root + "/cache");
    const FileAccess access = SceneAndAssetsAccess(job.scene_path, assets);
    JobFiles f = PlanJobFiles(job, assets, access, cache);
    CHECK_FALSE(f.all_local);
    REQUIRE(f.missing.size() == 1);
    CHECK(f.missing[0].path == "m.obj");
    CHECK(f.local == 2);

    // Fetched into the cache: the job loads from a folder of links.
    const std::string temp = cache.TempPath(job.manifest[1]);
    std::ofstream(temp) << mesh;
    cache.Commit(temp, job.manifest[1]);
    f = PlanJobFiles(job, assets, access, cache);
    CHECK(f.missing.empty());
    CHECK(f.cached == 1);
    REQUIRE_FALSE(f.scene_path.empty());
    CHECK(fs::read_symlink(fs::path(f.scene_path).parent_path() / "m.obj") ==
          cache.ObjectPath(job.manifest[1].sha256));
    CHECK(fs::canonical(fs::path(f.scene_path).parent_path() / "tex/a.png") ==
          fs::canonical(assets + "/tex/a.png"));
    CHECK(CheckInputFile(fs::path(f.scene_path).parent_path().string() + "/m.obj",
                         InputKind::kMesh, f.access) == mesh.size());

    // The cached object altered on disk: found out, removed, and to be fetched again.
    std::ofstream(cache.ObjectPath(job.manifest[1].sha256), std::ios::app) << "f 1 1 1\n";
    f = PlanJobFiles(job, assets, access, cache);
    REQUIRE(f.missing.size() == 1);
    REQUIRE(f.damaged.size() == 1);
    CHECK_FALSE(fs::exists(cache.ObjectPath(job.manifest[1].sha256)));

    // Every file here with the right bytes: loaded in place, nothing linked.
    std::ofstream(assets + "/m.obj") << mesh;
    f = PlanJobFiles(job, assets, access, cache);
    CHECK(f.all_local);
    CHECK(f.missing.empty());
    CHECK(f.scene_path.empty());

    // A file named by an absolute path is never shipped.
    job.manifest.push_back(FileOf("/nowhere/x.obj", "x"));
    CHECK_THROWS_WITH(PlanJobFiles(job, assets, access, cache),
                      Catch::Contains("/nowhere/x.obj: this worker's copy is missing") &&
                          Catch::Contains("never shipped"));
}

TEST_CASE("the session fetches what the device lacks, then loads again; a stall refuses",
          "[assets][session]") {
    AssetCache cache(TmpDir("session"));
    AssetFetcher fetcher(cache, FetchConfig{2, 4});
    WorkerSessionConfig cfg = Config();
    cfg.fetch_stall_s = 2;
    Rig r(cfg);
    r.session->SetFetcher(&fetcher);
    r.Welcome(7);
    r.Sent();
    msg::Job job = TestJob(1);
    r.Deliver(job);
    CHECK(r.dev.Log() == Lines{"load 1"});
    const std::string bytes = "0123456789";
    const msg::AssetFile f = FileOf("mesh.obj", bytes);
    r.Answer(device::NeedFiles{{f}});
    CHECK(r.Sent() == Lines{"AssetRequest @7", "AssetRequest @7"});
    // Chunks in: the next requests go out; the last one completes the file.
    for (uint64_t off = 0; off < bytes.size(); off += 4) {
        const std::string part = bytes.substr(size_t(off), 4);
        r.session->OnPacket(
            MakePacket("", 0, msg::AssetChunk{1, f.sha256, off, bytes.size(), ""}, part,
                       true),
            r.now());
    }
    CHECK(r.Sent() == Lines{"AssetRequest @7"});
    CHECK(cache.Verify(f));
    CHECK(r.dev.Log() == Lines{"load 1"});  // loaded again, now from the cache
    r.Loaded();
    CHECK(r.Sent() == Lines{"JobReady 1 @7"});

    // A chunk with an error: the job is refused, the reason naming the file.
    r.Deliver(TestJob(3));
    r.dev.Log();
    const msg::AssetFile g = FileOf("tex/gone.png", "abc");
    r.Answer(device::NeedFiles{{g}});
    r.Sent();
    r.Deliver(msg::AssetChunk{3, g.sha256, 0, 3, "/a/tex/gone.png changed"});
    CHECK(r.Sent() == Lines{"Refusal 10 3 tex/gone.png: the coordinator cannot send it: "
                            "/a/tex/gone.png changed @7"});

    // The next job's fetch stalls: refused after fetch_stall_s, heartbeats meanwhile.
    r.Deliver(TestJob(2));
    r.dev.Log();
    r.Answer(device::NeedFiles{{FileOf("other.obj", "abc")}});
    r.Sent();
    r.Advance(1900, 100);
    CHECK(r.Sent() == Lines{"Heartbeat @7"});
    r.Advance(200, 100);
    const Lines last = r.Sent();
    REQUIRE_FALSE(last.empty());
    CHECK(last.back() ==
          "Refusal 10 2 fetching the job's files from the coordinator: nothing came for "
          "2 s "
          "(worker --fetch-stall-s) @7");
}
