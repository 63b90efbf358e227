// Self-intersection avoidance at every scene scale: rays leaving a surface never hit it
// again, and shadow rays between two points of a convex enclosure are never blocked.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <utility>
#include <vector>

#include "core/accel.h"
#include "core/rng.h"
#include "core/scene.h"

using namespace lumenfarm;

namespace {
// An inward-facing box of half-size `scale` made of rectangles, offset far from the
// origin too, so that coordinates carry large exponents.
std::vector<Shape> Box(float scale, Vec3 offset) {
    std::vector<Shape> shapes;
    for (int axis = 0; axis < 3; ++axis)
        for (float side : {-1.0f, 1.0f}) {
            Shape s;
            const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
            Vec3 c[4];
            const float sign[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
            for (int i = 0; i < 4; ++i) {
                Vec3 p;
                p[axis] = side * scale;
                p[a1] = sign[i][0] * scale;
                p[a2] = sign[i][1] * scale;
                c[i] = p + offset;
            }
            s.mesh.positions.assign(c, c + 4);
            // Winding so that the normal points into the box.
            if (side < 0)
                s.mesh.indices = {0, 1, 2, 0, 2, 3};
            else
                s.mesh.indices = {0, 2, 1, 0, 3, 2};
            s.material = 0;
            shapes.push_back(s);
        }
    return shapes;
}
}  // namespace

TEST_CASE("no self-intersections at scales 1e-3 to 1e4", "[accel]") {
    for (float scale : {1e-3f, 1.0f, 1e4f}) {
        for (Vec3 offset : {Vec3(0.0f), Vec3(3 * scale, -2 * scale, 5 * scale)}) {
            INFO("scale " << scale << " offset " << offset.x);
            const std::vector<Shape> shapes = Box(scale, offset);
            const Accel accel(shapes);
            int bad_hits = 0, blocked = 0;
            for (uint64_t k = 0; k < 4000; ++k) {
                Sampler rng(StreamKey(3, 0, StreamPurpose::kTest, k));
                // From the centre to a wall, then a bounce in a random inward direction.
                Vec3 d = Normalize(
                    Vec3(rng.Get1D() - 0.5f, rng.Get1D() - 0.5f, rng.Get1D() - 0.5f));
                Ray r{offset, d};
                const SurfaceHit h = accel.Intersect(r);
                REQUIRE(h.valid());
                Vec3 w = Normalize(
                    Vec3(rng.Get1D() - 0.5f, rng.Get1D() - 0.5f, rng.Get1D() - 0.5f));
                if (Dot(w, h.ng) < 0) w = -w;
                const SurfaceHit h2 = accel.Intersect(SpawnRay(h, w));
                // The next hit is a different wall, at least a tiny fraction of the box
                // away.
                if (!h2.valid() || h2.shape == h.shape || h2.t < 1e-4f * scale)
                    ++bad_hits;
                // Two points on the walls of a convex room always see each other.
                if (h2.valid() && accel.Occluded(SpawnRayTo(h.p, h.p_error, h.ng, h2.p,
                                                            h2.p_error, h2.ng)))
                    ++blocked;
            }
            CHECK(bad_hits == 0);
            CHECK(blocked == 0);
        }
    }
}

TEST_CASE("spheres are hit from outside and from inside", "[accel]") {
    Shape s;
    s.kind = Shape::Kind::kSphere;
    s.center = {1, 2, 3};
    s.radius = 0.5f;
    s.material = 0;
    const std::vector<Shape> shapes{s};
    const Accel accel(shapes);
    SurfaceHit h = accel.Intersect(Ray{{1, 2, 10}, {0, 0, -1}});
    REQUIRE(h.valid());
    CHECK(h.t == Approx(6.5f).epsilon(1e-6));
    CHECK(h.ng.z == Approx(1).margin(1e-6));
    // Continuing through: the far side, from the inside.
    const SurfaceHit far = accel.Intersect(SpawnRay(h, {0, 0, -1}));
    REQUIRE(far.valid());
    CHECK(far.p.z == Approx(2.5f).epsilon(1e-6));
    CHECK_FALSE(accel.Intersect(Ray{{1, 2, 10}, {0, 1, 0}}).valid());
}

TEST_CASE("batch queries answer as the one-ray queries do, in full and partial packets",
          "[accel][batch]") {
    // A box of rectangles with two spheres inside (one holding the rays' origins, so its
    // lanes are tested from inside): the packet path of both geometry kinds.
    std::vector<Shape> shapes = Box(2, Vec3(0.0f));
    for (const auto& [c, r] :
         {std::pair{Vec3(0.5f, 0.2f, -0.3f), 0.6f}, std::pair{Vec3(-1, -1, 1), 0.4f}}) {
        Shape s;
        s.kind = Shape::Kind::kSphere;
        s.center = c;
        s.radius = r;
        s.material = 0;
        shapes.push_back(s);
    }
    const Accel accel(shapes);
    for (const int n : {1, 8, 13, 64}) {
        for (const bool coherent : {true, false}) {
            std::vector<Ray> rays(static_cast<size_t>(n));
            for (int i = 0; i < n; ++i) {
                Sampler smp(StreamKey(3, uint64_t(n), StreamPurpose::kTest, uint64_t(i)));
                Ray& r = rays[size_t(i)];
                r.o = Vec3(0.5f, 0.2f, -0.3f) +
                      Vec3(smp.Get1D() - 0.5f, smp.Get1D() - 0.5f, smp.Get1D() - 0.5f);
                const float z = 1 - 2 * smp.Get1D(), phi = 6.2831853f * smp.Get1D();
                const float s = std::sqrt(std::max(0.0f, 1 - z * z));
                r.d = Vec3(s * std::cos(phi), s * std::sin(phi), z);
                if (i % 3 == 0) r.tmax = 0.7f;  // some end before anything
            }
            std::vector<SurfaceHit> hits(static_cast<size_t>(n));
            std::vector<char> occluded(static_cast<size_t>(n));
            accel.Intersect(rays.data(), n, hits.data(), coherent);
            accel.Occluded(rays.data(), n, reinterpret_cast<bool*>(occluded.data()),
                           coherent);
            int valid = 0;
            for (int i = 0; i < n; ++i) {
                const SurfaceHit one = accel.Intersect(rays[size_t(i)]);
                const SurfaceHit& h = hits[size_t(i)];
                INFO("n " << n << " ray " << i << " coherent " << coherent);
                REQUIRE(h.valid() == one.valid());
                CHECK((occluded[size_t(i)] != 0) == accel.Occluded(rays[size_t(i)]));
                CHECK((occluded[size_t(i)] != 0) == one.valid());
                if (!one.valid()) continue;
                ++valid;
                CHECK(h.shape == one.shape);
                CHECK(h.t == Approx(one.t).epsilon(1e-5));
                CHECK(h.p.x == Approx(one.p.x).margin(1e-5));
                CHECK(h.ng.z == Approx(one.ng.z).margin(1e-5));
            }
            CHECK(valid > 0);
        }
    }
}
