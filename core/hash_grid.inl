#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <atomic>
#include <memory>

namespace lumenfarm {

template <class PositionFn>
void HashGrid::Build(size_t count, PositionFn&& position, float radius,
                     tbb::task_arena& arena) {
    radius_ = radius;
    radius2_ = radius * radius;
    inv_cell_ = 1.0f / (2 * radius);
    bounds_ = Bounds3();
    indices_.clear();
    positions_.clear();
    starts_.assign(std::max<size_t>(count, 1) + 1, 0);
    if (count == 0) return;
    arena.execute([&] {
        bounds_ = tbb::parallel_reduce(
            tbb::blocked_range<size_t>(0, count, 4096), Bounds3(),
            [&](const tbb::blocked_range<size_t>& r, Bounds3 b) {
                for (size_t i = r.begin(); i != r.end(); ++i) b.Extend(position(i));
                return b;
            },
            [](Bounds3 a, const Bounds3& b) {
                a.Extend(b);
                return a;
            });
    });
    lo_ = bounds_.lo;

    // Count per bucket, then offsets. The bucket of each point is kept for the scatter.
    const size_t buckets = starts_.size() - 1;
    std::unique_ptr<std::atomic<uint32_t>[]> fill(new std::atomic<uint32_t>[buckets]);
    std::vector<uint32_t> bucket_of(count);
    arena.execute([&] {
        tbb::parallel_for(size_t(0), buckets, [&](size_t b) { fill[b].store(0); });
        tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 4096),
                          [&](const tbb::blocked_range<size_t>& r) {
                              for (size_t i = r.begin(); i != r.end(); ++i) {
                                  int c[3];
                                  CellOf(position(i), c);
                                  bucket_of[i] = Bucket(c[0], c[1], c[2]);
                                  fill[bucket_of[i]].fetch_add(1, std::memory_order_relaxed);
                              }
                          });
    });
    uint32_t sum = 0;
    for (size_t b = 0; b < buckets; ++b) {
        starts_[b] = sum;
        sum += fill[b].load(std::memory_order_relaxed);
        fill[b].store(starts_[b], std::memory_order_relaxed);
    }
    starts_[buckets] = sum;
    indices_.resize(count);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 4096),
                          [&](const tbb::blocked_range<size_t>& r) {
                              for (size_t i = r.begin(); i != r.end(); ++i)
                                  indices_[fill[bucket_of[i]].fetch_add(
                                      1, std::memory_order_relaxed)] = uint32_t(i);
                          });
        // Sorting each bucket removes the trace of the scatter's interleaving.
        tbb::parallel_for(tbb::blocked_range<size_t>(0, buckets, 1024),
                          [&](const tbb::blocked_range<size_t>& r) {
                              for (size_t b = r.begin(); b != r.end(); ++b)
                                  std::sort(indices_.begin() + starts_[b],
                                            indices_.begin() + starts_[b + 1]);
                          });
        positions_.resize(count);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 4096),
                          [&](const tbb::blocked_range<size_t>& r) {
                              for (size_t k = r.begin(); k != r.end(); ++k)
                                  positions_[k] = position(indices_[k]);
                          });
    });
}

template <class Visit>
void HashGrid::Query(const Vec3& x, Visit&& visit) const {
    if (indices_.empty()) return;
    // Outside the points' bounds grown by r nothing can be in range.
    for (int a = 0; a < 3; ++a)
        if (x[a] < bounds_.lo[a] - radius_ || x[a] > bounds_.hi[a] + radius_) return;
    // The 2x2x2 block of cells nearest to x: per axis, the cell of x and its neighbour on
    // the side of the nearer cell boundary.
    int c[3], step[3];
    for (int a = 0; a < 3; ++a) {
        const float f = (x[a] - lo_[a]) * inv_cell_;
        c[a] = int(std::floor(f));
        step[a] = (f - float(c[a])) < 0.5f ? -1 : 1;
    }
    uint32_t seen[8];
    int nseen = 0;
    for (int dz = 0; dz < 2; ++dz)
        for (int dy = 0; dy < 2; ++dy)
            for (int dx = 0; dx < 2; ++dx) {
                const uint32_t b = Bucket(c[0] + dx * step[0], c[1] + dy * step[1],
                                          c[2] + dz * step[2]);
                // Two cells may hash to one bucket: visit each bucket once.
                bool dup = false;
                for (int k = 0; k < nseen; ++k) dup |= seen[k] == b;
                if (dup) continue;
                seen[nseen++] = b;
                for (uint32_t k = starts_[b]; k < starts_[b + 1]; ++k)
                    if (LengthSquared(positions_[k] - x) <= radius2_) visit(indices_[k]);
            }
}

}  // namespace lumenfarm
