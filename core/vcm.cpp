#include "core/vcm.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <limits>
#include <new>
#include <optional>
#include <stdexcept>
#include <string>

#include "core/bsdf.h"
#include "core/rng.h"
#include "util/memory.h"

namespace lumenfarm {

// ---------------------------------------------------------------------------------------
// Per-vertex state
// ---------------------------------------------------------------------------------------

// The BSDF at a path vertex, in the shading frame (Mitsuba's sh_frame: the interpolated
// normal), with its fixed direction (towards the previous vertex) and its Russian
// roulette survival probability.
//
// Shading normals (Veach's thesis, section 5.3). Throughputs use shading cosines on
// camera sub-paths; on light sub-paths the adjoint BSDF needs the correction |wo.ns|
// |wi.ng| / (|wo.ng| |wi.ns|), so a light vertex's factor for an outgoing direction w is
// f |w.ng| |wo.ns| / |wo.ng| (ThroughputCos). The MIS pdfs convert between solid angle
// and area with GEOMETRIC cosines (the true densities, as pbrt's ConvertDensity), the
// same on both sub-paths, so the weights still sum to one. Merging estimates the
// irradiance on the geometric surface, so the merged estimate is scaled by |wl.ns| /
// |wl.ng| at the camera vertex. Without shading normals (ns = ng) all of this reduces to
// the usual formulas.
struct VertexBSDF {
    const Material* m = nullptr;
    Frame frame;
    Vec3 ng;  // geometric normal (world)
    Vec3 wo_local;
    float cos_wo_geo = 0;  // |wo . ng|
    float wo_ratio = 1;    // |wo . ns| / |wo . ng| (importance only; 1 for radiance)
    float cont = 1;
    bool valid = false;

    TransportMode mode;  // importance on light sub-paths, radiance on camera sub-paths

