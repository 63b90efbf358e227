#include "core/error_metrics.h"

#include <algorithm>
#include <cmath>

namespace lumenfarm {

ImageDifference CompareImages(const float* image, const float* reference, size_t n) {
    ImageDifference d;
    d.values = n;
    if (n == 0) return d;
    double se = 0, rel = 0, max_abs = 0;
    for (size_t i = 0; i < n; ++i) {
        const double r = reference[i], e = double(image[i]) - r;
        se += e * e;
        rel += e * e / (r * r + kRelMseEpsilon);
        max_abs = std::max(max_abs, std::abs(e));
    }
    d.rmse = std::sqrt(se / double(n));
    d.rel_mse = rel / double(n);
    d.max_abs_diff = max_abs;
    return d;
}

ErrorEstimate HalfSumEstimator::Finish() const {
    ErrorEstimate e;
    e.iterations_a = count_a_;
    e.iterations_b = count_b_;
    if (values_ == 0) return e;
    e.rmse = std::sqrt(se_ / double(values_));
    e.rel_mse = rel_ / double(values_);
    return e;
}

std::optional<ErrorEstimate> EstimateFromTotalAndHalf(const double* total,
                                                      const double* half_b, size_t n,
                                                      uint64_t n_total, uint64_t n_b) {
    if (n_b > n_total || !HalvesEstimable(n_total - n_b, n_b)) return std::nullopt;
    HalfSumEstimator est(n_total - n_b, n_b);
    for (size_t i = 0; i < n; ++i) est.Add(total[i] - half_b[i], half_b[i]);
    return est.Finish();
}

}  // namespace lumenfarm
