// Bitmap textures (core/texture.h): the Mitsuba 3 `bitmap` semantics, checked against
// expectations computed here independently (the sRGB formula, a double-precision bilinear
// reference, hand-made images), plus the PNG/JPEG readers of core/image_io.h.
//
// PNG files are written by this test byte by byte (stored deflate blocks), so every
// layout is exactly known. tests/core/data/{gray_flat,rgb_flat}.jpg were written by
// Mitsuba 3.9.1's Bitmap.write (libjpeg, quality 100): a 16x16 gray image of code 100 and
// a 16x8 RGB image of (200, 100, 50); at quality 100 a flat image decodes back to its
// codes exactly.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "core/image_io.h"
#include "core/texture.h"

using namespace lumenfarm;

namespace {

std::string TmpPath(const std::string& name) {
    return (std::filesystem::temp_directory_path() / ("lf_tex_" + name)).string();
}

double Srgb(double c) {
    return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}

// ---- a minimal PNG writer (no compression) ----
uint32_t Crc32(const std::vector<uint8_t>& bytes, size_t begin) {
    uint32_t c = 0xffffffffu;
    for (size_t i = begin; i < bytes.size(); ++i) {
        c ^= bytes[i];
        for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
    }
    return c ^ 0xffffffffu;
}
void PutBE32(std::vector<uint8_t>& out, uint32_t v) {
    for (int s = 24; s >= 0; s -= 8) out.push_back(uint8_t(v >> s));
}
void Chunk(std::vector<uint8_t>& png, const char* type,
           const std::vector<uint8_t>& data) {
    PutBE32(png, uint32_t(data.size()));
    const size_t start = png.size();
    png.insert(png.end(), type, type + 4);
    png.insert(png.end(), data.begin(), data.end());
    std::vector<uint8_t> body(png.begin() + long(start), png.end());
    PutBE32(png, Crc32(body, 0));
}
// `rows` holds each scanline's bytes (without the filter byte). color_type: 0 gray,
// 2 RGB, 3 palette, 4 gray+alpha, 6 RGBA.
std::vector<uint8_t> MakePNG(int w, int h, int bit_depth, int color_type,
                             const std::vector<std::vector<uint8_t>>& rows,
                             const std::vector<uint8_t>& plte = {},
                             const std::vector<uint8_t>& trns = {}) {
    std::vector<uint8_t> png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    std::vector<uint8_t> ihdr;
    PutBE32(ihdr, uint32_t(w));
    PutBE32(ihdr, uint32_t(h));
    ihdr.insert(ihdr.end(), {uint8_t(bit_depth), uint8_t(color_type), 0, 0, 0});
    Chunk(png, "IHDR", ihdr);
    if (!plte.empty()) Chunk(png, "PLTE", plte);
    if (!trns.empty()) Chunk(png, "tRNS", trns);
    std::vector<uint8_t> raw;
    for (const auto& r : rows) {
        raw.push_back(0);  // filter: none
        raw.insert(raw.end(), r.begin(), r.end());
    }
    // zlib header, then one final stored block: LEN, NLEN (little-endian), the bytes.
    const uint16_t len = uint16_t(raw.size()), nlen = uint16_t(~len);
    std::vector<uint8_t> z = {0x78,
                              0x01,
                              0x01,
                              uint8_t(len),
                              uint8_t(len >> 8),
                              uint8_t(nlen),
                              uint8_t(nlen >> 8)};
    z.insert(z.end(), raw.begin(), raw.end());
    uint32_t a = 1, b = 0;  // Adler-32
    for (uint8_t v : raw) {
        a = (a + v) % 65521;
        b = (b + a) % 65521;
    }
    PutBE32(z, (b << 16) | a);
    Chunk(png, "IDAT", z);
    Chunk(png, "IEND", {});
    return png;
}
std::string WriteFile(const std::string& name, const std::vector<uint8_t>& bytes) {
    const std::string path = TmpPath(name);
    std::ofstream(path, std::ios::binary)
        .write((const char*)bytes.data(), long(bytes.size()));
    return path;
}

// An in-memory image of 8-bit codes.
Image Codes8(int w, int h, int channels, const std::vector<int>& codes,
             bool srgb = true) {
    Image img;
    img.width = w;
    img.height = h;
    img.channels = channels;
    img.format = SampleFormat::kUInt8;
    img.srgb = srgb;
    for (int c : codes) img.pixels.push_back(float(c) * (1.0f / 255.0f));
    return img;
}

Image Floats(int w, int h, int channels, std::vector<float> values) {
    Image img;
    img.width = w;
    img.height = h;
    img.channels = channels;
    img.format = SampleFormat::kFloat;
    img.pixels = std::move(values);
    return img;
}

// Reference bilinear lookup in double: texel centres at (i + 1/2) / W, repeat wrap.
double RefBilinear(const Image& img, int c, double u, double v) {
    const int W = img.width, H = img.height;
    const double x = u * W - 0.5, y = v * H - 0.5;
    const double fx = x - std::floor(x), fy = y - std::floor(y);
    auto texel = [&](long i, long j) {
        i = ((i % W) + W) % W;
        j = ((j % H) + H) % H;
        return double(img.pixels[size_t((j * W + i) * img.channels + c)]);
    };
    const long i = long(std::floor(x)), j = long(std::floor(y));
    return (1 - fy) * ((1 - fx) * texel(i, j) + fx * texel(i + 1, j)) +
           fy * ((1 - fx) * texel(i, j + 1) + fx * texel(i + 1, j + 1));
}

}  // namespace