    VertexBSDF(const Material& mat, const Vec3& ng_world, const Vec3& ns_world,
               const Vec3& wo_world, TransportMode tm)
        : m(&mat),
          frame(ns_world),
          ng(ng_world),
          wo_local(frame.ToLocal(wo_world)),
          cos_wo_geo(std::fabs(Dot(ng_world, wo_world))),
          cont(ContinuationProbability(mat)),
          mode(tm) {
        // (A black material, cont = 0, scatters nothing: every strategy at it is zero.)
        // A grazing or back-facing fixed direction on a one-sided surface scatters
        // nothing.
        valid = std::fabs(wo_local.z) > 1e-7f && cos_wo_geo > 1e-7f &&
                !(!mat.IsTransmissive() && !mat.twosided && wo_local.z < 0);
        if (tm == TransportMode::kImportance && valid)
            wo_ratio = std::fabs(wo_local.z) / cos_wo_geo;
    }
    bool delta() const { return m->IsDelta(); }
    // The cosine factor of the throughput for an outgoing world direction w whose shading
    // cosine is cos_shading (see above).
    float ThroughputCos(const Vec3& w, float cos_shading) const {
        return mode == TransportMode::kRadiance ? cos_shading
                                                : std::fabs(Dot(ng, w)) * wo_ratio;
    }
    // f(wo, w) without the cosine; cos_shading = |cos w| in the shading frame, cos_geo
    // its geometric cosine; the pdfs of generating w from wo and wo from w, both times
    // the survival probability.
    Color Evaluate(const Vec3& w, float& cos_shading, float& cos_geo, float& pdf_dir,
                   float& pdf_rev) const {
        const Vec3 wl = frame.ToLocal(w);
        cos_shading = std::fabs(wl.z);
        cos_geo = std::fabs(Dot(ng, w));
        const Color f = EvalBSDF(*m, wo_local, wl, pdf_dir, pdf_rev, mode);
        pdf_dir *= cont;
        pdf_rev *= cont;
        return f;
    }
};

// The vertices of one camera path's light path as connections need them (material and
// BSDF, recomputed from the stored point and primitive), made when first needed and kept
// for the camera path's later vertices: a light vertex's texture lookups and frame are
// computed once per camera path instead of once per camera vertex.
struct VertexCM::LightPathCache {
    uint64_t pixel = ~uint64_t(0);    // the camera path it holds vertices for
    std::vector<Material> materials;  // textured materials' values at the vertices
    std::vector<std::optional<VertexBSDF>> bsdfs;
    std::vector<Vec3> p_error;
    void Reset(uint64_t px, size_t n) {
        pixel = px;
        if (materials.size() < n) materials.resize(n);
        bsdfs.assign(n, std::nullopt);
        p_error.resize(n);
    }
};

struct VertexCM::PathState {
    SurfaceHit at;  // the vertex the next ray leaves from (invalid: a light/camera)
    Ray ray;
    Color beta{1.0f};
    int length = 1;  // segments, including the one being traced
    bool specular_path = true;
    mis::State mis;
};

struct VertexCM::Constants {
    uint64_t iteration;
    double light_paths;  // n_VM: light sub-paths per iteration (one per pixel)
    float radius, radius2;
    mis::Factors mis;  // eta_VCM = pi r^2 n_VM [VCM (20)] and its inverse, as enabled
    double vm_normalization;  // 1 / (pi r^2 n_VM)
    int bands;
};

// A stored vertex's MIS quantities: its second one is dVC when connecting (and then
// dVM = dVC / eta_VCM, light_vertex.h), else dVM.
inline mis::State VertexCM::LightState(const LightVertex& v, const Constants& k) const {
    const double second = v.dVC_or_dVM();
    if (use_vc_) return {v.dVCM(), second, second * k.mis.vc_weight};
    return {v.dVCM(), 0.0, second};
}

// ---------------------------------------------------------------------------------------

VertexCM::VertexCM(const RenderContext& ctx, Mode mode)
    : ctx_(ctx), mode_(mode), prims_(ctx.scene.shapes) {
    use_vc_ = mode == Mode::kBPT || mode == Mode::kVCM;
    use_vm_ = mode == Mode::kBPM || mode == Mode::kVCM;
    for (const Shape& sh : ctx.scene.shapes)
        cont_of_shape_.push_back(
            sh.material >= 0
                ? ContinuationProbability(ctx.scene.materials[size_t(sh.material)])
                : 0.0f);
    const Bounds3 b = ctx.accel.bounds();
    scene_radius_ = 0.5f * Length(b.Diagonal());
    // Pixels have area one on the plane at distance W / (2 tan_x) (square pixels).
    image_plane_dist_ = float(ctx.camera.width()) / (2 * ctx.camera.tan_x());
}

float VertexCM::RadiusOf(uint64_t iteration) const {
    const RenderSettings& st = ctx_.settings;
    const double r1 = double(st.radius) * scene_radius_;
    return float(r1 * std::pow(double(iteration + 1), 0.5 * (double(st.alpha) - 1)));
}

bool VertexCM::SampleScattering(const VertexBSDF& bsdf, float u_lobe, float u1, float u2,
                                float u_rr, TransportMode mode, const Constants& k,
                                PathState& st) const {
    const BSDFSample bs = SampleBSDF(*bsdf.m, bsdf.wo_local, u_lobe, u1, u2, mode);
    if (!bs.valid() || IsBlack(bs.weight)) return false;
    const Vec3 wi = bsdf.frame.ToWorld(bs.wi);
    const float cos_out = std::fabs(Dot(bsdf.ng, wi));  // geometric: for the MIS pdfs
    Color weight = bs.weight;
    if (mode == TransportMode::kImportance) {
        // The adjoint's shading-normal correction (the sample's weight has |wi.ns|).
        const float cos_sh = std::fabs(bs.wi.z);
        if (!(cos_sh > 0)) return false;
        weight *= bsdf.ThroughputCos(wi, cos_sh) / cos_sh;
    }
    double pdf_dir = bs.pdfW;
    // For a delta lobe the reverse pdf equals the forward one; otherwise evaluate it.
    double pdf_rev = bs.delta ? pdf_dir : PdfBSDF(*bsdf.m, bs.wi, bsdf.wo_local);
    // Russian roulette with the material's survival probability.
    if (u_rr >= bsdf.cont) return false;
    pdf_dir *= bsdf.cont;
    pdf_rev *= bsdf.cont;

    mis::AfterScatter(st.mis, cos_out, pdf_dir, pdf_rev, bs.delta, k.mis);
    if (!bs.delta) st.specular_path = false;
    st.beta *= weight / bsdf.cont;
    st.ray = SpawnRay(st.at, wi);
    return true;
}

void VertexCM::Splat(Chunk& chunk, int px, int py, const Color& c) const {
    switch (splat_mode_) {
        case SplatMode::kOrdered:
            chunk.bands[size_t(py / band_rows_)].push_back(
                {uint32_t(py * ctx_.camera.width() + px), c.x, c.y, c.z});
            return;
        case SplatMode::kAtomic: {
            if (!IsFinite(c)) return;
            double* p =
                &film_->sums()[3 * (size_t(py) * size_t(film_->width()) + size_t(px))];
            for (int i = 0; i < 3; ++i) std::atomic_ref<double>(p[i]).fetch_add(c[i]);
            return;
        }
        case SplatMode::kSpinLock:
            if (!IsFinite(c)) return;
            while (film_lock_.test_and_set(std::memory_order_acquire)) {
            }
            film_->Add(px, py, c);
            film_lock_.clear(std::memory_order_release);
            return;
    }
}

// ---------------------------------------------------------------------------------------
// Light sub-paths
// ---------------------------------------------------------------------------------------

inline VertexCM::PathState VertexCM::StartLightPath(const EmissionSample& es,
                                                    const Constants& k) const {
    PathState ps;
    ps.beta = es.Le_cos / es.emission_pdfW;
    ps.mis =
        mis::LightStart(es.direct_pdfA, es.emission_pdfW, es.cos_light, es.delta, k.mis);
    ps.ray.o =
        es.delta || es.infinite ? es.p : OffsetRayOrigin(es.p, es.p_error, es.n, es.w);
    ps.ray.d = es.w;
    return ps;
}

inline LightVertex VertexCM::MakeLightVertex(const SurfaceHit& hit, const Vec3& wo,
                                             const PathState& ps) const {
    return LightVertex::Make(hit.p, prims_.Index(hit.shape, hit.prim), wo, ps.beta,
                             ps.mis.dVCM, use_vc_ ? ps.mis.dVC : ps.mis.dVM, ps.length);
}

// Light tracing: connects a light vertex to the camera (t = 1) and splats the result on
// every pixel whose filter covers the vertex's image [VCM (46)-(47)].
inline void VertexCM::ConnectToCamera(const SurfaceHit& hit, const VertexBSDF& bsdf,
                                      const PathState& ps, const Constants& k,
                                      Chunk& chunk) const {
    const Camera& cam = ctx_.camera;
    const auto raster = cam.WorldToRaster(hit.p);
    if (!raster) return;
    Vec3 to_cam = cam.position() - hit.p;
    const float dist2 = LengthSquared(to_cam);
    const float d = std::sqrt(dist2);
    to_cam /= d;
    float cos_sh, cos_geo, pdf_dir, pdf_rev;
    const Color f = bsdf.Evaluate(to_cam, cos_sh, cos_geo, pdf_dir, pdf_rev);
    if (IsBlack(f)) return;
    // Image plane area (pixel area 1) to surface area at the vertex: with the geometric
    // cosine for the pdf, the throughput's for the value.
    const double n_light = k.light_paths;
    const double cos_at_cam = Dot(cam.direction(), -to_cam);
    const double img_dist = image_plane_dist_ / cos_at_cam;
    const double img_to_solid = img_dist * img_dist / cos_at_cam;
    const double img_to_surface = img_to_solid * cos_geo / dist2;
    const double value_factor =
        img_to_solid * bsdf.ThroughputCos(to_cam, cos_sh) / dist2 / n_light;
    bool visible = false, tested = false;
    // Every pixel whose filter covers the point (camera.h), with its weight.
    const PixelFilter pf = cam.filter();
    const float rad = FilterRadius(pf);
    const float rx = raster->first, ry = raster->second;
    const int x0 = std::max(0, int(std::floor(rx - 0.5f - rad)) + 1);
    const int x1 = std::min(cam.width() - 1, int(std::floor(rx - 0.5f + rad)));
    const int y0 = std::max(0, int(std::floor(ry - 0.5f - rad)) + 1);
    const int y1 = std::min(cam.height() - 1, int(std::floor(ry - 0.5f + rad)));
    for (int py = y0; py <= y1; ++py) {
        const float wy = FilterPdf(pf, py, cam.height(), ry);
        if (!(wy > 0)) continue;
        for (int px = x0; px <= x1; ++px) {
            const float wx = FilterPdf(pf, px, cam.width(), rx);
            if (!(wx > 0)) continue;
            const double fw = double(wx) * wy;
            const double mis =
                mode_ == Mode::kLightTrace
                    ? 1.0
                    : mis::WeightToCamera(ps.mis, img_to_surface * fw, pdf_rev, k.mis);
            const Color c = ps.beta * f * float(mis * value_factor * fw);
            if (IsBlack(c)) continue;
            if (!tested) {
                ++chunk.rays;
                const Ray shadow = SpawnRayTo(hit.p, hit.p_error, hit.ng, cam.position(),
                                              Vec3(0.0f), Vec3(0.0f));
                visible = !ctx_.accel.Occluded(shadow);
                tested = true;
            }
            if (!visible) break;
            Splat(chunk, px, py, c);
        }
        if (tested && !visible) break;
    }
}

void VertexCM::TraceLightPath(uint64_t iteration, uint64_t index, const Constants& k,
                              Chunk& chunk, Material& scratch) const {
    const RenderSettings& st = ctx_.settings;
    Sampler s(StreamKey(st.seed, iteration, StreamPurpose::kLightPath, index));
    const float u_sel = s.Get1D(), u1 = s.Get1D(), u2 = s.Get1D(), u3 = s.Get1D(),
                u4 = s.Get1D();
    const EmissionSample es = ctx_.lights.Emit(u_sel, u1, u2, u3, u4);
    if (!es.valid()) return;

    PathState ps = StartLightPath(es, k);
    for (;; ++ps.length) {
        const SurfaceHit hit = ctx_.accel.Intersect(ps.ray);
        ++chunk.rays;
        if (!hit.valid()) break;
        const Shape& shape = ctx_.scene.shapes[size_t(hit.shape)];
        const Material& mat = ctx_.scene.ShadingMaterial(shape.material, hit.uv, scratch);
        const Vec3 wo = -ps.ray.d / float(Length(ps.ray.d));
        const VertexBSDF bsdf(mat, hit.ng, hit.ns, wo, TransportMode::kImportance);
        if (!bsdf.valid) break;

        // Complete the quantities with the segment just traced [VCM (31)-(36)]. A path
        // from the environment starts with a solid-angle pdf: no distance on its first
        // segment [VCM section 5.1].
        const double dist = double(hit.t) * Length(ps.ray.d);
        const bool from_infinity = es.infinite && ps.length == 1;
        mis::AfterSegment(ps.mis, from_infinity ? 1.0 : dist * dist, bsdf.cos_wo_geo);

        if (!bsdf.delta()) {
            // A black or broken throughput adds nothing to any strategy.
            if ((use_vc_ || use_vm_) && IsFinite(ps.beta) && !IsBlack(ps.beta))
                chunk.vertices.push_back(MakeLightVertex(hit, wo, ps));
            if ((use_vc_ || mode_ == Mode::kLightTrace) && ps.length + 1 <= st.max_depth)
                ConnectToCamera(hit, bsdf, ps, k, chunk);
        }
        // Stop if one more segment would make the path longer than allowed.
        if (ps.length + 2 > st.max_depth) break;
        ps.at = hit;
        const float ul = s.Get1D(), ub1 = s.Get1D(), ub2 = s.Get1D(), urr = s.Get1D();
        if (!SampleScattering(bsdf, ul, ub1, ub2, urr, TransportMode::kImportance, k, ps))
            break;
    }
}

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

// Merging with the light vertices within r [VCM (37)-(39)].
inline void VertexCM::Merge(const SurfaceHit& hit, const VertexBSDF& bsdf,
                            const PathState& ps, const Constants& k, uint64_t& merges,
                            Color& L) const {
    const int max_depth = ctx_.settings.max_depth;
    Color sum(0.0f);
    uint64_t found = 0;
    const float inv_cont = 1 / bsdf.cont;
    grid_.Query(
        hit.p, [&](uint32_t slot) -> const Vec3& { return vertices_[slot].p; },
        [&](uint32_t slot) {
            const LightVertex& v = vertices_[slot];
            if (v.length() + ps.length > max_depth) return;
            ++found;
            float cos_cam, cos_geo, cam_dir, cam_rev;
            const Vec3 wl = v.wo();
            const Color f = bsdf.Evaluate(wl, cos_cam, cos_geo, cam_dir, cam_rev);
            if (IsBlack(f) || !(cos_geo > 0)) return;
            // The reverse pdf belongs to the light vertex's survival probability: it
            // would govern the light path's continuation.
            cam_rev = cam_rev * inv_cont * cont_of_shape_[size_t(prims_.ShapeOf(v.prim))];
            const double mis =
                mis::WeightMerge(LightState(v, k), ps.mis, cam_dir, cam_rev, k.mis);
            // Irradiance on the geometric surface, seen through the shading normal.
            sum += f * v.beta() * float(mis * cos_cam / cos_geo);
        });
    merges += found;
    L += ps.beta * sum * float(k.vm_normalization);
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

// ---------------------------------------------------------------------------------------
// One iteration: light pass, photon map, splats, camera pass
// ---------------------------------------------------------------------------------------

VertexCM::Constants VertexCM::MakeConstants(uint64_t iteration) const {
    const int W = ctx_.camera.width(), H = ctx_.camera.height();
    Constants k;
    k.iteration = iteration;
    k.light_paths = double(W) * H;
    k.radius = RadiusOf(iteration);
    k.radius2 = k.radius * k.radius;
    const double eta_vcm = 3.14159265358979323846 * double(k.radius2) * k.light_paths;
    k.mis.light_paths = k.light_paths;
    k.mis.vm_weight = use_vm_ ? eta_vcm : 0.0;
    k.mis.vc_weight = use_vc_ ? 1.0 / eta_vcm : 0.0;
    k.vm_normalization = 1.0 / eta_vcm;
    k.bands = (H + band_rows_ - 1) / band_rows_;
    return k;
}

// Refuses an iteration that would not fit, judged by the last one's size (merging keeps
// a second copy in slot order).
void VertexCM::CheckLightVertexMemory() const {
    const uint64_t expected =
        last_vertex_count_ * sizeof(LightVertex) * (use_vm_ ? 2 : 1) * 2;
    const uint64_t available = MemoryAvailableBytes();
    if (expected > available)
        throw std::runtime_error(
            "the light vertices of one iteration need about " +
            std::to_string(expected >> 20) + " MiB but only " +
            std::to_string(available >> 20) +
            " MiB are available: lower the resolution or --max-depth");
}

// Light sub-paths, in fixed chunks of path indices.
void VertexCM::TraceLightPaths(uint64_t iteration, const Constants& k,
                               tbb::task_arena& arena) {
    const uint64_t n_paths =
        uint64_t(ctx_.camera.width()) * uint64_t(ctx_.camera.height());
    const size_t n_chunks = size_t((n_paths + kChunkPaths - 1) / kChunkPaths);
    chunks_.resize(n_chunks);
    arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<size_t>(0, n_chunks, 1),
            [&](const tbb::blocked_range<size_t>& r) {
                // A textured material's values at the current vertex (one per task:
                // constructing a Material per path costs).
                Material scratch;
                for (size_t c = r.begin(); c != r.end(); ++c) {
                    Chunk& ch = chunks_[c];
                    ch.vertices.clear();
                    ch.path_ends.clear();
                    ch.bands.resize(size_t(k.bands));
                    for (auto& b : ch.bands) b.clear();
                    ch.rays = 0;
                    const uint64_t first = uint64_t(c) * kChunkPaths;
                    const uint64_t last = std::min(n_paths, first + kChunkPaths);
                    for (uint64_t p = first; p < last; ++p) {
                        TraceLightPath(iteration, p, k, ch, scratch);
                        ch.path_ends.push_back(uint32_t(ch.vertices.size()));
                    }
                }
            },
            tbb::simple_partitioner());
    });
}

