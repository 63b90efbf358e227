// Every scene in scenes/ loads and renders finite images with every algorithm. The meshes
// and textures live in the assets folder (LUMENFARM_ASSETS, which deploy/test.sh points
// at
// ../shared/scenes); without it the scenes that need assets are reported and skipped.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "core/integrator.h"
#include "core/scene.h"

using namespace lumenfarm;
namespace fs = std::filesystem;

TEST_CASE("every scene in scenes/ loads and renders finite images with PT, BPT and VCM",
          "[scenes]") {
    const char* assets = std::getenv("LUMENFARM_ASSETS");
    const bool have_assets = assets && *assets && fs::is_directory(assets);
    int rendered = 0;
    for (const auto& entry : fs::directory_iterator(LUMENFARM_SCENES)) {
        if (entry.path().extension() != ".json") continue;
        const std::string path = entry.path().string();
        INFO(path);
        Scene scene;
        try {
            scene = LoadScene(path);
        } catch (const SceneError& e) {
            // Only a missing asset is excusable, and only without an assets folder.
            const bool missing =
                std::string(e.what()).find("not found") != std::string::npos;
            if (missing && !have_assets) {
                WARN("skipped (set LUMENFARM_ASSETS): " << e.what());
                continue;
            }
            FAIL(e.what());
        }
        for (Algorithm a : {Algorithm::kPT, Algorithm::kBPT, Algorithm::kVCM}) {
            RenderSettings s;
            s.algorithm = a;
            s.width = 32;
            s.height = 24;
            s.seed = 3;
            RenderContext ctx(scene, s);
            auto integ = MakeIntegrator(ctx);
            tbb::task_arena arena(2);
            Film film(s.width, s.height);
            integ->RunIteration(0, film, arena);
            integ->RunIteration(1, film, arena);
            bool finite = true;
            double sum = 0;
            for (double v : film.sums()) {
                finite &= std::isfinite(v);
                sum += v;
            }
            INFO(AlgorithmName(a));
            CHECK(finite);
            CHECK(integ->stats().invalid_samples == 0);
            CHECK(sum > 0);  // some light reaches the camera
        }
        ++rendered;
    }
    CHECK(rendered >= 1);  // at least the Cornell box, which needs no assets
}
