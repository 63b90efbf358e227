// The random-stream contract (DESIGN.md invariant 1): values depend on the key and the
// dimension only, never on the order of evaluation.
#include <algorithm>
#include <catch2/catch.hpp>
#include <numeric>
#include <random>
#include <set>
#include <vector>

#include "core/rng.h"

using namespace lumenfarm;

TEST_CASE("a stream's values do not depend on the order they are read in", "[rng]") {
    const uint64_t key = StreamKey(7, 3, StreamPurpose::kCameraPath, 12345);
    Sampler forward(key);
    std::vector<uint64_t> in_order;
    for (uint64_t d = 0; d < 64; ++d) in_order.push_back(forward.Bits(d));
    std::vector<uint64_t> dims(64);
    std::iota(dims.begin(), dims.end(), 0);
    std::shuffle(dims.begin(), dims.end(), std::mt19937(1));
    const Sampler other(key);
    for (uint64_t d : dims) CHECK(other.Bits(d) == in_order[d]);
}

TEST_CASE("streams of different coordinates differ", "[rng]") {
    std::set<uint64_t> keys;
    for (uint64_t seed = 0; seed < 4; ++seed)
        for (uint64_t it = 0; it < 16; ++it)
            for (uint64_t px = 0; px < 64; ++px) {
                keys.insert(StreamKey(seed, it, StreamPurpose::kCameraPath, px));
                keys.insert(StreamKey(seed, it, StreamPurpose::kLightPath, px));
            }
    CHECK(keys.size() == 4 * 16 * 64 * 2);
    // Swapping coordinates must not give the same stream.
    CHECK(StreamKey(0, 1, StreamPurpose::kCameraPath, 2) !=
          StreamKey(0, 2, StreamPurpose::kCameraPath, 1));
}

TEST_CASE(
    "floats are uniform on the unit interval and neighbouring streams are uncorrelated",
    "[rng]") {
    // Mean and variance of U(0,1) over n samples: 1/2 and 1/12; the standard error of the
    // mean is sqrt(1/12 / n). Adjacent pixels' first values are correlated only by
    // chance: the sample correlation has standard deviation 1 / sqrt(n).
    const int n = 200000;
    double sum = 0, sum2 = 0, cross = 0;
    float prev = 0;
    for (int i = 0; i < n; ++i) {
        Sampler s(StreamKey(1, 0, StreamPurpose::kTest, uint64_t(i)));
        const float u = s.Get1D();
        REQUIRE(u >= 0.0f);
        REQUIRE(u < 1.0f);
        sum += u;
        sum2 += double(u) * u;
        cross += (double(u) - 0.5) * (double(prev) - 0.5);
        prev = u;
    }
    const double mean = sum / n, var = sum2 / n - mean * mean;
    CHECK(std::abs(mean - 0.5) < 5 * std::sqrt(1.0 / 12 / n));
    CHECK(std::abs(var - 1.0 / 12) < 0.002);
    const double corr = cross / n / (1.0 / 12);
    CHECK(std::abs(corr) < 5 / std::sqrt(double(n)));
}
