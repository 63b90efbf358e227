// The environment map: its lookup and sampling agree, and the integrators reproduce the
// irradiance it casts on a plane under a non-uniform, rotated sky (the spheres under a
// constant sky are analytic scenes of test_integrators.cpp).
#include <catch2/catch.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "core/bsdf.h"
#include "core/envmap.h"
#include "core/image_io.h"
#include "core/rng.h"
#include "render_test_util.h"

using namespace lumenfarm;
using namespace lumenfarm::test;
namespace fs = std::filesystem;

namespace {

// A sky with a bright band and an azimuthal variation, so that importance sampling
// matters.
ImageRGB SkyImage(int w, int h) {
    ImageRGB img{w, h, {}};
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const float v = (y + 0.5f) / h, u = (x + 0.5f) / w;
            const float band = std::exp(-50 * (v - 0.3f) * (v - 0.3f)) * 8;
            const float az = 0.5f + 0.5f * std::cos(2 * kPi * u);
            img.rgb.push_back(0.2f + band * az);
            img.rgb.push_back(0.3f + band * az * 0.8f);
            img.rgb.push_back(0.5f + band * az * 0.5f);
        }
    return img;
}

std::string WriteSky(const ImageRGB& img, const std::string& name) {
    const std::string path = (fs::temp_directory_path() / name).string();
    WriteEXR(path, img);
    return path;
}

// Rotation by 30 degrees about z then 50 about y, row-major.
const char* kRotation =
    "[0.55667, -0.32139, 0.76604, 0, 0.5, 0.86603, 0, 0, -0.66341, 0.38302, 0.64279, 0, "
    "0, 0, 0, 1]";

Transform RotationTransform() {
    const double m[12] = {0.55667, -0.32139, 0.76604,  0,       0.5,     0.86603,
                          0,       0,        -0.66341, 0.38302, 0.64279, 0};
    Transform t;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) t.m[r][c] = m[4 * r + c];
    return t;
}

}  // namespace

TEST_CASE("envmap sampling matches its pdf and its lookup", "[envmap]") {
    const ImageRGB img = SkyImage(32, 16);
    const EnvMap env(img.width, img.height, img.rgb, RotationTransform(), 1.5f);
    // (1) The pdf integrates to one over the sphere; (2) Eval / pdf has the mean of the
    // integral of Eval, measured against a fine midpoint quadrature.
    double pdf_sum = 0, ratio_sum = 0, ratio_sum2 = 0;
    const int n = 200000;
    int failed = 0;
    for (int i = 0; i < n; ++i) {
        Sampler s(StreamKey(9, 0, StreamPurpose::kTest, uint64_t(i)));
        pdf_sum += 4 * kPi * env.PdfW(SampleUniformSphere(s.Get1D(), s.Get1D()));
        float pdf;
        const Vec3 w = env.Sample(s.Get1D(), s.Get1D(), pdf);
        if (!(pdf > 0)) {  // only within float resolution of the poles
            ++failed;
            continue;
        }
        CHECK(env.PdfW(w) == Approx(pdf).epsilon(2e-3));
        const double r = env.Eval(w).y / pdf;
        ratio_sum += r;
        ratio_sum2 += r * r;
    }
    double integral = 0;
    const int nt = 400, np = 800;
    for (int j = 0; j < nt; ++j)
        for (int i = 0; i < np; ++i) {
            const double t = (j + 0.5) * kPi / nt, p = (i + 0.5) * 2 * kPi / np;
            const Vec3 w(float(std::sin(t) * std::cos(p)), float(std::cos(t)),
                         float(std::sin(t) * std::sin(p)));
            integral += env.Eval(w).y * std::sin(t) * (kPi / nt) * (2 * kPi / np);
        }
    CHECK(failed < n / 10000);
    CHECK(pdf_sum / n == Approx(1.0).margin(0.02));
    const double mean = ratio_sum / n;
    const double se = std::sqrt((ratio_sum2 / n - mean * mean) / n);
    INFO("MC " << mean << " +- " << se << " quadrature " << integral);
    CHECK(std::fabs(mean - integral) < 5 * se + 1e-3 * integral);
}

