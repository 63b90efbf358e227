#include "worker/session.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <limits>

#include "proto/codec.h"

namespace lumenfarm {

WorkerSession::WorkerSession(WorkerSessionConfig config, msg::Hello hello,
                             Transport& transport, RenderDevice& device,
                             std::function<void()> reconnect)
    : cfg_(config),
      hello_(std::move(hello)),
      transport_(transport),
      device_(device),
      reconnect_(std::move(reconnect)),
      heartbeat_s_(config.heartbeat_s),
      backoff_(config.backoff_initial_s),
      liveness_(config.liveness) {}

void WorkerSession::Start(double now) {
    last_heard_ = now;
    SendHello(now);
}

void WorkerSession::Send(msg::Body body, double now,
                         std::shared_ptr<const std::string> frame) {
    Packet p;
    p.header = codec::Encode(msg::Message{session_, std::move(body)});
    if (frame) {
        p.frame_view = *frame;
        p.frame_owner = std::move(frame);
        p.has_frame = true;
    }
    transport_.Send(std::move(p));
    last_sent_ = now;
}

void WorkerSession::SendHello(double now) {
    link_ = Link::kJoining;
    Send(hello_, now);
}

void WorkerSession::ResetWork(const msg::Job* next, bool end_session) {
    ++generation_;
    if (end_session) session_ = 0;
    assigned_.clear();
    held_.clear();
    flush_.reset();
    drain_ = false;
    final_sent_ = false;
    flush_credit_ = true;
    starved_since_ = -1;
    if (fetcher_) fetcher_->Cancel();
    if (next) {
        job_ = *next;
        job_state_ = JobState::kLoading;
        ++pending_;
        device_.Load(generation_, *job_);
    } else {
        if (job_) device_.Drop();
        job_.reset();
        job_state_ = JobState::kNone;
    }
}

void WorkerSession::BackOff(bool reconnect, double now) {
    link_ = Link::kBackingOff;
    backoff_until_ = now + backoff_;
    backoff_ = std::min(backoff_ * 2, cfg_.backoff_max_s);
    if (reconnect) {
        // The old connection goes now; the fresh one says Hello when the back-off ends,
        // with the default heartbeat until its Welcome.
        reconnect_();
        heartbeat_s_ = cfg_.heartbeat_s;
        liveness_ = cfg_.liveness;
    }
}

void WorkerSession::Finish(bool bye, double now) {
    if (bye) Send(msg::Bye{}, now);
    finished_ = true;
}

void WorkerSession::Stop(double now) {
    if (stopping_ || finished_) return;
    stopping_ = true;
    stop_deadline_ = now + cfg_.stop_timeout_s;
    if (job_state_ == JobState::kFetching) {  // nothing rendered: nothing to flush
        fetcher_->Cancel();
        job_state_ = JobState::kOut;
        final_sent_ = true;
    }
    if (job_) {
        spdlog::info("stopping: flushing the finished iterations");
        drain_ = true;
    }
    Step(now);
    if (!job_ || final_sent_) Finish(true, now);
}

void WorkerSession::OnPacket(const Packet& packet, double now) {
    if (finished_ || link_ == Link::kBackingOff) return;
    last_heard_ = now;
    msg::Message m;
    try {
        m = codec::Decode(packet.header);
    } catch (const ProtocolError& e) {
        spdlog::warn("dropped a malformed message from the coordinator: {}", e.what());
        return;  // it still counts as a sign of life
    }
    std::visit(msg::Overload{
                   [&](const msg::Welcome& b) {
                       session_ = b.session;
                       heartbeat_s_ = b.heartbeat_ms / 1000.0;
                       liveness_ = b.liveness;
                       backoff_ = cfg_.backoff_initial_s;
                       link_ = Link::kJoined;
                       spdlog::info("joined as session {}", b.session);
                   },
                   [&](const msg::Job& b) {
                       if (!stopping_) ResetWork(&b, false);
                   },
                   [&](const msg::Assign& b) {
                       if (job_ && job_->job_id == b.job_id)
                           assigned_.insert(assigned_.end(), b.iterations.begin(),
                                            b.iterations.end());
                   },
                   [&](const msg::FlushAck&) { flush_credit_ = true; },
                   [&](const msg::AssetChunk& b) { OnChunk(b, packet, now); },
                   [&](const msg::Drain& b) {
                       if (job_ && job_->job_id == b.job_id) drain_ = true;
                   },
                   [&](const msg::JobEnd& b) {
                       ResetWork(nullptr, false);
                       if (b.shutdown) Finish(true, now);
                   },
                   [&](const msg::Refusal& b) {
                       spdlog::warn("coordinator: {}", b.reason);
                       OnRefusal(b, m.session, now);
                   },
                   [&](const auto&) {},
               },
               m.body);
    if (finished_) return;
    Step(now);
    if (stopping_ && (!job_ || final_sent_)) Finish(true, now);
}

void WorkerSession::OnRefusal(const msg::Refusal& r, uint64_t session, double now) {
    // Only a refusal of the current session resets it; later ones about the previous
    // session (its messages still in flight) are old news.
    if ((r.code == msg::RefusalCode::kUnknownSession ||
         r.code == msg::RefusalCode::kSessionEnded) &&
        session_ != 0 && session == session_) {
        ResetWork(nullptr, true);
        if (stopping_) return Finish(true, now);
        SendHello(now);
    } else if (r.code == msg::RefusalCode::kNameInUse && session_ == 0) {
        // Another live process has our name (or our previous session is not yet dead):
        // try again with back-off, never take its place.
        if (stopping_) return Finish(true, now);
        spdlog::error("the coordinator refused this worker: {}; trying again in {:.0f} s",
                      r.reason, backoff_);
        BackOff(false, now);
    }
}

void WorkerSession::OnDeviceEvent(const DeviceEvent& event, double now) {
    if (finished_) return;
    if (pending_ > 0) --pending_;
    if (event.generation == generation_ && job_) {
        const uint64_t job_id = job_->job_id;
        std::visit(
            msg::Overload{
                [&](const device::Loaded& e) {
                    job_state_ = JobState::kReady;
                    last_flush_ = now;
                    wait_seconds_ = 0;
                    spdlog::info("job {}: loaded {} in {:.2f} s", job_id,
                                 job_->scene_path, e.seconds);
                    Send(msg::JobReady{job_id, e.seconds}, now);
                },
                [&](const device::NeedFiles& e) { StartFetch(e, now); },
                [&](const device::Refused& e) {
                    spdlog::error("refusing job {}: {}", job_id, e.reason);
                    Send(msg::Refusal{e.code, e.reason, job_id}, now);
                    job_state_ = JobState::kOut;  // sitting the job out: nothing to flush
                    final_sent_ = true;
                },
                [&](const device::Rendered& e) {
                    held_.push_back(e.iteration);
                    last_render_ = now;
                    Send(msg::Rendered{job_id, e.iteration, e.seconds}, now);
                },
                [&](const device::IterationFailed& e) {
                    // The sum holds part of this iteration now: it is never sent. The
                    // worker sits the rest of the job out with the reason; the iterations
                    // it held are handed out again, and the job fails only if no other
                    // worker can take it.
                    spdlog::error("iteration {} failed: {}", e.iteration, e.reason);
                    Send(msg::Refusal{msg::RefusalCode::kCannotLoad,
                                      "iteration " + std::to_string(e.iteration) + ": " +
                                          e.reason,
                                      job_id},
                         now);
                    held_.clear();
                    job_state_ = JobState::kOut;
                    final_sent_ = true;
                    device_.Drop();
                },
                [&](const device::NotFinite& e) {
                    // Cannot happen with an integrator that drops non-finite samples;
                    // never send it: the unflushed work is void and the job is loaded
                    // again.
                    spdlog::error(
                        "iteration {} produced NaN or infinity; resetting the session",
                        e.iteration);
                    ++generation_;
                    held_.clear();
                    flush_.reset();
                    job_state_ = JobState::kLoading;
                    ++pending_;
                    device_.Load(generation_, *job_);
                },
                [&](const device::Packed& e) {
                    if (!flush_) return;
                    msg::Flush f = e.stats;
                    f.job_id = flush_->job_id;
                    f.iterations = std::move(flush_->iterations);
                    f.final = flush_->final;
                    f.wait_seconds = flush_->wait_seconds;
                    flush_.reset();
                    const bool final = f.final;
                    Send(std::move(f), now, e.frame);
                    if (final) final_sent_ = true;
                    last_flush_ = now;
                },
            },
            event.what);
    }
    Step(now);
    if (stopping_ && (!job_ || final_sent_)) Finish(true, now);
}

void WorkerSession::Tick(double now) {
    if (finished_) return;
    if (stopping_ && (!job_ || final_sent_ || now > stop_deadline_))
        return Finish(true, now);
    if (link_ == Link::kBackingOff) {
        if (now < backoff_until_) return;
        last_heard_ = now;
        SendHello(now);
    }
    if (now - last_sent_ >= heartbeat_s_) Send(msg::Heartbeat{}, now);
    if (job_state_ == JobState::kFetching && now - last_chunk_ > cfg_.fetch_stall_s)
        RefuseJob(fmt::format("fetching the job's files from the coordinator: nothing "
                              "came for {:g} s (worker --fetch-stall-s)",
                              cfg_.fetch_stall_s),
                  now);
    if (now - last_heard_ > heartbeat_s_ * liveness_) {
        if (stopping_) return Finish(true, now);
        spdlog::warn("coordinator silent for {:.1f} s; reconnecting in {:.0f} s",
                     now - last_heard_, backoff_);
        ResetWork(nullptr, true);
        BackOff(true, now);
        return;
    }
    Step(now);
}

void WorkerSession::RefuseJob(std::string why, double now) {
    spdlog::error("refusing job {}: {}", job_->job_id, why);
    if (fetcher_) fetcher_->Cancel();
    Send(msg::Refusal{msg::RefusalCode::kCannotLoad, why, job_->job_id}, now);
    job_state_ = JobState::kOut;  // sitting the job out: nothing to flush
    final_sent_ = true;
}

void WorkerSession::SendRequests(const std::vector<msg::AssetRequest>& requests,
                                 double now) {
    for (const msg::AssetRequest& r : requests) Send(r, now);
}

void WorkerSession::StartFetch(const device::NeedFiles& e, double now) {
    if (!fetcher_) return RefuseJob(e.missing.front().path + ": missing here", now);
    uint64_t bytes = 0;
    for (const msg::AssetFile& f : e.missing) bytes += f.size;
    spdlog::info(
        "job {}: fetching {} file(s), {} bytes, from the coordinator (first: {})",
        job_->job_id, e.missing.size(), bytes, e.missing.front().path);
    job_state_ = JobState::kFetching;
    last_chunk_ = fetch_start_ = now;
    SendRequests(fetcher_->Begin(job_->job_id, e.missing), now);
    OnChunk(msg::AssetChunk{}, Packet{}, now);  // done or failed already?
}

void WorkerSession::OnChunk(const msg::AssetChunk& c, const Packet& packet, double now) {
    if (job_state_ != JobState::kFetching || !job_ || !fetcher_) return;
    if (c.job_id == job_->job_id) {
        last_chunk_ = now;
        SendRequests(fetcher_->OnChunk(c, packet.frame_bytes()), now);
    }
    if (!fetcher_->error().empty()) return RefuseJob(fetcher_->error(), now);
    if (!fetcher_->done()) return;
    const double secs = now - fetch_start_;
    spdlog::info("job {}: fetched {} file(s), {} bytes, in {:.3f} s ({:.1f} MB/s)",
                 job_->job_id, fetcher_->files(), fetcher_->bytes_received(), secs,
                 double(fetcher_->bytes_received()) / 1e6 / std::max(secs, 1e-9));
    fetcher_->Cancel();
    job_state_ = JobState::kLoading;
    ++pending_;
    device_.Load(generation_, *job_);
}

bool WorkerSession::FlushDue(double now) const {
    // Idle: no assignment for a moment (not just between an Assign and the next).
    const bool idle = assigned_.empty() && now - last_render_ >= cfg_.idle_flush_s;
    const bool due = (now - last_flush_) * 1000 >= job_->flush_interval_ms;
    return due || idle;
}

void WorkerSession::StopStarving(double now) {
    if (starved_since_ >= 0) wait_seconds_ += now - starved_since_;
    starved_since_ = -1;
}

void WorkerSession::Step(double now) {
    if (finished_ || job_state_ != JobState::kReady || pending_ > 0) return;
    // A due flush goes first: with credits >= 2 the next assignment is always waiting,
    // and flushing only when idle would hold the whole job's work.
    if (flush_credit_ && (drain_ || (!held_.empty() && FlushDue(now)))) {
        StopStarving(now);
        msg::Flush f;
        f.job_id = job_->job_id;
        f.iterations = std::move(held_);
        held_.clear();
        f.final = drain_;
        f.wait_seconds = wait_seconds_;
        wait_seconds_ = 0;
        flush_credit_ = false;
        if (f.final) job_state_ = JobState::kOut;
        const bool pack = !f.iterations.empty();
        flush_ = std::move(f);
        ++pending_;
        device_.Flush(generation_, pack);
        return;
    }
    if (!assigned_.empty() && !drain_) {
        StopStarving(now);
        const uint64_t i = assigned_.front();
        assigned_.pop_front();
        ++pending_;
        device_.Render(generation_, i);
        return;
    }
    // Ready for work with none in hand (the credits should prevent it).
    if (!drain_ && assigned_.empty() && starved_since_ < 0) starved_since_ = now;
}

double WorkerSession::NextDeadline() const {
    double t = std::numeric_limits<double>::infinity();
    if (finished_) return t;
    if (stopping_) t = stop_deadline_;
    if (job_state_ == JobState::kFetching)
        t = std::min(t, last_chunk_ + cfg_.fetch_stall_s);
    if (link_ == Link::kBackingOff) return std::min(t, backoff_until_);
    t = std::min({t, last_sent_ + heartbeat_s_, last_heard_ + heartbeat_s_ * liveness_});
    if (job_state_ == JobState::kReady && pending_ == 0 && flush_credit_ &&
        !held_.empty()) {
        t = std::min(t, last_flush_ + job_->flush_interval_ms / 1000.0);
        if (assigned_.empty()) t = std::min(t, last_render_ + cfg_.idle_flush_s);
    }
    return t;
}

}  // namespace lumenfarm
