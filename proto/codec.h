// The one place that turns wire bytes into messages and back (STYLE.md: transport ->
// protocol -> logic). Decode validates everything a message claims — sizes, counts, index
// ranges, settings — and throws ProtocolError with the reason; the caller logs and drops.
// Checks that need state (is this iteration leased to this session?) belong to the
// scheduler.
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>

#include "proto/messages.h"

namespace lumenfarm {

class ProtocolError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

namespace codec {

inline constexpr size_t kMaxHeaderBytes = 64 * 1024;  // an Envelope, never pixels
inline constexpr size_t kMaxIterationsPerMessage = 4096;
inline constexpr size_t kMaxStringBytes = 4096;
inline constexpr size_t kMaxReportBytes = 60 * 1024;
inline constexpr size_t kMaxCores = 4096;
// The most bytes one AssetRequest may ask for (and one AssetChunk's frame carry).
inline constexpr uint32_t kMaxAssetChunkBytes = 4u << 20;

std::string Encode(const msg::Message& m);
msg::Message Decode(std::string_view bytes);  // throws ProtocolError

// Settings as sent on the wire: the algorithm by name.
void CheckSettings(const RenderSettings& s);  // throws ProtocolError

}  // namespace codec
}  // namespace lumenfarm
