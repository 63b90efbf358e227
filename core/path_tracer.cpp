#include "core/path_tracer.h"

#include <cassert>

#include "core/bsdf.h"
#include "core/rng.h"

namespace lumenfarm {

namespace {
inline float PowerHeuristic(float a, float b) {
    const float a2 = a * a, b2 = b * b;
    return a2 + b2 > 0 ? a2 / (a2 + b2) : 0;
}
}  // namespace

// Next-event estimation at a hit: one point on one light, a shadow ray to it, weighted
// against the BSDF sampling that could have found the same light (power heuristic).
inline void PathTracer::AddDirectLight(const SurfaceHit& hit, const Material& m,
                                       const Frame& frame, const Vec3& wo_local,
                                       float u_light, float u1, float u2,
                                       const Color& beta, Color& L,
                                       uint64_t& rays) const {
    const LightSample ls = ctx_.lights.Sample(hit.p, u_light, u1, u2);
    if (!ls.valid()) return;
    const Vec3 wi_local = frame.ToLocal(ls.wi);
    const Color f = EvalBSDF(m, wo_local, wi_local);
    if (IsBlack(f)) return;
    const Ray shadow =
        ls.infinite ? SpawnRay(hit, ls.wi)
                    : SpawnRayTo(hit.p, hit.p_error, hit.ng, ls.p, ls.p_error, ls.n);
    ++rays;
    if (recorder_) recorder_(recorder_user_, shadow, true);
    if (ctx_.accel.Occluded(shadow)) return;
    const float w =
        ls.delta ? 1 : PowerHeuristic(ls.pdfW, PdfBSDF(m, wo_local, wi_local));
    L += beta * f * ls.Le * (std::fabs(wi_local.z) * w / ls.pdfW);
}

// The weight of emission at `hit`, found by a BSDF direction from prev_p (sampled with
// solid-angle pdf prev_pdfW), against next-event estimation's sampling of the same point.
inline float PathTracer::EmitterWeight(const SurfaceHit& hit, bool specular,
                                       float prev_pdfW, const Vec3& prev_p) const {
    if (specular) return 1;
    const float pdf_light = ctx_.lights.PdfW(hit.shape, hit.prim, prev_p, hit.p, hit.ng);
    return PowerHeuristic(prev_pdfW, pdf_light);
}

Color PathTracer::Li(uint64_t iteration, int x, int y, uint64_t& rays) const {
    const RenderSettings& st = ctx_.settings;
    const uint64_t pixel = uint64_t(y) * uint64_t(st.width) + uint64_t(x);
    Sampler sampler(StreamKey(st.seed, iteration, StreamPurpose::kCameraPath, pixel));

    // One position drawn from the pixel filter (camera.h): its weight is one.
    const Camera& cam = ctx_.camera;
    const float jx = sampler.Get1D(), jy = sampler.Get1D();
    float pdf_x, pdf_y;
    Ray ray = cam.GenerateRay(SampleFilter(cam.filter(), x, cam.width(), jx, pdf_x),
                              SampleFilter(cam.filter(), y, cam.height(), jy, pdf_y));

    Color L(0.0f), beta(1.0f);
    Material scratch;  // a textured material's values at the current hit
    bool specular =
        true;  // the camera "vertex" counts as delta: no MIS for seen emitters
    float prev_pdfW = 0;
    Vec3 prev_p = ray.o;

    for (int depth = 1;; ++depth) {  // depth = segments of the path so far
        const SurfaceHit hit = ctx_.accel.Intersect(ray);
        ++rays;
        if (recorder_) recorder_(recorder_user_, ray, false);
        if (!hit.valid()) {
            // Escaped: environment radiance, weighted against next-event estimation.
            if (ctx_.lights.env()) {
                const Vec3 d = Normalize(ray.d);
                const Color Le = ctx_.lights.EnvRadiance(d);
                const float w =
                    specular ? 1.0f : PowerHeuristic(prev_pdfW, ctx_.lights.EnvPdfW(d));
                L += beta * Le * w;
            }
            break;
        }
        const Shape& shape = ctx_.scene.shapes[size_t(hit.shape)];
        const Vec3 wo = -ray.d;

        // Emission found by the BSDF direction, weighted against next-event estimation.
        if (shape.emissive()) {
            const Color Le = EmittedRadiance(shape, hit.ng, wo);
            if (!IsBlack(Le))
                L += beta * Le * EmitterWeight(hit, specular, prev_pdfW, prev_p);
        }
        if (depth >= st.max_depth) break;

        const Material& m = ctx_.scene.ShadingMaterial(shape.material, hit.uv, scratch);
        // The BSDF works in the shading frame (Mitsuba's sh_frame); radiance needs no
        // shading-normal correction (Veach 5.3), only importance does (core/vcm.cpp).
        const Frame frame(hit.ns);
        const Vec3 wo_local = frame.ToLocal(wo);
        // A fixed number of dimensions per vertex keeps streams aligned across paths.
        const float u_light = sampler.Get1D(), u_l1 = sampler.Get1D(),
                    u_l2 = sampler.Get1D();
        const float u_lobe = sampler.Get1D(), u_b1 = sampler.Get1D(),
                    u_b2 = sampler.Get1D();
        const float u_rr = sampler.Get1D();

        // Next-event estimation: one point on one light, a shadow ray to it.
        if (!m.IsDelta() && !ctx_.lights.empty())
            AddDirectLight(hit, m, frame, wo_local, u_light, u_l1, u_l2, beta, L, rays);

        // Continue the path in a BSDF-sampled direction.
        const BSDFSample bs =
            SampleBSDF(m, wo_local, u_lobe, u_b1, u_b2, TransportMode::kRadiance);
        if (!bs.valid() || IsBlack(bs.weight)) break;
        const Vec3 wi = frame.ToWorld(bs.wi);
        beta *= bs.weight;
        specular = bs.delta;
        prev_pdfW = bs.pdfW;
        prev_p = hit.p;

        if (depth >= st.rr_depth) {
            const float q = std::min(MaxComponent(beta), 0.95f);
            if (u_rr >= q) break;
            beta /= q;
        }
        ray = SpawnRay(hit, wi);
    }
    return L;
}

void PathTracer::RunIteration(uint64_t iteration, Film& film, tbb::task_arena& arena) {
    const RenderSettings& st = ctx_.settings;
    assert(film.width() == st.width && film.height() == st.height);
    ForEachTile(film, st.tile_size, arena, [&](FilmTile& tile) {
        uint64_t rays = 0, invalid = 0;
        for (int y = tile.y0(); y < tile.y1(); ++y)
            for (int x = tile.x0(); x < tile.x1(); ++x) {
                const Color L = Li(iteration, x, y, rays);
                // A non-finite estimate is a bug; it must never poison the sum.
                if (IsFinite(L))
                    tile.Add(x, y, L);
                else
                    ++invalid;
            }
        stats_.rays += rays;
        stats_.samples +=
            uint64_t(tile.x1() - tile.x0()) * uint64_t(tile.y1() - tile.y0());
        if (invalid) stats_.invalid_samples += invalid;
    });
    film.AddIterations(1);
}

}  // namespace lumenfarm
