#include "core/accel.h"

#include <embree3/rtcore.h>

#include <algorithm>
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

// Called with N = 1 for one-ray queries and N = the packet size for rtcIntersect8 (the
// lanes to test marked in `valid`); the lanes of a packet are tested one by one.
void SphereIntersect(const RTCIntersectFunctionNArguments* args) {
    const SphereData& s = *static_cast<const SphereData*>(args->geometryUserPtr);
    const unsigned N = args->N;
    RTCRayN* ray = RTCRayHitN_RayN(args->rayhit, N);
    RTCHitN* hit = RTCRayHitN_HitN(args->rayhit, N);
    for (unsigned i = 0; i < N; ++i) {
        if (!args->valid[i]) continue;
        const float o[3] = {RTCRayN_org_x(ray, N, i), RTCRayN_org_y(ray, N, i),
                            RTCRayN_org_z(ray, N, i)};
        const float d[3] = {RTCRayN_dir_x(ray, N, i), RTCRayN_dir_y(ray, N, i),
                            RTCRayN_dir_z(ray, N, i)};
        double t0, t1;
        if (!SphereRoots(s, o, d, t0, t1)) continue;
        const float tnear = RTCRayN_tnear(ray, N, i);
        float& tfar = RTCRayN_tfar(ray, N, i);
        double t = t0;
        if (!(t > tnear && t < tfar)) {
            t = t1;
            if (!(t > tnear && t < tfar)) continue;
        }
        tfar = float(t);
        RTCHitN_Ng_x(hit, N, i) = float(o[0] + t * d[0] - s.center.x);
        RTCHitN_Ng_y(hit, N, i) = float(o[1] + t * d[1] - s.center.y);
        RTCHitN_Ng_z(hit, N, i) = float(o[2] + t * d[2] - s.center.z);
        RTCHitN_u(hit, N, i) = RTCHitN_v(hit, N, i) = 0;
        RTCHitN_primID(hit, N, i) = args->primID;
        RTCHitN_geomID(hit, N, i) = args->geomID;
        RTCHitN_instID(hit, N, i, 0) = args->context->instID[0];
    }
}

void SphereOccluded(const RTCOccludedFunctionNArguments* args) {
    const SphereData& s = *static_cast<const SphereData*>(args->geometryUserPtr);
    const unsigned N = args->N;
    for (unsigned i = 0; i < N; ++i) {
        if (!args->valid[i]) continue;
        const float o[3] = {RTCRayN_org_x(args->ray, N, i),
                            RTCRayN_org_y(args->ray, N, i),
                            RTCRayN_org_z(args->ray, N, i)};
        const float d[3] = {RTCRayN_dir_x(args->ray, N, i),
                            RTCRayN_dir_y(args->ray, N, i),
                            RTCRayN_dir_z(args->ray, N, i)};
        double t0, t1;
        if (!SphereRoots(s, o, d, t0, t1)) continue;
        const float tnear = RTCRayN_tnear(args->ray, N, i);
        float& tfar = RTCRayN_tfar(args->ray, N, i);
        if ((t0 > tnear && t0 < tfar) || (t1 > tnear && t1 < tfar))
            tfar = -kInfinity;  // Embree's convention for "occluded"
    }
}

}  // namespace

struct Accel::Impl {
    RTCDevice device = nullptr;
    RTCScene scene = nullptr;
    std::vector<SphereData> spheres;  // stable storage for user geometry
    // Per triangle of each mesh, all that MakeHit reads but the vertex normals and uvs,
    // in one cache line: its vertices (copies of the mesh's, so the reconstructed point
    // is the same), unit normal, error bound and vertex indices, computed once rather
    // than gathered from four arrays at every hit.
    struct alignas(64) TriangleInfo {
        Vec3 p0, p1, p2;
        Vec3 n;
        float error;
        uint32_t idx[3];
    };
    static_assert(sizeof(TriangleInfo) == 64);
    std::vector<std::vector<TriangleInfo>> triangles;
    // Whether the hit data outgrow the caches (kPrefetchBytes), so that prefetching them
    // pays; in a small scene they stay cached and the extra pass would only cost.
    static constexpr size_t kPrefetchBytes = size_t(2) << 20;
    bool prefetch = false;
};

