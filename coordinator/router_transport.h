// The coordinator's end of the wire: one ZeroMQ ROUTER socket, bound. With dealer_transport
// the only code that includes zmq.hpp (STYLE.md rule 7).
#pragma once

#include <memory>
#include <string>

#include "proto/transport.h"

namespace lumenfarm {

class RouterTransport final : public Transport {
public:
    // Binds `endpoint` (e.g. tcp://127.0.0.1:5555, tcp://127.0.0.1:* for any free port,
    // ipc:///tmp/lf.sock). A new connection with a known identity takes over the old one.
    // `curve_keys`: a CURVE key folder (see below); "" for none.
    explicit RouterTransport(const std::string& endpoint, const std::string& curve_keys = "");
    ~RouterTransport() override;
    void Send(Packet packet) override;
    std::optional<Packet> Receive(double timeout_s) override;
    // The bound endpoint, with the port filled in.
    std::string endpoint() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// True if `endpoint` is a loopback, ipc or inproc address (the default farm stays on the
// machine; anything else must be asked for with --public).
bool IsLocalEndpoint(const std::string& endpoint);

}  // namespace lumenfarm
