// VCM and its modes (BPT, light tracing, merging only) against closed forms of their own
// (merging's disk, the mirrored caustic), against each other, and at the extremes of
// their settings. The analytic scenes every algorithm solves are in test_integrators.cpp.
#include <catch2/catch.hpp>
#include <cstdio>

#include "core/vcm.h"
#include "render_test_util.h"

using namespace lumenfarm;
using namespace lumenfarm::test;

namespace {

const Algorithm kBidirectional[] = {Algorithm::kLT, Algorithm::kBPT, Algorithm::kBPM,
                                    Algorithm::kVCM};

RenderSettings Settings(Algorithm a, int max_depth = 1000) {
    RenderSettings s;
    s.algorithm = a;
    s.max_depth = max_depth;
    s.seed = 5;
    s.radius = 0.05f;
    return s;
}

}  // namespace

TEST_CASE("octahedral directions round-trip within 1e-4 rad", "[vcm]") {
    for (float t = 0.01f; t < 3.14f; t += 0.37f)
        for (float p = 0; p < 6.28f; p += 0.41f) {
            const Vec3 d(std::sin(t) * std::cos(p), std::sin(t) * std::sin(p),
                         std::cos(t));
            // sin of the angle between them, which float resolves near zero.
            CHECK(Length(Cross(DecodeOct(EncodeOct(d)), d)) < 1e-4f);
        }
    CHECK(Dot(DecodeOct(EncodeOct(Vec3(0, 0, -1))), Vec3(0, 0, -1)) > 0.99999f);
    CHECK(Length(Cross(DecodeOct(EncodeOct(Vec3(0.6f, 0, -0.8f))),
                       Vec3(0.6f, 0, -0.8f))) > 0);
}

TEST_CASE("merging estimates the irradiance of a disk exactly at a fixed radius",
          "[vcm][merging]") {
    // A point light (I = 1) at height h = 1 above a large diffuse plane (a = 1/2) seen
    // straight down through a very narrow camera: the merged estimate at the foot of the
    // light is a / pi times the disk's mean irradiance 2 I (1 - h / sqrt(h^2 + r^2)) /
    // r^2.
    const char* scene_text = R"({"camera": {"type": "perspective", "eye": [0,2,0],
        "target": [0,0,0], "up": [0,0,-1], "fov": 0.01, "width": 64, "height": 64},
      "materials": {"Half": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]}},
      "shapes": [{"type": "rectangle", "material": "Half",
        "transform": [10,0,0,0, 0,0,10,0, 0,-10,0,0, 0,0,0,1]}],
      "lights": [{"type": "point", "position": [0,1,0], "intensity": [1,1,1]}]})";
    const Scene scene = ParseScene(scene_text, "plane.json");
    const double scene_radius = 0.5 * std::sqrt(20.0 * 20.0 + 20.0 * 20.0);
    // Photons in the disk per iteration grow as r^2: iterations keep the error bars
    // alike.
    const struct {
        double r, E;
        int iterations;
    } cases[] = {{0.1, 0.99256, 600}, {0.5, 0.84458, 60}, {1.0, 0.58579, 30}};
    for (auto [r, E, iterations] : cases) {
        RenderSettings s = Settings(Algorithm::kBPM, 2);
        s.radius = float(r / scene_radius);
        s.alpha = 1;  // the radius stays fixed
        const Estimate e = RenderMean(scene, s, iterations);
        const double expected = 0.5 / 3.14159265358979 * E;
        INFO("r = " << r << ": " << e.mean << " +- " << e.stderr_ << " expected "
                    << expected);
        CHECK(Agrees(e, expected, 5, 1e-3));
        CHECK(e.stderr_ < 0.02 * expected);
        // Sensitive enough to tell the radii apart (their values differ by 15% and more).
        CHECK_FALSE(Agrees(e, expected * 1.1, 5, 1e-3));
    }
}