Accel::Accel(const std::vector<Shape>& shapes)
    : impl_(std::make_unique<Impl>()), shapes_(shapes) {
    impl_->device = rtcNewDevice("verbose=0");
    if (!impl_->device) throw std::runtime_error("cannot create the Embree device");
    impl_->scene = rtcNewScene(impl_->device);
    // The fast triangle test, not the robust mode (see core/accel.h).
    rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_NONE);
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
                Impl::TriangleInfo& ti = info[t];
                TriangleVertices(s, t, ti.p0, ti.p1, ti.p2);
                ti.n = Normalize(Cross(ti.p1 - ti.p0, ti.p2 - ti.p0));
                ti.error = TriangleError(ti.p0, ti.p1, ti.p2).x;
                for (int k = 0; k < 3; ++k) ti.idx[k] = s.mesh.indices[3 * size_t(t) + k];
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
    size_t hit_bytes = 0;
    for (size_t i = 0; i < shapes.size(); ++i)
        hit_bytes += impl_->triangles[i].size() * sizeof(Impl::TriangleInfo) +
                     shapes[i].mesh.normals.size() * sizeof(Vec3) +
                     shapes[i].mesh.uvs.size() * sizeof(Vec2);
    impl_->prefetch = hit_bytes > Impl::kPrefetchBytes;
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

    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return SurfaceHit{};
    return MakeHit(rh.hit.geomID, rh.hit.primID, rh.hit.u, rh.hit.v,
                   Vec3(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z), rh.ray.tfar);
}

// The hits of a packet miss the cache on their triangles' records and then on their
// vertex normals and uvs; asking for all of them first lets those misses overlap
// rather than come one after another in MakeHit.
void Accel::PrefetchHits(const unsigned* geom, const unsigned* prim, int m) const {
    const Impl::TriangleInfo* info[8] = {};
    for (int k = 0; k < m; ++k) {
        if (geom[k] == RTC_INVALID_GEOMETRY_ID) continue;
        const auto& tris = impl_->triangles[geom[k]];
        if (tris.empty()) continue;  // a sphere
        info[k] = &tris[prim[k]];
        __builtin_prefetch(info[k]);
    }
    for (int k = 0; k < m; ++k) {
        if (!info[k]) continue;
        const TriangleMesh& mesh = shapes_[geom[k]].mesh;
        for (uint32_t i : info[k]->idx) {
            if (mesh.has_normals()) __builtin_prefetch(&mesh.normals[i]);
            if (mesh.has_uvs()) __builtin_prefetch(&mesh.uvs[i]);
        }
    }
}

