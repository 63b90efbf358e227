#include "coordinator/local_render.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "coordinator/local_estimate.h"
#include "coordinator/outputs.h"
#include "coordinator/progress.h"
#include "coordinator/report.h"
#include "coordinator/snapshots.h"
#include "proto/content_hash.h"
#include "util/memory.h"
#include "util/process.h"

namespace lumenfarm {

std::atomic<bool> g_stop_requested{false};
std::atomic<int> g_stop_signal{0};

namespace {

#ifndef LUMENFARM_VERSION
#define LUMENFARM_VERSION "unknown"
#endif

using Clock = std::chrono::steady_clock;

std::string HostName() {
    char buf[256] = {};
    gethostname(buf, sizeof(buf) - 1);
    return buf;
}

// The CPUs this process may run on, as AllowedCPUCount counts them.
std::vector<uint32_t> AllowedCPUs() {
    cpu_set_t set;
    CPU_ZERO(&set);
    std::vector<uint32_t> cpus;
    if (sched_getaffinity(0, sizeof(set), &set) == 0)
        for (int c = 0; c < CPU_SETSIZE; ++c)
            if (CPU_ISSET(c, &set)) cpus.push_back(uint32_t(c));
    if (cpus.empty())
        for (int c = 0; c < AllowedCPUCount(); ++c) cpus.push_back(uint32_t(c));
    return cpus;
}

// The progress line of the in-process render (progress.h) after `done` iterations in
// `t` seconds.
ProgressFacts LocalProgress(const RenderJob& job, uint64_t done, double t) {
    ProgressFacts p;
    p.done = done;
    p.asked = job.iterations;
    p.budget_s = job.iterations ? 0 : job.time_budget;
    p.elapsed_s = t;
    p.it_per_s = t > 0 ? double(done) / t : 0;
    if (p.asked > 0 && p.it_per_s > 0)
        p.eta_s = double(p.asked - std::min(p.asked, done)) / p.it_per_s;
    else if (p.asked == 0)
        p.eta_s = std::max(0.0, p.budget_s - t);
    return p;
}

// Throws when a film of the settings' resolution, with the algorithm's per-pixel
// buffers, would not fit in the memory budget.
void CheckFilmFits(const std::string& what, const RenderSettings& st,
                   uint64_t memory_budget_bytes) {
    CheckMemoryBudget(what,
                      uint64_t(st.width) * uint64_t(st.height) *
                          (kLocalBytesPerPixel +
                           (st.algorithm == Algorithm::kPT ? 0 : kBidirBytesPerPixel)),
                      MemoryBudgetBytes(memory_budget_bytes),
                      "lower the resolution or raise --memory-budget-mib");
}

// Validates the job and checks, where the resolution is already known, that the film
// fits: all before the scene is read.
OutputPlan PlanLocalRender(const RenderJob& job) {
    if (job.iterations == 0 && job.time_budget <= 0 && job.target_error <= 0)
        throw std::invalid_argument(
            "give a stop rule: --iterations N, --time SECONDS or --target-error E");
    ValidateSettings(job.settings);
    if (!job.snapshot_at.empty()) CheckSnapshotDir(job.snapshot_dir);
    const OutputPlan plan = PlanOutputs(job);  // before the work, not after it
    if (job.settings.width > 0) {
        // The resolution is known: the film must fit before the scene is even read.
        const auto& st = job.settings;
        CheckFilmFits("a " + std::to_string(st.width) + "x" + std::to_string(st.height) +
                          " " + AlgorithmName(st.algorithm) + " render",
                      st, job.memory_budget_bytes);
    }
    return plan;
}

// Whether the target-error rule is checked after n iterations: after each of the first
// 64, then every floor(n / 64) (the estimate is a pass over the film; the error falls
// as 1/n, so a stop is at most 1/64 of the iterations, about 1.6 %, late). A function of
// n only, so the stop is the same in every run.
bool TargetCheckedAt(uint64_t n) { return n <= 64 || n % (n / 64) == 0; }

// After an iteration: the snapshots that are due, and the target-error rule (true: the
// target is reached).
bool AfterIteration(const RenderJob& job, const Film& film, const LocalHalves& halves,
                    SnapshotWriter* snapshots, double elapsed) {
    if (snapshots && snapshots->Due(elapsed))
        snapshots->Write(elapsed, film, halves.Estimate(film));
    if (job.target_error <= 0 || !TargetCheckedAt(film.iterations())) return false;
    const std::optional<ErrorEstimate> e = halves.Estimate(film);
    return e && BelowTarget(*e, job.target_error, job.target_rmse);
}

// Runs iterations until the job's stop rule or a stop request, showing progress, and
// keeps the halves of the error estimate. Fills out (iterations, seconds, interrupted,
// stopped_because) and returns the seconds spent in RunIteration, summed.
double RunIterations(const RenderJob& job, Integrator& integrator, Film& film,
                     LocalHalves& halves, tbb::task_arena& arena, RenderOutcome& out) {
    ProgressPacer pacer = StderrPacer(job.progress, 0, job.progress_s);
    std::optional<SnapshotWriter> snapshots;
    if (!job.snapshot_at.empty()) snapshots.emplace(job.snapshot_dir, job.snapshot_at);
    double render_seconds = 0;
    const auto t0 = Clock::now();
    const auto since_start = [&] {
        return std::chrono::duration<double>(Clock::now() - t0).count();
    };
    for (uint64_t it = 0;; ++it) {
        if (job.iterations && it >= job.iterations) break;
        if (job.time_budget > 0 && since_start() >= job.time_budget) break;
        if (g_stop_requested.load()) {
            out.interrupted = true;
            break;
        }
        const auto t_it = Clock::now();
        halves.BeforeIteration(it, film, arena);
        integrator.RunIteration(it, film, arena);
        halves.AfterIteration(it, film, arena);
        render_seconds += std::chrono::duration<double>(Clock::now() - t_it).count();
        out.iterations = it + 1;
        const double t = since_start();
        if (pacer.Due(t)) {
            ProgressFacts p = LocalProgress(job, out.iterations, t);
            if (const auto e = halves.Estimate(film))
                p.error_estimate = job.target_rmse ? e->rmse : e->rel_mse;
            PrintProgress(p);
        }
        if (AfterIteration(job, film, halves, snapshots ? &*snapshots : nullptr, t)) {
            out.stopped_because = kTargetErrorReached;
            break;
        }
    }
    out.seconds = since_start();
    return render_seconds;
}

// What the report says about the run, from the job, the outcome and the
// integrator's counters.
RenderFacts LocalRenderFacts(const RenderJob& job, uint64_t scene_hash,
                             const RenderSettings& settings, int threads,
                             const RenderOutcome& out, double load_seconds,
                             const RenderStats& st) {
    RenderFacts facts;
    facts.scene = job.scene_path;
    facts.scene_hash = scene_hash;
    facts.mode = "in-process";
    facts.settings = settings;
    facts.threads = uint32_t(threads);
    facts.devices = 1;
    facts.iterations_requested = job.iterations;
    facts.time_budget_s = job.time_budget;
    facts.iterations = out.iterations;
    facts.interrupted = out.interrupted;
    facts.stopped_because = out.stopped_because;
    facts.load_seconds = load_seconds;
    facts.wall_seconds = out.seconds;
    facts.rays = st.rays.load();
    facts.samples = st.samples.load();
    facts.invalid_samples = st.invalid_samples.load();
    facts.light_vertices = st.light_vertices.load();
    facts.merges = st.merges.load();
    facts.photon_map_bytes = st.photon_map_bytes.load();
    facts.light_pass_ns = st.light_pass_ns.load();
    facts.grid_build_ns = st.grid_build_ns.load();
    facts.peak_rss_bytes = PeakRSSBytes();
    return facts;
}

// The report: the render's facts and this process as its one device.
nlohmann::json LocalRenderReport(const RenderFacts& facts, int threads,
                                 const RenderOutcome& out, double render_seconds) {
    nlohmann::json r = RenderReport(facts);
    const DeviceFacts device{.name = "in-process",
                             .pid = uint32_t(getpid()),
                             .build_version = LUMENFARM_VERSION,
                             .host = HostName(),
                             .cores = AllowedCPUs(),
                             .numa_node = -1,
                             .threads = uint32_t(threads),
                             .iterations_done = out.iterations,
                             .rays = facts.rays,
                             .render_seconds = render_seconds,
                             .load_seconds = facts.load_seconds,
                             .peak_rss_bytes = facts.peak_rss_bytes};
    r["device"] = DeviceReport(device, out.seconds);
    return r;
}

}  // namespace

RenderOutcome RunLocalRender(const RenderJob& job) {
    const OutputPlan plan = PlanLocalRender(job);
    const int threads = job.threads > 0 ? job.threads : AllowedCPUCount();

    const auto t_load = Clock::now();
    const Scene scene = LoadScene(job.scene_path);
    const uint64_t scene_hash = HashFile(job.scene_path);
    const RenderContext ctx(scene, job.settings);
    if (job.settings.width <= 0)
        CheckFilmFits("the scene's " + std::to_string(ctx.settings.width) + "x" +
                          std::to_string(ctx.settings.height) + " render",
                      ctx.settings, job.memory_budget_bytes);
    auto integrator = MakeIntegrator(ctx);
    const double load_seconds =
        std::chrono::duration<double>(Clock::now() - t_load).count();
    spdlog::info("{}: {} shapes, {} triangles, loaded and built in {:.2f} s",
                 job.scene_path, scene.shapes.size(), scene.triangle_count(),
                 load_seconds);
    spdlog::info("{} {}x{}, {} thread(s), max depth {}, seed {}",
                 AlgorithmName(ctx.settings.algorithm), ctx.settings.width,
                 ctx.settings.height, threads, ctx.settings.max_depth, ctx.settings.seed);

    tbb::task_arena arena(threads);
    Film film(ctx.settings.width, ctx.settings.height);
    LocalHalves halves(film);
    RenderOutcome out;
    const double render_seconds =
        RunIterations(job, *integrator, film, halves, arena, out);
    if (out.interrupted)
        spdlog::warn("interrupted: writing the {} finished iteration(s)", out.iterations);
    if (out.iterations == 0) {
        if (!out.interrupted)
            throw std::runtime_error("no iteration finished: nothing to write");
        spdlog::error("stopped before any iteration finished: nothing to write");
        return out;
    }

    // Outputs: linear EXR of the mean, a PNG preview beside it, and the report.
    const RenderStats& st = integrator->stats();
    if (st.invalid_samples)
        spdlog::error("{} non-finite sample(s) were dropped (this is a bug)",
                      st.invalid_samples.load());
    RenderFacts facts =
        LocalRenderFacts(job, scene_hash, ctx.settings, threads, out, load_seconds, st);
    facts.error_estimate = halves.Estimate(film);
    const std::vector<std::string> written =
        WriteOutputs(plan, film, LocalRenderReport(facts, threads, out, render_seconds));
    spdlog::info("{} iterations in {:.2f} s ({:.2f} it/s, {:.2f} Mrays/s); wrote {}",
                 out.iterations, out.seconds, double(out.iterations) / out.seconds,
                 double(st.rays.load()) / out.seconds * 1e-6, JoinPaths(written));
    return out;
}

}  // namespace lumenfarm
