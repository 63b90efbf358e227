// `lumenfarm`: parses the command line and wires the parts together, nothing more.
#include <spdlog/spdlog.h>

#include <csignal>
#include <cstdio>
#include <cstring>
#include <iostream>

#include "coordinator/local_render.h"
#include "coordinator/options.h"
#include "core/image_io.h"
#include "core/scene.h"

namespace {

using namespace lumenfarm;

constexpr const char* kUsage = R"(usage:
  lumenfarm render SCENE.json [--algo pt|bpt|vcm] [--iterations N | --time SECONDS]
                   [--width W --height H] [--seed S] [--max-depth D] [--rr-depth D]
                   [--workers N] [--threads T] [--out IMAGE.exr] [--report REPORT.json]
                   [--no-progress]
  lumenfarm --version

Renders SCENE.json in this process and writes IMAGE.exr (linear RGB, mean radiance), a
tone-mapped PNG beside it and a JSON report. Without a stop rule it renders 64 iterations.
SIGINT/SIGTERM stop after the current iteration and write what is finished.
)";

void OnSignal(int) { g_stop_requested.store(true); }

int Render(ArgList& args) {
    RenderJob job;
    bool have_scene = false, have_iterations = false;
    int workers = 1;
    while (!args.Done()) {
        const std::string a = args.Next();
        if (a == "--algo") {
            try {
                job.settings.algorithm = ParseAlgorithm(args.Value(a));
            } catch (const std::invalid_argument& e) {
                throw UsageError(std::string("--algo: ") + e.what());
            }
        } else if (a == "--iterations") {
            job.iterations = uint64_t(args.Int(a, 1, int64_t(1) << 40));
            have_iterations = true;
        } else if (a == "--time") {
            job.time_budget = args.Real(a, 1e-3, 1e9);
        } else if (a == "--width") {
            job.settings.width = int(args.Int(a, 1, 1 << 15));
        } else if (a == "--height") {
            job.settings.height = int(args.Int(a, 1, 1 << 15));
        } else if (a == "--seed") {
            job.settings.seed = uint64_t(args.Int(a, 0, INT64_MAX));
        } else if (a == "--max-depth") {
            job.settings.max_depth = int(args.Int(a, 1, 100000));
        } else if (a == "--rr-depth") {
            job.settings.rr_depth = int(args.Int(a, 1, 100000));
        } else if (a == "--workers") {
            workers = int(args.Int(a, 1, 1024));
        } else if (a == "--threads") {
            job.threads = int(args.Int(a, 1, 4096));
        } else if (a == "--out") {
            job.out = args.Value(a);
        } else if (a == "--report") {
            job.report = args.Value(a);
        } else if (a == "--no-progress") {
            job.progress = false;
        } else if (!a.empty() && a[0] == '-') {
            throw UsageError("unknown option '" + a + "'");
        } else if (!have_scene) {
            job.scene_path = a;
            have_scene = true;
        } else {
            throw UsageError("more than one scene given ('" + a + "')");
        }
    }
    if (!have_scene) throw UsageError("render needs a SCENE.json");
    if ((job.settings.width > 0) != (job.settings.height > 0))
        throw UsageError("give both --width and --height, or neither");
    if (have_iterations && job.time_budget > 0)
        throw UsageError("give --iterations or --time, not both");
    if (!have_iterations && job.time_budget <= 0) job.iterations = 64;
    if (workers != 1)
        throw UsageError("--workers " + std::to_string(workers) +
                         ": several workers need the farm, which is not implemented yet");
    std::signal(SIGINT, OnSignal);
    std::signal(SIGTERM, OnSignal);
    const RenderOutcome out = RunLocalRender(job);
    return out.interrupted ? 130 : 0;
}

}  // namespace

int main(int argc, char** argv) {
    spdlog::set_pattern("[%H:%M:%S.%e] [%^%l%$] %v");
    if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
        std::fputs(kUsage, argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    const std::string cmd = argv[1];
    try {
        ArgList args(argc, argv, 2);
        if (cmd == "--version") {
            std::printf("lumenfarm %s\n", LUMENFARM_VERSION);
            return 0;
        }
        if (cmd == "render") return Render(args);
        if (cmd == "coordinator" || cmd == "worker" || cmd == "submit" || cmd == "status")
            throw UsageError(cmd + ": the farm is not implemented yet");
        throw UsageError("unknown command '" + cmd + "'");
    } catch (const UsageError& e) {
        std::fprintf(stderr, "lumenfarm: %s\n(run 'lumenfarm --help' for usage)\n", e.what());
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "lumenfarm: %s\n", e.what());
        return 1;
    }
}
