#include <catch2/catch.hpp>
#include <cmath>
#include <string>

#include "core/camera.h"
#include "core/film.h"
#include "core/integrator.h"
#include "core/scene.h"

using namespace lumenfarm;

namespace {
CameraDesc LookDownMinusZ(float fov, FovAxis axis) {
    CameraDesc d;
    d.eye = {0, 1, 6.8f};
    d.target = {0, 1, 5.8f};
    d.up = {0, 1, 0};
    d.fov_degrees = fov;
    d.fov_axis = axis;
    return d;
}
float DegreesBetween(const Vec3& a, const Vec3& b) {
    return std::acos(std::clamp(Dot(Normalize(a), Normalize(b)), -1.0f, 1.0f)) * 180 /
           kPi;
}
}  // namespace

TEST_CASE("the fov spans its axis at any resolution including non-square ones",
          "[camera]") {
    for (auto [w, h] : {std::pair{160, 120}, std::pair{1920, 1080}, std::pair{37, 91}}) {
        const Camera cx(LookDownMinusZ(45, FovAxis::kX), w, h);
        // Left and right image edges through the vertical centre line are 45 degrees
        // apart.
        const Vec3 l = cx.GenerateRay(0, h / 2.0f).d,
                   r = cx.GenerateRay(float(w), h / 2.0f).d;
        CHECK(DegreesBetween(l, r) == Approx(45).epsilon(1e-4));
        const Camera cy(LookDownMinusZ(30, FovAxis::kY), w, h);
        const Vec3 t = cy.GenerateRay(w / 2.0f, 0).d,
                   b = cy.GenerateRay(w / 2.0f, float(h)).d;
        CHECK(DegreesBetween(t, b) == Approx(30).epsilon(1e-4));
        // Square pixels: the other axis follows the aspect ratio.
        CHECK(cx.tan_x() / cx.tan_y() == Approx(float(w) / float(h)).epsilon(1e-5));
    }
}

TEST_CASE("image orientation: x grows to the right and y grows downwards", "[camera]") {
    // Looking down -z with +y up, the image's right is +x (Mitsuba's camera has +x to the
    // left in its local frame, which is the same world direction for this look-at).
    const Camera c(LookDownMinusZ(45, FovAxis::kX), 160, 120);
    const Vec3 centre = c.GenerateRay(80, 60).d;
    CHECK(centre.z == Approx(-1).margin(1e-6));
    CHECK(c.GenerateRay(159, 60).d.x > 0.3f);
    CHECK(c.GenerateRay(80, 0).d.y > 0.2f);
}

TEST_CASE("WorldToRaster inverts GenerateRay", "[camera]") {
    const Camera c(LookDownMinusZ(50, FovAxis::kSmaller), 300, 200);
    for (float x : {0.5f, 17.25f, 150.0f, 299.5f})
        for (float y : {0.5f, 99.0f, 199.5f}) {
            const Ray r = c.GenerateRay(x, y);
            const auto px = c.WorldToRaster(r.o + r.d * 3.0f);
            REQUIRE(px);
            CHECK(px->first == Approx(x).margin(1e-3));
            CHECK(px->second == Approx(y).margin(1e-3));
        }
    CHECK_FALSE(c.WorldToRaster(Vec3(0, 1, 10)));  // behind the camera
}

TEST_CASE("camera rays span the clipping planes' depths", "[camera][clip]") {
    CameraDesc d = LookDownMinusZ(60, FovAxis::kX);
    d.near_clip = 0.5f;
    d.far_clip = 20;
    const Camera c(d, 64, 48);
    for (float x : {0.0f, 13.5f, 32.0f, 64.0f})
        for (float y : {0.0f, 24.0f, 47.5f}) {
            const Ray r = c.GenerateRay(x, y);
            // Depth along the view axis (-z here) at tmin and tmax: Mitsuba 3's
            // mint = near / d.z, maxt = far / d.z.
            CHECK(Dot(r.d * r.tmin, c.direction()) == Approx(0.5).epsilon(1e-6));
            CHECK(Dot(r.d * r.tmax, c.direction()) == Approx(20).epsilon(1e-6));
        }
    // Light tracing sees a point only between the planes (Mitsuba 3's sample_direction).
    CHECK_FALSE(c.WorldToRaster(Vec3(0, 1, 6.8f - 0.4f)));
    CHECK(c.WorldToRaster(Vec3(0, 1, 6.8f - 0.6f)));
    CHECK(c.WorldToRaster(Vec3(0, 1, 6.8f - 19.9f)));
    CHECK_FALSE(c.WorldToRaster(Vec3(0, 1, 6.8f - 20.1f)));
    // The defaults are Mitsuba 3's.
    CHECK(CameraDesc{}.near_clip == 1e-2f);
    CHECK(CameraDesc{}.far_clip == 1e4f);
}

