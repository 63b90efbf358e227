#include "coordinator/local_estimate.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>

namespace lumenfarm {

namespace {

// half += sign * film, value by value, in parallel.
void AddScaled(std::vector<double>& half, const Film& film, double sign,
               tbb::task_arena& arena) {
    const double* f = film.sums().data();
    double* h = half.data();
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, half.size(), 1 << 16),
                          [&](const tbb::blocked_range<size_t>& r) {
                              for (size_t i = r.begin(); i != r.end(); ++i)
                                  h[i] += sign * f[i];
                          });
    });
}

}  // namespace

uint64_t LocalHalves::BlockLength(uint64_t index) {
    const uint64_t pair = index / 2;
    if (pair >= 8) return kMaxBlock;
    return std::min<uint64_t>(kMaxBlock, uint64_t(1) << (pair / 2));
}

void LocalHalves::BeforeIteration(uint64_t it, const Film& film, tbb::task_arena& arena) {
    if (block_left_ == 0) {  // a new block starts with this iteration
        if (it > 0) ++block_;
        block_left_ = BlockLength(block_);
        in_b_ = block_ % 2 == 1;
        if (in_b_) AddScaled(half_b_, film, -1.0, arena);
    }
}

void LocalHalves::AfterIteration(uint64_t, const Film& film, tbb::task_arena& arena) {
    --block_left_;
    if (!in_b_) return;
    ++n_running_b_;
    if (block_left_ > 0) return;
    AddScaled(half_b_, film, 1.0, arena);
    n_b_ += n_running_b_;
    n_running_b_ = 0;
    in_b_ = false;
}

std::optional<ErrorEstimate> LocalHalves::Estimate(const Film& film) const {
    const uint64_t n = film.iterations();
    if (!in_b_)
        return EstimateFromTotalAndHalf(film.sums().data(), half_b_.data(),
                                        half_b_.size(), n, n_b_);
    // Inside a B block: A = -half_b, B = film + half_b.
    const uint64_t n_b = n_b_ + n_running_b_;
    if (n_b > n || !HalvesEstimable(n - n_b, n_b)) return std::nullopt;
    HalfSumEstimator est(n - n_b, n_b);
    const double* f = film.sums().data();
    for (size_t i = 0; i < half_b_.size(); ++i) est.Add(-half_b_[i], f[i] + half_b_[i]);
    return est.Finish();
}

}  // namespace lumenfarm
