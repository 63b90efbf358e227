#include "worker/worker.h"

#include <spdlog/spdlog.h>
#include <tbb/task_arena.h>
#include <unistd.h>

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

#ifndef LUMENFARM_VERSION
#define LUMENFARM_VERSION "unknown"
#endif

namespace lumenfarm {

std::atomic<bool> g_worker_stop{false};

namespace {

using Clock = std::chrono::steady_clock;
double Now() { return std::chrono::duration<double>(Clock::now().time_since_epoch()).count(); }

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

// What the two threads share, under one mutex.
struct Shared {
    std::mutex m;
    std::condition_variable cv;
    uint64_t generation = 1;            // bumped whenever the session's work is void
    uint64_t session = 0;
    std::optional<msg::Job> job;        // the job to be on (set by the I/O thread)
    std::deque<uint64_t> assigned;
    bool drain = false;
    bool flush_credit = true;
    bool quit = false;
    bool final_sent = false;            // the answer to Drain has left
    struct Out {
        uint64_t generation;
        msg::Body body;
        std::shared_ptr<const std::string>
            frame;  // the flush buffer, sent without a copy
    };
    std::deque<Out> outbox;             // filled by the render thread
    Transport* transport = nullptr;     // to wake the I/O thread (set and reset under m)
};

// The render thread: loads jobs, renders iterations, sums and flushes them.
class Renderer {
public:
    Renderer(Shared& sh, const WorkerOptions& opt, int threads)
        : sh_(sh), opt_(opt), arena_(threads) {}

    void Run() {
        std::unique_lock lock(sh_.m);
        while (!sh_.quit) {
            if (gen_ != sh_.generation) Reset(lock);
            if (sh_.job && !loaded_) {
                Load(lock);
                continue;
            }
            if (loaded_ && !drained_) {
                // A due flush goes first: with credits >= 2 the next assignment is always
                // waiting, and flushing only when idle would hold the whole job's work.
                if (MaybeFlush(lock)) continue;
                if (!sh_.assigned.empty() && !sh_.drain) {
                    const uint64_t i = sh_.assigned.front();
                    sh_.assigned.pop_front();
                    Render(lock, i);
                    continue;
                }
            }
            // Starved: ready for work with none in hand (the credits should prevent it).
            const bool starved =
                loaded_ && !drained_ && integrator_ && !sh_.drain && sh_.assigned.empty();
            const auto t0 = Clock::now();
            sh_.cv.wait_for(lock, std::chrono::milliseconds(10));
            if (starved)
                wait_seconds_ += std::chrono::duration<double>(Clock::now() - t0).count();
        }
    }

private:
    // Drops everything of an older generation.
    void Reset(std::unique_lock<std::mutex>&) {
        gen_ = sh_.generation;
        loaded_ = drained_ = false;
        integrator_.reset();
        ctx_.reset();
        scene_.reset();
        held_.clear();
        // The previous job's buffers go before the next job is loaded and budgeted.
        sum_.reset();
        scratch_ = Film();
        frame_.reset();
    }

    void Post(std::unique_lock<std::mutex>&, msg::Body body,
              std::shared_ptr<const std::string> frame = nullptr) {
        sh_.outbox.push_back({gen_, std::move(body), std::move(frame)});
        if (sh_.transport) sh_.transport->Wake();
    }

