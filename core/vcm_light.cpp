// VertexCM's light pass: light sub-paths, their stored vertices and their connections to
// the camera (light tracing).
#include <algorithm>
#include <cmath>

#include "core/rng.h"
#include "core/vcm.h"
#include "core/vcm_internal.h"

namespace lumenfarm {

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

}  // namespace lumenfarm
