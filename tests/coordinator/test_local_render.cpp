// `lumenfarm render` end to end: outputs, determinism across thread counts, stop rules,
// errors and interruption. Runs the real binary.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "core/image_io.h"
#include "tests/coordinator/cli.h"

using namespace lumenfarm;
namespace fs = std::filesystem;

using namespace lumenfarm::test;

TEST_CASE("render writes the EXR and the PNG and a complete report", "[cli]") {
    const std::string out = Tmp("lf_cli_a.exr");
    const Result r = Run("render " + kMixed +
                         " --iterations 3 --width 40 --height 30 "
                         "--no-progress --out " +
                         out);
    INFO(r.output);
    REQUIRE(r.code == 0);
    const ImageRGB img = ReadEXR(out);
    CHECK(img.width == 40);
    CHECK(img.height == 30);
    CHECK(fs::exists(Tmp("lf_cli_a.png")));
    const auto rep = nlohmann::json::parse(std::ifstream(Tmp("lf_cli_a.json")));
    CHECK(rep["iterations"] == 3);
    CHECK(rep["settings"]["algorithm"] == "pt");
    CHECK(rep["settings"]["width"] == 40);
    CHECK(rep["rays"].get<uint64_t>() >= 3u * 40 * 30);
    CHECK(rep["rays_per_second"].get<double>() > 0);
    CHECK(rep["peak_rss_bytes"].get<uint64_t>() > 0);
    CHECK(rep["invalid_samples"] == 0);
}

TEST_CASE("the whole image is bit-identical for --threads 1 and --threads 2", "[cli]") {
    const std::string a = Tmp("lf_cli_t1.exr"), b = Tmp("lf_cli_t2.exr");
    const std::string common =
        "render " + kMixed + " --iterations 4 --seed 3 --no-progress ";
    REQUIRE(Run(common + "--threads 1 --out " + a).code == 0);
    REQUIRE(Run(common + "--threads 2 --out " + b).code == 0);
    const ImageRGB ia = ReadEXR(a), ib = ReadEXR(b);
    CHECK(ia.rgb == ib.rgb);
    // A different seed gives a different image, so the comparison is not vacuous.
    REQUIRE(Run("render " + kMixed + " --iterations 4 --seed 4 --no-progress --out " + b)
                .code == 0);
    CHECK(ReadEXR(b).rgb != ia.rgb);
}

TEST_CASE("bad command lines and scenes fail with a one-line reason", "[cli]") {
    Result r = Run("render " + kMixed + " --iterations zero");
    CHECK(r.code == 2);
    CHECK(r.output.find("--iterations") != std::string::npos);
    r = Run("render " + kMixed + " --bogus");
    CHECK(r.code == 2);
    CHECK(r.output.find("--bogus") != std::string::npos);
    r = Run("render " + kMixed + " --algo mlt --iterations 1 --out " + Tmp("lf_x.exr"));
    CHECK(r.code == 2);
    CHECK(r.output.find("mlt") != std::string::npos);
    r = Run("render " + kMixed + " --algo vcm --radius 1000 --iterations 1");
    CHECK(r.code == 2);
    CHECK(r.output.find("--radius") != std::string::npos);
    r = Run("render /nonexistent/scene.json --iterations 1");
    CHECK(r.code == 1);
    CHECK(r.output.find("/nonexistent/scene.json") != std::string::npos);
    r = Run("render " + kMixed + " --width 10");
    CHECK(r.code == 2);
    // --out beside the scene with its name would write the report over the scene file.
    const std::string scene_exr = kMixed.substr(0, kMixed.size() - 5) + ".exr";
    const std::string before = ReadText(kMixed);
    r = Run("render " + kMixed + " --iterations 1 --in-process --out " + scene_exr);
    CHECK(r.code == 2);
    CHECK(r.output.find("overwrite") != std::string::npos);
    CHECK(ReadText(kMixed) == before);
}

TEST_CASE("SIGINT stops the render and keeps every finished iteration", "[cli][signal]") {
    const std::string out = Tmp("lf_cli_int.exr");
    fs::remove(out);
    const pid_t pid = fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
        execl(LUMENFARM_BIN, LUMENFARM_BIN, "render", kMixed.c_str(), "--time", "60",
              "--width", "64", "--height", "48", "--no-progress", "--out", out.c_str(),
              (char*)nullptr);
        _exit(127);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    kill(pid, SIGINT);
    int status = 0;
    // Bounded wait: the render must stop within a few seconds.
    bool exited = false;
    for (int i = 0; i < 200 && !exited; ++i) {
        if (waitpid(pid, &status, WNOHANG) == pid)
            exited = true;
        else
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    if (!exited) {
        kill(pid, SIGKILL);
        waitpid(pid, &status, 0);
    }
    REQUIRE(exited);
    CHECK(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 130);
    const auto rep = nlohmann::json::parse(std::ifstream(Tmp("lf_cli_int.json")));
    CHECK(rep["interrupted"] == true);
    CHECK(rep["iterations"].get<int>() >= 1);
    CHECK(ReadEXR(out).width == 64);
}

TEST_CASE("the report of a VCM render counts light vertices and merges in both modes",
          "[cli][vcm]") {
    for (const char* mode : {"--in-process", "--workers 1"}) {
        INFO(mode);
        const std::string out = Tmp("lf_cli_vcm.exr");
        const Result r =
            Run("render " + kMixed + " --algo vcm --iterations 3 --radius 0.05 " +
                "--no-progress " + mode + " --out " + out);
        INFO(r.output);
        REQUIRE(r.code == 0);
        const auto rep = nlohmann::json::parse(std::ifstream(Tmp("lf_cli_vcm.json")));
        CHECK(rep["settings"]["algorithm"] == "vcm");
        CHECK(rep["light_vertices"].get<uint64_t>() > 0);
        CHECK(rep["merges"].get<uint64_t>() > 0);
        CHECK(rep["photon_map_bytes"].get<uint64_t>() > 0);
        CHECK(rep["grid_build_seconds"].get<double>() > 0);
    }
}
