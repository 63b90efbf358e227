// A worker's side of the protocol (proto/PROTOCOL.md), as a state machine.
//
// The session says Hello, takes the Welcome's heartbeat and liveness, and follows
// zguide's Paranoid Pirate for liveness: it sends a Heartbeat whenever it has sent
// nothing for one interval, considers the coordinator gone after `liveness` intervals
// without a word from it, and then reconnects after a back-off (1 s doubling to 32 s,
// back to 1 s at the next Welcome) and says Hello afresh. A NAME_IN_USE refusal is waited
// out with the same back-off on the same connection.
//
// A job is loaded, rendered and flushed by a RenderDevice, one request at a time: the
// session asks, the device answers later with a DeviceEvent. The session keeps the
// assigned iterations and hands the device the next one when it is idle; it flushes the
// rendered ones when the flush interval has passed, when it has had no assignment for
// 50 ms, and on Drain (the final flush), never before the previous flush's FlushAck (the
// flush credit).
//
// Whatever ends the session's work (a new Job, JobEnd, a refusal of the session, a
// reconnect) goes through one reset, which bumps a generation number: a device answer of
// an older generation is thrown away, never sent.
//
// No ZeroMQ, no clock and no sleeps here: packets come in through OnPacket, device
// answers through OnDeviceEvent, time is the `now` (seconds) the caller passes, and
// packets leave through the Transport, so tests drive it with a fake transport and a fake
// clock.
#pragma once

#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "proto/messages.h"
#include "proto/transport.h"
#include "worker/asset_fetch.h"

namespace lumenfarm {

// What the session asks of the device. Load, Render and Flush are each answered by
// exactly one DeviceEvent carrying the request's generation, in the order asked; Drop is
// not answered. The device does one request at a time, in order.
class RenderDevice {
  public:
    virtual ~RenderDevice() = default;
    // Drops any previous job's buffers, then loads `job` (scene, hash check, memory
    // check, integrator, a cleared local sum): answered by Loaded or Refused.
    virtual void Load(uint64_t generation, const msg::Job& job) = 0;
    // Renders iteration `i` of the loaded job into the local sum: answered by Rendered,
    // IterationFailed or NotFinite.
    virtual void Render(uint64_t generation, uint64_t iteration) = 0;
    // The statistics since the last flush and, with `pack`, the local sum packed into a
    // frame (the sum is cleared): answered by Packed.
    virtual void Flush(uint64_t generation, bool pack) = 0;
    // Forgets the job and frees its buffers (after the request in progress).
    virtual void Drop() = 0;
};

namespace device {
struct Loaded {
    double seconds = 0;
};
// Files of the job's manifest this worker lacks (or has with other bytes): the session
// fetches them from the coordinator into the cache, then asks Load again.
struct NeedFiles {
    std::vector<msg::AssetFile> missing;
};
// The job cannot be taken here (CANNOT_LOAD, HASH_MISMATCH); the reason names the file.
struct Refused {
    msg::RefusalCode code = msg::RefusalCode::kCannotLoad;
    std::string reason;
};
struct Rendered {
    uint64_t iteration = 0;
    double seconds = 0;
};
// The iteration failed (out of memory, say): its partial sum is never sent.
struct IterationFailed {
    uint64_t iteration = 0;
    std::string reason;
};
// The iteration produced NaN or infinity: the local sum is unusable.
struct NotFinite {
    uint64_t iteration = 0;
};
// A flush's statistics (width, height, rays, seconds, peak RSS, ...: everything but
// job_id, iterations, final and wait_seconds, which the session knows) and its frame
// (null without `pack`).
struct Packed {
    msg::Flush stats;
    std::shared_ptr<const std::string> frame;
};
}  // namespace device

struct DeviceEvent {
    uint64_t generation = 0;
    std::variant<device::Loaded, device::Refused, device::Rendered,
                 device::IterationFailed, device::NotFinite, device::Packed,
                 device::NeedFiles>
        what;
};

struct WorkerSessionConfig {
    double backoff_initial_s = 1, backoff_max_s = 32;
    double stop_timeout_s = 10;  // after Stop: the iteration in hand and the final flush
    // Until a Welcome says otherwise (and again after a reconnect).
    double heartbeat_s = 1;
    uint32_t liveness = 3;
    double idle_flush_s = 0.05;  // flush when no assignment came for this long
    // A fetch of the job's files with no chunk for this long is given up (the job is
    // refused); each chunk restarts it.
    double fetch_stall_s = 30;
};

class WorkerSession {
  public:
    // `reconnect` replaces the connection behind `transport` by a fresh one (a new
    // routing identity); the session calls it after the back-off that follows a silent
    // coordinator. The first Hello goes out at Start.
    WorkerSession(WorkerSessionConfig config, msg::Hello hello, Transport& transport,
                  RenderDevice& device, std::function<void()> reconnect);

