// The farm's half-sums: the coordinator keeps a job's exact sum (FixedFilm) as two
// halves, A and B, and makes the total A + B only when it needs it (the result, a
// checkpoint, a snapshot). Integer sums, so the total is bit for bit the one sum of
// every iteration, and the image does not change.
//
// How flushes are split: a worker's flush is the sum of several iterations, not one, so
// the exact blocks of iterations of the in-process render (local_estimate.h) would need
// every flush taken apart. Instead each accepted flush goes whole to the half with fewer
// iterations (A on a tie). Which half a flush joins depends on the counts only, never on
// its pixels, so the two halves are independent sums of n_A and n_B iterations and the
// estimator of core/error_metrics.h (which allows n_A != n_B) applies. Each flush is
// added to one half only, so summing costs what it did with one sum; the memory is twice
// the sums.
#pragma once

#include <optional>
#include <string>

#include "core/error_metrics.h"
#include "core/film.h"
#include "proto/fixed_film.h"

namespace lumenfarm {

// The half an accepted flush goes to: the one with fewer iterations, `a` on a tie.
inline FixedFilm& HalfFor(FixedFilm& a, FixedFilm& b) {
    return a.iterations() <= b.iterations() ? a : b;
}

// The estimate from the halves; none until each has kMinHalfIterations. One pass over
// both (about 10 ms at 1024x768).
std::optional<ErrorEstimate> EstimateFromHalves(const FixedFilm& a, const FixedFilm& b);

// The total's double film, the same bits as FixedFilm::ToFilm of a merged copy.
Film FilmOfHalves(const FixedFilm& a, const FixedFilm& b);

// The total's dense layout (FixedFilm::dense of a merged copy), for a checkpoint.
std::string DenseOfHalves(const FixedFilm& a, const FixedFilm& b);

}  // namespace lumenfarm
