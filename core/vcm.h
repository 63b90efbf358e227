// Vertex connection and merging (Georgiev, Křivánek, Davidovič, Slusallek 2012), with
// bidirectional path tracing, light tracing and bidirectional photon mapping as its
// modes.
//
// One iteration traces one light sub-path per pixel (spread over the device's threads in
// fixed chunks of path indices), stores its non-delta vertices (32 bytes each,
// core/light_vertex.h) in its chunk, splats their connections to the camera (light
// tracing), builds one hash grid over a copy of them in the grid's order (merging only),
// and then traces one camera sub-path per pixel (in tiles). At every non-delta camera
// vertex it
//   - connects to a point on a light (next-event estimation),
//   - connects to every vertex of the light sub-path with the pixel's index (BPT), read
//     where its chunk stored it, and
//   - merges with all light vertices within the iteration's radius r_i (VCM, BPM),
// and adds emission the camera path finds itself. All these strategies are weighed by the
// balance heuristic, evaluated incrementally from the three quantities dVCM, dVC, dVM
// kept along each sub-path; the comments cite the equations of Georgiev's tech. report
// "Implementing Vertex Connection and Merging" (2012) as [VCM (n)]. BPT is VCM with
// merging off (the merge weight factor is zero), so the MIS bookkeeping exists once.
//
// Randomness and determinism: light path k of iteration i draws from the stream
// (seed, i, light, k) and camera path p from (seed, i, camera, p). Splats are recorded
// per chunk of light paths, bucketed by image band, and added band by band in chunk
// order; the grid sorts its buckets; so the film is bit-identical for any thread count.
//
// Russian roulette uses a per-material survival probability (its albedo), which is the
// same in both directions of a path and so keeps the MIS pdfs exact.
//
// Parameters (RenderSettings): max_depth (segments), radius (fraction of the scene's
// bounding radius, default 0.003), alpha (default 0.75), tile_size.
#pragma once

#include <atomic>
#include <vector>

#include "core/hash_grid.h"
#include "core/integrator.h"
#include "core/light_vertex.h"