TEST_CASE("8-bit data is sRGB-decoded per texel, before filtering, unless raw",
          "[texture]") {
    // One row of codes 0, 10, 128, 255 repeated on two rows.
    const Image img = Codes8(4, 2, 1, {0, 10, 128, 255, 0, 10, 128, 255});
    const Texture tex(img, false, TextureFilter::kBilinear, "mem");
    const Texture raw(img, true, TextureFilter::kBilinear, "mem");
    const int codes[4] = {0, 10, 128, 255};
    for (int i = 0; i < 4; ++i) {
        const Vec2 centre((float(i) + 0.5f) / 4.0f, 0.25f);
        CHECK(tex.EvalScalar(centre) == float(Srgb(codes[i] / 255.0)));
        CHECK(raw.EvalScalar(centre) == float(codes[i]) * (1.0f / 255.0f));
    }
    // Half-way between texels 2 and 3: the mean of the decoded values, not the decoded
    // mean.
    const float mid = tex.EvalScalar(Vec2(0.75f, 0.25f));
    CHECK(mid == Approx(0.5 * (Srgb(128 / 255.0) + 1.0)).epsilon(1e-6));
    CHECK(mid != Approx(Srgb((128 + 255) / 2 / 255.0)).epsilon(1e-3));
    CHECK(raw.EvalScalar(Vec2(0.75f, 0.25f)) ==
          Approx((128 + 255) / 510.0).epsilon(1e-6));
    // The sRGB curve: linear segment below 0.04045, power above.
    CHECK(Srgb(10 / 255.0) == Approx(10 / 255.0 / 12.92));
    CHECK(tex.EvalScalar(Vec2(0.375f, 0.25f)) == Approx(Srgb(10 / 255.0)).epsilon(1e-6));
}

TEST_CASE("EXR-like float data is used as stored; raw changes nothing", "[texture]") {
    const Image img = Floats(2, 2, 3, {0.5f, 2.0f, -1.0f, 4, 5, 6, 7, 8, 9, 10, 11, 12});
    const Texture a(img, false, TextureFilter::kNearest, "mem");
    const Texture b(img, true, TextureFilter::kNearest, "mem");
    const Color c = a.Eval(Vec2(0.25f, 0.25f));
    CHECK(c.x == 0.5f);
    CHECK(c.y == 2.0f);
    CHECK(c.z == -1.0f);
    const Color d = b.Eval(Vec2(0.25f, 0.25f));
    CHECK((d.x == c.x && d.y == c.y && d.z == c.z));
}

