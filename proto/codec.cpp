#include "proto/codec.h"

#include <algorithm>
#include <unordered_set>

#include "proto/fixed_film.h"
#include "proto/lumenfarm.pb.h"

namespace lumenfarm::codec {

namespace w = lumenfarm::wire;

namespace {

[[noreturn]] void Fail(const std::string& why) { throw ProtocolError(why); }

// A duration a peer reports: finite, not negative, under a year (reports sum them).
double Seconds(double v, const char* field) {
    if (!(v >= 0 && v < 3.2e7)) Fail(std::string(field) + ": not a duration in seconds");
    return v;
}

void CheckString(const std::string& s, const char* field, size_t max = kMaxStringBytes) {
    if (s.size() > max) Fail(std::string(field) + ": longer than " + std::to_string(max));
}

std::vector<uint64_t> Iterations(const google::protobuf::RepeatedField<uint64_t>& in,
                                 const char* field, bool allow_empty) {
    if (in.size() == 0 && !allow_empty) Fail(std::string(field) + ": empty");
    if (size_t(in.size()) > kMaxIterationsPerMessage)
        Fail(std::string(field) + ": more than " +
             std::to_string(kMaxIterationsPerMessage));
    std::vector<uint64_t> out(in.begin(), in.end());
    std::unordered_set<uint64_t> seen;
    for (const uint64_t i : out) {
        if (i >= FixedFilm::kMaxIterations)
            Fail(std::string(field) + ": iteration " + std::to_string(i) +
                 " out of range");
        if (!seen.insert(i).second)
            Fail(std::string(field) + ": iteration " + std::to_string(i) +
                 " listed twice");
    }
    return out;
}

void CheckSize(uint32_t width, uint32_t height) {
    if (width < 1 || height < 1 || width > (1u << 15) || height > (1u << 15))
        Fail("film size " + std::to_string(width) + "x" + std::to_string(height) +
             " out of range");
}

// The merge radius settings exist once the VCM integrator does; both builds speak the
// same wire format (has_merging says whether they were sent).
template <class S>
void MergingToWire(const S& s, w::Settings* o) {
    if constexpr (requires {
                      s.radius;
                      s.alpha;
                  }) {
        o->set_radius(s.radius);
        o->set_alpha(s.alpha);
        o->set_has_merging(true);
    }
}
template <class S>
void MergingFromWire(const w::Settings& in, S& s) {
    if constexpr (requires {
                      s.radius;
                      s.alpha;
                  }) {
        if (in.has_merging()) {
            s.radius = in.radius();
            s.alpha = in.alpha();
        }
    }
}

// --- domain -> wire
// ---------------------------------------------------------------------

void ToWire(const RenderSettings& s, w::Settings* o) {
    o->set_algorithm(AlgorithmName(s.algorithm));
    o->set_width(uint32_t(s.width));
    o->set_height(uint32_t(s.height));
    o->set_seed(s.seed);
    o->set_max_depth(uint32_t(s.max_depth));
    o->set_rr_depth(uint32_t(s.rr_depth));
    o->set_tile_size(uint32_t(s.tile_size));
    MergingToWire(s, o);
}

void ToWire(const msg::Job& j, w::Job* o) {
    o->set_job_id(j.job_id);
    o->set_scene_path(j.scene_path);
    o->set_scene_hash(j.scene_hash);
    ToWire(j.settings, o->mutable_settings());
    o->set_flush_interval_ms(j.flush_interval_ms);
    o->set_lease_ms(j.lease_ms);
}

void ToWire(const msg::Hello& h, w::Hello* o) {
    o->set_worker_name(h.worker_name);
    o->set_build_version(h.build_version);
    auto* d = o->mutable_device();
    d->set_kind(h.device.kind);
    for (const uint32_t c : h.device.cores) d->add_cores(c);
    d->set_numa_node(h.device.numa_node);
    d->set_threads(h.device.threads);
    d->set_host(h.device.host);
    o->set_max_credits(h.max_credits);
    o->set_pid(h.pid);
    o->set_instance(h.instance);
}

void ToWire(const msg::Flush& v, w::Flush* o) {
    o->set_job_id(v.job_id);
    for (const uint64_t i : v.iterations) o->add_iterations(i);
    o->set_width(v.width);
    o->set_height(v.height);
    o->set_rays(v.rays);
    o->set_samples(v.samples);
    o->set_invalid_samples(v.invalid_samples);
    o->set_render_seconds(v.render_seconds);
    o->set_final(v.final);
    o->set_peak_rss_bytes(v.peak_rss_bytes);
    o->set_light_vertices(v.light_vertices);
    o->set_merges(v.merges);
    o->set_photon_map_bytes(v.photon_map_bytes);
    o->set_light_pass_ns(v.light_pass_ns);
    o->set_grid_build_ns(v.grid_build_ns);
    o->set_convert_seconds(v.convert_seconds);
    o->set_pack_seconds(v.pack_seconds);
    o->set_wait_seconds(v.wait_seconds);
}

void ToWire(const msg::Result& v, w::Result* o) {
    o->set_job_id(v.job_id);
    o->set_iterations(v.iterations);
    o->set_width(v.width);
    o->set_height(v.height);
    o->set_report_json(v.report_json);
    o->set_interrupted(v.interrupted);
    o->set_error(v.error.substr(0, kMaxStringBytes));
    o->set_cancelled(v.cancelled);
}

void ToWire(const msg::Progress& v, w::Progress* o) {
    o->set_job_id(v.job_id);
    o->set_state(v.state);
    o->set_done(v.done);
    o->set_asked(v.asked);
    o->set_budget_s(v.budget_s);
    o->set_elapsed_s(v.elapsed_s);
    o->set_it_per_s(v.it_per_s);
    o->set_eta_s(v.eta_s);
}

// The job-control messages (PROTOCOL.md, "Job control").
void JobControlToWire(const msg::Body& body, w::Envelope& e) {
    std::visit(
        msg::Overload{
            [&](const msg::JobsRequest&) { e.mutable_jobs_request(); },
            [&](const msg::JobsReply& v) { e.mutable_jobs_reply()->set_json(v.json); },
            [&](const msg::Cancel& v) { e.mutable_cancel()->set_job_id(v.job_id); },
            [&](const msg::CancelReply& v) {
                auto* o = e.mutable_cancel_reply();
                o->set_job_id(v.job_id);
                o->set_ok(v.ok);
                o->set_reason(v.reason.substr(0, kMaxStringBytes));
            },
            [&](const msg::Progress& v) { ToWire(v, e.mutable_progress()); },
            [&](const auto&) { throw std::logic_error("not a job-control message"); },
        },
        body);
}

// --- wire -> domain
// ---------------------------------------------------------------------

RenderSettings FromWire(const w::Settings& s) {
    RenderSettings r;
    try {
        r.algorithm = ParseAlgorithm(s.algorithm());
    } catch (const std::invalid_argument& e) {
        Fail(e.what());
    }
    CheckSize(s.width(), s.height());
    if (s.max_depth() > 100000 || s.rr_depth() > 100000 || s.tile_size() > 4096)
        Fail("settings out of range");
    r.width = int(s.width());
    r.height = int(s.height());
    r.seed = s.seed();
    r.max_depth = int(s.max_depth());
    r.rr_depth = int(s.rr_depth());
    r.tile_size = int(s.tile_size());
    MergingFromWire(s, r);
    CheckSettings(r);
    return r;
}

msg::Job FromWire(const w::Job& j) {
    msg::Job r;
    r.job_id = j.job_id();
    CheckString(j.scene_path(), "job.scene_path");
    if (j.scene_path().empty()) Fail("job.scene_path: empty");
    r.scene_path = j.scene_path();
    r.scene_hash = j.scene_hash();
    if (!j.has_settings()) Fail("job.settings: missing");
    r.settings = FromWire(j.settings());
    if (j.flush_interval_ms() < 1 || j.flush_interval_ms() > 3600 * 1000)
        Fail("job.flush_interval_ms out of range");
    if (j.lease_ms() < 10 || j.lease_ms() > 24 * 3600 * 1000)
        Fail("job.lease_ms out of range");
    r.flush_interval_ms = j.flush_interval_ms();
    r.lease_ms = j.lease_ms();
    return r;
}

msg::Hello FromWire(const w::Hello& h) {
    msg::Hello r;
    CheckString(h.worker_name(), "hello.worker_name", 256);
    CheckString(h.build_version(), "hello.build_version", 256);
    if (h.worker_name().empty()) Fail("hello.worker_name: empty");
    r.worker_name = h.worker_name();
    r.build_version = h.build_version();
    const auto& d = h.device();
    CheckString(d.kind(), "hello.device.kind", 64);
    CheckString(d.host(), "hello.device.host", 256);
    if (size_t(d.cores_size()) > kMaxCores) Fail("hello.device.cores: too many");
    if (d.threads() < 1 || d.threads() > 4096) Fail("hello.device.threads out of range");
    r.device.kind = d.kind();
    r.device.cores.assign(d.cores().begin(), d.cores().end());
    r.device.numa_node = d.numa_node();
    r.device.threads = d.threads();
    r.device.host = d.host();
    if (h.max_credits() < 1 || h.max_credits() > 64)
        Fail("hello.max_credits out of range");
    r.max_credits = h.max_credits();
    r.pid = h.pid();
    r.instance = h.instance();
    return r;
}

msg::Welcome FromWire(const w::Welcome& v) {
    if (v.heartbeat_ms() < 10 || v.heartbeat_ms() > 600000 || v.liveness() < 1 ||
        v.liveness() > 100)
        Fail("welcome: heartbeat out of range");
    return msg::Welcome{v.session(), v.heartbeat_ms(), v.liveness()};
}

msg::Flush FromWire(const w::Flush& f) {
    msg::Flush r;
    r.job_id = f.job_id();
    r.iterations = Iterations(f.iterations(), "flush.iterations", true);
    if (r.iterations.empty() && !f.final()) Fail("flush.iterations: empty");
    CheckSize(f.width(), f.height());
    r.width = f.width();
    r.height = f.height();
    r.rays = f.rays();
    r.samples = f.samples();
    r.invalid_samples = f.invalid_samples();
    r.render_seconds = Seconds(f.render_seconds(), "flush.render_seconds");
    r.convert_seconds = Seconds(f.convert_seconds(), "flush.convert_seconds");
    r.pack_seconds = Seconds(f.pack_seconds(), "flush.pack_seconds");
    r.wait_seconds = Seconds(f.wait_seconds(), "flush.wait_seconds");
    r.final = f.final();
    r.peak_rss_bytes = f.peak_rss_bytes();
    r.light_vertices = f.light_vertices();
    r.merges = f.merges();
    r.photon_map_bytes = f.photon_map_bytes();
    r.light_pass_ns = f.light_pass_ns();
    r.grid_build_ns = f.grid_build_ns();
    return r;
}

msg::Refusal FromWire(const w::Refusal& v) {
    CheckString(v.reason(), "refusal.reason");
    const int code = int(v.code());
    if (code < 0 || code > int(msg::RefusalCode::kCannotLoad))
        Fail("refusal.code unknown");
    return msg::Refusal{msg::RefusalCode(code), v.reason(), v.job_id()};
}

msg::Submit FromWire(const w::Submit& v) {
    if (!v.has_job()) Fail("submit.job: missing");
    msg::Submit r;
    r.job = FromWire(v.job());
    r.iterations = v.iterations();
    r.time_budget_s = v.time_budget_s();
    if (r.iterations > FixedFilm::kMaxIterations) Fail("submit.iterations out of range");
    if (!(r.time_budget_s >= 0 && r.time_budget_s <= 1e9))
        Fail("submit.time_budget_s out of range");
    if (r.iterations == 0 && r.time_budget_s == 0) Fail("submit: no stop rule");
    if (v.priority() < msg::kMinPriority || v.priority() > msg::kMaxPriority)
        Fail("submit.priority out of range");
    r.priority = v.priority();
    return r;
}

msg::Result FromWire(const w::Result& v) {
    CheckString(v.report_json(), "result.report_json", kMaxReportBytes);
    CheckString(v.error(), "result.error");
    if (v.error().empty()) CheckSize(v.width(), v.height());
    return msg::Result{v.job_id(),      v.iterations(),  v.width(), v.height(),
                       v.report_json(), v.interrupted(), v.error(), v.cancelled()};
}

msg::Progress FromWire(const w::Progress& v) {
    if (v.state() != "queued" && v.state() != "running") Fail("progress.state unknown");
    const auto finite = [](double d, const char* field) {
        if (!(d >= -1 && d <= 1e15)) Fail(std::string(field) + " out of range");
        return d;
    };
    return msg::Progress{v.job_id(),
                         v.state(),
                         v.done(),
                         v.asked(),
                         finite(v.budget_s(), "progress.budget_s"),
                         finite(v.elapsed_s(), "progress.elapsed_s"),
                         finite(v.it_per_s(), "progress.it_per_s"),
                         finite(v.eta_s(), "progress.eta_s")};
}

// The envelope's body, checked field by field.
msg::Body FromWire(const w::Envelope& e) {
    switch (e.body_case()) {
        case w::Envelope::kHello:
            return FromWire(e.hello());
        case w::Envelope::kWelcome:
            return FromWire(e.welcome());
        case w::Envelope::kJob:
            return FromWire(e.job());
        case w::Envelope::kJobReady:
            return msg::JobReady{e.job_ready().job_id(), e.job_ready().load_seconds()};
        case w::Envelope::kAssign:
            return msg::Assign{
                e.assign().job_id(),
                Iterations(e.assign().iterations(), "assign.iterations", false)};
        case w::Envelope::kRendered:
            if (e.rendered().iteration() >= FixedFilm::kMaxIterations)
                Fail("rendered.iteration out of range");
            return msg::Rendered{e.rendered().job_id(), e.rendered().iteration(),
                                 e.rendered().seconds()};
        case w::Envelope::kFlush:
            return FromWire(e.flush());
        case w::Envelope::kFlushAck:
            return msg::FlushAck{e.flush_ack().job_id(), e.flush_ack().accepted()};
        case w::Envelope::kHeartbeat:
            return msg::Heartbeat{};
        case w::Envelope::kDrain:
            return msg::Drain{e.drain().job_id()};
        case w::Envelope::kJobEnd:
            return msg::JobEnd{e.job_end().job_id(), e.job_end().shutdown()};
        case w::Envelope::kRefusal:
            return FromWire(e.refusal());
        case w::Envelope::kBye:
            return msg::Bye{};
        case w::Envelope::kSubmit:
            return FromWire(e.submit());
        case w::Envelope::kResult:
            return FromWire(e.result());
        case w::Envelope::kStatusRequest:
            return msg::StatusRequest{};
        case w::Envelope::kStatusReply:
            CheckString(e.status_reply().json(), "status_reply.json", kMaxReportBytes);
            return msg::StatusReply{e.status_reply().json()};
        case w::Envelope::kAccepted:
            return msg::Accepted{e.accepted().job_id(), e.accepted().resumed()};
        case w::Envelope::kJobsRequest:
            return msg::JobsRequest{};
        case w::Envelope::kJobsReply:
            CheckString(e.jobs_reply().json(), "jobs_reply.json", kMaxReportBytes);
            return msg::JobsReply{e.jobs_reply().json()};
        case w::Envelope::kCancel:
            return msg::Cancel{e.cancel().job_id()};
        case w::Envelope::kCancelReply:
            CheckString(e.cancel_reply().reason(), "cancel_reply.reason");
            return msg::CancelReply{e.cancel_reply().job_id(), e.cancel_reply().ok(),
                                    e.cancel_reply().reason()};
        case w::Envelope::kProgress:
            return FromWire(e.progress());
        case w::Envelope::BODY_NOT_SET:
            break;
    }
    Fail("envelope without a body");
}

}  // namespace

void CheckSettings(const RenderSettings& s) {
    try {
        ValidateSettings(s);
    } catch (const std::invalid_argument& e) {
        Fail(e.what());
    }
}

std::string Encode(const msg::Message& m) {
    w::Envelope e;
    e.set_protocol(msg::kProtocolVersion);
    e.set_session(m.session);
    std::visit(msg::Overload{
                   [&](const msg::Hello& v) { ToWire(v, e.mutable_hello()); },
                   [&](const msg::Welcome& v) {
                       auto* o = e.mutable_welcome();
                       o->set_session(v.session);
                       o->set_heartbeat_ms(v.heartbeat_ms);
                       o->set_liveness(v.liveness);
                   },
                   [&](const msg::Job& v) { ToWire(v, e.mutable_job()); },
                   [&](const msg::JobReady& v) {
                       e.mutable_job_ready()->set_job_id(v.job_id);
                       e.mutable_job_ready()->set_load_seconds(v.load_seconds);
                   },
                   [&](const msg::Assign& v) {
                       auto* o = e.mutable_assign();
                       o->set_job_id(v.job_id);
                       for (const uint64_t i : v.iterations) o->add_iterations(i);
                   },
                   [&](const msg::Rendered& v) {
                       auto* o = e.mutable_rendered();
                       o->set_job_id(v.job_id);
                       o->set_iteration(v.iteration);
                       o->set_seconds(v.seconds);
                   },
                   [&](const msg::Flush& v) { ToWire(v, e.mutable_flush()); },
                   [&](const msg::FlushAck& v) {
                       e.mutable_flush_ack()->set_job_id(v.job_id);
                       e.mutable_flush_ack()->set_accepted(v.accepted);
                   },
                   [&](const msg::Heartbeat&) { e.mutable_heartbeat(); },
                   [&](const msg::Drain& v) { e.mutable_drain()->set_job_id(v.job_id); },
                   [&](const msg::JobEnd& v) {
                       e.mutable_job_end()->set_job_id(v.job_id);
                       e.mutable_job_end()->set_shutdown(v.shutdown);
                   },
                   [&](const msg::Refusal& v) {
                       auto* o = e.mutable_refusal();
                       o->set_code(w::Refusal::Code(int(v.code)));
                       o->set_reason(v.reason.substr(0, kMaxStringBytes));
                       o->set_job_id(v.job_id);
                   },
                   [&](const msg::Bye&) { e.mutable_bye(); },
                   [&](const msg::Submit& v) {
                       auto* o = e.mutable_submit();
                       ToWire(v.job, o->mutable_job());
                       o->set_iterations(v.iterations);
                       o->set_time_budget_s(v.time_budget_s);
                       o->set_priority(v.priority);
                   },
                   [&](const msg::Result& v) { ToWire(v, e.mutable_result()); },
                   [&](const msg::StatusRequest&) { e.mutable_status_request(); },
                   [&](const msg::StatusReply& v) {
                       e.mutable_status_reply()->set_json(v.json);
                   },
                   [&](const msg::Accepted& v) {
                       e.mutable_accepted()->set_job_id(v.job_id);
                       e.mutable_accepted()->set_resumed(v.resumed);
                   },
                   [&](const auto&) { JobControlToWire(m.body, e); },
               },
               m.body);
    std::string out;
    if (!e.SerializeToString(&out)) throw std::logic_error("cannot serialize a message");
    if (out.size() > kMaxHeaderBytes)
        throw std::logic_error("message header over " + std::to_string(kMaxHeaderBytes) +
                               " bytes");
    return out;
}

msg::Message Decode(std::string_view bytes) {
    if (bytes.size() > kMaxHeaderBytes)
        Fail("header of " + std::to_string(bytes.size()) + " bytes is over the limit");
    w::Envelope e;
    if (!e.ParseFromArray(bytes.data(), int(bytes.size())))
        Fail("not a protobuf Envelope");
    if (e.protocol() != msg::kProtocolVersion)
        Fail("protocol version " + std::to_string(e.protocol()) + ", expected " +
             std::to_string(msg::kProtocolVersion));
    msg::Message m;
    m.session = e.session();
    m.body = FromWire(e);
    return m;
}

}  // namespace lumenfarm::codec

namespace lumenfarm::msg {

const char* BodyName(const Body& body) {
    static const char* const kNames[] = {
        "Hello",         "Welcome",     "Job",      "JobReady",    "Assign",
        "Rendered",      "Flush",       "FlushAck", "Heartbeat",   "Drain",
        "JobEnd",        "Refusal",     "Bye",      "Submit",      "Result",
        "StatusRequest", "StatusReply", "Accepted", "JobsRequest", "JobsReply",
        "Cancel",        "CancelReply", "Progress"};
    static_assert(std::size(kNames) == std::variant_size_v<Body>);
    return kNames[body.index()];
}

}  // namespace lumenfarm::msg