namespace lumenfarm {

// The MIS bookkeeping of VCM, one function per step of a sub-path and one per strategy,
// with the balance heuristic. Each returns or updates the quantities of Georgiev's
// report; the integrator and the MIS test (which replays fixed paths against a
// brute-force evaluation of every strategy's pdf) both call these, so the weights are
// tested as they are used. Pdfs are solid angle (W) or area (A) as named; every BSDF pdf
// includes the vertex's survival probability.
namespace mis {

struct State {
    double dVCM = 0, dVC = 0, dVM = 0;
};

struct Factors {
    double light_paths = 1;  // n_VM = light sub-paths per iteration
    double vm_weight = 0;    // eta_VCM = pi r^2 n_VM when merging is on, else 0
    double vc_weight = 0;    // 1 / eta_VCM when connecting is on, else 0
};

// Light sub-path start [VCM (31)-(33)], delta lights [VCM (48)-(50)].
inline State LightStart(double direct_pdfA, double emission_pdfW, double cos_light,
                        bool delta, const Factors& k) {
    State s;
    s.dVCM = direct_pdfA / emission_pdfW;
    s.dVC = delta ? 0.0 : cos_light / emission_pdfW;
    s.dVM = s.dVC * k.vc_weight;
    return s;
}
// Camera sub-path start: camera_pdfW is the primary ray's pdf with pixel area one.
inline State CameraStart(double camera_pdfW, const Factors& k) {
    State s;
    s.dVCM = k.light_paths / camera_pdfW;
    return s;
}
// After tracing a segment of length sqrt(dist2) that arrives with cosine cos_fix.
inline void AfterSegment(State& s, double dist2, double cos_fix) {
    s.dVCM *= dist2;
    s.dVCM /= cos_fix;
    s.dVC /= cos_fix;
    s.dVM /= cos_fix;
}
// After sampling the next direction [VCM (34)-(36)]; delta lobes [VCM (53)-(55)].
inline void AfterScatter(State& s, double cos_out, double pdf_dir, double pdf_rev,
                         bool delta, const Factors& k) {
    if (delta) {
        s.dVCM = 0;
        s.dVC *= cos_out / pdf_dir * pdf_rev;
        s.dVM *= cos_out / pdf_dir * pdf_rev;
        return;
    }
    const double g = cos_out / pdf_dir;
    s.dVC = g * (s.dVC * pdf_rev + s.dVCM + k.vm_weight);
    s.dVM = g * (s.dVM * pdf_rev + s.dVCM * k.vc_weight + 1);
    s.dVCM = 1 / pdf_dir;
}
// A camera path hits an emitter (s = 0) [VCM (42)-(43)].
inline double WeightEmitterHit(const State& cam, double direct_pdfA,
                               double emission_pdfW) {
    return 1.0 / (1.0 + direct_pdfA * cam.dVCM + emission_pdfW * cam.dVC);
}
// Next-event estimation (s = 1) [VCM (44)-(45)]. bsdf_dir_pdfW is 0 for a delta light.
inline double WeightLightSample(const State& cam, double bsdf_dir_pdfW,
                                double bsdf_rev_pdfW, double light_pdfW,
                                double emission_pdfW, double cos_to_light,
                                double cos_light, const Factors& k) {
    const double w_light = bsdf_dir_pdfW / light_pdfW;
    const double w_camera = emission_pdfW * cos_to_light / (light_pdfW * cos_light) *
                            (k.vm_weight + cam.dVCM + cam.dVC * bsdf_rev_pdfW);
    return 1.0 / (w_light + 1.0 + w_camera);
}
// Connection of a light vertex and a camera vertex (s, t >= 2) [VCM (40)-(41)].
inline double WeightConnect(const State& light, const State& cam, double cam_dir_pdfA,
                            double cam_rev_pdfW, double light_dir_pdfA,
                            double light_rev_pdfW, const Factors& k) {
    const double w_light =
        cam_dir_pdfA * (k.vm_weight + light.dVCM + light.dVC * light_rev_pdfW);
    const double w_camera =
        light_dir_pdfA * (k.vm_weight + cam.dVCM + cam.dVC * cam_rev_pdfW);
    return 1.0 / (w_light + 1.0 + w_camera);
}
// Connection of a light vertex to the camera (t = 1) [VCM (46)-(47)].
inline double WeightToCamera(const State& light, double camera_pdfA,
                             double light_rev_pdfW, const Factors& k) {
    const double w_light = camera_pdfA / k.light_paths *
                           (k.vm_weight + light.dVCM + light.dVC * light_rev_pdfW);
    return 1.0 / (w_light + 1.0);
}
// Merging a light vertex at a camera vertex [VCM (37)-(39)]: cam_dir_pdfW generates the
// light's incoming direction at the camera vertex; cam_rev_pdfW the camera's incoming
// direction, with the light vertex's survival probability.
inline double WeightMerge(const State& light, const State& cam, double cam_dir_pdfW,
                          double cam_rev_pdfW, const Factors& k) {
    const double w_light = light.dVCM * k.vc_weight + light.dVM * cam_dir_pdfW;
    const double w_camera = cam.dVCM * k.vc_weight + cam.dVM * cam_rev_pdfW;
    return 1.0 / (w_light + 1.0 + w_camera);
}

}  // namespace mis

class VertexCM final : public Integrator {
  public:
    enum class Mode { kLightTrace, kBPT, kBPM, kVCM };
    VertexCM(const RenderContext& ctx, Mode mode);
    void RunIteration(uint64_t iteration, Film& film, tbb::task_arena& arena) override;

    // The merge radius of a (0-based) iteration, in scene units.
    float RadiusOf(uint64_t iteration) const;

    // How light tracing's splats reach the film. kOrdered (the default) records them per
    // chunk of light paths and band of image rows and adds them band by band in chunk
    // order: deterministic. kAtomic (compare-and-swap adds of doubles) and kSpinLock (one
    // lock for the film, as the paper did) add at once, in whatever order threads get
    // there: the sums then vary in their last bits from run to run. The latter two exist
    // for bench/ only.
    enum class SplatMode { kOrdered, kAtomic, kSpinLock };
    void set_splat_mode(SplatMode m) { splat_mode_ = m; }

  private:
    struct PathState;
    struct Constants;
    struct SplatRecord {
        uint32_t pixel;
        float r, g, b;
    };
    struct Chunk {
        std::vector<LightVertex> vertices;
        std::vector<uint32_t> path_ends;  // local end offset of each path of the chunk
        std::vector<std::vector<SplatRecord>> bands;  // splats by image band
        uint64_t rays = 0;
    };