// Each chunk's first vertex in the path order of all light vertices (the last entry is
// the total).
std::vector<size_t> VertexCM::IndexLightPaths() {
    const size_t n_chunks = chunks_.size();
    std::vector<size_t> offset(n_chunks + 1, 0);
    uint64_t rays = 0;
    for (size_t c = 0; c < n_chunks; ++c) {
        offset[c + 1] = offset[c] + chunks_[c].vertices.size();
        rays += chunks_[c].rays;
    }
    const size_t total = offset[n_chunks];
    if (total >= std::numeric_limits<uint32_t>::max())
        throw std::runtime_error("more than 2^32 light vertices in one iteration");
    stats_.rays += rays;
    stats_.light_vertices += total;
    last_vertex_count_ = total;
    return offset;
}

// Merging's photon map: the vertices again, in the grid's slot order (a bucket's
// vertices contiguous). offset: IndexLightPaths's.
void VertexCM::BuildPhotonMap(const std::vector<size_t>& offset, const Constants& k,
                              tbb::task_arena& arena) {
    const size_t n_chunks = chunks_.size();
    const size_t total = offset[n_chunks];
    if (total * sizeof(LightVertex) > MemoryAvailableBytes())
        throw std::runtime_error("the photon map of one iteration needs " +
                                 std::to_string((total * sizeof(LightVertex)) >> 20) +
                                 " MiB, more than is available");
    // The grid reads positions many times: gather them once, contiguously.
    std::vector<Vec3>& positions = positions_;
    positions.resize(total);
    arena.execute([&] {
        tbb::parallel_for(size_t(0), n_chunks, [&](size_t c) {
            const Chunk& ch = chunks_[c];
            for (size_t j = 0; j < ch.vertices.size(); ++j)
                positions[offset[c] + j] = ch.vertices[j].p;
        });
    });
    grid_.Build(
        total, [&](size_t i) -> const Vec3& { return positions[i]; }, k.radius, arena,
        slot_of_);
    vertices_.resize(total);
    arena.execute([&] {
        tbb::parallel_for(size_t(0), n_chunks, [&](size_t c) {
            const Chunk& ch = chunks_[c];
            for (size_t j = 0; j < ch.vertices.size(); ++j)
                vertices_[slot_of_[offset[c] + j]] = ch.vertices[j];
        });
    });
}

