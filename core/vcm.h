// Vertex connection and merging (Georgiev, Křivánek, Davidovič, Slusallek 2012), with
// bidirectional path tracing, light tracing and bidirectional photon mapping as its modes.
//
// One iteration traces one light sub-path per pixel (spread over the device's threads in
// fixed chunks of path indices), stores its non-delta vertices, splats their connections to
// the camera (light tracing), builds one hash grid over them, and then traces one camera
// sub-path per pixel (in tiles). At every non-delta camera vertex it
//   - connects to a point on a light (next-event estimation),
//   - connects to every vertex of the light sub-path with the pixel's index (BPT), and
//   - merges with all light vertices within the iteration's radius r_i (VCM, BPM),
// and adds emission the camera path finds itself. All these strategies are weighed by the
// balance heuristic, evaluated incrementally from the three quantities dVCM, dVC, dVM kept
// along each sub-path; the comments cite the equations of Georgiev's tech. report
// "Implementing Vertex Connection and Merging" (2012) as [VCM (n)]. BPT is VCM with merging
// off (the merge weight factor is zero), so the MIS bookkeeping exists once.
//
// Randomness and determinism: light path k of iteration i draws from the stream
// (seed, i, light, k) and camera path p from (seed, i, camera, p). Splats are recorded per
// chunk of light paths, bucketed by image band, and added band by band in chunk order; the
// grid sorts its buckets; so the film is bit-identical for any thread count.
//
// Russian roulette uses a per-material survival probability (its albedo), which is the same
// in both directions of a path and so keeps the MIS pdfs exact.
//
// Parameters (RenderSettings): max_depth (segments), radius (fraction of the scene's bounding
// radius, default 0.003), alpha (default 0.75), tile_size.
#pragma once

#include <vector>

#include "core/hash_grid.h"
#include "core/integrator.h"

namespace lumenfarm {

// A stored light vertex: 52 bytes. Directions are octahedral-encoded in 2 x 16 bits (angular
// error below 1e-4 rad); the MIS quantities are floats clamped to a finite range.
struct LightVertex {
    Vec3 p;             // position
    float p_error;      // bound on the position's rounding error (per axis)
    Color beta;         // throughput from the light, emission included
    uint32_t n_oct;     // geometric normal
    uint32_t wo_oct;    // direction towards the previous vertex
    uint16_t material;
    uint16_t length;    // segments from the light to this vertex
    float dVCM, dVC, dVM;
};
static_assert(sizeof(LightVertex) == 52, "keep light vertices compact");

uint32_t EncodeOct(const Vec3& unit);
Vec3 DecodeOct(uint32_t code);

class VertexCM final : public Integrator {
public:
    enum class Mode { kLightTrace, kBPT, kBPM, kVCM };
    VertexCM(const RenderContext& ctx, Mode mode);
    void RunIteration(uint64_t iteration, Film& film, tbb::task_arena& arena) override;

    // The merge radius of a (0-based) iteration, in scene units.
    float RadiusOf(uint64_t iteration) const;

private:
    struct PathState;
    struct Constants;
    struct Splat {
        uint32_t pixel;
        float r, g, b;
    };
    struct Chunk {
        std::vector<LightVertex> vertices;
        std::vector<uint32_t> path_ends;       // local end offset of each path of the chunk
        std::vector<std::vector<Splat>> bands;  // splats by image band
        uint64_t rays = 0;
    };

    void TraceLightPath(uint64_t iteration, uint64_t index, const Constants& k, Chunk& chunk) const;
    Color TraceCameraPath(uint64_t iteration, int x, int y, const Constants& k,
                          uint64_t& rays, uint64_t& merges) const;
    bool SampleScattering(const struct VertexBSDF& bsdf, float u_lobe, float u1, float u2,
                          float u_rr, TransportMode mode, const Constants& k,
                          PathState& state) const;

    const RenderContext& ctx_;
    Mode mode_;
    bool use_vc_, use_vm_;
    float scene_radius_;
    float image_plane_dist_;  // distance of the image plane on which a pixel has area 1
    int band_rows_ = 32;
    static constexpr int kChunkPaths = 2048;
    std::vector<Chunk> chunks_;
    std::vector<LightVertex> vertices_;  // all light vertices of the iteration, path order
    std::vector<uint32_t> path_ends_;    // global end offset per light path
    HashGrid grid_;
};

}  // namespace lumenfarm
