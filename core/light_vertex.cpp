#include "core/light_vertex.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "core/accel.h"
#include "core/rng.h"

namespace lumenfarm {

// ---------------------------------------------------------------------------------------
// Compact directions
// ---------------------------------------------------------------------------------------

using light_vertex_detail::SignNotZero;

namespace {
inline uint32_t QuantiseSnorm16(float v) {
    const float c = std::clamp(v, -1.0f, 1.0f);
    // Round half away from zero without a libm call.
    return uint32_t(uint16_t(int16_t(int(c * 32767.0f + (c >= 0 ? 0.5f : -0.5f)))));
}
inline double BitsDouble(uint64_t b) {
    double d;
    std::memcpy(&d, &b, 8);
    return d;
}
inline uint32_t FloatBits(float f) {
    uint32_t b;
    std::memcpy(&b, &f, 4);
    return b;
}
}  // namespace

uint32_t EncodeOct(const Vec3& n) {
    const float l1 = std::fabs(n.x) + std::fabs(n.y) + std::fabs(n.z);
    float x = n.x / l1, y = n.y / l1;
    if (n.z < 0) {
        const float ox = x;
        x = (1 - std::fabs(y)) * SignNotZero(ox);
        y = (1 - std::fabs(ox)) * SignNotZero(y);
    }
    return QuantiseSnorm16(x) | (QuantiseSnorm16(y) << 16);
}

// ---------------------------------------------------------------------------------------
// Quantised throughput and MIS quantities
// ---------------------------------------------------------------------------------------

using light_vertex_detail::kExpBias;
using light_vertex_detail::kMantissaBits;

// Channels as multiples m of 2^(E - 11) with E the least power of two above the largest
// channel (so its m is in [1024, 2047]), E in [-63, 63]: smaller colours flush to zero,
// larger ones saturate. m = floor(c 2^(11 - E) + u) with u the dither's 21-bit field for
// the channel, over 2^21: for u uniform, E[m] 2^(E - 11) = c (unbiased, to 2^-21 of a
// step); for u = 1/2 (kRoundNearest), rounding to nearest.
uint64_t EncodeSharedExpRGB(const Color& c, uint64_t dither) {
    const float mx = MaxComponent(c);
    if (!(mx > 0)) return 0;
    // mx = f 2^E with f in [0.5, 1): E from the exponent bits (a subnormal mx flushes).
    int E = int((FloatBits(mx) >> 23) & 0xffu) - 126;
    if (E + kExpBias < 1) return 0;
    E = std::min(E, 127 - kExpBias);  // saturate
    double u[3];
    for (int i = 0; i < 3; ++i)
        u[i] = double((dither >> (21 * i)) & 0x1fffff) * 0x1.0p-21;
    double q[3];
    auto quantise = [&] {
        // 2^(11 - E) from its exponent bits, and floor as a truncation of the
        // non-negative operand capped at 2^13 (a saturated channel's; anything above
        // 2^11 - 1 is treated alike below): ldexp's and floor's values, without calls.
        const double scale = BitsDouble(uint64_t(1023 + kMantissaBits - E) << 52);
        double top = 0;
        for (int i = 0; i < 3; ++i) {
            const double x = double(std::max(c[i], 0.0f)) * scale + u[i];
            q[i] = double(int64_t(std::min(x, 8192.0)));
            top = std::max(top, q[i]);
        }
        return top;
    };
    constexpr double kTop = (1 << kMantissaBits) - 1;
    if (quantise() > kTop && E < 127 - kExpBias) {
        ++E;  // rounding reached 2^11
        quantise();
    }
    uint64_t code = uint64_t(E + kExpBias);
    for (int i = 0; i < 3; ++i)
        code |= uint64_t(std::min(q[i], kTop)) << (7 + kMantissaBits * i);
    return code;
}

// The top 20 bits of the positive float's 31 (exponent and 12 mantissa bits), rounded to
// nearest (a carry into the exponent is the right rounding).
uint32_t EncodeMis20(double v) {
    if (!(v > 0)) return 0;  // also NaN: no weight from a broken quantity
    const float f = float(std::min(v, 1e30));
    return (FloatBits(f) + (1u << 10)) >> 11;
}

LightVertex LightVertex::Make(const Vec3& p, uint32_t prim, const Vec3& wo,
                              const Color& beta, double dVCM, double dVC_or_dVM,
                              int length) {
    LightVertex v;
    v.p = p;
    v.prim = prim;
    v.wo_oct = EncodeOct(wo);
    const uint32_t a = EncodeMis20(dVCM), b = EncodeMis20(dVC_or_dVM);
    // The dither: a hash of the vertex's point and primitive, which is as good as
    // uniform and independent of the throughput's digits, and is a pure function of the
    // path (the image stays one of (scene, settings, seed, iteration)).
    const uint64_t dither = Mix64(uint64_t(FloatBits(p.x)) << 32 ^ FloatBits(p.y) ^
                                  Mix64(uint64_t(FloatBits(p.z)) << 32 ^ prim));
    v.lo =
        EncodeSharedExpRGB(beta, dither) | uint64_t(a) << 40 | uint64_t(b & 0xfu) << 60;
    v.hi = (b >> 4) | uint32_t(length) << 16;
    return v;
}

// ---------------------------------------------------------------------------------------
// Primitive numbers
// ---------------------------------------------------------------------------------------

PrimitiveTable::PrimitiveTable(const std::vector<Shape>& shapes) {
    uint64_t total = 0;
    first_.reserve(shapes.size() + 1);
    for (const Shape& s : shapes) {
        first_.push_back(uint32_t(total));
        total += s.primitive_count();
        if (total >= std::numeric_limits<uint32_t>::max())
            throw std::runtime_error(
                "the scene has more than 2^32 primitives, more than bidirectional "
                "light vertices can number (at " +
                s.name + ")");
    }
    first_.push_back(uint32_t(total));
    const size_t blocks = size_t((total >> kBlockBits) + 1);
    block_shape_.resize(blocks);
    size_t s = 0;
    for (size_t b = 0; b < blocks; ++b) {
        const uint64_t index = uint64_t(b) << kBlockBits;
        while (s + 1 < shapes.size() && first_[s + 1] <= index) ++s;
        block_shape_[b] = uint32_t(s);
    }
}

int PrimitiveTable::ShapeOf(uint32_t index) const {
    const size_t b = size_t(index >> kBlockBits);
    size_t s = block_shape_[b];
    if (first_[s + 1] > index) return int(s);  // a shape covering the block's start
    const size_t last =
        b + 1 < block_shape_.size() ? block_shape_[b + 1] + 1 : first_.size() - 1;
    // The last shape whose first index is at or below `index`.
    const auto it =
        std::upper_bound(first_.begin() + long(s), first_.begin() + long(last), index);
    return int(it - first_.begin()) - 1;
}

// ---------------------------------------------------------------------------------------
// Surfaces
// ---------------------------------------------------------------------------------------

namespace {

// Barycentrics (b1, b2) of a point on the triangle (least squares in double, clamped to
// the triangle).
void Barycentrics(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& p,
                  double& b1, double& b2) {
    double e1[3], e2[3], d[3];
    for (int a = 0; a < 3; ++a) {
        e1[a] = double(p1[a]) - p0[a];
        e2[a] = double(p2[a]) - p0[a];
        d[a] = double(p[a]) - p0[a];
    }
    auto dot = [](const double* x, const double* y) {
        return x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
    };
    const double d00 = dot(e1, e1), d01 = dot(e1, e2), d11 = dot(e2, e2);
    const double d20 = dot(d, e1), d21 = dot(d, e2);
    const double den = d00 * d11 - d01 * d01;
    if (!(den > 0)) {
        b1 = b2 = 1.0 / 3;
        return;
    }
    b1 = std::clamp((d11 * d20 - d01 * d21) / den, 0.0, 1.0);
    b2 = std::clamp((d00 * d21 - d01 * d20) / den, 0.0, 1.0 - b1);
}

}  // namespace

VertexSurface RestoreSurface(const std::vector<Shape>& shapes,
                             const PrimitiveTable& table, const LightVertex& v) {
    VertexSurface out;
    out.shape = table.ShapeOf(v.prim);
    const Shape& s = shapes[size_t(out.shape)];
    out.uv = Vec2(0.0f, 0.0f);
    if (s.kind != Shape::Kind::kMesh) {
        const Vec3 n = Normalize(v.p - s.center);
        out.ng = out.ns = s.flip_normals ? -n : n;
        out.p_error = SphereError(s.center, s.radius);
        return out;
    }
    const uint32_t prim = v.prim - table.First(out.shape);
    Vec3 p0, p1, p2;
    TriangleVertices(s, prim, p0, p1, p2);
    // As Accel builds its per-triangle normal and bound.
    out.ng = Normalize(Cross(p1 - p0, p2 - p0));
    out.p_error = TriangleError(p0, p1, p2);
    out.ns = out.ng;
    if (!s.mesh.has_normals() && !s.mesh.has_uvs()) return out;
    double b1, b2;
    Barycentrics(p0, p1, p2, v.p, b1, b2);
    const float f1 = float(b1), f2 = float(b2), f0 = 1 - f1 - f2;
    const uint32_t* idx = &s.mesh.indices[3 * size_t(prim)];
    if (s.mesh.has_normals()) {
        const Vec3 n = s.mesh.normals[idx[0]] * f0 + s.mesh.normals[idx[1]] * f1 +
                       s.mesh.normals[idx[2]] * f2;
        const float len = Length(n);
        if (len > 0) out.ns = n / len;
    }
    if (s.mesh.has_uvs())
        out.uv =
            s.mesh.uvs[idx[0]] * f0 + s.mesh.uvs[idx[1]] * f1 + s.mesh.uvs[idx[2]] * f2;
    return out;
}

}  // namespace lumenfarm
