// The in-process render's live error estimate (core/error_metrics.h): its film keeps
// the sum of every iteration exactly as before (the image does not change by a bit), and
// beside it the sum of one half of the iterations, so the halves are two disjoint sets
// of whole iterations, independent like DESIGN.md's half-sums.
//
// The halves are alternating blocks of consecutive iterations, A then B, whose length
// depends on the iteration index only (1 for the first 4 blocks, then 2, 4, 8 and at
// most kMaxBlock = 16: see BlockLength), so the estimate, and a target-error stop, are
// the same in every run. The film's sums are added to in place by the integrator (camera
// tiles and, for the bidirectional algorithms, light-tracing splats in their own order),
// so an iteration's contribution cannot be added to a second film without changing the
// summation order of the first. Instead half B takes the film's change over each B
// block: half_b -= film when the block starts, half_b += film when it ends. Each
// difference is exact up to one rounding of the film's own sum (a relative 1e-16 of the
// total), far below any error the estimate could resolve. Inside a B block half_b holds
// (B so far - film at the block's start) = -A, so the estimate is exact there too.
//
// Cost: two passes over the film and the half per B block, in parallel in the render's
// arena (about a ms each at 512x384): per iteration at most 1/16 of a pass once blocks
// are 16 long (after 60 iterations), against tens of ms per iteration; and 24 bytes per
// pixel. Estimate() itself is a pass over both, paid only where an estimate is asked for
// (progress lines, snapshots, a target-error rule, the report).
#pragma once

#include <tbb/task_arena.h>

#include <optional>
#include <vector>

#include "core/error_metrics.h"
#include "core/film.h"

namespace lumenfarm {

class LocalHalves {
  public:
    static constexpr uint64_t kMaxBlock = 16;
    // The length of block `index` (0-based; even blocks are A, odd ones B): pairs of
    // blocks of lengths 1, 1, 2, 2, 4, 4, 8, 8, then 16.
    static uint64_t BlockLength(uint64_t index);

    explicit LocalHalves(const Film& film) : half_b_(film.sums().size(), 0.0) {}

    // Around each iteration `it` rendered into `film`: it = 0, 1, 2, ... in order.
    void BeforeIteration(uint64_t it, const Film& film, tbb::task_arena& arena);
    void AfterIteration(uint64_t it, const Film& film, tbb::task_arena& arena);

    // Iterations in half B so far (the running block's included).
    uint64_t b_iterations() const { return n_b_ + n_running_b_; }
    // The estimate of `film`'s mean image; none until each half has two iterations.
    std::optional<ErrorEstimate> Estimate(const Film& film) const;

  private:
    std::vector<double> half_b_;
    uint64_t n_b_ = 0;          // iterations of the finished B blocks
    uint64_t n_running_b_ = 0;  // iterations done in the running B block
    uint64_t block_ = 0;        // the running block's index
    uint64_t block_left_ = 0;   // its iterations not yet started
    bool in_b_ = false;         // half_b_ holds -A (inside a B block)
};

}  // namespace lumenfarm