SurfaceHit Accel::MakeHit(unsigned geom, unsigned prim, float u, float v,
                          const Vec3& ng_raw, float t) const {
    SurfaceHit hit;
    hit.t = t;
    hit.shape = int(geom);
    hit.prim = prim;
    const Shape& s = shapes_[size_t(hit.shape)];
    if (s.kind == Shape::Kind::kMesh) {
        // Reconstruct the point from barycentrics: its error bound is then known.
        const Impl::TriangleInfo& info = impl_->triangles[size_t(hit.shape)][hit.prim];
        const float b1 = u, b2 = v, b0 = 1 - b1 - b2;
        hit.p = info.p0 * b0 + info.p1 * b1 + info.p2 * b2;
        hit.p_error = Vec3(info.error);
        hit.ng = info.n;
        const uint32_t* idx = info.idx;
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
        const Vec3 n = Normalize(ng_raw);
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

namespace lumenfarm {

namespace {

void SetLane(RTCRay8& r, int k, const Ray& ray) {
    r.org_x[k] = ray.o.x;
    r.org_y[k] = ray.o.y;
    r.org_z[k] = ray.o.z;
    r.dir_x[k] = ray.d.x;
    r.dir_y[k] = ray.d.y;
    r.dir_z[k] = ray.d.z;
    r.tnear[k] = ray.tmin;
    r.tfar[k] = ray.tmax;
    r.time[k] = 0;
    r.mask[k] = 0xFFFFFFFFu;
    r.id[k] = unsigned(k);
    r.flags[k] = 0;
}

// Up to 8 rays from rays[0..m) into a packet; lanes past m are masked off.
void FillPacket(RTCRay8& r, int* valid, const Ray* rays, int m) {
    if (m == 8) {
        for (int k = 0; k < 8; ++k) {
            valid[k] = -1;
            SetLane(r, k, rays[k]);
        }
        return;
    }
    for (int k = 0; k < 8; ++k) {
        valid[k] = k < m ? -1 : 0;
        SetLane(r, k, rays[k < m ? k : 0]);
    }
}

void InitContext(RTCIntersectContext& ctx, bool coherent) {
    rtcInitIntersectContext(&ctx);
    ctx.flags = coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT
                         : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
}

}  // namespace

// In two passes: every packet is traced and its answers parked in the hits (u, v in uv,
// Embree's normal in ng) with their records prefetched, then each is made a SurfaceHit.
// By the time the second pass reads a hit's triangle, the traversal of the packets after
// it has given the prefetches time to arrive.
void Accel::Intersect(const Ray* rays, int n, SurfaceHit* hits, bool coherent) const {
    static_assert(kPacket == 8);
    RTCIntersectContext ctx;
    InitContext(ctx, coherent);
    for (int i0 = 0; i0 < n; i0 += 8) {
        const int m = std::min(8, n - i0);
        alignas(32) int valid[8];
        RTCRayHit8 rh;
        FillPacket(rh.ray, valid, rays + i0, m);
        for (int k = 0; k < 8; ++k) {
            rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
            rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
        }
        rtcIntersect8(valid, impl_->scene, &ctx, &rh);
        if (!impl_->prefetch) {
            for (int k = 0; k < m; ++k)
                hits[i0 + k] =
                    rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID
                        ? SurfaceHit{}
                        : MakeHit(rh.hit.geomID[k], rh.hit.primID[k], rh.hit.u[k],
                                  rh.hit.v[k],
                                  Vec3(rh.hit.Ng_x[k], rh.hit.Ng_y[k], rh.hit.Ng_z[k]),
                                  rh.ray.tfar[k]);
            continue;
        }
        PrefetchHits(rh.hit.geomID, rh.hit.primID, m);
        for (int k = 0; k < m; ++k) {
            SurfaceHit& h = hits[i0 + k];
            if (rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) {
                h = SurfaceHit{};
                continue;
            }
            h.shape = int(rh.hit.geomID[k]);
            h.prim = rh.hit.primID[k];
            h.t = rh.ray.tfar[k];
            h.uv = Vec2(rh.hit.u[k], rh.hit.v[k]);
            h.ng = Vec3(rh.hit.Ng_x[k], rh.hit.Ng_y[k], rh.hit.Ng_z[k]);
        }
    }
    if (!impl_->prefetch) return;
    for (int i = 0; i < n; ++i) {
        SurfaceHit& h = hits[i];
        if (h.valid()) h = MakeHit(unsigned(h.shape), h.prim, h.uv.x, h.uv.y, h.ng, h.t);
    }
}

void Accel::Occluded(const Ray* rays, int n, bool* occluded, bool coherent) const {
    RTCIntersectContext ctx;
    InitContext(ctx, coherent);
    for (int i0 = 0; i0 < n; i0 += 8) {
        const int m = std::min(8, n - i0);
        alignas(32) int valid[8];
        RTCRay8 r;
        FillPacket(r, valid, rays + i0, m);
        rtcOccluded8(valid, impl_->scene, &ctx, &r);
        for (int k = 0; k < m; ++k) occluded[i0 + k] = r.tfar[k] < 0;
    }
}

}  // namespace lumenfarm
