// Image files: linear-RGB OpenEXR (the product), a tone-mapped sRGB PNG (the preview),
// the texture files scenes use (PNG, JPEG, OpenEXR) read into one in-memory layout, and
// Radiance RGBE (.hdr) environment maps.
// The only file that includes OpenEXR, libpng's reader and libjpeg (STYLE.md rule 7); the
// PNG it writes comes from core/png_writer.h (lumenfarm::png), which the live preview
// shares.
//
// ReadImage keeps what the file stores and decides nothing about colour: integer samples
// become code * (1 / max) in float (max = 255 or 65535; the float product, as Mitsuba 3
// normalises them), still sRGB-encoded; `srgb` says so (every 8- and 16-bit PNG and JPEG:
// like Mitsuba 3, no gAMA/iCCP/sRGB chunk is consulted). EXR samples are linear, half or
// float as stored. Layout rules follow Mitsuba 3's Bitmap reader:
//   - PNG: gray, gray+alpha, RGB, RGBA at 8 or 16 bits; 1/2/4-bit gray is expanded to
//     8 bits, a palette to RGB, a tRNS chunk to an alpha channel; interlaced files are
//     de-interlaced.
//   - JPEG: 1 (gray) or 3 (RGB, libjpeg's default YCbCr conversion and upsampling)
//     components; CMYK/YCCK files are an error, so is a truncated file.
//   - EXR: channels R, G, B (+ A) or Y (+ A) of the data window; any other set is an
//     error.
// The file type comes from its first bytes, not its name.
// Checked: for every scene texture (JPEG, PNG, EXR) and synthetic files of each layout,
// the pixels equal those of Mitsuba 3.9.1's Bitmap reader exactly (Debian's
// libjpeg-turbo 2.1.5 and Mitsuba's bundled decoder agree on all of them).
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace lumenfarm {

struct ImageRGB {
    int width = 0, height = 0;
    std::vector<float> rgb;  // interleaved, row-major, top row first
};

class ImageError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

// How the file stored its samples.
enum class SampleFormat { kUInt8, kUInt16, kHalf, kFloat };

struct Image {
    int width = 0, height = 0;
    int channels = 0;           // 1 gray, 2 gray+alpha, 3 RGB, 4 RGBA
    std::vector<float> pixels;  // interleaved, row-major, top row first
    SampleFormat format = SampleFormat::kFloat;
    bool srgb = false;  // integer samples that are sRGB-encoded (PNG, JPEG)
};

// The largest image ReadImage, ReadEXR and ReadRGBE decode, checked against the file's
// header before any pixel memory is allocated: 32768 pixels per side and 2^28 pixels in
// all (1 GiB of 8-bit RGBA, 4 GiB as float RGBA).
inline constexpr int64_t kMaxImageSide = 32768;
inline constexpr int64_t kMaxImagePixels = int64_t(1) << 28;

// Reads a PNG, JPEG or OpenEXR file as described above. Throws ImageError naming the file
// for a missing, unreadable or non-regular file, corrupt data, unsupported layouts, a
// size beyond the limits above, and memory that cannot be allocated.
Image ReadImage(const std::string& path);

// Writes 32-bit float R, G, B channels (no alpha). Throws ImageError naming the file.
// kZip (OpenEXR's default, lossless) for images that are kept; kNone (about 8x faster
// to write, the same size for noisy images) for snapshots written during a render.
enum class ExrCompression { kZip, kNone };
void WriteEXR(const std::string& path, const ImageRGB& image,
              ExrCompression compression = ExrCompression::kZip);
// Reads the R, G, B channels of an EXR's data window (missing channels are an error).
ImageRGB ReadEXR(const std::string& path);
// Reads a Radiance RGBE (.hdr) file as Mitsuba 3 does (image_io.cpp): header "#?...",
// FORMAT=32-bit_rle_rgbe, resolution "-Y H +X W", flat or new-style RLE scanlines; texel
// = mantissa * 2^(e - 136), 0 where e = 0. The size limits above apply. Throws ImageError
// naming the file (missing, non-regular, truncated, corrupt, other formats).
ImageRGB ReadRGBE(const std::string& path);
// An environment map's file: RGBE if it starts with "#?", else OpenEXR (ReadEXR).
ImageRGB ReadLinearRGB(const std::string& path);
// 8-bit sRGB PNG of exposure-scaled, clamped linear values.
void WritePNG(const std::string& path, const ImageRGB& image, float exposure = 1.0f);

}  // namespace lumenfarm
