#include "coordinator/scheduler.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <nlohmann/json.hpp>

#include "coordinator/half_sums.h"
#include "coordinator/job_list.h"
#include "coordinator/report.h"
#include "coordinator/snapshots.h"
#include "proto/codec.h"
#include "util/memory.h"

namespace lumenfarm {

namespace {
// A routing id for logs: printable as is, else in hex (ZeroMQ's generated ids are
// binary).
std::string PeerName(const std::string& peer) {
    bool printable = !peer.empty() && peer.size() <= 64;
    for (const char c : peer) printable = printable && c >= 0x20 && c < 0x7f;
    if (printable) return peer;
    std::string hex = "0x";
    for (const char c : peer.substr(0, 32)) {
        static const char* const kDigits = "0123456789abcdef";
        hex.push_back(kDigits[(static_cast<unsigned char>(c) >> 4) & 15]);
        hex.push_back(kDigits[static_cast<unsigned char>(c) & 15]);
    }
    return hex;
}
}  // namespace

// The state of the running job: its queue of iteration indices, its leases and done set,
// and the exact sum of every accepted flush, as two halves (half_sums.h).
struct Scheduler::ActiveJob {
    JobPlan plan;
    FixedFilm film;    // the first half-sum
    FixedFilm half_b;  // the second; the job's sum is film + half_b
    std::optional<SnapshotWriter> snapshots;
    // RunningErrorEstimate's last answer, the halves' sizes it came from and when.
    mutable std::optional<ErrorEstimate> estimate;
    mutable uint64_t estimate_n = ~uint64_t(0);
    mutable std::chrono::steady_clock::time_point estimate_at{};
    std::map<uint64_t, Lease> leases;  // iteration -> who holds it until when
    std::set<uint64_t> requeued;       // handed out again before fresh ones
    uint64_t next_fresh = 0, limit = 0;
    std::vector<uint64_t> done_bits;
    uint64_t done_count = 0;
    bool started = false, stopping = false, interrupted = false, cancelled = false;
    double t_start = 0, drain_deadline = 0;
    double refused_since = -1;     // every worker there is has refused it since then
    std::string stopped_because;   // see JobOutcome
    double elapsed_before = 0;     // of the time budget, before a restart
    uint64_t from_checkpoint = 0;  // iterations summed before a restart
    double receive_seconds = 0;
    uint64_t frames_summed = 0;
    uint64_t flushes_dropped = 0, requeued_count = 0;
    uint64_t rays = 0, samples = 0, invalid_samples = 0;
    BidirStats bidir;
    std::vector<WorkerStats> stats;
    std::unordered_map<std::string, size_t> stats_by_name;

