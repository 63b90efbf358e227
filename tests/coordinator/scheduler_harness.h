// The scheduler's test harness: a fake transport, a fake clock and workers played by hand
// (shared by test_scheduler.cpp and test_checkpoint.cpp).
#pragma once

#include <algorithm>
#include <catch2/catch.hpp>
#include <string>
#include <vector>

#include "coordinator/scheduler.h"
#include "tests/common/fake_transport.h"

namespace lumenfarm::test {

constexpr int kW = 6, kH = 4;

inline FixedFilm Expected(uint64_t n) {
    FixedFilm f(kW, kH);
    for (uint64_t i = 0; i < n; ++i) f.AddIteration(test::IterationFilm(i, kW, kH));
    return f;
}

// A test harness playing the workers by hand.
struct Farm {
    struct Worker {
        std::string peer;
        uint64_t session = 0;
        std::vector<uint64_t> assigned;  // received, not yet flushed
        std::vector<msg::Body> inbox;    // everything else received
        bool HasRefusal(msg::RefusalCode c) const {
            for (const auto& b : inbox)
                if (const auto* r = std::get_if<msg::Refusal>(&b); r && r->code == c)
                    return true;
            return false;
        }
        size_t Count(size_t index) const {
            size_t n = 0;
            for (const auto& b : inbox) n += b.index() == index;
            return n;
        }
    };

    explicit Farm(SchedulerConfig c = Config()) : cfg(c), sched(cfg, net) {}
    static SchedulerConfig Config() {
        SchedulerConfig c;
        c.heartbeat_s = 1;
        c.liveness = 3;
        c.lease_s = 10;
        c.credits = 2;
        return c;
    }

    void SubmitCount(uint64_t n) {
        JobPlan p;
        p.job.scene_path = "/s.json";
        p.job.settings.width = kW;
        p.job.settings.height = kH;
        p.iterations = n;
        sched.Submit(p, now);
    }

    void Pump(Worker& w) {
        for (auto& [m, p] : net.Take(w.peer)) {
            if (const auto* a = std::get_if<msg::Assign>(&m.body))
                w.assigned.insert(w.assigned.end(), a->iterations.begin(),
                                  a->iterations.end());
            else if (const auto* wel = std::get_if<msg::Welcome>(&m.body))
                w.session = wel->session;
            else
                w.inbox.push_back(m.body);
            if (const auto* j = std::get_if<msg::Job>(&m.body)) job_id = j->job_id;
        }
    }
    void Send(Worker& w, msg::Body b) {
        sched.OnPacket(MakePacket(w.peer, w.session, b), now);
    }

    Worker Join(const std::string& peer, uint32_t credits = 2) {
        Worker w{peer};
        msg::Hello h;
        h.worker_name = peer;
        h.device.threads = 1;
        h.max_credits = credits;
        sched.OnPacket(MakePacket(peer, 0, h), now);
        Pump(w);
        Send(w, msg::JobReady{job_id, 0.1});
        Pump(w);
        return w;
    }
    // Renders and flushes the first `k` assigned iterations in one flush.
    Packet FlushPacket(Worker& w, std::vector<uint64_t> its, bool final = false) {
        FixedFilm f(kW, kH);
        for (const uint64_t i : its) f.AddIteration(test::IterationFilm(i, kW, kH));
        msg::Flush h;
        h.job_id = job_id;
        h.iterations = its;
        h.width = kW;
        h.height = kH;
        h.final = final;
        return MakePacket(w.peer, w.session, h, f.Frame(), !its.empty());
    }
    void RenderAndFlush(Worker& w, size_t k) {
        k = std::min(k, w.assigned.size());
        std::vector<uint64_t> its(w.assigned.begin(), w.assigned.begin() + long(k));
        w.assigned.erase(w.assigned.begin(), w.assigned.begin() + long(k));
        for (const uint64_t i : its) Send(w, msg::Rendered{job_id, i, 0.01});
        sched.OnPacket(FlushPacket(w, its), now);
        Pump(w);
    }
    void Beat(Worker& w) {
        Send(w, msg::Heartbeat{});
        Pump(w);
    }
    void Advance(double dt, std::vector<Worker*> alive) {
        for (double t = 0; t < dt; t += 0.5) {
            now += 0.5;
            for (Worker* w : alive) Beat(*w);
            sched.Tick(now);
            for (Worker* w : alive) Pump(*w);
        }
    }

    SchedulerConfig cfg;
    test::FakeTransport net;
    Scheduler sched;
    double now = 100;
    uint64_t job_id = 0;
};

inline void CheckExact(const JobOutcome& o, uint64_t n) {
    CHECK(o.error.empty());
    CHECK(o.film.iterations() == n);
    CHECK(o.film.sums() == Expected(n).sums());
}

}  // namespace lumenfarm::test
