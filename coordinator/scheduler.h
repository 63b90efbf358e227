// The coordinator's logic: who renders which iteration, and which results count.
//
// A job is a set of iteration indices: [0, N) for a count, or an open range cut off by a
// wall-clock budget or a stop request. The scheduler hands them to worker sessions as
// leases (an iteration, its session, a deadline), at most `credits` not-yet-rendered
// leases per session, and sums the films that come back in flushes exactly (FixedFilm).
//
// Every iteration is counted exactly once (DESIGN.md invariant 3): a flush is summed only
// if every iteration in it is leased to the session that sent it and not yet done;
// otherwise it is dropped whole and its sender's leases in it are handed out again. A
// session that misses `liveness` heartbeats, lets a lease expire, sends a bad frame, says
// Bye or says Hello again ends, and its leases go back to the queue (lowest index first).
// Since an iteration is a pure function of its index, the redone iteration adds the same
// pixels.
//
// Jobs wait in one queue ordered by priority (higher first), then by id (first come,
// first served); the job at its head runs when the running one ends. A running job is
// never preempted once a worker has been ready for it: a higher-priority job submitted
// meanwhile waits for it (before that, it goes back to the queue and yields). Cancel ends
// a queued job at once and a running one like a stop request (README "Job control").
//
// No ZeroMQ here: packets come in through OnPacket and go out through a Transport, and
// time is a number the caller passes, so tests drive it with a fake transport and a fake
// clock.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "coordinator/asset_store.h"
#include "coordinator/farm_metrics.h"
#include "core/error_metrics.h"
#include "proto/fixed_film.h"
#include "proto/messages.h"
#include "proto/transport.h"