    bool IsDone(uint64_t i) const {
        return i / 64 < done_bits.size() && (done_bits[i / 64] >> (i % 64)) & 1;
    }
    void MarkDone(uint64_t i) {
        if (i / 64 >= done_bits.size()) done_bits.resize(i / 64 + 1, 0);
        done_bits[i / 64] |= uint64_t(1) << (i % 64);
        ++done_count;
    }
    std::optional<uint64_t> Next() {
        if (stopping) return std::nullopt;
        if (!requeued.empty()) {
            const uint64_t i = *requeued.begin();
            requeued.erase(requeued.begin());
            return i;
        }
        if (next_fresh < limit) return next_fresh++;
        return std::nullopt;
    }
};

Scheduler::Scheduler(SchedulerConfig config, Transport& out)
    : cfg_(config),
      out_(out),
      next_session_(std::max<uint64_t>(1, config.first_session_id)),
      assets_(std::make_unique<AssetStore>(config.assets_path)) {}
Scheduler::~Scheduler() = default;

void Scheduler::CountDrop(const char* reason) {
    ++messages_dropped_;
    ++metrics_.dropped[reason];
}

// --- sending
// ----------------------------------------------------------------------------

void Scheduler::SendTo(const std::string& peer, msg::Body body, double now,
                       std::string frame, bool has_frame) {
    Packet p;
    p.peer = peer;
    p.header = codec::Encode(msg::Message{0, std::move(body)});
    p.frame = std::move(frame);
    p.has_frame = has_frame;
    out_.Send(std::move(p));
    if (auto it = peer_session_.find(peer); it != peer_session_.end())
        sessions_[it->second].last_sent = now;
    if (auto it = clients_.find(peer); it != clients_.end()) it->second = now;
}

void Scheduler::Refuse(const std::string& peer, msg::RefusalCode code,
                       const std::string& why, double now, uint64_t session) {
    Packet p;
    p.peer = peer;
    p.header = codec::Encode(
        msg::Message{session, msg::Refusal{code, why, job_ ? job_->plan.job.job_id : 0}});
    out_.Send(std::move(p));
    if (auto it = peer_session_.find(peer); it != peer_session_.end())
        sessions_[it->second].last_sent = now;
}

// --- jobs
// -------------------------------------------------------------------------------

uint64_t Scheduler::Submit(JobPlan plan, double now) {
    if (plan.iterations > FixedFilm::kMaxIterations)
        throw std::invalid_argument("more than 2^39 iterations");
    if (plan.iterations == 0 && plan.time_budget_s <= 0 && plan.target_error <= 0)
        throw std::invalid_argument("a job needs a stop rule");
    if (!(plan.target_error >= 0 && plan.target_error < 1e30))
        throw std::invalid_argument("the target error is out of range");
    if (!plan.snapshot_at.empty()) {
        for (size_t i = 0; i < plan.snapshot_at.size(); ++i)
            if (!(plan.snapshot_at[i] > 0 && plan.snapshot_at[i] < 1e9) ||
                (i > 0 && plan.snapshot_at[i] <= plan.snapshot_at[i - 1]))
                throw std::invalid_argument("snapshot times must ascend in (0, 1e9) s");
        try {
            CheckSnapshotDir(plan.snapshot_dir);
        } catch (const std::invalid_argument& e) {
            throw std::invalid_argument(std::string("snapshot folder: ") + e.what());
        }
    }
    if (shutting_down_) throw std::invalid_argument("the coordinator is shutting down");
    if (plan.priority < msg::kMinPriority || plan.priority > msg::kMaxPriority)
        throw std::invalid_argument("priority " + std::to_string(plan.priority) +
                                    " is outside [" + std::to_string(msg::kMinPriority) +
                                    ", " + std::to_string(msg::kMaxPriority) + "]");
    const auto& st = plan.job.settings;
    if (st.width < 1 || st.height < 1)
        throw std::invalid_argument("the job has no resolution");
    try {
        CheckMemoryBudget(
            "a " + std::to_string(st.width) + "x" + std::to_string(st.height) +
                " job's sums at the coordinator",
            uint64_t(st.width) * uint64_t(st.height) * kCoordinatorBytesPerPixel,
            MemoryBudgetBytes(cfg_.memory_budget_bytes),
            "lower the resolution, or raise the coordinator's "
            "--memory-budget-mib");
    } catch (const MemoryBudgetError& e) {
        throw std::invalid_argument(e.what());
    }
    plan.job.job_id = next_job_;
    assets_->Admit(plan.job);  // every file it names, readable here with its hash
    ++next_job_;
    plan.job.flush_interval_ms = uint32_t(std::max(1.0, cfg_.flush_interval_s * 1000));
    plan.job.lease_ms = uint32_t(std::max(10.0, cfg_.lease_s * 1000));
    if (!plan.client.empty()) clients_[plan.client] = now;
    const uint64_t id = plan.job.job_id;
    JobState state;
    state.plan = std::move(plan);
    Enqueue(std::move(state));
    ++version_;
    ++metrics_.jobs_submitted;
    if (!job_) StartNext(now);
    YieldIfOutranked(now);
    return id;
}

void Scheduler::Resume(JobState state, double now) {
    JobPlan& plan = state.plan;
    if (plan.iterations > FixedFilm::kMaxIterations || plan.job.job_id == 0)
        throw std::invalid_argument(
            "a resumed job needs an id and at most 2^39 iterations");
    if (state.film.values() && state.film.iterations() != state.done_count)
        throw std::invalid_argument("a resumed job's film disagrees with its done set");
    if (state.half_b.values()) {
        if (!state.film.values() || state.half_b.values() != state.film.values() ||
            state.half_b.iterations() > state.film.iterations())
            throw std::invalid_argument(
                "a resumed job's half-sum disagrees with its film");
        state.film.Subtract(state.half_b);  // held split while queued (queue_)
    }
    next_job_ = std::max(next_job_, plan.job.job_id + 1);
    plan.job.flush_interval_ms = uint32_t(std::max(1.0, cfg_.flush_interval_s * 1000));
    plan.job.lease_ms = uint32_t(std::max(10.0, cfg_.lease_s * 1000));
    if (!plan.client.empty()) clients_[plan.client] = now;
    spdlog::info("job {}: resumed from a checkpoint with {} iteration(s) done",
                 plan.job.job_id, state.done_count);
    Enqueue(std::move(state));
    ++version_;
    ++metrics_.jobs_submitted;
    if (!job_) StartNext(now);
    YieldIfOutranked(now);
}

// The job at the head of the queue may outrank the running one before any worker has
// been ready for it: nothing of it has run in this process, so it goes back to the queue
// (its sums and done set, if resumed, with it) and the higher one starts. Once a worker
// is ready the running job is never preempted.
void Scheduler::YieldIfOutranked(double now) {
    if (!job_ || job_->started || job_->stopping || queue_.empty() ||
        queue_.front().plan.priority <= job_->plan.priority)
        return;
    const uint64_t id = job_->plan.job.job_id;
    spdlog::info("job {}: not started yet; job {} of higher priority goes first", id,
                 queue_.front().plan.job.job_id);
    for (auto& [sid, s] : sessions_) {
        if (s.state != SessionState::kIdle) SendTo(s.peer, msg::JobEnd{id, false}, now);
        s.state = SessionState::kIdle;
        s.leases.clear();
        s.refusal.clear();
    }
    JobState state;
    state.plan = std::move(job_->plan);
    if (job_->from_checkpoint > 0) {
        state.film = std::move(job_->film);
        state.done_bits = std::move(job_->done_bits);
        state.done_count = job_->done_count;
    }
    state.next_fresh = job_->from_checkpoint > 0 ? job_->next_fresh : 0;
    state.elapsed_s = job_->elapsed_before;
    job_.reset();
    Enqueue(std::move(state));
    ++version_;
    StartNext(now);
}

// The queue's order: higher priority first, then lower id (first come, first served).
void Scheduler::Enqueue(JobState state) {
    const int32_t p = state.plan.priority;
    const uint64_t id = state.plan.job.job_id;
    const auto pos = std::find_if(queue_.begin(), queue_.end(), [&](const JobState& q) {
        return q.plan.priority < p || (q.plan.priority == p && q.plan.job.job_id > id);
    });
    queue_.insert(pos, std::move(state));
}

void Scheduler::ForEachJob(double now,
                           const std::function<void(const JobView&)>& f) const {
    if (job_) {
        const double elapsed = job_->started ? now - job_->t_start : job_->elapsed_before;
        f(JobView{job_->plan, &job_->film, &job_->done_bits, job_->done_count,
                  job_->next_fresh, elapsed, &job_->half_b});
    }
    for (const JobState& q : queue_)
        f(JobView{q.plan, q.film.values() ? &q.film : nullptr,
                  q.done_bits.empty() ? nullptr : &q.done_bits, q.done_count,
                  q.next_fresh, q.elapsed_s, q.half_b.values() ? &q.half_b : nullptr});
}

void Scheduler::StartNext(double now) {
    if (queue_.empty() || shutting_down_) return;
    job_ = std::make_unique<ActiveJob>();
    JobState state = std::move(queue_.front());
    queue_.erase(queue_.begin());
    job_->plan = std::move(state.plan);
    const auto& st = job_->plan.job.settings;
    job_->limit =
        job_->plan.iterations ? job_->plan.iterations : FixedFilm::kMaxIterations;
    if (state.film.values()) {
        // Resumed: every iteration below next_fresh that is not done is handed out again.
        job_->film = std::move(state.film);
        job_->half_b = state.half_b.values() ? std::move(state.half_b)
                                             : FixedFilm(st.width, st.height);
        job_->done_bits = std::move(state.done_bits);
        job_->done_count = state.done_count;
        job_->from_checkpoint = state.done_count;
        job_->next_fresh = std::min(state.next_fresh, job_->limit);
        for (uint64_t i = 0; i < job_->next_fresh; ++i)
            if (!job_->IsDone(i)) job_->requeued.insert(i);
    } else {
        try {
            job_->film = FixedFilm(st.width, st.height);
            job_->half_b = FixedFilm(st.width, st.height);
        } catch (const std::bad_alloc&) {
            Finish(now, "the coordinator cannot allocate the sums of a " +
                            std::to_string(st.width) + "x" + std::to_string(st.height) +
                            " job");
            return;  // Finish started the next one
        }
        job_->next_fresh = 0;
    }
    job_->elapsed_before = state.elapsed_s;
    if (!job_->plan.snapshot_at.empty())
        job_->snapshots.emplace(job_->plan.snapshot_dir, job_->plan.snapshot_at,
                                state.elapsed_s);
    if (!assets_->Admitted(job_->plan.job.job_id)) {  // resumed from a checkpoint
        try {
            assets_->Admit(job_->plan.job);
        } catch (const std::invalid_argument& e) {
            Finish(now, e.what());
            return;  // Finish started the next one
        }
    }
    spdlog::info(
        "job {}: {} ({}x{}, {}), {}", job_->plan.job.job_id, job_->plan.job.scene_path,
        st.width, st.height, AlgorithmName(st.algorithm),
        job_->plan.iterations ? std::to_string(job_->plan.iterations) + " iterations"
                              : std::to_string(job_->plan.time_budget_s) + " s");
    for (auto& [id, s] : sessions_) OfferJob(s, now);
    MaybeFinish(now);  // a resumed job may have nothing left to do
}

void Scheduler::OfferJob(Session& s, double now) {
    if (!job_ || job_->stopping || s.state != SessionState::kIdle) return;
    StatsOf(s);
    s.state = SessionState::kLoading;
    job_->refused_since = -1;  // someone new may take it
    SendTo(s.peer, job_->plan.job, now);
}

Scheduler::Session* Scheduler::SessionOf(const std::string& peer, uint64_t session_id) {
    const auto it = peer_session_.find(peer);
    if (it == peer_session_.end() || it->second != session_id) return nullptr;
    return &sessions_.at(it->second);
}

WorkerStats& Scheduler::StatsOf(const Session& s) {
    auto [it, fresh] =
        job_->stats_by_name.try_emplace(s.hello.worker_name, job_->stats.size());
    if (fresh) {
        WorkerStats w;
        w.name = s.hello.worker_name;
        job_->stats.push_back(w);
    }
    WorkerStats& w = job_->stats[it->second];
    w.build_version = s.hello.build_version;
    w.device = s.hello.device;
    w.pid = s.hello.pid;
    return w;
}

// Hands the session iterations until it holds `credits` unrendered ones.
void Scheduler::Fill(Session& s, double now) {
    if (!job_ || s.state != SessionState::kReady) return;
    uint32_t unrendered = 0;
    for (const uint64_t i : s.leases)
        if (!job_->leases.at(i).rendered) ++unrendered;
    msg::Assign a{job_->plan.job.job_id, {}};
    while (unrendered < s.credits) {
        const auto i = job_->Next();
        if (!i) break;
        job_->leases[*i] = Lease{s.id, now + cfg_.lease_s, false};
        s.leases.insert(*i);
        a.iterations.push_back(*i);
        ++unrendered;
    }
    if (!a.iterations.empty()) SendTo(s.peer, std::move(a), now);
}

void Scheduler::Release(Session& s, uint64_t iteration, bool requeue) {
    s.leases.erase(iteration);
    job_->leases.erase(iteration);
    if (requeue && !job_->IsDone(iteration)) {
        job_->requeued.insert(iteration);
        ++job_->requeued_count;
        ++metrics_.iterations_requeued;
        ++StatsOf(s).iterations_lost;
    }
}

void Scheduler::EndSession(uint64_t id, const std::string& why, bool tell, double now) {
    auto it = sessions_.find(id);
    if (it == sessions_.end()) return;
    Session& s = it->second;
    if (s.leases.empty() && !tell)
        spdlog::info("worker {} (session {}): {}", s.hello.worker_name, id, why);
    else
        spdlog::warn("worker {} (session {}): {}; {} lease(s) handed out again",
                     s.hello.worker_name, id, why, s.leases.size());
    if (job_) {
        const std::vector<uint64_t> held(s.leases.begin(), s.leases.end());
        for (const uint64_t i : held) Release(s, i, true);
    }
    if (tell) Refuse(s.peer, msg::RefusalCode::kSessionEnded, why, now, id);
    peer_session_.erase(s.peer);
    sessions_.erase(it);
    if (job_) {
        for (auto& [sid, other] : sessions_) Fill(other, now);
        MaybeFinish(now);
    }
}

void Scheduler::BeginStop(double now, bool interrupted) {
    if (!job_ || job_->stopping) return;
    job_->stopping = true;
    job_->interrupted = interrupted;
    job_->drain_deadline = now + cfg_.drain_timeout_s;
    spdlog::info("job {}: {}; collecting the final flushes", job_->plan.job.job_id,
                 job_->cancelled                  ? "cancelled"
                 : interrupted                    ? "stop requested"
                 : !job_->stopped_because.empty() ? job_->stopped_because
                                                  : "time budget spent");
    for (auto& [id, s] : sessions_) {
        if (s.state == SessionState::kReady) {
            s.state = SessionState::kDraining;
            SendTo(s.peer, msg::Drain{job_->plan.job.job_id}, now);
        } else if (s.state == SessionState::kLoading) {
            s.state = SessionState::kOut;
        }
    }
    MaybeFinish(now);
}

void Scheduler::RequestStop(double now) {
    if (!job_) return;
    if (job_->stopping) {
        Finish(now, "");
        return;
    }
    BeginStop(now, true);
}

void Scheduler::MaybeFinish(double now) {
    if (!job_) return;
    if (job_->plan.iterations && job_->done_count == job_->plan.iterations) {
        Finish(now, "");
        return;
    }
    if (job_->stopping) {
        // Past the drain deadline a draining worker is still waited for while it renders
        // the iteration in hand: that lease's deadline bounds it (Tick ends the session).
        bool waiting = false, in_hand = false;
        for (const auto& [id, s] : sessions_) {
            if (s.state != SessionState::kDraining) continue;
            waiting = true;
            for (const uint64_t i : s.leases)
                if (!job_->leases.at(i).rendered) in_hand = true;
        }
        if (!waiting || (now >= job_->drain_deadline && !in_hand)) Finish(now, "");
    }
}

void Scheduler::Finish(double now, const std::string& error) {
    JobOutcome o;
    o.plan = job_->plan;
    o.error_estimate = EstimateFromHalves(job_->film, job_->half_b);
    o.film = std::move(job_->film);
    if (o.film.values() && job_->half_b.values()) o.film.Merge(job_->half_b);
    job_->half_b = FixedFilm();
    o.interrupted = job_->interrupted;
    o.cancelled = job_->cancelled;
    o.error = error;
    o.stopped_because = job_->stopped_because;
    if (o.error.empty() && o.film.iterations() == 0)
        o.error = std::string("the job was ") + (o.interrupted ? "stopped" : "ended") +
                  " before any iteration finished: nothing to write";
    o.seconds = job_->started ? now - job_->t_start : 0;
    o.rays = job_->rays;
    o.samples = job_->samples;
    o.invalid_samples = job_->invalid_samples;
    o.bidir = job_->bidir;
    o.flushes_dropped = job_->flushes_dropped;
    o.messages_dropped = messages_dropped_;
    o.iterations_requeued = job_->requeued_count;
    o.iterations_from_checkpoint = job_->from_checkpoint;
    o.receive_seconds = job_->receive_seconds;
    o.frames_summed = job_->frames_summed;
    o.workers = job_->stats;
    const uint64_t job_id = job_->plan.job.job_id;
    assets_->Forget(job_id);
    ++(o.cancelled        ? metrics_.jobs_cancelled
       : !o.error.empty() ? metrics_.jobs_failed
       : o.interrupted    ? metrics_.jobs_interrupted
                          : metrics_.jobs_done);
    if (error.empty())
        spdlog::info("job {}: {} iteration(s) summed in {:.2f} s", job_id,
                     o.film.iterations(), o.seconds);
    else
        spdlog::error("job {} failed: {}", job_id, error);
    for (auto& [id, s] : sessions_) {
        if (s.state != SessionState::kIdle)
            SendTo(s.peer, msg::JobEnd{job_id, cfg_.shutdown_workers}, now);
        s.state = SessionState::kIdle;
        s.leases.clear();
        s.refusal.clear();
    }
    RememberFinished(o, now);
    job_.reset();
    ++version_;
    if (!o.plan.client.empty()) {
        msg::Result r;
        r.job_id = job_id;
        r.iterations = o.film.iterations();
        r.width = uint32_t(o.plan.job.settings.width);
        r.height = uint32_t(o.plan.job.settings.height);
        r.interrupted = o.interrupted;
        r.cancelled = o.cancelled;
        r.error = o.error;
        if (o.error.empty()) {
            r.report_json = JobReport(o).dump();
            if (r.report_json.size() > codec::kMaxReportBytes) r.report_json = "{}";
            std::string fr;
            try {
                fr = o.film.Frame();
            } catch (const std::bad_alloc&) {
                r.error = "the coordinator ran out of memory building the result's frame";
                r.report_json.clear();
            }
            if (archive_) archive_->Keep(o.plan.client, r, fr);
            const bool has_frame = r.error.empty();
            SendTo(o.plan.client, std::move(r), now, std::move(fr), has_frame);
        } else {
            if (archive_) archive_->Keep(o.plan.client, r, {});
            SendTo(o.plan.client, std::move(r), now);
        }
        clients_.erase(o.plan.client);
    }
    outcomes_.push_back(std::move(o));
    StartNext(now);
}

std::optional<JobOutcome> Scheduler::TakeOutcome() {
    if (outcomes_.empty()) return std::nullopt;
    JobOutcome o = std::move(outcomes_.front());
    outcomes_.erase(outcomes_.begin());
    return o;
}

// --- receiving
// --------------------------------------------------------------------------

// The message of a packet, or none (counted and logged) when it is malformed or its pixel
// frame is missing or unexpected.
std::optional<msg::Message> Scheduler::DecodePacket(const Packet& p) {
    msg::Message m;
    try {
        m = codec::Decode(p.header);
    } catch (const ProtocolError& e) {
        CountDrop("malformed");
        spdlog::warn("dropped a malformed message ({} bytes) from peer {}: {}",
                     p.header.size(), PeerName(p.peer), e.what());
        return std::nullopt;
    }
    const bool frame_expected = std::holds_alternative<msg::Flush>(m.body) &&
                                !std::get<msg::Flush>(m.body).iterations.empty();
    if (p.has_frame != frame_expected) {
        CountDrop("frame_mismatch");
        spdlog::warn("dropped a {} with {} pixel frame", msg::BodyName(m.body),
                     p.has_frame ? "an unexpected" : "no");
        return std::nullopt;
    }
    return m;
}

// A worker's Hello: a new session, unless its name is held by another live one.
void Scheduler::OnHello(const std::string& peer, const msg::Hello& h, double now) {
    if (const auto it = peer_session_.find(peer); it != peer_session_.end())
        EndSession(it->second, "said Hello again", false, now);
    // A worker's name is its identity in reports and logs: a second connection may not
    // take over the name of a live session, unless it is the same process (host, pid and
    // its random instance number) coming back on a new connection.
    for (const auto& [id, other] : sessions_) {
        if (other.hello.worker_name != h.worker_name) continue;
        if (other.hello.instance == h.instance && other.hello.pid == h.pid &&
            other.hello.device.host == h.device.host) {
            EndSession(id, "came back on a new connection", false, now);
            break;
        }
        CountDrop("name_in_use");
        spdlog::warn(
            "refused a second worker named {} (pid {} on {}): session {} holds "
            "that name",
            h.worker_name, h.pid, h.device.host, id);
        Refuse(peer, msg::RefusalCode::kNameInUse,
               "the worker name '" + h.worker_name + "' is held by a live session (pid " +
                   std::to_string(other.hello.pid) + " on " + other.hello.device.host +
                   "): give this worker another --name",
               now, 0);
        return;
    }
    Session s;
    s.id = next_session_++;
    s.peer = peer;
    s.hello = h;
    s.credits = std::min(cfg_.credits, h.max_credits);
    s.last_heard = now;
    const uint64_t id = s.id;
    sessions_[id] = std::move(s);
    peer_session_[peer] = id;
    spdlog::info("worker {} (pid {}, {} thread(s), build {}) joined as session {}",
                 h.worker_name, h.pid, h.device.threads, h.build_version, id);
    SendTo(peer, msg::Welcome{id, uint32_t(cfg_.heartbeat_s * 1000), cfg_.liveness}, now);
    OfferJob(sessions_[id], now);
}

// The session has loaded the running job's scene: it may take iterations.
void Scheduler::OnJobReady(Session& s, const msg::JobReady& r, double now) {
    if (s.state != SessionState::kLoading) return;
    s.state = SessionState::kReady;
    StatsOf(s).load_seconds = r.load_seconds;
    if (!job_->started) {
        job_->started = true;
        job_->t_start = now - job_->elapsed_before;
    }
    Fill(s, now);
}

// The worker refused the running job.
void Scheduler::OnRefusal(Session& s, const msg::Refusal& r, double now) {
    StatsOf(s).refusal = r.reason;
    spdlog::warn("worker {} refused job {}: {}", s.hello.worker_name, r.job_id, r.reason);
    // The worker sits the job out, whatever its reason: another worker may have the
    // assets, the memory or the same scene file. The job fails only when every worker
    // there is has refused it (CheckRefused).
    const std::vector<uint64_t> held(s.leases.begin(), s.leases.end());
    for (const uint64_t i : held) Release(s, i, true);
    s.state = SessionState::kOut;
    s.refusal = r.reason.empty() ? "no reason given" : r.reason;
    for (auto& [sid, other] : sessions_) Fill(other, now);
    MaybeFinish(now);
    CheckRefused(now);
}

// An iteration of the running job is in the worker's sum: its lease now waits for the
// flush.
void Scheduler::OnRendered(Session& s, const msg::Rendered& r, double now) {
    const auto it = job_->leases.find(r.iteration);
    if (it == job_->leases.end() || it->second.session != s.id) return;
    it->second.rendered = true;
    it->second.deadline = now + cfg_.lease_s;
    // The session's next unrendered iteration starts now: its lease counts from here, not
    // from when it was handed out behind this one.
    for (const uint64_t i : s.leases) {
        Lease& l = job_->leases.at(i);
        if (!l.rendered) l.deadline = std::max(l.deadline, now + cfg_.lease_s);
    }
    if (job_->stopping) job_->drain_deadline = now + cfg_.drain_timeout_s;
    Fill(s, now);
}

void Scheduler::OnPacket(const Packet& p, double now) {
    const std::optional<msg::Message> decoded = DecodePacket(p);
    if (!decoded) return;
    const msg::Message& m = *decoded;

    // Messages that need no session.
    if (const auto* h = std::get_if<msg::Hello>(&m.body)) {
        OnHello(p.peer, *h, now);
        return;
    }
    if (auto* sub = std::get_if<msg::Submit>(&m.body)) {
        OnSubmit(p.peer, *sub, now);
        return;
    }
    if (std::holds_alternative<msg::StatusRequest>(m.body)) {
        SendTo(p.peer, msg::StatusReply{StatusJson(now)}, now);
        return;
    }
    if (std::holds_alternative<msg::JobsRequest>(m.body)) {
        SendTo(p.peer, msg::JobsReply{JobsJson(Jobs(now)).dump()}, now);
        return;
    }
    if (const auto* c = std::get_if<msg::Cancel>(&m.body)) {
        OnCancel(p.peer, *c, now);
        return;
    }

    Session* s = SessionOf(p.peer, m.session);
    if (!s) {
        CountDrop("unknown_session");
        if (std::holds_alternative<msg::Flush>(m.body)) {
            spdlog::warn("dropped a late flush from an ended session {}", m.session);
            if (job_) ++job_->flushes_dropped;
        }
        if (!std::holds_alternative<msg::Bye>(m.body) &&
            !std::holds_alternative<msg::Refusal>(m.body))
            Refuse(p.peer, msg::RefusalCode::kUnknownSession,
                   "unknown session: say Hello", now, m.session);
        return;
    }
    s->last_heard = now;
    if (job_) StatsOf(*s).bytes_received += p.header.size() + p.frame_bytes().size();
    const uint64_t current_job = job_ ? job_->plan.job.job_id : 0;

    std::visit(msg::Overload{
                   [&](const msg::Heartbeat&) {},
                   [&](const msg::Bye&) { EndSession(s->id, "said Bye", false, now); },
                   [&](const msg::JobReady& r) {
                       if (job_ && r.job_id == current_job) OnJobReady(*s, r, now);
                   },
                   [&](const msg::Refusal& r) {
                       if (job_ && r.job_id == current_job) OnRefusal(*s, r, now);
                   },
                   [&](const msg::Rendered& r) {
                       if (job_ && r.job_id == current_job) OnRendered(*s, r, now);
                   },
                   [&](const msg::AssetRequest& r) {
                       std::string bytes;
                       msg::AssetChunk c = assets_->Serve(current_job, r, bytes);
                       const bool has_frame = c.error.empty();
                       SendTo(p.peer, std::move(c), now, std::move(bytes), has_frame);
                   },
                   [&](const msg::Flush& f) {
                       if (!job_ || f.job_id != current_job) {
                           CountDrop("wrong_job");
                           spdlog::warn("dropped a flush for job {} (running: {})",
                                        f.job_id, current_job);
                           SendTo(p.peer, msg::FlushAck{f.job_id, false}, now);
                           return;
                       }
                       OnFlush(*s, f, p, now);
                   },
                   [&](const auto& other) {
                       CountDrop("unexpected");
                       spdlog::warn("dropped an unexpected {} from worker {}",
                                    msg::BodyName(other), s->hello.worker_name);
                   },
               },
               m.body);
}

// A client's Submit. The same client (routing id) sending it again, as `submit` does when
// the coordinator has been silent (it may have restarted), is told the job it already
// has, or sent that job's kept Result; it never starts a second job.
void Scheduler::OnSubmit(const std::string& peer, const msg::Submit& sub, double now) {
    const auto answer = [&](const JobPlan& plan, uint64_t done_before) {
        clients_[peer] = now;
        SendTo(peer, msg::Accepted{plan.job.job_id, done_before > 0}, now);
    };
    if (job_ && job_->plan.client == peer)
        return answer(job_->plan, job_->from_checkpoint);
    for (const JobState& q : queue_)
        if (q.plan.client == peer) return answer(q.plan, q.done_count);
    msg::Result r;
    std::string frame;
    if (archive_ && archive_->Find(peer, r, frame)) {
        spdlog::info("job {}: sending its kept result again", r.job_id);
        const bool has_frame = r.error.empty();
        SendTo(peer, std::move(r), now, std::move(frame), has_frame);
        return;
    }
    spdlog::info("job submitted by a client: {}", sub.job.scene_path);
    JobPlan plan{sub.job, sub.iterations, sub.time_budget_s, peer, sub.priority};
    plan.target_error = sub.target_error;
    plan.target_rmse = sub.target_rmse;
    plan.snapshot_at = sub.snapshot_at;
    plan.snapshot_dir = sub.snapshot_dir;
    uint64_t id = 0;
    try {
        id = Submit(std::move(plan), now);
    } catch (const std::invalid_argument& e) {
        Refuse(peer, msg::RefusalCode::kBadJob, e.what(), now, 0);
        return;
    }
    SendTo(peer, msg::Accepted{id, false}, now);
}

// A flush from a session that may not send one is dropped; one of the wrong size or with
// a malformed frame ends its session. t_receive: when the frame's check began, where the
// receive timer starts.
bool Scheduler::CheckFlush(Session& s, const msg::Flush& f, const Packet& p, double now,
                           std::chrono::steady_clock::time_point& t_receive) {
    ActiveJob& j = *job_;
    const auto& st = j.plan.job.settings;
    if (s.state != SessionState::kReady && s.state != SessionState::kDraining) {
        CountDrop("flush_not_ready");
        return false;
    }
    if (int(f.width) != st.width || int(f.height) != st.height) {
        ++j.flushes_dropped;  // before EndSession, which may finish the job (and free j)
        ++metrics_.dropped["wrong_size_flush"];
        EndSession(s.id, "sent a flush of the wrong size", true, now);
        return false;
    }
    t_receive = std::chrono::steady_clock::now();
    if (!f.iterations.empty() &&
        !j.film.ValidFrame(p.frame_bytes(), f.iterations.size())) {
        ++j.flushes_dropped;
        ++metrics_.dropped["malformed_frame"];
        EndSession(s.id, "sent a malformed pixel frame", true, now);
        return false;
    }
    return true;
}

bool Scheduler::SumFlush(const Session& s, const msg::Flush& f, const Packet& p,
                         bool& oom) {
    ActiveJob& j = *job_;
    // Summed only if every iteration is this session's and not done: else dropped whole.
    bool valid = true;
    for (const uint64_t i : f.iterations) {
        const auto it = j.leases.find(i);
        if (j.IsDone(i) || it == j.leases.end() || it->second.session != s.id)
            valid = false;
    }
    // Summed here, before anything else changes: AddFrame allocates first, so when memory
    // runs out nothing was added and the flush is dropped whole like a late one.
    oom = false;
    if (valid && !f.iterations.empty()) {
        try {
            HalfFor(j.film, j.half_b).AddFrame(p.frame_bytes(), f.iterations.size());
        } catch (const std::bad_alloc&) {
            oom = true;
            valid = false;
        }
    }
    return valid;
}

void Scheduler::DropFlush(Session& s, WorkerStats& w, const msg::Flush& f, bool oom,
                          double now) {
    ++job_->flushes_dropped;
    ++w.flushes_dropped;
    ++metrics_.dropped[oom ? "out_of_memory" : "late_or_duplicate_flush"];
    if (oom)
        spdlog::error(
            "out of memory summing a flush of {} iteration(s) from worker {}: "
            "dropped, its iterations are rendered again",
            f.iterations.size(), s.hello.worker_name);
    else
        spdlog::warn(
            "dropped a flush of {} iteration(s) from worker {}: late or duplicate",
            f.iterations.size(), s.hello.worker_name);
    for (const uint64_t i : f.iterations) {
        const auto it = job_->leases.find(i);
        if (it != job_->leases.end() && it->second.session == s.id) Release(s, i, true);
    }
    SendTo(s.peer, msg::FlushAck{f.job_id, false}, now);
}

void Scheduler::AcceptFlush(Session& s, WorkerStats& w, const msg::Flush& f,
                            std::chrono::steady_clock::time_point t_receive, double now) {
    ActiveJob& j = *job_;
    if (!f.iterations.empty()) {
        const double seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t_receive)
                .count();
        j.receive_seconds += seconds;
        ++j.frames_summed;
        ++version_;
        metrics_.receive_seconds += seconds;
        ++metrics_.frames_summed;
    }
    for (const uint64_t i : f.iterations) {
        j.MarkDone(i);
        s.leases.erase(i);
        j.leases.erase(i);
    }
    w.iterations_done += f.iterations.size();
    ++w.flushes_accepted;
    metrics_.iterations_summed += f.iterations.size();
    metrics_.worker_iterations[w.name] += f.iterations.size();
    ++metrics_.flushes_accepted;
    w.rays += f.rays;
    w.samples += f.samples;
    w.invalid_samples += f.invalid_samples;
    w.render_seconds += f.render_seconds;
    w.convert_seconds += f.convert_seconds;
    w.pack_seconds += f.pack_seconds;
    w.wait_seconds += f.wait_seconds;
    w.peak_rss_bytes = std::max(w.peak_rss_bytes, f.peak_rss_bytes);
    j.rays += f.rays;
    j.samples += f.samples;
    j.invalid_samples += f.invalid_samples;
    j.bidir.light_vertices += f.light_vertices;
    j.bidir.merges += f.merges;
    j.bidir.light_pass_ns += f.light_pass_ns;
    j.bidir.grid_build_ns += f.grid_build_ns;
    j.bidir.photon_map_bytes = std::max(j.bidir.photon_map_bytes, f.photon_map_bytes);
    SendTo(s.peer, msg::FlushAck{f.job_id, true}, now);
}

