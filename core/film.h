// The frame buffer: a sum of radiance samples per pixel, in double (DESIGN.md invariant
// 5).
//
// A film holds the sum over the iterations it has seen, and how many; the image is the
// sum divided by the count. Films of the same size add, which is all a worker or a
// coordinator ever does with them. Within one iteration each pixel is written by exactly
// one tile, so the per-pixel sum happens in iteration order whatever the thread count.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "core/math.h"

namespace lumenfarm {

class Film;

// One tile's samples while it renders, in a small buffer of the thread that renders it
// (so in its cache): an integrator adds its estimates for the tile's pixels here, and
// ForEachTile then hands the finished tile to the film (Film::AddTile) or to the film's
// TileSink. Each value starts at zero, so a pixel's one estimate lands in the film as
// film + estimate, the same bits as a direct Film::Add.
class FilmTile {
  public:
    int x0() const { return x0_; }
    int y0() const { return y0_; }
    int x1() const { return x1_; }
    int y1() const { return y1_; }
    void Add(int x, int y, const Color& c) {
        double* p = &v_[3 * (size_t(y - y0_) * size_t(x1_ - x0_) + size_t(x - x0_))];
        p[0] += c.x;
        p[1] += c.y;
        p[2] += c.z;
    }
    // The 3 * (x1 - x0) values of row y (y0 <= y < y1).
    double* row(int y) { return &v_[3 * size_t(y - y0_) * size_t(x1_ - x0_)]; }
    const double* row(int y) const {
        return &v_[3 * size_t(y - y0_) * size_t(x1_ - x0_)];
    }
    // Makes this the tile [x0, x1) x [y0, y1), every value zero.
    void Reset(int x0, int y0, int x1, int y1) {
        x0_ = x0, y0_ = y0, x1_ = x1, y1_ = y1;
        v_.assign(3 * size_t(x1 - x0) * size_t(y1 - y0), 0.0);
    }

  private:
    int x0_ = 0, y0_ = 0, x1_ = 0, y1_ = 0;
    std::vector<double> v_;
};

// Told as each tile of an iteration is finished (see ForEachTile), on the thread that
// rendered it; calls for different tiles may run at once. The tile's pixels are the
// film's (what was added there directly, in rows the film marks as touched) plus the
// tile's. A worker uses it to round a tile into its exact sums while it is in the cache.
class TileSink {
  public:
    virtual ~TileSink() = default;
    // Before the tile renders (to prefetch what TileDone will touch).
    virtual void TileBegin(const Film&, const FilmTile&) {}
    virtual void TileDone(Film& film, FilmTile& tile) = 0;
};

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
        if (!touched_[size_t(y)])
            touched_[size_t(y)] = 1;  // mostly a read: no line bouncing
    }
    // Adds a finished tile's values (no row is marked touched).
    void AddTile(const FilmTile& tile);
    // Row y was written by Add since the last ClearTouched (or construction).
    bool touched(int y) const { return touched_[size_t(y)] != 0; }
    void ClearTouched() { std::fill(touched_.begin(), touched_.end(), uint8_t(0)); }
    // Adds another film's sums and counts (same size).
    void Merge(const Film& other);
    void Clear();

    // Mean radiance per pixel as interleaved RGB floats (sum / iterations).
    std::vector<float> MeanRGB() const;
    const std::vector<double>& sums() const { return sum_; }
    std::vector<double>& sums() { return sum_; }
    // True if every sum is finite.
    bool AllFinite() const;
    // The sink told of finished tiles (none by default; not owned).
    TileSink* tile_sink() const { return tile_sink_; }
    void set_tile_sink(TileSink* sink) { tile_sink_ = sink; }

  private:
    int width_ = 0, height_ = 0;
    uint64_t iterations_ = 0;
    std::vector<double> sum_;
    std::vector<uint8_t> touched_;  // per row
    TileSink* tile_sink_ = nullptr;
};

}  // namespace lumenfarm
