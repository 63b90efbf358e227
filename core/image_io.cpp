#include "core/image_io.h"

#include <png.h>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

namespace lumenfarm {

void WriteEXR(const std::string& path, const ImageRGB& image) {
    try {
        Imf::Header header(image.width, image.height);
        const char* names[3] = {"R", "G", "B"};
        Imf::FrameBuffer fb;
        const size_t xs = 3 * sizeof(float), ys = xs * size_t(image.width);
        for (int c = 0; c < 3; ++c) {
            header.channels().insert(names[c], Imf::Channel(Imf::FLOAT));
            fb.insert(names[c], Imf::Slice(Imf::FLOAT,
                                           (char*)(const_cast<float*>(image.rgb.data()) + c),
                                           xs, ys));
        }
        Imf::OutputFile file(path.c_str(), header);
        file.setFrameBuffer(fb);
        file.writePixels(image.height);
    } catch (const std::exception& e) {
        throw ImageError(path + ": cannot write EXR: " + e.what());
    }
}

ImageRGB ReadEXR(const std::string& path) {
    try {
        Imf::InputFile file(path.c_str());
        const Imath::Box2i dw = file.header().dataWindow();
        ImageRGB img;
        img.width = dw.max.x - dw.min.x + 1;
        img.height = dw.max.y - dw.min.y + 1;
        img.rgb.assign(3 * size_t(img.width) * size_t(img.height), 0.0f);
        const char* names[3] = {"R", "G", "B"};
        Imf::FrameBuffer fb;
        const size_t xs = 3 * sizeof(float), ys = xs * size_t(img.width);
        for (int c = 0; c < 3; ++c) {
            if (!file.header().channels().findChannel(names[c]))
                throw ImageError(path + ": EXR has no channel " + names[c]);
            // Slices are addressed relative to the data window's origin.
            char* base = (char*)(img.rgb.data() + c) - dw.min.x * xs - dw.min.y * ys;
            fb.insert(names[c], Imf::Slice(Imf::FLOAT, base, xs, ys));
        }
        file.setFrameBuffer(fb);
        file.readPixels(dw.min.y, dw.max.y);
        return img;
    } catch (const ImageError&) {
        throw;
    } catch (const std::exception& e) {
        throw ImageError(path + ": cannot read EXR: " + e.what());
    }
}

namespace {
unsigned char ToSRGB8(float v) {
    if (!(v > 0)) return 0;  // also maps NaN to black in the preview
    v = std::clamp(v, 0.0f, 1.0f);
    const float s = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1 / 2.4f) - 0.055f;
    return (unsigned char)std::lround(s * 255.0f);
}
}  // namespace

// libpng reports errors by longjmp, so this frame holds only plain data (no destructors).
static bool WritePNGRows(FILE* fp, int width, int height, const unsigned char* pixels) {
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    if (!png) return false;
    png_infop info = png_create_info_struct(png);
    if (!info || setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        return false;
    }
    png_init_io(png, fp);
    png_set_IHDR(png, info, png_uint_32(width), png_uint_32(height), 8, PNG_COLOR_TYPE_RGB,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (int y = 0; y < height; ++y)
        png_write_row(png, pixels + 3 * size_t(y) * size_t(width));
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    return true;
}

void WritePNG(const std::string& path, const ImageRGB& image, float exposure) {
    std::vector<unsigned char> pixels(image.rgb.size());
    for (size_t i = 0; i < pixels.size(); ++i) pixels[i] = ToSRGB8(image.rgb[i] * exposure);
    std::unique_ptr<FILE, int (*)(FILE*)> fp(std::fopen(path.c_str(), "wb"), &std::fclose);
    if (!fp) throw ImageError(path + ": cannot open for writing");
    if (!WritePNGRows(fp.get(), image.width, image.height, pixels.data()))
        throw ImageError(path + ": cannot write PNG");
}

}  // namespace lumenfarm