TEST_CASE("bilinear lookups match a reference on texel centres, with repeat wrap",
          "[texture]") {
    std::mt19937 rng(42);
    std::uniform_real_distribution<float> val(0.0f, 1.0f), coord(-3.0f, 4.0f);
    std::vector<float> px(5 * 3 * 3);
    for (float& p : px) p = val(rng);
    const Image img = Floats(5, 3, 3, px);
    const Texture tex(img, false, TextureFilter::kBilinear, "mem");
    for (int k = 0; k < 2000; ++k) {
        const float u = coord(rng), v = coord(rng);
        const Color c = tex.Eval(Vec2(u, v));
        for (int ch = 0; ch < 3; ++ch)
            REQUIRE(c[ch] == Approx(RefBilinear(img, ch, u, v)).margin(2e-6));
    }
    // Texel centres reproduce the texel (exactly only where (i + 1/2) / W is a float
    // exactly, as in the 8-bit test above; here 1/5 and 1/3 round).
    for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 5; ++i) {
            const Color c = tex.Eval(Vec2((float(i) + 0.5f) / 5, (float(j) + 0.5f) / 3));
            CHECK(c.x == Approx(px[size_t((j * 5 + i) * 3)]).margin(1e-6));
        }
    // uv = (0, 0) is the corner shared by the first and last rows and columns: equal
    // weights.
    auto t = [&](int i, int j) { return double(px[size_t((j * 5 + i) * 3)]); };
    CHECK(tex.Eval(Vec2(0, 0)).x ==
          Approx(0.25 * (t(0, 0) + t(4, 0) + t(0, 2) + t(4, 2))).margin(1e-6));
    // Periodic: shifting by whole periods (also negative) gives the same value.
    const Color base = tex.Eval(Vec2(0.3f, 0.7f));
    const Color shifted = tex.Eval(Vec2(0.3f - 2.0f, 0.7f + 1.0f));
    CHECK(shifted.y == Approx(base.y).margin(2e-6));
    // Past the right edge the lookup blends the last column with the first.
    CHECK(tex.Eval(Vec2(1.0f, 0.5f)).x == Approx(0.5 * (t(4, 1) + t(0, 1))).margin(1e-6));
}

TEST_CASE("v = 0 is the top row; nearest picks floor(u W), floor(v H) wrapped",
          "[texture]") {
    // Row 0: codes 10, 20, 30; row 1: 40, 50, 60 (raw, so value = code / 255).
    const Image img = Codes8(3, 2, 1, {10, 20, 30, 40, 50, 60});
    const Texture tex(img, true, TextureFilter::kNearest, "mem");
    auto code = [&](float u, float v) {
        return std::lround(tex.EvalScalar(Vec2(u, v)) * 255);
    };
    CHECK(code(0.1f, 0.1f) == 10);
    CHECK(code(0.5f, 0.1f) == 20);
    CHECK(code(0.9f, 0.9f) == 60);
    CHECK(code(0.34f, 0.5f) == 50);   // v = 0.5 is the start of row 1
    CHECK(code(-0.1f, 0.1f) == 30);   // negative u wraps to the last column
    CHECK(code(1.05f, -0.2f) == 40);  // u past 1 wraps to column 0, v < 0 to the last row
    CHECK(code(0.0f, 0.0f) == 10);
    CHECK(code(1.0f, 1.0f) == 10);  // exactly 1 is the start of the next period
}

TEST_CASE("alpha is dropped; the scalar of an RGB texture is Mitsuba's luminance",
          "[texture]") {
    // RGBA texels: a transparent bright one and an opaque dark one.
    const Image img = Codes8(2, 2, 4,
                             {255, 255, 255, 0, 20, 120, 40, 255,  //
                              255, 255, 255, 0, 20, 120, 40, 255});
    const Texture tex(img, false, TextureFilter::kNearest, "mem");
    CHECK(tex.channels() == 3);
    const Color white = tex.Eval(Vec2(0.25f, 0.25f));
    CHECK((white.x == 1.0f && white.y == 1.0f && white.z == 1.0f));
    CHECK(tex.EvalScalar(Vec2(0.25f, 0.25f)) ==
          Approx(1.0).epsilon(1e-6));  // not alpha 0
    const double r = Srgb(20 / 255.0), g = Srgb(120 / 255.0), b = Srgb(40 / 255.0);
    const float y = tex.EvalScalar(Vec2(0.75f, 0.25f));
    CHECK(y == Approx(0.212671 * r + 0.715160 * g + 0.072169 * b).epsilon(1e-6));
    CHECK(y != Approx((r + g + b) / 3).epsilon(1e-3));  // not the mean
}

TEST_CASE("gray textures give (v, v, v) and v; gray+alpha drops alpha", "[texture]") {
    const Image img = Codes8(2, 2, 2, {200, 0, 50, 255, 200, 0, 50, 255});
    const Texture tex(img, false, TextureFilter::kNearest, "mem");
    CHECK(tex.channels() == 1);
    const float v = float(Srgb(200 / 255.0));
    const Color c = tex.Eval(Vec2(0.25f, 0.75f));
    CHECK((c.x == v && c.y == v && c.z == v));
    CHECK(tex.EvalScalar(Vec2(0.25f, 0.75f)) == v);
    CHECK(tex.EvalScalar(Vec2(0.75f, 0.75f)) == float(Srgb(50 / 255.0)));
}

