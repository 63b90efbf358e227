// VertexCM's light pass: light sub-paths, their stored vertices and their connections to
// the camera (light tracing).
//
// A chunk's light paths are traced one after the other, each vertex stored in the chunk
// at once (so a path's vertices form a contiguous run, by length, as connections in
// core/vcm_camera.cpp read them through Chunk::path_ends). A vertex's connection to the
// camera is prepared at once (its splats staged, its shadow ray queued); the shadow rays
// of a group of consecutive chunks are traced together at the end, sorted by the pixel
// they reach (Morton order) and as coherent packets: rays to the camera from points that
// project to neighbouring pixels are alike. The visible connections' splats then go to
// their chunk's bands in the order they were made (path order, by length within a path),
// so each band's order is fixed, independent of threads, and the image is the one a
// path-by-path loop tracing each shadow ray at once makes.
//
// Measured and left out: tracing a chunk's paths as a stream (all paths advancing one
// segment at a time, continuation rays in incoherent packets of 8, vertices sorted back
// into path order at the end) saved about 5% of Embree's time on those rays but cost
// more in staging and copying than it saved (about 3% more CPU time per BPT iteration on
// the Cornell box); shadow rays in their order of creation traced as coherent packets
// took twice as long as incoherent ones, sorted by pixel they are the fastest.
#include <algorithm>
#include <cmath>

#include "core/rng.h"
#include "core/vcm.h"
#include "core/vcm_internal.h"

