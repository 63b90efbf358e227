// Helpers for integrator tests: render a scene given as JSON text and collect per-iteration
// statistics, treating each iteration as one sample (its image mean over a region).
#pragma once

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "core/integrator.h"
#include "core/scene.h"

namespace lumenfarm::test {

struct Estimate {
    double mean = 0;    // over iterations of the per-iteration region mean
    double stderr_ = 0; // standard error of that mean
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

// |estimate - expected| within k standard errors, plus a floor for float rounding when the
// estimator happens to be (nearly) deterministic.
inline bool Agrees(const Estimate& e, double expected, double k = 5, double rel_floor = 1e-4) {
    return std::fabs(e.mean - expected) <= k * e.stderr_ + rel_floor * std::fabs(expected);
}

}  // namespace lumenfarm::test