namespace lumenfarm {

struct SchedulerConfig {
    double heartbeat_s = 1.0;
    uint32_t liveness = 3;          // a worker is dead after this many silent heartbeats
    double lease_s = 60;            // to render an iteration, then again to flush it
    uint32_t credits = 2;           // unrendered leases per session (capped by its Hello)
    double flush_interval_s = 1.0;  // told to workers
    double drain_timeout_s = 30;    // after a stop, how long to wait for final flushes,
                                    // counted from the last progress of a draining worker
    // A job that every connected worker has refused fails after this long (unless another
    // worker takes it meanwhile); the next job then runs.
    double refused_timeout_s = 10;
    // > 0: the number of workers there will ever be (the embedded farm): once that many
    // have refused the job, it fails at once.
    size_t expected_workers = 0;
    // The coordinator's memory for one job (its exact sums and their Result frame); a job
    // that needs more is refused at Submit. 0: what the machine has (MemoryBudgetBytes).
    uint64_t memory_budget_bytes = 0;
    bool shutdown_workers = false;  // JobEnd tells workers to exit (embedded render)
    // The embedded farm (`render --workers N`) fails when no worker process has become
    // ready for the job this long after it started them; once one has, never.
    double ready_timeout_s = 120;
    // Session ids start here. A restarted coordinator starts them from the clock, so a
    // late message of a session of the previous process never matches a new session.
    uint64_t first_session_id = 1;
    // Where the coordinator finds the files of a job's manifest to serve them to workers
    // (coordinator/asset_store.h): colon-separated folders; empty: LUMENFARM_ASSETS.
    std::string assets_path;
};

struct JobPlan {
    msg::Job job;              // job_id is set by the scheduler
    uint64_t iterations = 0;   // 0: no count limit
    double time_budget_s = 0;  // 0: none; counted from the first ready worker
    std::string client;        // the peer that submitted it ("" : embedded, no answer)
    int32_t priority = 0;      // higher runs first (msg::kMinPriority..kMaxPriority)
    // Stop once the live error estimate is below this (0: no such rule): relative MSE,
    // or RMSE with target_rmse (core/error_metrics.h). Checked after each summed flush.
    double target_error = 0;
    bool target_rmse = false;
    // Snapshots of the running image (coordinator/snapshots.h), written by this process
    // into snapshot_dir as this process sees that path.
    std::vector<double> snapshot_at;
    std::string snapshot_dir;
};

// One job as `lumenfarm jobs`, the progress lines and the status page show it: a copy,
// taken by Scheduler::Jobs(now). Finished jobs come from a bounded history.
enum class JobStateKind { kQueued, kRunning, kDone, kFailed, kCancelled };
const char* JobStateName(JobStateKind state);  // "queued", "running", ...
struct JobSummary {
    uint64_t id = 0;
    JobStateKind state = JobStateKind::kQueued;
    int32_t priority = 0;
    uint64_t done = 0;     // iterations summed (a checkpoint's included)
    uint64_t asked = 0;    // 0: the job has a time budget instead
    double budget_s = 0;   // 0: the job has a count instead
    double elapsed_s = 0;  // since its first ready worker (0 while queued)
    double it_per_s = 0;   // iterations summed in this run / elapsed_s
    double eta_s = -1;     // seconds left; < 0: unknown
    std::string client;    // who submitted it, printable ("" : the embedded render)
    std::string scene;     // the scene path
    std::string error;     // failed or cancelled: why
    // Filled by the error estimate where one exists; left empty here, never guessed.
    std::optional<double> error_estimate;
};

// A job as a checkpoint holds it (coordinator/checkpoint.h): enough to go on exactly.
struct JobState {
    JobPlan plan;                     // job_id set
    FixedFilm film;                   // the sum of exactly the done iterations (or empty)
    std::vector<uint64_t> done_bits;  // bit i of word i/64: iteration i is in the film
    uint64_t done_count = 0;
    uint64_t next_fresh = 0;  // no iteration at or above it was ever handed out
    double elapsed_s = 0;     // of the time budget, spent before
    // The second half-sum of the error estimate (coordinator/half_sums.h), part of film
    // (film - half_b is the first half); empty: not kept (an older checkpoint), the
    // estimate starts again with film as the first half.
    FixedFilm half_b;
};

// A read-only view of a running or queued job, for writing its checkpoint without a copy.
struct JobView {
    const JobPlan& plan;
    const FixedFilm* film;                   // null: nothing summed yet
    const std::vector<uint64_t>* done_bits;  // null: nothing done
    uint64_t done_count;
    uint64_t next_fresh;
    double elapsed_s;
    // Non-null: the job's sum is kept as two halves, *film the first and *half_b the
    // second (the whole sum is their sum: half_sums.h).
    const FixedFilm* half_b = nullptr;
};

// Where finished jobs' answers are kept for a client that asks again (after a restart of
// the coordinator its Result may have been lost). CheckpointStore keeps them on disk.
class ResultArchive {
  public:
    virtual ~ResultArchive() = default;
    virtual void Keep(const std::string& client, const msg::Result& result,
                      std::string_view frame) = 0;
    virtual bool Find(const std::string& client, msg::Result& result,
                      std::string& frame) = 0;
};

// Per worker (by name, across its sessions).
struct WorkerStats {
    std::string name;
    std::string build_version;
    msg::Device device;
    uint32_t pid = 0;
    uint32_t sessions = 0;
    uint64_t iterations_done = 0;  // summed into the job
    uint64_t iterations_lost = 0;  // leased to it, then handed to someone else
    uint64_t flushes_accepted = 0, flushes_dropped = 0;
    uint64_t bytes_received = 0;  // what it sent us (headers and frames)
    uint64_t rays = 0, samples = 0, invalid_samples = 0;
    double render_seconds = 0, load_seconds = 0;
    // From its flushes: rounding iterations into its sum (part of render_seconds),
    // packing frames, and waiting for an assignment with none in hand.
    double convert_seconds = 0, pack_seconds = 0, wait_seconds = 0;
    uint64_t peak_rss_bytes = 0;
    std::string refusal;  // the last reason it refused a job
};

// What the bidirectional integrators count, summed over flushes (photon-map bytes: the
// largest of one iteration on any worker).
struct BidirStats {
    uint64_t light_vertices = 0, merges = 0, photon_map_bytes = 0;
    uint64_t light_pass_ns = 0, grid_build_ns = 0;
};

struct JobOutcome {
    JobPlan plan;
    FixedFilm film;
    bool interrupted = false;
    bool cancelled = false;       // ended by Cancel (interrupted too)
    std::string error;            // non-empty: the job failed
    std::string stopped_because;  // it ended early with what was summed, for this reason
                                  // (every worker refused the rest); not a signal
    double seconds = 0;           // from the first ready worker to the end
    uint64_t rays = 0, samples = 0, invalid_samples = 0;
    BidirStats bidir;
    uint64_t flushes_dropped = 0, messages_dropped = 0, iterations_requeued = 0;
    uint64_t iterations_from_checkpoint =
        0;                       // summed before a restart of the coordinator
    double receive_seconds = 0;  // decoding and summing accepted flush frames
    uint64_t frames_summed = 0;
    std::vector<WorkerStats> workers;
    std::optional<ErrorEstimate> error_estimate;  // of the final image
};

class Scheduler {
  public:
    Scheduler(SchedulerConfig config, Transport& out);
    ~Scheduler();

