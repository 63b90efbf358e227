// The path tracer against closed-form answers, at any scene scale, and its determinism.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdio>
#include <numeric>
#include <random>

#include "core/path_tracer.h"
#include "render_test_util.h"

using namespace lumenfarm;
using namespace lumenfarm::test;

namespace {

// (The scaled scenes scale the camera's clipping planes too: Mitsuba's defaults 1e-2 and 1e4
// times the scene's size.)
// A diffuse sphere of albedo 1/2 seen from inside, lit by a point light of intensity
// pi r^2 at its centre: the direct irradiance is pi everywhere, so one bounce leaves radiance
// a E / pi = 1/2, and the interreflections sum the series 1/2 + 1/4 + ... = a / (1 - a) = 1.
std::string FurnacePoint(double r) {
    const double I = 3.14159265358979 * r * r;
    return R"({"camera": {"type": "perspective", "eye": [0,0,0], "target": [0,0,-1],
        "up": [0,1,0], "fov": 70, "near_clip": )" + Num(1e-2 * r) +
           R"(, "far_clip": )" + Num(1e4 * r) + R"(, "width": 12, "height": 8},
      "materials": {"Half": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]}},
      "shapes": [{"type": "sphere", "center": [0,0,0], "radius": )" + Num(r) +
           R"(, "flip_normals": true, "material": "Half"}],
      "lights": [{"type": "point", "position": [0,0,0], "intensity": [)" +
           Num(I) + "," + Num(I) + "," + Num(I) + "]}]}";
}

// A closed room whose walls all emit Le = 1 and reflect a = 1/2: the radiance is the same
// everywhere and solves L = Le + a L, so L = Le / (1 - a) = 2. Walls are rectangles (mesh
// emitters, NEE with MIS) or one emissive sphere.
std::string EmissiveBox(double s) {
    const std::string S = Num(s);
    auto rect = [&](const std::string& m) {
        return R"({"type": "rectangle", "material": "Half", "transform": [)" + m +
               R"(], "emitter": {"type": "area", "radiance": [1,1,1]}})";
    };
    return R"({"camera": {"type": "perspective", "eye": [0,0,0], "target": [0.3,0.2,-1],
        "up": [0,1,0], "fov": 100, "near_clip": )" + Num(1e-2 * s) +
           R"(, "far_clip": )" + Num(1e4 * s) + R"(, "width": 12, "height": 8},
      "materials": {"Half": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]}},
      "shapes": [)" +
           rect(S + ",0,0,0, 0," + S + ",0,0, 0,0," + S + ",-" + S + ", 0,0,0,1") + "," +
           rect(S + ",0,0,0, 0,-" + S + ",0,0, 0,0,-" + S + "," + S + ", 0,0,0,1") + "," +
           rect("0,0," + S + ",-" + S + ", " + S + ",0,0,0, 0," + S + ",0,0, 0,0,0,1") + "," +
           rect("0,0,-" + S + "," + S + ", 0," + S + ",0,0, " + S + ",0,0,0, 0,0,0,1") + "," +
           rect(S + ",0,0,0, 0,0," + S + ",-" + S + ", 0,-" + S + ",0,0, 0,0,0,1") + "," +
           rect(S + ",0,0,0, 0,0,-" + S + "," + S + ", 0," + S + ",0,0, 0,0,0,1") + "]}";
}

std::string EmissiveSphere() {
    return R"({"camera": {"type": "perspective", "eye": [0.2,0.1,0], "target": [0,0,-1],
        "up": [0,1,0], "fov": 70, "width": 12, "height": 8},
      "materials": {"Half": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]}},
      "shapes": [{"type": "sphere", "center": [0,0,0], "radius": 1, "flip_normals": true,
        "material": "Half", "emitter": {"type": "area", "radiance": [1,1,1]}}]})";
}

RenderSettings Settings(int max_depth) {
    RenderSettings s;
    s.max_depth = max_depth;
    s.seed = 11;
    return s;
}

}  // namespace