TEST_CASE("a plane under a rotated, non-uniform sky gets its irradiance", "[envmap]") {
    const ImageRGB img = SkyImage(64, 32);
    const std::string sky = WriteSky(img, "lf_band_sky.exr");
    const EnvMap env(img.width, img.height, img.rgb, RotationTransform(), 1.0f);
    // E = integral over the upper hemisphere of L cos(theta), by quadrature.
    double E = 0;
    const int nt = 300, np = 600;
    for (int j = 0; j < nt; ++j)
        for (int i = 0; i < np; ++i) {
            const double t = (j + 0.5) * (kPi / 2) / nt, p = (i + 0.5) * 2 * kPi / np;
            const Vec3 w(float(std::sin(t) * std::cos(p)), float(std::cos(t)),
                         float(std::sin(t) * std::sin(p)));
            E += env.Eval(w).y * std::cos(t) * std::sin(t) * (kPi / 2 / nt) *
                 (2 * kPi / np);
        }
    const double expected = 0.5 / kPi * E;
    const std::string text =
        R"({"camera": {"type": "perspective", "eye": [0,2,0], "target": [0,0,0],
        "up": [0,0,-1], "fov": 1, "width": 32, "height": 32},
      "materials": {"Half": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]}},
      "shapes": [{"type": "rectangle", "material": "Half",
                  "transform": [1,0,0,0, 0,0,1,0, 0,-1,0,0, 0,0,0,1]}],
      "lights": [{"type": "envmap", "file": ")" +
        sky + R"(", "transform": )" + kRotation + "}]}";
    // Nothing blocks the plane's upper hemisphere, so the irradiance is the same all over
    // it and a wide camera must see it everywhere too. The plane is small (the scene
    // radius sets the environment's emission disk), so light tracing carries real weight
    // there.
    std::string wide = text;
    const std::string narrow = R"("eye": [0,2,0], "target": [0,0,0],
        "up": [0,0,-1], "fov": 1,)";
    REQUIRE(wide.find(narrow) != std::string::npos);
    wide = wide.substr(0, wide.find(narrow)) + R"("eye": [0,0.3,0], "target": [0,0,0],
        "up": [0,0,-1], "fov": 120,)" +
           wide.substr(wide.find(narrow) + narrow.size());
    const std::string* variants[] = {&text, &wide};
    for (const std::string* variant : variants) {
        const Scene scene = ParseScene(*variant, "plane.json");
        for (Algorithm a : {Algorithm::kPT, Algorithm::kBPT, Algorithm::kVCM}) {
            RenderSettings s;
            s.algorithm = a;
            s.seed = 4;
            s.max_depth = 2;
            const Estimate e = RenderMean(scene, s, 100);
            INFO((variant == &wide ? "wide " : "narrow ")
                 << AlgorithmName(a) << ": " << e.mean << " +- " << e.stderr_
                 << " expected " << expected);
            CHECK(Agrees(e, expected, 5, 2e-3));
            CHECK(e.stderr_ < 0.02 * expected);
        }
    }
}

TEST_CASE("envmap scene errors name the field", "[envmap][scene]") {
    const std::string sky =
        WriteSky(ImageRGB{4, 4, std::vector<float>(48, 1.0f)}, "lf_e.exr");
    auto scene = [&](const std::string& light) {
        return R"({"camera": {"type": "perspective", "eye": [0,0,3], "target": [0,0,0],
            "up": [0,1,0], "fov": 10, "width": 4, "height": 4},
          "materials": {"M": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]}},
          "shapes": [{"type": "sphere", "center": [0,0,0], "radius": 1, "material": "M"}],
          "lights": [)" +
               light + "]}";
    };
    CHECK_THROWS_WITH(
        ParseScene(scene(R"({"type": "envmap", "file": ")" + sky +
                         R"(", "transform": [2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]})"),
                   "/tmp/s.json"),
        Catch::Contains("lights[0].transform") && Catch::Contains("rotation"));
    CHECK_THROWS_WITH(
        ParseScene(scene(R"({"type": "envmap", "file": "nope.exr"})"), "/tmp/s.json"),
        Catch::Contains("lights[0].file") && Catch::Contains("nope.exr"));
    CHECK_THROWS_WITH(
        ParseScene(scene(R"({"type": "envmap", "file": ")" + sky + R"(", "gain": 2})"),
                   "/tmp/s.json"),
        Catch::Contains("lights[0].gain"));
}

TEST_CASE("an RGBE (.hdr) envmap loads; a truncated one is refused naming the file",
          "[envmap][scene][rgbe]") {
    // 4 x 3 flat texels (128, 128, 128, 129): radiance 1 everywhere.
    const std::string hdr =
        (std::filesystem::temp_directory_path() / "lf_env.hdr").string();
    const std::string header = "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 3 +X 4\n";
    {
        std::ofstream out(hdr, std::ios::binary);
        out << header;
        for (int i = 0; i < 12; ++i) out << "\x80\x80\x80\x81";
    }
    const std::string text = R"({"camera": {"type": "perspective", "eye": [0,0,3],
        "target": [0,0,0], "up": [0,1,0], "fov": 10, "width": 4, "height": 4},
      "materials": {"M": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]}},
      "shapes": [{"type": "sphere", "center": [0,0,10], "radius": 0.1, "material": "M"}],
      "lights": [{"type": "envmap", "file": ")" +
                             hdr + R"("}]})";
    const Scene scene = ParseScene(text, "/tmp/s.json");
    RenderSettings s;
    s.max_depth = 1;
    CHECK(RenderMean(scene, s, 2).mean == Approx(1.0).epsilon(1e-6));
    {
        std::ofstream out(hdr, std::ios::binary);
        out << header << "\x80\x80\x80\x81";
    }
    CHECK_THROWS_WITH(ParseScene(text, "/tmp/s.json"),
                      Catch::Contains("lights[0].file") && Catch::Contains(hdr) &&
                          Catch::Contains("truncated"));
    std::filesystem::remove(hdr);
}
