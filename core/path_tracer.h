// Unidirectional path tracing with next-event estimation (Kajiya 1986; Veach 1997, ch.
// 9).
//
// Computes, per pixel, one sample of the measurement
//   I = ∫ W_e(x0 -> x1) G(x0 <-> x1) f(x1) G(x1 <-> x2) ... L_e(x_k -> x_{k-1})
//   dA(x1..x_k)
// over paths of at most `max_depth` segments. At every non-delta vertex the emission is
// estimated twice, by sampling a point on a light (next-event estimation) and by
// following the BSDF-sampled direction onto an emitter; the two are combined with the
// power heuristic (beta = 2), so each contributes where its pdf is the better one. Delta
// vertices (mirror, glass) pass emission found by the BSDF direction with full weight,
// and point lights are reached by next-event estimation only. Russian roulette from
// `rr_depth` segments on keeps long paths affordable without bias (survival q = min(max_c
// beta_c, 0.95)).
//
// Parameters (RenderSettings): max_depth (default 64), rr_depth (default 5), tile_size
// (16). Use it as the reference for diffuse scenes; caustics seen through specular
// surfaces from a point light have no estimator here (that needs merging: VCM,
// core/vcm.h).
#pragma once

#include "core/integrator.h"

namespace lumenfarm {

class PathTracer final : public Integrator {
  public:
    explicit PathTracer(const RenderContext& ctx) : ctx_(ctx) {}
    void RunIteration(uint64_t iteration, Film& film, tbb::task_arena& arena) override;

    // One camera path's estimate for pixel (x, y) of an iteration; `rays` counts queries.
    Color Li(uint64_t iteration, int x, int y, uint64_t& rays) const;

    // For benchmarks: called with every ray the tracer casts (shadow = an occlusion
    // query). Not thread-safe; use with one thread. Off (null) by default.
    using RayRecorder = void (*)(void* user, const Ray& ray, bool shadow);
    void set_ray_recorder(RayRecorder fn, void* user) {
        recorder_ = fn;
        recorder_user_ = user;
    }

  private:
    float EmitterWeight(const SurfaceHit& hit, bool specular, float prev_pdfW,
                        const Vec3& prev_p) const;
    void AddDirectLight(const SurfaceHit& hit, const Material& m, const Frame& frame,
                        const Vec3& wo_local, float u_light, float u1, float u2,
                        const Color& beta, Color& L, uint64_t& rays) const;

    const RenderContext& ctx_;
    RayRecorder recorder_ = nullptr;
    void* recorder_user_ = nullptr;
};

}  // namespace lumenfarm