void Scheduler::OnFlush(Session& s, const msg::Flush& f, const Packet& p, double now) {
    WorkerStats& w = StatsOf(s);
    metrics_.flush_bytes_received += p.header.size() + p.frame_bytes().size();
    std::chrono::steady_clock::time_point t_receive;
    if (!CheckFlush(s, f, p, now, t_receive)) return;
    bool oom = false;
    if (SumFlush(s, f, p, oom)) {
        AcceptFlush(s, w, f, t_receive, now);
        if (!f.iterations.empty()) CheckTargetError(now);
    } else {
        DropFlush(s, w, f, oom, now);
    }
    if (f.final) {
        const std::vector<uint64_t> held(s.leases.begin(), s.leases.end());
        for (const uint64_t i : held) Release(s, i, !job_->stopping);
        s.state = SessionState::kOut;
    }
    Fill(s, now);
    MaybeFinish(now);
}

void Scheduler::Tick(double now) {
    const double dead_after = cfg_.heartbeat_s * cfg_.liveness;
    std::vector<std::pair<uint64_t, std::string>> ending;
    for (auto& [id, s] : sessions_) {
        if (now - s.last_heard > dead_after) {
            ++metrics_.sessions_timed_out;
            ending.emplace_back(
                id, "missed " + std::to_string(cfg_.liveness) + " heartbeats");
            continue;
        }
        if (job_) {
            for (const uint64_t i : s.leases) {
                if (job_->leases.at(i).deadline < now) {
                    ++metrics_.leases_expired;
                    ending.emplace_back(id, "let the lease on iteration " +
                                                std::to_string(i) + " expire");
                    break;
                }
            }
        }
    }
    for (const auto& [id, why] : ending) EndSession(id, why, true, now);
    for (auto& [id, s] : sessions_)
        if (now - s.last_sent >= cfg_.heartbeat_s) SendTo(s.peer, msg::Heartbeat{}, now);
    SendProgress(now);
    if (!job_) return;
    MaybeSnapshot(now);
    if (job_->started && !job_->stopping && job_->plan.time_budget_s > 0 &&
        now - job_->t_start >= job_->plan.time_budget_s)
        BeginStop(now, false);
    for (auto& [id, s] : sessions_) Fill(s, now);
    MaybeFinish(now);
    CheckRefused(now);
}

