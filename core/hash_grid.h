// A hash grid over points for fixed-radius queries (photon lookups in vertex merging).
//
// Cells are cubes of side r (and a rounding margin); a query at x visits the 3x3x3 cells
// around x's cell, which hold every point within r, less those whose nearest point is
// farther than r (for points on surfaces, about 2.6 candidates per point in range; cells
// of side 2r searched 2x2x2 test about 5, for about 2 % more time on living-room-2). Cell
// coordinates hash into a table of buckets, the power of two at or above the number of
// points (at least 128), by blocks of 4x4x4 cells that keep their cells in consecutive
// buckets (Bucket). The build sorts (bucket, point) keys with a parallel stable radix
// sort (11-bit digits, so each pass writes 2048 sequential runs instead of scattering at
// random over the table): the points enter in index order, so each bucket's points leave
// in index order and the layout (and the order merges are summed in) does not depend on
// how threads interleaved: the grid is the same for any thread count (invariant 2 of
// DESIGN.md).
//
// The grid does not keep the points: Build returns each point's *slot*, and the caller
// stores its points in slot order, so that a bucket's points are contiguous in memory and
// a query costs two cache misses per bucket (its offset, its points). It holds 4 bytes
// per bucket. One grid per device and iteration, whatever the number of cores.
#pragma once

#include <tbb/task_arena.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/math.h"
#include "core/shape.h"

namespace lumenfarm {

class HashGrid {
  public:
    // Builds over `count` points given by `position(i)` with query radius `radius`, and
    // sets slot_of[i] to the slot where point i must be stored.
    template <class PositionFn>
    void Build(size_t count, PositionFn&& position, float radius, tbb::task_arena& arena,
               std::vector<uint32_t>& slot_of);

    // Calls visit(slot) for every stored point within `radius` of x, `position(slot)`
    // being the position of the point in that slot.
    template <class PositionFn, class Visit>
    void Query(const Vec3& x, PositionFn&& position, Visit&& visit) const {
        Query(x, position, visit, [](uint32_t) {});
    }
    // The same, calling prefetch(slot) for the points found in range some time before
    // visiting them (in batches): a caller that keeps more per slot than the positions
    // can start loading it, so that the cache misses of successive visits overlap.
    template <class PositionFn, class Visit, class Prefetch>
    void Query(const Vec3& x, PositionFn&& position, Visit&& visit,
               Prefetch&& prefetch) const {
        Query(x, position, visit, prefetch, [](uint32_t) {});
    }
    // And calling prefetch_bucket(slot) for the first few slots of each bucket searched
    // as soon as the bucket is found, before its range tests: the caller's data of
    // slots that may or may not turn out to be in range.
    template <class PositionFn, class Visit, class Prefetch, class PrefetchBucket>
    void Query(const Vec3& x, PositionFn&& position, Visit&& visit, Prefetch&& prefetch,
               PrefetchBucket&& prefetch_bucket) const;

    size_t bytes() const { return starts_.capacity() * sizeof(uint32_t); }
    // The build's scratch memory (16 bytes per point and the digit counts).
    size_t scratch_bytes() const {
        return (keys_.capacity() + tmp_.capacity()) * sizeof(uint64_t) +
               hist_.capacity() * sizeof(uint32_t);
    }
    float radius() const { return radius_; }

  private:
    // Cells are grouped in aligned blocks of 4x4x4: a block's 64 cells take 64
    // consecutive buckets in Morton order, and blocks hash onto the table. So the cells
    // of a query, and the cells of neighbouring queries, mostly share cache lines of the
    // bucket starts and of the stored points (which are in bucket order).
    static constexpr int kBlockBits = 6;
    uint32_t Bucket(int x, int y, int z) const {
        // Large primes (Teschner et al. 2003) spread neighbouring blocks; a
        // multiplicative (Fibonacci) step maps the hash onto the table without a
        // division. (>> on negative cells is floor division, & their remainder.)
        const uint32_t h = uint32_t(x >> 2) * 73856093u ^ uint32_t(y >> 2) * 19349663u ^
                           uint32_t(z >> 2) * 83492791u;
        const uint32_t block =
            uint32_t((uint64_t(h) * 0x9e3779b97f4a7c15ULL) >> (shift_ + kBlockBits));
        const uint32_t local = uint32_t((x & 1) | (y & 1) << 1 | (z & 1) << 2 |
                                        (x & 2) << 2 | (y & 2) << 3 | (z & 2) << 4);
        return block << kBlockBits | local;
    }
    void CellOf(const Vec3& p, int c[3]) const {
        for (int a = 0; a < 3; ++a) c[a] = int(std::floor((p[a] - lo_[a]) * inv_cell_));
    }

    // Build's steps, in order: size the table for count points, bound the points (and
    // size the cells), key each point by its bucket, sort the keys by bucket, and fill
    // the buckets' starts.
    void ResetTable(size_t count, float radius);
    void SetCellSize();
    template <class PositionFn>
    void ComputeBounds(size_t count, PositionFn& position, tbb::task_arena& arena);
    template <class PositionFn>
    void MakeKeys(size_t count, PositionFn& position, tbb::task_arena& arena);
    const uint64_t* SortKeys(size_t count, tbb::task_arena& arena);
    void FillStarts(const uint64_t* keys, size_t count, tbb::task_arena& arena,
                    std::vector<uint32_t>& slot_of);

    Bounds3 bounds_;
    Vec3 lo_;
    float radius_ = 0, radius2_ = 0;
    // The cells' side, r (1 + margin_), and its inverse; margin_ (in cells) covers the
    // rounding of cell coordinates (SetCellSize).
    float cell_ = 0, inv_cell_ = 0, margin_ = 0;
    int shift_ = 63;                // 64 - log2(bucket count)
    std::vector<uint32_t> starts_;  // bucket b holds slots [starts_[b], starts_[b+1])
    // Build scratch, kept between iterations: fresh allocations each time would
    // page-fault tens of megabytes per iteration under the kernel's mm lock, which
    // serialises threads.
    std::vector<uint64_t> keys_, tmp_;  // (bucket << 32 | point), sorted by bucket
    std::vector<uint32_t> hist_;        // radix-sort digit counts per block of points
};

}  // namespace lumenfarm

#include "core/hash_grid.inl"