TEST_CASE("PNG layouts read as Mitsuba reads them", "[texture][image]") {
    SECTION("8-bit RGBA") {
        const std::string p = WriteFile(
            "rgba.png",
            MakePNG(2, 2, 8, 6,
                    {{1, 2, 3, 4, 5, 6, 7, 8}, {9, 10, 11, 12, 13, 14, 15, 255}}));
        const Image img = ReadImage(p);
        CHECK((img.width == 2 && img.height == 2 && img.channels == 4));
        CHECK(img.format == SampleFormat::kUInt8);
        CHECK(img.srgb);
        CHECK(img.pixels[3] == 4.0f / 255.0f);
        CHECK(img.pixels[15] == 1.0f);
        std::filesystem::remove(p);
    }
    SECTION("palette with tRNS becomes RGBA; the texture keeps the palette colours") {
        const std::string p = WriteFile(
            "pal.png",
            MakePNG(2, 2, 8, 3, {{0, 1}, {1, 0}}, {255, 0, 0, 0, 0, 128}, {0, 255}));
        const Image img = ReadImage(p);
        CHECK(img.channels == 4);
        CHECK(img.pixels[3] == 0.0f);  // palette entry 0 is transparent
        const Texture tex(img, true, TextureFilter::kNearest, p);
        const Color c0 = tex.Eval(Vec2(0.25f, 0.25f)), c1 = tex.Eval(Vec2(0.75f, 0.25f));
        CHECK((c0.x == 1.0f && c0.y == 0.0f && c0.z == 0.0f));
        CHECK(c1.z == 128.0f * (1.0f / 255.0f));
        std::filesystem::remove(p);
    }
    SECTION("1-bit gray expands to 0 and 255") {
        const std::string p = WriteFile("g1.png", MakePNG(3, 2, 1, 0, {{0xa0}, {0x40}}));
        const Image img = ReadImage(p);  // rows 1 0 1 / 0 1 0
        CHECK(img.channels == 1);
        CHECK(img.format == SampleFormat::kUInt8);
        CHECK(img.pixels == std::vector<float>{1, 0, 1, 0, 1, 0});
        std::filesystem::remove(p);
    }
    SECTION("16-bit gray: sRGB-decoded at load, stored as half floats") {
        const std::string p = WriteFile(
            "g16.png", MakePNG(2, 2, 16, 0, {{0x12, 0x34, 0xff, 0xff}, {0, 0, 0x80, 0}}));
        const Image img = ReadImage(p);
        CHECK(img.format == SampleFormat::kUInt16);
        CHECK(img.pixels[0] == float(0x1234) * (1.0f / 65535.0f));
        const Texture tex(img, false, TextureFilter::kNearest, p);
        const Texture raw(img, true, TextureFilter::kNearest, p);
        const double want = Srgb(0x1234 / 65535.0);
        // the nearest half float: within half a step (2^-11 relative) of the exact value
        CHECK(std::fabs(tex.EvalScalar(Vec2(0.25f, 0.25f)) - want) <=
              want * std::ldexp(1.0, -11));
        CHECK(tex.EvalScalar(Vec2(0.75f, 0.25f)) == 1.0f);
        CHECK(raw.EvalScalar(Vec2(0.75f, 0.75f)) ==
              0.5f);  // 0x8000 / 65535 rounds to half 0.5
        std::filesystem::remove(p);
    }
}

TEST_CASE("JPEG files decode to their codes and are sRGB-encoded", "[texture][image]") {
    const Image gray = ReadImage(std::string(LUMENFARM_TEST_DATA) + "/gray_flat.jpg");
    CHECK((gray.width == 16 && gray.height == 16 && gray.channels == 1));
    CHECK(gray.format == SampleFormat::kUInt8);
    CHECK(gray.srgb);
    for (float v : gray.pixels) REQUIRE(v == 100.0f * (1.0f / 255.0f));
    const Image rgb = ReadImage(std::string(LUMENFARM_TEST_DATA) + "/rgb_flat.jpg");
    CHECK((rgb.width == 16 && rgb.height == 8 && rgb.channels == 3));
    for (size_t i = 0; i < rgb.pixels.size(); i += 3) {
        REQUIRE(std::lround(rgb.pixels[i] * 255) == 200);
        REQUIRE(std::lround(rgb.pixels[i + 1] * 255) == 100);
        REQUIRE(std::lround(rgb.pixels[i + 2] * 255) == 50);
    }
    const Texture tex(rgb, false, TextureFilter::kBilinear, "rgb_flat.jpg");
    CHECK(tex.Eval(Vec2(0.3f, 0.6f)).x == Approx(Srgb(200 / 255.0)).epsilon(1e-6));
}

