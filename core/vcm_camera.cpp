// VertexCM's camera pass: camera sub-paths and, at each of their vertices, the emission
// they hit, next-event estimation and the connections to the pixel's light sub-path.
#include <algorithm>
#include <cmath>

#include "core/rng.h"
#include "core/vcm.h"
#include "core/vcm_internal.h"

namespace lumenfarm {

// ---------------------------------------------------------------------------------------
// Camera sub-paths
// ---------------------------------------------------------------------------------------

// The primary ray through raster position (x + jx, y + jy) after the pixel filter, and
// the MIS quantities of its solid-angle pdf: the filter's density on the image plane,
// whose pixels have area one.
inline VertexCM::PathState VertexCM::StartCameraPath(int x, int y, float jx, float jy,
                                                     const Constants& k) const {
    const Camera& cam = ctx_.camera;
    PathState ps;
    float filter_x, filter_y;  // the pixel filter's density at the chosen raster position
    ps.ray = cam.GenerateRay(SampleFilter(cam.filter(), x, cam.width(), jx, filter_x),
                             SampleFilter(cam.filter(), y, cam.height(), jy, filter_y));
    const double cos_at_cam = Dot(cam.direction(), ps.ray.d);
    const double img_dist = image_plane_dist_ / cos_at_cam;
    const double camera_pdfW =
        img_dist * img_dist / cos_at_cam * double(filter_x) * double(filter_y);
    ps.mis = mis::CameraStart(camera_pdfW, k.mis);
    return ps;
}

// Emission Le found by the camera path (s = 0) [VCM (42)-(43)]. mis_weight() gives the
// balance weight against the other strategies; it is asked only where one could make the
// path.
template <class MisWeight>
inline void VertexCM::AddEmitterHit(const PathState& ps, const Color& Le,
                                    MisWeight mis_weight, Color& L) const {
    if (ps.length == 1) {
        L += ps.beta * Le;  // seen directly: no other strategy makes it
    } else if (use_vm_ && !use_vc_) {
        if (ps.specular_path) L += ps.beta * Le;  // merging cannot make these
    } else if (use_vc_) {
        L += ps.beta * Le * float(mis_weight());
    }
}

// Next-event estimation (s = 1) [VCM (44)-(45)].
inline void VertexCM::ConnectToLight(const SurfaceHit& hit, const VertexBSDF& bsdf,
                                     const PathState& ps, float u_sel, float u1, float u2,
                                     const Constants& k, uint64_t& rays, Color& L) const {
    const LightSample ls = ctx_.lights.Sample(hit.p, u_sel, u1, u2);
    if (!ls.valid()) return;
    float cos_sh, cos_geo, pdf_dir, pdf_rev;
    const Color f = bsdf.Evaluate(ls.wi, cos_sh, cos_geo, pdf_dir, pdf_rev);
    if (IsBlack(f)) return;
    if (ls.delta) pdf_dir = 0;  // a delta light cannot be hit
    const double mis =
        mis::WeightLightSample(ps.mis, pdf_dir, pdf_rev, ls.pdfW, ls.emission_pdfW,
                               cos_geo, ls.cos_light, k.mis);
    const Color c = ls.Le * f * float(mis * cos_sh / ls.pdfW);
    if (IsBlack(c)) return;
    ++rays;
    const Ray shadow =
        ls.infinite ? SpawnRay(hit, ls.wi)
                    : SpawnRayTo(hit.p, hit.p_error, hit.ng, ls.p, ls.p_error, ls.n);
    if (!ctx_.accel.Occluded(shadow)) L += ps.beta * c;
}

// Connections to the vertices of this pixel's light path (s, t >= 2) [VCM (40)-(41)],
// read where the light pass stored them.
inline void VertexCM::ConnectToLightPath(uint64_t pixel, const SurfaceHit& hit,
                                         const VertexBSDF& bsdf, const PathState& ps,
                                         const Constants& k, LightPathCache& cache,
                                         uint64_t& rays, Color& L) const {
    const int max_depth = ctx_.settings.max_depth;
    const Chunk& ch = chunks_[size_t(pixel / kChunkPaths)];
    const size_t local = size_t(pixel % kChunkPaths);
    const uint32_t begin = local == 0 ? 0 : ch.path_ends[local - 1];
    const uint32_t end = ch.path_ends[local];
    if (cache.pixel != pixel) cache.Reset(pixel, end - begin);
    for (uint32_t i = begin; i < end; ++i) {
        const LightVertex& v = ch.vertices[i];
        if (v.length() + 1 + ps.length > max_depth) break;  // stored by length
        ConnectToLightVertex(v, i - begin, hit, bsdf, ps, k, cache, rays, L);
    }
}

inline void VertexCM::ConnectToLightVertex(const LightVertex& v, size_t index,
                                           const SurfaceHit& hit, const VertexBSDF& bsdf,
                                           const PathState& ps, const Constants& k,
                                           LightPathCache& cache, uint64_t& rays,
                                           Color& L) const {
    Vec3 dir = v.p - hit.p;
    const float dist2 = LengthSquared(dir);
    if (!(dist2 > 0)) return;
    const float d = std::sqrt(dist2);
    dir /= d;
    float cos_cam, cos_cam_geo, cam_dir, cam_rev;
    const Color f_cam = bsdf.Evaluate(dir, cos_cam, cos_cam_geo, cam_dir, cam_rev);
    if (IsBlack(f_cam)) return;
    std::optional<VertexBSDF>& cached = cache.bsdfs[index];
    if (!cached) {
        const VertexSurface sf = RestoreSurface(ctx_.scene.shapes, prims_, v);
        const Material& lm = ctx_.scene.ShadingMaterial(
            ctx_.scene.shapes[size_t(sf.shape)].material, sf.uv, cache.materials[index]);
        cached.emplace(lm, sf.ng, sf.ns, v.wo(), TransportMode::kImportance);
        cache.p_error[index] = sf.p_error;
    }
    const VertexBSDF& lbsdf = *cached;
    if (!lbsdf.valid) return;
    float cos_light, cos_light_geo, l_dir, l_rev;
    const Color f_light = lbsdf.Evaluate(-dir, cos_light, cos_light_geo, l_dir, l_rev);
    if (IsBlack(f_light)) return;
    const double G = double(lbsdf.ThroughputCos(-dir, cos_light)) * cos_cam / dist2;
    const double cam_dirA = double(cam_dir) * cos_light_geo / dist2;
    const double l_dirA = double(l_dir) * cos_cam_geo / dist2;
    const double mis = mis::WeightConnect(LightState(v, k), ps.mis, cam_dirA, cam_rev,
                                          l_dirA, l_rev, k.mis);
    const Color c = f_cam * f_light * v.beta() * float(mis * G);
    if (IsBlack(c)) return;
    ++rays;
    if (!ctx_.accel.Occluded(
            SpawnRayTo(hit.p, hit.p_error, hit.ng, v.p, cache.p_error[index], lbsdf.ng)))
        L += ps.beta * c;
}

Color VertexCM::TraceCameraPath(uint64_t iteration, int x, int y, const Constants& k,
                                uint64_t& rays, uint64_t& merges, Material& scratch,
                                LightPathCache& cache) const {
    const RenderSettings& st = ctx_.settings;
    const uint64_t pixel = uint64_t(y) * uint64_t(ctx_.camera.width()) + uint64_t(x);
    Sampler s(StreamKey(st.seed, iteration, StreamPurpose::kCameraPath, pixel));
    const float jx = s.Get1D(), jy = s.Get1D();

    PathState ps = StartCameraPath(x, y, jx, jy, k);
    Color L(0.0f);
    for (;; ++ps.length) {
        const SurfaceHit hit = ctx_.accel.Intersect(ps.ray);
        ++rays;
        if (!hit.valid()) {
            // Escaped to the environment (s = 0), weighed with the quantities as they
            // were before this segment, which has no end point [VCM section 5.1].
            if (ctx_.lights.env()) {
                const Vec3 d = Normalize(ps.ray.d);
                const auto mis_weight = [&] {
                    return mis::WeightEmitterHit(ps.mis, ctx_.lights.EnvPdfW(d),
                                                 ctx_.lights.EnvEmissionPdfW(d));
                };
                AddEmitterHit(ps, ctx_.lights.EnvRadiance(d), mis_weight, L);
            }
            break;
        }
        const Shape& shape = ctx_.scene.shapes[size_t(hit.shape)];
        const Material& mat = ctx_.scene.ShadingMaterial(shape.material, hit.uv, scratch);
        const Vec3 wo = -ps.ray.d;
        const VertexBSDF bsdf(mat, hit.ng, hit.ns, wo, TransportMode::kRadiance);

        const double dist = hit.t;
        mis::AfterSegment(ps.mis, dist * dist, std::max(1e-12, double(bsdf.cos_wo_geo)));

        if (shape.emissive()) {
            const Color Le = EmittedRadiance(shape, hit.ng, wo);
            if (!IsBlack(Le)) {
                const auto mis_weight = [&] {
                    const EmitterPdfs pdfs =
                        ctx_.lights.Pdfs(hit.shape, hit.prim, hit.ng, wo);
                    return mis::WeightEmitterHit(ps.mis, pdfs.direct_pdfA,
                                                 pdfs.emission_pdfW);
                };
                AddEmitterHit(ps, Le, mis_weight, L);
            }
        }
        if (mode_ == Mode::kLightTrace)
            break;  // light tracing adds only t = 1 paths here
        if (ps.length >= st.max_depth || !bsdf.valid) break;

        const float u_sel = s.Get1D(), ul1 = s.Get1D(), ul2 = s.Get1D();
        if (!bsdf.delta()) {
            if (use_vc_) {
                ConnectToLight(hit, bsdf, ps, u_sel, ul1, ul2, k, rays, L);
                ConnectToLightPath(pixel, hit, bsdf, ps, k, cache, rays, L);
            }
            if (use_vm_ && bsdf.cont > 0) Merge(hit, bsdf, ps, k, merges, L);
        }
        ps.at = hit;
        const float ulb = s.Get1D(), ub1 = s.Get1D(), ub2 = s.Get1D(), urr = s.Get1D();
        if (!SampleScattering(bsdf, ulb, ub1, ub2, urr, TransportMode::kRadiance, k, ps))
            break;
    }
    return L;
}

// Camera sub-paths, by tiles. Returns how many samples were not finite (and left out).
uint64_t VertexCM::TraceCameraPaths(uint64_t iteration, Film& film, const Constants& k,
                                    tbb::task_arena& arena) {
    std::atomic<uint64_t> invalid{0};
    ForEachTile(film, ctx_.settings.tile_size, arena, [&](FilmTile& tile) {
        uint64_t rays = 0, merges = 0, bad = 0;
        Material scratch;  // a textured material's values at a camera vertex
        LightPathCache cache;
        for (int y = tile.y0(); y < tile.y1(); ++y)
            for (int x = tile.x0(); x < tile.x1(); ++x) {
                const Color L =
                    TraceCameraPath(iteration, x, y, k, rays, merges, scratch, cache);
                if (IsFinite(L))
                    tile.Add(x, y, L);
                else
                    ++bad;
            }
        stats_.rays += rays;
        stats_.merges += merges;
        stats_.samples +=
            uint64_t(tile.x1() - tile.x0()) * uint64_t(tile.y1() - tile.y0());
        if (bad) invalid += bad;
    });
    return invalid.load();
}

}  // namespace lumenfarm