TEST_CASE("furnace sphere with a point light at its centre", "[pt][analytic]") {
    const Scene scene = ParseScene(FurnacePoint(1), "furnace.json");
    // Segments: camera -> wall -> light is 2 segments (direct only), each bounce adds one.
    CHECK(Agrees(RenderMean(scene, Settings(1), 8), 0.0));
    const Estimate d2 = RenderMean(scene, Settings(2), 16);
    INFO("depth 2: " << d2.mean << " +- " << d2.stderr_);
    CHECK(Agrees(d2, 0.5));
    const Estimate d3 = RenderMean(scene, Settings(3), 16);
    INFO("depth 3: " << d3.mean << " +- " << d3.stderr_);
    CHECK(Agrees(d3, 0.75));
    const Estimate inf = RenderMean(scene, Settings(1000), 400);
    INFO("unbounded: " << inf.mean << " +- " << inf.stderr_);
    CHECK(Agrees(inf, 1.0));
    // The test can fail: a wrong answer by 1% would be far outside the error bar.
    CHECK(inf.stderr_ < 0.002);
    CHECK_FALSE(Agrees(inf, 1.01));
}

TEST_CASE("furnace at scene scales 1e-3 and 1e4", "[pt][analytic][scale]") {
    for (double r : {1e-3, 1e4}) {
        INFO("radius " << r);
        const Scene scene = ParseScene(FurnacePoint(r), "furnace.json");
        CHECK(Agrees(RenderMean(scene, Settings(2), 8), 0.5));
        const Estimate e = RenderMean(scene, Settings(1000), 200);
        INFO(e.mean << " +- " << e.stderr_);
        CHECK(Agrees(e, 1.0));
    }
}

TEST_CASE("emissive diffuse enclosure: L = Le / (1 - a)", "[pt][analytic]") {
    for (double s : {1.0, 1e-3, 1e4}) {
        INFO("box half-size " << s);
        const Scene box = ParseScene(EmissiveBox(s), "box.json");
        CHECK(Agrees(RenderMean(box, Settings(1), 4), 1.0));  // only the walls seen directly
        const Estimate e = RenderMean(box, Settings(1000), 300);
        INFO(e.mean << " +- " << e.stderr_);
        CHECK(Agrees(e, 2.0));
        CHECK(e.stderr_ < 0.01);
    }
    const Estimate sph = RenderMean(ParseScene(EmissiveSphere(), "s.json"), Settings(1000), 300);
    INFO("sphere " << sph.mean << " +- " << sph.stderr_);
    CHECK(Agrees(sph, 2.0));
    // With d segments the series stops: sum_{k<d} a^k = 2 (1 - 2^-d).
    const Estimate d3 = RenderMean(ParseScene(EmissiveBox(1), "b.json"), Settings(3), 200);
    CHECK(Agrees(d3, 1.75));
}

TEST_CASE("an iteration is bit-identical with 1 and 2 threads and in any pixel order",
          "[pt][determinism]") {
    const Scene scene = LoadScene(std::string(LUMENFARM_TEST_SCENES) + "/mixed.json");
    RenderSettings st = Settings(64);
    st.width = 37;  // not a multiple of the tile size
    st.height = 23;
    RenderContext ctx(scene, st);
    PathTracer pt(ctx);
    tbb::task_arena one(1), two(2);
    Film a(37, 23), b(37, 23);
    for (uint64_t it = 0; it < 6; ++it) {
        pt.RunIteration(it, a, one);
        pt.RunIteration(it, b, two);
    }
    CHECK(a.sums() == b.sums());
    double total = 0;
    for (double v : a.sums()) total += v;
    CHECK(total > 0);
    CHECK(a.AllFinite());

    // Pixels evaluated one by one in a shuffled order, iterations backwards.
    std::vector<int> order(37 * 23);
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), std::mt19937(5));
    Film c(37, 23);
    uint64_t rays = 0;
    for (int it = 5; it >= 0; --it)
        for (int p : order) c.Add(p % 37, p / 37, pt.Li(uint64_t(it), p % 37, p / 37, rays));
    // Same values; the per-pixel sums differ only by the order of the six additions.
    for (size_t i = 0; i < a.sums().size(); ++i)
        CHECK(c.sums()[i] == Approx(a.sums()[i]).epsilon(1e-12).margin(1e-12));
    CHECK(pt.stats().invalid_samples == 0);
}

TEST_CASE("settings that make no sense are refused", "[pt]") {
    RenderSettings s;
    s.max_depth = 0;
    CHECK_THROWS_WITH(ValidateSettings(s), Catch::Contains("--max-depth"));
    s.max_depth = 70000;
    CHECK_THROWS_AS(ValidateSettings(s), std::invalid_argument);
    s.max_depth = 5;
    s.alpha = 0;
    CHECK_THROWS_WITH(ValidateSettings(s), Catch::Contains("--alpha"));
    CHECK_THROWS_WITH(ParseAlgorithm("mlt"), Catch::Contains("mlt"));
    CHECK(ParseAlgorithm("vcm") == Algorithm::kVCM);
}
