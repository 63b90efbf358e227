// The coordinator's end of the wire: one ZeroMQ ROUTER socket, bound. With
// dealer_transport the only code that includes zmq.hpp (STYLE.md rule 7).
//
// CURVE (`--curve-keys DIR`): the ROUTER is a CURVE server with the secret key in
// DIR/coordinator.key, and a ZAP handler (a thread on inproc://zeromq.zap.01 in the
// transport's context) admits only clients whose public key is one of
// DIR/authorized/*.pub, re-read at every handshake, so a key is added or revoked without
// a restart. A client that is not admitted never completes the handshake: nothing it
// sends reaches the scheduler and nothing is sent to it. Workers and clients use
// DIR/coordinator.pub, DIR/client.key and DIR/client.pub (DealerTransport). Keys are Z85
// text, made by `lumenfarm keygen`.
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
    explicit RouterTransport(const std::string& endpoint,
                             const std::string& curve_keys = "");
    ~RouterTransport() override;
    void Send(Packet packet) override;
    std::optional<Packet> Receive(double timeout_s) override;
    // The bound endpoint, with the port filled in.
    std::string endpoint() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// True if this libzmq can do CURVE (zmq_has("curve")).
bool CurveAvailable();
// `lumenfarm keygen`: writes a CURVE key pair to DIR/NAME.key (secret, mode 0600) and
// DIR/NAME.pub; with NAME "coordinator" also creates DIR/authorized/. Refuses to
// overwrite.
void GenerateCurveKeys(const std::string& dir, const std::string& name);

// Checks an endpoint given to `flag` before any socket sees it (ZeroMQ turns port 99999
// into a random port and reads a bind host name as a network interface): tcp://HOST:PORT
// with PORT 1-65535 (or * when binding), ipc://PATH, inproc://NAME. HOST localhost
// becomes 127.0.0.1; a bind HOST must be an IP address, [IPv6], * or an interface name.
// Returns the endpoint to use; throws UsageError (util/usage_error.h) naming the flag and
// the accepted forms.
std::string CheckEndpoint(const std::string& flag, const std::string& endpoint,
                          bool bind);

// True if `endpoint` is a loopback, ipc or inproc address (the default farm stays on the
// machine; anything else must be asked for with --public).
bool IsLocalEndpoint(const std::string& endpoint);

}  // namespace lumenfarm
