// Ray queries against the scene's shapes, built on Embree 3. The only file that includes
// Embree (STYLE.md rule 7).
//
// Robust self-intersection avoidance without a fixed epsilon: a hit point is reconstructed
// from its barycentric coordinates, which bounds its floating-point error by
// gamma(7) * sum |b_i p_i| (pbrt-v4, section 6.8); a ray leaving the surface starts at the
// point pushed along the geometric normal just past that bound and rounded away from the
// surface. The offset is relative to the coordinates involved, so it holds equally for a scene
// a millimetre wide and one ten kilometres wide. Rectangles share edges with their neighbours,
// so the BVH is built in Embree's robust (watertight) mode.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "core/camera.h"
#include "core/shape.h"

namespace lumenfarm {

struct SurfaceHit {
    float t = kInfinity;
    int shape = -1;
    uint32_t prim = 0;
    Vec3 p;        // hit point
    Vec3 p_error;  // conservative bound on |p - exact| per axis
    Vec3 ng;       // unit geometric normal, pointing to the shape's front side
    bool valid() const { return shape >= 0; }
};

// Offset a point off a surface towards the side of direction w (pbrt-v4's OffsetRayOrigin).
Vec3 OffsetRayOrigin(const Vec3& p, const Vec3& p_error, const Vec3& ng, const Vec3& w);

// A ray leaving surface point `from` in direction d.
Ray SpawnRay(const SurfaceHit& from, const Vec3& d);
// A shadow ray between two surface points (or a point light when to.p_error is zero),
// each end offset off its surface; tmax stops just short of the far end.
Ray SpawnRayTo(const Vec3& p, const Vec3& p_error, const Vec3& ng, const Vec3& q,
               const Vec3& q_error, const Vec3& q_ng);

class Accel {
public:
    explicit Accel(const std::vector<Shape>& shapes);
    ~Accel();
    Accel(const Accel&) = delete;
    Accel& operator=(const Accel&) = delete;

    // Closest hit along the ray within [tmin, tmax], or an invalid hit.
    SurfaceHit Intersect(const Ray& ray) const;
    // True if anything blocks the ray within [tmin, tmax].
    bool Occluded(const Ray& ray) const;

    // The bounds of the whole scene.
    const Bounds3& bounds() const { return bounds_; }

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    const std::vector<Shape>& shapes_;
    Bounds3 bounds_;
};

}  // namespace lumenfarm
