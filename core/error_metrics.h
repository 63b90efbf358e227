// Image error metrics, against a reference and without one.
//
// Against a reference (CompareImages, `lumenfarm compare`): over every pixel and channel
// value x of the image and r of the reference,
//   RMSE          sqrt(mean (x - r)^2)
//   relative MSE  mean (x - r)^2 / (r^2 + eps), eps = kRelMseEpsilon = 0.01 (the relMSE
//   of
//                 Rousselle et al. and of the paper's plots: eps keeps black pixels from
//                 dominating)
//   max abs diff  max |x - r|
//
// Without one (the live estimate): the job's sum is kept as two independent half-sums,
// S_A of n_A iterations and S_B of n_B. Each half's mean is an unbiased estimate of the
// pixel with variance sigma^2 / n, so per value
//   sigma^2 ~ (S_A/n_A - S_B/n_B)^2 / (1/n_A + 1/n_B)
// and the error of the job's mean m = (S_A + S_B) / (n_A + n_B) is err^2 = sigma^2 /
// (n_A + n_B). The estimate is
//   rmse     sqrt(mean err^2)
//   rel_mse  mean err^2 / (m^2 + eps)        (the same eps; m stands in for the
//   reference)
// over every pixel and channel. One value's sigma^2 is a single squared difference (one
// degree of freedom), but the mean over the image's values is a stable estimate. It
// exists once each half has at least kMinHalfIterations iterations.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>

namespace lumenfarm {

inline constexpr double kRelMseEpsilon = 0.01;
// The report's stopped_because when a target-error rule ended the job (a success).
inline constexpr const char* kTargetErrorReached = "target error reached";
inline constexpr uint64_t kMinHalfIterations = 2;

struct ErrorEstimate {
    double rel_mse = 0;  // estimated relative MSE of the job's mean image
    double rmse = 0;     // estimated RMSE
    uint64_t iterations_a = 0, iterations_b = 0;  // the halves it came from
};

struct ImageDifference {
    double rmse = 0, rel_mse = 0, max_abs_diff = 0;
    size_t values = 0;          // pixels x channels compared
    int width = 0, height = 0;  // set by CompareImageFiles (coordinator/compare.h)
};

// `n` values of an image against a reference's (same layout). n = 0 gives zeros.
ImageDifference CompareImages(const float* image, const float* reference, size_t n);

// Sums the estimate value by value: Add each value's two half-sums, then Finish.
class HalfSumEstimator {
  public:
    HalfSumEstimator(uint64_t n_a, uint64_t n_b)
        : n_a_(double(n_a)),
          n_b_(double(n_b)),
          inv_n_(1.0 / (double(n_a) + double(n_b))),
          var_scale_(1.0 / ((1.0 / double(n_a) + 1.0 / double(n_b)) *
                            (double(n_a) + double(n_b)))),
          count_a_(n_a),
          count_b_(n_b) {}
    void Add(double sum_a, double sum_b) {
        const double d = sum_a / n_a_ - sum_b / n_b_;
        const double err2 = d * d * var_scale_;
        const double m = (sum_a + sum_b) * inv_n_;
        se_ += err2;
        rel_ += err2 / (m * m + kRelMseEpsilon);
        ++values_;
    }
    // Combines another estimator's partial sums (same counts), for parallel passes.
    void Join(const HalfSumEstimator& o) {
        se_ += o.se_;
        rel_ += o.rel_;
        values_ += o.values_;
    }
    ErrorEstimate Finish() const;

  private:
    double n_a_, n_b_, inv_n_, var_scale_;
    uint64_t count_a_, count_b_;
    double se_ = 0, rel_ = 0;
    size_t values_ = 0;
};

// True when halves of these sizes give an estimate (each at least kMinHalfIterations).
inline bool HalvesEstimable(uint64_t n_a, uint64_t n_b) {
    return n_a >= kMinHalfIterations && n_b >= kMinHalfIterations;
}

// A target-error stop rule: the estimate's relative MSE (or RMSE, `rmse`) is below
// `target`.
inline bool BelowTarget(const ErrorEstimate& e, double target, bool rmse) {
    return (rmse ? e.rmse : e.rel_mse) < target;
}

// The estimate from a double film's total sums and its second half's (the first half is
// total - half_b), `n` values; none unless HalvesEstimable.
std::optional<ErrorEstimate> EstimateFromTotalAndHalf(const double* total,
                                                      const double* half_b, size_t n,
                                                      uint64_t n_total, uint64_t n_b);

}  // namespace lumenfarm
