// A hash grid over points for fixed-radius queries (photon lookups in vertex merging).
//
// Cells are cubes of side 2r; a query at x visits the 2x2x2 cells nearest to it, which hold
// every point within r. Cell coordinates hash into a table of as many buckets as points.
// The build is a counting sort done in parallel: per-bucket counters with atomic increments,
// an exclusive prefix sum into offsets, a parallel scatter, and finally a sort of each
// bucket's indices, so the layout (and the order merges are summed in) does not depend on
// how threads interleaved: the grid is the same for any thread count (DESIGN.md invariant 2).
// One grid per device and iteration: memory is 16 bytes per point (index and a copy of the
// position in bucket order) plus 4 per bucket, whatever the number of cores.
#pragma once

#include <tbb/task_arena.h>

#include <cstdint>
#include <vector>

#include "core/math.h"
#include "core/shape.h"

namespace lumenfarm {

class HashGrid {
public:
    // Builds over `count` points given by `position(i)` with query radius `radius`.
    template <class PositionFn>
    void Build(size_t count, PositionFn&& position, float radius, tbb::task_arena& arena);

    // Calls visit(i) for every point i within `radius` of x.
    template <class Visit>
    void Query(const Vec3& x, Visit&& visit) const;

    size_t bytes() const {
        return indices_.capacity() * sizeof(uint32_t) + starts_.capacity() * sizeof(uint32_t) +
               positions_.capacity() * sizeof(Vec3);
    }
    float radius() const { return radius_; }

private:
    uint32_t Bucket(int x, int y, int z) const {
        // Large primes (Teschner et al. 2003) spread neighbouring cells over the table.
        const uint32_t h = uint32_t(x) * 73856093u ^ uint32_t(y) * 19349663u ^
                           uint32_t(z) * 83492791u;
        return h % uint32_t(starts_.size() - 1);
    }
    void CellOf(const Vec3& p, int c[3]) const {
        for (int a = 0; a < 3; ++a) c[a] = int(std::floor((p[a] - lo_[a]) * inv_cell_));
    }

    Bounds3 bounds_;
    Vec3 lo_;
    float radius_ = 0, radius2_ = 0, inv_cell_ = 0;
    std::vector<uint32_t> starts_;   // bucket b holds indices_[starts_[b], starts_[b+1])
    std::vector<uint32_t> indices_;  // point indices, sorted within each bucket
    std::vector<Vec3> positions_;    // their positions in the same order: a query's distance
                                     // tests read contiguous memory, one range per bucket
};

}  // namespace lumenfarm

#include "core/hash_grid.inl"