namespace {
// A red-only reflector 0.5 in front of the camera covering the central pixels and a
// green-only wall at depth 5 behind it filling the view, both lit by one point light in
// front of them (just above the reflector and off the axis, so that most light paths
// reach it and its shadow misses the wall; light tracing reaches the camera from both:
// BPT's and VCM's t = 1 connections). Paths of at most 2 segments: red comes only from
// the reflector, green only from the wall.
std::string ClipScene(const std::string& clip_keys) {
    return R"({"camera": {"type": "perspective", "eye": [0,0,0], "target": [0,0,-1],
        "up": [0,1,0], "fov": 40, "width": 8, "height": 8)" +
           clip_keys + R"(},
      "materials": {"Green": {"type": "diffuse", "reflectance": [0,1,0]},
                    "Red": {"type": "diffuse", "reflectance": [1,0,0]}},
      "lights": [{"type": "point", "position": [0.1,0,-0.45], "intensity": [1,1,1]}],
      "shapes": [
        {"type": "rectangle", "material": "Red",
         "transform": [0.05,0,0,0, 0,0.05,0,0, 0,0,1,-0.5, 0,0,0,1]},
        {"type": "rectangle", "material": "Green",
         "transform": [3,0,0,0, 0,3,0,0, 0,0,1,-5, 0,0,0,1]}]})";
}
// Channel c of the 2 x 2 pixels from (x, y) summed over iterations.
double PixelSum(const Scene& scene, Algorithm a, int x, int y, int c) {
    RenderSettings s;
    s.algorithm = a;
    s.max_depth = 2;
    s.seed = 3;
    RenderContext ctx(scene, s);
    auto integ = MakeIntegrator(ctx);
    tbb::task_arena arena(2);
    double sum = 0;
    for (int i = 0; i < 16; ++i) {
        Film f(ctx.settings.width, ctx.settings.height);
        integ->RunIteration(uint64_t(i), f, arena);
        for (int py = y; py < y + 2; ++py)
            for (int px = x; px < x + 2; ++px)
                sum += f.sums()[3 * size_t(py * f.width() + px) + size_t(c)];
    }
    return sum;
}
}  // namespace

TEST_CASE("geometry before the near plane and beyond the far plane is not seen",
          "[camera][clip][pt][bpt][vcm]") {
    const Scene plain = ParseScene(ClipScene(""), "clip.json");
    const Scene near = ParseScene(ClipScene(R"(, "near_clip": 1)"), "clip-near.json");
    const Scene far =
        ParseScene(ClipScene(R"(, "near_clip": 0.01, "far_clip": 3)"), "clip-far.json");
    for (Algorithm a : {Algorithm::kPT, Algorithm::kBPT, Algorithm::kVCM}) {
        INFO(AlgorithmName(a));
        constexpr int R = 0, G = 1;
        // Without clipping: the reflector in the centre, the wall around it.
        CHECK(PixelSum(plain, a, 3, 3, R) > 0);
        CHECK(PixelSum(plain, a, 3, 3, G) == 0);
        CHECK(PixelSum(plain, a, 0, 0, G) > 0);
        // near_clip 1: the reflector (depth 0.5) disappears, neither hit by camera rays
        // nor connected to the camera by light tracing; the wall shows through.
        CHECK(PixelSum(near, a, 3, 3, R) == 0);
        CHECK(PixelSum(near, a, 3, 3, G) > 0);
        CHECK(PixelSum(near, a, 0, 0, G) > 0);
        // far_clip 3: the wall (depth 5) disappears, the reflector stays.
        CHECK(PixelSum(far, a, 3, 3, R) > 0);
        CHECK(PixelSum(far, a, 0, 0, G) == 0);
        CHECK(PixelSum(far, a, 3, 3, G) == 0);
    }
}

TEST_CASE("near_clip and far_clip are validated", "[camera][clip][loader]") {
    for (const char* keys :
         {R"(, "near_clip": 0)", R"(, "near_clip": -1)",
          R"(, "near_clip": 2, "far_clip": 1)", R"(, "far_clip": 0.001)",
          R"(, "near_clip": 1, "far_clip": 1)", R"(, "far_clip": 1e39)",
          R"(, "near_clip": "1")"}) {
        INFO(keys);
        CHECK_THROWS_AS(ParseScene(ClipScene(keys), "bad.json"), SceneError);
    }
    const Scene s =
        ParseScene(ClipScene(R"(, "near_clip": 0.25, "far_clip": 7)"), "ok.json");
    CHECK(s.camera.near_clip == 0.25f);
    CHECK(s.camera.far_clip == 7.0f);
}
