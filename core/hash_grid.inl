#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <atomic>
#include <memory>

namespace lumenfarm {

namespace hash_grid_detail {

// The radix sort's digits: kDigitBits of the bucket per pass.
constexpr int kDigitBits = 11;
constexpr size_t kDigits = size_t(1) << kDigitBits;

// Fixed blocks of points (their number does not depend on the thread count; the sort's
// result would not either).
struct Blocks {
    size_t count, block, n;
};

inline size_t Digit(uint64_t k, int pass_shift) {
    return size_t(k >> pass_shift) & (kDigits - 1);
}

// Counts, per block, the keys of each digit: hist[b * kDigits + d].
inline void CountDigits(const uint64_t* keys, const Blocks& blocks, int pass_shift,
                        uint32_t* hist, tbb::task_arena& arena) {
    arena.execute([&] {
        tbb::parallel_for(size_t(0), blocks.n, [&](size_t b) {
            uint32_t* h = hist + b * kDigits;
            std::fill(h, h + kDigits, 0u);
            for (size_t i = b * blocks.block;
                 i < std::min(blocks.count, (b + 1) * blocks.block); ++i)
                ++h[Digit(keys[i], pass_shift)];
        });
    });
}

// Turns the counts into the first slot of each (digit, block) run: digit-major,
// block-minor.
inline void PrefixSums(const Blocks& blocks, uint32_t* hist) {
    uint32_t run = 0;
    for (size_t d = 0; d < kDigits; ++d)
        for (size_t b = 0; b < blocks.n; ++b) {
            const uint32_t c = hist[b * kDigits + d];
            hist[b * kDigits + d] = run;
            run += c;
        }
}

// Moves every key to its slot in tmp: blocks in parallel, each block's keys in order.
inline void Scatter(const uint64_t* keys, uint64_t* tmp, const Blocks& blocks,
                    int pass_shift, uint32_t* hist, tbb::task_arena& arena) {
    arena.execute([&] {
        tbb::parallel_for(size_t(0), blocks.n, [&](size_t b) {
            uint32_t* h = hist + b * kDigits;
            for (size_t i = b * blocks.block;
                 i < std::min(blocks.count, (b + 1) * blocks.block); ++i)
                tmp[h[Digit(keys[i], pass_shift)]++] = keys[i];
        });
    });
}

}  // namespace hash_grid_detail

inline void HashGrid::ResetTable(size_t count, float radius) {
    radius_ = radius;
    radius2_ = radius * radius;
    bounds_ = Bounds3();
    int log2_buckets = 0;
    while ((size_t(1) << log2_buckets) < count) ++log2_buckets;
    shift_ = 64 - std::max(kBlockBits + 1, log2_buckets);  // two blocks at least
    starts_.assign((size_t(1) << (64 - shift_)) + 1, 0);
}

template <class PositionFn>
inline void HashGrid::ComputeBounds(size_t count, PositionFn& position,
                                    tbb::task_arena& arena) {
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
    SetCellSize();
}

// The cells are larger than r by a margin that covers the rounding of a cell coordinate
// f = (x - lo) / side (a relative error of a few 2^-24, so an absolute one that grows
// with the number of cells across the points' bounds): a point within r of x then is in
// x's cell or a neighbour, and a neighbour is skipped only when it is farther than r by
// more than that error (Query).
inline void HashGrid::SetCellSize() {
    const Vec3 extent = bounds_.hi - bounds_.lo;
    const float cells = (MaxComponent(extent) + 2 * radius_) / radius_ + 2;
    margin_ = 0x1p-12f + 0x1p-20f * cells;
    cell_ = radius_ * (1 + margin_);
    inv_cell_ = 1 / cell_;
}

template <class PositionFn>
inline void HashGrid::MakeKeys(size_t count, PositionFn& position,
                               tbb::task_arena& arena) {
    keys_.resize(count);
    tmp_.resize(count);
    uint64_t* keys = keys_.data();
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 4096),
                          [&](const tbb::blocked_range<size_t>& r) {
                              for (size_t i = r.begin(); i != r.end(); ++i) {
                                  int c[3];
                                  CellOf(position(i), c);
                                  keys[i] = uint64_t(Bucket(c[0], c[1], c[2])) << 32 | i;
                              }
                          });
    });
}

// Sort (bucket, point) keys by bucket with a stable least-significant-digit radix sort:
// points enter in index order, so each bucket's points come out in index order whatever
// the threads did (the result of a stable sort is unique). Each pass streams through the
// keys and writes to 2^kDigitBits sequential runs, instead of the random counter updates
// and scatter of a counting sort over the whole table. Returns the sorted keys (in keys_
// or tmp_).
inline const uint64_t* HashGrid::SortKeys(size_t count, tbb::task_arena& arena) {
    using namespace hash_grid_detail;
    uint64_t* keys = keys_.data();
    uint64_t* tmp = tmp_.data();
    const int key_bits = 64 - shift_;
    const size_t block = std::max<size_t>(4096, (count + 63) / 64);
    const Blocks blocks{count, block, (count + block - 1) / block};
    hist_.assign(blocks.n * kDigits, 0);
    uint32_t* hist = hist_.data();
    for (int pass_shift = 32; pass_shift < 32 + key_bits; pass_shift += kDigitBits) {
        CountDigits(keys, blocks, pass_shift, hist, arena);
        PrefixSums(blocks, hist);
        Scatter(keys, tmp, blocks, pass_shift, hist, arena);
        std::swap(keys, tmp);
    }
    return keys;
}

