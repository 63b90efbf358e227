#include "proto/fixed_film.h"

#include <bit>
#include <cassert>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace lumenfarm {

static_assert(std::endian::native == std::endian::little,
              "the pixel frame is the in-memory layout of a little-endian host");
static_assert(sizeof(Int128) == FixedFilm::kBytesPerValue);

namespace {
// The largest magnitude one iteration can contribute: 2^32 * 2^56.
constexpr Int128 kMaxPerIteration = Int128(1) << 88;
}  // namespace

FixedFilm::FixedFilm(int width, int height)
    : width_(width), height_(height), sum_(3 * size_t(width) * size_t(height), Int128(0)) {}

uint64_t FixedFilm::AddIteration(const Film& one) {
    assert(one.width() == width_ && one.height() == height_);
    const std::vector<double>& v = one.sums();
    uint64_t clamped = 0;
    for (size_t i = 0; i < v.size(); ++i) {
        double x = v[i];
        if (!std::isfinite(x)) throw std::invalid_argument("film value is NaN or infinite");
        if (std::fabs(x) > kMaxValue) {
            x = std::copysign(kMaxValue, x);
            ++clamped;
        }
        // Scaling by a power of two is exact; nearbyint rounds once, to nearest even.
        sum_[i] += Int128(std::nearbyint(std::ldexp(x, kFractionBits)));
    }
    ++iterations_;
    return clamped;
}

void FixedFilm::Merge(const FixedFilm& other) {
    assert(other.width_ == width_ && other.height_ == height_);
    for (size_t i = 0; i < sum_.size(); ++i) sum_[i] += other.sum_[i];
    iterations_ += other.iterations_;
}

void FixedFilm::Clear() {
    std::fill(sum_.begin(), sum_.end(), Int128(0));
    iterations_ = 0;
}

bool FixedFilm::FromFrame(std::string_view frame, int width, int height, uint64_t iterations,
                          FixedFilm& out) {
    out = FixedFilm();
    if (width <= 0 || height <= 0 || iterations == 0 || iterations > kMaxIterations)
        return false;
    if (frame.size() != FrameBytes(width, height)) return false;
    FixedFilm f(width, height);
    std::memcpy(f.sum_.data(), frame.data(), frame.size());
    const Int128 bound = kMaxPerIteration * Int128(iterations);
    for (const Int128 x : f.sum_)
        if (x > bound || x < -bound) return false;
    f.iterations_ = iterations;
    out = std::move(f);
    return true;
}

Film FixedFilm::ToFilm() const {
    Film film(width_, height_);
    std::vector<double>& s = film.sums();
    for (size_t i = 0; i < sum_.size(); ++i)
        s[i] = std::ldexp(static_cast<double>(sum_[i]), -kFractionBits);
    film.set_iterations(iterations_);
    return film;
}

}  // namespace lumenfarm
