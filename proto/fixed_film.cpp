#include "proto/fixed_film.h"

#if defined(__x86_64__)
#include <immintrin.h>
#endif
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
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
    : width_(width),
      height_(height),
      sum_(3 * size_t(width) * size_t(height), Int128(0)) {}

size_t FixedFilm::FrameBytes(int width, int height, size_t value_bytes) {
    const size_t n = 3 * size_t(width) * size_t(height);
    return TableBytes(Blocks(n)) + n * value_bytes;
}

namespace {

constexpr double kScale = 72057594037927936.0;  // 2^56 = 2^kFractionBits

// Rounds y to the nearest integer (ties to even) and converts it exactly, without the
// libm and libgcc calls (nearbyint, __fixdfti) that dominated a worker's per-iteration
// cost: for |y| < 2^51 adding and subtracting 1.5 * 2^52 rounds in the FPU's default
// mode; from 2^52 on every double is an integer already; a double of 2^63 and more splits
// into two exact 64-bit halves (it has at most 53 significant bits).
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
    if (std::fabs(r) < 0x1p63) return Int128(int64_t(r));  // exact: r is an integer
    const double hi = std::floor(r * 0x1p-64);
    const double lo = r - hi * 0x1p64;  // exact, in [0, 2^64)
    return Int128(int64_t(hi)) * (Int128(1) << 64) + Int128(uint64_t(lo));
}

// RoundToInt128 for |y| < 2^63 (the result fits 64 bits): one SSE2 conversion on x86-64,
// which rounds in the same default mode (to nearest, ties to even).
inline int64_t RoundToInt64(double y) {
#if defined(__x86_64__)
    return _mm_cvtsd_si64(_mm_set_sd(y));
#else
    return int64_t(RoundToInt128(y));
#endif
}

// A narrow block's iteration: adds round(x[i] * 2^56) to the 64-bit sums s[i] and clears
// x, if every |x[i]| is below 2^7 (so it rounds to below 2^63; NaN fails the test) and no
// sum overflows; else leaves both as they were (the sums are put back: wrapping addition
// is undone exactly by subtracting the same values) and returns false.
bool AddNarrowScalar(double* x, int64_t* s, size_t count) {
    bool fits = true;
    for (size_t i = 0; i < count; ++i) fits &= std::fabs(x[i]) < 0x1p7;
    if (!fits) return false;
    uint64_t overflow = 0;
    for (size_t i = 0; i < count; ++i) {
        const uint64_t a = uint64_t(s[i]), d = uint64_t(RoundToInt64(x[i] * kScale));
        const uint64_t sum = a + d;
        overflow |=
            (a ^ sum) & (d ^ sum);  // the sign bit: a and d agreed, the sum did not
        s[i] = int64_t(sum);
    }
    if (overflow >> 63) {
        for (size_t i = 0; i < count; ++i)
            s[i] = int64_t(uint64_t(s[i]) - uint64_t(RoundToInt64(x[i] * kScale)));
        return false;
    }
    std::fill(x, x + count, 0.0);
    return true;
}

#if defined(__x86_64__) && defined(__GNUC__)
// The same, four values at a time where the CPU converts doubles to 64-bit integers in
// vectors (AVX-512 DQ and VL, on 256-bit registers); the rounding is the same instruction
// family in the same mode, so the sums are the same bits.
__attribute__((target("avx2,avx512f,avx512dq,avx512vl"))) bool AddNarrowVector(
    double* x, int64_t* s, size_t count) {
    const __m256d scale = _mm256_set1_pd(kScale), limit = _mm256_set1_pd(0x1p7);
    const __m256d sign = _mm256_set1_pd(-0.0);
    const size_t m = count / 4 * 4;
    int in_range = 0xf;
    __m256i overflow = _mm256_setzero_si256();
    for (size_t i = 0; i < m; i += 4) {
        const __m256d v = _mm256_loadu_pd(x + i);
        in_range &= _mm256_movemask_pd(
            _mm256_cmp_pd(_mm256_andnot_pd(sign, v), limit, _CMP_LT_OQ));
        const __m256i d = _mm256_cvtpd_epi64(_mm256_mul_pd(v, scale));
        const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + i));
        const __m256i sum = _mm256_add_epi64(a, d);
        overflow = _mm256_or_si256(overflow, _mm256_and_si256(_mm256_xor_si256(a, sum),
                                                              _mm256_xor_si256(d, sum)));
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(s + i), sum);
    }
    alignas(32) uint64_t lanes[4];
    _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), overflow);
    const bool ok =
        in_range == 0xf && !((lanes[0] | lanes[1] | lanes[2] | lanes[3]) >> 63);
    if (!ok || !AddNarrowScalar(x + m, s + m, count - m)) {
        for (size_t i = 0; i < m; i += 4) {
            const __m256i d =
                _mm256_cvtpd_epi64(_mm256_mul_pd(_mm256_loadu_pd(x + i), scale));
            const __m256i sum =
                _mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + i));
            _mm256_storeu_si256(reinterpret_cast<__m256i*>(s + i),
                                _mm256_sub_epi64(sum, d));
        }
        return false;
    }
    std::fill(x, x + m, 0.0);
    return true;
}
#endif

