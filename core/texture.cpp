#include "core/texture.h"

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <set>

#include "core/image_io.h"

namespace lumenfarm {

namespace {

// Mitsuba's scalar_rgb build evaluates dr::fmadd as a fused multiply-add (checked: the
// bilinear values agree bit for bit only with fused arithmetic), so we fuse explicitly;
// the compiler never contracts a * b + c on its own here (ISO C++ mode, no -mfma).
inline float Madd(float a, float b, float c) { return std::fma(a, b, c); }

// Without -mfma, std::fma is a libm call. On x86-64 the two entry points below are also
// compiled for FMA hardware, with everything they call inlined, and the loader picks that
// copy where the CPU has FMA (about 30% faster lookups). A fused multiply-add is exactly
// rounded either way, so both copies return the same bits.
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define LUMENFARM_FMA_CLONES __attribute__((target_clones("fma", "default"), flatten))
#else
#define LUMENFARM_FMA_CLONES
#endif

// IEC 61966-2-1 sRGB decoding, exact in double.
double SrgbToLinear(double c) {
    return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}

// IEEE binary16 <-> binary32, rounding to nearest even (as Mitsuba's half conversion).
uint16_t FloatToHalf(float f) {
    uint32_t b;
    std::memcpy(&b, &f, 4);
    const uint16_t sign = uint16_t((b >> 16) & 0x8000u);
    const uint32_t a = b & 0x7fffffffu;
    if (a >= 0x7f800000u)
        return uint16_t(sign | 0x7c00u | (a > 0x7f800000u ? 0x200u : 0u));
    if (a >= 0x477ff000u) return uint16_t(sign | 0x7c00u);  // >= 65520 rounds to infinity
    if (a < 0x38800000u) {  // below 2^-14: a multiple of 2^-24 (or zero)
        float m;
        std::memcpy(&m, &a, 4);
        return uint16_t(sign |
                        uint16_t(std::nearbyint(m * 16777216.0f)));  // exact scaling
    }
    const uint32_t h = a - 0x38000000u;  // rebias the exponent from 127 to 15
    uint32_t r = h >> 13;
    const uint32_t rest = h & 0x1fffu;
    if (rest > 0x1000u || (rest == 0x1000u && (r & 1u)))
        ++r;  // a carry bumps the exponent
    return uint16_t(sign | r);
}

inline float HalfToFloat(uint16_t h) {
    const uint32_t sign = uint32_t(h & 0x8000u) << 16;
    const uint32_t exp = (h >> 10) & 0x1fu, mant = h & 0x3ffu;
    if (exp == 0) {
        const float v = float(mant) * 5.9604644775390625e-8f;  // 2^-24
        return sign ? -v : v;
    }
    const uint32_t bits =
        sign | (exp == 31 ? 0x7f800000u : (exp + 112u) << 23) | (mant << 13);
    float f;
    std::memcpy(&f, &bits, 4);
    return f;
}

// floor() as an int. uv so large (or NaN) that it leaves +-2^30 texels has no meaningful
// texel (Mitsuba's float-to-int conversion is undefined there); it reads texel 0.
inline int FloorToInt(float x) {
    assert(std::isfinite(x));
    if (!(x > -1073741824.0f && x < 1073741824.0f)) return 0;
    return int(std::floor(x));
}

// Repeat wrap: i modulo n in [0, n), also for negative i.
inline int Wrap(int i, int n) {
    const int m = i % n;
    return m < 0 ? m + n : m;
}

// Mitsuba's luminance(), R 0.212671 + G 0.715160 + B 0.072169, as its build contracts it
// into fused multiply-adds (the only grouping that matched it bit for bit).
inline float MitsubaLuminance(const float* c) {
    return Madd(c[2], 0.072169f, Madd(c[0], 0.212671f, c[1] * 0.715160f));
}

// 8-bit code -> texel value: the sRGB curve, or code * (1 / 255) in float (Mitsuba's
// normalisation) for raw and linear data. Shared by all textures.
const float* DecodeTable(bool srgb) {
    static const auto tables = [] {
        std::array<std::array<float, 256>, 2> t{};
        for (int code = 0; code < 256; ++code) {
            t[0][size_t(code)] = float(code) * (1.0f / 255.0f);
            t[1][size_t(code)] = float(SrgbToLinear(double(code) / 255.0));
        }
        return t;
    }();
    return tables[srgb ? 1 : 0].data();
}

std::shared_ptr<const TexelGrid> MakeGrid(const Image& image, bool raw,
                                          const std::string& name) {
    if (image.channels < 1 || image.channels > 4)
        throw ImageError(name + ": texture with " + std::to_string(image.channels) +
                         " channels (expected 1 to 4)");
    if (image.width < 2 || image.height < 2)
        throw ImageError(name + ": texture of " + std::to_string(image.width) + "x" +
                         std::to_string(image.height) +
                         " texels; at least 2x2 are needed (Mitsuba would resample it)");
    const size_t n = size_t(image.width) * size_t(image.height);
    if (image.pixels.size() != n * size_t(image.channels))
        throw ImageError(name + ": texture pixel count does not match its size");

    auto grid = std::make_shared<TexelGrid>();
    grid->width = image.width;
    grid->height = image.height;
    grid->channels = image.channels <= 2 ? 1 : 3;  // alpha is dropped, as Mitsuba does
    const size_t in_c = size_t(image.channels), out_c = size_t(grid->channels);
    auto each = [&](auto&& store) {
        for (size_t p = 0; p < n; ++p)
            for (size_t c = 0; c < out_c; ++c)
                store(p * out_c + c, image.pixels[p * in_c + c]);
    };
    switch (image.format) {
        case SampleFormat::kUInt8:
            // Codes are kept; the lookup table decodes them (code = 255 * value exactly).
            grid->storage = TexelGrid::Storage::kUInt8;
            grid->srgb = image.srgb;
            grid->u8.resize(n * out_c);
            each([&](size_t i, float v) {
                grid->u8[i] = uint8_t(std::clamp(std::lround(v * 255.0f), 0L, 255L));
            });
            break;
        case SampleFormat::kUInt16:
            // Mitsuba decodes 16-bit data at load and stores half floats.
            grid->storage = TexelGrid::Storage::kHalf;
            grid->raw_dependent = image.srgb;
            grid->f16.resize(n * out_c);
            each([&](size_t i, float v) {
                if (image.srgb && !raw)
                    v = float(SrgbToLinear(
                        double(std::clamp(std::lround(v * 65535.0f), 0L, 65535L)) /
                        65535.0));
                grid->f16[i] = FloatToHalf(v);
            });
            break;
        case SampleFormat::kHalf:
            grid->storage = TexelGrid::Storage::kHalf;
            grid->f16.resize(n * out_c);
            each([&](size_t i, float v) { grid->f16[i] = FloatToHalf(v); });  // exact
            break;
        case SampleFormat::kFloat:
            grid->storage = TexelGrid::Storage::kFloat;
            grid->f32.resize(n * out_c);
            each([&](size_t i, float v) { grid->f32[i] = v; });
            break;
    }
    return grid;
}

}  // namespace

std::optional<TexelLocation> FirstTexelOutside(const TexelGrid& grid, float lo,
                                               float hi) {
    const size_t n = size_t(grid.width) * size_t(grid.height) * size_t(grid.channels);
    for (size_t i = 0; i < n; ++i) {
        float v = 0;
        switch (grid.storage) {
            case TexelGrid::Storage::kUInt8:
                v = float(grid.u8[i]) * (1.0f / 255.0f);
                break;
            case TexelGrid::Storage::kHalf:
                v = HalfToFloat(grid.f16[i]);
                break;
            case TexelGrid::Storage::kFloat:
                v = grid.f32[i];
                break;
        }
        if (!(v >= lo && v <= hi)) {  // also NaN
            const size_t texel = i / size_t(grid.channels), w = size_t(grid.width);
            return TexelLocation{int(texel % w), int(texel / w),
                                 int(i % size_t(grid.channels)), v};
        }
    }
    return std::nullopt;
}

std::optional<TextureFilter> TextureFilterFromName(std::string_view name) {
    if (name == "bilinear") return TextureFilter::kBilinear;
    if (name == "nearest") return TextureFilter::kNearest;
    return std::nullopt;
}

Texture::Texture(const Image& image, bool raw, TextureFilter filter,
                 const std::string& name)
    : Texture(MakeGrid(image, raw, name), raw, filter) {}

Texture::Texture(std::shared_ptr<const TexelGrid> grid, bool raw, TextureFilter filter)
    : grid_(std::move(grid)), raw_(raw), filter_(filter) {
    assert(grid_ && grid_->width >= 2 && grid_->height >= 2);
    lut_ = grid_->srgb && !raw ? DecodeTable(true) : DecodeTable(false);
}

// dr::Texture's lookup (drjit/texture_impl.h, tex_eval): weights from one fused
// multiply-add per axis, corners visited (i, j), (i+1, j), (i, j+1), (i+1, j+1), each
// added with a fused multiply-add onto a zero start.
template <int C, class Fetch>
void Texture::Interpolate(Vec2 uv, const Fetch& fetch, float* out) const {
    const int W = grid_->width, H = grid_->height;
    if (filter_ == TextureFilter::kNearest) {
        const int i = Wrap(FloorToInt(uv.x * float(W)), W);
        const int j = Wrap(FloorToInt(uv.y * float(H)), H);
        fetch(size_t(j) * size_t(W) + size_t(i), out);
        return;
    }
    const float x = Madd(uv.x, float(W), -0.5f), y = Madd(uv.y, float(H), -0.5f);
    const int i = FloorToInt(x), j = FloorToInt(y);
    const float fx1 = x - float(i), fx0 = 1.0f - fx1;
    const float fy1 = y - float(j), fy0 = 1.0f - fy1;
    const size_t i0 = size_t(Wrap(i, W)), i1 = size_t(Wrap(i + 1, W));
    const size_t r0 = size_t(Wrap(j, H)) * size_t(W),
                 r1 = size_t(Wrap(j + 1, H)) * size_t(W);
    const size_t idx[4] = {r0 + i0, r0 + i1, r1 + i0, r1 + i1};
    const float w[4] = {fx0 * fy0, fx1 * fy0, fx0 * fy1, fx1 * fy1};
    // Unrolled (GCC's -O2 keeps these short loops, and the fused chains of the channels
    // then wait on each other through the stack); the order of the additions is kept.
    for (int c = 0; c < C; ++c) out[c] = 0.0f;
#pragma GCC unroll 4
    for (int k = 0; k < 4; ++k) {
        float t[C];
        fetch(idx[k], t);
#pragma GCC unroll 3
        for (int c = 0; c < C; ++c) out[c] = Madd(t[c], w[k], out[c]);
    }
}

template <int C>
void Texture::Lookup(Vec2 uv, float* out) const {
    const TexelGrid& g = *grid_;
    switch (g.storage) {
        case TexelGrid::Storage::kUInt8:
            Interpolate<C>(
                uv,
                [&](size_t p, float* t) {
                    const uint8_t* s = &g.u8[p * C];
#pragma GCC unroll 3
                    for (int c = 0; c < C; ++c) t[c] = lut_[s[c]];
                },
                out);
            break;
        case TexelGrid::Storage::kHalf:
            Interpolate<C>(
                uv,
                [&](size_t p, float* t) {
                    const uint16_t* s = &g.f16[p * C];
#pragma GCC unroll 3
                    for (int c = 0; c < C; ++c) t[c] = HalfToFloat(s[c]);
                },
                out);
            break;
        case TexelGrid::Storage::kFloat:
            Interpolate<C>(
                uv,
                [&](size_t p, float* t) {
                    const float* s = &g.f32[p * C];
                    for (int c = 0; c < C; ++c) t[c] = s[c];
                },
                out);
            break;
    }
}

void Texture::Prefetch(Vec2 uv) const {
    const TexelGrid& g = *grid_;
    const int W = g.width, H = g.height;
    // The rows Interpolate reads (close enough for nearest: the row below is near).
    if (!(std::isfinite(uv.x) && std::isfinite(uv.y))) return;
    const int i = Wrap(FloorToInt(Madd(uv.x, float(W), -0.5f)), W);
    const int j = Wrap(FloorToInt(Madd(uv.y, float(H), -0.5f)), H);
    const size_t texel[2] = {size_t(j) * size_t(W) + size_t(i),
                             size_t(j + 1 < H ? j + 1 : 0) * size_t(W) + size_t(i)};
    const size_t bytes = g.storage == TexelGrid::Storage::kUInt8  ? 1
                         : g.storage == TexelGrid::Storage::kHalf ? 2
                                                                  : 4;
    const char* base = g.storage == TexelGrid::Storage::kUInt8
                           ? reinterpret_cast<const char*>(g.u8.data())
                       : g.storage == TexelGrid::Storage::kHalf
                           ? reinterpret_cast<const char*>(g.f16.data())
                           : reinterpret_cast<const char*>(g.f32.data());
    for (size_t t : texel) __builtin_prefetch(base + t * bytes * size_t(g.channels));
}

LUMENFARM_FMA_CLONES Color Texture::Eval(Vec2 uv) const {
    if (grid_->channels == 1) {
        float v = 0;
        Lookup<1>(uv, &v);
        return Color(v);
    }
    float c[3] = {};
    Lookup<3>(uv, c);
    return {c[0], c[1], c[2]};
}

LUMENFARM_FMA_CLONES float Texture::EvalScalar(Vec2 uv) const {
    if (grid_->channels == 1) {
        float v = 0;
        Lookup<1>(uv, &v);
        return v;
    }
    float c[3] = {};
    Lookup<3>(uv, c);
    return MitsubaLuminance(c);
}

std::shared_ptr<const Texture> TextureCache::Get(const std::string& resolved_path,
                                                 bool raw, TextureFilter filter) {
    std::error_code ec;
    std::string key = std::filesystem::weakly_canonical(resolved_path, ec).string();
    if (ec || key.empty()) key = resolved_path;

    std::lock_guard<std::mutex> lock(mutex_);
    const auto tkey = std::make_tuple(key, raw, filter);
    if (auto it = textures_.find(tkey); it != textures_.end()) return it->second;

    std::shared_ptr<const TexelGrid> grid;
    if (auto it = grids_.find({key, raw}); it != grids_.end()) {
        grid = it->second;
    } else if (auto other = grids_.find({key, !raw});
               other != grids_.end() && !other->second->raw_dependent) {
        grid = other->second;  // 8-bit codes and EXR values do not depend on `raw`
    }
    std::shared_ptr<const Texture> tex;
    if (grid) {
        tex = std::make_shared<const Texture>(grid, raw, filter);
    } else {
        tex = std::make_shared<const Texture>(ReadImage(resolved_path), raw, filter,
                                              resolved_path);
    }
    grids_[{key, raw}] = tex->grid();
    textures_[tkey] = tex;
    return tex;
}

size_t TextureCache::GridCount() const {
    std::lock_guard<std::mutex> lock(mutex_);
    std::set<const TexelGrid*> seen;
    for (const auto& [k, g] : grids_) seen.insert(g.get());
    return seen.size();
}

size_t TextureCache::MemoryBytes() const {
    std::lock_guard<std::mutex> lock(mutex_);
    std::set<const TexelGrid*> seen;
    size_t bytes = 0;
    for (const auto& [k, g] : grids_)
        if (seen.insert(g.get()).second) bytes += g->MemoryBytes();
    return bytes + textures_.size() * sizeof(Texture);
}

}  // namespace lumenfarm
