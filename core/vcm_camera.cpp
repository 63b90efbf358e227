// VertexCM's camera pass: camera sub-paths and, at each of their vertices, the emission
// they hit, next-event estimation, the connections to the pixel's light sub-path and
// merging.
//
// Traced in streams: the camera sub-paths of a tile advance together, one bounce at a
// time (intersect all, then every live path's strategies at its new vertex, then all the
// shadow rays those produced), so Embree sees batches. Camera rays go in coherent
// packets of 4 x 2 pixels, continuation rays and shadow rays in packets of 8 (Accel's
// batch queries), the shadow rays grouped by the octant of their direction. At a vertex
// each strategy that connects produces shadow-ray candidates: next-event estimation one,
// the connections one per light vertex that passes the depth test and contributes; an
// unoccluded candidate adds its contribution to its path.
//
// Determinism: every path draws from its own keyed stream, the same dimensions in the
// same order as a path traced alone, and adds to its estimate in the order a path traced
// alone would: at a vertex the emission it finds, then its candidates in their order
// (next-event estimation, then the light vertices by index) as far as unoccluded, then
// its merges. So an estimate depends on its pixel and iteration only, never on the paths
// it shares a stream with (the packets of a tile are a function of the tile).
//
// A light vertex's surface, material and BSDF are restored from its 32 bytes when a
// connection first needs them and kept for its camera path's later vertices, in a pool
// with one slot per light vertex of the tile's pixels.
#include <algorithm>
#include <cmath>
#include <optional>
#include <vector>

#include "core/rng.h"
#include "core/vcm.h"
#include "core/vcm_internal.h"

namespace lumenfarm {

struct VertexCM::CameraPass {
    // The light vertices of a path's pixel (where the light pass stored them) and their
    // first slot in the pool.
    struct LightRange {
        const LightVertex* vertices = nullptr;
        uint32_t count = 0;
        uint32_t pool = 0;
    };
    // A light vertex as connections use it: its BSDF, error bound, throughput and MIS
    // quantities, decoded once per camera path.
    struct LightEnd {
        VertexBSDF bsdf;
        Vec3 p_error;
        Color beta;
        mis::State mis;
    };
    // A thread's buffers, reused tile after tile (they only grow). Indexed by a path's
    // index in its tile (paths, pixels, estimates, light ranges), by its place among the
    // live paths (rays, hits), by candidate (shadow_*) or by pool slot.
    struct Buffers {
        std::vector<int> xs, ys;
        std::vector<PathState> paths;
        std::vector<Sampler> samplers;
        std::vector<Color> L, merged;
        std::vector<LightRange> light;
        std::vector<uint32_t> live;
        std::vector<Ray> rays;
        std::vector<SurfaceHit> hits;
        std::vector<Ray> shadow_rays;
        std::vector<Color> shadow_c;
        std::vector<uint32_t> shadow_index;
        std::vector<char> occluded;
        std::vector<Ray> sorted_rays;       // the candidates' rays by octant
        std::vector<uint32_t> sorted_from;  // the candidate of each sorted ray
        std::vector<char> sorted_occluded;
        std::vector<uint32_t> merged_index;  // the paths that merged at this bounce
        std::vector<std::optional<LightEnd>> pool;
        std::vector<Material> pool_material;  // a textured material's values there
        // A slot holds a vertex of this tile's when its stamp is the tile's: slots are
        // never cleared (a tile's pool of long light paths is larger than the cache).
        std::vector<uint32_t> pool_stamp;
        uint32_t stamp = 0;
        Material scratch;  // a textured material's values at a camera vertex
    };

    const VertexCM& vcm;
    const Constants& k;
    Buffers& b;
    uint64_t rays = 0, merges = 0;

