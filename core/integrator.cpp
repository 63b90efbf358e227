#include "core/integrator.h"

#include "core/path_tracer.h"

namespace lumenfarm {

Algorithm ParseAlgorithm(const std::string& name) {
    if (name == "pt") return Algorithm::kPT;
    if (name == "bpt") return Algorithm::kBPT;
    if (name == "vcm") return Algorithm::kVCM;
    throw std::invalid_argument("unknown algorithm '" + name + "' (expected pt, bpt or vcm)");
}

const char* AlgorithmName(Algorithm a) {
    switch (a) {
        case Algorithm::kPT: return "pt";
        case Algorithm::kBPT: return "bpt";
        case Algorithm::kVCM: return "vcm";
    }
    return "?";
}

RenderContext::RenderContext(const Scene& s, const RenderSettings& st)
    : scene(s),
      settings(st),
      camera(s.camera, st.width > 0 ? st.width : s.camera.width,
             st.height > 0 ? st.height : s.camera.height),
      accel(s.shapes),
      lights(s.shapes, s.point_lights) {
    settings.width = camera.width();
    settings.height = camera.height();
}

void ValidateSettings(const RenderSettings& s) {
    if (s.width < 0 || s.height < 0 || s.width > (1 << 15) || s.height > (1 << 15))
        throw std::invalid_argument("resolution must be between 1 and 32768 pixels per side");
    if (s.max_depth < 1 || s.max_depth > 100000)
        throw std::invalid_argument("--max-depth must be between 1 and 100000 segments");
    if (s.rr_depth < 1) throw std::invalid_argument("Russian roulette depth must be >= 1");
    if (s.tile_size < 1 || s.tile_size > 4096)
        throw std::invalid_argument("tile size must be between 1 and 4096");
}

std::unique_ptr<Integrator> MakeIntegrator(const RenderContext& ctx) {
    ValidateSettings(ctx.settings);
    switch (ctx.settings.algorithm) {
        case Algorithm::kPT: return std::make_unique<PathTracer>(ctx);
        case Algorithm::kBPT:
        case Algorithm::kVCM:
            throw std::invalid_argument(std::string("--algo ") +
                                        AlgorithmName(ctx.settings.algorithm) +
                                        ": not implemented yet (only pt exists so far)");
    }
    return nullptr;
}

}  // namespace lumenfarm
