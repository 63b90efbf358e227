// The frame buffer: a sum of radiance samples per pixel, in double (DESIGN.md invariant 5).
//
// A film holds the sum over the iterations it has seen, and how many; the image is the sum
// divided by the count. Films of the same size add, which is all a worker or a coordinator
// ever does with them. Within one iteration each pixel is written by exactly one tile, so the
// per-pixel sum happens in iteration order whatever the thread count.
#pragma once

#include <cstdint>
#include <vector>

#include "core/math.h"

namespace lumenfarm {

class Film {
public:
    Film() = default;
    Film(int width, int height);

    int width() const { return width_; }
    int height() const { return height_; }
    uint64_t iterations() const { return iterations_; }
    void set_iterations(uint64_t n) { iterations_ = n; }
    void AddIterations(uint64_t n) { iterations_ += n; }

    void Add(int x, int y, const Color& c) {
        double* p = &sum_[3 * (size_t(y) * size_t(width_) + size_t(x))];
        p[0] += c.x;
        p[1] += c.y;
        p[2] += c.z;
    }
    // Adds another film's sums and counts (same size).
    void Merge(const Film& other);
    void Clear();

    // Mean radiance per pixel as interleaved RGB floats (sum / iterations).
    std::vector<float> MeanRGB() const;
    const std::vector<double>& sums() const { return sum_; }
    std::vector<double>& sums() { return sum_; }
    // True if every sum is finite.
    bool AllFinite() const;

private:
    int width_ = 0, height_ = 0;
    uint64_t iterations_ = 0;
    std::vector<double> sum_;
};

}  // namespace lumenfarm