TEST_CASE("EXR textures keep float data", "[texture][image]") {
    ImageRGB out{2, 2, {0.25f, 1.5f, 100.0f, 0, 0, 0, 1, 2, 3, -4, 5, 6}};
    const std::string p = TmpPath("t.exr");
    WriteEXR(p, out);
    const Image img = ReadImage(p);
    CHECK(img.format == SampleFormat::kFloat);
    CHECK(!img.srgb);
    CHECK(img.pixels == out.rgb);
    const Texture tex(img, false, TextureFilter::kNearest, p);
    CHECK(tex.Eval(Vec2(0.25f, 0.25f)).z == 100.0f);
    std::filesystem::remove(p);
}

TEST_CASE("texture and image errors name the file", "[texture][image]") {
    CHECK_THROWS_WITH(ReadImage("/nonexistent/t.png"),
                      Catch::Contains("/nonexistent/t.png"));
    const std::vector<uint8_t> png =
        MakePNG(2, 2, 8, 2, {{1, 2, 3, 4, 5, 6}, {7, 8, 9, 1, 2, 3}});
    const std::string cut =
        WriteFile("cut.png", std::vector<uint8_t>(png.begin(), png.begin() + 40));
    CHECK_THROWS_AS(ReadImage(cut), ImageError);
    CHECK_THROWS_WITH(ReadImage(cut), Catch::Contains(cut) && Catch::Contains("PNG"));
    const std::string junk = WriteFile("junk.png", {'h', 'e', 'l', 'l', 'o'});
    CHECK_THROWS_WITH(ReadImage(junk),
                      Catch::Contains(junk) && Catch::Contains("not a PNG"));
    // A JPEG cut in half: libjpeg would pad it with grey; we refuse it.
    std::ifstream in(std::string(LUMENFARM_TEST_DATA) + "/rgb_flat.jpg",
                     std::ios::binary);
    std::vector<uint8_t> jpg((std::istreambuf_iterator<char>(in)), {});
    jpg.resize(jpg.size() / 2);
    const std::string half = WriteFile("half.jpg", jpg);
    CHECK_THROWS_WITH(ReadImage(half), Catch::Contains(half) && Catch::Contains("JPEG"));
    // Under 2x2 texels Mitsuba would resample; we refuse, naming the file.
    const std::string tiny = WriteFile("tiny.png", MakePNG(1, 2, 8, 0, {{7}, {9}}));
    TextureCache cache;
    CHECK_THROWS_WITH(cache.Get(tiny, false, TextureFilter::kBilinear),
                      Catch::Contains(tiny) && Catch::Contains("2x2"));
    for (const auto& p : {cut, junk, half, tiny}) std::filesystem::remove(p);
}

TEST_CASE("the cache loads a file once and shares its texels", "[texture]") {
    const std::string p = WriteFile(
        "cache.png",
        MakePNG(3, 2, 8, 2, {{1, 2, 3, 4, 5, 6, 7, 8, 9}, {9, 8, 7, 6, 5, 4, 3, 2, 1}}));
    TextureCache cache;
    const auto a = cache.Get(p, false, TextureFilter::kBilinear);
    const auto b = cache.Get(p, false, TextureFilter::kBilinear);
    CHECK(a == b);
    const auto c =
        cache.Get(p, true, TextureFilter::kNearest);  // 8-bit codes: shared texels
    CHECK(c != a);
    CHECK(c->grid() == a->grid());
    CHECK(cache.GridCount() == 1);
    CHECK(cache.MemoryBytes() <
          1000);  // 18 bytes of codes plus bookkeeping (no float copy)
    CHECK(c->Eval(Vec2(0.1f, 0.1f)).x == 1.0f * (1.0f / 255.0f));
    std::filesystem::remove(p);
    CHECK(cache.Get(p, false, TextureFilter::kBilinear) == a);  // no second read
}
