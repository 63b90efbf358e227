#include "core/image_io.h"

#include <png.h>

#include "core/png_writer.h"
// jpeglib.h needs FILE and size_t declared before it.
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <jerror.h>
#include <jpeglib.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <csetjmp>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <new>
#include <set>

namespace lumenfarm {

void WriteEXR(const std::string& path, const ImageRGB& image,
              ExrCompression compression) {
    try {
        Imf::Header header(image.width, image.height);
        header.compression() = compression == ExrCompression::kNone
                                   ? Imf::NO_COMPRESSION
                                   : Imf::ZIP_COMPRESSION;
        const char* names[3] = {"R", "G", "B"};
        Imf::FrameBuffer fb;
        const size_t xs = 3 * sizeof(float), ys = xs * size_t(image.width);
        for (int c = 0; c < 3; ++c) {
            header.channels().insert(names[c], Imf::Channel(Imf::FLOAT));
            fb.insert(
                names[c],
                Imf::Slice(Imf::FLOAT, (char*)(const_cast<float*>(image.rgb.data()) + c),
                           xs, ys));
        }
        Imf::OutputFile file(path.c_str(), header);
        file.setFrameBuffer(fb);
        file.writePixels(image.height);
    } catch (const std::exception& e) {
        throw ImageError(path + ": cannot write EXR: " + e.what());
    }
}

namespace {
// Whether width x height is within kMaxImageSide and kMaxImagePixels; if not, says why in
// `message` (a plain buffer: the PNG and JPEG decoders call this between setjmp and
// longjmp).
bool ImageSizeOK(int64_t width, int64_t height, char* message, size_t size) {
    if (width >= 1 && height >= 1 && width <= kMaxImageSide && height <= kMaxImageSide &&
        width * height <= kMaxImagePixels)
        return true;
    std::snprintf(
        message, size,
        "%lldx%lld pixels, more than the limit of %lld per side and %lld in all "
        "(or empty)",
        (long long)width, (long long)height, (long long)kMaxImageSide,
        (long long)kMaxImagePixels);
    return false;
}

// Refuses folders, devices and FIFOs before fopen (which would block on a FIFO).
void CheckRegularFile(const std::string& path) {
    std::error_code ec;
    const auto st = std::filesystem::status(path, ec);
    if (!ec && std::filesystem::exists(st) && !std::filesystem::is_regular_file(st))
        throw ImageError(path + ": not a regular file");
}

// Reads the named channels of an open EXR file's data window as interleaved floats, top
// row first (OpenEXR converts half data).
void ReadEXRChannels(const std::string& path, Imf::InputFile& file,
                     const std::vector<std::string>& names, int& width, int& height,
                     std::vector<float>& out) {
    const Imath::Box2i dw = file.header().dataWindow();
    const int64_t w = int64_t(dw.max.x) - dw.min.x + 1,
                  h = int64_t(dw.max.y) - dw.min.y + 1;
    char problem[200];
    if (!ImageSizeOK(w, h, problem, sizeof problem))
        throw ImageError(path + ": EXR of " + problem);
    width = int(w);
    height = int(h);
    const size_t count = names.size() * size_t(width) * size_t(height);
    try {
        out.assign(count, 0.0f);
    } catch (const std::bad_alloc&) {
        throw ImageError("cannot allocate " + std::to_string(count * sizeof(float)) +
                         " bytes for " + path);
    }
    Imf::FrameBuffer fb;
    const size_t xs = names.size() * sizeof(float), ys = xs * size_t(width);
    for (size_t c = 0; c < names.size(); ++c) {
        // Slices are addressed relative to the data window's origin.
        char* base = (char*)(out.data() + c) - dw.min.x * xs - dw.min.y * ys;
        fb.insert(names[c].c_str(), Imf::Slice(Imf::FLOAT, base, xs, ys));
    }
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
}
}  // namespace

ImageRGB ReadEXR(const std::string& path) {
    CheckRegularFile(path);
    try {
        Imf::InputFile file(path.c_str());
        for (const char* n : {"R", "G", "B"})
            if (!file.header().channels().findChannel(n))
                throw ImageError(path + ": EXR has no channel " + n);
        ImageRGB img;
        ReadEXRChannels(path, file, {"R", "G", "B"}, img.width, img.height, img.rgb);
        return img;
    } catch (const ImageError&) {
        throw;
    } catch (const std::bad_alloc&) {
        throw ImageError("cannot allocate the memory to decode " + path);
    } catch (const std::exception& e) {
        throw ImageError(path + ": cannot read EXR: " + e.what());
    }
}

void WritePNG(const std::string& path, const ImageRGB& image, float exposure) {
    const std::vector<unsigned char> pixels = ToneMapSRGB8(image.rgb, exposure);
    std::string bytes;
    if (!EncodePNG(image.width, image.height, pixels.data(), bytes))
        throw ImageError(path + ": cannot write PNG");
    std::unique_ptr<FILE, int (*)(FILE*)> fp(std::fopen(path.c_str(), "wb"),
                                             &std::fclose);
    if (!fp) throw ImageError(path + ": cannot open for writing");
    if (std::fwrite(bytes.data(), 1, bytes.size(), fp.get()) != bytes.size() ||
        std::fclose(fp.release()) != 0)
        throw ImageError(path + ": cannot write PNG");
}

// ------------------------------------------------------------------------------------
// Reading texture files.
//
// libpng and libjpeg report errors by longjmp. The decoding frames below therefore hold
// only plain data; everything with a destructor lives in the caller, reached through
// pointers.

namespace {

using FilePtr = std::unique_ptr<FILE, int (*)(FILE*)>;

FilePtr OpenForReading(const std::string& path) {
    FilePtr fp(std::fopen(path.c_str(), "rb"), &std::fclose);
    if (!fp)
        throw ImageError(path + ": cannot open for reading: " + std::strerror(errno));
    return fp;
}

// Integer samples become code * (1 / max) evaluated in float: Mitsuba 3 normalises 8-bit
// texels this way (checked: its raw lookups equal code * float(1 / 255) bit for bit).
void Normalise(const unsigned char* bytes, size_t count, int bit_depth, float* out) {
    if (bit_depth == 8) {
        const float scale = 1.0f / 255.0f;
        for (size_t i = 0; i < count; ++i) out[i] = float(bytes[i]) * scale;
    } else {
        const float scale = 1.0f / 65535.0f;
        const auto* words = reinterpret_cast<const uint16_t*>(bytes);  // native order
        for (size_t i = 0; i < count; ++i) out[i] = float(words[i]) * scale;
    }
}

// ---- PNG ----

struct PngState {
    char message[300] = "";
};

void PngError(png_structp png, png_const_charp msg) {
    auto* state = static_cast<PngState*>(png_get_error_ptr(png));
    std::snprintf(state->message, sizeof state->message, "%s", msg);
    png_longjmp(png, 1);
}
// Warnings (ancillary-chunk complaints such as iCCP profiles) are not errors.
void PngWarning(png_structp, png_const_charp) {}

struct PngHeader {
    png_uint_32 width = 0, height = 0;
    int channels = 0, bit_depth = 0;
    size_t row_bytes = 0;
};

// Decodes the whole file into `pixels`, which `resize` sizes once the header is known.
// Returns false (message in state) on a libpng error.
bool DecodePNG(FILE* fp, PngState* state, PngHeader* header,
               std::vector<unsigned char>* pixels, std::vector<png_bytep>* rows) {
    png_structp png =
        png_create_read_struct(PNG_LIBPNG_VER_STRING, state, &PngError, &PngWarning);
    if (!png) return false;
    png_infop info = png_create_info_struct(png);
    if (!info || setjmp(png_jmpbuf(png))) {
        png_destroy_read_struct(&png, &info, nullptr);
        return false;
    }
    png_init_io(png, fp);
    png_read_info(png, info);
    int bit_depth = png_get_bit_depth(png, info);
    const int color_type = png_get_color_type(png, info);
    // The expansions Mitsuba 3's reader asks for: low-depth gray to 8 bits, palettes to
    // RGB, tRNS to a real alpha channel. 16-bit samples are read in native byte order.
    if (color_type == PNG_COLOR_TYPE_GRAY && bit_depth < 8)
        png_set_expand_gray_1_2_4_to_8(png);
    if (color_type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
    if (png_get_valid(png, info, PNG_INFO_tRNS)) png_set_tRNS_to_alpha(png);
    if (bit_depth == 16) {
        const uint16_t probe = 1;
        if (*reinterpret_cast<const unsigned char*>(&probe) == 1) png_set_swap(png);
    }
    png_set_interlace_handling(png);
    png_read_update_info(png, info);
    header->width = png_get_image_width(png, info);
    header->height = png_get_image_height(png, info);
    header->channels = png_get_channels(png, info);
    header->bit_depth = bit_depth = png_get_bit_depth(png, info);
    header->row_bytes = png_get_rowbytes(png, info);
    if ((bit_depth != 8 && bit_depth != 16) || header->channels < 1 ||
        header->channels > 4 || header->width == 0 || header->height == 0 ||
        header->row_bytes !=
            size_t(header->width) * size_t(header->channels) * size_t(bit_depth / 8)) {
        std::snprintf(state->message, sizeof state->message,
                      "unsupported PNG layout (%d channels of %d bits)", header->channels,
                      bit_depth);
        png_destroy_read_struct(&png, &info, nullptr);
        return false;
    }
    // Checked before allocating: a 100-byte file may claim 100000 x 100000 pixels.
    bool allocated =
        ImageSizeOK(header->width, header->height, state->message, sizeof state->message);
    if (allocated) {
        try {
            pixels->resize(header->row_bytes * header->height);
            rows->resize(header->height);
        } catch (const std::bad_alloc&) {
            allocated = false;
            std::snprintf(state->message, sizeof state->message,
                          "cannot allocate %zu bytes for its pixels",
                          header->row_bytes * size_t(header->height));
        }
    }
    if (!allocated) {
        png_destroy_read_struct(&png, &info, nullptr);
        return false;
    }
    for (png_uint_32 y = 0; y < header->height; ++y)
        (*rows)[y] = pixels->data() + size_t(y) * header->row_bytes;
    png_read_image(png, rows->data());
    png_read_end(png, nullptr);
    png_destroy_read_struct(&png, &info, nullptr);
    return true;
}

Image ReadPNG(const std::string& path, FILE* fp) {
    PngState state;
    PngHeader header;
    std::vector<unsigned char> bytes;
    std::vector<png_bytep> rows;
    if (!DecodePNG(fp, &state, &header, &bytes, &rows))
        throw ImageError(path + ": cannot read PNG: " +
                         (state.message[0] ? state.message : "libpng failed"));
    Image img;
    img.width = int(header.width);
    img.height = int(header.height);
    img.channels = header.channels;
    img.format = header.bit_depth == 8 ? SampleFormat::kUInt8 : SampleFormat::kUInt16;
    img.srgb = true;
    const size_t count = size_t(img.width) * size_t(img.height) * size_t(img.channels);
    img.pixels.resize(count);
    Normalise(bytes.data(), count, header.bit_depth, img.pixels.data());
    return img;
}

// ---- JPEG ----

struct JpegError {
    jpeg_error_mgr mgr;  // first member: libjpeg hands back a pointer to it
    std::jmp_buf jump;
    char message[JMSG_LENGTH_MAX];
    bool truncated;
};

void JpegErrorExit(j_common_ptr cinfo) {
    auto* err = reinterpret_cast<JpegError*>(cinfo->err);
    cinfo->err->format_message(cinfo, err->message);
    std::longjmp(err->jump, 1);
}

// Warnings are not printed. Running out of data is an error here (libjpeg would pad the
// image with grey); the other warnings (e.g. extraneous bytes) leave the pixels intact.
void JpegEmitMessage(j_common_ptr cinfo, int msg_level) {
    auto* err = reinterpret_cast<JpegError*>(cinfo->err);
    if (msg_level < 0 && cinfo->err->msg_code == JWRN_JPEG_EOF) err->truncated = true;
}

struct JpegHeader {
    JDIMENSION width = 0, height = 0;
    int channels = 0;
};

bool DecodeJPEG(FILE* fp, JpegError* err, JpegHeader* header,
                std::vector<unsigned char>* pixels) {
    jpeg_decompress_struct cinfo;
    cinfo.err = jpeg_std_error(&err->mgr);
    err->mgr.error_exit = &JpegErrorExit;
    err->mgr.emit_message = &JpegEmitMessage;
    err->truncated = false;
    if (setjmp(err->jump)) {
        jpeg_destroy_decompress(&cinfo);
        return false;
    }
    jpeg_create_decompress(&cinfo);
    jpeg_stdio_src(&cinfo, fp);
    jpeg_read_header(&cinfo, TRUE);
    // Checked before libjpeg allocates its buffers and we the pixels.
    if (!ImageSizeOK(cinfo.image_width, cinfo.image_height, err->message,
                     sizeof err->message)) {
        jpeg_destroy_decompress(&cinfo);
        return false;
    }
    // libjpeg's defaults (islow DCT, fancy upsampling), as Mitsuba 3 decodes.
    jpeg_start_decompress(&cinfo);
    header->width = cinfo.output_width;
    header->height = cinfo.output_height;
    header->channels = cinfo.output_components;
    if (header->channels != 1 && header->channels != 3) {
        std::snprintf(err->message, sizeof err->message,
                      "unsupported JPEG with %d components (only gray and RGB)",
                      header->channels);
        jpeg_destroy_decompress(&cinfo);
        return false;
    }
    const size_t row_bytes = size_t(header->width) * size_t(header->channels);
    try {
        pixels->resize(row_bytes * header->height);
    } catch (const std::bad_alloc&) {
        std::snprintf(err->message, sizeof err->message,
                      "cannot allocate %zu bytes for its pixels",
                      row_bytes * size_t(header->height));
        jpeg_destroy_decompress(&cinfo);
        return false;
    }
    while (cinfo.output_scanline < cinfo.output_height) {
        JSAMPROW row = pixels->data() + size_t(cinfo.output_scanline) * row_bytes;
        jpeg_read_scanlines(&cinfo, &row, 1);
    }
    jpeg_finish_decompress(&cinfo);
    jpeg_destroy_decompress(&cinfo);
    if (err->truncated) {
        std::snprintf(err->message, sizeof err->message, "premature end of JPEG data");
        return false;
    }
    return true;
}

Image ReadJPEG(const std::string& path, FILE* fp) {
    JpegError err;
    err.message[0] = 0;
    JpegHeader header;
    std::vector<unsigned char> bytes;
    if (!DecodeJPEG(fp, &err, &header, &bytes))
        throw ImageError(path + ": cannot read JPEG: " +
                         (err.message[0] ? err.message : "libjpeg failed"));
    Image img;
    img.width = int(header.width);
    img.height = int(header.height);
    img.channels = header.channels;
    img.format = SampleFormat::kUInt8;
    img.srgb = true;
    img.pixels.resize(bytes.size());
    Normalise(bytes.data(), bytes.size(), 8, img.pixels.data());
    return img;
}

// ---- OpenEXR ----

Image ReadEXRImage(const std::string& path) {
    try {
        Imf::InputFile file(path.c_str());
        const Imf::ChannelList& list = file.header().channels();
        std::set<std::string> names;
        for (auto it = list.begin(); it != list.end(); ++it) names.insert(it.name());
        auto has = [&](const char* n) { return names.count(n) != 0; };
        std::vector<std::string> take;
        if (has("R") && has("G") && has("B"))
            take = {"R", "G", "B"};
        else if (has("Y") && !has("RY") && !has("BY"))
            take = {"Y"};
        if (!take.empty() && has("A")) take.push_back("A");
        if (take.empty() || take.size() != names.size()) {
            std::string all;
            for (const auto& n : names) all += (all.empty() ? "" : ",") + n;
            throw ImageError(path + ": unsupported EXR channels {" + all +
                             "} (expected R,G,B[,A] or Y[,A])");
        }
        bool all_half = true;
        for (const auto& n : take) {
            const Imf::Channel& ch = *list.findChannel(n.c_str());
            if (ch.type == Imf::UINT)
                throw ImageError(path + ": EXR channel " + n +
                                 " holds integers (unsupported)");
            if (ch.xSampling != 1 || ch.ySampling != 1)
                throw ImageError(path + ": EXR channel " + n +
                                 " is subsampled (unsupported)");
            all_half = all_half && ch.type == Imf::HALF;
        }
        Image img;
        img.channels = int(take.size());
        img.format = all_half ? SampleFormat::kHalf : SampleFormat::kFloat;
        img.srgb = false;
        ReadEXRChannels(path, file, take, img.width, img.height, img.pixels);
        return img;
    } catch (const ImageError&) {
        throw;
    } catch (const std::bad_alloc&) {
        throw ImageError("cannot allocate the memory to decode " + path);
    } catch (const std::exception& e) {
        throw ImageError(path + ": cannot read EXR: " + e.what());
    }
}

// The file type from its first bytes.
Image ReadImageFile(const std::string& path) {
    FilePtr fp = OpenForReading(path);
    std::array<unsigned char, 8> magic{};
    const size_t n = std::fread(magic.data(), 1, magic.size(), fp.get());
    std::rewind(fp.get());
    static const unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    if (n == 8 && std::memcmp(magic.data(), kPng, 8) == 0) return ReadPNG(path, fp.get());
    if (n >= 3 && magic[0] == 0xff && magic[1] == 0xd8 && magic[2] == 0xff)
        return ReadJPEG(path, fp.get());
    if (n >= 4 && magic[0] == 0x76 && magic[1] == 0x2f && magic[2] == 0x31 &&
        magic[3] == 0x01) {
        fp.reset();
        return ReadEXRImage(path);
    }
    throw ImageError(path + ": not a PNG, JPEG or OpenEXR file");
}

// ---- Radiance RGBE (.hdr) ----
//
// As Mitsuba 3's Bitmap::read_rgbe (src/core/bitmap.cpp, after Bruce Walter's rgbe code):
// a first line starting with "#?" (#?RADIANCE, #?RGBE), header lines up to the resolution
// line "-Y H +X W" (rows top to bottom, columns left to right), among them
// FORMAT=32-bit_rle_rgbe; then the pixels, flat (4 bytes r, g, b, e each) when W < 8 or
// W > 0x7fff or when the first scanline does not start with the new-style RLE marker
// (2, 2, W >> 8, W & 255), else one RLE scanline after another: each of the four channels
// of the row in turn as runs (count > 128: count - 128 copies of the next byte) and dumps
// (count bytes as they are). A texel is rgb * 2^(e - 136), or 0 where e = 0
// (rgbe_to_float; stb_image's stbi__hdr_convert is the same), so it is never negative nor
// NaN. Stricter than Mitsuba where it would read past the data: a truncated file, a bad
// run, a scanline of another width or an old-style scanline after RLE ones is an error.

// rgbe_to_float: the mantissas times 2^(e - (128 + 8)), exactly representable in float.
inline void RgbeToFloat(const unsigned char rgbe[4], float* out) {
    if (rgbe[3] == 0) {
        out[0] = out[1] = out[2] = 0;
        return;
    }
    const float f = std::ldexp(1.0f, int(rgbe[3]) - (128 + 8));
    for (int c = 0; c < 3; ++c) out[c] = float(rgbe[c]) * f;
}

struct RgbeInput {
    const std::string& path;
    FILE* fp;
    void Read(unsigned char* dst, size_t n) const {
        if (std::fread(dst, 1, n, fp) != n)
            throw ImageError(path + ": truncated RGBE (Radiance .hdr) file");
    }
    // One header line without its '\n'.
    std::string Line() const {
        std::string line;
        for (;;) {
            const int c = std::fgetc(fp);
            if (c == EOF)
                throw ImageError(path + ": truncated RGBE (Radiance .hdr) header");
            if (c == '\n') return line;
            if (line.size() >= 4096)
                throw ImageError(path + ": RGBE header line longer than 4096 bytes");
            line.push_back(char(c));
        }
    }
};

std::vector<std::string> Tokens(const std::string& line) {
    std::vector<std::string> out;
    size_t i = 0;
    while (i < line.size()) {
        while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
        size_t j = i;
        while (j < line.size() && !std::isspace(static_cast<unsigned char>(line[j]))) ++j;
        if (j > i) out.push_back(line.substr(i, j - i));
        i = j;
    }
    return out;
}

// A positive decimal integer of at most 9 digits, or -1.
int64_t ParseDimension(const std::string& t) {
    if (t.empty() || t.size() > 9) return -1;
    int64_t v = 0;
    for (char c : t) {
        if (c < '0' || c > '9') return -1;
        v = v * 10 + (c - '0');
    }
    return v;
}

// The header, up to its resolution line: 32-bit_rle_rgbe colours, "-Y height +X width"
// (rows top to bottom, as Mitsuba reads them). Returns the width and height, checked.
std::pair<int64_t, int64_t> ReadRgbeHeader(const RgbeInput& in) {
    const std::string& path = in.path;
    const std::string first = in.Line();
    if (first.size() < 2 || first[0] != '#' || first[1] != '?')
        throw ImageError(path + ": not an RGBE (Radiance .hdr) file (no #? header)");
    bool rgbe_format = false;
    int64_t width = -1, height = -1;
    for (;;) {
        const std::string line = in.Line();
        if (line.rfind("FORMAT=32-bit_rle_rgbe", 0) == 0) {
            rgbe_format = true;
            continue;
        }
        if (line.rfind("FORMAT=32-bit_rle_xyze", 0) == 0)
            throw ImageError(path + ": RGBE file in XYZE colours (only 32-bit_rle_rgbe)");
        const auto t = Tokens(line);
        if (t.size() == 4 && t[0] == "-Y" && t[2] == "+X") {
            height = ParseDimension(t[1]);
            width = ParseDimension(t[3]);
            if (width < 0 || height < 0)
                throw ImageError(path + ": bad RGBE resolution line '" + line + "'");
            break;
        }
        if (t.size() == 4 && (t[0] == "+Y" || t[0] == "-X" || t[0] == "+X" ||
                              (t[0] == "-Y" && t[2] != "+X")))
            throw ImageError(path + ": RGBE orientation '" + line +
                             "' is not supported (only -Y H +X W, as Mitsuba)");
    }
    if (!rgbe_format)
        throw ImageError(path + ": RGBE header without FORMAT=32-bit_rle_rgbe");
    char why[200];
    if (!ImageSizeOK(width, height, why, sizeof(why)))
        throw ImageError(path + ": " + why);
    return {width, height};
}

// Scanline y of a run-length encoded file (its 4-byte start already read): each of the
// four channels as runs, into row (channel c at row[c * W]).
void ReadRgbeRuns(const RgbeInput& in, size_t y, size_t W,
                  std::vector<unsigned char>& row) {
    for (size_t c = 0; c < 4; ++c) {
        unsigned char* p = &row[c * W];
        unsigned char* const end = p + W;
        while (p < end) {
            unsigned char b[2];
            in.Read(b, 2);
            const size_t count = b[0] > 128 ? size_t(b[0] - 128) : size_t(b[0]);
            if (count == 0 || count > size_t(end - p))
                throw ImageError(in.path + ": bad RGBE run in scanline " +
                                 std::to_string(y));
            if (b[0] > 128) {
                std::memset(p, b[1], count);
            } else {
                p[0] = b[1];
                if (count > 1) in.Read(p + 1, count - 1);
            }
            p += count;
        }
    }
}

ImageRGB ReadRGBEFile(const std::string& path) {
    FilePtr fp = OpenForReading(path);
    const RgbeInput in{path, fp.get()};
    const auto [width, height] = ReadRgbeHeader(in);

    ImageRGB img;
    img.width = int(width);
    img.height = int(height);
    const size_t W = size_t(width), n = size_t(width) * size_t(height);
    img.rgb.resize(3 * n);
    unsigned char px[4];
    auto read_flat = [&](size_t from) {
        for (size_t i = from; i < n; ++i) {
            in.Read(px, 4);
            RgbeToFloat(px, &img.rgb[3 * i]);
        }
    };
    if (W < 8 || W > 0x7fff) {
        read_flat(0);
        return img;
    }
    std::vector<unsigned char> row(4 * W);
    for (size_t y = 0; y < size_t(height); ++y) {
        in.Read(px, 4);
        if (px[0] != 2 || px[1] != 2 || (px[2] & 0x80)) {
            if (y > 0)
                throw ImageError(path + ": RGBE scanline " + std::to_string(y) +
                                 " is not run-length encoded but the ones before are");
            RgbeToFloat(px, &img.rgb[0]);  // a flat file: this was its first pixel
            read_flat(1);
            return img;
        }
        if (((size_t(px[2]) << 8) | size_t(px[3])) != W)
            throw ImageError(path + ": RGBE scanline " + std::to_string(y) +
                             " has the wrong width");
        ReadRgbeRuns(in, y, W, row);
        for (size_t x = 0; x < W; ++x) {
            const unsigned char v[4] = {row[x], row[W + x], row[2 * W + x],
                                        row[3 * W + x]};
            RgbeToFloat(v, &img.rgb[3 * (y * W + x)]);
        }
    }
    return img;
}

bool StartsWithRgbeMagic(const std::string& path) {
    FilePtr fp = OpenForReading(path);
    char magic[2] = {0, 0};
    return std::fread(magic, 1, 2, fp.get()) == 2 && magic[0] == '#' && magic[1] == '?';
}

}  // namespace

ImageRGB ReadRGBE(const std::string& path) {
    CheckRegularFile(path);
    try {
        return ReadRGBEFile(path);
    } catch (const std::bad_alloc&) {
        throw ImageError("cannot allocate the memory to decode " + path);
    }
}

ImageRGB ReadLinearRGB(const std::string& path) {
    CheckRegularFile(path);
    return StartsWithRgbeMagic(path) ? ReadRGBE(path) : ReadEXR(path);
}

Image ReadImage(const std::string& path) {
    CheckRegularFile(path);
    try {
        return ReadImageFile(path);
    } catch (const std::bad_alloc&) {
        throw ImageError("cannot allocate the memory to decode " + path);
    }
}

}  // namespace lumenfarm
