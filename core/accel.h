// Ray queries against the scene's shapes, built on Embree 3. The only file that includes
// Embree (STYLE.md rule 7).
//
// Robust self-intersection avoidance without a fixed epsilon: a hit point is
// reconstructed from its barycentric coordinates, which bounds its floating-point error
// by gamma(7) * sum |b_i p_i| (pbrt-v4, section 6.8); a ray leaving the surface starts at
// the point pushed along the geometric normal just past that bound and rounded away from
// the surface. The offset is relative to the coordinates involved, so it holds equally
// for a scene a millimetre wide and one ten kilometres wide. The BVH uses Embree's fast
// triangle test, not its robust (watertight) mode, as Mitsuba 3 does by default: a ray
// through the exact edge shared by two triangles may, rarely, miss both. The robust mode
// cost 10-20 % of the path tracer's time on the Cornell box; no agreement test (each
// against a reference within its noise) moved.
#pragma once

#include <cstdint>
#include <cstring>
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
    Vec3 ns;       // unit shading normal: interpolated vertex normals, else ng
    Vec2 uv;       // texture coordinates (zero where the mesh has none)
    bool valid() const { return shape >= 0; }
};

constexpr float kMachineEpsilon = 0x1.0p-24f;
// Bound on the relative error of n floating-point operations (pbrt-v4's gamma).
constexpr float Gamma(int n) { return (n * kMachineEpsilon) / (1 - n * kMachineEpsilon); }

// Error bounds of a point on a triangle or sphere. The bound is isotropic and relative to
// the largest coordinate of the primitive rather than of the point: the barycentric bound
// gamma(7) sum |b_i p_i| is exact for our reconstruction, but Embree's own intersection
// test errs relative to the vertices, and a plane through the origin (all y = 0, say)
// would get a zero bound along its normal and leave rays starting exactly on it.
inline Vec3 TriangleError(const Vec3& p0, const Vec3& p1, const Vec3& p2) {
    const float m = MaxComponent(Max(Abs(p0), Max(Abs(p1), Abs(p2))));
    return Vec3(Gamma(7) * m);
}
inline Vec3 SphereError(const Vec3& c, float r) {
    return Vec3(Gamma(5) * (MaxComponent(Abs(c)) + r));
}

// The neighbouring floats, by integer steps on the bit pattern (finite inputs).
inline float NextFloatUp(float v) {
    if (v == 0) v = 0;  // -0 -> +0
    uint32_t b;
    std::memcpy(&b, &v, 4);
    b = v >= 0 ? b + 1 : b - 1;
    std::memcpy(&v, &b, 4);
    return v;
}
inline float NextFloatDown(float v) { return -NextFloatUp(-v); }

// One coordinate of OffsetRayOrigin: v rounded one float away from the surface, in the
// direction of its offset (unchanged where the offset is zero).
inline float RoundAway(float v, float offset) {
    if (offset > 0) return NextFloatUp(v);
    if (offset < 0) return NextFloatDown(v);
    return v;
}

// Offsets a point off a surface towards the side of direction w (pbrt-v4's
// OffsetRayOrigin): along the normal by the error bound, then rounded away from the
// surface. Always inlined: it runs two or three times per bounce, and as a call its
// vector result went through memory.
[[gnu::always_inline]] inline Vec3 OffsetRayOrigin(const Vec3& p, const Vec3& p_error,
                                                   const Vec3& ng, const Vec3& w) {
    const float d = Dot(Abs(ng), p_error);
    Vec3 offset = ng * d;
    if (Dot(w, ng) < 0) offset = -offset;
    const Vec3 po = p + offset;
    return Vec3(RoundAway(po.x, offset.x), RoundAway(po.y, offset.y),
                RoundAway(po.z, offset.z));
}

// A ray leaving surface point `from` in direction d, written into r (in place: a ray
// built on the stack and copied went through a store-forwarding stall).
[[gnu::always_inline]] inline void SpawnRay(const SurfaceHit& from, const Vec3& d,
                                            Ray& r) {
    r.o = OffsetRayOrigin(from.p, from.p_error, from.ng, d);
    r.d = d;
    r.tmin = 0;
    r.tmax = kInfinity;
}
[[gnu::always_inline]] inline Ray SpawnRay(const SurfaceHit& from, const Vec3& d) {
    Ray r;
    SpawnRay(from, d, r);
    return r;
}

// A shadow ray between two surface points (or a point light, whose error and normal are
// zero), each end offset off its surface; the segment is [o, o + d] and tmax stops just
// short of the far end. Written into r.
[[gnu::always_inline]] inline void SpawnRayTo(const Vec3& p, const Vec3& p_error,
                                              const Vec3& ng, const Vec3& q,
                                              const Vec3& q_error, const Vec3& q_ng,
                                              Ray& r) {
    r.o = OffsetRayOrigin(p, p_error, ng, q - p);
    const Vec3 qo = OffsetRayOrigin(q, q_error, q_ng, r.o - q);
    r.d = qo - r.o;
    r.tmin = 0;
    r.tmax = 1 - 1e-4f;
}
[[gnu::always_inline]] inline Ray SpawnRayTo(const Vec3& p, const Vec3& p_error,
                                             const Vec3& ng, const Vec3& q,
                                             const Vec3& q_error, const Vec3& q_ng) {
    Ray r;
    SpawnRayTo(p, p_error, ng, q, q_error, q_ng, r);
    return r;
}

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

    // The same queries on n rays in packets of kPacket (rtcIntersect8 / rtcOccluded8; the
    // last packet masks its unused lanes); `coherent`: the rays are alike (camera rays of
    // neighbouring pixels), where packet traversal pays. A lane's answer is the one-ray
    // query's but for rare rays (a tie between primitives, rounding: about 1 in 2e6 on
    // the Cornell box) where Embree's packet kernel differs; a caller whose packets are a
    // function of its input alone (a tile's paths) stays deterministic.
    static constexpr int kPacket = 8;
    void Intersect(const Ray* rays, int n, SurfaceHit* hits, bool coherent) const;
    // occluded[i] = Occluded(rays[i]).
    void Occluded(const Ray* rays, int n, bool* occluded, bool coherent) const;

    // The bounds of the whole scene.
    const Bounds3& bounds() const { return bounds_; }

  private:
    // The SurfaceHit of Embree's answer (geometry, primitive, barycentrics or the
    // unnormalised sphere normal, and the distance).
    SurfaceHit MakeHit(unsigned geom, unsigned prim, float u, float v, const Vec3& ng_raw,
                       float t) const;

    // Prefetches what MakeHit will read for the m hits (geometry, primitive) of a packet.
    void PrefetchHits(const unsigned* geom, const unsigned* prim, int m) const;

    struct Impl;
    std::unique_ptr<Impl> impl_;
    const std::vector<Shape>& shapes_;
    Bounds3 bounds_;
};

}  // namespace lumenfarm