    void Run(uint64_t iteration, const FilmTile& tile);
    void Start(uint64_t iteration, uint32_t i);
    void StartLightRanges();
    bool Bounce(uint32_t i, const SurfaceHit& hit);
    template <class MisWeight>
    void AddEmitterHit(const PathState& ps, const Color& Le, MisWeight mis_weight,
                       Color& L) const;
    void QueueLightSample(uint32_t i, const SurfaceHit& hit, const VertexBSDF& bsdf,
                          float u_sel, float u1, float u2);
    void QueueConnections(uint32_t i, const SurfaceHit& hit, const VertexBSDF& bsdf);
    void QueueConnection(uint32_t i, const LightVertex& v, uint32_t slot,
                         const SurfaceHit& hit, const VertexBSDF& bsdf);
    const LightEnd& Restore(const LightVertex& v, uint32_t slot);
    void TraceShadowRays(bool coherent);
};

// ---------------------------------------------------------------------------------------
// Starting the stream
// ---------------------------------------------------------------------------------------

// Path i's primary ray through raster position (x + jx, y + jy) after the pixel filter,
// and the MIS quantities of its solid-angle pdf: the filter's density on the image
// plane, whose pixels have area one.
void VertexCM::CameraPass::Start(uint64_t iteration, uint32_t i) {
    const Camera& cam = vcm.ctx_.camera;
    const int x = b.xs[i], y = b.ys[i];
    const uint64_t pixel = uint64_t(y) * uint64_t(cam.width()) + uint64_t(x);
    Sampler& s = b.samplers[i];
    s = Sampler(
        StreamKey(vcm.ctx_.settings.seed, iteration, StreamPurpose::kCameraPath, pixel));
    const float jx = s.Get1D(), jy = s.Get1D();
    PathState& ps = b.paths[i];  // every field a path reads before it writes it
    ps.beta = Color(1.0f);
    ps.length = 1;
    ps.specular_path = true;
    float filter_x, filter_y;  // the pixel filter's density at the chosen raster position
    ps.ray = cam.GenerateRay(SampleFilter(cam.filter(), x, cam.width(), jx, filter_x),
                             SampleFilter(cam.filter(), y, cam.height(), jy, filter_y));
    const double cos_at_cam = Dot(cam.direction(), ps.ray.d);
    const double img_dist = vcm.image_plane_dist_ / cos_at_cam;
    const double camera_pdfW =
        img_dist * img_dist / cos_at_cam * double(filter_x) * double(filter_y);
    ps.mis = mis::CameraStart(camera_pdfW, k.mis);
    b.L[i] = Color(0.0f);
}

// Each path's light sub-path (the one with its pixel's index) and its slots in the pool,
// emptied.
void VertexCM::CameraPass::StartLightRanges() {
    const size_t n = b.xs.size();
    const int W = vcm.ctx_.camera.width();
    uint32_t total = 0;
    for (size_t i = 0; i < n; ++i) {
        const uint64_t pixel = uint64_t(b.ys[i]) * uint64_t(W) + uint64_t(b.xs[i]);
        const Chunk& ch = vcm.chunks_[size_t(pixel / kChunkPaths)];
        const size_t local = size_t(pixel % kChunkPaths);
        const uint32_t begin = local == 0 ? 0 : ch.path_ends[local - 1];
        const uint32_t end = ch.path_ends[local];
        b.light[i] = {ch.vertices.data() + begin, end - begin, total};
        total += end - begin;
    }
    if (b.pool.size() < total) {
        b.pool.resize(total);
        b.pool_material.resize(total);
        b.pool_stamp.resize(total, 0);
    }
    if (++b.stamp == 0) {  // wrapped: forget every slot
        std::fill(b.pool_stamp.begin(), b.pool_stamp.end(), 0);
        b.stamp = 1;
    }
}

// ---------------------------------------------------------------------------------------
// The strategies at a camera vertex
// ---------------------------------------------------------------------------------------

// Emission Le found by the camera path (s = 0) [VCM (42)-(43)]. mis_weight() gives the
// balance weight against the other strategies; it is asked only where one could make the
// path.
template <class MisWeight>
void VertexCM::CameraPass::AddEmitterHit(const PathState& ps, const Color& Le,
                                         MisWeight mis_weight, Color& L) const {
    if (ps.length == 1) {
        L += ps.beta * Le;  // seen directly: no other strategy makes it
    } else if (vcm.use_vm_ && !vcm.use_vc_) {
        if (ps.specular_path) L += ps.beta * Le;  // merging cannot make these
    } else if (vcm.use_vc_) {
        L += ps.beta * Le * float(mis_weight());
    }
}

// Next-event estimation (s = 1) [VCM (44)-(45)]: one candidate.
void VertexCM::CameraPass::QueueLightSample(uint32_t i, const SurfaceHit& hit,
                                            const VertexBSDF& bsdf, float u_sel, float u1,
                                            float u2) {
    const PathState& ps = b.paths[i];
    const LightSample ls = vcm.ctx_.lights.Sample(hit.p, u_sel, u1, u2);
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
    b.shadow_rays.push_back(
        ls.infinite ? SpawnRay(hit, ls.wi)
                    : SpawnRayTo(hit.p, hit.p_error, hit.ng, ls.p, ls.p_error, ls.n));
    b.shadow_c.push_back(ps.beta * c);
    b.shadow_index.push_back(i);
}

// Connections to the vertices of this pixel's light path (s, t >= 2) [VCM (40)-(41)]:
// one candidate per vertex within the maximum depth that contributes.
void VertexCM::CameraPass::QueueConnections(uint32_t i, const SurfaceHit& hit,
                                            const VertexBSDF& bsdf) {
    const int max_depth = vcm.ctx_.settings.max_depth;
    const int length = b.paths[i].length;
    const LightRange& r = b.light[i];
    for (uint32_t j = 0; j < r.count; ++j) {
        const LightVertex& v = r.vertices[j];
        if (v.length() + 1 + length > max_depth) break;  // stored by length
        QueueConnection(i, v, r.pool + j, hit, bsdf);
    }
}

// Light vertex v as connections use it, restored in pool slot `slot` when first asked
// for.
const VertexCM::CameraPass::LightEnd& VertexCM::CameraPass::Restore(const LightVertex& v,
                                                                    uint32_t slot) {
    std::optional<LightEnd>& cached = b.pool[slot];
    if (b.pool_stamp[slot] != b.stamp) {
        b.pool_stamp[slot] = b.stamp;
        const Scene& scene = vcm.ctx_.scene;
        const VertexSurface sf = RestoreSurface(scene.shapes, vcm.prims_, v);
        const Material& lm = scene.ShadingMaterial(
            scene.shapes[size_t(sf.shape)].material, sf.uv, b.pool_material[slot]);
        cached.emplace(
            LightEnd{VertexBSDF(lm, sf.ng, sf.ns, v.wo(), TransportMode::kImportance),
                     sf.p_error, v.beta(), vcm.LightState(v, k)});
    }
    return *cached;
}

void VertexCM::CameraPass::QueueConnection(uint32_t i, const LightVertex& v,
                                           uint32_t slot, const SurfaceHit& hit,
                                           const VertexBSDF& bsdf) {
    const PathState& ps = b.paths[i];
    Vec3 dir = v.p - hit.p;
    const float dist2 = LengthSquared(dir);
    if (!(dist2 > 0)) return;
    const float d = std::sqrt(dist2);
    dir /= d;
    float cos_cam, cos_cam_geo, cam_dir, cam_rev;
    const Color f_cam = bsdf.Evaluate(dir, cos_cam, cos_cam_geo, cam_dir, cam_rev);
    if (IsBlack(f_cam)) return;
    const LightEnd& end = Restore(v, slot);
    const VertexBSDF& lbsdf = end.bsdf;
    if (!lbsdf.valid) return;
    float cos_light, cos_light_geo, l_dir, l_rev;
    const Color f_light = lbsdf.Evaluate(-dir, cos_light, cos_light_geo, l_dir, l_rev);
    if (IsBlack(f_light)) return;
    const double G = double(lbsdf.ThroughputCos(-dir, cos_light)) * cos_cam / dist2;
    const double cam_dirA = double(cam_dir) * cos_light_geo / dist2;
    const double l_dirA = double(l_dir) * cos_cam_geo / dist2;
    const double mis =
        mis::WeightConnect(end.mis, ps.mis, cam_dirA, cam_rev, l_dirA, l_rev, k.mis);
    const Color c = f_cam * f_light * end.beta * float(mis * G);
    if (IsBlack(c)) return;
    b.shadow_rays.push_back(
        SpawnRayTo(hit.p, hit.p_error, hit.ng, v.p, end.p_error, lbsdf.ng));
    b.shadow_c.push_back(ps.beta * c);
    b.shadow_index.push_back(i);
}

// ---------------------------------------------------------------------------------------
// A bounce
// ---------------------------------------------------------------------------------------

// Path i at the hit of its ray: emission, the strategies (candidates queued, merges kept
// apart until the candidates are resolved) and the next ray. False when the path ends.
bool VertexCM::CameraPass::Bounce(uint32_t i, const SurfaceHit& hit) {
    const RenderContext& ctx = vcm.ctx_;
    PathState& ps = b.paths[i];
    Color& L = b.L[i];
    if (!hit.valid()) {
        // Escaped to the environment (s = 0), weighed with the quantities as they were
        // before this segment, which has no end point [VCM section 5.1].
        if (ctx.lights.env()) {
            const Vec3 d = Normalize(ps.ray.d);
            const auto mis_weight = [&] {
                return mis::WeightEmitterHit(ps.mis, ctx.lights.EnvPdfW(d),
                                             ctx.lights.EnvEmissionPdfW(d));
            };
            AddEmitterHit(ps, ctx.lights.EnvRadiance(d), mis_weight, L);
        }
        return false;
    }
    const Shape& shape = ctx.scene.shapes[size_t(hit.shape)];
    const Material& mat = ctx.scene.ShadingMaterial(shape.material, hit.uv, b.scratch);
    const Vec3 wo = -ps.ray.d;
    const VertexBSDF bsdf(mat, hit.ng, hit.ns, wo, TransportMode::kRadiance);

    const double dist = hit.t;
    mis::AfterSegment(ps.mis, dist * dist, std::max(1e-12, double(bsdf.cos_wo_geo)));

    if (shape.emissive()) {
        const Color Le = EmittedRadiance(shape, hit.ng, wo);
        if (!IsBlack(Le)) {
            const auto mis_weight = [&] {
                const EmitterPdfs pdfs = ctx.lights.Pdfs(hit.shape, hit.prim, hit.ng, wo);
                return mis::WeightEmitterHit(ps.mis, pdfs.direct_pdfA,
                                             pdfs.emission_pdfW);
            };
            AddEmitterHit(ps, Le, mis_weight, L);
        }
    }
    if (vcm.mode_ == Mode::kLightTrace) return false;  // light tracing adds only t = 1
    if (ps.length >= ctx.settings.max_depth || !bsdf.valid) return false;

    Sampler& s = b.samplers[i];
    const float u_sel = s.Get1D(), ul1 = s.Get1D(), ul2 = s.Get1D();
    if (!bsdf.delta()) {
        if (vcm.use_vc_) {
            QueueLightSample(i, hit, bsdf, u_sel, ul1, ul2);
            QueueConnections(i, hit, bsdf);
        }
        if (vcm.use_vm_ && bsdf.cont > 0) {
            b.merged[i] = Color(0.0f);
            vcm.Merge(hit, bsdf, ps, k, merges, b.merged[i]);
            b.merged_index.push_back(i);
        }
    }
    ps.at = hit;
    const float ulb = s.Get1D(), ub1 = s.Get1D(), ub2 = s.Get1D(), urr = s.Get1D();
    if (!vcm.SampleScattering(bsdf, ulb, ub1, ub2, urr, TransportMode::kRadiance, k, ps))
        return false;
    ++ps.length;
    return true;
}

// The octant of a direction (the signs of its components).
inline int Octant(const Vec3& d) {
    return (d.x < 0 ? 1 : 0) | (d.y < 0 ? 2 : 0) | (d.z < 0 ? 4 : 0);
}

// The bounce's candidates in packets of rays with directions in the same octant, kept in
// queue order within an octant (neighbouring paths' rays stay neighbours): a packet's
// rays then share more of their traversal. Each unoccluded candidate then adds to its
// path, in queue order; then the bounce's merges.
void VertexCM::CameraPass::TraceShadowRays(bool coherent) {
    const size_t n = b.shadow_rays.size();
    if (n > 0) {
        uint32_t start[9] = {};
        for (const Ray& r : b.shadow_rays) ++start[Octant(r.d) + 1];
        for (int o = 0; o < 8; ++o) start[o + 1] += start[o];
        b.sorted_rays.resize(n);
        b.sorted_from.resize(n);
        for (size_t q = 0; q < n; ++q) {
            const uint32_t pos = start[Octant(b.shadow_rays[q].d)]++;
            b.sorted_rays[pos] = b.shadow_rays[q];
            b.sorted_from[pos] = uint32_t(q);
        }
        b.sorted_occluded.resize(n);
        static_assert(sizeof(bool) == sizeof(char));
        vcm.ctx_.accel.Occluded(b.sorted_rays.data(), int(n),
                                reinterpret_cast<bool*>(b.sorted_occluded.data()),
                                coherent);
        b.occluded.resize(n);
        for (size_t pos = 0; pos < n; ++pos)
            b.occluded[b.sorted_from[pos]] = b.sorted_occluded[pos];
        rays += n;
        for (size_t q = 0; q < n; ++q)
            if (!b.occluded[q]) b.L[b.shadow_index[q]] += b.shadow_c[q];
    }
    for (const uint32_t i : b.merged_index) b.L[i] += b.merged[i];
}

// The tile's camera paths, pixels in blocks of 4 x 2 (a packet of camera rays covers a
// compact patch of the image), bounce by bounce until none is left.
void VertexCM::CameraPass::Run(uint64_t iteration, const FilmTile& tile) {
    b.xs.clear();
    b.ys.clear();
    for (int by = tile.y0(); by < tile.y1(); by += 2)
        for (int bx = tile.x0(); bx < tile.x1(); bx += 4)
            for (int y = by; y < std::min(by + 2, tile.y1()); ++y)
                for (int x = bx; x < std::min(bx + 4, tile.x1()); ++x) {
                    b.xs.push_back(x);
                    b.ys.push_back(y);
                }
    const size_t n = b.xs.size();
    for (auto* v : {&b.L, &b.merged}) v->resize(n);
    b.paths.resize(n);
    b.samplers.resize(n, Sampler(0));
    b.light.resize(n);
    b.live.resize(n);
    b.rays.resize(n);
    b.hits.resize(n);
    for (uint32_t i = 0; i < n; ++i) {
        Start(iteration, i);
        b.live[i] = i;
        b.rays[i] = b.paths[i].ray;
    }
    if (vcm.use_vc_) StartLightRanges();
    for (int depth = 1; !b.live.empty(); ++depth) {
        const size_t live = b.live.size();
        // Camera rays of neighbouring pixels are coherent; later ones are not.
        const bool coherent = depth == 1;
        vcm.ctx_.accel.Intersect(b.rays.data(), int(live), b.hits.data(), coherent);
        rays += live;
        b.shadow_rays.clear();
        b.shadow_c.clear();
        b.shadow_index.clear();
        b.merged_index.clear();
        // Survivors move to the front, their next ray with them (slot `kept` was read
        // already: kept <= j).
        size_t kept = 0;
        for (size_t j = 0; j < live; ++j) {
            const uint32_t i = b.live[j];
            if (!Bounce(i, b.hits[j])) continue;
            b.live[kept] = i;
            b.rays[kept] = b.paths[i].ray;
            ++kept;
        }
        b.live.resize(kept);
        TraceShadowRays(coherent);
    }
}

// Camera sub-paths, by tiles. Returns how many samples were not finite (and left out).
uint64_t VertexCM::TraceCameraPaths(uint64_t iteration, Film& film, const Constants& k,
                                    tbb::task_arena& arena) {
    std::atomic<uint64_t> invalid{0};
    ForEachTile(film, ctx_.settings.tile_size, arena, [&](FilmTile& tile) {
        thread_local CameraPass::Buffers buffers;
        CameraPass pass{*this, k, buffers};
        pass.Run(iteration, tile);
        uint64_t bad = 0;
        for (size_t i = 0; i < buffers.xs.size(); ++i) {
            const Color& L = buffers.L[i];
            if (IsFinite(L))
                tile.Add(buffers.xs[i], buffers.ys[i], L);
            else
                ++bad;
        }
        stats_.rays += pass.rays;
        stats_.merges += pass.merges;
        stats_.samples += uint64_t(buffers.xs.size());
        if (bad) invalid += bad;
    });
    return invalid.load();
}

}  // namespace lumenfarm
