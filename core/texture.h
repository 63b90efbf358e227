// Bitmap textures: Mitsuba 3.9.1's `bitmap` texture (scalar_rgb variant) on PNG, JPEG
// and OpenEXR files, so that a material's reflectance or a mask's opacity read from an
// image is the value Mitsuba would use at the same uv.
//
// What Mitsuba does, and so what this does:
//   - Channels. Gray and gray+alpha files become a 1-channel texture, RGB and RGBA files
//     a 3-channel one: the alpha channel is DROPPED at load (Mitsuba converts Y[A] to Y
//     and RGB[A] to RGB before building its texture). Nothing in a `bitmap` sees alpha.
//   - Colour. 8- and 16-bit PNG and JPEG samples are sRGB-encoded and are decoded to
//     linear per texel, before any filtering, unless `raw`. (Mitsuba 3.9.1 keeps 8-bit
//     data as uint8 and decodes each fetched texel; 16-bit data is decoded at load and
//     stored as half floats. Both decode before interpolating, so a bilinear lookup
//     blends linear values.) With `raw` a sample is code * (1 / 255) or code *
//     (1 / 65535). EXR data is linear, used as stored (half or float); `raw` changes
//     nothing there.
//   - Lookup (dr::Texture, wrap `repeat`): u runs across columns, v down the rows, v = 0
//     is the file's top row. Texel (i, j) is centred at ((i + 1/2) / W, (j + 1/2) / H).
//       bilinear: x = u W - 1/2, y = v H - 1/2 (one fused multiply-add each),
//                 i = floor(x), j = floor(y); blend texels i, i + 1 and j, j + 1 (indices
//                 wrapped modulo W and H, also for negative uv) with weights fx = x - i,
//                 1 - fx, ...;
//       nearest:  texel (floor(u W), floor(v H)), wrapped.
//   - Eval (Mitsuba's eval): the RGB value; a 1-channel texture gives (v, v, v).
//     EvalScalar (Mitsuba's eval_1, which `mask` uses for opacity): a 1-channel
//     texture's value; for a 3-channel texture the LUMINANCE 0.212671 R + 0.715160 G +
//     0.072169 B of the interpolated RGB, NOT the alpha channel and not the mean. An
//     RGBA PNG used as opacity is therefore opaque wherever its colour is bright,
//     whatever its alpha says.
//   - Images narrower or lower than 2 texels are resampled by Mitsuba (with a warning);
//     we refuse them with an ImageError instead.
//
// Bit-exactness. The lookup arithmetic (operation order, fused multiply-adds, the float
// constant 1 / 255, the luminance's grouping) follows Mitsuba's, so raw 8-bit, raw 16-bit
// and EXR textures give Mitsuba's values bit for bit. The one deliberate difference is
// the sRGB curve: Mitsuba evaluates a rational approximation of it in float; we use the
// exact IEC 61966-2-1 curve (in double, rounded to float). That moves 8-bit texel values
// by at most 4.2e-7 (2.4e-6 relative; bilinear lookups by at most 5.4e-7), and for 16-bit
// data changes 45 of the 65536 codes by one half-float step (rounding to half lands on
// the other side).
//
// Verified against Mitsuba 3.9.1 itself: mi.load_dict({'type': 'bitmap', ...}) evaluated
// with eval and eval_1 at ~3000 uv per file, inside and outside [0, 1], raw or not, both
// filters, on all scene textures and on synthetic PNG/JPEG/EXR files of every layout
// core/image_io.h reads; with Mitsuba's own 256 sRGB values swapped in, every lookup
// matched bit for bit. tests/core/test_texture.cpp checks the semantics independently.
//
// Storage is lean and exact: 8-bit data stays one byte per channel and goes through a
// 256-entry table of decoded values; 16-bit and half data are stored as half floats,
// float EXRs as floats. A TextureCache loads each file once for all materials that use
// it. Lookups are const and thread-safe.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include "core/math.h"

