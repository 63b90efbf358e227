// An environment map: radiance arriving from infinitely far away, stored as an
// equirectangular (latitude-longitude) linear-RGB image, as Mitsuba 3's `envmap` emitter
// defines it:
//   - a local direction d maps to u = atan2(d.x, -d.z) / 2 pi (wrapped to [0, 1)) and
//     v = acos(d.y) / pi, so +y is the zenith (top row) and -z the centre of the image;
//   - radiance is the bilinear interpolation of the texels, with texel columns centred at
//     (i + 1/2) / W (periodic in u) and rows at j / (H - 1) (the first and last rows sit on
//     the poles), times `scale`;
//   - `to_world` (a rotation) maps local directions to the world.
// Sampling is by a piecewise-constant density over the W x H cells of uv space, each cell
// weighted by its centre's luminance times sin(theta) (plus a small floor so that every
// direction with radiance can be sampled), uniform within a cell. The solid-angle pdf is
// pdf_uv / (2 pi^2 sin theta).
#pragma once

#include <string>
#include <vector>

#include "core/math.h"

namespace lumenfarm {

class EnvMap {
public:
    // `rgb` is W x H interleaved, top row first; to_world must be a rotation.
    EnvMap(int width, int height, std::vector<float> rgb, const Transform& to_world, float scale);

    // Radiance arriving from world direction w (unit), i.e. seen looking along w.
    Color Eval(const Vec3& w) const;
    // A world direction with its solid-angle pdf; pdfW = 0 marks a failed sample.
    Vec3 Sample(float u1, float u2, float& pdfW) const;
    float PdfW(const Vec3& w) const;
    // Mean radiance times 4 pi: a power proxy for choosing among lights.
    float Power() const { return power_; }

    int width() const { return width_; }
    int height() const { return height_; }

private:
    Color Texel(int x, int y) const {
        const float* p = &rgb_[3 * (size_t(y) * size_t(width_) + size_t(x))];
        return {p[0], p[1], p[2]};
    }
    Color EvalUV(float u, float v) const;

    int width_, height_;
    std::vector<float> rgb_;
    double to_world_[3][3], to_local_[3][3];
    float scale_;
    std::vector<float> row_cdf_;   // H + 1 entries
    std::vector<float> col_cdf_;   // H rows of W + 1 entries
    std::vector<float> cell_pdf_;  // pdf in uv space per cell
    float power_ = 0;
};

}  // namespace lumenfarm