    void Load(std::unique_lock<std::mutex>& lock) {
        const msg::Job job = *sh_.job;
        const uint64_t gen = gen_;
        lock.unlock();
        const auto t0 = Clock::now();
        std::optional<msg::Refusal> refusal;
        try {
            // Only regular files of bounded size under the folders this worker serves: a
            // client cannot make it read /dev/zero, nor (with --serve) files elsewhere; by
            // default the scene's own folder is served, so any scene file may be named.
            FileAccess access = SceneAndAssetsAccess(job.scene_path, opt_.assets);
            if (!opt_.serve.empty()) access.roots = opt_.serve;
            CheckInputFile(job.scene_path, InputKind::kScene, access);
            const uint64_t hash = HashFile(job.scene_path);
            if (hash != job.scene_hash) {
                refusal = msg::Refusal{msg::RefusalCode::kHashMismatch,
                                       job.scene_path + ": content hash " + HashHex(hash) +
                                           " differs from the job's " + HashHex(job.scene_hash),
                                       job.job_id};
            } else {
                // The job's buffers must fit before any is allocated; the rest is caught
                // below, so that a worker that cannot allocate refuses instead of dying.
                const auto& st = job.settings;
                const uint64_t pixels = uint64_t(st.width) * uint64_t(st.height);
                CheckMemoryBudget(
                    "a " + std::to_string(st.width) + "x" + std::to_string(st.height) +
                        " " + AlgorithmName(st.algorithm) + " job on this worker",
                    pixels * (kWorkerBytesPerPixel +
                              (st.algorithm == Algorithm::kPT ? 0 : kBidirBytesPerPixel)),
                    MemoryBudgetBytes(opt_.memory_budget_bytes),
                    "the worker's --memory-budget-mib");
                scene_ = std::make_unique<Scene>(
                    LoadScene(job.scene_path, opt_.assets, access));
                ctx_ = std::make_unique<RenderContext>(*scene_, job.settings);
                if (ctx_->settings.width != job.settings.width ||
                    ctx_->settings.height != job.settings.height)
                    throw std::invalid_argument("film size mismatch");
                integrator_ = MakeIntegrator(*ctx_);
                sum_ =
                    std::make_unique<FlushFilm>(job.settings.width, job.settings.height);
                scratch_ = Film(job.settings.width, job.settings.height);
            }
        } catch (const std::bad_alloc&) {
            refusal = msg::Refusal{msg::RefusalCode::kCannotLoad,
                                   "out of memory loading " + job.scene_path, job.job_id};
        } catch (const std::exception& e) {
            refusal = msg::Refusal{msg::RefusalCode::kCannotLoad, e.what(), job.job_id};
        }
        const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
        lock.lock();
        if (gen != sh_.generation) return;  // the job was withdrawn meanwhile
        if (refusal) {
            spdlog::error("refusing job {}: {}", job.job_id, refusal->reason);
            Post(lock, *refusal);
            sh_.final_sent = true;  // sitting the job out: nothing to flush on a stop
            integrator_.reset();
            sum_.reset();
            scratch_ = Film();
            ctx_.reset();
            scene_.reset();
            drained_ = true;
            loaded_ = true;
            return;
        }
        job_ = job;
        rounder_.set_sum(sum_.get());
        scratch_.set_tile_sink(&rounder_);
        last_flush_ = Clock::now();
        loaded_ = true;
        sent_rays_ = sent_samples_ = sent_invalid_ = 0;
        sent_light_vertices_ = sent_merges_ = sent_light_pass_ns_ = sent_grid_build_ns_ = 0;
        render_seconds_ = convert_seconds_ = wait_seconds_ = 0;
        spdlog::info("job {}: loaded {} in {:.2f} s", job.job_id, job.scene_path, secs);
        Post(lock, msg::JobReady{job.job_id, secs});
    }

    void Render(std::unique_lock<std::mutex>& lock, uint64_t i) {
        const uint64_t gen = gen_;
        lock.unlock();
        const auto t0 = Clock::now();
        // scratch_ is clear here: a new job's film starts so, and every iteration leaves it so.
        // Its tile sink rounds each tile into sum_ as it finishes; EndIteration the rest.
        std::string failure;
        try {
            integrator_->RunIteration(i, scratch_, arena_);
        } catch (const std::bad_alloc&) {
            failure = "out of memory";
        } catch (const std::exception& e) {
            failure = e.what();
        }
        const auto t1 = Clock::now();
        uint64_t clamped = 0;
        bool finite = true;
        if (failure.empty()) {
            try {
                clamped = sum_->EndIteration(scratch_, arena_);
            } catch (const std::invalid_argument&) {
                finite = false;
                scratch_.Clear();
            }
        }
        const auto t2 = Clock::now();
        const double secs = std::chrono::duration<double>(t2 - t0).count();
        lock.lock();
        if (gen != sh_.generation) return;
        if (!failure.empty()) {
            // The sum holds part of this iteration now: it is never sent. The worker sits
            // the rest of the job out with the reason (out of memory for the light
            // vertices, say); the iterations it held are handed out again, and the job
            // fails only if no other worker can take it.
            spdlog::error("iteration {} failed: {}", i, failure);
            Post(lock, msg::Refusal{msg::RefusalCode::kCannotLoad,
                                    "iteration " + std::to_string(i) + ": " + failure,
                                    job_.job_id});
            integrator_.reset();
            held_.clear();
            drained_ = true;
            sh_.final_sent = true;
            return;
        }
        if (!finite) {
            // Cannot happen with an integrator that drops non-finite samples; never send it.
            spdlog::error("iteration {} produced NaN or infinity; resetting the session", i);
            sh_.generation++;
            return;
        }
        if (clamped) spdlog::warn("iteration {}: {} value(s) clamped to 2^32", i, clamped);
        render_seconds_ += secs;
        convert_seconds_ += std::chrono::duration<double>(t2 - t1).count();
        last_render_ = Clock::now();
        held_.push_back(i);
        Post(lock, msg::Rendered{job_.job_id, i, secs});
    }