    // Starts a job now, or queues it behind the running one. Returns its job id.
    uint64_t Submit(JobPlan plan, double now);
    // Takes back a job from a checkpoint (its id, done set and film), queued in id order.
    void Resume(JobState state, double now);
    // Ends job `id`: a queued one at once (its client gets a Result with the error and
    // `cancelled`), a running one as by RequestStop (the final flushes are collected,
    // its client gets what is summed, marked `cancelled`); a second Cancel of a
    // stopping job finishes it at once. Returns what happened, or throws
    // std::invalid_argument when there is no such queued or running job.
    std::string Cancel(uint64_t id, double now);
    // The running job, the queued ones in the order they will run, then the finished
    // ones (newest first, at most kJobHistory).
    std::vector<JobSummary> Jobs(double now) const;
    static constexpr size_t kJobHistory = 32;
    // Calls `f` for the running job and each queued one.
    void ForEachJob(double now, const std::function<void(const JobView&)>& f) const;
    // Changes whenever a checkpoint would: a job submitted, a flush summed, a job
    // finished.
    uint64_t version() const { return version_; }
    // Finished results go here too, and a client's repeated Submit is answered from it.
    void SetArchive(ResultArchive* archive) { archive_ = archive; }
    bool HasJob() const { return job_ != nullptr; }
    void OnPacket(const Packet& packet, double now);
    void Tick(double now);
    // A stop request (SIGINT): hand out nothing more, collect the final flushes, finish.
    // A second request finishes at once with what is summed.
    void RequestStop(double now);
    // The coordinator is going away (SIGINT/SIGTERM): the running job stops as by
    // RequestStop, every queued job fails with `why` (its client is told it was not run),
    // and later Submits are refused. HasJob() turns false once the running job is over.
    void Shutdown(double now, const std::string& why);
    bool shutting_down() const { return shutting_down_; }
    // True once a worker has been ready for the running job (its time budget runs).
    bool job_started() const;
    // Finished jobs, in order; the embedded render takes its one outcome from here.
    std::optional<JobOutcome> TakeOutcome();

    std::string StatusJson(double now) const;
    // The running job's live error estimate (core/error_metrics.h), none before each
    // half has 2 iterations or without a running job. Recomputed (one pass over the
    // sums) when a flush was summed since, at most once a second.
    std::optional<ErrorEstimate> RunningErrorEstimate() const;
    // The counters since this scheduler started (coordinator/farm_metrics.h).
    const FarmMetrics& metrics() const { return metrics_; }
    size_t sessions() const { return sessions_.size(); }
    uint64_t done_count() const;

  private:
    struct Lease {
        uint64_t session;
        double deadline;
        bool rendered = false;
    };
    enum class SessionState { kIdle, kLoading, kReady, kDraining, kOut };
    struct Session {
        uint64_t id = 0;
        std::string peer;
        msg::Hello hello;
        uint32_t credits = 1;
        double last_heard = 0, last_sent = 0;
        SessionState state = SessionState::kIdle;
        std::set<uint64_t> leases;
        std::string refusal;  // why it refused the running job ("" : it did not)
    };
    struct ActiveJob;

