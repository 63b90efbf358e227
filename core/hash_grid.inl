#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <atomic>
#include <memory>

namespace lumenfarm {

template <class PositionFn>
void HashGrid::Build(size_t count, PositionFn&& position, float radius, tbb::task_arena& arena,
                     std::vector<uint32_t>& slot_of) {
    radius_ = radius;
    radius2_ = radius * radius;
    inv_cell_ = 1.0f / (2 * radius);
    bounds_ = Bounds3();
    int log2_buckets = 0;
    while ((size_t(1) << log2_buckets) < count) ++log2_buckets;
    shift_ = 64 - std::max(1, log2_buckets);
    starts_.assign((size_t(1) << (64 - shift_)) + 1, 0);
    slot_of.resize(count);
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

    // Count per bucket (the bucket of each point is kept for the scatter), then offsets.
    const size_t buckets = starts_.size() - 1;
    if (fill_size_ < buckets) {
        fill_.reset(new std::atomic<uint32_t>[buckets]);
        fill_size_ = buckets;
    }
    std::atomic<uint32_t>* fill = fill_.get();
    bucket_of_.resize(count);
    order_.resize(count);
    uint32_t* bucket_of = bucket_of_.data();
    uint32_t* order = order_.data();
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
    // Exclusive prefix sum of the counts in two parallel passes over blocks of buckets (block
    // totals, then offsets), with a short serial scan of the block totals between them.
    constexpr size_t kBlock = 1 << 14;
    const size_t blocks = (buckets + kBlock - 1) / kBlock;
    std::vector<uint32_t> block_sum(blocks + 1, 0);
    arena.execute([&] {
        tbb::parallel_for(size_t(0), blocks, [&](size_t k) {
            uint32_t t = 0;
            for (size_t b = k * kBlock; b < std::min(buckets, (k + 1) * kBlock); ++b)
                t += fill[b].load(std::memory_order_relaxed);
            block_sum[k + 1] = t;
        });
    });
    for (size_t k = 0; k < blocks; ++k) block_sum[k + 1] += block_sum[k];
    arena.execute([&] {
        tbb::parallel_for(size_t(0), blocks, [&](size_t k) {
            uint32_t sum = block_sum[k];
            for (size_t b = k * kBlock; b < std::min(buckets, (k + 1) * kBlock); ++b) {
                starts_[b] = sum;
                sum += fill[b].load(std::memory_order_relaxed);
                fill[b].store(starts_[b], std::memory_order_relaxed);
            }
        });
    });
    starts_[buckets] = block_sum[blocks];
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 4096),
                          [&](const tbb::blocked_range<size_t>& r) {
                              for (size_t i = r.begin(); i != r.end(); ++i)
                                  order[fill[bucket_of[i]].fetch_add(
                                      1, std::memory_order_relaxed)] = uint32_t(i);
                          });
        // Sorting each bucket by point index removes the trace of the scatter's
        // interleaving; then invert the permutation.
        tbb::parallel_for(tbb::blocked_range<size_t>(0, buckets, 1024),
                          [&](const tbb::blocked_range<size_t>& r) {
                              for (size_t b = r.begin(); b != r.end(); ++b) {
                                  std::sort(order + starts_[b], order + starts_[b + 1]);
                                  for (uint32_t k = starts_[b]; k < starts_[b + 1]; ++k)
                                      slot_of[order[k]] = k;
                              }
                          });
    });
}

template <class PositionFn, class Visit>
void HashGrid::Query(const Vec3& x, PositionFn&& position, Visit&& visit) const {
    if (starts_.size() < 2 || starts_.back() == 0) return;
    // Outside the points' bounds grown by r nothing can be in range.
    for (int a = 0; a < 3; ++a)
        if (x[a] < bounds_.lo[a] - radius_ || x[a] > bounds_.hi[a] + radius_) return;
    // The 2x2x2 block of cells nearest to x: per axis, the cell of x and its neighbour on
    // the side of the nearer cell boundary.
    int c[3], step[3];
    float gap2[3];  // squared distance from x to the boundary with the neighbour, per axis
    for (int a = 0; a < 3; ++a) {
        const float f = (x[a] - lo_[a]) * inv_cell_;
        c[a] = int(std::floor(f));
        const float frac = f - float(c[a]);
        step[a] = frac < 0.5f ? -1 : 1;
        const float gap = (step[a] < 0 ? frac : 1 - frac) / inv_cell_;
        gap2[a] = gap * gap;
    }
    // Resolve the (distinct) buckets first and prefetch their offsets and their first points,
    // so that the cache misses of the lookups overlap instead of queueing. A neighbour cell
    // farther from x than r (an edge or corner cell, about a third of the time) holds nothing
    // in range and is skipped.
    uint32_t bucket[8];
    int n = 0;
    for (int dz = 0; dz < 2; ++dz)
        for (int dy = 0; dy < 2; ++dy)
            for (int dx = 0; dx < 2; ++dx) {
                const float d2 = (dx ? gap2[0] : 0.0f) + (dy ? gap2[1] : 0.0f) +
                                 (dz ? gap2[2] : 0.0f);
                if (d2 > radius2_) continue;
                const uint32_t b = Bucket(c[0] + dx * step[0], c[1] + dy * step[1],
                                          c[2] + dz * step[2]);
                bool dup = false;  // two cells may hash to one bucket: visit it once
                for (int k = 0; k < n; ++k) dup |= bucket[k] == b;
                if (dup) continue;
                bucket[n++] = b;
                __builtin_prefetch(&starts_[b]);
            }
    uint32_t begin[8], end[8];
    for (int i = 0; i < n; ++i) {
        begin[i] = starts_[bucket[i]];
        end[i] = starts_[bucket[i] + 1];
        if (begin[i] < end[i]) __builtin_prefetch(&position(begin[i]));
    }
    for (int i = 0; i < n; ++i)
        for (uint32_t k = begin[i]; k < end[i]; ++k)
            if (LengthSquared(position(k) - x) <= radius2_) visit(k);
}

}  // namespace lumenfarm
