// The film on the wire and in the farm's sums: exact fixed-point, so the job's image does
// not depend on the schedule (DESIGN.md invariant 2), bit for bit.
//
// A worker renders every iteration into a cleared double film, then rounds each of its
// values v once to the grid 2^-56: x = round(v * 2^56), a signed 128-bit integer (|v| is
// clamped to 2^32 first; a clamp is counted and logged). Rounding depends on the
// iteration alone, and integer addition is associative, so any grouping of iterations
// into flushes, any order of flushes and any number of workers gives the same sums.
// Rounding is exact for |v| >= 2^-4 and within 2^-57 otherwise, far below the 1e-6
// relative tolerance of DESIGN.md. Range: one iteration stays below 2^88, so 2^39
// iterations stay below 2^127 (the scheduler never runs more).
//
// Wire frame (PROTOCOL.md, "The pixel frame"): the width * height * 3 values, row-major
// from the top row, RGB interleaved, cut into blocks of kBlockValues values; a table
// gives each block's value width, 8 bytes when all its sums fit a signed 64-bit integer
// (the common case: a few iterations of radiance below 2^7), else 16. A 1024x768 frame
// is 18.9 MB when every block is narrow (37.7 MB when all are wide); workers flush about
// once a second. The dense layout (every value 16 bytes, no table) is what checkpoints
// store.
#pragma once

#include <tbb/task_arena.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/film.h"

namespace lumenfarm {

__extension__ typedef __int128 Int128;

class FixedFilm {
  public:
    static constexpr int kFractionBits = 56;
    static constexpr double kMaxValue = 4294967296.0;  // 2^32 per value and iteration
    static constexpr uint64_t kMaxIterations = uint64_t(1) << 39;
    static constexpr size_t kBytesPerValue = 16;  // in the dense layout
    static constexpr size_t kBlockValues = 4096;  // values per block of the wire frame

    FixedFilm() = default;
    FixedFilm(int width, int height);

    int width() const { return width_; }
    int height() const { return height_; }
    uint64_t iterations() const { return iterations_; }
    size_t values() const { return sum_.size(); }
    size_t blocks() const { return Blocks(sum_.size()); }
    static size_t Blocks(size_t values) {
        return (values + kBlockValues - 1) / kBlockValues;
    }
    // Wire frame sizes: every block narrow, every block wide.
    static size_t MinFrameBytes(int width, int height) {
        return FrameBytes(width, height, 8);
    }
    static size_t MaxFrameBytes(int width, int height) {
        return FrameBytes(width, height, 16);
    }

    // Adds one iteration rendered into `one` (a film holding that iteration only).
    // Returns the number of values clamped; throws std::invalid_argument on NaN or
    // infinity.
    uint64_t AddIteration(const Film& one);
    // Adds another fixed film of the same size (its iteration count too).
    void Merge(const FixedFilm& other);
    // Takes away another fixed film of the same size that is part of this one's sums
    // (its iteration count too): the inverse of Merge, exact.
    void Subtract(const FixedFilm& other);
    void Clear();

    // The wire frame of these sums (a worker's comes from FlushFilm::TakeFrame).
    std::string Frame() const;
    // Parses a wire frame that claims to hold `iterations` iterations. Returns false (and
    // leaves `out` cleared) unless ValidFrame would accept it for a film of that size.
    static bool FromFrame(std::string_view frame, int width, int height,
                          uint64_t iterations, FixedFilm& out);
    // The wire frame is well formed for this film's size and `iterations` iterations: its
    // block table holds only 8 and 16, its padding is zero, its size is what the table
    // says, and no value exceeds what that many iterations can reach.
    bool ValidFrame(std::string_view frame, uint64_t iterations) const;
    // Adds a frame that ValidFrame accepted, in place (no temporary film of its size).
    // A narrow block goes to 64-bit staging sums first, folded into the 128-bit ones a
    // block at a time when one would overflow and whenever the sums are read: so adding a
    // frame reads and writes 8 bytes per value, not 16 (the coordinator's cost per
    // flush).
    void AddFrame(std::string_view frame, uint64_t iterations);

    // The dense layout (16 bytes per value, no table), for checkpoints.
    size_t dense_bytes() const { return sum_.size() * kBytesPerValue; }
    std::string_view dense() const {
        Fold();
        return {reinterpret_cast<const char*>(sum_.data()), dense_bytes()};
    }
    // Parses a dense layout; false (and `out` cleared) on a wrong size or a value out of
    // the range `iterations` iterations can reach.
    static bool FromDense(std::string_view dense, int width, int height,
                          uint64_t iterations, FixedFilm& out);

    // The sums as a double film (one rounding per value) with the iteration count.
    Film ToFilm() const;
    const std::vector<Int128>& sums() const {
        Fold();
        return sum_;
    }