bool (*PickAddNarrow())(double*, int64_t*, size_t) {
#if defined(__x86_64__) && defined(__GNUC__)
    __builtin_cpu_init();  // this runs from a static initializer
    if (__builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl"))
        return AddNarrowVector;
#endif
    return AddNarrowScalar;
}

bool (*g_add_narrow)(double*, int64_t*, size_t) = PickAddNarrow();

// Adds `count` little-endian 64-bit values at `frame` to the staging sums s, if none
// overflows; else leaves s as it was (wrapping addition undone) and returns false.
bool AddStaged(int64_t* s, const char* frame, size_t count) {
    uint64_t overflow = 0;
    for (size_t i = 0; i < count; ++i) {
        uint64_t d;
        std::memcpy(&d, frame + i * sizeof(d), sizeof(d));
        const uint64_t a = uint64_t(s[i]), sum = a + d;
        overflow |=
            (a ^ sum) & (d ^ sum);  // the sign bit: a and d agreed, the sum did not
        s[i] = int64_t(sum);
    }
    if (!(overflow >> 63)) return true;
    for (size_t i = 0; i < count; ++i) {
        uint64_t d;
        std::memcpy(&d, frame + i * sizeof(d), sizeof(d));
        s[i] = int64_t(uint64_t(s[i]) - d);
    }
    return false;
}

// The sum fits a signed 64-bit integer (its narrow wire form).
inline bool Fits64(Int128 s) { return s == Int128(int64_t(s)); }

// The values of block k: [k * kBlockValues, min(n, (k + 1) * kBlockValues)).
inline size_t BlockBegin(size_t k) { return k * FixedFilm::kBlockValues; }
inline size_t BlockEnd(size_t k, size_t n) {
    return std::min(n, (k + 1) * FixedFilm::kBlockValues);
}

// Writes block k's sums at `out` (8 or 16 bytes each, little-endian) and returns the end.
inline char* PackBlock(const Int128* sums, size_t b, size_t e, bool wide, char* out) {
    if (wide) {
        std::memcpy(out, sums + b, (e - b) * sizeof(Int128));
        return out + (e - b) * sizeof(Int128);
    }
    for (size_t i = b; i != e; ++i, out += sizeof(int64_t)) {
        const int64_t v = int64_t(sums[i]);
        std::memcpy(out, &v, sizeof(v));
    }
    return out;
}

// Byte offsets of each block's values in a frame with this width table (`wide` per
// block), and the frame's size as the last entry.
std::vector<size_t> BlockOffsets(const std::vector<uint8_t>& wide, size_t n,
                                 size_t table) {
    std::vector<size_t> off(wide.size() + 1);
    off[0] = table;
    for (size_t k = 0; k < wide.size(); ++k)
        off[k + 1] = off[k] + (BlockEnd(k, n) - BlockBegin(k)) * (wide[k] ? 16 : 8);
    return off;
}

}  // namespace

