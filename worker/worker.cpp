#include "worker/worker.h"

#include <spdlog/spdlog.h>
#include <tbb/task_arena.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <thread>

#include "core/integrator.h"
#include "core/scene.h"
#include "net/dealer_transport.h"
#include "proto/codec.h"
#include "proto/content_hash.h"
#include "proto/fixed_film.h"
#include "util/memory.h"
#include "util/process.h"
#include "worker/asset_cache.h"
#include "worker/session.h"

#ifndef LUMENFARM_VERSION
#define LUMENFARM_VERSION "unknown"
#endif

namespace lumenfarm {

std::atomic<bool> g_worker_stop{false};

namespace {

using Clock = std::chrono::steady_clock;
double Now() {
    return std::chrono::duration<double>(Clock::now().time_since_epoch()).count();
}
double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

// The routing identity of one connection: the worker's name and a random suffix, so that
// a second process with the same name cannot take over a live session's connection (the
// coordinator refuses its Hello instead, PROTOCOL.md "Worker names").
std::string ConnectionId(const std::string& name) {
    std::random_device rd;
    char suffix[24];
    std::snprintf(suffix, sizeof(suffix), "#%08x%08x", rd(), rd());
    return name + suffix;
}

std::string HostName() {
    char buf[256] = {};
    gethostname(buf, sizeof(buf) - 1);
    return buf;
}

// The connection to the coordinator: a DEALER socket, replaced by a fresh one (a new
// routing identity) on Reconnect. Send, Receive and Reconnect belong to the I/O thread;
// Wake may come from the device's thread.
class CoordinatorLink final : public Transport {
  public:
    CoordinatorLink(std::string endpoint, std::string name, std::string curve_keys)
        : endpoint_(std::move(endpoint)),
          name_(std::move(name)),
          curve_keys_(std::move(curve_keys)) {
        Reconnect();
    }
    void Reconnect() {
        std::lock_guard lock(m_);
        dealer_.reset();
        dealer_ = std::make_unique<DealerTransport>(endpoint_, ConnectionId(name_),
                                                    curve_keys_);
    }
    void Send(Packet packet) override { dealer_->Send(std::move(packet)); }
    std::optional<Packet> Receive(double timeout_s) override {
        return dealer_->Receive(timeout_s);
    }
    void Wake() override {
        std::lock_guard lock(m_);
        if (dealer_) dealer_->Wake();
    }

  private:
    std::string endpoint_, name_, curve_keys_;
    std::mutex m_;
    std::unique_ptr<DealerTransport> dealer_;
};

// The CPU device loop: one thread doing the session's requests in order. It loads the
// scene (checking its FNV-1a hash against the job's and the job's buffers against the
// memory budget), renders iterations in a oneTBB arena of the device's threads, rounding
// each into the local exact sum (FlushFilm) tile by tile, and packs that sum into flush
// frames. Each answer is queued for TakeEvents and wakes the I/O thread.
class CpuDevice final : public RenderDevice {
  public:
    CpuDevice(const WorkerOptions& opt, int threads, AssetCache& cache,
              std::function<void()> wake)
        : opt_(opt),
          cache_(cache),
          arena_(threads),
          wake_(std::move(wake)),
          thread_([this] { Run(); }) {}
    ~CpuDevice() override { Stop(); }

    void Load(uint64_t generation, const msg::Job& job) override {
        Ask({Request::kLoad, generation, job});
    }
    void Render(uint64_t generation, uint64_t iteration) override {
        Ask({Request::kRender, generation, {}, iteration});
    }
    void Flush(uint64_t generation, bool pack) override {
        Ask({Request::kFlush, generation, {}, 0, pack});
    }
    void Drop() override { Ask({Request::kDrop, 0, {}}); }

    std::vector<DeviceEvent> TakeEvents() {
        std::lock_guard lock(m_);
        return std::exchange(events_, {});
    }
    // Waits for the request in progress (an iteration cannot be cut short); drops the
    // rest.
    void Stop() {
        {
            std::lock_guard lock(m_);
            quit_ = true;
            cv_.notify_all();
        }
        if (thread_.joinable()) thread_.join();
    }