    void StartNext(double now);
    void OfferJob(Session& s, double now);
    void Fill(Session& s, double now);
    std::optional<msg::Message> DecodePacket(const Packet& p);
    void OnHello(const std::string& peer, const msg::Hello& h, double now);
    void OnJobReady(Session& s, const msg::JobReady& r, double now);
    void OnRefusal(Session& s, const msg::Refusal& r, double now);
    void OnRendered(Session& s, const msg::Rendered& r, double now);
    void OnSubmit(const std::string& peer, const msg::Submit& sub, double now);
    void OnFlush(Session& s, const msg::Flush& f, const Packet& p, double now);
    // OnFlush's steps: check the flush, sum its frame, then acknowledge it (accepted,
    // with its counters summed) or drop it (its iterations released).
    bool CheckFlush(Session& s, const msg::Flush& f, const Packet& p, double now,
                    std::chrono::steady_clock::time_point& t_receive);
    bool SumFlush(const Session& s, const msg::Flush& f, const Packet& p, bool& oom);
    void AcceptFlush(Session& s, WorkerStats& w, const msg::Flush& f,
                     std::chrono::steady_clock::time_point t_receive, double now);
    void DropFlush(Session& s, WorkerStats& w, const msg::Flush& f, bool oom, double now);
    void EndSession(uint64_t id, const std::string& why, bool tell, double now);
    void Release(Session& s, uint64_t iteration, bool requeue);
    void BeginStop(double now, bool interrupted);
    void MaybeFinish(double now);
    // After a summed flush: stops the job once the target error is reached.
    void CheckTargetError(double now);
    // Writes the running job's snapshot when one is due.
    void MaybeSnapshot(double now);
    // Fails the running job if every worker there is has refused it (see
    // refused_timeout_s).
    void CheckRefused(double now);
    void FailQueued(const std::string& why, double now);
    void AnswerNotRun(JobOutcome& o, bool cancelled, double now);
    void Enqueue(JobState state);
    void YieldIfOutranked(double now);
    void RememberFinished(const JobOutcome& o, double now);
    JobSummary SummaryOfRunning(double now) const;
    void SendProgress(double now);
    void OnCancel(const std::string& peer, const msg::Cancel& c, double now);
    void Finish(double now, const std::string& error);
    void SendTo(const std::string& peer, msg::Body body, double now,
                std::string frame = {}, bool has_frame = false);
    // A refusal names the session it refuses (0: none), so a worker can tell a refusal of
    // its current session from a late one about its previous session.
    void Refuse(const std::string& peer, msg::RefusalCode code, const std::string& why,
                double now, uint64_t session);
    Session* SessionOf(const std::string& peer, uint64_t session_id);
    WorkerStats& StatsOf(const Session& s);
    // A dropped message: counted in the status and, by reason, in the metrics.
    void CountDrop(const char* reason);

    SchedulerConfig cfg_;
    Transport& out_;
    uint64_t next_session_, next_job_ = 1;
    std::map<uint64_t, Session> sessions_;                    // by session id
    std::unordered_map<std::string, uint64_t> peer_session_;  // routing id -> session id
    std::map<std::string, double> clients_;  // waiting submitters, last sent
    std::unique_ptr<ActiveJob> job_;
    std::vector<JobState> queue_;  // a resumed job's film is held split: film - half_b
    std::vector<JobOutcome> outcomes_;
    std::vector<JobSummary> history_;  // finished jobs, oldest first (kJobHistory)
    uint64_t messages_dropped_ = 0;
    FarmMetrics metrics_;
    bool shutting_down_ = false;
    uint64_t version_ = 0;
    ResultArchive* archive_ = nullptr;
    std::unique_ptr<AssetStore> assets_;  // the job files served to workers
};

}  // namespace lumenfarm