void Scheduler::CheckRefused(double now) {
    if (!job_ || job_->stopping) return;
    size_t refused = 0;
    bool taker = false;  // a session loading, ready for or draining this job
    for (const auto& [id, s] : sessions_) {
        if (!s.refusal.empty())
            ++refused;
        else if (s.state != SessionState::kOut)
            taker = true;
    }
    if (taker || refused == 0) {
        job_->refused_since = -1;
        return;
    }
    if (job_->refused_since < 0) job_->refused_since = now;
    const bool all_there_are =
        cfg_.expected_workers > 0 && refused >= cfg_.expected_workers;
    if (!all_there_are && now - job_->refused_since < cfg_.refused_timeout_s) return;
    std::string why =
        "no worker can take job " + std::to_string(job_->plan.job.job_id) + ":";
    for (const auto& [id, s] : sessions_)
        if (!s.refusal.empty())
            why += " worker " + s.hello.worker_name + ": " + s.refusal + ";";
    why.pop_back();
    // Keep what was summed before the refusals (a worker's memory can run out mid-job).
    if (job_->done_count > 0) {
        spdlog::error("{}", why);
        job_->interrupted = true;
        job_->stopped_because = why;
        Finish(now, "");
    } else {
        Finish(now, why);
    }
}

void Scheduler::FailQueued(const std::string& why, double now) {
    std::vector<JobState> queued = std::move(queue_);
    queue_.clear();
    for (JobState& q : queued) {
        spdlog::warn("job {}: not run: {}", q.plan.job.job_id, why);
        assets_->Forget(q.plan.job.job_id);
        ++version_;
        JobOutcome o;
        o.plan = std::move(q.plan);
        o.error = "job " + std::to_string(o.plan.job.job_id) + " was not run: " + why;
        AnswerNotRun(o, false, now);
    }
}