  private:
    struct Request {
        enum Kind { kLoad, kRender, kFlush, kDrop } kind;
        uint64_t generation = 0;
        msg::Job job;
        uint64_t iteration = 0;
        bool pack = false;
    };

    void Ask(Request r) {
        std::lock_guard lock(m_);
        requests_.push_back(std::move(r));
        cv_.notify_all();
    }
    void Answer(uint64_t generation, decltype(DeviceEvent::what) what) {
        {
            std::lock_guard lock(m_);
            events_.push_back({generation, std::move(what)});
        }
        wake_();
    }

    void Run() {
        while (true) {
            Request r;
            {
                std::unique_lock lock(m_);
                cv_.wait(lock, [&] { return quit_ || !requests_.empty(); });
                if (quit_) return;
                r = std::move(requests_.front());
                requests_.pop_front();
            }
            switch (r.kind) {
                case Request::kLoad:
                    Answer(r.generation, DoLoad(r.job));
                    break;
                case Request::kRender:
                    Answer(r.generation, DoRender(r.iteration));
                    break;
                case Request::kFlush:
                    Answer(r.generation, DoFlush(r.pack));
                    break;
                case Request::kDrop:
                    Release();
                    break;
            }
        }
    }

    // Frees the job's buffers.
    void Release() {
        if (job_folder_) cache_.RemoveJobFolder(job_folder_);
        job_folder_ = 0;
        integrator_.reset();
        ctx_.reset();
        scene_.reset();
        sum_.reset();
        scratch_ = Film();
        frame_.reset();
    }

    decltype(DeviceEvent::what) DoLoad(const msg::Job& job) {
        // The previous job's buffers go before the next job is loaded and budgeted.
        Release();
        const auto t0 = Clock::now();
        try {
            // Only regular files of bounded size under the folders this worker serves: a
            // client cannot make it read /dev/zero, nor (with --serve) files elsewhere;
            // by default the scene's own folder is served, so any scene file may be
            // named.
            FileAccess access = SceneAndAssetsAccess(job.scene_path, opt_.assets);
            if (!opt_.serve.empty()) access.roots = opt_.serve;
            std::string scene_path = job.scene_path, assets = opt_.assets;
            if (!job.manifest.empty()) {  // each file found here, cached or to fetch
                JobFiles files = PlanJobFiles(job, opt_.assets, access, cache_);
                for (const msg::AssetFile& f : files.damaged)
                    spdlog::warn("cached {} ({}) was altered on disk: fetching it again",
                                 f.path, DigestHex(f.sha256));
                if (!files.missing.empty()) return device::NeedFiles{files.missing};
                spdlog::info(
                    "job {}: all {} file(s) verified ({} here, {} in the cache {}): "
                    "nothing to fetch, in {:.3f} s",
                    job.job_id, job.manifest.size(), files.local, files.cached,
                    cache_.dir(), Seconds(Clock::now() - t0));
                if (!files.all_local) {
                    job_folder_ = job.job_id;
                    scene_path = files.scene_path;
                    assets = files.assets_path;
                    access = files.access;
                }
            }
            CheckInputFile(scene_path, InputKind::kScene, access);
            const uint64_t hash = HashFile(scene_path);
            if (hash != job.scene_hash)
                return device::Refused{msg::RefusalCode::kHashMismatch,
                                       job.scene_path + ": content hash " +
                                           HashHex(hash) + " differs from the job's " +
                                           HashHex(job.scene_hash)};
            // The job's buffers must fit before any is allocated; the rest is caught
            // below, so that a worker that cannot allocate refuses instead of dying.
            const auto& st = job.settings;
            const uint64_t pixels = uint64_t(st.width) * uint64_t(st.height);
            CheckMemoryBudget(
                "a " + std::to_string(st.width) + "x" + std::to_string(st.height) + " " +
                    AlgorithmName(st.algorithm) + " job on this worker",
                pixels * (kWorkerBytesPerPixel +
                          (st.algorithm == Algorithm::kPT ? 0 : kBidirBytesPerPixel)),
                MemoryBudgetBytes(opt_.memory_budget_bytes),
                "the worker's --memory-budget-mib");
            scene_ = std::make_unique<Scene>(LoadScene(scene_path, assets, access));
            ctx_ = std::make_unique<RenderContext>(*scene_, job.settings);
            if (ctx_->settings.width != job.settings.width ||
                ctx_->settings.height != job.settings.height)
                throw std::invalid_argument("film size mismatch");
            integrator_ = MakeIntegrator(*ctx_);
            sum_ = std::make_unique<FlushFilm>(job.settings.width, job.settings.height);
            scratch_ = Film(job.settings.width, job.settings.height);
        } catch (const std::bad_alloc&) {
            Release();
            return device::Refused{msg::RefusalCode::kCannotLoad,
                                   "out of memory loading " + job.scene_path};
        } catch (const std::exception& e) {
            Release();
            return device::Refused{msg::RefusalCode::kCannotLoad, e.what()};
        }
        rounder_.set_sum(sum_.get());
        scratch_.set_tile_sink(&rounder_);
        sent_ = RenderStatsSnapshot{};
        render_seconds_ = convert_seconds_ = 0;
        return device::Loaded{Seconds(Clock::now() - t0)};
    }

