#include "core/accel.h"

#include <embree3/rtcore.h>

#include <cassert>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

namespace lumenfarm {

namespace {

void ThrowOnEmbreeError(RTCDevice device, const char* what) {
    const RTCError err = rtcGetDeviceError(device);
    if (err != RTC_ERROR_NONE)
        throw std::runtime_error(std::string("Embree error in ") + what + ": code " +
                                 std::to_string(int(err)));
}

// Exact spheres as Embree user geometry. Solved in double and refined by reprojection
// onto the surface, so a ray starting on the sphere (inside or out) finds the far side
// reliably.
struct SphereData {
    Vec3 center;
    float radius;
};

bool SphereRoots(const SphereData& s, const float o[3], const float d[3], double& t0,
                 double& t1) {
    const double ox = double(o[0]) - s.center.x, oy = double(o[1]) - s.center.y,
                 oz = double(o[2]) - s.center.z;
    const double a = double(d[0]) * d[0] + double(d[1]) * d[1] + double(d[2]) * d[2];
    const double b = ox * d[0] + oy * d[1] + oz * d[2];
    const double c = ox * ox + oy * oy + oz * oz - double(s.radius) * s.radius;
    // Numerically stable form of the quadratic (b' = b/2): disc = b'^2 - a c, computed as
    // r^2 - |o - (b/a) d|^2 times a to avoid cancellation for distant origins.
    const double px = ox - b / a * d[0], py = oy - b / a * d[1], pz = oz - b / a * d[2];
    const double disc = a * (double(s.radius) * s.radius - (px * px + py * py + pz * pz));
    if (disc < 0) return false;
    const double q = b < 0 ? -b + std::sqrt(disc) : -b - std::sqrt(disc);
    if (q == 0) {
        t0 = t1 = 0;
        return true;
    }
    t0 = c / q;
    t1 = q / a;
    if (t0 > t1) std::swap(t0, t1);
    return true;
}

void SphereBounds(const RTCBoundsFunctionArguments* args) {
    const SphereData& s = *static_cast<const SphereData*>(args->geometryUserPtr);
    RTCBounds* b = args->bounds_o;
    b->lower_x = s.center.x - s.radius;
    b->lower_y = s.center.y - s.radius;
    b->lower_z = s.center.z - s.radius;
    b->upper_x = s.center.x + s.radius;
    b->upper_y = s.center.y + s.radius;
    b->upper_z = s.center.z + s.radius;
}

void SphereIntersect(const RTCIntersectFunctionNArguments* args) {
    if (!args->valid[0]) return;
    assert(args->N == 1);
    const SphereData& s = *static_cast<const SphereData*>(args->geometryUserPtr);
    RTCRayHit* rh = reinterpret_cast<RTCRayHit*>(args->rayhit);
    RTCRay& r = rh->ray;
    const float o[3] = {r.org_x, r.org_y, r.org_z}, d[3] = {r.dir_x, r.dir_y, r.dir_z};
    double t0, t1;
    if (!SphereRoots(s, o, d, t0, t1)) return;
    double t = t0;
    if (!(t > r.tnear && t < r.tfar)) {
        t = t1;
        if (!(t > r.tnear && t < r.tfar)) return;
    }
    r.tfar = float(t);
    RTCHit& h = rh->hit;
    h.Ng_x = float(o[0] + t * d[0] - s.center.x);
    h.Ng_y = float(o[1] + t * d[1] - s.center.y);
    h.Ng_z = float(o[2] + t * d[2] - s.center.z);
    h.u = h.v = 0;
    h.primID = args->primID;
    h.geomID = args->geomID;
    h.instID[0] = args->context->instID[0];
}

void SphereOccluded(const RTCOccludedFunctionNArguments* args) {
    if (!args->valid[0]) return;
    const SphereData& s = *static_cast<const SphereData*>(args->geometryUserPtr);
    RTCRay* r = reinterpret_cast<RTCRay*>(args->ray);
    const float o[3] = {r->org_x, r->org_y, r->org_z},
                d[3] = {r->dir_x, r->dir_y, r->dir_z};
    double t0, t1;
    if (!SphereRoots(s, o, d, t0, t1)) return;
    if ((t0 > r->tnear && t0 < r->tfar) || (t1 > r->tnear && t1 < r->tfar))
        r->tfar = -kInfinity;  // Embree's convention for "occluded"
}

}  // namespace

struct Accel::Impl {
    RTCDevice device = nullptr;
    RTCScene scene = nullptr;
    std::vector<SphereData> spheres;  // stable storage for user geometry
    // Per triangle of each mesh: its unit normal and its error bound (16 bytes), computed
    // once rather than at every hit.
    struct TriangleInfo {
        Vec3 n;
        float error;
    };
    std::vector<std::vector<TriangleInfo>> triangles;
};

Accel::Accel(const std::vector<Shape>& shapes)
    : impl_(std::make_unique<Impl>()), shapes_(shapes) {
    impl_->device = rtcNewDevice("verbose=0");
    if (!impl_->device) throw std::runtime_error("cannot create the Embree device");
    impl_->scene = rtcNewScene(impl_->device);
    rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_HIGH);
    impl_->spheres.reserve(shapes.size());
    impl_->triangles.resize(shapes.size());

