// Keyed random streams (DESIGN.md invariant 1).
//
// Every random number is a pure function of (job seed, iteration, stream index,
// dimension): a sample is never drawn from a generator whose state depends on what ran
// before it on the same thread. A stream is identified by a 64-bit key hashed from (seed,
// iteration, purpose, index); its d-th value is a hash of (key, d). So an iteration gives
// the same numbers in any order, on any worker, with any number of threads.
//
// The hash is a 64-bit finaliser in the style of SplitMix64 / Murmur3's fmix64, applied
// to a Weyl sequence; it passes the avalanche property that keeps nearby keys (adjacent
// pixels, consecutive iterations) uncorrelated.
#pragma once

#include <cstdint>

namespace lumenfarm {

// What a stream is used for, so that a pixel's camera path and a light path of the same
// index never share numbers.
enum class StreamPurpose : uint32_t { kCameraPath = 1, kLightPath = 2, kTest = 99 };

inline uint64_t Mix64(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

// A stream key from its coordinates; each coordinate is folded through the hash in turn
// so that (a, b) and (b, a) give different keys.
inline uint64_t StreamKey(uint64_t seed, uint64_t iteration, StreamPurpose purpose,
                          uint64_t index) {
    uint64_t k = Mix64(seed + 0x9e3779b97f4a7c15ULL);
    k = Mix64(k ^ (iteration + 0x632be59bd9b4e019ULL));
    k = Mix64(k ^ (uint64_t(purpose) << 32) ^ 0x8cb92ba72f3d8dd7ULL);
    return Mix64(k ^ (index + 0xd1342543de82ef95ULL));
}

// The values of one stream, read dimension by dimension. Copyable and cheap; holds no
// state beyond the key and the next dimension.
class Sampler {
  public:
    explicit Sampler(uint64_t key) : key_(key) {}

    // The d-th value of the stream as 64 random bits.
    uint64_t Bits(uint64_t dimension) const {
        return Mix64(key_ + (dimension + 1) * 0x9e3779b97f4a7c15ULL);
    }
    // A float uniform in [0, 1): the top 24 bits, so 1.0 is never returned.
    float Get1D() { return float(Bits(dimension_++) >> 40) * 0x1.0p-24f; }
    double Get1Dd() { return double(Bits(dimension_++) >> 11) * 0x1.0p-53; }
    uint64_t dimension() const { return dimension_; }
    uint64_t key() const { return key_; }

  private:
    uint64_t key_;
    uint64_t dimension_ = 0;
};

}  // namespace lumenfarm