// A job that never ran (failed or cancelled while queued): its client is told, its
// outcome kept.
void Scheduler::AnswerNotRun(JobOutcome& o, bool cancelled, double now) {
    o.interrupted = true;
    o.cancelled = cancelled;
    ++(cancelled ? metrics_.jobs_cancelled : metrics_.jobs_failed);
    if (!o.plan.client.empty()) {
        msg::Result r;
        r.job_id = o.plan.job.job_id;
        r.width = uint32_t(o.plan.job.settings.width);
        r.height = uint32_t(o.plan.job.settings.height);
        r.interrupted = true;
        r.cancelled = cancelled;
        r.error = o.error;
        if (archive_) archive_->Keep(o.plan.client, r, {});
        SendTo(o.plan.client, std::move(r), now);
        clients_.erase(o.plan.client);
    }
    RememberFinished(o, now);
    outcomes_.push_back(std::move(o));
}

void Scheduler::Shutdown(double now, const std::string& why) {
    if (!shutting_down_) {
        shutting_down_ = true;
        FailQueued(why, now);
        if (job_) BeginStop(now, true);
        return;
    }
    RequestStop(now);  // a second request: finish at once with what is summed
}

void Scheduler::CheckTargetError(double now) {
    if (!job_ || job_->stopping || job_->plan.target_error <= 0) return;
    job_->estimate = EstimateFromHalves(job_->film, job_->half_b);
    job_->estimate_n = job_->done_count;
    job_->estimate_at = std::chrono::steady_clock::now();
    if (!job_->estimate ||
        !BelowTarget(*job_->estimate, job_->plan.target_error, job_->plan.target_rmse))
        return;
    spdlog::info(
        "job {}: estimated {} {:.6g} below the target {:.6g} after {} iterations",
        job_->plan.job.job_id, job_->plan.target_rmse ? "RMSE" : "relative MSE",
        job_->plan.target_rmse ? job_->estimate->rmse : job_->estimate->rel_mse,
        job_->plan.target_error, job_->done_count);
    job_->stopped_because = kTargetErrorReached;
    BeginStop(now, false);
}

