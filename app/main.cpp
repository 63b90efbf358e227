// `lumenfarm`: parses the command line and wires the parts together, nothing more.
#include <malloc.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>

#include "app/farm.h"
#include "app/jobs_client.h"
#include "app/options.h"
#include "app/study.h"
#include "app/usage.h"
#include "coordinator/compare.h"
#include "coordinator/local_render.h"
#include "coordinator/outputs.h"
#include "coordinator/snapshots.h"
#include "http/http_server.h"
#include "net/router_transport.h"
#include "proto/messages.h"
#include "util/process.h"
#include "worker/device.h"
#include "worker/worker.h"

namespace {

using namespace lumenfarm;

void OnSignal(int sig) {
    g_stop_signal.store(sig);
    g_stop_requested.store(true);
    g_worker_stop.store(true);
}

void OnSuspendSignal(int sig) {
    g_stop_signal.store(sig);
    g_suspend_requested.store(true);
}

// 128 + the stop signal's number (130 after SIGINT, 143 after SIGTERM), 130 if unknown.
int StoppedExitCode() {
    const int sig = g_stop_signal.load();
    return 128 + (sig ? sig : SIGINT);
}

// --http HOST:PORT, checked now; a non-loopback host needs --public (CheckHttpPublic).
std::string HttpFlag(ArgList& args, const std::string& a) {
    const std::string v = args.Value(a);
    try {
        ParseHttpAddress(v);
    } catch (const std::invalid_argument& e) {
        throw UsageError(a + ": " + e.what());
    }
    return v;
}

void CheckHttpPublic(const std::string& http, bool allow_public) {
    if (!http.empty() && !allow_public && !IsLoopback(ParseHttpAddress(http)))
        throw UsageError("--http " + http +
                         " is not a loopback address; add --public to serve the "
                         "status page to the network");
}

uint64_t MemoryBudgetFlag(ArgList& args, const std::string& a) {
    return uint64_t(args.Int(a, 1, int64_t(1) << 30)) << 20;
}

// Flags of the farm's scheduler; true if `a` was one.
bool FarmFlag(ArgList& args, const std::string& a, SchedulerConfig& cfg) {
    if (a == "--heartbeat-ms")
        cfg.heartbeat_s = double(args.Int(a, 10, 600000)) / 1000;
    else if (a == "--lease-ms")
        cfg.lease_s = double(args.Int(a, 10, 86400000)) / 1000;
    else if (a == "--flush-ms")
        cfg.flush_interval_s = double(args.Int(a, 1, 3600000)) / 1000;
    else if (a == "--credits")
        cfg.credits = uint32_t(args.Int(a, 1, 64));
    else if (a == "--drain-s")
        cfg.drain_timeout_s = args.Real(a, 0, 86400);
    else if (a == "--refused-s")
        cfg.refused_timeout_s = args.Real(a, 0, 86400);
    else if (a == "--ready-s")
        cfg.ready_timeout_s = args.Real(a, 0.1, 86400);
    else if (a == "--memory-budget-mib")
        cfg.memory_budget_bytes = MemoryBudgetFlag(args, a);
    else
        return false;
    return true;
}

// The flags `render` and `submit` share; true if `a` was one.
bool RenderFlag(ArgList& args, const std::string& a, RenderJob& job,
                bool& have_iterations) {
    if (a == "--algo") {
        try {
            job.settings.algorithm = ParseAlgorithm(args.Value(a));
        } catch (const std::invalid_argument& e) {
            throw UsageError(std::string("--algo: ") + e.what());
        }
    } else if (a == "--iterations") {
        job.iterations = uint64_t(args.Int(a, 1, int64_t(1) << 39));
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
        job.settings.max_depth = int(args.Int(a, 1, 65535));
    } else if (a == "--rr-depth") {
        job.settings.rr_depth = int(args.Int(a, 1, 65535));
    } else if (a == "--radius") {
        job.settings.radius = float(args.Real(a, 1e-7, 1.0));
    } else if (a == "--alpha") {
        job.settings.alpha = float(args.Real(a, 1e-6, 1.0));
    } else if (a == "--threads") {
        job.threads = int(args.Int(a, 1, 4096));
    } else if (a == "--out" || a == "-o") {
        job.out = args.Value(a);
    } else if (a == "--report") {
        job.report = args.Value(a);
    } else if (a == "--no-progress") {
        job.progress = false;
    } else if (a == "--target-error") {
        job.target_error = args.Real(a, 1e-30, 1e29);
    } else if (a == "--target-rmse") {
        job.target_rmse = true;
    } else if (a == "--snapshot-at") {
        try {
            job.snapshot_at = ParseSnapshotTimes(args.Value(a));
        } catch (const std::invalid_argument& e) {
            throw UsageError(std::string("--snapshot-at: ") + e.what());
        }
    } else if (a == "--snapshot-dir") {
        job.snapshot_dir = args.Value(a);
    } else if (a == "--progress-s") {
        job.progress_s = args.Real(a, 0.05, 86400);
    } else {
        return false;
    }
    return true;
}

void FinishRenderFlags(RenderJob& job, bool have_scene, bool have_iterations) {
    if (!have_scene) throw UsageError("give a SCENE.json");
    if ((job.settings.width > 0) != (job.settings.height > 0))
        throw UsageError("give both --width and --height, or neither");
    if (have_iterations && job.time_budget > 0)
        throw UsageError("give --iterations or --time, not both");
    if (job.target_rmse && job.target_error <= 0)
        throw UsageError("--target-rmse needs --target-error E");
    if (job.snapshot_at.empty() != job.snapshot_dir.empty())
        throw UsageError("give --snapshot-at and --snapshot-dir together");
    if (!have_iterations && job.time_budget <= 0 && job.target_error <= 0)
        job.iterations = 64;
    // Every output is checked now, before any work (outputs.h).
    PlanOutputs(job);
}

// --threads against the cores the threads can run on: more would be reported, not run.
void CheckThreads(int threads, int cores, const std::string& which) {
    if (threads > cores)
        throw UsageError("--threads: " + std::to_string(threads) + " is outside [1, " +
                         std::to_string(cores) + "] (" + which + ")");
}

void TakeScene(const std::string& a, RenderJob& job, bool& have_scene) {
    if (!a.empty() && a[0] == '-') throw UsageError("unknown option '" + a + "'");
    if (have_scene) throw UsageError("more than one scene given ('" + a + "')");
    job.scene_path = a;
    have_scene = true;
}

// `--devices 0-3:4-5`: one worker per colon-separated core list, each inside the allowed
// CPUs and no core in two devices.
std::vector<std::vector<int>> ParseDevices(const std::string& text) {
    std::vector<std::vector<int>> devices;
    const std::vector<int> allowed = AllowedCores();
    std::vector<int> used;
    size_t start = 0;
    while (start <= text.size()) {
        const size_t end = std::min(text.find(':', start), text.size());
        std::vector<int> cores;
        try {
            cores = ParseCoreList(text.substr(start, end - start));
        } catch (const std::invalid_argument& e) {
            throw UsageError(std::string("--devices: ") + e.what());
        }
        for (int c : cores) {
            if (std::find(allowed.begin(), allowed.end(), c) == allowed.end())
                throw UsageError("--devices: core " + std::to_string(c) +
                                 " is not one this process may use (" +
                                 FormatCoreList(allowed) + ")");
            if (std::find(used.begin(), used.end(), c) != used.end())
                throw UsageError("--devices: core " + std::to_string(c) +
                                 " is in two devices");
            used.push_back(c);
        }
        devices.push_back(cores);
        start = end + 1;
    }
    return devices;
}

int Render(ArgList& args) {
    RenderJob job;
    SchedulerConfig cfg;
    bool have_scene = false, have_iterations = false, in_process = false;
    bool allow_public = false;
    std::string http;
    int workers = -1;                       // one per NUMA node
    std::vector<std::vector<int>> devices;  // --devices: one worker per core list
    while (!args.Done()) {
        const std::string a = args.Next();
        if (RenderFlag(args, a, job, have_iterations) || FarmFlag(args, a, cfg)) continue;
        if (a == "--workers")
            workers = int(args.Int(a, 0, 1024));
        else if (a == "--devices")
            devices = ParseDevices(args.Value(a));
        else if (a == "--in-process")
            in_process = true;
        else if (a == "--http")
            http = HttpFlag(args, a);
        else if (a == "--public")
            allow_public = true;
        else
            TakeScene(a, job, have_scene);
    }
    FinishRenderFlags(job, have_scene, have_iterations);
    if (!job.snapshot_at.empty()) {
        try {
            CheckSnapshotDir(job.snapshot_dir);
        } catch (const std::invalid_argument& e) {
            throw UsageError(std::string("--snapshot-dir: ") + e.what());
        }
    }
    CheckHttpPublic(http, allow_public);
    if (!http.empty() && (in_process || workers == 0))
        throw UsageError("--http serves the farm's status page: not with --in-process");
    job.memory_budget_bytes = cfg.memory_budget_bytes;
    if (!devices.empty() && (in_process || workers >= 0))
        throw UsageError("give --devices, --workers or --in-process, one of them");
    if (!devices.empty()) {
        size_t cores = SIZE_MAX;
        for (const auto& d : devices) cores = std::min(cores, d.size());
        CheckThreads(job.threads, int(cores), "the cores of the smallest of --devices");
    } else if (in_process || workers == 0) {
        CheckThreads(job.threads, AllowedCPUCount(), "the CPUs this process may use");
    } else if (workers > 0) {
        CheckThreads(job.threads, std::max(1, AllowedCPUCount() / workers),
                     "the cores of each of the " + std::to_string(workers) + " workers");
    } else {
        size_t cores = SIZE_MAX;
        for (const DeviceBinding& d : NumaDevices())
            cores = std::min(cores, d.cores.size());
        CheckThreads(job.threads, int(cores), "the cores of each NUMA node's worker");
    }
    std::signal(SIGINT, OnSignal);
    std::signal(SIGTERM, OnSignal);
    const RenderOutcome out =
        !devices.empty() ? RunFarmRenderOn(job, devices, cfg, "/proc/self/exe", http)
        : (in_process || workers == 0)
            ? RunLocalRender(job)
            : RunFarmRender(job, workers, cfg, "/proc/self/exe", http);
    return out.interrupted ? StoppedExitCode() : 0;
}

int Coordinator(ArgList& args) {
    SchedulerConfig cfg;
    CoordinatorOptions opt;
    bool allow_public = false;
    while (!args.Done()) {
        const std::string a = args.Next();
        if (FarmFlag(args, a, cfg)) continue;
        if (a == "--bind")
            opt.bind = CheckEndpoint(a, args.Value(a), true);
        else if (a == "--public")
            allow_public = true;
        else if (a == "--checkpoint")
            opt.checkpoint_dir = args.Value(a);
        else if (a == "--checkpoint-s")
            opt.checkpoint_s = args.Real(a, 0, 86400);
        else if (a == "--curve-keys")
            opt.curve_keys = args.Value(a);
        else if (a == "--assets")
            cfg.assets_path = args.Value(a);
        else if (a == "--http")
            opt.http = HttpFlag(args, a);
        else
            throw UsageError("unknown option '" + a + "'");
    }
    CheckHttpPublic(opt.http, allow_public);
    if (!opt.curve_keys.empty() && !CurveAvailable())
        throw UsageError("--curve-keys: this libzmq has no CURVE support");
    if (!allow_public && !IsLocalEndpoint(opt.bind))
        throw UsageError("--bind " + opt.bind +
                         " is not a loopback address; add --public to "
                         "serve the network");
    std::signal(SIGINT, OnSignal);
    std::signal(SIGTERM, opt.checkpoint_dir.empty() ? OnSignal : OnSuspendSignal);
    return RunCoordinator(opt, cfg);
}

int Worker(ArgList& args) {
    WorkerOptions opt;
    std::vector<int> cores;
    int numa_node = -1;
    while (!args.Done()) {
        const std::string a = args.Next();
        if (a == "--connect")
            opt.connect = CheckEndpoint(a, args.Value(a), false);
        else if (a == "--cores") {
            try {
                cores = ParseCoreList(args.Value(a));
            } catch (const std::invalid_argument& e) {
                throw UsageError(std::string("--cores: ") + e.what());
            }
        } else if (a == "--numa-node")
            numa_node = int(args.Int(a, 0, 4095));
        else if (a == "--threads")
            opt.threads = int(args.Int(a, 1, 4096));
        else if (a == "--name")
            opt.name = args.Value(a);
        else if (a == "--credits")
            opt.credits = uint32_t(args.Int(a, 1, 64));
        else if (a == "--assets")
            opt.assets = args.Value(a);
        else if (a == "--curve-keys")
            opt.curve_keys = args.Value(a);
        else if (a == "--memory-budget-mib")
            opt.memory_budget_bytes = MemoryBudgetFlag(args, a);
        else if (a == "--stop-s")
            opt.stop_timeout_s = args.Real(a, 0, 86400);
        else if (a == "--cache")
            opt.cache_dir = args.Value(a);
        else if (a == "--fetch-stall-s")
            opt.fetch_stall_s = args.Real(a, 0.1, 86400);
        else if (a == "--serve") {
            // Colon-separated folders; each must exist (a typo would refuse every job).
            const std::string v = args.Value(a);
            size_t start = 0;
            while (start <= v.size()) {
                const size_t end = std::min(v.find(':', start), v.size());
                const std::string dir = v.substr(start, end - start);
                if (!dir.empty()) {
                    std::error_code ec;
                    if (!std::filesystem::is_directory(dir, ec))
                        throw UsageError("--serve: " + dir + " is not a folder");
                    opt.serve.push_back(std::filesystem::canonical(dir).string());
                }
                start = end + 1;
            }
            if (opt.serve.empty()) throw UsageError("--serve: give at least one folder");
        } else
            throw UsageError("unknown option '" + a + "'");
    }
    if (opt.connect.empty()) throw UsageError("worker needs --connect ADDR");
    if (!cores.empty() && numa_node >= 0) throw UsageError("give --cores or --numa-node");
    opt.device = ResolveDevice(cores, numa_node);
    CheckThreads(
        opt.threads, int(opt.device.cores.size()),
        "the cores of this worker's device, " + FormatCoreList(opt.device.cores));
    std::signal(SIGINT, OnSignal);
    std::signal(SIGTERM, OnSignal);
    const int code = RunWorker(opt);
    return code == 0 && g_stop_signal.load() ? StoppedExitCode() : code;
}

// submit --client-id: a short plain name (it becomes part of a ZeroMQ routing id).
std::string ClientIdFlag(const std::string& v) {
    const bool plain = std::all_of(v.begin(), v.end(), [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' ||
               c == '-';
    });
    if (v.empty() || v.size() > 64 || !plain)
        throw UsageError("--client-id: '" + v +
                         "' is not 1 to 64 letters, digits, '.', '_' or '-'");
    return v;
}

int Submit(ArgList& args) {
    RenderJob job;
    std::string coordinator;
    double wait_s = 60, hint_s = 5;
    std::string curve_keys, client_id;
    bool have_scene = false, have_iterations = false;
    while (!args.Done()) {
        const std::string a = args.Next();
        if (a == "--threads")
            throw UsageError(
                "--threads is not a submit flag: each worker's own --threads sets "
                "its threads");
        if (RenderFlag(args, a, job, have_iterations)) continue;
        if (a == "--coordinator")
            coordinator = CheckEndpoint(a, args.Value(a), false);
        else if (a == "--wait-s")
            wait_s = args.Real(a, 1, 86400);
        else if (a == "--hint-s")
            hint_s = args.Real(a, 0.1, 86400);
        else if (a == "--curve-keys")
            curve_keys = args.Value(a);
        else if (a == "--client-id")
            client_id = ClientIdFlag(args.Value(a));
        else if (a == "--priority")
            job.priority = int32_t(args.Int(a, msg::kMinPriority, msg::kMaxPriority));
        else
            TakeScene(a, job, have_scene);
    }
    if (coordinator.empty()) throw UsageError("submit needs --coordinator ADDR");
    FinishRenderFlags(job, have_scene, have_iterations);
    std::signal(SIGINT, OnSignal);
    std::signal(SIGTERM, OnSignal);
    return RunSubmit(coordinator, job, wait_s, curve_keys, hint_s, client_id);
}

// The flags `status`, `jobs` and `cancel` share; true if `a` was one.
bool ClientFlag(ArgList& args, const std::string& a, std::string& coordinator,
                std::string& curve_keys, double& wait_s) {
    if (a == "--coordinator")
        coordinator = CheckEndpoint(a, args.Value(a), false);
    else if (a == "--curve-keys")
        curve_keys = args.Value(a);
    else if (a == "--wait-s")
        wait_s = args.Real(a, 0.1, 86400);
    else
        return false;
    return true;
}

int Status(ArgList& args) {
    std::string coordinator, curve_keys;
    double wait_s = 5;
    while (!args.Done()) {
        const std::string a = args.Next();
        if (!ClientFlag(args, a, coordinator, curve_keys, wait_s))
            throw UsageError("unknown option '" + a + "'");
    }
    if (coordinator.empty()) throw UsageError("status needs --coordinator ADDR");
    std::signal(SIGINT, OnSignal);
    std::signal(SIGTERM, OnSignal);
    return RunStatus(coordinator, wait_s, curve_keys);
}

int Compare(ArgList& args) {
    std::vector<std::string> files;
    bool json = false;
    while (!args.Done()) {
        const std::string a = args.Next();
        if (a == "--json")
            json = true;
        else if (!a.empty() && a[0] == '-')
            throw UsageError("unknown option '" + a + "'");
        else
            files.push_back(a);
    }
    if (files.size() != 2) throw UsageError("compare needs IMAGE.exr REFERENCE.exr");
    const ImageDifference d = CompareImageFiles(files[0], files[1]);
    if (json)
        std::printf("%s\n", CompareJson(files[0], files[1], d).dump().c_str());
    else
        std::printf("rmse %.6g\nrel_mse %.6g\nmax_abs_diff %.6g\n", d.rmse, d.rel_mse,
                    d.max_abs_diff);
    return 0;
}

int Jobs(ArgList& args) {
    std::string coordinator, curve_keys;
    double wait_s = 5;
    bool json = false;
    while (!args.Done()) {
        const std::string a = args.Next();
        if (ClientFlag(args, a, coordinator, curve_keys, wait_s)) continue;
        if (a == "--json")
            json = true;
        else
            throw UsageError("unknown option '" + a + "'");
    }
    if (coordinator.empty()) throw UsageError("jobs needs --coordinator ADDR");
    std::signal(SIGINT, OnSignal);
    std::signal(SIGTERM, OnSignal);
    return RunJobs(coordinator, json, wait_s, curve_keys);
}

int Cancel(ArgList& args) {
    std::string coordinator, curve_keys;
    double wait_s = 5;
    uint64_t id = 0;
    while (!args.Done()) {
        const std::string a = args.Next();
        if (ClientFlag(args, a, coordinator, curve_keys, wait_s)) continue;
        if (a.empty() || a[0] == '-' || id != 0)
            throw UsageError("unknown option '" + a + "'");
        size_t used = 0;
        try {
            id = std::stoull(a, &used);
        } catch (const std::exception&) {
            used = 0;
        }
        if (used != a.size() || id == 0)
            throw UsageError("cancel: '" + a + "' is not a job id (a positive integer)");
    }
    if (id == 0) throw UsageError("cancel needs a job ID");
    if (coordinator.empty()) throw UsageError("cancel needs --coordinator ADDR");
    std::signal(SIGINT, OnSignal);
    std::signal(SIGTERM, OnSignal);
    return RunCancel(coordinator, id, wait_s, curve_keys);
}

// `lumenfarm help [VERB]`.
int Help(ArgList& args) {
    if (args.Done()) {
        std::fputs(FullUsage().c_str(), stdout);
        return 0;
    }
    const std::string verb = args.Next();
    const char* usage = VerbUsage(verb);
    if (!usage || !args.Done())
        throw UsageError("help: give one of: " + std::string(VerbNames()));
    std::fputs(usage, stdout);
    return 0;
}

// `lumenfarm VERB ... --help` (or -h) anywhere among VERB's arguments.
bool AsksForHelp(int argc, char** argv) {
    for (int i = 2; i < argc; ++i)
        if (!std::strcmp(argv[i], "--help") || !std::strcmp(argv[i], "-h")) return true;
    return false;
}

int Keygen(ArgList& args) {
    std::string dir, name = "client";
    while (!args.Done()) {
        const std::string a = args.Next();
        if (a == "--name")
            name = args.Value(a);
        else if (!a.empty() && a[0] != '-' && dir.empty())
            dir = a;
        else
            throw UsageError("unknown option '" + a + "'");
    }
    if (dir.empty()) throw UsageError("keygen needs a folder");
    if (name.empty() || name.find('/') != std::string::npos)
        throw UsageError("--name: a plain file name");
    GenerateCurveKeys(dir, name);
    std::printf("wrote %s/%s.key and %s/%s.pub\n", dir.c_str(), name.c_str(), dir.c_str(),
                name.c_str());
    return 0;
}

int Study(ArgList& args) {
    std::string plan, out, references;
    bool dry_run = false;
    while (!args.Done()) {
        const std::string a = args.Next();
        if (a == "--out")
            out = args.Value(a);
        else if (a == "--references")
            references = args.Value(a);
        else if (a == "--dry-run")
            dry_run = true;
        else if (!a.empty() && a[0] != '-' && plan.empty())
            plan = a;
        else
            throw UsageError("unknown option '" + a + "'");
    }
    if (plan.empty()) throw UsageError("study needs a PLAN.json");
    if (out.empty()) throw UsageError("study needs --out DIR");
    std::signal(SIGINT, OnSignal);
    std::signal(SIGTERM, OnSignal);
    return RunStudy(plan, out, references, dry_run);
}

}  // namespace