    decltype(DeviceEvent::what) DoRender(uint64_t i) {
        if (!integrator_) return device::IterationFailed{i, "no job is loaded"};
        const auto t0 = Clock::now();
        // scratch_ is clear here: a new job's film starts so, and every iteration leaves
        // it so. Its tile sink rounds each tile into sum_ as it finishes; EndIteration
        // the rest.
        try {
            integrator_->RunIteration(i, scratch_, arena_);
        } catch (const std::bad_alloc&) {
            return device::IterationFailed{i, "out of memory"};
        } catch (const std::exception& e) {
            return device::IterationFailed{i, e.what()};
        }
        const auto t1 = Clock::now();
        uint64_t clamped = 0;
        try {
            clamped = sum_->EndIteration(scratch_, arena_);
        } catch (const std::invalid_argument&) {
            scratch_.Clear();
            return device::NotFinite{i};
        }
        const auto t2 = Clock::now();
        if (clamped)
            spdlog::warn("iteration {}: {} value(s) clamped to 2^32", i, clamped);
        const double secs = Seconds(t2 - t0);
        render_seconds_ += secs;
        convert_seconds_ += Seconds(t2 - t1);
        return device::Rendered{i, secs};
    }

    decltype(DeviceEvent::what) DoFlush(bool pack) {
        device::Packed out;
        if (!integrator_) return out;
        msg::Flush& f = out.stats;
        f.width = uint32_t(sum_->width());
        f.height = uint32_t(sum_->height());
        const RenderStats& st = integrator_->stats();
        const RenderStatsSnapshot now = Snapshot(st);
        f.rays = now.rays - sent_.rays;
        f.samples = now.samples - sent_.samples;
        f.invalid_samples = now.invalid_samples - sent_.invalid_samples;
        f.light_vertices = now.light_vertices - sent_.light_vertices;
        f.merges = now.merges - sent_.merges;
        f.light_pass_ns = now.light_pass_ns - sent_.light_pass_ns;
        f.grid_build_ns = now.grid_build_ns - sent_.grid_build_ns;
        sent_ = now;
        f.photon_map_bytes = st.photon_map_bytes.load();
        f.render_seconds = render_seconds_;
        f.convert_seconds = convert_seconds_;
        render_seconds_ = convert_seconds_ = 0;
        f.peak_rss_bytes = PeakRSSBytes();
        if (pack) {
            const auto t0 = Clock::now();
            // The previous frame's buffer is reused once ZeroMQ has let go of it (it has,
            // unless that flush is still being written): no fresh pages to fault in.
            if (!frame_ || frame_.use_count() > 1)
                frame_ = std::make_shared<std::string>();
            std::atomic_thread_fence(std::memory_order_acquire);
            sum_->TakeFrame(*frame_, arena_);
            f.pack_seconds = Seconds(Clock::now() - t0);
            out.frame = frame_;
        }
        return out;
    }

