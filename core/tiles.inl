// Tile scheduling: a flat tile index under tbb::parallel_for with a grain of one tile, so
// idle threads take the next tile on demand (Embree tutorials / OSPRay style).
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>

#include <algorithm>

#include "core/film.h"

namespace lumenfarm {

// A tile of more pixels than this is rendered in strips of whole rows (at least one), so
// a thread's tile buffer stays small whatever the tile size.
inline constexpr int kMaxTilePixels = 64 * 64;

template <class TileFn>
void ForEachTile(Film& film, int tile, tbb::task_arena& arena, TileFn&& tile_fn) {
    const int width = film.width(), height = film.height();
    TileSink* const sink = film.tile_sink();
    const int nx = (width + tile - 1) / tile, ny = (height + tile - 1) / tile;
    arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<int>(0, nx * ny, 1),
            [&](const tbb::blocked_range<int>& r) {
                thread_local FilmTile buffer;
                for (int t = r.begin(); t != r.end(); ++t) {
                    const int x0 = (t % nx) * tile, y0 = (t / nx) * tile;
                    const int x1 = std::min(x0 + tile, width),
                              y1 = std::min(y0 + tile, height);
                    const int strip = std::max(1, kMaxTilePixels / (x1 - x0));
                    for (int sy = y0; sy < y1; sy += strip) {
                        buffer.Reset(x0, sy, x1, std::min(sy + strip, y1));
                        if (sink) sink->TileBegin(film, buffer);
                        tile_fn(buffer);
                        if (sink)
                            sink->TileDone(film, buffer);
                        else
                            film.AddTile(buffer);
                    }
                }
            },
            tbb::simple_partitioner());
    });
}

}  // namespace lumenfarm