// Bucket b starts at the first key whose bucket is b or more; each bucket's start is
// written by exactly one key (or by the end).
inline void HashGrid::FillStarts(const uint64_t* keys, size_t count,
                                 tbb::task_arena& arena, std::vector<uint32_t>& slot_of) {
    const size_t buckets = starts_.size() - 1;
    arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<size_t>(0, count + 1, 4096),
            [&](const tbb::blocked_range<size_t>& r) {
                for (size_t k = r.begin(); k != r.end(); ++k) {
                    const size_t lo = k == 0 ? 0 : size_t(keys[k - 1] >> 32) + 1;
                    const size_t hi = k == count ? buckets : size_t(keys[k] >> 32);
                    for (size_t b = lo; b <= hi; ++b) starts_[b] = uint32_t(k);
                    if (k < count) slot_of[uint32_t(keys[k])] = uint32_t(k);
                }
            });
    });
}

template <class PositionFn>
void HashGrid::Build(size_t count, PositionFn&& position, float radius,
                     tbb::task_arena& arena, std::vector<uint32_t>& slot_of) {
    ResetTable(count, radius);
    slot_of.resize(count);
    if (count == 0) return;
    ComputeBounds(count, position, arena);
    MakeKeys(count, position, arena);
    FillStarts(SortKeys(count, arena), count, arena, slot_of);
}

template <class PositionFn, class Visit, class Prefetch, class PrefetchBucket>
void HashGrid::Query(const Vec3& x, PositionFn&& position, Visit&& visit,
                     Prefetch&& prefetch, PrefetchBucket&& prefetch_bucket) const {
    if (starts_.size() < 2 || starts_.back() == 0) return;
    // Outside the points' bounds grown by r nothing can be in range.
    for (int a = 0; a < 3; ++a)
        if (x[a] < bounds_.lo[a] - radius_ || x[a] > bounds_.hi[a] + radius_) return;
    // The 3x3x3 cells around x's cell (side r and a margin: these hold every point within
    // r), less those whose nearest point is farther than r: the distance to a neighbour
    // is taken short by the margin, which covers the error of x's cell coordinate.
    int c[3];
    float gap2[3][3];  // per axis, the squared distance to the cells at offsets -1, 0, +1
    for (int a = 0; a < 3; ++a) {
        const float f = (x[a] - lo_[a]) * inv_cell_;
        c[a] = int(std::floor(f));
        const float frac = f - float(c[a]);
        const float below = std::max(0.0f, frac - margin_) * cell_;
        const float above = std::max(0.0f, 1 - frac - margin_) * cell_;
        gap2[a][0] = below * below;
        gap2[a][1] = 0;
        gap2[a][2] = above * above;
    }
    // Resolve the (distinct) buckets first and prefetch their offsets and their first
    // points, so that the cache misses of the lookups overlap instead of queueing.
    uint32_t bucket[27];
    int n = 0;
    for (int dz = 0; dz < 3; ++dz)
        for (int dy = 0; dy < 3; ++dy) {
            const float dyz = gap2[1][dy] + gap2[2][dz];
            if (dyz > radius2_) continue;
            for (int dx = 0; dx < 3; ++dx) {
                if (dyz + gap2[0][dx] > radius2_) continue;
                // No two of these cells share a bucket: they differ by one or two along
                // some axis, so in that axis's low two bits, which pick the bucket
                // within its block (Bucket's `local`).
                const uint32_t b = Bucket(c[0] + dx - 1, c[1] + dy - 1, c[2] + dz - 1);
                bucket[n++] = b;
                __builtin_prefetch(&starts_[b]);
            }
        }
    uint32_t begin[27], end[27];
    int m = 0;
    for (int i = 0; i < n; ++i) {
        const uint32_t lo = starts_[bucket[i]], hi = starts_[bucket[i] + 1];
        if (lo == hi) continue;
        begin[m] = lo;
        end[m] = hi;
        ++m;
        // A bucket's positions: its first cache line (the points are 12 bytes), and the
        // caller's data of its first slots, which the range test gives time to arrive.
        __builtin_prefetch(&position(lo));
        for (uint32_t k = lo; k < std::min(hi, lo + 6); k += 2) prefetch_bucket(k);
    }
    n = m;
    // The range test without a branch per point (a mispredicted branch each time
    // otherwise): the slots in range are gathered, up to kHits at a time, announced to
    // prefetch (so the loads of their data overlap instead of one per visit), then
    // visited, in slot order within a bucket.
    constexpr uint32_t kHits = 64;
    uint32_t hits[kHits];
    int i = 0;
    uint32_t k = n > 0 ? begin[0] : 0;
    for (;;) {  // one batch per pass (a single visit site, which the compiler inlines)
        uint32_t h = 0;
        while (i < n && h < kHits) {
            if (k == end[i]) {
                if (++i < n) k = begin[i];
                continue;
            }
            hits[h] = k;
            h += LengthSquared(position(k) - x) <= radius2_ ? 1u : 0u;
            ++k;
        }
        for (uint32_t t = 0; t < h; ++t) prefetch(hits[t]);
        for (uint32_t t = 0; t < h; ++t) visit(hits[t]);
        if (i >= n) return;
    }
}

}  // namespace lumenfarm
