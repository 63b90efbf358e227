#include <catch2/catch.hpp>

#include <cmath>

#include "core/camera.h"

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
    return std::acos(std::clamp(Dot(Normalize(a), Normalize(b)), -1.0f, 1.0f)) * 180 / kPi;
}
}  // namespace

TEST_CASE("the fov spans its axis at any resolution including non-square ones", "[camera]") {
    for (auto [w, h] : {std::pair{160, 120}, std::pair{1920, 1080}, std::pair{37, 91}}) {
        const Camera cx(LookDownMinusZ(45, FovAxis::kX), w, h);
        // Left and right image edges through the vertical centre line are 45 degrees apart.
        const Vec3 l = cx.GenerateRay(0, h / 2.0f).d, r = cx.GenerateRay(float(w), h / 2.0f).d;
        CHECK(DegreesBetween(l, r) == Approx(45).epsilon(1e-4));
        const Camera cy(LookDownMinusZ(30, FovAxis::kY), w, h);
        const Vec3 t = cy.GenerateRay(w / 2.0f, 0).d, b = cy.GenerateRay(w / 2.0f, float(h)).d;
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