    // Flushes the local sum when due; on Drain sends the final flush. True if it did.
    bool MaybeFlush(std::unique_lock<std::mutex>& lock) {
        if (!sh_.flush_credit) return false;
        // Idle: no assignment for a moment (not just between an Assign and the next).
        const bool idle = sh_.assigned.empty() &&
                          std::chrono::duration<double>(Clock::now() - last_render_).count() >=
                              kIdleFlushS;
        const double since = std::chrono::duration<double>(Clock::now() - last_flush_).count();
        const bool due = since * 1000 >= job_.flush_interval_ms;
        if (!sh_.drain && (held_.empty() || !(due || idle))) return false;
        msg::Flush f;
        f.job_id = job_.job_id;
        f.iterations = held_;
        f.width = uint32_t(sum_->width());
        f.height = uint32_t(sum_->height());
        const RenderStats& st = integrator_->stats();
        f.rays = st.rays.load() - sent_rays_;
        f.samples = st.samples.load() - sent_samples_;
        f.invalid_samples = st.invalid_samples.load() - sent_invalid_;
        sent_rays_ += f.rays;
        sent_samples_ += f.samples;
        sent_invalid_ += f.invalid_samples;
        f.light_vertices = st.light_vertices.load() - sent_light_vertices_;
        f.merges = st.merges.load() - sent_merges_;
        f.light_pass_ns = st.light_pass_ns.load() - sent_light_pass_ns_;
        f.grid_build_ns = st.grid_build_ns.load() - sent_grid_build_ns_;
        f.photon_map_bytes = st.photon_map_bytes.load();
        sent_light_vertices_ += f.light_vertices;
        sent_merges_ += f.merges;
        sent_light_pass_ns_ += f.light_pass_ns;
        sent_grid_build_ns_ += f.grid_build_ns;
        f.render_seconds = render_seconds_;
        f.convert_seconds = convert_seconds_;
        f.wait_seconds = wait_seconds_;
        render_seconds_ = convert_seconds_ = wait_seconds_ = 0;
        f.final = sh_.drain;
        f.peak_rss_bytes = PeakRSSBytes();
        sh_.flush_credit = false;
        held_.clear();
        if (f.final) drained_ = true;
        std::shared_ptr<const std::string> frame;
        if (!f.iterations.empty()) {
            // Pack the frame (and clear the sum) without the lock: the I/O thread goes on
            // answering meanwhile. Only this thread touches sum_ and frame_.
            const uint64_t gen = gen_;
            lock.unlock();
            const auto t0 = Clock::now();
            // The previous frame's buffer is reused once ZeroMQ has let go of it (it has,
            // unless that flush is still being written): no fresh pages to fault in.
            if (!frame_ || frame_.use_count() > 1)
                frame_ = std::make_shared<std::string>();
            std::atomic_thread_fence(std::memory_order_acquire);
            sum_->TakeFrame(*frame_, arena_);
            f.pack_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
            frame = frame_;
            lock.lock();
            if (gen != sh_.generation) return true;  // voided meanwhile: never sent
        }
        Post(lock, f, std::move(frame));
        last_flush_ = Clock::now();
        return true;
    }