int main(int argc, char** argv) {
    // Logs go to stderr, so that data on stdout (status, jobs) stays parseable.
    spdlog::set_default_logger(spdlog::stderr_color_mt("lumenfarm"));
    spdlog::set_pattern("[%Y-%m-%d %H:%M:%S.%e] [%^%l%$] %v");
    // Pixel frames are ~19 MB and come and go about once a second: keep them in the heap
    // rather than mapping, faulting in and zeroing fresh pages for each (glibc's dynamic
    // threshold otherwise trims them back to the system).
    mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc's upper limit on 64-bit hosts
    mallopt(M_TRIM_THRESHOLD, 512 << 20);
    if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
        std::fputs(FullUsage().c_str(), argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    const std::string cmd = argv[1];
    if (VerbUsage(cmd) && AsksForHelp(argc, argv)) {
        std::fputs(VerbUsage(cmd), stdout);
        return 0;
    }
    try {
        ArgList args(argc, argv, 2);
        if (cmd == "--version") {
            std::printf("lumenfarm %s\n", LUMENFARM_VERSION);
            return 0;
        }
        if (cmd == "render") return Render(args);
        if (cmd == "coordinator") return Coordinator(args);
        if (cmd == "worker") return Worker(args);
        if (cmd == "submit") return Submit(args);
        if (cmd == "status") return Status(args);
        if (cmd == "keygen") return Keygen(args);
        if (cmd == "study") return Study(args);
        if (cmd == "compare") return Compare(args);
        if (cmd == "jobs") return Jobs(args);
        if (cmd == "cancel") return Cancel(args);
        if (cmd == "help") return Help(args);
        throw UsageError("unknown command '" + cmd + "'");
    } catch (const UsageError& e) {
        const char* usage = VerbUsage(cmd);
        std::fprintf(stderr, "lumenfarm: %s\n(run 'lumenfarm %s' for usage)\n", e.what(),
                     usage ? (cmd + " --help").c_str() : "help");
        return 2;
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "lumenfarm: out of memory (see --memory-budget-mib)\n");
        return 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "lumenfarm: %s\n", e.what());
        return 1;
    }
}
