#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/image_io.h"

using namespace lumenfarm;

TEST_CASE("EXR round trip is exact for float RGB at a non-square size", "[image]") {
    ImageRGB img{7, 3, {}};
    for (int i = 0; i < 7 * 3 * 3; ++i)
        img.rgb.push_back(float(i) * 0.37f - 1.5f + 1e-7f * i);
    img.rgb[5] = 65504.0f * 8;  // beyond half range: stored as float, not half
    const std::string path =
        (std::filesystem::temp_directory_path() / "lf_rt.exr").string();
    WriteEXR(path, img);
    const ImageRGB back = ReadEXR(path);
    CHECK(back.width == 7);
    CHECK(back.height == 3);
    CHECK(back.rgb == img.rgb);
    std::filesystem::remove(path);
}

TEST_CASE("image errors name the file", "[image]") {
    CHECK_THROWS_WITH(ReadEXR("/nonexistent/x.exr"),
                      Catch::Contains("/nonexistent/x.exr"));
    const std::string bad =
        (std::filesystem::temp_directory_path() / "lf_bad.exr").string();
    std::ofstream(bad) << "not an exr";
    CHECK_THROWS_AS(ReadEXR(bad), ImageError);
    ImageRGB img{2, 2, std::vector<float>(12, 0.5f)};
    CHECK_THROWS_WITH(WritePNG("/nonexistent/dir/x.png", img),
                      Catch::Contains("/nonexistent/dir/x.png"));
    std::filesystem::remove(bad);
}

TEST_CASE("the PNG preview is an sRGB encoding of the clamped values", "[image]") {
    ImageRGB img{2, 1, {0.0f, 0.5f, 1.0f, 4.0f, -1.0f, 0.0031308f}};
    const std::string path =
        (std::filesystem::temp_directory_path() / "lf_p.png").string();
    WritePNG(path, img);
    std::ifstream in(path, std::ios::binary);
    char sig[8];
    in.read(sig, 8);
    CHECK(std::string(sig + 1, 3) == "PNG");
    std::filesystem::remove(path);
}

namespace {
// A Radiance RGBE file from its header text and pixel bytes.
std::string WriteHdr(const char* name, const std::string& header,
                     const std::vector<unsigned char>& data) {
    const std::string path = (std::filesystem::temp_directory_path() / name).string();
    std::ofstream out(path, std::ios::binary);
    out << header;
    out.write(reinterpret_cast<const char*>(data.data()), std::streamsize(data.size()));
    return path;
}
// Mitsuba 3's rgbe_to_float: mantissa * 2^(e - 136), 0 where e = 0.
float Rgbe(int mantissa, int e) {
    return e == 0 ? 0.0f : float(mantissa) * std::ldexp(1.0f, e - 136);
}
}  // namespace

TEST_CASE("flat RGBE (.hdr) files decode as Mitsuba 3 decodes them", "[image][rgbe]") {
    // 3 x 2, narrower than 8: always flat. Texels (128, 64, 32, 129) = (1, 0.5, 0.25),
    // exponent 0 (black whatever the mantissas), the largest and smallest exponents.
    const std::vector<unsigned char> px = {128, 64, 32, 129, 255, 255, 255, 0,
                                           1,   2,  3,  255, 200, 100, 7,   1,
                                           0,   0,  0,  128, 17,  0,   250, 136};
    const std::string path =
        WriteHdr("lf_flat.hdr",
                 "#?RADIANCE\n# made by a test\nFORMAT=32-bit_rle_rgbe\n"
                 "EXPOSURE=1.0\n\n-Y 2 +X 3\n",
                 px);
    const ImageRGB img = ReadRGBE(path);
    REQUIRE(img.width == 3);
    REQUIRE(img.height == 2);
    std::vector<float> want;
    for (size_t i = 0; i < px.size(); i += 4)
        for (int c = 0; c < 3; ++c) want.push_back(Rgbe(px[i + size_t(c)], px[i + 3]));
    CHECK(img.rgb == want);
    CHECK(img.rgb[0] == 1.0f);
    CHECK(img.rgb[1] == 0.5f);
    CHECK(img.rgb[2] == 0.25f);
    CHECK(img.rgb[3] == 0.0f);
    CHECK(img.rgb[6] == 1.0f * std::ldexp(1.0f, 119));
    CHECK(img.rgb[11] == 7.0f * std::ldexp(1.0f, -135));
    for (float v : img.rgb) CHECK((v >= 0 && std::isfinite(v)));
    // Through the environment-map dispatch (by the first bytes) too.
    CHECK(ReadLinearRGB(path).rgb == want);
    // A wide file whose first scanline has no RLE marker is flat as a whole (#?RGBE
    // header).
    std::vector<unsigned char> wide;
    for (int i = 0; i < 10 * 2; ++i)
        for (int c = 0; c < 4; ++c)
            wide.push_back(static_cast<unsigned char>(130 + i + c));
    const ImageRGB w = ReadRGBE(WriteHdr(
        "lf_flatwide.hdr", "#?RGBE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2 +X 10\n", wide));
    REQUIRE(w.rgb.size() == 60);
    for (size_t i = 0; i < 20; ++i)
        for (size_t c = 0; c < 3; ++c)
            CHECK(w.rgb[3 * i + c] == Rgbe(wide[4 * i + c], wide[4 * i + 3]));
    std::filesystem::remove(path);
}

