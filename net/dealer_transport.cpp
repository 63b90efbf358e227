#include "net/dealer_transport.h"

#include <spdlog/spdlog.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <vector>
#include <zmq.hpp>

#include "net/zmq_parts.h"

namespace lumenfarm {

struct DealerTransport::Impl {
    zmq::context_t ctx{1};
    zmq::socket_t sock{ctx, zmq::socket_type::dealer};
    int wake_fd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);  // Wake() from other threads
    ~Impl() {
        if (wake_fd >= 0) close(wake_fd);
    }
};

DealerTransport::DealerTransport(const std::string& endpoint, const std::string& identity,
                                 const std::string& curve_keys)
    : impl_(std::make_unique<Impl>()) {
    if (!curve_keys.empty()) {
        // A CURVE client: the coordinator's public key and our own pair
        // (router_transport.h).
        const auto key = [&](const char* file) {
            const std::string path = curve_keys + "/" + file;
            std::error_code ec;
            if (!std::filesystem::is_directory(curve_keys, ec))
                throw std::runtime_error("--curve-keys: the folder " + curve_keys +
                                         " does not exist");
            if (!std::filesystem::exists(path, ec))
                throw std::runtime_error(path + ": no such key file");
            std::ifstream in(path);
            if (!in) throw std::runtime_error(path + ": cannot read the key file");
            std::string k;
            if (!(in >> k) || k.size() != 40)
                throw std::runtime_error(path + ": not a CURVE key (40 Z85 characters)");
            return k;
        };
        if (zmq_has("curve") != 1)
            throw std::runtime_error("this libzmq has no CURVE support");
        impl_->sock.set(zmq::sockopt::curve_serverkey, key("coordinator.pub"));
        impl_->sock.set(zmq::sockopt::curve_publickey, key("client.pub"));
        impl_->sock.set(zmq::sockopt::curve_secretkey, key("client.key"));
    }
    impl_->sock.set(zmq::sockopt::linger, 0);
    impl_->sock.set(zmq::sockopt::routing_id, identity);
    impl_->sock.set(zmq::sockopt::sndhwm, 16);
    try {
        impl_->sock.connect(endpoint);
    } catch (const zmq::error_t& e) {
        throw std::runtime_error("cannot connect to " + endpoint + ": " + e.what());
    }
}

DealerTransport::~DealerTransport() = default;

void DealerTransport::Wake() {
    const uint64_t one = 1;
    if (impl_->wake_fd >= 0 && write(impl_->wake_fd, &one, sizeof(one)) < 0) {
        // Already signalled (counter saturated): nothing to do.
    }
}

void DealerTransport::Send(Packet p) {
    try {
        const auto flags = zmq::send_flags::dontwait;
        if (!impl_->sock.send(zmq::buffer(p.header),
                              p.has_frame ? flags | zmq::send_flags::sndmore : flags))
            return;
        if (p.has_frame) {
            zmq::message_t frame = FrameMessage(p);
            impl_->sock.send(frame, flags);
        }
    } catch (const zmq::error_t& e) {
        spdlog::warn("send failed: {}", e.what());
    }
}

std::optional<Packet> DealerTransport::Receive(double timeout_s) {
    zmq::pollitem_t items[2] = {{impl_->sock.handle(), 0, ZMQ_POLLIN, 0},
                                {nullptr, impl_->wake_fd, ZMQ_POLLIN, 0}};
    try {
        zmq::poll(items, impl_->wake_fd >= 0 ? 2 : 1,
                  std::chrono::milliseconds(long(timeout_s * 1000)));
    } catch (const zmq::error_t& e) {
        if (e.num() == EINTR)
            return std::nullopt;  // a signal: the caller looks at its flags
        throw;
    }
    if (items[1].revents & ZMQ_POLLIN) {
        uint64_t n;
        if (read(impl_->wake_fd, &n, sizeof(n)) < 0) n = 0;
    }
    if (!(items[0].revents & ZMQ_POLLIN)) return std::nullopt;
    std::vector<zmq::message_t> parts = RecvParts(impl_->sock, 3);
    if (parts.empty()) return std::nullopt;
    Packet p;
    if (parts.size() <= 2) p.header = parts[0].to_string();
    if (parts.size() == 2) {
        TakeFrame(std::move(parts[1]), p);
    }
    return p;
}

}  // namespace lumenfarm
