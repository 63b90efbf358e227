// Helpers for integrator tests: render a scene given as JSON text and collect
// per-iteration statistics, treating each iteration as one sample (its image mean over a
// region).
#pragma once

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "core/integrator.h"
#include "core/scene.h"

namespace lumenfarm::test {

struct Estimate {
    double mean = 0;     // over iterations of the per-iteration region mean
    double stderr_ = 0;  // standard error of that mean
    int n = 0;
};

// A number as JSON text, exactly (17 significant digits).
inline std::string Num(double v) {
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%.17g", v);
    return buf;
}

inline std::string ReadFile(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

// Renders `iterations` iterations and returns the mean (green channel) over all pixels.
inline Estimate RenderMean(const Scene& scene, RenderSettings settings, int iterations,
                           int threads = 2) {
    RenderContext ctx(scene, settings);
    auto integrator = MakeIntegrator(ctx);
    tbb::task_arena arena(threads);
    double sum = 0, sum2 = 0;
    for (int i = 0; i < iterations; ++i) {
        Film film(ctx.settings.width, ctx.settings.height);
        integrator->RunIteration(uint64_t(i), film, arena);
        double m = 0;
        for (size_t p = 1; p < film.sums().size(); p += 3) m += film.sums()[p];
        m /= double(film.width()) * film.height();
        sum += m;
        sum2 += m * m;
    }
    Estimate e;
    e.n = iterations;
    e.mean = sum / iterations;
    const double var = std::max(0.0, (sum2 - sum * sum / iterations) / (iterations - 1));
    e.stderr_ = std::sqrt(var / iterations);
    return e;
}

// |estimate - expected| within k standard errors, plus a floor for float rounding when
// the estimator happens to be (nearly) deterministic.
inline bool Agrees(const Estimate& e, double expected, double k = 5,
                   double rel_floor = 1e-4) {
    return std::fabs(e.mean - expected) <=
           k * e.stderr_ + rel_floor * std::fabs(expected);
}

// A rectangle of pixels [x0, x1) x [y0, y1).
struct Region {
    const char* name;
    int x0, y0, x1, y1;
};

// Per-region, per-channel means over iterations (each iteration one sample) and their
// standard errors; entry 3 r + c is region r's channel c.
inline std::vector<Estimate> RegionMeans(const Scene& scene,
                                         const RenderSettings& settings, int iterations,
                                         const Region* regions, size_t n_regions) {
    RenderContext ctx(scene, settings);
    auto integ = MakeIntegrator(ctx);
    tbb::task_arena arena(2);
    const int W = settings.width, H = settings.height;
    std::vector<double> sum(n_regions * 3, 0), sum2(sum.size(), 0);
    for (int i = 0; i < iterations; ++i) {
        Film f(W, H);
        integ->RunIteration(uint64_t(i), f, arena);
        for (size_t r = 0; r < n_regions; ++r) {
            const Region& g = regions[r];
            double m[3] = {0, 0, 0};
            for (int y = g.y0; y < g.y1; ++y)
                for (int x = g.x0; x < g.x1; ++x)
                    for (int c = 0; c < 3; ++c)
                        m[c] += f.sums()[3 * size_t(y * W + x) + size_t(c)];
            const double n = double(g.x1 - g.x0) * (g.y1 - g.y0);
            for (int c = 0; c < 3; ++c) {
                sum[3 * r + size_t(c)] += m[c] / n;
                sum2[3 * r + size_t(c)] += (m[c] / n) * (m[c] / n);
            }
        }
    }
    std::vector<Estimate> out(sum.size());
    for (size_t i = 0; i < sum.size(); ++i) {
        out[i].n = iterations;
        out[i].mean = sum[i] / iterations;
        const double var = (sum2[i] - sum[i] * sum[i] / iterations) / (iterations - 1);
        out[i].stderr_ = std::sqrt(std::max(0.0, var) / iterations);
    }
    return out;
}

}  // namespace lumenfarm::test