    // One iteration, in its order: light pass, photon map, splats, camera pass.
    Constants MakeConstants(uint64_t iteration) const;
    void CheckLightVertexMemory() const;
    void TraceLightPaths(uint64_t iteration, const Constants& k, tbb::task_arena& arena);
    std::vector<size_t> IndexLightPaths();
    void BuildPhotonMap(const std::vector<size_t>& offset, const Constants& k,
                        tbb::task_arena& arena);
    void RecordPhotonMapBytes();
    uint64_t AddSplats(Film& film, const Constants& k, tbb::task_arena& arena) const;
    uint64_t TraceCameraPaths(uint64_t iteration, Film& film, const Constants& k,
                              tbb::task_arena& arena);

    // Light sub-paths (core/vcm_light.cpp), in groups of chunks: their vertices (stored
    // for connections and merging) and their connections to the camera.
    struct LightPath;
    struct LightStream;
    void TraceLightGroup(uint64_t iteration, size_t c0, size_t c1, const Constants& k,
                         LightStream& s);
    void TraceLightChunk(uint64_t iteration, size_t c, const Constants& k, Chunk& chunk,
                         LightStream& s) const;
    bool LightBounce(LightPath& path, const SurfaceHit& hit, const Constants& k,
                     Chunk& chunk, LightStream& s) const;
    void FinishLightGroup(LightStream& s, size_t c0, size_t c1);
    void SortConnections(LightStream& s) const;
    PathState StartLightPath(const EmissionSample& es, const Constants& k) const;
    LightVertex MakeLightVertex(const SurfaceHit& hit, const Vec3& wo,
                                const PathState& ps) const;
    mis::State LightState(const LightVertex& v, const Constants& k) const;
    void ConnectToCamera(const SurfaceHit& hit, const struct VertexBSDF& bsdf,
                         const PathState& ps, const Constants& k, LightStream& s) const;

    // The camera pass (core/vcm_camera.cpp): a tile's camera sub-paths in a stream, one
    // bounce at a time, their strategies' shadow rays traced in batches. A nested class,
    // so it reads the iteration's light vertices and settings directly.
    struct CameraPass;
    void Merge(const SurfaceHit& hit, const struct VertexBSDF& bsdf, const PathState& ps,
               const Constants& k, uint64_t& merges, Color& L) const;

    bool SampleScattering(const struct VertexBSDF& bsdf, float u_lobe, float u1, float u2,
                          float u_rr, TransportMode mode, const Constants& k,
                          PathState& state) const;

    void Splat(Chunk& chunk, int px, int py, const Color& c) const;

    const RenderContext& ctx_;
    Mode mode_;
    SplatMode splat_mode_ = SplatMode::kOrdered;
    Film* film_ = nullptr;  // the film of the running iteration (for the immediate modes)
    mutable std::atomic_flag film_lock_ = ATOMIC_FLAG_INIT;
    bool use_vc_, use_vm_;
    float scene_radius_;
    float image_plane_dist_;  // distance of the image plane on which a pixel has area 1
    int band_rows_ = 32;
    // Light paths per chunk. Chunks are consecutive and applied in order, so the size
    // changes only the load balance, never the sums.
    static constexpr int kChunkPaths = 512;
    // The light pass traces the camera connections' shadow rays of up to kMaxGroupChunks
    // consecutive chunks together, in at least kMinLightGroups groups where there are
    // that many chunks (core/vcm_light.cpp).
    static constexpr size_t kMaxGroupChunks = 8, kMinLightGroups = 64;
    // The light vertices of the iteration where the light pass wrote them: chunk c
    // holds paths [c kChunkPaths, (c + 1) kChunkPaths) in path order, and connections
    // read a path's vertices there.
    std::vector<Chunk> chunks_;
    uint64_t last_vertex_count_ = 0;  // the previous iteration's, for the memory check
    // Merging: the same vertices in the grid's slot order (a bucket's vertices
    // contiguous), and the build's scratch.
    std::vector<MergeVertex> vertices_;
    std::vector<Vec3> slot_positions_;  // their positions, also in slot order
    std::vector<uint32_t> slot_of_;     // path-order vertex index -> slot
    std::vector<Vec3> positions_;       // path order
    PrimitiveTable prims_;
    std::vector<float> cont_of_shape_;  // survival probability of each shape's material
    HashGrid grid_;
};

}  // namespace lumenfarm