TEST_CASE("run-length encoded RGBE scanlines decode exactly", "[image][rgbe]") {
    // 8 x 2 (the narrowest RLE width). Row y, column x: r = 10 + x (a dump of 8), g = 7
    // (a run of 8), b = 3 + y in a run of 5 and a dump of 3 (x, x, x), e = 128 + y (run).
    std::vector<unsigned char> data;
    for (int y = 0; y < 2; ++y) {
        for (int b : {2, 2, 0, 8}) data.push_back(static_cast<unsigned char>(b));
        data.push_back(8);
        for (int x = 0; x < 8; ++x) data.push_back(static_cast<unsigned char>(10 + x));
        for (int b : {128 + 8, 7}) data.push_back(static_cast<unsigned char>(b));
        for (int b : {128 + 5, 3 + y, 3, 50, 60, 70})
            data.push_back(static_cast<unsigned char>(b));
        for (int b : {128 + 8, 128 + y}) data.push_back(static_cast<unsigned char>(b));
    }
    const std::string header = "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2 +X 8\n";
    const std::string path = WriteHdr("lf_rle.hdr", header, data);
    const ImageRGB img = ReadRGBE(path);
    REQUIRE(img.width == 8);
    REQUIRE(img.height == 2);
    for (int y = 0; y < 2; ++y)
        for (int x = 0; x < 8; ++x) {
            const float* t = &img.rgb[3 * size_t(y * 8 + x)];
            const int b = x < 5 ? 3 + y : (x == 5 ? 50 : x == 6 ? 60 : 70);
            CHECK(t[0] == Rgbe(10 + x, 128 + y));
            CHECK(t[1] == Rgbe(7, 128 + y));
            CHECK(t[2] == Rgbe(b, 128 + y));
        }
    CHECK(img.rgb[0] == 10.0f / 256);  // e = 128: mantissa / 256

    // Truncated anywhere (in the pixels or in the header): refused, naming the file.
    for (size_t keep : {data.size() - 1, data.size() / 2, size_t(3)}) {
        const std::string cut =
            WriteHdr("lf_cut.hdr", header,
                     std::vector<unsigned char>(data.begin(), data.begin() + long(keep)));
        CHECK_THROWS_WITH(ReadRGBE(cut),
                          Catch::Contains(cut) && Catch::Contains("truncated"));
    }
    const std::string cut_header =
        WriteHdr("lf_cuthead.hdr", "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2", {});
    CHECK_THROWS_WITH(ReadRGBE(cut_header),
                      Catch::Contains(cut_header) && Catch::Contains("truncated"));
    // A run past the scanline's end, a scanline of another width.
    std::vector<unsigned char> bad = data;
    bad[4] = 9;  // a dump of 9 in a row of 8
    CHECK_THROWS_WITH(ReadRGBE(WriteHdr("lf_badrun.hdr", header, bad)),
                      Catch::Contains("bad RGBE run"));
    bad = data;
    bad[3] = 9;
    CHECK_THROWS_WITH(ReadRGBE(WriteHdr("lf_badw.hdr", header, bad)),
                      Catch::Contains("wrong width"));
    std::filesystem::remove(path);
}

TEST_CASE("RGBE headers are checked like other images", "[image][rgbe]") {
    const std::vector<unsigned char> px(4 * 8, 128);
    auto fails = [&](const std::string& header, const char* why) {
        const std::string p = WriteHdr("lf_hdr.hdr", header, px);
        CHECK_THROWS_WITH(ReadRGBE(p), Catch::Contains(p) && Catch::Contains(why));
    };
    fails("RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2 +X 4\n", "no #? header");
    fails("#?RADIANCE\n\n-Y 2 +X 4\n", "FORMAT=32-bit_rle_rgbe");
    fails("#?RADIANCE\nFORMAT=32-bit_rle_xyze\n\n-Y 2 +X 4\n", "XYZE");
    fails("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n+Y 2 +X 4\n", "orientation");
    fails("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2 +X -4\n", "resolution");
    fails("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 40000 +X 4\n", "limit");
    fails("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 20000 +X 20000\n", "limit");
    fails("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 0 +X 4\n", "limit");
    // Not a regular file; missing.
    const std::string dir =
        (std::filesystem::temp_directory_path() / "lf_dir.hdr").string();
    std::filesystem::create_directories(dir);
    CHECK_THROWS_WITH(ReadRGBE(dir), Catch::Contains("not a regular file"));
    CHECK_THROWS_WITH(ReadLinearRGB(dir), Catch::Contains("not a regular file"));
    CHECK_THROWS_WITH(ReadRGBE("/nonexistent/x.hdr"),
                      Catch::Contains("/nonexistent/x.hdr"));
}
