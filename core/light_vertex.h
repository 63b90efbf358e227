// Compact light vertices for bidirectional path tracing and vertex merging (core/vcm.h):
// 32 bytes each, half a cache line.
//
//   bytes  0-11  p        the hit point, exact (merging's distance test, connections'
//                         end point)
//   bytes 12-15  prim     scene-wide primitive index (PrimitiveTable): the shape (so the
//                         material) and the triangle, from which the geometric normal,
//                         the shading normal, the texture coordinates and the point's
//                         error bound are recomputed exactly as the ray query made them
//   bytes 16-19  wo       direction towards the previous vertex, octahedral 2 x 16 bits
//                         (angular error below 1e-4 rad)
//   bytes 20-31  96 bits: throughput, 40 bits (RGB with a shared 7-bit exponent and
//                         11-bit mantissas, rounded stochastically with a dither hashed
//                         from the vertex: unbiased, each channel within 2^-10 of the
//                         largest); dVCM and dVC (or dVM), 20 bits each (8-bit exponent
//                         and 12-bit mantissa of a positive float: relative error below
//                         2^-13, so MIS weights stay within 1.3e-4 of their exact value);
//                         the path length, 16 bits (max_depth is at most 65535).
//
// The merge weight only needs dVM, which in VCM equals dVC / eta_VCM along every light
// sub-path (both start so [VCM (33)] and every update scales or offsets them alike
// [VCM (35)-(36)]), so one 20-bit slot holds dVC (BPT, VCM) or dVM (BPM, which connects
// nothing).
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "core/math.h"
#include "core/shape.h"

namespace lumenfarm {

uint32_t EncodeOct(const Vec3& unit);
inline Vec3 DecodeOct(uint32_t code);

// Quantised values (exposed for the tests).
// 40 bits; c >= 0 and finite. dither: three 21-bit rounding offsets (see the .cpp).
constexpr uint64_t kRoundNearest =
    (uint64_t(1) << 20) * (1 + (uint64_t(1) << 21) + (uint64_t(1) << 42));
uint64_t EncodeSharedExpRGB(const Color& c, uint64_t dither = kRoundNearest);
inline Color DecodeSharedExpRGB(uint64_t code);
uint32_t EncodeMis20(double v);  // v >= 0; saturates at 1e30
inline float DecodeMis20(uint32_t code);

struct LightVertex {
    Vec3 p;
    uint32_t prim;
    uint32_t wo_oct;
    uint32_t hi;  // dVC's top 16 bits | length << 16
    uint64_t lo;  // beta (40 bits) | dVCM << 40 (20 bits) | dVC's low 4 bits << 60

    static LightVertex Make(const Vec3& p, uint32_t prim, const Vec3& wo,
                            const Color& beta, double dVCM, double dVC_or_dVM,
                            int length);
    Color beta() const { return DecodeSharedExpRGB(lo & ((uint64_t(1) << 40) - 1)); }
    float dVCM() const { return DecodeMis20(uint32_t(lo >> 40) & 0xfffffu); }
    float dVC_or_dVM() const {
        return DecodeMis20(uint32_t(lo >> 60) | ((hi & 0xffffu) << 4));
    }
    int length() const { return int(hi >> 16); }
    Vec3 wo() const { return DecodeOct(wo_oct); }
};
static_assert(sizeof(LightVertex) == 32, "light vertices are 32 bytes");

// Merging's copy of a light vertex (VertexCM's photon map, in the grid's slot order):
// what merging reads of a vertex within range, 28 bytes; its position is in an array of
// its own (the range test reads only those, densely). The primitive number gives way to
// what merging needed it for, the survival probability of the vertex's material (where
// looking the shape up per merged candidate was a binary search), and the direction is
// decoded once here rather than once per merge (a vertex is merged about a dozen times an
// iteration): both exactly as merging computed them from the LightVertex.
struct MergeVertex {
    Vec3 wo;         // LightVertex::wo()
    float cont;      // the vertex's Russian roulette survival probability
    uint32_t hi;     // as LightVertex's
    uint32_t lo[2];  // LightVertex's lo, low word first (4-byte aligned: 28 bytes)