namespace lumenfarm {

// A light sub-path being traced.
struct VertexCM::LightPath {
    PathState ps;
    Sampler sampler{0};
    bool infinite = false;  // from the environment
};

// A task's buffers for one group of chunks at a time (reused: they only grow).
struct VertexCM::LightStream {
    // Connections to the camera with at least one splat, their shadow rays and splats, in
    // the order they were made.
    struct Connection {
        uint32_t first_splat, end_splat;
    };
    struct PendingSplat {
        int px, py;
        Color c;
    };
    std::vector<Connection> connections;
    std::vector<uint32_t> chunk_connections;  // each chunk's first connection; the end
    std::vector<Ray> shadow_rays;
    std::vector<PendingSplat> splats;
    std::vector<char> occluded;
    // The shadow rays in image order: radix sort keys and scratch.
    std::vector<uint32_t> keys, key_tmp, ray_order, order_tmp;
    std::vector<Ray> sorted_rays;
    std::vector<char> sorted_occluded;
    // A textured material's values at the current vertex (reset for every chunk: the
    // buffers are kept from render to render).
    MaterialScratch material;
};

namespace {
// The bits of v (< 2^8) spread to the even bit positions.
inline uint32_t SpreadBits(uint32_t v) {
    v &= 0xff;
    v = (v | (v << 8)) & 0x00ff00ffu;
    v = (v | (v << 4)) & 0x0f0f0f0fu;
    v = (v | (v << 2)) & 0x33333333u;
    v = (v | (v << 1)) & 0x55555555u;
    return v;
}
}  // namespace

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

// Light tracing: connects a light vertex to the camera (t = 1) [VCM (46)-(47)]: stages a
// splat on every pixel whose filter covers the vertex's image, and queues the shadow ray
// that decides whether they count (FinishLightGroup).
inline void VertexCM::ConnectToCamera(const SurfaceHit& hit, const VertexBSDF& bsdf,
                                      const PathState& ps, const Constants& k,
                                      LightStream& s) const {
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
    // Every pixel whose filter covers the point (camera.h), with its weight.
    const PixelFilter pf = cam.filter();
    const float rad = FilterRadius(pf);
    const float rx = raster->first, ry = raster->second;
    const int x0 = std::max(0, int(std::floor(rx - 0.5f - rad)) + 1);
    const int x1 = std::min(cam.width() - 1, int(std::floor(rx - 0.5f + rad)));
    const int y0 = std::max(0, int(std::floor(ry - 0.5f - rad)) + 1);
    const int y1 = std::min(cam.height() - 1, int(std::floor(ry - 0.5f + rad)));
    // The filter's weights of the columns, once (a filter spans at most 3 pixels).
    constexpr int kMaxSpan = 3;
    float wxs[kMaxSpan];
    const int nx = std::min(x1 - x0 + 1, kMaxSpan);
    for (int j = 0; j < nx; ++j) wxs[j] = FilterPdf(pf, x0 + j, cam.width(), rx);
    const Color beta_f = ps.beta * f;
    const uint32_t first = uint32_t(s.splats.size());
    for (int py = y0; py <= y1; ++py) {
        const float wy = FilterPdf(pf, py, cam.height(), ry);
        if (!(wy > 0)) continue;
        for (int j = 0; j < nx; ++j) {
            const float wx = wxs[j];
            if (!(wx > 0)) continue;
            const double fw = double(wx) * wy;
            const double mis =
                mode_ == Mode::kLightTrace
                    ? 1.0
                    : mis::WeightToCamera(ps.mis, img_to_surface * fw, pdf_rev, k.mis);
            const Color c = beta_f * float(mis * value_factor * fw);
            if (IsBlack(c)) continue;
            s.splats.push_back({x0 + j, py, c});
        }
    }
    const uint32_t end = uint32_t(s.splats.size());
    if (end == first) return;
    s.connections.push_back({first, end});
    s.shadow_rays.push_back(
        SpawnRayTo(hit.p, hit.p_error, hit.ng, cam.position(), Vec3(0.0f), Vec3(0.0f)));
}

// One vertex of a light path, `hit` (its ray's): stores it in the chunk, connects it to
// the camera and samples the next segment. False when the path ends here.
inline bool VertexCM::LightBounce(LightPath& path, const SurfaceHit& hit,
                                  const Constants& k, Chunk& chunk,
                                  LightStream& s) const {
    const RenderSettings& st = ctx_.settings;
    PathState& ps = path.ps;
    if (!hit.valid()) return false;
    const Shape& shape = ctx_.scene.shapes[size_t(hit.shape)];
    const Material& mat = ctx_.scene.ShadingMaterial(shape.material, hit.uv, s.material);
    const Vec3 wo = -ps.ray.d / float(Length(ps.ray.d));
    const VertexBSDF bsdf(mat, hit.ng, hit.ns, wo, TransportMode::kImportance);
    if (!bsdf.valid) return false;

    // Complete the quantities with the segment just traced [VCM (31)-(36)]. A path from
    // the environment starts with a solid-angle pdf: no distance on its first segment
    // [VCM section 5.1].
    const double dist = double(hit.t) * Length(ps.ray.d);
    const bool from_infinity = path.infinite && ps.length == 1;
    mis::AfterSegment(ps.mis, from_infinity ? 1.0 : dist * dist, bsdf.cos_wo_geo);

    if (!bsdf.delta()) {
        // A black or broken throughput adds nothing to any strategy.
        if ((use_vc_ || use_vm_) && IsFinite(ps.beta) && !IsBlack(ps.beta))
            chunk.vertices.push_back(MakeLightVertex(hit, wo, ps));
        if ((use_vc_ || mode_ == Mode::kLightTrace) && ps.length + 1 <= st.max_depth)
            ConnectToCamera(hit, bsdf, ps, k, s);
    }
    // Stop if one more segment would make the path longer than allowed.
    if (ps.length + 2 > st.max_depth) return false;
    ps.at = hit;
    Sampler& sm = path.sampler;
    const float ul = sm.Get1D(), ub1 = sm.Get1D(), ub2 = sm.Get1D(), urr = sm.Get1D();
    if (!SampleScattering(bsdf, ul, ub1, ub2, urr, TransportMode::kImportance, k, ps))
        return false;
    ++ps.length;
    return true;
}

// s.ray_order = the connections sorted by the Morton code of the square of pixels
// holding their first splat (a stable radix sort on 16 bits: a function of the group
// alone), s.sorted_rays their shadow rays in that order. The squares are as small as
// keep 256 of them across the image's larger side.
void VertexCM::SortConnections(LightStream& s) const {
    const int side = std::max(ctx_.camera.width(), ctx_.camera.height());
    int shift = 0;
    while ((side - 1) >> shift >= 256) ++shift;
    const size_t n = s.connections.size();
    s.keys.resize(n);
    s.key_tmp.resize(n);
    s.ray_order.resize(n);
    s.order_tmp.resize(n);
    for (size_t i = 0; i < n; ++i) {
        const LightStream::PendingSplat& sp = s.splats[s.connections[i].first_splat];
        s.keys[i] = SpreadBits(uint32_t(sp.px >> shift)) |
                    SpreadBits(uint32_t(sp.py >> shift)) << 1;
        s.ray_order[i] = uint32_t(i);
    }
    uint32_t count[256];
    for (int digit = 0; digit < 16; digit += 8) {
        std::fill(count, count + 256, 0u);
        for (size_t i = 0; i < n; ++i) ++count[(s.keys[i] >> digit) & 255];
        uint32_t sum = 0;
        for (uint32_t& c : count) {
            const uint32_t c0 = c;
            c = sum;
            sum += c0;
        }
        for (size_t i = 0; i < n; ++i) {
            const uint32_t d = count[(s.keys[i] >> digit) & 255]++;
            s.key_tmp[d] = s.keys[i];
            s.order_tmp[d] = s.ray_order[i];
        }
        s.keys.swap(s.key_tmp);
        s.ray_order.swap(s.order_tmp);
    }
    s.sorted_rays.resize(n);
    s.sorted_occluded.resize(n);
    for (size_t i = 0; i < n; ++i) s.sorted_rays[i] = s.shadow_rays[s.ray_order[i]];
}

// The shadow rays to the camera of chunks [c0, c1), then each chunk's visible splats in
// the order they were made.
void VertexCM::FinishLightGroup(LightStream& s, size_t c0, size_t c1) {
    const size_t n_conn = s.connections.size();
    s.occluded.resize(n_conn);
    static_assert(sizeof(bool) == sizeof(char));
    if (n_conn > 0) {
        SortConnections(s);
        ctx_.accel.Occluded(s.sorted_rays.data(), int(n_conn),
                            reinterpret_cast<bool*>(s.sorted_occluded.data()), true);
        for (size_t i = 0; i < n_conn; ++i)
            s.occluded[s.ray_order[i]] = s.sorted_occluded[i];
    }
    for (size_t c = c0; c < c1; ++c) {
        Chunk& chunk = chunks_[c];
        const uint32_t begin = s.chunk_connections[c - c0];
        const uint32_t end = s.chunk_connections[c - c0 + 1];
        chunk.rays += end - begin;
        for (uint32_t i = begin; i < end; ++i) {
            if (s.occluded[i]) continue;
            const LightStream::Connection& cn = s.connections[i];
            for (uint32_t j = cn.first_splat; j < cn.end_splat; ++j)
                Splat(chunk, s.splats[j].px, s.splats[j].py, s.splats[j].c);
        }
    }
}

// The light paths of chunk c, one after the other.
void VertexCM::TraceLightChunk(uint64_t iteration, size_t c, const Constants& k,
                               Chunk& chunk, LightStream& s) const {
    const RenderSettings& st = ctx_.settings;
    const uint64_t n_total =
        uint64_t(ctx_.camera.width()) * uint64_t(ctx_.camera.height());
    const uint64_t first = uint64_t(c) * kChunkPaths;
    const uint64_t last = std::min(n_total, first + kChunkPaths);
    s.material.Reset();
    chunk.vertices.clear();
    chunk.path_ends.clear();
    chunk.bands.resize(size_t(k.bands));
    for (auto& b : chunk.bands) b.clear();
    chunk.rays = 0;
    for (uint64_t p = first; p < last; ++p) {
        Sampler sm(StreamKey(st.seed, iteration, StreamPurpose::kLightPath, p));
        const float u_sel = sm.Get1D(), u1 = sm.Get1D(), u2 = sm.Get1D(), u3 = sm.Get1D(),
                    u4 = sm.Get1D();
        const EmissionSample es = ctx_.lights.Emit(u_sel, u1, u2, u3, u4);
        if (es.valid()) {
            LightPath path{StartLightPath(es, k), sm, es.infinite};
            // Each round lengthens the path by one segment, up to max_depth.
            for (bool more = true; more;) {
                const SurfaceHit hit = ctx_.accel.Intersect(path.ps.ray);
                ++chunk.rays;
                more = LightBounce(path, hit, k, chunk, s);
            }
        }
        chunk.path_ends.push_back(uint32_t(chunk.vertices.size()));
    }
}

// The light paths of chunks [c0, c1), their shadow rays to the camera traced together.
void VertexCM::TraceLightGroup(uint64_t iteration, size_t c0, size_t c1,
                               const Constants& k, LightStream& s) {
    s.connections.clear();
    s.shadow_rays.clear();
    s.splats.clear();
    s.chunk_connections.assign(1, 0);
    for (size_t c = c0; c < c1; ++c) {
        TraceLightChunk(iteration, c, k, chunks_[c], s);
        s.chunk_connections.push_back(uint32_t(s.connections.size()));
    }
    FinishLightGroup(s, c0, c1);
}

// Light sub-paths, in fixed chunks of path indices, in groups of consecutive chunks
// whose shadow rays to the camera are traced together: the more rays, the closer their
// neighbours in image order. The group size depends on the image size alone, so the
// packets are the same for any thread count; enough groups remain to balance the load.
void VertexCM::TraceLightPaths(uint64_t iteration, const Constants& k,
                               tbb::task_arena& arena) {
    const uint64_t n_paths =
        uint64_t(ctx_.camera.width()) * uint64_t(ctx_.camera.height());
    const size_t n_chunks = size_t((n_paths + kChunkPaths - 1) / kChunkPaths);
    chunks_.resize(n_chunks);
    const size_t group =
        std::clamp<size_t>(n_chunks / kMinLightGroups, 1, kMaxGroupChunks);
    const size_t n_groups = (n_chunks + group - 1) / group;
    arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<size_t>(0, n_groups, 1),
            [&](const tbb::blocked_range<size_t>& r) {
                thread_local LightStream stream;
                for (size_t g = r.begin(); g != r.end(); ++g)
                    TraceLightGroup(iteration, g * group,
                                    std::min(n_chunks, (g + 1) * group), k, stream);
            },
            tbb::simple_partitioner());
    });
}

}  // namespace lumenfarm
