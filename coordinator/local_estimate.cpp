#include "coordinator/local_estimate.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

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

void LocalHalves::BeforeIteration(uint64_t it, const Film& film, tbb::task_arena& arena) {
    if (it % 2 == 1) AddScaled(half_b_, film, -1.0, arena);
}

void LocalHalves::AfterIteration(uint64_t it, const Film& film, tbb::task_arena& arena) {
    if (it % 2 == 0) return;
    AddScaled(half_b_, film, 1.0, arena);
    ++n_b_;
}

std::optional<ErrorEstimate> LocalHalves::Estimate(const Film& film) const {
    return EstimateFromTotalAndHalf(film.sums().data(), half_b_.data(), half_b_.size(),
                                    film.iterations(), n_b_);
}

}  // namespace lumenfarm
