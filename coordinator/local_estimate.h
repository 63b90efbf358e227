// The in-process render's live error estimate (core/error_metrics.h): its film keeps
// the sum of every iteration exactly as before (the image does not change by a bit), and
// beside it the sum of the odd iterations (0-based: 1, 3, 5, ...), so the halves are the
// even and the odd iterations, split exactly as DESIGN.md's half-sums are.
//
// The film's sums are added to in place by the integrator (camera tiles and, for the
// bidirectional algorithms, light-tracing splats in their own order), so an odd
// iteration's contribution cannot be added to a second film without changing the
// summation order of the first. Instead the odd half takes the film's change over the
// iteration: half_b -= film before it, half_b += film after it. Each difference is exact
// up to one rounding of the film's own sum (a relative 1e-16 of the total), far below
// any error the estimate could resolve. Cost: one pass over the film and the half per
// iteration, in parallel in the render's arena (a few ms at 1024x768, against about a
// second per iteration), and 24 bytes per pixel.
#pragma once

#include <tbb/task_arena.h>

#include <optional>
#include <vector>

#include "core/error_metrics.h"
#include "core/film.h"

namespace lumenfarm {

class LocalHalves {
  public:
    explicit LocalHalves(const Film& film) : half_b_(film.sums().size(), 0.0) {}

    // Around each iteration `it` (0-based) rendered into `film`.
    void BeforeIteration(uint64_t it, const Film& film, tbb::task_arena& arena);
    void AfterIteration(uint64_t it, const Film& film, tbb::task_arena& arena);

    uint64_t odd_iterations() const { return n_b_; }
    // The estimate of `film`'s mean image; none until each half has two iterations.
    std::optional<ErrorEstimate> Estimate(const Film& film) const;

  private:
    std::vector<double> half_b_;
    uint64_t n_b_ = 0;
};

}  // namespace lumenfarm
