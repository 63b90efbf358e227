#include "core/png_writer.h"

#include <png.h>

#include <algorithm>
#include <cmath>
#include <new>

namespace lumenfarm {

unsigned char ToSRGB8(float v) {
    if (!(v > 0)) return 0;  // also maps NaN to black in the preview
    v = std::clamp(v, 0.0f, 1.0f);
    const float s =
        v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1 / 2.4f) - 0.055f;
    return (unsigned char)std::lround(s * 255.0f);
}

std::vector<unsigned char> ToneMapSRGB8(const std::vector<float>& rgb, float exposure) {
    std::vector<unsigned char> pixels(rgb.size());
    for (size_t i = 0; i < pixels.size(); ++i) pixels[i] = ToSRGB8(rgb[i] * exposure);
    return pixels;
}

namespace {

// Where libpng's output goes. An allocation failure may not unwind through libpng's C
// frames: it is noted, and the rest of the output is ignored.
struct Sink {
    std::string* out;
    bool failed = false;
};

void AppendBytes(png_structp png, png_bytep data, png_size_t length) {
    auto* sink = static_cast<Sink*>(png_get_io_ptr(png));
    if (sink->failed) return;
    try {
        sink->out->append(reinterpret_cast<const char*>(data), length);
    } catch (const std::bad_alloc&) {
        sink->failed = true;
    }
}

void NoFlush(png_structp) {}

// libpng reports errors by longjmp, so this frame holds only plain data (no
// destructors): the sink's string lives in the caller.
bool WriteRows(int width, int height, const unsigned char* pixels, Sink* sink) {
    png_structp png =
        png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    if (!png) return false;
    png_infop info = png_create_info_struct(png);
    if (!info || setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        return false;
    }
    png_set_write_fn(png, sink, &AppendBytes, &NoFlush);
    png_set_IHDR(png, info, png_uint_32(width), png_uint_32(height), 8,
                 PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
                 PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (int y = 0; y < height; ++y)
        png_write_row(png, pixels + 3 * size_t(y) * size_t(width));
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    return true;
}

}  // namespace

bool EncodePNG(int width, int height, const unsigned char* pixels, std::string& out) {
    out.clear();
    Sink sink{&out};
    const bool ok = width > 0 && height > 0 && WriteRows(width, height, pixels, &sink) &&
                    !sink.failed;
    if (!ok) out.clear();
    return ok;
}

}  // namespace lumenfarm
