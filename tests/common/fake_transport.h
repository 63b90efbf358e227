// An in-memory transport for the unit tests of the scheduler (tests/coordinator) and of
// the worker session (tests/worker): what the logic sends is kept per peer ("" for a
// worker's DEALER); the test plays the other side by handing packets to OnPacket, with a
// fake clock. Deterministic and instant.
#pragma once

#include <deque>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/film.h"
#include "proto/codec.h"
#include "proto/fixed_film.h"
#include "proto/transport.h"

namespace lumenfarm::test {

class FakeTransport final : public Transport {
  public:
    void Send(Packet p) override { sent_[p.peer].push_back(std::move(p)); }
    std::optional<Packet> Receive(double) override { return std::nullopt; }

    // Everything sent to `peer` since the last call, decoded.
    std::vector<std::pair<msg::Message, Packet>> Take(const std::string& peer) {
        std::vector<std::pair<msg::Message, Packet>> out;
        for (Packet& p : sent_[peer])
            out.emplace_back(codec::Decode(p.header), std::move(p));
        sent_[peer].clear();
        return out;
    }

  private:
    std::map<std::string, std::deque<Packet>> sent_;
};

// The film of iteration `i`: a pure function of the index, like a real integrator's.
inline Film IterationFilm(uint64_t i, int w, int h) {
    Film f(w, h);
    std::vector<double>& s = f.sums();
    for (size_t k = 0; k < s.size(); ++k)
        s[k] = 0.1 * double(i + 1) + 1.0 / double(i + 3 + k) + 1e-9 * double(k * i);
    f.AddIterations(1);
    return f;
}

inline Packet MakePacket(const std::string& peer, uint64_t session, msg::Body body,
                         std::string frame = {}, bool has_frame = false) {
    Packet p;
    p.peer = peer;
    p.header = codec::Encode(msg::Message{session, std::move(body)});
    p.frame = std::move(frame);
    p.has_frame = has_frame;
    return p;
}

}  // namespace lumenfarm::test
