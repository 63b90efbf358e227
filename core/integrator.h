// The renderer boundary (STYLE.md rule 1): an Integrator turns one iteration index into
// one sample per pixel added to a film. Everything above it (the local loop, a worker,
// the coordinator) only moves iteration indices and films.
//
// An iteration is a pure function of (scene, settings, seed, iteration): its random
// numbers come from keyed streams (rng.h) and each pixel is written by one tile only, so
// it gives bit-identical sums with any thread count or order of tiles.
#pragma once

#include <tbb/task_arena.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>

#include "core/accel.h"
#include "core/camera.h"
#include "core/film.h"
#include "core/lights.h"
#include "core/scene.h"
#include "core/settings.h"

namespace lumenfarm {

// Counters an integrator accumulates over its iterations (thread-safe).
struct RenderStats {
    std::atomic<uint64_t> rays{0};     // closest-hit and shadow queries
    std::atomic<uint64_t> samples{0};  // camera paths
    std::atomic<uint64_t> invalid_samples{
        0};  // non-finite estimates dropped (a bug if > 0)
    // Bidirectional methods.
    std::atomic<uint64_t> light_vertices{
        0};                           // stored light vertices, summed over iterations
    std::atomic<uint64_t> merges{0};  // light vertices found within the radius
    std::atomic<uint64_t> photon_map_bytes{
        0};  // light vertices + grid, largest iteration
    std::atomic<uint64_t> photon_map_scratch_bytes{0};  // grid build scratch (kept)
    std::atomic<uint64_t> grid_build_ns{0};             // hash grid build time, summed
    std::atomic<uint64_t> light_pass_ns{0};             // light path tracing time, summed
};

// Everything an integrator reads: built once per scene and job, shared by its threads.
struct RenderContext {
    RenderContext(const Scene& s, const RenderSettings& settings);
    const Scene& scene;
    RenderSettings settings;
    Camera camera;
    Accel accel;
    LightSet lights;
};

class Integrator {
  public:
    virtual ~Integrator() = default;
    // Renders iteration `iteration` (0-based, global) and adds it to `film`, whose size
    // is the camera's. Runs its threads in `arena`.
    virtual void RunIteration(uint64_t iteration, Film& film, tbb::task_arena& arena) = 0;
    RenderStats& stats() { return stats_; }

  protected:
    RenderStats stats_;
};

std::unique_ptr<Integrator> MakeIntegrator(const RenderContext& ctx);

// Runs `tile_fn(FilmTile& tile)` over the film's tiles, handed to the arena's threads on
// demand (one tile per task); `tile_fn` adds one estimate per pixel of the tile to
// `tile`. How tiles are scheduled stays apart from how one is rendered. Once `tile_fn`
// returns, the tile's pixels are final for the iteration: the tile goes to the film's
// TileSink if it has one, else it is added to the film. So an integrator adds whatever it
// writes to the film directly (light-tracing splats) before its ForEachTile, never after.
template <class TileFn>
void ForEachTile(Film& film, int tile, tbb::task_arena& arena, TileFn&& tile_fn);

}  // namespace lumenfarm

#include "core/tiles.inl"