void Scheduler::MaybeSnapshot(double now) {
    if (!job_ || !job_->started || !job_->snapshots) return;
    const double seconds = now - job_->t_start;
    if (!job_->snapshots->Due(seconds)) return;
    try {
        job_->snapshots->Write(seconds, FilmOfHalves(job_->film, job_->half_b),
                               EstimateFromHalves(job_->film, job_->half_b));
    } catch (const std::bad_alloc&) {
        spdlog::error("snapshot at {:.2f} s not written: out of memory", seconds);
    }
}

std::optional<ErrorEstimate> Scheduler::RunningErrorEstimate() const {
    if (!job_) return std::nullopt;
    const auto t = std::chrono::steady_clock::now();
    if (job_->estimate_n != job_->done_count &&
        (!job_->estimate || t - job_->estimate_at >= std::chrono::seconds(1))) {
        // Without an estimate yet the check of the halves' sizes is free: no pass.
        job_->estimate = EstimateFromHalves(job_->film, job_->half_b);
        job_->estimate_n = job_->done_count;
        job_->estimate_at = t;
    }
    return job_->estimate;
}

bool Scheduler::job_started() const { return job_ && job_->started; }

uint64_t Scheduler::done_count() const { return job_ ? job_->done_count : 0; }

std::string Scheduler::StatusJson(double now) const {
    static const char* const kState[] = {"idle", "loading", "ready", "draining", "out"};
    nlohmann::json j;
    j["workers"] = nlohmann::json::array();
    for (const auto& [id, s] : sessions_) {
        nlohmann::json w = {
            {"name", s.hello.worker_name},       {"session", id},
            {"host", s.hello.device.host},       {"state", kState[int(s.state)]},
            {"threads", s.hello.device.threads}, {"cores", s.hello.device.cores},
            {"leases", s.leases.size()},         {"last_heard_s", now - s.last_heard}};
        if (job_)
            if (const auto it = job_->stats_by_name.find(s.hello.worker_name);
                it != job_->stats_by_name.end())
                w["iterations_done"] = job_->stats[it->second].iterations_done;
        j["workers"].push_back(w);
    }
    j["queued_jobs"] = queue_.size();
    j["messages_dropped"] = messages_dropped_;
    if (job_) {
        j["job"] = {{"id", job_->plan.job.job_id},
                    {"scene", job_->plan.job.scene_path},
                    {"iterations_requested", job_->plan.iterations},
                    {"time_budget_s", job_->plan.time_budget_s},
                    {"iterations_done", job_->done_count},
                    {"leases", job_->leases.size()},
                    {"requeued", job_->requeued.size()},
                    {"iterations_requeued", job_->requeued_count},
                    {"flushes_dropped", job_->flushes_dropped},
                    {"elapsed_s", job_->started ? now - job_->t_start : 0.0},
                    {"stopping", job_->stopping},
                    {"error_estimate_rel_mse", nullptr},
                    {"error_estimate_rmse", nullptr}};
        if (const auto e = RunningErrorEstimate()) {
            j["job"]["error_estimate_rel_mse"] = e->rel_mse;
            j["job"]["error_estimate_rmse"] = e->rmse;
        }
    } else {
        j["job"] = nullptr;
    }
    return j.dump();
}