    static MergeVertex Of(const LightVertex& v, float cont) {
        return {v.wo(), cont, v.hi, {uint32_t(v.lo), uint32_t(v.lo >> 32)}};
    }
    uint64_t lo64() const { return uint64_t(lo[0]) | uint64_t(lo[1]) << 32; }
    Color beta() const { return DecodeSharedExpRGB(lo64() & ((uint64_t(1) << 40) - 1)); }
    float dVCM() const { return DecodeMis20(uint32_t(lo[1] >> 8) & 0xfffffu); }
    float dVC_or_dVM() const {
        return DecodeMis20((lo[1] >> 28) | ((hi & 0xffffu) << 4));
    }
    int length() const { return int(hi >> 16); }
};
static_assert(sizeof(MergeVertex) == 28, "merge vertices are 28 bytes");

// ---- The decoders, inline: connections and merging call them per vertex visited. ----

namespace light_vertex_detail {
constexpr int kMantissaBits = 11;
constexpr int kExpBias = 64;  // stored exponent e: the largest channel is below 2^(e-64)
inline float SignNotZero(float v) { return v >= 0 ? 1.0f : -1.0f; }
inline float DequantiseSnorm16(uint32_t q) {
    return float(int16_t(uint16_t(q))) / 32767.0f;
}
inline float BitsFloat(uint32_t b) {
    float f;
    std::memcpy(&f, &b, 4);
    return f;
}
}  // namespace light_vertex_detail

inline Vec3 DecodeOct(uint32_t code) {
    using namespace light_vertex_detail;
    float x = DequantiseSnorm16(code & 0xffffu), y = DequantiseSnorm16(code >> 16);
    const float z = 1 - std::fabs(x) - std::fabs(y);
    if (z < 0) {
        const float ox = x;
        x = (1 - std::fabs(y)) * SignNotZero(ox);
        y = (1 - std::fabs(ox)) * SignNotZero(y);
    }
    return Normalize(Vec3(x, y, z));
}

// 2^(E - 11) times each channel's 11-bit mantissa (the encoder is in the .cpp).
inline Color DecodeSharedExpRGB(uint64_t code) {
    using namespace light_vertex_detail;
    const int e = int(code & 0x7f);
    if (e == 0) return Color(0.0f);
    // 2^(E - 11), built from its exponent bits (E - 11 + 127 is in [53, 179]).
    const float scale = BitsFloat(uint32_t(e - kExpBias - kMantissaBits + 127) << 23);
    const uint32_t mask = (1u << kMantissaBits) - 1;
    return Color(float(uint32_t(code >> 7) & mask) * scale,
                 float(uint32_t(code >> (7 + kMantissaBits)) & mask) * scale,
                 float(uint32_t(code >> (7 + 2 * kMantissaBits)) & mask) * scale);
}

inline float DecodeMis20(uint32_t code) {
    return light_vertex_detail::BitsFloat(code << 11);
}

// Numbers every primitive of a scene (mesh triangles, spheres) in shape order, and
// finds a number's shape again in constant time for scenes of large meshes (a table of
// the shape at every 4096th number, then a binary search among the shapes that start
// within that block).
class PrimitiveTable {
  public:
    explicit PrimitiveTable(const std::vector<Shape>& shapes);
    uint32_t Index(int shape, uint32_t prim) const {
        return first_[size_t(shape)] + prim;
    }
    int ShapeOf(uint32_t index) const;
    uint32_t First(int shape) const { return first_[size_t(shape)]; }

  private:
    static constexpr int kBlockBits = 12;
    std::vector<uint32_t> first_;        // first index of each shape, then the total
    std::vector<uint32_t> block_shape_;  // shape holding index b << kBlockBits
};

// The surface at a stored vertex, as Accel::Intersect described it.
struct VertexSurface {
    int shape;
    Vec3 ng, ns;
    Vec2 uv;
    Vec3 p_error;
};
VertexSurface RestoreSurface(const std::vector<Shape>& shapes,
                             const PrimitiveTable& table, const LightVertex& v);

}  // namespace lumenfarm
