// The coordinator's job files (coordinator/asset_store.h): a job is admitted only if
// every file of its manifest is readable here with its hash (else the error names the
// file), and a worker is served chunks of the running job's files only, by hash.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>

#include "coordinator/asset_store.h"
#include "proto/asset_manifest.h"

using namespace lumenfarm;
namespace fs = std::filesystem;

namespace {
std::string TmpDir(const std::string& name) {
    const fs::path d = fs::temp_directory_path() /
                       ("lf_coord_assets_" + std::to_string(getpid())) / name;
    fs::remove_all(d);
    fs::create_directories(d);
    return d.string();
}
}  // namespace

TEST_CASE("the coordinator admits a job whose files it has and serves them by hash",
          "[assets]") {
    const std::string scenes = TmpDir("scenes"), assets = TmpDir("assets");
    const std::string mesh(10000, 'm');
    std::ofstream(assets + "/m.obj") << mesh;
    std::ofstream(scenes + "/s.json") << R"({"shapes": [{"file": "m.obj"}]})";
    msg::Job job;
    job.job_id = 2;
    job.scene_path = scenes + "/s.json";
    job.manifest = BuildManifest(job.scene_path, assets);
    REQUIRE(job.manifest.size() == 2);

    AssetStore nowhere(TmpDir("empty"));
    CHECK_THROWS_WITH(nowhere.Admit(job),
                      Catch::Contains("the coordinator cannot find file 'm.obj' (tried " +
                                      scenes + "/m.obj"));
    AssetStore store(assets);
    store.Admit(job);
    CHECK(store.Admitted(2));

    std::string bytes;
    msg::AssetChunk c = store.Serve(2, {2, job.manifest[1].sha256, 8000, 4096}, bytes);
    CHECK(c.error.empty());
    CHECK(c.file_size == 10000);
    CHECK(bytes == mesh.substr(8000));  // up to the end only
    // Another job's, an unknown hash, or past the end: an error, no bytes.
    c = store.Serve(3, {2, job.manifest[1].sha256, 0, 10}, bytes);
    CHECK_THAT(c.error, Catch::Contains("in running job 3"));
    CHECK(bytes.empty());
    Sha256Digest other{};
    c = store.Serve(2, {2, other, 0, 10}, bytes);
    CHECK_THAT(c.error, Catch::Contains("no file with SHA-256 0000"));
    c = store.Serve(2, {2, job.manifest[1].sha256, 10001, 10}, bytes);
    CHECK_THAT(c.error, Catch::Contains("past its end"));
    // A file changed since the job was admitted is not served.
    std::ofstream(assets + "/m.obj", std::ios::app) << "x";
    c = store.Serve(2, {2, job.manifest[1].sha256, 0, 10}, bytes);
    CHECK_THAT(c.error, Catch::Contains("m.obj changed since the job was submitted"));
    store.Forget(2);
    CHECK_FALSE(store.Admitted(2));

    // The coordinator's copy differs from the client's: refused, naming the file.
    CHECK_THROWS_WITH(store.Admit(job),
                      Catch::Contains("the coordinator's copy of file 'm.obj'") &&
                          Catch::Contains("differs from the client's (10000 bytes"));
}