    Shared& sh_;
    const WorkerOptions& opt_;
    tbb::task_arena arena_;
    uint64_t gen_ = 0;
    bool loaded_ = false, drained_ = false;
    msg::Job job_;
    std::unique_ptr<Scene> scene_;
    std::unique_ptr<RenderContext> ctx_;
    std::unique_ptr<Integrator> integrator_;
    std::unique_ptr<FlushFilm> sum_;
    FlushTileSink rounder_;  // rounds each finished tile of scratch_ into sum_
    Film scratch_;
    std::shared_ptr<std::string> frame_;  // the last flush's frame buffer
    std::vector<uint64_t> held_;
    Clock::time_point last_flush_, last_render_;
    static constexpr double kIdleFlushS = 0.05;
    uint64_t sent_rays_ = 0, sent_samples_ = 0, sent_invalid_ = 0;
    uint64_t sent_light_vertices_ = 0, sent_merges_ = 0, sent_light_pass_ns_ = 0,
             sent_grid_build_ns_ = 0;
    double render_seconds_ = 0, convert_seconds_ = 0, wait_seconds_ = 0;
};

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
                 FormatCoreList(opt.device.cores), threads, opt.device.numa_node, opt.connect);

    Shared sh;
    Renderer renderer(sh, opt, threads);
    std::thread render_thread([&] { renderer.Run(); });

    double heartbeat_s = 1.0, backoff = opt.backoff_initial_s;
    uint32_t liveness = 3;
    bool stopping = false;
    double stop_deadline = 0;
    auto transport = std::make_unique<DealerTransport>(opt.connect, ConnectionId(name),
                                                       opt.curve_keys);
    auto attach = [&](Transport* t) {
        std::lock_guard lock(sh.m);
        sh.transport = t;
    };
    attach(transport.get());
    double last_heard = Now(), last_sent = 0;

    auto send = [&](msg::Body body, std::shared_ptr<const std::string> frame = nullptr) {
        Packet p;
        uint64_t session;
        {
            std::lock_guard lock(sh.m);
            session = sh.session;
        }
        p.header = codec::Encode(msg::Message{session, std::move(body)});
        if (frame) {
            p.frame_view = *frame;
            p.frame_owner = std::move(frame);
            p.has_frame = true;
        }
        transport->Send(std::move(p));
        last_sent = Now();
    };
    // Voids all work of this session (the caller holds no lock).
    auto void_session = [&](bool keep_session) {
        std::lock_guard lock(sh.m);
        ++sh.generation;
        if (!keep_session) sh.session = 0;
        sh.job.reset();
        sh.assigned.clear();
        sh.outbox.clear();
        sh.drain = false;
        sh.final_sent = false;
        sh.flush_credit = true;
        sh.cv.notify_all();
    };
    send(hello);

