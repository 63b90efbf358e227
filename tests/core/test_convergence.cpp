// Error-over-iterations slopes on the Cornell box: the mean squared error against a
// reference falls as N^-1 for the unbiased PT and BPT, and for VCM between N^-1 and
// N^-alpha (Georgiev et al. 2012, section 5; Knaus and Zwicker 2011: progressive photon
// mapping's variance and squared bias together fall as N^-alpha, the unbiased strategies
// VCM also weights in fall as N^-1).
//
// Set-up (fixed seeds, 32x24 pixels, ~20 s on 2 cores): the reference is a long PT
// render (kRefIterations in two halves of their own seeds); each algorithm renders 256
// iterations with 16 other seeds and its relative MSE ((I - R)^2 / (R^2 + 0.01) per
// channel, as the study's; plain MSE is ruled by the few pixels that straddle the
// lamp's edge, a Bernoulli sample too rare for 16 seeds) at N = 4, 8, ..., 256 is the
// mean over those seeds, less
// the reference's own noise (the squared difference of its two halves over 4,
// which estimates its MSE; independent seeds make the two errors add). The slope is the
// least-squares fit of log2 MSE on log2 N, with its standard error from the residuals.
// VCM renders with a merge radius of 0.03 (ten times the default) so merging counts; on
// this all-diffuse box its MIS still gives the unbiased strategies most of the weight,
// and its slope comes out near -1 (measured: PT -1.00 +- 0.02, BPT -1.01 +- 0.03,
// VCM -1.01 +- 0.03).
// Tolerances: PT and BPT slope in [-1.15, -0.85], VCM (alpha 0.75) in [-1.1, -0.65]; and
// each fit's standard error below 0.05, so that the intervals, three standard errors and
// more wide, are a real test of the exponent rather than of the noise.
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "core/film.h"
#include "core/integrator.h"
#include "core/scene.h"

namespace {

using namespace lumenfarm;

constexpr int kWidth = 32, kHeight = 24;
constexpr int kRefIterations = 8192;
constexpr int kMaxN = 256;

RenderSettings SettingsFor(Algorithm a, uint64_t seed) {
    RenderSettings s;
    s.algorithm = a;
    s.width = kWidth;
    s.height = kHeight;
    s.seed = seed;
    // A merge radius ten times the default, so that merging (and its bias) carries
    // weight at 32x24 pixels.
    if (a == Algorithm::kVCM) s.radius = 0.03f;
    return s;
}

// Per-pixel mean over iterations [0, n) at every n in `at` (ascending), as doubles.
std::vector<std::vector<double>> MeansAt(const Scene& scene, const RenderSettings& s,
                                         const std::vector<int>& at) {
    RenderContext ctx(scene, s);
    auto integrator = MakeIntegrator(ctx);
    tbb::task_arena arena(2);
    Film film(kWidth, kHeight);
    std::vector<std::vector<double>> out;
    int done = 0;
    for (int n : at) {
        for (; done < n; ++done) integrator->RunIteration(uint64_t(done), film, arena);
        std::vector<double> mean(film.sums());
        for (double& v : mean) v /= double(n);
        out.push_back(std::move(mean));
    }
    return out;
}

// Relative MSE, (a - b)^2 / (r^2 + 0.01) averaged over every channel of every pixel, with
// r the reference's value.
double RelativeMSE(const std::vector<double>& a, const std::vector<double>& b,
                   const std::vector<double>& r) {
    double sum = 0;
    for (size_t i = 0; i < a.size(); ++i)
        sum += (a[i] - b[i]) * (a[i] - b[i]) / (r[i] * r[i] + 0.01);
    return sum / double(a.size());
}

struct Fit {
    double slope = 0, stderr_ = 0;
};

Fit FitLogLog(const std::vector<int>& n, const std::vector<double>& mse) {
    const size_t m = n.size();
    double sx = 0, sy = 0;
    std::vector<double> x(m), y(m);
    for (size_t i = 0; i < m; ++i) {
        x[i] = std::log2(double(n[i]));
        y[i] = std::log2(mse[i]);
        sx += x[i];
        sy += y[i];
    }
    const double mx = sx / double(m), my = sy / double(m);
    double sxx = 0, sxy = 0;
    for (size_t i = 0; i < m; ++i) {
        sxx += (x[i] - mx) * (x[i] - mx);
        sxy += (x[i] - mx) * (y[i] - my);
    }
    Fit f;
    f.slope = sxy / sxx;
    double rss = 0;
    for (size_t i = 0; i < m; ++i) {
        const double r = y[i] - (my + f.slope * (x[i] - mx));
        rss += r * r;
    }
    f.stderr_ = std::sqrt(rss / double(m - 2) / sxx);
    return f;
}

}  // namespace

TEST_CASE("Cornell box: MSE falls as N^-1 (PT, BPT) and between N^-1 and N^-alpha (VCM)",
          "[convergence]") {
    const Scene scene = LoadScene(std::string(LUMENFARM_SCENES) + "/cornell-box.json");
    // The reference, and its noise from its two halves.
    RenderSettings rs = SettingsFor(Algorithm::kPT, 1000);
    const std::vector<double> ref_a = MeansAt(scene, rs, {kRefIterations / 2})[0];
    rs.seed = 1001;
    const std::vector<double> ref_b = MeansAt(scene, rs, {kRefIterations / 2})[0];
    std::vector<double> ref(ref_a.size());
    for (size_t i = 0; i < ref.size(); ++i) ref[i] = 0.5 * (ref_a[i] + ref_b[i]);
    const double ref_noise = RelativeMSE(ref_a, ref_b, ref) / 4;

    std::vector<int> at;
    for (int n = 4; n <= kMaxN; n *= 2) at.push_back(n);
    struct Case {
        Algorithm algorithm;
        double lo, hi;
    };
    for (const Case& c :
         {Case{Algorithm::kPT, -1.15, -0.85}, Case{Algorithm::kBPT, -1.15, -0.85},
          Case{Algorithm::kVCM, -1.1, -0.65}}) {
        std::vector<double> mse(at.size(), 0.0);
        constexpr int kSeeds = 16;
        for (uint64_t seed = 1; seed <= kSeeds; ++seed) {
            const auto means = MeansAt(scene, SettingsFor(c.algorithm, seed), at);
            for (size_t i = 0; i < at.size(); ++i)
                mse[i] += RelativeMSE(means[i], ref, ref) / kSeeds;
        }
        for (double& m : mse) m = std::max(m - ref_noise, 1e-30);
        const Fit fit = FitLogLog(at, mse);
        INFO(AlgorithmName(c.algorithm)
             << ": slope " << fit.slope << " +- " << fit.stderr_ << " (reference noise "
             << ref_noise << ", MSE at 4: " << mse.front() << ", at 256: " << mse.back()
             << ")");
        CHECK(fit.slope >= c.lo);
        CHECK(fit.slope <= c.hi);
        CHECK(fit.stderr_ < 0.05);
        // The reference is far below the curve: its noise never decides the slope.
        CHECK(ref_noise < 0.1 * mse.back());
    }
}