// --- job control
// ------------------------------------------------------------------------

std::string Scheduler::Cancel(uint64_t id, double now) {
    if (job_ && job_->plan.job.job_id == id) {
        const bool again = job_->stopping;
        job_->cancelled = true;
        ++version_;
        if (again) {
            job_->interrupted = true;
            spdlog::info("job {}: cancelled again; finishing with what is summed", id);
            Finish(now, "");
            return "job " + std::to_string(id) + " finished with what was summed";
        }
        BeginStop(now, true);
        return "job " + std::to_string(id) +
               " is stopping; its client gets what is summed";
    }
    const auto it = std::find_if(queue_.begin(), queue_.end(), [&](const JobState& q) {
        return q.plan.job.job_id == id;
    });
    if (it == queue_.end())
        throw std::invalid_argument("no queued or running job " + std::to_string(id));
    JobOutcome o;
    o.plan = std::move(it->plan);
    queue_.erase(it);
    assets_->Forget(id);
    ++version_;
    o.error = "job " + std::to_string(id) + " was cancelled before it ran";
    spdlog::info("job {}: cancelled while queued", id);
    AnswerNotRun(o, true, now);
    return "job " + std::to_string(id) + " removed from the queue";
}

void Scheduler::OnCancel(const std::string& peer, const msg::Cancel& c, double now) {
    msg::CancelReply reply{c.job_id, false, ""};
    try {
        spdlog::info("client {} cancels job {}", PeerName(peer), c.job_id);
        reply.reason = Cancel(c.job_id, now);
        reply.ok = true;
    } catch (const std::invalid_argument& e) {
        reply.reason = e.what();
    }
    SendTo(peer, std::move(reply), now);
}

