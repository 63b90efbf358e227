// Receiving one multipart ZeroMQ message, for the two transport files (the only includers
// of ZeroMQ besides this header): reads every part so the socket is left at a message
// boundary, keeps the first `keep` (a well-formed message has fewer; a longer one is
// malformed and the codec refuses it), and retries reads interrupted by a signal.
#pragma once

#include <cerrno>
#include <memory>
#include <vector>
#include <zmq.hpp>

#include "proto/transport.h"

namespace lumenfarm {

inline std::vector<zmq::message_t> RecvParts(zmq::socket_t& sock, size_t keep) {
    std::vector<zmq::message_t> parts;
    while (true) {
        zmq::message_t m;
        try {
            if (!sock.recv(m, zmq::recv_flags::dontwait)) break;
        } catch (const zmq::error_t& e) {
            if (e.num() != EINTR) throw;
            continue;
        }
        const bool more = m.more();
        if (parts.size() < keep) parts.push_back(std::move(m));
        if (!more) break;
    }
    return parts;
}

// The packet's pixel frame as a ZeroMQ message that borrows its bytes (no copy): ZeroMQ's
// I/O thread releases them when it has written them to the socket.
inline zmq::message_t FrameMessage(Packet& p) {
    auto* keep = new std::shared_ptr<const void>;
    std::string_view bytes;
    if (p.frame_owner) {
        *keep = std::move(p.frame_owner);
        bytes = p.frame_view;
    } else {
        auto s = std::make_shared<const std::string>(std::move(p.frame));
        bytes = *s;
        *keep = std::move(s);
    }
    return zmq::message_t(
        const_cast<char*>(bytes.data()), bytes.size(),
        [](void*, void* hint) { delete static_cast<std::shared_ptr<const void>*>(hint); },
        keep);
}

// A received pixel frame, kept in its ZeroMQ message (no copy).
inline void TakeFrame(zmq::message_t&& m, Packet& p) {
    auto owned = std::make_shared<zmq::message_t>(std::move(m));
    p.frame_view = std::string_view(owned->data<char>(), owned->size());
    p.frame_owner = std::move(owned);
    p.has_frame = true;
}

}  // namespace lumenfarm
