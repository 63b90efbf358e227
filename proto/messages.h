// The farm's messages as plain C++ values (the domain side of the codec). The scheduler
// and the worker only ever see these; protobuf stays inside codec.cpp, ZeroMQ inside the
// transports. PROTOCOL.md describes when each is sent.
#pragma once

#include <cstdint>
#include <string>
#include <variant>
#include <vector>

#include "core/settings.h"

namespace lumenfarm::msg {

// Visits a message variant with one lambda per type: std::visit(Overload{...}, body).
template <class... Fs>
struct Overload : Fs... {
    using Fs::operator()...;
};
template <class... Fs>
Overload(Fs...) -> Overload<Fs...>;

inline constexpr uint32_t kProtocolVersion = 2;

struct Device {
    std::string kind = "cpu";
    std::vector<uint32_t> cores;
    int32_t numa_node = -1;
    uint32_t threads = 0;
    std::string host;
};

struct Hello {
    std::string worker_name;
    std::string build_version;
    Device device;
    uint32_t max_credits = 2;
    uint32_t pid = 0;
    uint64_t instance = 0;  // random per process (two containers may share host and pid)
};
struct Welcome {
    uint64_t session = 0;
    uint32_t heartbeat_ms = 1000;
    uint32_t liveness = 3;
};
struct Job {
    uint64_t job_id = 0;
    std::string scene_path;
    uint64_t scene_hash = 0;
    RenderSettings settings;
    uint32_t flush_interval_ms = 1000;
    uint32_t lease_ms = 60000;
};
struct JobReady {
    uint64_t job_id = 0;
    double load_seconds = 0;
};
struct Assign {
    uint64_t job_id = 0;
    std::vector<uint64_t> iterations;
};
struct Rendered {
    uint64_t job_id = 0;
    uint64_t iteration = 0;
    double seconds = 0;
};
// The header of a flush; its pixels travel in the frame after it (fixed_film.h).
struct Flush {
    uint64_t job_id = 0;
    std::vector<uint64_t> iterations;
    uint32_t width = 0, height = 0;
    uint64_t rays = 0, samples = 0, invalid_samples = 0;
    double render_seconds = 0;
    bool final = false;
    uint64_t peak_rss_bytes = 0;
    uint64_t light_vertices = 0, merges = 0, photon_map_bytes = 0;
    uint64_t light_pass_ns = 0, grid_build_ns = 0;
    // Where the worker's time went since its last flush (PROTOCOL.md): rounding
    // iterations into the fixed-point sum (part of render_seconds), packing this frame,
    // and waiting for an assignment with none in hand.
    double convert_seconds = 0, pack_seconds = 0, wait_seconds = 0;
};
struct FlushAck {
    uint64_t job_id = 0;
    bool accepted = false;
};
struct Heartbeat {};
struct Drain {
    uint64_t job_id = 0;
};
struct JobEnd {
    uint64_t job_id = 0;
    bool shutdown = false;
};
enum class RefusalCode {
    kUnspecified = 0,
    kMalformed = 1,
    kUnknownSession = 2,
    kSessionEnded = 3,
    kWrongJob = 4,
    kHashMismatch = 5,
    kBadJob = 6,
    kBusy = 7,
    kVersion = 8,
    kNameInUse = 9,
    kCannotLoad = 10,
};
struct Refusal {
    RefusalCode code = RefusalCode::kUnspecified;
    std::string reason;
    uint64_t job_id = 0;
};
struct Bye {};
// Priorities a client may ask for (PROTOCOL.md, "Job control"): higher runs first.
inline constexpr int32_t kMinPriority = -1000, kMaxPriority = 1000;
struct Submit {
    Job job;
    uint64_t iterations = 0;
    double time_budget_s = 0;
    int32_t priority = 0;  // in [kMinPriority, kMaxPriority]
};
// The header of a finished job's answer to its client; the summed pixels follow it.
struct Result {
    uint64_t job_id = 0;
    uint64_t iterations = 0;
    uint32_t width = 0, height = 0;
    std::string report_json;
    bool interrupted = false;
    std::string error;
    bool cancelled = false;  // ended by a Cancel (with error: before it ran)
};
struct StatusRequest {};
struct StatusReply {
    std::string json;
};
// The answer to a Submit, and to the same client's Submit sent again (PROTOCOL.md,
// restart).
struct Accepted {
    uint64_t job_id = 0;
    bool resumed = false;
};

// Job control (PROTOCOL.md, "Job control"): the job list as JSON, a cancel and its
// answer, and the progress of a client's own job, sent to it every second.
struct JobsRequest {};
struct JobsReply {
    std::string json;
};
struct Cancel {
    uint64_t job_id = 0;
};
struct CancelReply {
    uint64_t job_id = 0;
    bool ok = false;
    std::string reason;  // what happened, or why nothing did
};
struct Progress {
    uint64_t job_id = 0;
    std::string state;  // queued | running
    uint64_t done = 0, asked = 0;
    double budget_s = 0, elapsed_s = 0, it_per_s = 0;
    double eta_s = -1;  // < 0: unknown
};

using Body = std::variant<Hello, Welcome, Job, JobReady, Assign, Rendered, Flush,
                          FlushAck, Heartbeat, Drain, JobEnd, Refusal, Bye, Submit,
                          Result, StatusRequest, StatusReply, Accepted, JobsRequest,
                          JobsReply, Cancel, CancelReply, Progress>;

struct Message {
    uint64_t session = 0;  // set by a worker on every message after Welcome
    Body body;
};

const char* BodyName(const Body& body);

}  // namespace lumenfarm::msg
