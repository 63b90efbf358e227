#include "core/camera.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <stdexcept>

namespace lumenfarm {

Camera::Camera(const CameraDesc& desc, int width, int height)
    : filter_(desc.filter),
      eye_(desc.eye),
      near_clip_(desc.near_clip),
      far_clip_(desc.far_clip),
      width_(width),
      height_(height) {
    assert(width > 0 && height > 0);
    assert(desc.near_clip > 0 && desc.near_clip < desc.far_clip);
    dir_ = Normalize(desc.target - desc.eye);
    right_ = Normalize(Cross(dir_, desc.up));
    up_ = Cross(right_, dir_);

    // Half-extent of the image plane along the fov axis, then the other from the aspect.
    const double aspect = double(width) / double(height);
    const double t = std::tan(double(desc.fov_degrees) * 3.14159265358979323846 / 360.0);
    FovAxis axis = desc.fov_axis;
    if (axis == FovAxis::kSmaller) axis = width <= height ? FovAxis::kX : FovAxis::kY;
    if (axis == FovAxis::kLarger) axis = width >= height ? FovAxis::kX : FovAxis::kY;
    double tx = 0, ty = 0;
    switch (axis) {
        case FovAxis::kX:
            tx = t;
            ty = t / aspect;
            break;
        case FovAxis::kY:
            ty = t;
            tx = t * aspect;
            break;
        case FovAxis::kDiagonal: {
            // t is the half-diagonal: tx^2 + ty^2 = t^2 with tx / ty = aspect.
            ty = t / std::sqrt(1 + aspect * aspect);
            tx = ty * aspect;
            break;
        }
        default:
            break;
    }
    tan_x_ = float(tx);
    tan_y_ = float(ty);
    raster_to_x_ = float(2 * tx / width);
    raster_to_y_ = float(2 * ty / height);
}

namespace {
// The unit tent's distribution function over offsets d in [-1, 1], and its inverse.
inline float TentCdf(float d) {
    return d <= 0 ? 0.5f * (1 + d) * (1 + d) : 1 - 0.5f * (1 - d) * (1 - d);
}
inline float TentInverseCdf(float u) {
    return u < 0.5f ? std::sqrt(2 * u) - 1 : 1 - std::sqrt(2 * (1 - u));
}
}  // namespace

float SampleFilter(PixelFilter f, int i, int n, float u, float& pdf) {
    const float c = float(i) + 0.5f;
    if (f == PixelFilter::kBox) {
        pdf = 1;
        return float(i) + u;
    }
    // The tent restricted to [0, n]: invert its CDF over the allowed offsets only.
    const float lo = std::max(-1.0f, -c), hi = std::min(1.0f, float(n) - c);
    const float f_lo = TentCdf(lo), f_hi = TentCdf(hi);
    const float d = std::clamp(TentInverseCdf(f_lo + u * (f_hi - f_lo)), lo, hi);
    pdf = (1 - std::fabs(d)) / (f_hi - f_lo);
    return std::clamp(c + d, 0.0f, float(n));
}

float FilterPdf(PixelFilter f, int i, int n, float x) {
    const float c = float(i) + 0.5f;
    const float d = x - c;
    if (f == PixelFilter::kBox) return d >= -0.5f && d < 0.5f ? 1.0f : 0.0f;
    if (!(std::fabs(d) < 1) || x < 0 || x > float(n)) return 0;
    const float lo = std::max(-1.0f, -c), hi = std::min(1.0f, float(n) - c);
    return (1 - std::fabs(d)) / (TentCdf(hi) - TentCdf(lo));
}

FovAxis ParseFovAxis(const std::string& name) {
    if (name == "x") return FovAxis::kX;
    if (name == "y") return FovAxis::kY;
    if (name == "diagonal") return FovAxis::kDiagonal;
    if (name == "smaller") return FovAxis::kSmaller;
    if (name == "larger") return FovAxis::kLarger;
    throw std::invalid_argument(
        "fov_axis must be one of x, y, diagonal, smaller, larger");
}

}  // namespace lumenfarm
