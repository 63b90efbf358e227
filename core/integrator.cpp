#include "core/integrator.h"

#include <cmath>

#include "core/path_tracer.h"
#include "core/vcm.h"

namespace lumenfarm {

RenderContext::RenderContext(const Scene& s, const RenderSettings& st)
    : scene(s),
      settings(st),
      camera(s.camera, st.width > 0 ? st.width : s.camera.width,
             st.height > 0 ? st.height : s.camera.height),
      accel(s.shapes),
      lights(s.shapes, s.point_lights, s.envmap.get(), accel.bounds()) {
    settings.width = camera.width();
    settings.height = camera.height();
}

std::unique_ptr<Integrator> MakeIntegrator(const RenderContext& ctx) {
    ValidateSettings(ctx.settings);
    switch (ctx.settings.algorithm) {
        case Algorithm::kPT:
            return std::make_unique<PathTracer>(ctx);
        case Algorithm::kBPT:
            return std::make_unique<VertexCM>(ctx, VertexCM::Mode::kBPT);
        case Algorithm::kVCM:
            return std::make_unique<VertexCM>(ctx, VertexCM::Mode::kVCM);
        case Algorithm::kLT:
            return std::make_unique<VertexCM>(ctx, VertexCM::Mode::kLightTrace);
        case Algorithm::kBPM:
            return std::make_unique<VertexCM>(ctx, VertexCM::Mode::kBPM);
    }
    return nullptr;
}

}  // namespace lumenfarm
