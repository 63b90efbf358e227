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
//
// Streams (core/path_tracer.cpp). The paths of a tile advance together, one bounce at a
// time: the tile's camera rays are traced in packets of neighbouring pixels, every live
// path is shaded, the shadow rays of next-event estimation are traced as one batch and
// the continuation rays as the next; ended paths drop out of the stream. Each path keeps
// its own random stream and its own order of additions, so its estimate is what it would
// be traced alone (Li), and which paths share a stream and a packet depends on the tile
// alone: an iteration stays a pure function of its index, for any number of threads.
#pragma once

#include <vector>

#include "core/integrator.h"
#include "core/rng.h"

namespace lumenfarm {

class PathTracer final : public Integrator {
  public:
    explicit PathTracer(const RenderContext& ctx) : ctx_(ctx) {}
    void RunIteration(uint64_t iteration, Film& film, tbb::task_arena& arena) override;

    // One camera path's estimate for pixel (x, y) of an iteration; `rays` counts queries.
    // A stream of one path: RunIteration's value for the pixel (but for core/accel.h's
    // rare rays whose answer depends on the packet they share).
    Color Li(uint64_t iteration, int x, int y, uint64_t& rays) const;

    // For benchmarks: called with every batch of rays the tracer casts, as it casts it
    // (shadow = occlusion queries; coherent = the hint it gives Accel). Not thread-safe;
    // use with one thread. Off (null) by default.
    using RayRecorder = void (*)(void* user, const Ray* rays, int n, bool shadow,
                                 bool coherent);
    void set_ray_recorder(RayRecorder fn, void* user) {
        recorder_ = fn;
        recorder_user_ = user;
    }

    // A live path of a stream.
    struct Path {
        Sampler sampler{0};
        Color beta{1.0f};
        Vec3 prev_p;           // the previous vertex
        float prev_pdfW = 0;   // solid-angle pdf of the direction that left it
        bool specular = true;  // it was delta (the camera counts as delta)
        int index = 0;         // the path's slot in the stream's estimates
    };
    // A stream's buffers, reused from tile to tile (one per thread).
    struct Stream {
        size_t live = 0;          // paths[0..live) are live
        std::vector<Path> paths;  // rays[i] and hits[i] are paths[i]'s
        std::vector<Ray> rays;
        std::vector<SurfaceHit> hits;
        std::vector<Color> L;  // the estimates, by Path::index
        // Next-event estimation's shadow rays of one bounce (the first shadow_count),
        // with what each adds to L[shadow_index[i]] if unoccluded.
        size_t shadow_count = 0;
        std::vector<Ray> shadow_rays;
        std::vector<Color> shadow_L;
        std::vector<int> shadow_index;
        std::vector<char> occluded;
        // A textured material's values at the current hit (reset for every stream: the
        // buffers are kept from render to render).
        MaterialScratch material;
    };

  private:
    // Traces the camera paths of pixels (xs[i], ys[i]), i < n, as one stream; their
    // estimates end in s.L[0..n).
    void TraceStream(uint64_t iteration, const int* xs, const int* ys, int n, Stream& s,
                     uint64_t& rays) const;
    // The camera path of pixel (x, y), the index-th of its stream, and its first ray.
    void StartPath(uint64_t iteration, int x, int y, int index, Path& path,
                   Ray& ray) const;
    // One bounce of s.paths[i] at s.hits[i]: emission found there, a shadow ray queued,
    // and the continuation written to `next_ray`; false when the path ends.
    bool Bounce(Stream& s, size_t i, int depth, Ray& next_ray) const;
    void TraceShadowRays(Stream& s, bool coherent, uint64_t& rays) const;
    void PrefetchTextures(const SurfaceHit& hit) const;
    float EmitterWeight(const SurfaceHit& hit, bool specular, float prev_pdfW,
                        const Vec3& prev_p) const;
    void QueueDirectLight(const SurfaceHit& hit, const Material& m, const Frame& frame,
                          const Vec3& wo_local, float u_light, float u1, float u2,
                          const Path& path, Stream& s) const;

    const RenderContext& ctx_;
    RayRecorder recorder_ = nullptr;
    void* recorder_user_ = nullptr;
};

}  // namespace lumenfarm