uint64_t FixedFilm::AddIteration(const Film& one) {
    assert(one.width() == width_ && one.height() == height_);
    const std::vector<double>& v = one.sums();
    uint64_t clamped = 0;
    for (size_t i = 0; i < v.size(); ++i) {
        double x = v[i];
        if (!std::isfinite(x))
            throw std::invalid_argument("film value is NaN or infinite");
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

std::string FixedFilm::Frame() const {
    Fold();
    std::vector<uint8_t> wide(blocks(), 0);
    const size_t n = sum_.size();
    for (size_t k = 0; k < wide.size(); ++k)
        for (size_t i = BlockBegin(k), e = BlockEnd(k, n); i != e && !wide[k]; ++i)
            wide[k] = !Fits64(sum_[i]);
    const size_t table = TableBytes(wide.size());
    const std::vector<size_t> off = BlockOffsets(wide, n, table);
    std::string out(off.back(), '\0');
    for (size_t k = 0; k < wide.size(); ++k) {
        out[k] = char(wide[k] ? 16 : 8);
        PackBlock(sum_.data(), BlockBegin(k), BlockEnd(k, n), wide[k],
                  out.data() + off[k]);
    }
    return out;
}

bool FixedFilm::ValidFrame(std::string_view frame, uint64_t iterations) const {
    if (iterations == 0 || iterations > kMaxIterations) return false;
    const size_t n = sum_.size(), nb = blocks(), table = TableBytes(nb);
    if (frame.size() < table) return false;
    const auto* t = reinterpret_cast<const unsigned char*>(frame.data());
    size_t size = table;
    for (size_t k = 0; k < nb; ++k) {
        if (t[k] != 8 && t[k] != 16) return false;
        size += (BlockEnd(k, n) - BlockBegin(k)) * t[k];
    }
    for (size_t k = nb; k < table; ++k)
        if (t[k] != 0) return false;
    if (size != frame.size()) return false;
    // Any 64-bit value is within the bound of one iteration (2^88); wide ones are
    // checked.
    const Int128 bound = kMaxPerIteration * Int128(iterations);
    const char* p = frame.data() + table;
    for (size_t k = 0; k < nb; ++k) {
        const size_t count = BlockEnd(k, n) - BlockBegin(k);
        if (t[k] == 16) {
            for (size_t i = 0; i < count; ++i) {
                Int128 x;
                std::memcpy(&x, p + i * sizeof(Int128), sizeof(Int128));
                if (x > bound || x < -bound) return false;
            }
        }
        p += count * t[k];
    }
    return true;
}

void FixedFilm::AddFrame(std::string_view frame, uint64_t iterations) {
    const size_t n = sum_.size(), nb = blocks(), table = TableBytes(nb);
    assert(frame.size() >= table);
    const auto* t = reinterpret_cast<const unsigned char*>(frame.data());
    const char* p = frame.data() + table;
    // The staging sums are allocated before any sum changes, so that an allocation
    // failure leaves the film as it was (the caller drops the frame whole).
    if (stage_.empty())
        for (size_t k = 0; k < nb; ++k)
            if (t[k] != 16) {
                stage_.assign(n, 0);
                break;
            }
    for (size_t k = 0; k < nb; ++k) {
        const size_t b = BlockBegin(k), e = BlockEnd(k, n);
        if (t[k] == 16) {
            for (size_t i = b; i != e; ++i, p += sizeof(Int128)) {
                Int128 x;
                std::memcpy(&x, p, sizeof(x));
                sum_[i] += x;
            }
        } else {
            staged_ = true;
            if (!AddStaged(stage_.data() + b, p, e - b)) {
                // A staged sum would overflow: this block's staged sums go to the wide
                // ones, and the frame's values are staged in their place.
                for (size_t i = b; i != e; ++i) {
                    int64_t x;
                    std::memcpy(&x, p + (i - b) * sizeof(int64_t), sizeof(x));
                    sum_[i] += stage_[i];
                    stage_[i] = x;
                }
            }
            p += (e - b) * sizeof(int64_t);
        }
    }
    assert(p == frame.data() + frame.size());
    iterations_ += iterations;
}

void FixedFilm::Fold() const {
    if (!staged_) return;
    for (size_t i = 0; i < sum_.size(); ++i) {
        sum_[i] += stage_[i];
        stage_[i] = 0;
    }
    staged_ = false;
}

void FixedFilm::Merge(const FixedFilm& other) {
    assert(other.width_ == width_ && other.height_ == height_);
    Fold();
    other.Fold();
    for (size_t i = 0; i < sum_.size(); ++i) sum_[i] += other.sum_[i];
    iterations_ += other.iterations_;
}

void FixedFilm::Subtract(const FixedFilm& other) {
    assert(other.width_ == width_ && other.height_ == height_ &&
           other.iterations_ <= iterations_);
    Fold();
    other.Fold();
    for (size_t i = 0; i < sum_.size(); ++i) sum_[i] -= other.sum_[i];
    iterations_ -= other.iterations_;
}

void FixedFilm::Clear() {
    std::fill(sum_.begin(), sum_.end(), Int128(0));
    std::fill(stage_.begin(), stage_.end(), 0);
    staged_ = false;
    iterations_ = 0;
}

bool FixedFilm::FromFrame(std::string_view frame, int width, int height,
                          uint64_t iterations, FixedFilm& out) {
    out = FixedFilm();
    if (width <= 0 || height <= 0 || iterations == 0 || iterations > kMaxIterations)
        return false;
    if (frame.size() < MinFrameBytes(width, height) ||
        frame.size() > MaxFrameBytes(width, height))
        return false;
    FixedFilm f(width, height);
    if (!f.ValidFrame(frame, iterations)) return false;
    f.AddFrame(frame, iterations);
    out = std::move(f);
    return true;
}

bool FixedFilm::FromDense(std::string_view dense, int width, int height,
                          uint64_t iterations, FixedFilm& out) {
    out = FixedFilm();
    if (width <= 0 || height <= 0 || iterations == 0 || iterations > kMaxIterations)
        return false;
    if (dense.size() != 3 * size_t(width) * size_t(height) * kBytesPerValue) return false;
    FixedFilm f(width, height);
    std::memcpy(f.sum_.data(), dense.data(), dense.size());
    const Int128 bound = kMaxPerIteration * Int128(iterations);
    for (const Int128 x : f.sum_)
        if (x > bound || x < -bound) return false;
    f.iterations_ = iterations;
    out = std::move(f);
    return true;
}

Film FixedFilm::ToFilm() const {
    Fold();
    Film film(width_, height_);
    std::vector<double>& s = film.sums();
    for (size_t i = 0; i < sum_.size(); ++i)
        s[i] = std::ldexp(static_cast<double>(sum_[i]), -kFractionBits);
    film.set_iterations(iterations_);
    return film;
}

// --- FlushFilm ------------------------------------------------------------------------

FlushFilm::FlushFilm(int width, int height)
    : width_(width),
      height_(height),
      narrow_(3 * size_t(width) * size_t(height), 0),
      wide_(FixedFilm::Blocks(narrow_.size())) {}

size_t FlushFilm::wide_blocks() const {
    return size_t(
        std::count_if(wide_.begin(), wide_.end(), [](const auto& b) { return !!b; }));
}

// Adds one range of values of block k, [i0, i0 + count), from x. A narrow block takes
// them as 64-bit sums when they fit (and x is cleared); otherwise, if `may_widen`, the
// block is widened first, else nothing changes and false is returned. A wide block takes
// them (clamped, NaN and infinity counted and skipped) and x is cleared.
bool FlushFilm::AddRange(size_t k, size_t i0, size_t count, double* x, bool may_widen,
                         uint64_t& clamped, uint64_t& bad) {
    if (!wide_[k]) {
        const auto add_narrow = vectorized_ ? g_add_narrow : AddNarrowScalar;
        if (add_narrow(x, narrow_.data() + i0, count)) return true;
        // A value of 2^7 or more (or not finite), or a sum that needs more than 64 bits:
        // widen the block, then add as wide.
        if (!may_widen) return false;
        const size_t b = BlockBegin(k), e = BlockEnd(k, narrow_.size());
        wide_[k] = std::make_unique<Int128[]>(e - b);
        for (size_t i = b; i != e; ++i) wide_[k][i - b] = narrow_[i];
    }
    Int128* w = wide_[k].get() + (i0 - BlockBegin(k));
    for (size_t i = 0; i < count; ++i) {
        double y = x[i];
        if (y == 0) continue;
        x[i] = 0;
        if (!std::isfinite(y)) {
            ++bad;
            continue;
        }
        if (std::fabs(y) > FixedFilm::kMaxValue) {
            y = std::copysign(FixedFilm::kMaxValue, y);
            ++clamped;
        }
        w[i] += RoundToInt128(y * kScale);
    }
    return true;
}

void FlushFilm::AddTile(Film& one, FilmTile& tile) {
    assert(one.width() == width_ && one.height() == height_);
    double* v = one.sums().data();
    const size_t W = size_t(width_), row_values = 3 * size_t(tile.x1() - tile.x0());
    uint64_t clamped = 0, bad = 0;
    for (int y = tile.y0(); y < tile.y1(); ++y) {
        const size_t first = 3 * (size_t(y) * W + size_t(tile.x0()));
        double* t = tile.row(y);
        // What was added to the film directly (splats) joins the tile's values: film +
        // tile, as Film::AddTile adds them, and the film's values are cleared.
        if (one.touched(y)) {
            double* f = v + first;
            for (size_t i = 0; i < row_values; ++i) {
                t[i] = f[i] + t[i];
                f[i] = 0;
            }
        }
        // The row's values, cut at block boundaries.
        for (size_t i = first, e = first + row_values; i < e;) {
            const size_t k = i / FixedFilm::kBlockValues;
            const size_t count = std::min(e, BlockEnd(k, narrow_.size())) - i;
            double* x = t + (i - first);
            // Widening touches the whole block, which other tiles share: it waits for
            // EndIteration, which has the film to itself. The values wait in the film.
            if (!AddRange(k, i, count, x, false, clamped, bad)) {
                std::copy(x, x + count, v + i);
                std::lock_guard lock(tile_mutex_);
                deferred_.push_back({i, count});
            }
            i += count;
        }
    }
    tile_values_.fetch_add(uint64_t(row_values) * uint64_t(tile.y1() - tile.y0()),
                           std::memory_order_relaxed);
    if (clamped) tile_clamped_.fetch_add(clamped, std::memory_order_relaxed);
    if (bad) tile_bad_.fetch_add(bad, std::memory_order_relaxed);
}

void FlushFilm::PrefetchTile(const FilmTile& tile) const {
    const size_t W = size_t(width_),
                 bytes = 3 * size_t(tile.x1() - tile.x0()) * sizeof(int64_t);
    for (int y = tile.y0(); y < tile.y1(); ++y) {
        const char* p = reinterpret_cast<const char*>(
            narrow_.data() + 3 * (size_t(y) * W + size_t(tile.x0())));
        for (size_t b = 0; b < bytes; b += 64) __builtin_prefetch(p + b, 1, 2);
        __builtin_prefetch(p + bytes - 1, 1, 2);
    }
}

uint64_t FlushFilm::EndIteration(Film& one, tbb::task_arena& arena) {
    assert(one.width() == width_ && one.height() == height_);
    double* v = one.sums().data();
    const size_t n = narrow_.size();
    uint64_t clamped = tile_clamped_.exchange(0), bad = tile_bad_.exchange(0);
    if (tile_values_.exchange(0) == n) {
        // Every tile was rounded as it finished; what is left are the deferred ranges.
        for (const auto& [i0, count] : deferred_)
            AddRange(i0 / FixedFilm::kBlockValues, i0, count, v + i0, true, clamped, bad);
    } else {
        // Tiles that were never reported (or none were): one pass over the whole film.
        // Reported tiles are zero there by now (their deferred values aside) and add
        // nothing.
        std::atomic<uint64_t> c_all{0}, b_all{0};
        arena.execute([&] {
            tbb::parallel_for(tbb::blocked_range<size_t>(0, wide_.size(), 4),
                              [&](const tbb::blocked_range<size_t>& r) {
                                  uint64_t c = 0, b = 0;
                                  for (size_t k = r.begin(); k != r.end(); ++k) {
                                      const size_t i0 = BlockBegin(k);
                                      AddRange(k, i0, BlockEnd(k, n) - i0, v + i0, true,
                                               c, b);
                                  }
                                  if (c) c_all += c;
                                  if (b) b_all += b;
                              });
        });
        clamped += c_all;
        bad += b_all;
    }
    deferred_.clear();
    one.ClearTouched();
    // Every value was rounded and cleared; one left over was written to a tile after it
    // was reported, against ForEachTile's rule, and would be lost.
    assert(std::all_of(v, v + n, [](double x) { return x == 0; }));
    one.set_iterations(0);
    if (bad) throw std::invalid_argument("film value is NaN or infinite");
    ++iterations_;
    return clamped;
}

void FlushFilm::TakeFrame(std::string& out, tbb::task_arena& arena) {
    const size_t n = narrow_.size(), nb = wide_.size(), table = FixedFilm::TableBytes(nb);
    std::vector<uint8_t> wide(nb);
    for (size_t k = 0; k < nb; ++k) wide[k] = wide_[k] != nullptr;
    const std::vector<size_t> off = BlockOffsets(wide, n, table);
    out.resize(off.back());  // reuses the storage of an earlier frame
    char* o = out.data();
    std::memset(o + nb, 0, table - nb);
    arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<size_t>(0, nb, 4),
            [&](const tbb::blocked_range<size_t>& r) {
                for (size_t k = r.begin(); k != r.end(); ++k) {
                    const size_t b = BlockBegin(k), count = BlockEnd(k, n) - b;
                    o[k] = char(wide[k] ? 16 : 8);
                    if (wide[k]) {
                        std::memcpy(o + off[k], wide_[k].get(), count * sizeof(Int128));
                        wide_[k].reset();
                    } else {
                        std::memcpy(o + off[k], narrow_.data() + b,
                                    count * sizeof(int64_t));
                    }
                    std::fill(narrow_.begin() + long(b),
                              narrow_.begin() + long(b + count), 0);
                }
            });
    });
    iterations_ = 0;
}

FixedFilm FlushFilm::ToFixed() const {
    FixedFilm f(width_, height_);
    const size_t n = narrow_.size();
    for (size_t k = 0; k < wide_.size(); ++k)
        for (size_t i = BlockBegin(k); i != BlockEnd(k, n); ++i)
            f.sum_[i] = wide_[k] ? wide_[k][i - BlockBegin(k)] : Int128(narrow_[i]);
    f.iterations_ = iterations_;
    return f;
}

}  // namespace lumenfarm
