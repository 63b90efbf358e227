#include "proto/fixed_film.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <atomic>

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

namespace {

constexpr double kScale = 72057594037927936.0;  // 2^56 = 2^kFractionBits

// Rounds y to the nearest integer (ties to even) and converts it exactly, without the libm
// and libgcc calls (nearbyint, __fixdfti) that dominated a worker's per-iteration cost: for
// |y| < 2^51 adding and subtracting 1.5 * 2^52 rounds in the FPU's default mode; from 2^52
// on every double is an integer already; a double of 2^63 and more splits into two exact
// 64-bit halves (it has at most 53 significant bits).
inline Int128 RoundToInt128(double y) {
    const double a = std::fabs(y);
    double r;
    if (a < 0x1p51) {
        volatile double t = y + 0x1.8p52;  // volatile: keep the rounding step as written
        r = t - 0x1.8p52;
    } else if (a < 0x1p52) {
        r = std::nearbyint(y);
    } else {
        r = y;
    }
    if (std::fabs(r) < 0x1p63) return Int128(int64_t(r));
    const double hi = std::floor(r * 0x1p-64);
    const double lo = r - hi * 0x1p64;  // exact, in [0, 2^64)
    return Int128(int64_t(hi)) * (Int128(1) << 64) + Int128(uint64_t(lo));
}

}  // namespace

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
        // Scaling by a power of two is exact; the value is rounded once, to nearest even.
        sum_[i] += RoundToInt128(x * kScale);
    }
    ++iterations_;
    return clamped;
}

uint64_t FixedFilm::AddIterationAndClear(Film& one, tbb::task_arena& arena) {
    assert(one.width() == width_ && one.height() == height_);
    std::vector<double>& v = one.sums();
    std::atomic<uint64_t> clamped{0}, bad{0};
    // Each value is independent, so the blocks may run on any thread in any order. Zeros
    // (background, unlit pixels) add nothing and are already clear: skipping them halves the
    // memory traffic of a typical frame.
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, v.size(), 1 << 14),
                          [&](const tbb::blocked_range<size_t>& r) {
                              uint64_t c = 0, b = 0;
                              for (size_t i = r.begin(); i != r.end(); ++i) {
                                  double x = v[i];
                                  if (x == 0) continue;
                                  v[i] = 0;
                                  if (!std::isfinite(x)) {
                                      ++b;
                                      continue;
                                  }
                                  if (std::fabs(x) > kMaxValue) {
                                      x = std::copysign(kMaxValue, x);
                                      ++c;
                                  }
                                  sum_[i] += RoundToInt128(x * kScale);
                              }
                              if (c) clamped += c;
                              if (b) bad += b;
                          });
    });
    one.set_iterations(0);
    if (bad) throw std::invalid_argument("film value is NaN or infinite");
    ++iterations_;
    return clamped;
}

bool FixedFilm::ValidFrame(std::string_view frame, uint64_t iterations) const {
    if (iterations == 0 || iterations > kMaxIterations) return false;
    if (frame.size() != frame_bytes()) return false;
    const Int128 bound = kMaxPerIteration * Int128(iterations);
    for (size_t i = 0; i < sum_.size(); ++i) {
        Int128 x;
        std::memcpy(&x, frame.data() + i * sizeof(Int128), sizeof(Int128));
        if (x > bound || x < -bound) return false;
    }
    return true;
}

void FixedFilm::AddFrame(std::string_view frame, uint64_t iterations) {
    assert(frame.size() == frame_bytes());
    for (size_t i = 0; i < sum_.size(); ++i) {
        Int128 x;
        std::memcpy(&x, frame.data() + i * sizeof(Int128), sizeof(Int128));
        sum_[i] += x;
    }
    iterations_ += iterations;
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