// The light vertices as stored (merging: both copies and the grid; the grid's build
// scratch and the slot indices are reported apart).
void VertexCM::RecordPhotonMapBytes() {
    const uint64_t bytes =
        last_vertex_count_ * sizeof(LightVertex) +
        (use_vm_ ? vertices_.size() * sizeof(LightVertex) + grid_.bytes() : 0);
    stats_.photon_map_scratch_bytes = use_vm_ ? grid_.scratch_bytes() +
                                                    positions_.capacity() * sizeof(Vec3) +
                                                    slot_of_.capacity() * sizeof(uint32_t)
                                              : 0;
    uint64_t prev = stats_.photon_map_bytes.load();
    while (bytes > prev && !stats_.photon_map_bytes.compare_exchange_weak(prev, bytes)) {
    }
}

// Light tracing's splats, band by band (in parallel), each band in chunk order
// (deterministic). Returns how many were not finite (and left out).
uint64_t VertexCM::AddSplats(Film& film, const Constants& k,
                             tbb::task_arena& arena) const {
    const uint32_t W = uint32_t(ctx_.camera.width());
    std::atomic<uint64_t> invalid{0};
    arena.execute([&] {
        tbb::parallel_for(0, k.bands, [&](int b) {
            uint64_t bad = 0;
            for (const Chunk& ch : chunks_)
                for (const SplatRecord& sp : ch.bands[size_t(b)]) {
                    const Color c(sp.r, sp.g, sp.b);
                    if (!IsFinite(c)) {
                        ++bad;
                        continue;
                    }
                    film.Add(int(sp.pixel % W), int(sp.pixel / W), c);
                }
            if (bad) invalid += bad;
        });
    });
    return invalid.load();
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

void VertexCM::RunIteration(uint64_t iteration, Film& film, tbb::task_arena& arena) {
    using Clock = std::chrono::steady_clock;
    const Constants k = MakeConstants(iteration);
    CheckLightVertexMemory();
    film_ = &film;
    try {
        const auto t_light = Clock::now();
        TraceLightPaths(iteration, k, arena);
        const std::vector<size_t> offset = IndexLightPaths();
        stats_.light_pass_ns += uint64_t(
            std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t_light)
                .count());

        const auto t_grid = Clock::now();
        if (use_vm_) BuildPhotonMap(offset, k, arena);
        if (use_vm_)
            stats_.grid_build_ns +=
                uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(
                             Clock::now() - t_grid)
                             .count());
        RecordPhotonMapBytes();
    } catch (const std::bad_alloc&) {
        throw std::runtime_error(
            "out of memory storing the light vertices of iteration " +
            std::to_string(iteration) + ": lower the resolution or --max-depth");
    }
    uint64_t invalid = AddSplats(film, k, arena);
    invalid += TraceCameraPaths(iteration, film, k, arena);
    if (invalid) stats_.invalid_samples += invalid;
    film.AddIterations(1);
}

}  // namespace lumenfarm