    // The counters already sent, so that each flush carries what is new since the last.
    struct RenderStatsSnapshot {
        uint64_t rays = 0, samples = 0, invalid_samples = 0;
        uint64_t light_vertices = 0, merges = 0, light_pass_ns = 0, grid_build_ns = 0;
    };
    static RenderStatsSnapshot Snapshot(const RenderStats& st) {
        return {st.rays.load(),           st.samples.load(), st.invalid_samples.load(),
                st.light_vertices.load(), st.merges.load(),  st.light_pass_ns.load(),
                st.grid_build_ns.load()};
    }

    const WorkerOptions& opt_;
    AssetCache& cache_;
    tbb::task_arena arena_;
    std::function<void()> wake_;

    std::mutex m_;
    std::condition_variable cv_;
    std::deque<Request> requests_;
    std::vector<DeviceEvent> events_;
    bool quit_ = false;

    // The render thread's own.
    std::unique_ptr<Scene> scene_;
    std::unique_ptr<RenderContext> ctx_;
    std::unique_ptr<Integrator> integrator_;
    std::unique_ptr<FlushFilm> sum_;
    FlushTileSink rounder_;  // rounds each finished tile of scratch_ into sum_
    Film scratch_;
    std::shared_ptr<std::string> frame_;  // the last flush's frame buffer
    RenderStatsSnapshot sent_;
    double render_seconds_ = 0, convert_seconds_ = 0;
    uint64_t job_folder_ = 0;  // the job loaded from the cache's job folder (0: none)

    std::thread thread_;  // last: starts once the rest is built
};

// Packets and device answers wake the loop; otherwise it looks at the stop flag this
// often.
constexpr double kMaxWaitS = 0.05;

}  // namespace

int RunWorker(const WorkerOptions& opt) {
    BindToDevice(opt.device);
    const int threads = opt.threads > 0 ? opt.threads : int(opt.device.cores.size());
    const std::string name =
        opt.name.empty() ? HostName() + ":" + std::to_string(getpid()) : opt.name;
    msg::Hello hello;
    hello.worker_name = name;
    hello.build_version = LUMENFARM_VERSION;
    hello.device.cores.assign(opt.device.cores.begin(), opt.device.cores.end());
    hello.device.numa_node = opt.device.numa_node;
    hello.device.threads = uint32_t(threads);
    hello.device.host = HostName();
    hello.max_credits = opt.credits;
    hello.pid = uint32_t(getpid());
    hello.instance = (uint64_t(std::random_device{}()) << 32) | std::random_device{}();
    spdlog::info("worker {}: cores {}, {} thread(s), NUMA node {}, coordinator {}", name,
                 FormatCoreList(opt.device.cores), threads, opt.device.numa_node,
                 opt.connect);

    CoordinatorLink link(opt.connect, name, opt.curve_keys);
    AssetCache cache(opt.cache_dir);
    AssetFetcher fetcher(cache);
    CpuDevice cpu(opt, threads, cache, [&link] { link.Wake(); });
    WorkerSessionConfig cfg;
    cfg.backoff_initial_s = opt.backoff_initial_s;
    cfg.backoff_max_s = opt.backoff_max_s;
    cfg.stop_timeout_s = opt.stop_timeout_s;
    cfg.fetch_stall_s = opt.fetch_stall_s;
    WorkerSession session(cfg, hello, link, cpu, [&link] { link.Reconnect(); });
    session.SetFetcher(&fetcher);
    spdlog::info("worker {}: cache {}", name, cache.dir());
    session.Start(Now());
    while (!session.finished()) {
        if (g_worker_stop.load()) session.Stop(Now());
        if (session.finished()) break;
        const double wait = std::clamp(session.NextDeadline() - Now(), 0.001, kMaxWaitS);
        if (std::optional<Packet> p = link.Receive(wait)) session.OnPacket(*p, Now());
        for (const DeviceEvent& e : cpu.TakeEvents()) session.OnDeviceEvent(e, Now());
        session.Tick(Now());
    }
    cpu.Stop();
    // Let the Bye leave before the socket closes (linger is 0).
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    return 0;
}

}  // namespace lumenfarm