TEST_CASE("only merging sees a caustic viewed in a mirror (SDS paths)", "[vcm][sds]") {
    // A point light just under a small downward-facing mirror lights the floor directly
    // and, through the mirror, as a virtual light at height 2.1. The camera sees the
    // floor only in the mirror, so the reflected part (L S D S E) has no estimator in PT
    // or BPT.
    const char* scene_text = R"({"camera": {"type": "perspective", "eye": [0,1,0],
        "target": [0,2,0], "up": [0,0,-1], "fov": 2, "width": 64, "height": 64},
      "materials": {"Floor": {"type": "diffuse", "reflectance": [0.2,0.2,0.2]},
                    "Mirror": {"type": "conductor"}},
      "shapes": [
        {"type": "rectangle", "material": "Floor",
         "transform": [10,0,0,0, 0,0,10,0, 0,-10,0,0, 0,0,0,1]},
        {"type": "rectangle", "material": "Mirror",
         "transform": [0.3,0,0,0, 0,0,-0.3,2, 0,0.3,0,0, 0,0,0,1]}],
      "lights": [{"type": "point", "position": [0,1.9,0], "intensity": [1,1,1]}]})";
    const Scene scene = ParseScene(scene_text, "sds.json");
    const double a_pi = 0.2 / 3.14159265358979;
    const double direct = a_pi / (1.9 * 1.9), caustic = a_pi / (2.1 * 2.1);
    RenderSettings s = Settings(Algorithm::kPT, 8);
    const Estimate pt = RenderMean(scene, s, 100);
    s.algorithm = Algorithm::kBPT;
    const Estimate bpt = RenderMean(scene, s, 100);
    s.algorithm = Algorithm::kVCM;
    s.radius = float(0.1 / (0.5 * std::sqrt(20.0 * 20.0 + 2.0 * 2.0 + 20.0 * 20.0)));
    s.alpha = 1;
    const Estimate vcm = RenderMean(scene, s, 400);
    INFO("pt " << pt.mean << " bpt " << bpt.mean << " +- " << bpt.stderr_ << " vcm "
               << vcm.mean << " +- " << vcm.stderr_ << "; direct " << direct
               << " caustic " << caustic);
    // PT and BPT agree and see the direct light only (plus interreflections, under 2%).
    CHECK(Agrees(bpt, pt.mean, 5, 1e-3));
    CHECK(pt.mean == Approx(direct).epsilon(0.02));
    // VCM adds the caustic: within its error bar and the 3% the disk blur and the
    // mirror-floor interreflections can add.
    const double diff = vcm.mean - pt.mean;
    CHECK(diff > 10 * std::sqrt(vcm.stderr_ * vcm.stderr_ + pt.stderr_ * pt.stderr_));
    CHECK(std::fabs(diff - caustic) <= 5 * vcm.stderr_ + 0.03 * caustic);
}

TEST_CASE("bidirectional iterations are bit-identical with 1 and 2 threads",
          "[vcm][determinism]") {
    const Scene scene = LoadScene(std::string(LUMENFARM_TEST_SCENES) + "/mixed.json");
    for (Algorithm a : kBidirectional) {
        INFO(AlgorithmName(a));
        RenderSettings st = Settings(a, 12);
        st.width = 41;
        st.height = 29;
        RenderContext ctx(scene, st);
        auto i1 = MakeIntegrator(ctx), i2 = MakeIntegrator(ctx);
        tbb::task_arena one(1), two(2);
        Film f1(41, 29), f2(41, 29);
        for (uint64_t it = 0; it < 3; ++it) {
            i1->RunIteration(it, f1, one);
            i2->RunIteration(it, f2, two);
        }
        CHECK(f1.sums() == f2.sums());
        CHECK(f1.AllFinite());
        CHECK(i1->stats().invalid_samples == 0);
        double total = 0;
        for (double v : f1.sums()) total += v;
        CHECK(total > 0);
    }
}

// At this size the light pass traces its shadow rays to the camera in groups of two
// chunks of light paths (core/vcm_light.cpp), in image order: the splats must still
// land in the same order for any thread count.
TEST_CASE("light tracing in groups of chunks is bit-identical with 1 and 2 threads",
          "[vcm][determinism]") {
    const Scene scene = LoadScene(std::string(LUMENFARM_TEST_SCENES) + "/mixed.json");
    for (Algorithm a : {Algorithm::kLT, Algorithm::kBPT}) {
        INFO(AlgorithmName(a));
        RenderSettings st = Settings(a, 6);
        st.width = 320;
        st.height = 208;  // 130 chunks of 512 light paths
        RenderContext ctx(scene, st);
        auto i1 = MakeIntegrator(ctx), i2 = MakeIntegrator(ctx);
        tbb::task_arena one(1), two(2);
        Film f1(st.width, st.height), f2(st.width, st.height);
        i1->RunIteration(0, f1, one);
        i2->RunIteration(0, f2, two);
        CHECK(f1.sums() == f2.sums());
        CHECK(i1->stats().rays == i2->stats().rays);
        CHECK(i1->stats().light_vertices == i2->stats().light_vertices);
        CHECK(i1->stats().invalid_samples == 0);
        double total = 0;
        for (double v : f1.sums()) total += v;
        CHECK(total > 0);
    }
}

