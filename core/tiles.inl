// Tile scheduling: a flat tile index under tbb::parallel_for with a grain of one tile, so idle
// threads take the next tile on demand (Embree tutorials / OSPRay style).
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>

namespace lumenfarm {

template <class TileFn>
void ForEachTile(int width, int height, int tile, tbb::task_arena& arena, TileFn&& tile_fn) {
    const int nx = (width + tile - 1) / tile, ny = (height + tile - 1) / tile;
    arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<int>(0, nx * ny, 1),
            [&](const tbb::blocked_range<int>& r) {
                for (int t = r.begin(); t != r.end(); ++t) {
                    const int x0 = (t % nx) * tile, y0 = (t / nx) * tile;
                    tile_fn(x0, y0, std::min(x0 + tile, width), std::min(y0 + tile, height));
                }
            },
            tbb::simple_partitioner());
    });
}

}  // namespace lumenfarm
