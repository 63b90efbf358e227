// The transport seen by the logic: whole messages (a header frame and an optional pixel
// frame) to and from named peers. ZeroMQ lives behind it (net/router_transport,
// net/dealer_transport); tests use an in-memory fake. Nothing here includes zmq.hpp.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <string_view>

namespace lumenfarm {

struct Packet {
    std::string peer;    // the sender or receiver (a ROUTER routing id); "" for a DEALER
    std::string header;  // an encoded msg::Message
    std::string frame;   // pixel data (Flush, Result); empty otherwise
    bool has_frame = false;
    // Zero copy: when set, the pixel data are `frame_view`, kept alive by `frame_owner`
    // (a worker's reused flush buffer, a received ZeroMQ message), and `frame` is unused.
    // Frames are tens of MB: every copy of one costs the render threads time.
    std::shared_ptr<const void> frame_owner;
    std::string_view frame_view;

    std::string_view frame_bytes() const {
        return frame_owner ? frame_view : std::string_view(frame);
    }
};

class Transport {
  public:
    virtual ~Transport() = default;
    // Queues a packet; never blocks for long (a full queue to a dead peer drops it).
    virtual void Send(Packet packet) = 0;
    // Waits up to `timeout_s` for one packet.
    virtual std::optional<Packet> Receive(double timeout_s) = 0;
    // Makes a Receive that waits (now or next) return early. Safe from any thread.
    virtual void Wake() {}
};

}  // namespace lumenfarm
