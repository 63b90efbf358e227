// The outputs are decided and checked before the work, and written
// exactly as planned and reported (outputs.h). Runs the real binary.
#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/image_io.h"
#include "tests/coordinator/cli.h"

using namespace lumenfarm;
using namespace lumenfarm::test;
namespace fs = std::filesystem;

namespace {

// A fresh empty folder under the temp folder.
fs::path Folder(const std::string& name) {
    const fs::path d =
        fs::temp_directory_path() / (name + "_" + std::to_string(getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

// Files left in `dir` whose name contains ".tmp-" (a half-written output).
int Leftovers(const fs::path& dir) {
    int n = 0;
    for (const auto& e : fs::directory_iterator(dir))
        n += Has(e.path().filename().string(), ".tmp-");
    return n;
}

// Runs the binary with files limited to `max_file_bytes` (SIGXFSZ ignored, so a write
// past it fails with EFBIG, like a full disk), output through a pipe, which the limit
// spares.
Result RunWithFileLimit(const std::vector<std::string>& args, rlim_t max_file_bytes) {
    int fds[2];
    REQUIRE(pipe(fds) == 0);
    const pid_t pid = fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
        dup2(fds[1], 1);
        dup2(fds[1], 2);
        close(fds[0]);
        signal(SIGXFSZ, SIG_IGN);
        const rlimit lim{max_file_bytes, max_file_bytes};
        setrlimit(RLIMIT_FSIZE, &lim);
        std::vector<char*> argv{const_cast<char*>(LUMENFARM_BIN)};
        for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
        argv.push_back(nullptr);
        execv(LUMENFARM_BIN, argv.data());
        _exit(127);
    }
    close(fds[1]);
    std::string out;
    char buf[4096];
    for (ssize_t n; (n = read(fds[0], buf, sizeof(buf))) > 0;) out.append(buf, size_t(n));
    close(fds[0]);
    int status = 0;
    waitpid(pid, &status, 0);
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

const std::string kSmall = " --iterations 1 --width 8 --height 6 --no-progress ";

}  // namespace

TEST_CASE("an --out into a missing folder is refused before any rendering",
          "[cli][outputs]") {
    const std::string out = "/nonexistent_lf_dir/sub/img.exr";
    for (const char* mode : {"--in-process", "--workers 1"}) {
        INFO(mode);
        const Result r = Run("render " + kMixed + kSmall + mode + " --out " + out);
        INFO(r.output);
        CHECK(r.code == 2);
        CHECK(Has(r.output, "/nonexistent_lf_dir/sub"));
        CHECK(Has(r.output, "does not exist"));
        CHECK_FALSE(Has(r.output, "iterations in"));  // nothing was rendered
        CHECK_FALSE(Has(r.output, "loaded and built"));
    }
    // submit checks before it sends: no coordinator is needed to see the refusal.
    const Result r = Run(
        "submit --coordinator tcp://127.0.0.1:9 " + kMixed + " --wait-s 1 --out " + out,
        30);
    INFO(r.output);
    CHECK(r.code == 2);
    CHECK(Has(r.output, "does not exist"));
    // The report's folder is checked the same way.
    const Result rep = Run("render " + kMixed + kSmall + "--in-process --out " +
                           Tmp("lf_out_ok.exr") + " --report /nonexistent_lf_dir/r.json");
    CHECK(rep.code == 2);
    CHECK(Has(rep.output, "--report /nonexistent_lf_dir/r.json"));
}

TEST_CASE("an --out NAME.png writes only the PNG, and the log and report say so",
          "[cli][outputs]") {
    for (const char* mode : {"--in-process", "--workers 1"}) {
        INFO(mode);
        const fs::path dir = Folder("lf_out_png");
        const std::string png = (dir / "img.png").string();
        const Result r = Run("render " + kMixed + kSmall + mode + " --out " + png);
        INFO(r.output);
        REQUIRE(r.code == 0);
        CHECK(ReadImage(png).width == 8);
        CHECK_FALSE(fs::exists(dir / "img.exr"));
        CHECK_FALSE(Has(r.output, ".exr"));
        const auto rep = nlohmann::json::parse(std::ifstream(dir / "img.json"));
        CHECK(rep["outputs"] ==
              nlohmann::json({{"png", png}, {"report", (dir / "img.json").string()}}));
        CHECK(Leftovers(dir) == 0);
        if (std::string(mode) == "--in-process")
            CHECK(Has(r.output, "wrote " + png + ", " + (dir / "img.json").string()));
    }
    // EXR: the EXR, its PNG preview and the report, each listed.
    const fs::path dir = Folder("lf_out_exr");
    const Result r = Run("render " + kMixed + kSmall + "--in-process --out " +
                         (dir / "a.exr").string());
    REQUIRE(r.code == 0);
    CHECK(Has(r.output, "wrote " + (dir / "a.exr").string() + ", " +
                            (dir / "a.png").string() + ", " + (dir / "a.json").string()));
    const auto rep = nlohmann::json::parse(std::ifstream(dir / "a.json"));
    CHECK(rep["outputs"]["exr"] == (dir / "a.exr").string());
    CHECK(rep["outputs"]["png"] == (dir / "a.png").string());
}

TEST_CASE(
    "unknown image formats and a non-JSON report are refused, naming the known ones",
    "[cli][outputs]") {
    Result r = Run("render " + kMixed + kSmall + "--out " + Tmp("lf_out.tiff"));
    CHECK(r.code == 2);
    CHECK(Has(r.output, "--out"));
    CHECK(Has(r.output, ".exr"));
    CHECK(Has(r.output, ".png"));
    r = Run("render " + kMixed + kSmall + "--out " + Tmp("lf_out.exr") + " --report " +
            Tmp("lf_out.txt"));
    CHECK(r.code == 2);
    CHECK(Has(r.output, "--report"));
    CHECK(Has(r.output, ".json"));
}

TEST_CASE("two outputs naming one file are refused, also through links",
          "[cli][outputs]") {
    const fs::path dir = Folder("lf_out_same");
    const std::string exr = (dir / "same.exr").string();
    std::ofstream(exr) << "keep";
    // Same name: the report must be .json, so this is refused as a format.
    Result r = Run("render " + kMixed + kSmall + "--in-process --out " + exr +
                   " --report " + exr);
    INFO(r.output);
    CHECK(r.code == 2);
    CHECK(Has(r.output, "--report " + exr));
    CHECK(ReadText(exr) == "keep");
    // Through a symlink (the file need not exist yet).
    fs::create_symlink(dir / "other.exr", dir / "link.json");
    r = Run("render " + kMixed + kSmall + "--in-process --out " +
            (dir / "other.exr").string() + " --report " + (dir / "link.json").string());
    CHECK(r.code == 2);
    CHECK(Has(r.output, "same file"));
    // A hard link to the EXR.
    fs::create_hard_link(exr, dir / "hard.json");
    r = Run("render " + kMixed + kSmall + "--in-process --out " + exr + " --report " +
            (dir / "hard.json").string());
    CHECK(r.code == 2);
    CHECK(Has(r.output, "same file"));
    CHECK(ReadText(exr) == "keep");
    // Nothing rendered in the farm or by submit either.
    r = Run("render " + kMixed + kSmall + "--workers 1 --out " + exr + " --report " +
            (dir / "hard.json").string());
    CHECK(r.code == 2);
    CHECK(Has(r.output, "same file"));
    r = Run("submit --coordinator tcp://127.0.0.1:9 --wait-s 1 " + kMixed + " --out " +
                exr + " --report " + (dir / "hard.json").string(),
            30);
    CHECK(r.code == 2);
    CHECK(Has(r.output, "same file"));
    CHECK(ReadText(exr) == "keep");
}

TEST_CASE(
    "a device as an output is refused, and a failed write is an error, never 'wrote'",
    "[cli][outputs]") {
    Result r = Run("render " + kMixed + kSmall + "--in-process --out " +
                   Tmp("lf_out_d.exr") + " --report /dev/full");
    INFO(r.output);
    CHECK(r.code == 2);
    CHECK(Has(r.output, "--report /dev/full"));
    CHECK_FALSE(Has(r.output, "iterations in"));
    // A device behind a .json name (or any existing non-regular file) is refused as such.
    const fs::path ddir = Folder("lf_out_dev");
    fs::create_symlink("/dev/full", ddir / "full.json");
    r = Run("render " + kMixed + kSmall + "--in-process --out " + Tmp("lf_out_d.exr") +
            " --report " + (ddir / "full.json").string());
    CHECK(r.code == 2);
    CHECK(Has(r.output, "--report " + (ddir / "full.json").string() + " is a device"));
    CHECK_FALSE(Has(r.output, "iterations in"));
    // A write that fails at the end (here: past a 512-byte file size limit, as on a full
    // disk). The 1x1 images (about 340 and 70 bytes) fit, the report (about 700) does
    // not: it must not be left short and called written.
    for (const char* mode : {"--in-process", "--workers=1"}) {
        INFO(mode);
        const fs::path dir = Folder("lf_out_full");
        const std::string exr = (dir / "f.exr").string();
        std::vector<std::string> args = {
            "render",   kMixed, "--iterations",  "1",     "--width", "1",
            "--height", "1",    "--no-progress", "--out", exr};
        if (std::string(mode) == "--in-process")
            args.push_back("--in-process");
        else
            args.insert(args.end(), {"--workers", "1"});
        r = RunWithFileLimit(args, 512);
        INFO(r.output);
        CHECK(r.code == 1);
        CHECK(Has(r.output, (dir / "f.json").string()));
        CHECK_FALSE(Has(r.output, "wrote " + exr));
        CHECK_FALSE(fs::exists(dir / "f.json"));  // no short report in its place
        CHECK(Leftovers(dir) == 0);
        CHECK(ReadImage(exr).width == 1);  // the images that did fit are kept
    }
}
