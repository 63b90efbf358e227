// Pinhole perspective camera.
//
// The image plane sits at distance 1 along the view direction; a pixel (px, py) with
// px in [0, W), py in [0, H) and (0, 0) at the top-left maps to
//   d = dir + (2 (px / W) - 1) tanX * right + (1 - 2 (py / H)) tanY * up,
// where tanX, tanY are the half-extents of the image plane. The field of view is given
// along one axis (x, y, diagonal, smaller, larger) and the other follows from the aspect
// ratio, as in Mitsuba's perspective sensor. Light tracing (core/vcm.h) needs the inverse
// map and the sensor's importance, so both are here too.
//
// Clipping planes, as Mitsuba 3's perspective sensor (src/sensors/perspective.cpp): a
// camera ray with unit direction d, whose camera-space depth per unit length is d.z =
// dot(d, dir), covers t in [near / d.z, far / d.z], i.e. exactly the points at depth
// [near, far] along the view axis; and a point is seen by the camera (light tracing's t =
// 1 connection, Mitsuba's sample_direction) only if its depth z lies in [near, far].
#pragma once

#include <optional>
#include <string>

#include "core/math.h"

namespace lumenfarm {

enum class FovAxis { kX, kY, kDiagonal, kSmaller, kLarger };

// The pixel reconstruction filter, applied by filter importance sampling: a pixel's
// camera ray goes through a raster position drawn from the filter centred on the pixel,
// separably in x and y, so the pixel's estimate is the filter-weighted mean of the image.
// Box: radius 1/2 (the pixel itself). Tent: radius 1, Mitsuba's default `tent`. At the
// image's edge the filter is restricted to the image and renormalised, which is what
// Mitsuba's weighted splatting converges to there (it has no samples outside the image).
// Light tracing splats a point at raster x into every pixel i with FilterPdf(i, x) > 0,
// weighted by it.
enum class PixelFilter { kBox, kTent };
inline float FilterRadius(PixelFilter f) { return f == PixelFilter::kBox ? 0.5f : 1.0f; }
// One axis: pixel i of n. Returns the raster coordinate (in [0, n]) and sets its density.
float SampleFilter(PixelFilter f, int i, int n, float u, float& pdf);
// The density of raster coordinate x in pixel i's restricted, normalised filter.
float FilterPdf(PixelFilter f, int i, int n, float x);

struct CameraDesc {
    Vec3 eye{0, 0, 0}, target{0, 0, -1}, up{0, 1, 0};
    float fov_degrees = 45;
    FovAxis fov_axis = FovAxis::kX;
    int width = 640, height = 480;
    PixelFilter filter = PixelFilter::kBox;
    // Depths of the clipping planes along the view axis; Mitsuba 3's defaults.
    float near_clip = 1e-2f, far_clip = 1e4f;
};

struct alignas(32) Ray {
    Vec3 o, d;
    float tmin = 0, tmax = kInfinity;
};

class Camera {
  public:
    Camera(const CameraDesc& desc, int width, int height);

    int width() const { return width_; }
    int height() const { return height_; }
    const Vec3& position() const { return eye_; }
    const Vec3& direction() const { return dir_; }

    // The primary ray through raster position (x, y) (continuous, in pixels). Inline: it
    // runs once per camera path, and as a call its 32-byte result went through memory, a
    // store the following loads of the camera could stall on, by how the caller's stack
    // happened to line up with the camera in the address space (up to 2% of an
    // iteration).
    Ray GenerateRay(float x, float y) const {
        const float sx = x * raster_to_x_ - tan_x_;
        const float sy = tan_y_ - y * raster_to_y_;
        Ray ray;
        ray.o = eye_;
        ray.d = Normalize(dir_ + right_ * sx + up_ * sy);
        const float inv_z = 1.0f / Dot(ray.d, dir_);  // d.z > 0: the image is in front
        ray.tmin = near_clip_ * inv_z;
        ray.tmax = far_clip_ * inv_z;
        return ray;
    }

    // Raster position of a world point, if it projects inside the image and its depth
    // lies within [near_clip, far_clip] (else the camera does not see it). Inline: light
    // tracing calls it once per light vertex.
    std::optional<std::pair<float, float>> WorldToRaster(const Vec3& p) const {
        const Vec3 v = p - eye_;
        const float z = Dot(v, dir_);
        // Mitsuba 3's sample_direction: near_clip <= z <= far_clip (also excludes z <=
        // 0).
        if (!(z >= near_clip_ && z <= far_clip_)) return std::nullopt;
        const float sx = Dot(v, right_) / z / tan_x_;
        const float sy = Dot(v, up_) / z / tan_y_;
        const float x = (sx + 1) * 0.5f * float(width_);
        const float y = (1 - sy) * 0.5f * float(height_);
        if (!(x >= 0 && x < float(width_) && y >= 0 && y < float(height_)))
            return std::nullopt;
        return std::make_pair(x, y);
    }

    // Area of the image plane at distance 1, A = 4 tanX tanY. The sensor's importance for
    // a direction making angle theta with the view axis is W = 1 / (A cos^4 theta) per
    // pixel normalised by the pixel count (used by light tracing).
    float image_plane_area() const { return 4 * tan_x_ * tan_y_; }
    float tan_x() const { return tan_x_; }
    float tan_y() const { return tan_y_; }
    PixelFilter filter() const { return filter_; }
    float near_clip() const { return near_clip_; }
    float far_clip() const { return far_clip_; }

  private:
    PixelFilter filter_;
    Vec3 eye_, dir_, right_, up_;
    float tan_x_, tan_y_;
    float near_clip_, far_clip_;
    float raster_to_x_, raster_to_y_;  // image-plane units per pixel
    int width_, height_;
};

FovAxis ParseFovAxis(const std::string& name);  // throws std::invalid_argument

}  // namespace lumenfarm
