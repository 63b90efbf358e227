// Receiving one multipart ZeroMQ message, for the two transport files (the only includers
// of ZeroMQ besides this header): reads every part so the socket is left at a message
// boundary, keeps the first `keep` (a well-formed message has fewer; a longer one is
// malformed and the codec refuses it), and retries reads interrupted by a signal.
#pragma once

#include <cerrno>
#include <vector>
#include <zmq.hpp>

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

}  // namespace lumenfarm