JobSummary Scheduler::SummaryOfRunning(double now) const {
    const ActiveJob& j = *job_;
    JobSummary s;
    s.id = j.plan.job.job_id;
    s.state = JobStateKind::kRunning;
    s.priority = j.plan.priority;
    s.done = j.done_count;
    s.asked = j.plan.iterations;
    s.budget_s = j.plan.time_budget_s;
    s.elapsed_s = j.started ? now - j.t_start : j.elapsed_before;
    // The rate of this run: iterations summed since the first ready worker, over the
    // time since then (a checkpoint's iterations and time are not this run's).
    const double run_s = s.elapsed_s - j.elapsed_before;
    if (j.started && run_s > 0)
        s.it_per_s = double(j.done_count - j.from_checkpoint) / run_s;
    if (s.asked > 0 && s.it_per_s > 0)
        s.eta_s = double(s.asked - std::min(s.asked, s.done)) / s.it_per_s;
    else if (s.asked == 0 && j.started)
        s.eta_s = std::max(0.0, s.budget_s - s.elapsed_s);
    s.client = j.plan.client.empty() ? "" : PeerName(j.plan.client);
    s.scene = j.plan.job.scene_path;
    // The live estimate's relative MSE (RMSE for a --target-rmse job), at most once a
    // second (RunningErrorEstimate).
    if (const auto e = RunningErrorEstimate())
        s.error_estimate = j.plan.target_rmse ? e->rmse : e->rel_mse;
    return s;
}

std::vector<JobSummary> Scheduler::Jobs(double now) const {
    std::vector<JobSummary> out;
    if (job_) out.push_back(SummaryOfRunning(now));
    for (const JobState& q : queue_) {
        JobSummary s;
        s.id = q.plan.job.job_id;
        s.priority = q.plan.priority;
        s.done = q.done_count;
        s.asked = q.plan.iterations;
        s.budget_s = q.plan.time_budget_s;
        s.elapsed_s = q.elapsed_s;
        s.client = q.plan.client.empty() ? "" : PeerName(q.plan.client);
        s.scene = q.plan.job.scene_path;
        out.push_back(std::move(s));
    }
    out.insert(out.end(), history_.rbegin(), history_.rend());
    return out;
}

void Scheduler::RememberFinished(const JobOutcome& o, double now) {
    JobSummary s;
    if (job_ && job_->plan.job.job_id == o.plan.job.job_id) s = SummaryOfRunning(now);
    s.id = o.plan.job.job_id;
    s.priority = o.plan.priority;
    s.done = o.film.iterations();
    s.asked = o.plan.iterations;
    s.budget_s = o.plan.time_budget_s;
    s.elapsed_s = o.seconds;
    s.eta_s = -1;
    s.client = o.plan.client.empty() ? "" : PeerName(o.plan.client);
    s.scene = o.plan.job.scene_path;
    s.error = !o.error.empty() ? o.error : o.stopped_because;
    if (o.cancelled) {
        s.state = JobStateKind::kCancelled;
        if (s.error.empty()) s.error = "cancelled";
    } else {
        s.state = s.error.empty() ? JobStateKind::kDone : JobStateKind::kFailed;
        if (o.interrupted && s.error.empty()) s.error = "stopped";
    }
    history_.push_back(std::move(s));
    if (history_.size() > kJobHistory) history_.erase(history_.begin());
}

// Clients hear from us at least every second whatever the workers' interval, so that
// `submit --wait-s` (its silence limit) never runs out during a long job: the progress of
// their job, or a heartbeat when there is none.
void Scheduler::SendProgress(double now) {
    std::vector<JobSummary> jobs;
    for (auto& [peer, last] : clients_) {
        if (now - last < std::min(cfg_.heartbeat_s, 1.0)) continue;
        if (jobs.empty()) jobs = Jobs(now);
        const auto it = std::find_if(jobs.begin(), jobs.end(), [&](const JobSummary& j) {
            return (j.state == JobStateKind::kRunning ||
                    j.state == JobStateKind::kQueued) &&
                   j.client == PeerName(peer);
        });
        if (it == jobs.end()) {
            SendTo(peer, msg::Heartbeat{}, now);
        } else {
            SendTo(peer,
                   msg::Progress{it->id, JobStateName(it->state), it->done, it->asked,
                                 it->budget_s, it->elapsed_s, it->it_per_s, it->eta_s},
                   now);
        }
        last = now;
    }
}

}  // namespace lumenfarm
