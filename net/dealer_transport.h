// A worker's (or a client's) end of the wire: one ZeroMQ DEALER socket, connected, with a
// fixed routing identity so that a reconnect is recognised. With router_transport the
// only code that includes zmq.hpp.
#pragma once

#include <memory>
#include <string>

#include "proto/transport.h"

namespace lumenfarm {

class DealerTransport final : public Transport {
  public:
    // `curve_keys`: a CURVE key folder (router_transport.h); "" for none.
    DealerTransport(const std::string& endpoint, const std::string& identity,
                    const std::string& curve_keys = "");
    ~DealerTransport() override;
    void Send(Packet packet) override;  // packet.peer is ignored
    std::optional<Packet> Receive(double timeout_s) override;
    void Wake() override;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace lumenfarm
