// An environment map: radiance arriving from infinitely far away, stored as an
// equirectangular (latitude-longitude) linear-RGB image, as Mitsuba 3's `envmap` emitter
// defines it:
//   - a local direction d maps to u = atan2(d.x, -d.z) / 2 pi (wrapped to [0, 1)) and
//     v = acos(d.y) / pi, so +y is the zenith (top row) and -z the centre of the image;
//   - radiance is the bilinear interpolation of the texels, with texel columns centred at
//     (i + 1/2) / W (periodic in u) and rows at j / (H - 1) (the first and last rows sit
//     on the poles), times `scale`;
//   - `to_world` (a rotation) maps local directions to the world.
// Sampling is by a piecewise-constant density over the W x H cells of uv space, each cell
// weighted by its centre's luminance times sin(theta) (plus a small floor so that every
// direction with radiance can be sampled), uniform within a cell. The solid-angle pdf is
// pdf_uv / (2 pi^2 sin theta).
//
// The same class is the scene's one background emitter, so that every integrator sees a
// single element at infinity: besides (or instead of) the image it may hold a sun, a disk
// of angular radius r around a unit direction s with uniform radiance L_sun inside the
// cone {w : angle(w, s) <= r} (solid angle Omega = 2 pi (1 - cos r)). Then
//   Eval(w) = image(w) + L_sun [w in cone],
//   PdfW(w) = (1 - p_sun) pdf_image(w) + p_sun [w in cone] / Omega,
// a fixed one-sample mixture: Sample picks the sun with probability p_sun (the sun's
// share of Power(), kept in [0.1, 0.9] when both parts exist so that neither part is
// starved) and then a direction uniformly in the cone, else a direction from the image.
// "In the cone" is decided by the chord |w - s|^2 <= 2 (1 - cos r) = 4 sin^2(r / 2),
// computed without the cancellation of 1 - cos in float, so radii down to ~0.01 degree
// stay exact enough. Because Sample, PdfW and Eval all describe the sum, the integrators
// (PT, BPT, VCM, light tracing) need no sun-specific code.
#pragma once

#include <string>
#include <vector>

#include "core/math.h"

namespace lumenfarm {

class EnvMap {
  public:
    // `rgb` is W x H interleaved, top row first; to_world must be a rotation.
    EnvMap(int width, int height, std::vector<float> rgb, const Transform& to_world,
           float scale);
    // No image (black everywhere): a background for a sun alone.
    EnvMap();
    // Adds the sun: `direction` towards it (unit), angular radius in radians (0 < r <
    // pi/2), radiance inside the cone. Call once, before the map is used.
    void SetSun(const Vec3& direction, double angular_radius, const Color& radiance);

    // Radiance arriving from world direction w (unit), i.e. seen looking along w.
    Color Eval(const Vec3& w) const;
    // A world direction with its solid-angle pdf; pdfW = 0 marks a failed sample.
    Vec3 Sample(float u1, float u2, float& pdfW) const;
    float PdfW(const Vec3& w) const;
    // Mean luminance times 4 pi (the integral of luminance over the sphere, sun
    // included): a power proxy for choosing among lights.
    float Power() const { return image_power_ + sun_power_; }

    bool has_image() const { return width_ > 0; }
    bool has_sun() const { return sun_solid_angle_ > 0; }
    float sun_probability() const { return p_sun_; }
    double sun_solid_angle() const { return sun_solid_angle_; }
    int width() const { return width_; }
    int height() const { return height_; }

  private:
    Color ImageEval(const Vec3& w) const;
    Vec3 ImageSample(float u1, float u2, bool& ok) const;
    float ImagePdfW(const Vec3& w) const;
    bool InSun(const Vec3& w) const { return LengthSquared(w - sun_dir_) <= sun_chord2_; }

    Color Texel(int x, int y) const {
        const float* p = &rgb_[3 * (size_t(y) * size_t(width_) + size_t(x))];
        return {p[0], p[1], p[2]};
    }
    Color EvalUV(float u, float v) const;

    int width_ = 0, height_ = 0;
    std::vector<float> rgb_;
    double to_world_[3][3], to_local_[3][3];
    float scale_ = 0;
    std::vector<float> row_cdf_;   // H + 1 entries
    std::vector<float> col_cdf_;   // H rows of W + 1 entries
    std::vector<float> cell_pdf_;  // pdf in uv space per cell
    float image_power_ = 0;
    // The sun (sun_solid_angle_ == 0: none).
    Vec3 sun_dir_;
    Frame sun_frame_;
    Color sun_radiance_;
    double sun_one_minus_cos_ = 0, sun_solid_angle_ = 0;
    float sun_chord2_ = -1, sun_power_ = 0;
    float p_sun_ = 0;  // probability that Sample picks the sun
};

}  // namespace lumenfarm
