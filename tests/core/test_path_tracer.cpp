// The path tracer's determinism and its settings (its closed-form answers are in
// test_integrators.cpp, with every other algorithm's).
#include <algorithm>
#include <catch2/catch.hpp>
#include <cstdio>
#include <numeric>
#include <random>

#include "core/path_tracer.h"
#include "render_test_util.h"

using namespace lumenfarm;
using namespace lumenfarm::test;

namespace {

RenderSettings Settings(int max_depth) {
    RenderSettings s;
    s.max_depth = max_depth;
    s.seed = 11;
    return s;
}

}  // namespace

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
        for (int p : order)
            c.Add(p % 37, p / 37, pt.Li(uint64_t(it), p % 37, p / 37, rays));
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
