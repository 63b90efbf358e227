// VertexCM's light pass: light sub-paths, their stored vertices and their connections to
// the camera (light tracing).
//
// Traced in streams, as the path tracer's camera paths (core/path_tracer.cpp): the light
// paths of a chunk advance together one segment at a time, their rays intersected in
// batches (Accel's packet queries); each vertex's connection to the camera is prepared
// at once (its splats staged, its shadow ray queued) and all the chunk's shadow rays are
// traced together at the end, sorted by the pixel they reach. A path draws from its own
// keyed stream exactly as it would traced alone. The vertices and splats are staged in
// the order of the stream (by length, then path) and written at the end in path order, by
// length within a path, as a path-by-path loop would write them: connections
// (core/vcm_camera.cpp) read path p's vertices as a contiguous run (Chunk::path_ends),
// and each band's splats stay in a fixed order, independent of threads.
#include <algorithm>
#include <cmath>

#include "core/rng.h"
#include "core/vcm.h"
#include "core/vcm_internal.h"

namespace lumenfarm {

// A task's buffers for the light paths of one chunk at a time (reused across chunks: they
// only grow).
struct VertexCM::LightStream {
    struct Path {
        PathState ps;
        Sampler sampler{0};
        uint32_t local = 0;  // the path's index within its chunk
        bool infinite = false;
    };
    std::vector<Path> paths;     // the chunk's paths that started
    std::vector<uint32_t> live;  // the live ones, in path order; their rays in `rays`
    std::vector<Ray> rays;
    std::vector<SurfaceHit> hits;
    // Vertices in the order they were found, and the path of each.
    std::vector<LightVertex> vertices;
    std::vector<uint32_t> vertex_path;
    // Connections to the camera with at least one splat, their shadow rays and splats.
    struct Connection {
        uint32_t local, first_splat, end_splat;
    };
    struct PendingSplat {
        int px, py;
        Color c;
    };
    std::vector<Connection> connections;
    std::vector<Ray> shadow_rays;
    std::vector<char> occluded;
    std::vector<PendingSplat> splats;
    std::vector<uint32_t> start, order;  // counting sort by path
    // The shadow rays in image order (Morton order of their pixels).
    std::vector<uint32_t> keys, key_tmp, ray_order, order_tmp;
    std::vector<Ray> sorted_rays;
    std::vector<char> sorted_occluded;
    // A textured material's values at the current vertex.
    Material scratch;
};

namespace {
// order = the indices of the items in path order, stable (path_of(i) < n_paths); start[p]
// is path p's first position in it (n_paths + 1 entries: the last is the count).
template <class PathOf>
void SortByPath(size_t n_items, uint32_t n_paths, PathOf path_of,
                std::vector<uint32_t>& start, std::vector<uint32_t>& order) {
    start.assign(size_t(n_paths) + 1, 0);
    for (size_t i = 0; i < n_items; ++i) ++start[size_t(path_of(i)) + 1];
    for (uint32_t p = 0; p < n_paths; ++p) start[p + 1] += start[p];
    order.resize(n_items);
    // Placing advances start[p] to path p + 1's start; shifting by one restores it.
    for (size_t i = 0; i < n_items; ++i) order[start[path_of(i)]++] = uint32_t(i);
    for (uint32_t p = n_paths; p > 0; --p) start[p] = start[p - 1];
    start[0] = 0;
}
// The bits of v (< 2^12) spread to the even bit positions.
inline uint32_t SpreadBits(uint32_t v) {
    v &= 0xfff;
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
// that decides whether they count (FinishLightChunk).
inline void VertexCM::ConnectToCamera(const SurfaceHit& hit, const VertexBSDF& bsdf,
                                      const PathState& ps, uint32_t local,
                                      const Constants& k, LightStream& s) const {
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
    s.connections.push_back({local, first, end});
    s.shadow_rays.push_back(
        SpawnRayTo(hit.p, hit.p_error, hit.ng, cam.position(), Vec3(0.0f), Vec3(0.0f)));
}

// One vertex of live path i (its ray's hit in s.hits[i]): stores it, connects it to the
// camera and samples the next segment. False when the path ends here.
inline bool VertexCM::LightBounce(LightStream& s, size_t i, const Constants& k) const {
    const RenderSettings& st = ctx_.settings;
    LightStream::Path& path = s.paths[s.live[i]];
    PathState& ps = path.ps;
    const SurfaceHit& hit = s.hits[i];
    if (!hit.valid()) return false;
    const Shape& shape = ctx_.scene.shapes[size_t(hit.shape)];
    const Material& mat = ctx_.scene.ShadingMaterial(shape.material, hit.uv, s.scratch);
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
        if ((use_vc_ || use_vm_) && IsFinite(ps.beta) && !IsBlack(ps.beta)) {
            s.vertices.push_back(MakeLightVertex(hit, wo, ps));
            s.vertex_path.push_back(path.local);
        }
        if ((use_vc_ || mode_ == Mode::kLightTrace) && ps.length + 1 <= st.max_depth)
            ConnectToCamera(hit, bsdf, ps, path.local, k, s);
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

// s.ray_order = the connections sorted by the Morton code of their first splat's pixel
// (a stable radix sort: a function of the chunk alone), s.sorted_rays their shadow rays
// in that order.
void VertexCM::SortConnections(LightStream& s) {
    const size_t n = s.connections.size();
    s.keys.resize(n);
    s.key_tmp.resize(n);
    s.ray_order.resize(n);
    s.order_tmp.resize(n);
    for (size_t i = 0; i < n; ++i) {
        const LightStream::PendingSplat& sp = s.splats[s.connections[i].first_splat];
        s.keys[i] = SpreadBits(uint32_t(sp.px)) | SpreadBits(uint32_t(sp.py)) << 1;
        s.ray_order[i] = uint32_t(i);
    }
    uint32_t count[256];
    for (int shift = 0; shift < 24; shift += 8) {
        std::fill(count, count + 256, 0u);
        for (size_t i = 0; i < n; ++i) ++count[(s.keys[i] >> shift) & 255];
        uint32_t sum = 0;
        for (uint32_t& c : count) {
            const uint32_t c0 = c;
            c = sum;
            sum += c0;
        }
        for (size_t i = 0; i < n; ++i) {
            const uint32_t d = count[(s.keys[i] >> shift) & 255]++;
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

// The chunk's shadow rays to the camera, then its splats and vertices in path order.
void VertexCM::FinishLightChunk(LightStream& s, uint32_t n_paths, Chunk& chunk) const {
    const size_t n_conn = s.connections.size();
    s.occluded.resize(n_conn);
    static_assert(sizeof(bool) == sizeof(char));
    // In image order, in coherent packets: rays to the camera from points that project
    // to neighbouring pixels are alike (from nearly the same point in nearly the same
    // direction where both are visible). In the order they were found they are not
    // (traced as coherent packets they were twice as slow).
    if (n_conn > 0) {
        SortConnections(s);
        ctx_.accel.Occluded(s.sorted_rays.data(), int(n_conn),
                            reinterpret_cast<bool*>(s.sorted_occluded.data()), true);
        for (size_t i = 0; i < n_conn; ++i)
            s.occluded[s.ray_order[i]] = s.sorted_occluded[i];
    }
    chunk.rays += n_conn;
    SortByPath(
        n_conn, n_paths, [&](size_t i) { return s.connections[i].local; }, s.start,
        s.order);
    for (const uint32_t ci : s.order) {
        if (s.occluded[ci]) continue;
        const LightStream::Connection& cn = s.connections[ci];
        for (uint32_t j = cn.first_splat; j < cn.end_splat; ++j)
            Splat(chunk, s.splats[j].px, s.splats[j].py, s.splats[j].c);
    }
    const size_t n_vert = s.vertices.size();
    SortByPath(
        n_vert, n_paths, [&](size_t i) { return s.vertex_path[i]; }, s.start, s.order);
    chunk.vertices.resize(n_vert);
    for (size_t j = 0; j < n_vert; ++j) chunk.vertices[j] = s.vertices[s.order[j]];
    chunk.path_ends.resize(n_paths);
    for (uint32_t p = 0; p < n_paths; ++p) chunk.path_ends[p] = s.start[p + 1];
}

// The light paths of chunk c, one segment at a time.
void VertexCM::TraceLightChunk(uint64_t iteration, size_t c, const Constants& k,
                               Chunk& chunk, LightStream& s) const {
    const RenderSettings& st = ctx_.settings;
    const uint64_t n_total =
        uint64_t(ctx_.camera.width()) * uint64_t(ctx_.camera.height());
    const uint64_t first = uint64_t(c) * kChunkPaths;
    const uint32_t n_paths = uint32_t(std::min(n_total, first + kChunkPaths) - first);
    s.paths.clear();
    s.vertices.clear();
    s.vertex_path.clear();
    s.connections.clear();
    s.shadow_rays.clear();
    s.splats.clear();
    for (uint32_t i = 0; i < n_paths; ++i) {
        Sampler sm(StreamKey(st.seed, iteration, StreamPurpose::kLightPath, first + i));
        const float u_sel = sm.Get1D(), u1 = sm.Get1D(), u2 = sm.Get1D(), u3 = sm.Get1D(),
                    u4 = sm.Get1D();
        const EmissionSample es = ctx_.lights.Emit(u_sel, u1, u2, u3, u4);
        if (!es.valid()) continue;
        s.paths.push_back({StartLightPath(es, k), sm, i, es.infinite});
    }
    const size_t n_started = s.paths.size();
    if (s.rays.size() < n_started) {
        s.rays.resize(n_started);
        s.hits.resize(n_started);
    }
    s.live.resize(n_started);
    for (size_t i = 0; i < n_started; ++i) {
        s.live[i] = uint32_t(i);
        s.rays[i] = s.paths[i].ps.ray;
    }
    // Every round lengthens each live path by one segment, up to max_depth.
    for (size_t live = n_started; live > 0;) {
        ctx_.accel.Intersect(s.rays.data(), int(live), s.hits.data(), false);
        chunk.rays += live;
        size_t kept = 0;  // survivors move to the front, in path order
        for (size_t i = 0; i < live; ++i) {
            if (!LightBounce(s, i, k)) continue;
            const uint32_t p = s.live[i];
            s.live[kept] = p;
            s.rays[kept] = s.paths[p].ps.ray;  // slot `kept` was read already
            ++kept;
        }
        live = kept;
    }
    FinishLightChunk(s, n_paths, chunk);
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
                thread_local LightStream stream;
                for (size_t c = r.begin(); c != r.end(); ++c) {
                    Chunk& ch = chunks_[c];
                    ch.bands.resize(size_t(k.bands));
                    for (auto& b : ch.bands) b.clear();
                    ch.rays = 0;
                    TraceLightChunk(iteration, c, k, ch, stream);
                }
            },
            tbb::simple_partitioner());
    });
}

}  // namespace lumenfarm