    void Start(double now);
    void OnPacket(const Packet& packet, double now);
    void OnDeviceEvent(const DeviceEvent& event, double now);
    void Tick(double now);
    // SIGINT/SIGTERM: finish the iteration in hand, send the final flush, say Bye (within
    // stop_timeout_s).
    void Stop(double now);

    // The session is over (it said Bye, or had no connection to say it on): the caller
    // stops the device and returns.
    bool finished() const { return finished_; }
    // When Tick next has something to do (a heartbeat, a silence, a flush, the back-off's
    // end, the stop deadline); device answers and packets come whenever they come.
    double NextDeadline() const;

    uint64_t session_id() const { return session_; }
    // Where NeedFiles are fetched to (worker/asset_fetch.h); without one such a job is
    // refused.
    void SetFetcher(AssetFetcher* fetcher) { fetcher_ = fetcher; }
    double backoff_s() const { return backoff_; }

  private:
    enum class Link { kBackingOff, kJoining, kJoined };
    enum class JobState { kNone, kLoading, kFetching, kReady, kOut };

    // The one reset: voids all work in hand (every device answer still coming is stale),
    // then takes `next` (a new Job: the device loads it) or drops the job. With
    // `end_session` the session id is forgotten too.
    void ResetWork(const msg::Job* next, bool end_session);
    void Send(msg::Body body, double now,
              std::shared_ptr<const std::string> frame = nullptr);
    void SendHello(double now);
    void BackOff(bool reconnect, double now);
    void Finish(bool bye, double now);
    // Starts the next device request if the device is idle: a due flush, else the next
    // assigned iteration.
    void Step(double now);
    void StopStarving(double now);
    bool FlushDue(double now) const;
    void OnRefusal(const msg::Refusal& r, uint64_t session, double now);
    // Fetching the job's missing files (state kFetching), then loading it again.
    void StartFetch(const device::NeedFiles& e, double now);
    void OnChunk(const msg::AssetChunk& c, const Packet& packet, double now);
    void SendRequests(const std::vector<msg::AssetRequest>& requests, double now);
    void RefuseJob(std::string why, double now);  // by value: it may be the fetcher's

    WorkerSessionConfig cfg_;
    msg::Hello hello_;
    Transport& transport_;
    RenderDevice& device_;
    std::function<void()> reconnect_;

    Link link_ = Link::kJoining;
    uint64_t session_ = 0;
    double heartbeat_s_, backoff_;
    uint32_t liveness_;
    double last_heard_ = 0, last_sent_ = 0;
    double backoff_until_ = 0;
    bool stopping_ = false, finished_ = false;
    double stop_deadline_ = 0;

    // The job and the work in hand.
    uint64_t generation_ = 1;
    std::optional<msg::Job> job_;
    JobState job_state_ = JobState::kNone;
    std::deque<uint64_t> assigned_;
    std::vector<uint64_t> held_;       // rendered into the local sum, not yet flushed
    std::optional<msg::Flush> flush_;  // the flush being packed: job, iterations, final
    bool drain_ = false;
    bool flush_credit_ = true;
    bool final_sent_ = false;  // the answer to Drain has left (or there is none to give)
    uint32_t pending_ = 0;     // device requests not yet answered, of any generation
    double last_flush_ = 0, last_render_ = 0;
    double starved_since_ = -1;  // ready with nothing assigned since then (-1: not)
    double wait_seconds_ = 0;
    AssetFetcher* fetcher_ = nullptr;
    double last_chunk_ = 0, fetch_start_ = 0;
};

}  // namespace lumenfarm
