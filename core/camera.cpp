#include "core/camera.h"

#include <cassert>
#include <stdexcept>

namespace lumenfarm {

Camera::Camera(const CameraDesc& desc, int width, int height)
    : eye_(desc.eye), width_(width), height_(height) {
    assert(width > 0 && height > 0);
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
        case FovAxis::kX: tx = t; ty = t / aspect; break;
        case FovAxis::kY: ty = t; tx = t * aspect; break;
        case FovAxis::kDiagonal: {
            // t is the half-diagonal: tx^2 + ty^2 = t^2 with tx / ty = aspect.
            ty = t / std::sqrt(1 + aspect * aspect);
            tx = ty * aspect;
            break;
        }
        default: break;
    }
    tan_x_ = float(tx);
    tan_y_ = float(ty);
    raster_to_x_ = float(2 * tx / width);
    raster_to_y_ = float(2 * ty / height);
}

Ray Camera::GenerateRay(float x, float y) const {
    const float sx = x * raster_to_x_ - tan_x_;
    const float sy = tan_y_ - y * raster_to_y_;
    Ray ray;
    ray.o = eye_;
    ray.d = Normalize(dir_ + right_ * sx + up_ * sy);
    return ray;
}

std::optional<std::pair<float, float>> Camera::WorldToRaster(const Vec3& p) const {
    const Vec3 v = p - eye_;
    const float z = Dot(v, dir_);
    if (z <= 0) return std::nullopt;
    const float sx = Dot(v, right_) / z / tan_x_;
    const float sy = Dot(v, up_) / z / tan_y_;
    const float x = (sx + 1) * 0.5f * float(width_);
    const float y = (1 - sy) * 0.5f * float(height_);
    if (!(x >= 0 && x < float(width_) && y >= 0 && y < float(height_))) return std::nullopt;
    return std::make_pair(x, y);
}

FovAxis ParseFovAxis(const std::string& name) {
    if (name == "x") return FovAxis::kX;
    if (name == "y") return FovAxis::kY;
    if (name == "diagonal") return FovAxis::kDiagonal;
    if (name == "smaller") return FovAxis::kSmaller;
    if (name == "larger") return FovAxis::kLarger;
    throw std::invalid_argument("fov_axis must be one of x, y, diagonal, smaller, larger");
}

}  // namespace lumenfarm
