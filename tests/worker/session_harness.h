// The worker session's test harness: the fake transport, a fake device whose requests the
// test answers by hand, and a fake clock in milliseconds. The test plays the coordinator
// with Deliver and reads what the worker sent, exactly, as one line per message (Sent).
#pragma once

#include <catch2/catch.hpp>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "proto/codec.h"
#include "tests/common/fake_transport.h"
#include "worker/session.h"

namespace lumenfarm::test {

// Records what the session asks; the test answers with Answer* (in the order asked).
class FakeDevice final : public RenderDevice {
  public:
    struct Request {
        enum Kind { kLoad, kRender, kFlush } kind;
        uint64_t generation = 0;
        uint64_t iteration = 0;
        bool pack = false;
    };
    void Load(uint64_t generation, const msg::Job& job) override {
        asked.push_back({Request::kLoad, generation});
        log.push_back("load " + std::to_string(job.job_id));
    }
    void Render(uint64_t generation, uint64_t iteration) override {
        asked.push_back({Request::kRender, generation, iteration});
        log.push_back("render " + std::to_string(iteration));
    }
    void Flush(uint64_t generation, bool pack) override {
        asked.push_back({Request::kFlush, generation, 0, pack});
        log.push_back(pack ? "flush" : "flush (stats only)");
    }
    void Drop() override { log.push_back("drop"); }

    // Everything asked since the last call, one line each ("render 3", "drop", ...).
    std::vector<std::string> Log() { return std::exchange(log, {}); }

    std::deque<Request> asked;  // not yet answered, oldest first
    std::vector<std::string> log;
    size_t most_in_hand = 0;  // the most requests ever waiting for an answer at once
};

inline std::string Join(const std::vector<uint64_t>& v) {
    std::string s = "[";
    for (size_t k = 0; k < v.size(); ++k) s += (k ? "," : "") + std::to_string(v[k]);
    return s + "]";
}

// One line per message: its name, the fields that matter here, and the session it names.
inline std::string Show(const msg::Message& m, const Packet& p) {
    std::string s = msg::BodyName(m.body);
    std::visit(msg::Overload{
                   [&](const msg::JobReady& b) { s += " " + std::to_string(b.job_id); },
                   [&](const msg::Rendered& b) {
                       s += " " + std::to_string(b.job_id) + " " +
                            std::to_string(b.iteration);
                   },
                   [&](const msg::Flush& b) {
                       s += " " + std::to_string(b.job_id) + " " + Join(b.iterations);
                       if (b.final) s += " final";
                       if (p.has_frame) s += " +frame";
                   },
                   [&](const msg::Refusal& b) {
                       s += " " + std::to_string(int(b.code)) + " " +
                            std::to_string(b.job_id) + " " + b.reason;
                   },
                   [&](const msg::Hello& b) { s += " " + b.worker_name; },
                   [&](const auto&) {},
               },
               m.body);
    return s + " @" + std::to_string(m.session);
}

inline WorkerSessionConfig Config() {
    WorkerSessionConfig c;
    c.backoff_initial_s = 1;
    c.backoff_max_s = 32;
    c.stop_timeout_s = 10;
    return c;
}

inline msg::Job TestJob(uint64_t id, uint32_t flush_ms = 1000) {
    msg::Job j;
    j.job_id = id;
    j.scene_path = "/scene.json";
    j.settings.width = 4;
    j.settings.height = 2;
    j.flush_interval_ms = flush_ms;
    return j;
}

// A worker session on the fake transport and device, at a fake time.
struct Rig {
    explicit Rig(WorkerSessionConfig c = Config()) : cfg(c) {
        msg::Hello h;
        h.worker_name = "w";
        h.max_credits = 2;
        h.device.threads = 1;
        session =
            std::make_unique<WorkerSession>(cfg, h, net, dev, [this] { ++reconnects; });
        session->Start(now());
    }

    // What the worker sent since the last call, one line per message.
    std::vector<std::string> Sent() {
        std::vector<std::string> out;
        for (auto& [m, p] : net.Take("")) {
            out.push_back(Show(m, p));
            packets.push_back(std::move(p));
        }
        return out;
    }
    // The coordinator's message, stamped with `session` (a refusal names the session it
    // refuses).
    void Deliver(msg::Body body, uint64_t stamp = 0) {
        session->OnPacket(MakePacket("", stamp, std::move(body)), now());
        Track();
    }
    // Time passes, `step_ms` at a time, the session ticked after each step.
    void Advance(int64_t dt_ms, int64_t step_ms = 1) {
        const int64_t end = ms + dt_ms;
        while (ms < end) {
            ms = std::min(end, ms + step_ms);
            session->Tick(now());
            Track();
        }
    }
    void Stop() {
        session->Stop(now());
        Track();
    }
    // The device answers its oldest request.
    void Answer(decltype(DeviceEvent::what) what) {
        REQUIRE_FALSE(dev.asked.empty());
        const FakeDevice::Request r = dev.asked.front();
        dev.asked.pop_front();
        session->OnDeviceEvent({r.generation, std::move(what)}, now());
        Track();
    }
    void Loaded() {
        REQUIRE(dev.asked.front().kind == FakeDevice::Request::kLoad);
        Answer(device::Loaded{0.5});
    }
    void Rendered() {
        REQUIRE(dev.asked.front().kind == FakeDevice::Request::kRender);
        Answer(device::Rendered{dev.asked.front().iteration, 0.01});
    }
    void Packed() {
        REQUIRE(dev.asked.front().kind == FakeDevice::Request::kFlush);
        device::Packed p;
        p.stats.width = 4;
        p.stats.height = 2;
        if (dev.asked.front().pack)
            p.frame = std::make_shared<const std::string>("PIXELS");
        Answer(std::move(p));
    }

    // Hello answered by a Welcome for session `id`.
    void Welcome(uint64_t id, uint32_t heartbeat_ms = 1000, uint32_t liveness = 3) {
        Deliver(msg::Welcome{id, heartbeat_ms, liveness});
    }
    // Joined as session `id`, job `job` loaded: the messages so far are read.
    void JoinAndLoad(uint64_t id, const msg::Job& job, uint32_t heartbeat_ms = 1000) {
        Welcome(id, heartbeat_ms);
        Deliver(job, 0);
        Loaded();
        Sent();
        dev.Log();
    }

    void Track() { dev.most_in_hand = std::max(dev.most_in_hand, dev.asked.size()); }

    WorkerSessionConfig cfg;
    FakeTransport net;
    FakeDevice dev;
    int reconnects = 0;
    int64_t ms = 100000;  // the fake clock, in milliseconds
    double now() const { return double(ms) / 1000; }
    std::vector<Packet> packets;  // everything Sent() read, in order
    std::unique_ptr<WorkerSession> session;
};

using Lines = std::vector<std::string>;

}  // namespace lumenfarm::test
