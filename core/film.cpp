#include "core/film.h"

#include <cassert>
#include <cmath>

namespace lumenfarm {

Film::Film(int width, int height)
    : width_(width),
      height_(height),
      sum_(3 * size_t(width) * size_t(height), 0.0),
      touched_(size_t(height), 0) {}

void Film::AddTile(const FilmTile& tile) {
    const size_t n = 3 * size_t(tile.x1() - tile.x0());
    for (int y = tile.y0(); y < tile.y1(); ++y) {
        double* p = &sum_[3 * (size_t(y) * size_t(width_) + size_t(tile.x0()))];
        const double* t = tile.row(y);
        for (size_t i = 0; i < n; ++i) p[i] += t[i];
    }
}

void Film::Merge(const Film& other) {
    assert(other.width_ == width_ && other.height_ == height_);
    for (size_t i = 0; i < sum_.size(); ++i) sum_[i] += other.sum_[i];
    iterations_ += other.iterations_;
}

void Film::Clear() {
    std::fill(sum_.begin(), sum_.end(), 0.0);
    ClearTouched();
    iterations_ = 0;
}

std::vector<float> Film::MeanRGB() const {
    std::vector<float> out(sum_.size(), 0.0f);
    if (iterations_ == 0) return out;
    const double inv = 1.0 / double(iterations_);
    for (size_t i = 0; i < sum_.size(); ++i) out[i] = float(sum_[i] * inv);
    return out;
}

bool Film::AllFinite() const {
    for (double v : sum_)
        if (!std::isfinite(v)) return false;
    return true;
}

}  // namespace lumenfarm