TEST_CASE("numerically stable at the extremes", "[vcm][extremes]") {
    auto finite_run = [](const Scene& scene, RenderSettings s, int iterations) {
        RenderContext ctx(scene, s);
        auto integ = MakeIntegrator(ctx);
        tbb::task_arena arena(2);
        Film film(ctx.settings.width, ctx.settings.height);
        for (int i = 0; i < iterations; ++i)
            integ->RunIteration(uint64_t(i), film, arena);
        CHECK(film.AllFinite());
        CHECK(integ->stats().invalid_samples == 0);
        return film;
    };
    const Scene mixed = LoadScene(std::string(LUMENFARM_TEST_SCENES) + "/mixed.json");
    SECTION("merge radius 1e-6 of the scene") {
        RenderSettings s = Settings(Algorithm::kVCM, 16);
        s.radius = 1e-6f;
        finite_run(mixed, s, 3);
        s.algorithm = Algorithm::kBPM;
        finite_run(mixed, s, 3);
    }
    SECTION("merge radius 1e3 of the scene is refused with a reason") {
        RenderSettings s = Settings(Algorithm::kVCM);
        s.radius = 1e3f;
        CHECK_THROWS_WITH(ValidateSettings(s), Catch::Contains("--radius"));
        s.radius = 1.0f;  // the largest accepted: merges everything, stays finite
        s.width = 16;
        s.height = 12;
        finite_run(mixed, s, 2);
    }
    SECTION("path length 1 and 1000") {
        for (Algorithm a : kBidirectional) {
            INFO(AlgorithmName(a));
            finite_run(mixed, Settings(a, 1), 2);
            finite_run(mixed, Settings(a, 1000), 2);
        }
    }
    SECTION("grazing camera") {
        // Looking along the floor of the mixed scene, almost parallel to it.
        std::string text = ReadFile(std::string(LUMENFARM_TEST_SCENES) + "/mixed.json");
        const std::string from = R"("eye": [0, 1, 4], "target": [0, 0.8, 0])";
        REQUIRE(text.find(from) != std::string::npos);
        const size_t at = text.find(from);
        text = text.substr(0, at) + R"("eye": [0, 1e-4, 4], "target": [0, 0, -100])" +
               text.substr(at + from.size());
        const Scene grazing =
            ParseScene(text, std::string(LUMENFARM_TEST_SCENES) + "/g.json");
        for (Algorithm a : kBidirectional) finite_run(grazing, Settings(a, 16), 2);
    }
}

TEST_CASE("PT, LT, BPT, VCM and merging-only VCM agree on the Cornell box",
          "[vcm][agreement]") {
    // Region means per channel, each iteration one sample: every algorithm must agree
    // with PT within 5 combined standard errors.
    const Scene scene = LoadScene(std::string(LUMENFARM_SCENES) + "/cornell-box.json");
    struct Fraction {
        const char* name;
        float x0, y0, x1, y1;  // fractions of the image (tools/compare_regions.py)
    };
    const Fraction fractions[] = {{"left", 0.3016f, 0.3053f, 0.3359f, 0.6947f},
                                  {"right", 0.6641f, 0.3063f, 0.6984f, 0.6937f},
                                  {"back", 0.3547f, 0.3063f, 0.6453f, 0.4395f},
                                  {"ceiling", 0.3274f, 0.2313f, 0.6726f, 0.2541f},
                                  {"tall box", 0.4149f, 0.4657f, 0.4820f, 0.7218f},
                                  {"short box", 0.5008f, 0.6188f, 0.5968f, 0.7458f}};
    const int W = 128, H = 96, iterations = 120;
    std::vector<Region> regions;
    for (const Fraction& g : fractions)
        regions.push_back({g.name, int(g.x0 * W), int(g.y0 * H), int(std::ceil(g.x1 * W)),
                           int(std::ceil(g.y1 * H))});
    auto run = [&](Algorithm a) {
        RenderSettings s;
        s.algorithm = a;
        s.width = W;
        s.height = H;
        s.seed = 21;
        s.max_depth = 64;
        s.radius = 0.01f;
        return RegionMeans(scene, s, iterations, regions.data(), regions.size());
    };
    const auto pt = run(Algorithm::kPT);
    for (Algorithm a : kBidirectional) {
        const auto e = run(a);
        for (size_t i = 0; i < e.size(); ++i) {
            const double se =
                std::sqrt(e[i].stderr_ * e[i].stderr_ + pt[i].stderr_ * pt[i].stderr_);
            INFO(AlgorithmName(a)
                 << " " << regions[i / 3].name << " channel " << i % 3 << ": "
                 << e[i].mean << " vs pt " << pt[i].mean << " (se " << se << ")");
            CHECK(std::fabs(e[i].mean - pt[i].mean) <= 5 * se);
            // Informative error bars: a 10% bias would not hide in them (the red wall's
            // blue and the ceiling and boxes are too dark or small to ask this of).
            if (i / 3 < 3 && i % 3 == 0) CHECK(5 * se < 0.1 * pt[i].mean);
        }
    }
}
