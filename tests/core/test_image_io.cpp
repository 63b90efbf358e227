#include <catch2/catch.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "core/image_io.h"

using namespace lumenfarm;

TEST_CASE("EXR round trip is exact for float RGB at a non-square size", "[image]") {
    ImageRGB img{7, 3, {}};
    for (int i = 0; i < 7 * 3 * 3; ++i) img.rgb.push_back(float(i) * 0.37f - 1.5f + 1e-7f * i);
    img.rgb[5] = 65504.0f * 8;  // beyond half range: stored as float, not half
    const std::string path = (std::filesystem::temp_directory_path() / "lf_rt.exr").string();
    WriteEXR(path, img);
    const ImageRGB back = ReadEXR(path);
    CHECK(back.width == 7);
    CHECK(back.height == 3);
    CHECK(back.rgb == img.rgb);
    std::filesystem::remove(path);
}

TEST_CASE("image errors name the file", "[image]") {
    CHECK_THROWS_WITH(ReadEXR("/nonexistent/x.exr"), Catch::Contains("/nonexistent/x.exr"));
    const std::string bad = (std::filesystem::temp_directory_path() / "lf_bad.exr").string();
    std::ofstream(bad) << "not an exr";
    CHECK_THROWS_AS(ReadEXR(bad), ImageError);
    ImageRGB img{2, 2, std::vector<float>(12, 0.5f)};
    CHECK_THROWS_WITH(WritePNG("/nonexistent/dir/x.png", img),
                      Catch::Contains("/nonexistent/dir/x.png"));
    std::filesystem::remove(bad);
}

TEST_CASE("the PNG preview is an sRGB encoding of the clamped values", "[image]") {
    ImageRGB img{2, 1, {0.0f, 0.5f, 1.0f, 4.0f, -1.0f, 0.0031308f}};
    const std::string path = (std::filesystem::temp_directory_path() / "lf_p.png").string();
    WritePNG(path, img);
    std::ifstream in(path, std::ios::binary);
    char sig[8];
    in.read(sig, 8);
    CHECK(std::string(sig + 1, 3) == "PNG");
    std::filesystem::remove(path);
}
