// The command line's refusals: each names the flag or file and says what
// would be accepted. Runs the real binary; commands that the old code would have left
// running are bounded by the helper's timeout.
#include <catch2/catch.hpp>
#include <filesystem>

#include "coordinator/local_render.h"
#include "tests/coordinator/cli.h"
#include "util/process.h"

using namespace lumenfarm;
using namespace lumenfarm::test;
namespace fs = std::filesystem;

namespace {

const std::string kSmall =
    " --iterations 1 --width 8 --height 6 --no-progress --in-process ";

}  // namespace

TEST_CASE("a real flag's range is printed with its small bound readable",
          "[cli][messages]") {
    const Result r = Run("render " + kMixed + " --algo vcm --radius 1000 --iterations 1");
    INFO(r.output);
    CHECK(r.code == 2);
    CHECK(Has(r.output, "--radius: '1000' is not a number in [1e-07, 1]"));
}

TEST_CASE("a missing CURVE key folder or file is named as missing", "[cli][messages]") {
    Result r =
        Run("coordinator --bind tcp://127.0.0.1:* --curve-keys /nonexistent_lf_keys", 20);
    INFO(r.output);
    if (Has(r.output, "no CURVE support"))
        SUCCEED("this libzmq has no CURVE");
    else {
        CHECK(r.code == 1);
        CHECK(Has(r.output, "/nonexistent_lf_keys"));
        CHECK(Has(r.output, "does not exist"));
        CHECK_FALSE(Has(r.output, "not a CURVE key"));
        // A folder without the key file.
        const fs::path dir =
            fs::temp_directory_path() / ("lf_keys_" + std::to_string(getpid()));
        fs::create_directories(dir);
        r = Run("coordinator --bind tcp://127.0.0.1:* --curve-keys " + dir.string(), 20);
        CHECK(r.code == 1);
        CHECK(Has(r.output, (dir / "coordinator.key").string() + ": no such key file"));
        r = Run("status --coordinator tcp://127.0.0.1:9 --curve-keys " + dir.string(),
                20);
        CHECK(r.code == 1);
        CHECK(Has(r.output, (dir / "coordinator.pub").string() + ": no such key file"));
        fs::remove_all(dir);
    }
}

TEST_CASE("endpoints are checked before binding or connecting", "[cli][messages]") {
    // Port 99999 used to bind a random port and serve there.
    Result r = Run("coordinator --bind tcp://127.0.0.1:99999", 10);
    INFO(r.output);
    CHECK(r.code == 2);
    CHECK(Has(r.output, "--bind tcp://127.0.0.1:99999"));
    CHECK(Has(r.output, "[1, 65535]"));
    r = Run("coordinator --bind tcp://127.0.0.1:0", 10);
    CHECK(r.code == 2);
    r = Run("coordinator --bind 127.0.0.1:5555", 10);
    CHECK(r.code == 2);
    CHECK(Has(r.output, "ipc://PATH"));
    // A bind host name is not an interface: refused with the advice, except localhost,
    // which means 127.0.0.1 (it used to fail with "No such device").
    r = Run("coordinator --bind tcp://nosuchhost.example:5555 --public", 10);
    CHECK(r.code == 2);
    CHECK(Has(r.output, "127.0.0.1"));
    r = Run("coordinator --bind tcp://localhost:*", 2);
    CHECK(r.code == 124);  // still serving when the timeout stopped it
    CHECK(Has(r.output, "listening on tcp://127.0.0.1:"));
    // The same check for --connect and --coordinator (a port, never *).
    r = Run("worker --connect tcp://127.0.0.1:99999", 10);
    CHECK(r.code == 2);
    CHECK(Has(r.output, "--connect"));
    r = Run("worker --connect tcp://127.0.0.1:*", 10);
    CHECK(r.code == 2);
    r = Run("submit --coordinator tcp://127.0.0.1:70000 " + kMixed, 10);
    CHECK(r.code == 2);
    CHECK(Has(r.output, "--coordinator"));
    r = Run("status --coordinator localhost:5555", 10);
    CHECK(r.code == 2);
    CHECK(Has(r.output, "--coordinator"));
}

TEST_CASE("a thread count beyond the usable cores is refused with the accepted range",
          "[cli][messages]") {
    const std::string range = "[1, " + std::to_string(AllowedCPUCount()) + "]";
    Result r =
        Run("render " + kMixed + kSmall + "--threads 1000 --out " + Tmp("lf_msg_t.exr"));
    INFO(r.output);
    CHECK(r.code == 2);
    CHECK(Has(r.output, "--threads: 1000 is outside " + range));
    r = Run("render " + kMixed +
            " --iterations 1 --no-progress --workers 1 --threads 1000 "
            "--out " +
            Tmp("lf_msg_t.exr"));
    CHECK(r.code == 2);
    CHECK(Has(r.output, "--threads: 1000 is outside " + range));
    // The worker knows its device's cores.
    r = Run("worker --connect tcp://127.0.0.1:9 --threads 1000", 10);
    CHECK(r.code == 2);
    CHECK(Has(r.output, "--threads: 1000 is outside [1, "));
    // submit has no threads of its own to set: it used to take the flag and drop it.
    r = Run("submit --coordinator tcp://127.0.0.1:9 --threads 2 " + kMixed, 10);
    CHECK(r.code == 2);
    CHECK(Has(r.output, "--threads"));
    // Within the range it runs and reports the truth.
    r = Run("render " + kMixed + kSmall + "--threads 1 --out " + Tmp("lf_msg_t.exr"));
    CHECK(r.code == 0);
}
