// The path tracer of core/path_tracer.h, traced in streams: a tile's paths advance one
// bounce at a time (intersect all, shade all, occlude all), so Embree sees whole batches
// of rays, in packets (Accel's batch queries), and each stage's code stays hot in the
// cache. Every path draws from its own keyed stream, a fixed number of dimensions per
// bounce, and adds to its own estimate in the order a path traced alone would (emission
// found at a vertex, then that vertex's next-event estimate), so an estimate depends on
// its pixel and iteration only, never on which paths share its stream.
#include "core/path_tracer.h"

#include <algorithm>
#include <cassert>

#include "core/bsdf_inline.h"
#include "core/texture.h"

namespace lumenfarm {

namespace {
inline float PowerHeuristic(float a, float b) {
    const float a2 = a * a, b2 = b * b;
    return a2 + b2 > 0 ? a2 / (a2 + b2) : 0;
}
}  // namespace

// The texels a hit of the stream will read, asked for before the stream is shaded:
// texture lookups at incoherent hits miss the cache, and Bounce waited on each.
void PathTracer::PrefetchTextures(const SurfaceHit& hit) const {
    if (!hit.valid()) return;
    const Scene& scene = ctx_.scene;
    const Material& m = scene.materials[size_t(scene.shapes[size_t(hit.shape)].material)];
    if (m.reflectance_texture >= 0)
        scene.textures[size_t(m.reflectance_texture)]->Prefetch(hit.uv);
    if (m.opacity_texture >= 0)
        scene.textures[size_t(m.opacity_texture)]->Prefetch(hit.uv);
}

// Next-event estimation at a hit: one point on one light and a shadow ray to it, queued
// with what it adds if unoccluded (weighted against the BSDF sampling that could have
// found the same light, by the power heuristic).
inline void PathTracer::QueueDirectLight(const SurfaceHit& hit, const Material& m,
                                         const Frame& frame, const Vec3& wo_local,
                                         float u_light, float u1, float u2,
                                         const Path& path, Stream& s) const {
    const LightSample ls = ctx_.lights.Sample(hit.p, u_light, u1, u2);
    if (!ls.valid()) return;
    const Vec3 wi_local = frame.ToLocal(ls.wi);
    // With its pdf: a model that shares terms between the two (roughplastic) computes
    // them once; the same bits as EvalBSDF and PdfBSDF.
    float pdf_bsdf;
    const Color f = bsdf_inline::EvalBSDFPdf(m, wo_local, wi_local, pdf_bsdf,
                                             TransportMode::kRadiance);
    if (IsBlack(f)) return;
    const size_t k = s.shadow_count++;
    if (ls.infinite)
        SpawnRay(hit, ls.wi, s.shadow_rays[k]);
    else
        SpawnRayTo(hit.p, hit.p_error, hit.ng, ls.p, ls.p_error, ls.n, s.shadow_rays[k]);
    const float w = ls.delta ? 1 : PowerHeuristic(ls.pdfW, pdf_bsdf);
    s.shadow_L[k] = path.beta * f * ls.Le * (std::fabs(wi_local.z) * w / ls.pdfW);
    s.shadow_index[k] = path.index;
}

// The weight of emission at `hit`, found by a BSDF direction from prev_p (sampled with
// solid-angle pdf prev_pdfW), against next-event estimation's sampling of the same point.
inline float PathTracer::EmitterWeight(const SurfaceHit& hit, bool specular,
                                       float prev_pdfW, const Vec3& prev_p) const {
    if (specular) return 1;
    const float pdf_light = ctx_.lights.PdfW(hit.shape, hit.prim, prev_p, hit.p, hit.ng);
    return PowerHeuristic(prev_pdfW, pdf_light);
}

// `next_ray` may alias s.rays[i]: it is written last.
bool PathTracer::Bounce(Stream& s, size_t i, int depth, Ray& next_ray) const {
    const RenderSettings& st = ctx_.settings;
    Path& path = s.paths[i];
    const SurfaceHit& hit = s.hits[i];
    const Vec3 d = s.rays[i].d;
    Color& L = s.L[size_t(path.index)];
    if (!hit.valid()) {
        // Escaped: environment radiance, weighted against next-event estimation.
        if (ctx_.lights.env()) {
            const Vec3 dn = Normalize(d);
            const Color Le = ctx_.lights.EnvRadiance(dn);
            const float w = path.specular
                                ? 1.0f
                                : PowerHeuristic(path.prev_pdfW, ctx_.lights.EnvPdfW(dn));
            L += path.beta * Le * w;
        }
        return false;
    }
    const Shape& shape = ctx_.scene.shapes[size_t(hit.shape)];
    const Vec3 wo = -d;

    // Emission found by the BSDF direction, weighted against next-event estimation.
    if (shape.emissive()) {
        const Color Le = EmittedRadiance(shape, hit.ng, wo);
        if (!IsBlack(Le))
            L += path.beta * Le *
                 EmitterWeight(hit, path.specular, path.prev_pdfW, path.prev_p);
    }
    if (depth >= st.max_depth) return false;

    const Material& m = ctx_.scene.ShadingMaterial(shape.material, hit.uv, s.material);
    // The BSDF works in the shading frame (Mitsuba's sh_frame); radiance needs no
    // shading-normal correction (Veach 5.3), only importance does (core/vcm.cpp).
    const Frame frame(hit.ns);
    const Vec3 wo_local = frame.ToLocal(wo);
    // A fixed number of dimensions per vertex keeps streams aligned across paths.
    Sampler& sampler = path.sampler;
    const float u_light = sampler.Get1D(), u_l1 = sampler.Get1D(), u_l2 = sampler.Get1D();
    const float u_lobe = sampler.Get1D(), u_b1 = sampler.Get1D(), u_b2 = sampler.Get1D();
    const float u_rr = sampler.Get1D();

    // Next-event estimation: one point on one light, a shadow ray to it.
    if (!m.IsDelta() && !ctx_.lights.empty())
        QueueDirectLight(hit, m, frame, wo_local, u_light, u_l1, u_l2, path, s);

    // Continue the path in a BSDF-sampled direction.
    const BSDFSample bs = bsdf_inline::SampleBSDF(m, wo_local, u_lobe, u_b1, u_b2,
                                                  TransportMode::kRadiance);
    if (!bs.valid() || IsBlack(bs.weight)) return false;
    const Vec3 wi = frame.ToWorld(bs.wi);
    path.beta *= bs.weight;
    path.specular = bs.delta;
    path.prev_pdfW = bs.pdfW;
    path.prev_p = hit.p;

    if (depth >= st.rr_depth) {
        const float q = std::min(MaxComponent(path.beta), 0.95f);
        if (u_rr >= q) return false;
        path.beta /= q;
    }
    SpawnRay(hit, wi, next_ray);
    return true;
}

void PathTracer::StartPath(uint64_t iteration, int x, int y, int index, Path& path,
                           Ray& ray) const {
    const RenderSettings& st = ctx_.settings;
    const uint64_t pixel = uint64_t(y) * uint64_t(st.width) + uint64_t(x);
    path.sampler =
        Sampler(StreamKey(st.seed, iteration, StreamPurpose::kCameraPath, pixel));
    // One position drawn from the pixel filter (camera.h): its weight is one.
    const Camera& cam = ctx_.camera;
    const float jx = path.sampler.Get1D(), jy = path.sampler.Get1D();
    float pdf_x, pdf_y;
    ray = cam.GenerateRay(SampleFilter(cam.filter(), x, cam.width(), jx, pdf_x),
                          SampleFilter(cam.filter(), y, cam.height(), jy, pdf_y));
    path.beta = Color(1.0f);
    path.prev_p = ray.o;
    path.prev_pdfW = 0;
    path.specular = true;
    path.index = index;
}

void PathTracer::TraceShadowRays(Stream& s, bool coherent, uint64_t& rays) const {
    const size_t n = s.shadow_count;
    if (n == 0) return;
    static_assert(sizeof(bool) == sizeof(char));
    ctx_.accel.Occluded(s.shadow_rays.data(), int(n),
                        reinterpret_cast<bool*>(s.occluded.data()), coherent);
    rays += n;
    if (recorder_)
        recorder_(recorder_user_, s.shadow_rays.data(), int(n), true, coherent);
    for (size_t k = 0; k < n; ++k)
        if (!s.occluded[k]) s.L[size_t(s.shadow_index[k])] += s.shadow_L[k];
}

void PathTracer::TraceStream(uint64_t iteration, const int* xs, const int* ys, int n,
                             Stream& s, uint64_t& rays) const {
    // The buffers only grow (a resize after each compaction default-constructed the
    // slots again); the live paths are the first s.live.
    if (s.paths.size() < size_t(n)) {
        for (auto* v : {&s.rays, &s.shadow_rays}) v->resize(size_t(n));
        s.paths.resize(size_t(n));
        s.hits.resize(size_t(n));
        s.shadow_L.resize(size_t(n));
        s.shadow_index.resize(size_t(n));
        s.occluded.resize(size_t(n));
    }
    s.L.assign(size_t(n), Color(0.0f));
    s.material.Reset();
    s.live = size_t(n);
    for (int i = 0; i < n; ++i)
        StartPath(iteration, xs[i], ys[i], i, s.paths[size_t(i)], s.rays[size_t(i)]);

    for (int depth = 1; s.live > 0; ++depth) {  // depth = segments so far
        const size_t live = s.live;
        // Camera rays of neighbouring pixels are coherent; later ones are not.
        const bool coherent = depth == 1;
        ctx_.accel.Intersect(s.rays.data(), int(live), s.hits.data(), coherent);
        rays += live;
        if (recorder_)
            recorder_(recorder_user_, s.rays.data(), int(live), false, coherent);
        if (!ctx_.scene.textures.empty())
            for (size_t i = 0; i < live; ++i) PrefetchTextures(s.hits[i]);
        s.shadow_count = 0;  // at most one shadow ray per live path
        // Survivors move to the front, their next ray written in place (slot `kept`
        // was read already: kept <= i).
        size_t kept = 0;
        for (size_t i = 0; i < live; ++i) {
            if (!Bounce(s, i, depth, s.rays[kept])) continue;
            if (kept != i) s.paths[kept] = s.paths[i];
            ++kept;
        }
        s.live = kept;
        TraceShadowRays(s, coherent, rays);
    }
}

Color PathTracer::Li(uint64_t iteration, int x, int y, uint64_t& rays) const {
    Stream s;
    TraceStream(iteration, &x, &y, 1, s, rays);
    return s.L[0];
}

void PathTracer::RunIteration(uint64_t iteration, Film& film, tbb::task_arena& arena) {
    const RenderSettings& st = ctx_.settings;
    assert(film.width() == st.width && film.height() == st.height);
    ForEachTile(film, st.tile_size, arena, [&](FilmTile& tile) {
        thread_local Stream stream;
        thread_local std::vector<int> xs, ys;
        // Pixels in blocks of 4 x 2, so that a packet of camera rays covers a compact
        // patch of the image.
        xs.clear();
        ys.clear();
        for (int by = tile.y0(); by < tile.y1(); by += 2)
            for (int bx = tile.x0(); bx < tile.x1(); bx += 4)
                for (int y = by; y < std::min(by + 2, tile.y1()); ++y)
                    for (int x = bx; x < std::min(bx + 4, tile.x1()); ++x) {
                        xs.push_back(x);
                        ys.push_back(y);
                    }
        uint64_t rays = 0, invalid = 0;
        TraceStream(iteration, xs.data(), ys.data(), int(xs.size()), stream, rays);
        for (size_t i = 0; i < xs.size(); ++i) {
            const Color& L = stream.L[i];
            // A non-finite estimate is a bug; it must never poison the sum.
            if (IsFinite(L))
                tile.Add(xs[i], ys[i], L);
            else
                ++invalid;
        }
        stats_.rays += rays;
        stats_.samples += uint64_t(xs.size());
        if (invalid) stats_.invalid_samples += invalid;
    });
    film.AddIterations(1);
}

}  // namespace lumenfarm
