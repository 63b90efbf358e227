// The film on the wire and in the farm's sums: exact fixed-point, so the job's image does not
// depend on the schedule (DESIGN.md invariant 2), bit for bit.
//
// A worker renders every iteration into a cleared double film, then rounds each of its values
// v once to the grid 2^-56: x = round(v * 2^56), a signed 128-bit integer (|v| is clamped to
// 2^32 first; a clamp is counted and logged). Rounding depends on the iteration alone, and
// integer addition is associative, so any grouping of iterations into flushes, any order of
// flushes and any number of workers gives the same sums. Rounding is exact for |v| >= 2^-4
// and within 2^-57 otherwise, far below the 1e-6 relative tolerance of DESIGN.md.
// Range: one iteration stays below 2^88, so 2^39 iterations stay below 2^127 (the scheduler
// never runs more).
//
// Frame layout (PROTOCOL.md): width * height * 3 values, row-major from the top row, RGB
// interleaved, each a 16-byte little-endian two's-complement integer (low 8 bytes first).
// A 1024x768 film is 37.7 MB; workers flush about once a second.
#pragma once

#include <tbb/task_arena.h>

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/film.h"

namespace lumenfarm {

__extension__ typedef __int128 Int128;

class FixedFilm {
public:
    static constexpr int kFractionBits = 56;
    static constexpr double kMaxValue = 4294967296.0;   // 2^32 per value and iteration
    static constexpr uint64_t kMaxIterations = uint64_t(1) << 39;
    static constexpr size_t kBytesPerValue = 16;

    FixedFilm() = default;
    FixedFilm(int width, int height);

    int width() const { return width_; }
    int height() const { return height_; }
    uint64_t iterations() const { return iterations_; }
    size_t values() const { return sum_.size(); }
    size_t frame_bytes() const { return sum_.size() * kBytesPerValue; }
    static size_t FrameBytes(int width, int height) {
        return size_t(width) * size_t(height) * 3 * kBytesPerValue;
    }

    // Adds one iteration rendered into `one` (a film holding that iteration only). Returns
    // the number of values clamped; throws std::invalid_argument on NaN or infinity.
    uint64_t AddIteration(const Film& one);
    // AddIteration, and leaves `one` cleared for the next iteration (one pass, not two),
    // run in parallel in `arena`. Throws like AddIteration, with `one` cleared and this film
    // then unusable (its job fails).
    uint64_t AddIterationAndClear(Film& one, tbb::task_arena& arena);
    // Adds another fixed film of the same size (its iteration count too).
    void Merge(const FixedFilm& other);
    void Clear();

    // The wire frame (little-endian host, see the static_assert in the .cpp).
    std::string_view frame() const {
        return {reinterpret_cast<const char*>(sum_.data()), frame_bytes()};
    }
    // Parses a frame that claims to hold `iterations` iterations. Returns false (and leaves
    // `out` cleared) if its size is not the film's or a value is out of the range that many
    // iterations can reach.
    static bool FromFrame(std::string_view frame, int width, int height, uint64_t iterations,
                          FixedFilm& out);
    // The same checks without building a film: the frame is well formed for this film's size
    // and `iterations` iterations.
    bool ValidFrame(std::string_view frame, uint64_t iterations) const;
    // Adds a frame that ValidFrame accepted, in place (no temporary film of its size).
    void AddFrame(std::string_view frame, uint64_t iterations);

    // The sums as a double film (one rounding per value) with the iteration count.
    Film ToFilm() const;
    const std::vector<Int128>& sums() const { return sum_; }

private:
    int width_ = 0, height_ = 0;
    uint64_t iterations_ = 0;
    std::vector<Int128> sum_;
};

}  // namespace lumenfarm