    for (size_t i = 0; i < shapes.size(); ++i) {
        const Shape& s = shapes[i];
        bounds_.Extend(s.bounds());
        RTCGeometry g;
        if (s.kind == Shape::Kind::kMesh) {
            auto& info = impl_->triangles[i];
            info.resize(s.mesh.triangle_count());
            for (uint32_t t = 0; t < info.size(); ++t) {
                Vec3 p0, p1, p2;
                TriangleVertices(s, t, p0, p1, p2);
                info[t].n = Normalize(Cross(p1 - p0, p2 - p0));
                info[t].error = TriangleError(p0, p1, p2).x;
            }
            g = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
            // Shared buffers: Embree reads our arrays in place (it needs 16 bytes of
            // slack after the last vertex for SSE loads, which Vec3's vector padding
            // cannot promise, so vertices are copied into an Embree-owned buffer
            // instead).
            auto* v = static_cast<float*>(
                rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                        3 * sizeof(float), s.mesh.positions.size()));
            std::memcpy(v, s.mesh.positions.data(),
                        s.mesh.positions.size() * sizeof(Vec3));
            auto* idx = static_cast<uint32_t*>(
                rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                        3 * sizeof(uint32_t), s.mesh.triangle_count()));
            std::memcpy(idx, s.mesh.indices.data(),
                        s.mesh.indices.size() * sizeof(uint32_t));
        } else {
            impl_->spheres.push_back({s.center, s.radius});
            g = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_USER);
            rtcSetGeometryUserPrimitiveCount(g, 1);
            rtcSetGeometryUserData(g, &impl_->spheres.back());
            rtcSetGeometryBoundsFunction(g, SphereBounds, nullptr);
            rtcSetGeometryIntersectFunction(g, SphereIntersect);
            rtcSetGeometryOccludedFunction(g, SphereOccluded);
        }
        rtcCommitGeometry(g);
        rtcAttachGeometryByID(impl_->scene, g, unsigned(i));
        rtcReleaseGeometry(g);
        ThrowOnEmbreeError(impl_->device, "geometry set-up");
    }
    rtcCommitScene(impl_->scene);
    ThrowOnEmbreeError(impl_->device, "BVH build");
}

Accel::~Accel() {
    if (impl_->scene) rtcReleaseScene(impl_->scene);
    if (impl_->device) rtcReleaseDevice(impl_->device);
}

SurfaceHit Accel::Intersect(const Ray& ray) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRayHit rh;
    rh.ray.org_x = ray.o.x;
    rh.ray.org_y = ray.o.y;
    rh.ray.org_z = ray.o.z;
    rh.ray.dir_x = ray.d.x;
    rh.ray.dir_y = ray.d.y;
    rh.ray.dir_z = ray.d.z;
    rh.ray.tnear = ray.tmin;
    rh.ray.tfar = ray.tmax;
    rh.ray.time = 0;
    rh.ray.mask = 0xFFFFFFFFu;
    rh.ray.id = 0;
    rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(impl_->scene, &ctx, &rh);

    SurfaceHit hit;
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return hit;
    hit.t = rh.ray.tfar;
    hit.shape = int(rh.hit.geomID);
    hit.prim = rh.hit.primID;
    const Shape& s = shapes_[size_t(hit.shape)];
    if (s.kind == Shape::Kind::kMesh) {
        // Reconstruct the point from barycentrics: its error bound is then known.
        Vec3 p0, p1, p2;
        TriangleVertices(s, hit.prim, p0, p1, p2);
        const float b1 = rh.hit.u, b2 = rh.hit.v, b0 = 1 - b1 - b2;
        hit.p = p0 * b0 + p1 * b1 + p2 * b2;
        const Impl::TriangleInfo& info = impl_->triangles[size_t(hit.shape)][hit.prim];
        hit.p_error = Vec3(info.error);
        hit.ng = info.n;
        const uint32_t* idx = &s.mesh.indices[3 * size_t(hit.prim)];
        if (s.mesh.has_normals()) {
            // Mitsuba 3 interpolates the vertex normals and normalises the result.
            const Vec3 n = s.mesh.normals[idx[0]] * b0 + s.mesh.normals[idx[1]] * b1 +
                           s.mesh.normals[idx[2]] * b2;
            const float len = Length(n);
            hit.ns = len > 0 ? n / len : info.n;
        } else {
            hit.ns = info.n;
        }
        if (s.mesh.has_uvs())
            hit.uv = s.mesh.uvs[idx[0]] * b0 + s.mesh.uvs[idx[1]] * b1 +
                     s.mesh.uvs[idx[2]] * b2;
    } else {
        // Reproject onto the sphere; the remaining error is a few ulps of |p|.
        const Vec3 n = Normalize(Vec3(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z));
        hit.p = s.center + n * s.radius;
        hit.p_error = SphereError(s.center, s.radius);
        hit.ng = s.flip_normals ? -n : n;
        hit.ns = hit.ng;
    }
    return hit;
}

bool Accel::Occluded(const Ray& ray) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRay r;
    r.org_x = ray.o.x;
    r.org_y = ray.o.y;
    r.org_z = ray.o.z;
    r.dir_x = ray.d.x;
    r.dir_y = ray.d.y;
    r.dir_z = ray.d.z;
    r.tnear = ray.tmin;
    r.tfar = ray.tmax;
    r.time = 0;
    r.mask = 0xFFFFFFFFu;
    r.id = 0;
    r.flags = 0;
    rtcOccluded1(impl_->scene, &ctx, &r);
    return r.tfar < 0;
}

}  // namespace lumenfarm