    while (true) {
        if (g_worker_stop.load() && !stopping) {
            stopping = true;
            stop_deadline = Now() + opt.stop_timeout_s;
            std::lock_guard lock(sh.m);
            if (sh.job) {
                spdlog::info("stopping: flushing the finished iterations");
                sh.drain = true;
                sh.cv.notify_all();
            }
        }
        if (stopping) {
            std::lock_guard lock(sh.m);
            // Done once the final flush is out (or there is nothing to flush).
            if (!sh.job || sh.final_sent || Now() > stop_deadline) break;
        }
        std::optional<Packet> p = transport->Receive(0.02);
        if (p) {
            last_heard = Now();
            msg::Message m;
            try {
                m = codec::Decode(p->header);
            } catch (const ProtocolError& e) {
                spdlog::warn("dropped a malformed message from the coordinator: {}", e.what());
                m.body = msg::Heartbeat{};
            }
            bool quit = false;
            std::visit(
                [&](auto& b) {
                    using T = std::decay_t<decltype(b)>;
                    std::lock_guard lock(sh.m);
                    if constexpr (std::is_same_v<T, msg::Welcome>) {
                        sh.session = b.session;
                        heartbeat_s = b.heartbeat_ms / 1000.0;
                        liveness = b.liveness;
                        backoff = opt.backoff_initial_s;
                        spdlog::info("joined as session {}", b.session);
                    } else if constexpr (std::is_same_v<T, msg::Job>) {
                        if (!stopping) {
                            ++sh.generation;
                            sh.job = b;
                            sh.assigned.clear();
                            sh.drain = false;
                            sh.final_sent = false;
                            sh.flush_credit = true;
                        }
                    } else if constexpr (std::is_same_v<T, msg::Assign>) {
                        if (sh.job && sh.job->job_id == b.job_id)
                            sh.assigned.insert(sh.assigned.end(), b.iterations.begin(),
                                               b.iterations.end());
                    } else if constexpr (std::is_same_v<T, msg::FlushAck>) {
                        sh.flush_credit = true;
                    } else if constexpr (std::is_same_v<T, msg::Drain>) {
                        if (sh.job && sh.job->job_id == b.job_id) sh.drain = true;
                    } else if constexpr (std::is_same_v<T, msg::JobEnd>) {
                        ++sh.generation;
                        sh.job.reset();
                        sh.assigned.clear();
                        sh.outbox.clear();
                        if (b.shutdown) quit = true;
                    } else if constexpr (std::is_same_v<T, msg::Refusal>) {
                        spdlog::warn("coordinator: {}", b.reason);
                    }
                    sh.cv.notify_all();
                },
                m.body);
            if (quit) break;
            if (const auto* r = std::get_if<msg::Refusal>(&m.body)) {
                uint64_t current;
                {
                    std::lock_guard lock(sh.m);
                    current = sh.session;
                }
                // Only a refusal of the current session resets it; later ones about the
                // previous session (its messages still in flight) are old news.
                if ((r->code == msg::RefusalCode::kUnknownSession ||
                     r->code == msg::RefusalCode::kSessionEnded) &&
                    current != 0 && m.session == current) {
                    void_session(false);
                    if (stopping) break;
                    send(hello);
                } else if (r->code == msg::RefusalCode::kNameInUse && current == 0) {
                    // Another live process has our name (or our previous session is not
                    // yet dead): try again with back-off, never take its place.
                    if (stopping) break;
                    spdlog::error(
                        "the coordinator refused this worker: {}; trying again "
                        "in {:.0f} s",
                        r->reason, backoff);
                    for (double waited = 0; waited < backoff && !g_worker_stop.load();
                         waited += 0.05)
                        std::this_thread::sleep_for(std::chrono::milliseconds(50));
                    backoff = std::min(backoff * 2, opt.backoff_max_s);
                    last_heard = Now();
                    if (g_worker_stop.load()) break;
                    send(hello);
                }
            }
        }
        // Send what the render thread produced, dropping anything of a voided generation.
        while (true) {
            Shared::Out out;
            {
                std::lock_guard lock(sh.m);
                if (sh.outbox.empty()) break;
                out = std::move(sh.outbox.front());
                sh.outbox.pop_front();
                if (out.generation != sh.generation) continue;
                if (const auto* f = std::get_if<msg::Flush>(&out.body); f && f->final)
                    sh.final_sent = true;
            }
            send(std::move(out.body), std::move(out.frame));
        }
        const double now = Now();
        if (now - last_sent >= heartbeat_s) send(msg::Heartbeat{});
        if (now - last_heard > heartbeat_s * liveness) {
            if (stopping) break;
            spdlog::warn("coordinator silent for {:.1f} s; reconnecting in {:.0f} s",
                         now - last_heard, backoff);
            void_session(false);
            attach(nullptr);
            transport.reset();
            for (double waited = 0; waited < backoff && !g_worker_stop.load(); waited += 0.05)
                std::this_thread::sleep_for(std::chrono::milliseconds(50));
            backoff = std::min(backoff * 2, opt.backoff_max_s);
            heartbeat_s = 1.0;
            liveness = 3;
            transport = std::make_unique<DealerTransport>(opt.connect, ConnectionId(name),
                                                          opt.curve_keys);
            attach(transport.get());
            last_heard = Now();
            send(hello);
        }
    }
    if (transport) send(msg::Bye{});
    {
        std::lock_guard lock(sh.m);
        sh.transport = nullptr;
        sh.quit = true;
        ++sh.generation;
        sh.cv.notify_all();
    }
    render_thread.join();
    // Let the Bye leave before the socket closes (linger is 0).
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    return 0;
}

}  // namespace lumenfarm