  private:
    int width_ = 0, height_ = 0;
    uint64_t iterations_ = 0;
    // The sums are sum_ + stage_, value by value. Folding moves stage_ into sum_: it
    // changes how they are held, not what they are, so a const reader may do it.
    mutable std::vector<Int128> sum_;
    mutable std::vector<int64_t> stage_;  // empty until a narrow block is added
    mutable bool staged_ = false;         // some value of stage_ may be non-zero
    void Fold() const;

    static size_t FrameBytes(int width, int height, size_t value_bytes);
    static size_t TableBytes(size_t blocks) { return (blocks + 7) / 8 * 8; }
    friend class FlushFilm;
};

// A worker's sum between two flushes, in the wire frame's own shape: 64-bit sums per
// block, and a block widened to 128 bits (for the rest of the flush) the first time one
// of its sums would not fit. Most blocks stay narrow, so rounding an iteration in reads
// and writes 8 bytes per sum instead of 16, and packing a narrow block is a copy. Its
// sums are those a FixedFilm of the same iterations holds, bit for bit, and so are its
// frames.
class FlushFilm {
  public:
    FlushFilm() = default;
    FlushFilm(int width, int height);

    int width() const { return width_; }
    int height() const { return height_; }
    uint64_t iterations() const { return iterations_; }
    size_t wide_blocks() const;

    // Adds one iteration rendered into `one` (a film holding that iteration only),
    // rounded as FixedFilm::AddIteration does, and leaves `one` cleared for the next
    // iteration (one pass, not two), in parallel in `arena`. Returns the number of values
    // clamped; throws std::invalid_argument on NaN or infinity, with `one` cleared and
    // this film then unusable (its job fails).
    uint64_t AddIterationAndClear(Film& one, tbb::task_arena& arena) {
        return EndIteration(one, arena);
    }
    // The same, a tile at a time while the iteration renders (a worker's TileSink):
    // rounds the finished tile's values (the film's in `one`, in its touched rows, plus
    // the tile's) into the sums while they are in the cache, and clears them in `one`.
    // Safe to call concurrently for disjoint tiles. Values that would widen a block are
    // left in `one` for EndIteration.
    void AddTile(Film& one, FilmTile& tile);
    // Asks the memory for the sums AddTile will read and write for `tile` (a hint: the
    // tile renders meanwhile, and the tile's rows of sums are too short for the hardware
    // to see them coming).
    void PrefetchTile(const FilmTile& tile) const;
    // Ends the iteration rendered into `one`: rounds what the tiles left (or, unless
    // every value was reported by AddTile, the whole film) and counts the iteration.
    // Returns and throws as AddIterationAndClear; the sums are the same bits.
    uint64_t EndIteration(Film& one, tbb::task_arena& arena);
    // Writes the wire frame into `out` (its storage reused when large enough) and clears
    // the sums, every block narrow again: a flush.
    void TakeFrame(std::string& out, tbb::task_arena& arena);
    // The sums (for tests).
    FixedFilm ToFixed() const;
    // Off: the narrow blocks' scalar code even where the CPU has the vector one (for
    // tests: both must give the same bits).
    void set_vectorized(bool on) { vectorized_ = on; }

  private:
    bool AddRange(size_t k, size_t i0, size_t count, double* x, bool may_widen,
                  uint64_t& clamped, uint64_t& bad);

    int width_ = 0, height_ = 0;
    uint64_t iterations_ = 0;
    std::vector<int64_t> narrow_;  // every value; unused in a wide block
    std::vector<std::unique_ptr<Int128[]>>
        wide_;  // per block: its sums, null while narrow
    bool vectorized_ = true;
    // The iteration in progress, tile by tile: the values reported, the ranges left to
    // EndIteration (first value, count), and what the tiles clamped or found not finite.
    std::atomic<uint64_t> tile_values_{0}, tile_clamped_{0}, tile_bad_{0};
    std::mutex tile_mutex_;
    std::vector<std::pair<size_t, size_t>> deferred_;
};

// A worker's scratch film's sink: prefetches each tile's sums as the tile starts and
// rounds the tile into `sum` as it finishes (FlushFilm::AddTile).
class FlushTileSink : public TileSink {
  public:
    explicit FlushTileSink(FlushFilm* sum = nullptr) : sum_(sum) {}
    void set_sum(FlushFilm* sum) { sum_ = sum; }
    void TileBegin(const Film&, const FilmTile& tile) override {
        sum_->PrefetchTile(tile);
    }
    void TileDone(Film& film, FilmTile& tile) override { sum_->AddTile(film, tile); }

  private:
    FlushFilm* sum_;
};

}  // namespace lumenfarm