namespace lumenfarm {

struct Image;  // core/image_io.h

enum class TextureFilter { kBilinear, kNearest };

// "bilinear" / "nearest" (Mitsuba's filter_type names); nullopt for anything else.
std::optional<TextureFilter> TextureFilterFromName(std::string_view name);

// The texels of one file, as the lookups read them (shared by textures of the same file).
struct TexelGrid {
    enum class Storage { kUInt8, kHalf, kFloat };
    int width = 0, height = 0;
    int channels = 0;  // 1 or 3
    Storage storage = Storage::kUInt8;
    bool srgb = false;           // kUInt8 codes are sRGB-encoded
    bool raw_dependent = false;  // values were decoded at load (16-bit sRGB data)
    std::vector<uint8_t> u8;     // kUInt8: codes
    std::vector<uint16_t> f16;   // kHalf: IEEE binary16 bit patterns
    std::vector<float> f32;      // kFloat
    size_t MemoryBytes() const {
        return u8.capacity() + 2 * f16.capacity() + 4 * f32.capacity() + sizeof(*this);
    }
};

// A texel value outside a range: texel (x, y) of the file (y = 0 the top row), channel
// 0..2 (R, G, B; 0 for gray).
struct TexelLocation {
    int x = 0, y = 0, channel = 0;
    float value = 0;
};
// The first texel (row by row) with a channel that is NaN, infinite or outside [lo, hi],
// as stored (8-bit codes count as code / 255); nullopt if there is none.
std::optional<TexelLocation> FirstTexelOutside(const TexelGrid& grid, float lo, float hi);

class Texture {
  public:
    // `name` (the file) appears in errors. Throws ImageError for images under 2x2 texels
    // or with an unsupported channel count.
    Texture(const Image& image, bool raw, TextureFilter filter, const std::string& name);
    // Shares the texels of another texture of the same file (see TextureCache).
    Texture(std::shared_ptr<const TexelGrid> grid, bool raw, TextureFilter filter);

    Color Eval(Vec2 uv) const;
    float EvalScalar(Vec2 uv) const;
    // Asks the cache for the texels a lookup at uv reads (their rows), so that a caller
    // that knows its next lookups (a stream of hits) overlaps their misses. No effect on
    // any value.
    void Prefetch(Vec2 uv) const;

    int width() const { return grid_->width; }
    int height() const { return grid_->height; }
    int channels() const { return grid_->channels; }
    bool raw() const { return raw_; }
    TextureFilter filter() const { return filter_; }
    const std::shared_ptr<const TexelGrid>& grid() const { return grid_; }

  private:
    template <int C>
    void Lookup(Vec2 uv, float* out) const;
    template <int C, class Fetch>
    void Interpolate(Vec2 uv, const Fetch& fetch, float* out) const;

    std::shared_ptr<const TexelGrid> grid_;
    bool raw_;
    TextureFilter filter_;
    const float* lut_;  // kUInt8: code -> value (sRGB-decoded unless raw), 256 entries
};

// Loads each (file, raw, filter) once; textures of one file share its texels where the
// stored values do not depend on `raw` (8-bit and EXR data). Thread-safe.
class TextureCache {
  public:
    // `resolved_path` is the file to read (resolving against scene folders is the
    // caller's job).
    // Throws ImageError naming the file.
    std::shared_ptr<const Texture> Get(const std::string& resolved_path, bool raw,
                                       TextureFilter filter);
    // Distinct texel grids held, and their bytes.
    size_t GridCount() const;
    size_t MemoryBytes() const;

  private:
    mutable std::mutex mutex_;
    // (canonical path, raw) -> texels; (canonical path, raw, filter) -> texture.
    std::map<std::pair<std::string, bool>, std::shared_ptr<const TexelGrid>> grids_;
    std::map<std::tuple<std::string, bool, TextureFilter>, std::shared_ptr<const Texture>>
        textures_;
};

}  // namespace lumenfarm
