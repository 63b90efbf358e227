#include "coordinator/router_transport.h"

#include <spdlog/spdlog.h>

#include <vector>
#include <zmq.hpp>

namespace lumenfarm {

struct RouterTransport::Impl {
    zmq::context_t ctx{1};
    zmq::socket_t sock{ctx, zmq::socket_type::router};
};

RouterTransport::RouterTransport(const std::string& endpoint, const std::string& curve_keys)
    : impl_(std::make_unique<Impl>()) {
    if (!curve_keys.empty()) throw std::runtime_error("CURVE is not built yet");
    impl_->sock.set(zmq::sockopt::linger, 0);
    impl_->sock.set(zmq::sockopt::router_handover, 1);
    impl_->sock.set(zmq::sockopt::sndhwm, 64);   // per peer; beyond it sends are dropped
    impl_->sock.set(zmq::sockopt::rcvhwm, 256);
    try {
        impl_->sock.bind(endpoint);
    } catch (const zmq::error_t& e) {
        throw std::runtime_error("cannot bind " + endpoint + ": " + e.what());
    }
}

RouterTransport::~RouterTransport() = default;

std::string RouterTransport::endpoint() const {
    return impl_->sock.get(zmq::sockopt::last_endpoint);
}

void RouterTransport::Send(Packet p) {
    try {
        const auto flags = zmq::send_flags::dontwait;
        if (!impl_->sock.send(zmq::buffer(p.peer), flags | zmq::send_flags::sndmore)) return;
        impl_->sock.send(zmq::buffer(p.header),
                         p.has_frame ? flags | zmq::send_flags::sndmore : flags);
        if (p.has_frame) impl_->sock.send(zmq::buffer(p.frame), flags);
    } catch (const zmq::error_t& e) {
        spdlog::warn("send failed: {}", e.what());
    }
}

std::optional<Packet> RouterTransport::Receive(double timeout_s) {
    zmq::pollitem_t item{impl_->sock.handle(), 0, ZMQ_POLLIN, 0};
    try {
        zmq::poll(&item, 1, std::chrono::milliseconds(long(timeout_s * 1000)));
    } catch (const zmq::error_t& e) {
        if (e.num() == EINTR) return std::nullopt;  // a signal: the caller looks at its flags
        throw;
    }
    if (!(item.revents & ZMQ_POLLIN)) return std::nullopt;
    std::vector<zmq::message_t> parts;
    while (true) {
        zmq::message_t m;
        try {
            if (!impl_->sock.recv(m, zmq::recv_flags::dontwait)) break;
        } catch (const zmq::error_t& e) {
            if (e.num() != EINTR) throw;
            continue;
        }
        const bool more = m.more();
        if (parts.size() < 4) parts.push_back(std::move(m));
        if (!more) break;
    }
    Packet p;
    if (parts.empty()) return std::nullopt;
    p.peer = parts[0].to_string();
    // [identity, header] or [identity, header, frame]; anything else reaches the codec as
    // an empty header and is dropped there.
    if (parts.size() == 2 || parts.size() == 3) p.header = parts[1].to_string();
    if (parts.size() == 3) {
        p.frame = parts[2].to_string();
        p.has_frame = true;
    }
    return p;
}

bool IsLocalEndpoint(const std::string& e) {
    return e.rfind("ipc://", 0) == 0 || e.rfind("inproc://", 0) == 0 ||
           e.rfind("tcp://127.", 0) == 0 || e.rfind("tcp://localhost:", 0) == 0 ||
           e.rfind("tcp://[::1]:", 0) == 0;
}

}  // namespace lumenfarm
