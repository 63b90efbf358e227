// VertexCM's camera pass traces a tile's camera paths together (core/vcm_camera.cpp):
// what a path adds must not depend on which paths share its stream. Tiles of 1, 4 and 64
// pixels a side give every path other companions, other packets and another order of
// its light sub-path's restoration; every pixel must come out the same. Embree's packet
// kernel may answer a rare ray differently from another packet (accel.h: about 1 in 2e6
// rays on the Cornell box), so a few pixels in a thousand may differ; a path credited
// with another path's connection, or a light vertex restored in another path's slot,
// changes almost all of them.
#include <catch2/catch.hpp>

#include "core/vcm.h"
#include "render_test_util.h"

using namespace lumenfarm;
using namespace lumenfarm::test;

namespace {

std::vector<double> Render(const Scene& scene, Algorithm a, int tile_size) {
    RenderSettings s;
    s.algorithm = a;
    s.max_depth = 12;
    s.seed = 9;
    s.radius = 0.05f;
    s.width = 41;
    s.height = 29;
    s.tile_size = tile_size;
    RenderContext ctx(scene, s);
    auto integrator = MakeIntegrator(ctx);
    tbb::task_arena arena(2);
    Film film(s.width, s.height);
    for (uint64_t it = 0; it < 2; ++it) integrator->RunIteration(it, film, arena);
    return film.sums();
}

}  // namespace

TEST_CASE("a camera path's estimate does not depend on the paths traced with it",
          "[vcm][determinism]") {
    const Scene scene = LoadScene(std::string(LUMENFARM_TEST_SCENES) + "/mixed.json");
    for (Algorithm a : {Algorithm::kBPT, Algorithm::kBPM, Algorithm::kVCM}) {
        INFO(AlgorithmName(a));
        const std::vector<double> base = Render(scene, a, 4);
        double total = 0;
        for (double v : base) total += v;
        CHECK(total > 0);
        for (int tile : {1, 64}) {
            INFO("tile size " << tile);
            const std::vector<double> other = Render(scene, a, tile);
            REQUIRE(other.size() == base.size());
            size_t differ = 0;
            for (size_t p = 0; p < base.size(); p += 3)
                if (base[p] != other[p] || base[p + 1] != other[p + 1] ||
                    base[p + 2] != other[p + 2])
                    ++differ;
            CHECK(differ * 200 <= base.size() / 3);  // at most 0.5 % of the pixels
        }
    }
}
