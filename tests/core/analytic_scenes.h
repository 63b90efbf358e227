// Scenes whose rendered radiance is known exactly: each is a scene builder, the
// path-length limit it is rendered with, and the radiance every pixel must converge to
// (all channels alike). test_integrators.cpp runs each of them through every algorithm.
//
// The closed forms, all for diffuse surfaces of albedo a = 1/2:
//   - Point furnace: the inside of a sphere of radius r with a point light of intensity
//     pi r^2 at its centre. The direct irradiance is I / r^2 = pi everywhere, so one
//     bounce leaves a E / pi = a, and the interreflections (the sphere sees only itself,
//     with the same radiance everywhere) sum the series a + a^2 + ... = a / (1 - a) = 1.
//     With d path segments the series stops after d - 1 terms: 0, 1/2, 3/4 for d = 1,
//     2, 3.
//   - Emissive enclosure: a closed room whose walls all emit Le = 1 and reflect a. The
//     radiance is the same everywhere and solves L = Le + a L, so L = Le / (1 - a) = 2;
//     with d segments the series stops after d terms, 2 (1 - 2^-d): 1 for d = 1, 7/4
//     for 3. The walls are either rectangles (triangle-mesh emitters) or one sphere.
//   - Sky spheres: a sphere lit by a constant environment L_env = 0.7, seen from
//     outside. A convex body sees only the sky, so the reflected radiance is
//     a L_env = 0.35 for a diffuse sphere and R L_env = 0.56 for an ideal mirror of
//     reflectance R = 0.8.
//   - Mirror caustic (CausticText): a floor lit by a point light and by its image in a
//     mirror, paths L D E and L S D E.
// Every scene scales the camera's clipping planes with its size (Mitsuba's defaults, 1e-2
// and 1e4, times it), so that the scales 1e-3 and 1e4 test the renderer's float handling
// and not the clipping.
//
// Vertex merging (vcm, bpm) blurs the irradiance over a disk of radius r, which leaves
// these closed forms exact only where that irradiance is uniform and the disk lies on one
// smooth surface. On a sphere it does: the cap within chord length r has area exactly
// pi r^2. In the box the disk crosses the edges onto the neighbouring walls, a bias of
// order r (measured: -0.8% at r = 0.2 of the scene radius), and under the mirror the
// irradiance falls off over the disk, a bias of order (r / h)^2; each scene's radius
// keeps its bias well below the tolerances test_integrators.cpp demands.
#pragma once

#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "core/image_io.h"
#include "core/scene.h"
#include "render_test_util.h"
#include "test_files.h"

namespace lumenfarm::test {

struct AnalyticScene {
    std::string name;
    std::function<Scene()> build;
    int max_depth;    // path segments
    double expected;  // exact radiance of every pixel, every channel
    float radius;     // merge radius (of the scene radius) that keeps merging exact
};

// A diffuse sphere of radius r seen from inside, a point light of intensity pi r^2 at its
// centre.
inline std::string PointFurnaceText(double r) {
    const std::string I = Num(3.14159265358979 * r * r);
    return R"({"camera": {"type": "perspective", "eye": [0,0,0], "target": [0,0,-1],
        "up": [0,1,0], "fov": 70, "near_clip": )" +
           Num(1e-2 * r) + R"(, "far_clip": )" + Num(1e4 * r) +
           R"(, "width": 16, "height": 12},
      "materials": {"Half": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]}},
      "shapes": [{"type": "sphere", "center": [0,0,0], "radius": )" +
           Num(r) + R"(, "flip_normals": true, "material": "Half"}],
      "lights": [{"type": "point", "position": [0,0,0], "intensity": [)" +
           I + "," + I + "," + I + "]}]}";
}

// A cube of half-size s, six emissive rectangles facing inwards, seen from its centre.
inline std::string EmissiveBoxText(double s) {
    const std::string S = Num(s);
    auto rect = [&](const std::string& m) {
        return R"({"type": "rectangle", "material": "Half", "transform": [)" + m +
               R"(], "emitter": {"type": "area", "radiance": [1,1,1]}})";
    };
    return R"({"camera": {"type": "perspective", "eye": [0,0,0], "target": [0.3,0.2,-1],
        "up": [0,1,0], "fov": 100, "near_clip": )" +
           Num(1e-2 * s) + R"(, "far_clip": )" + Num(1e4 * s) +
           R"(, "width": 16, "height": 12},
      "materials": {"Half": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]}},
      "shapes": [)" +
           rect(S + ",0,0,0, 0," + S + ",0,0, 0,0," + S + ",-" + S + ", 0,0,0,1") + "," +
           rect(S + ",0,0,0, 0,-" + S + ",0,0, 0,0,-" + S + "," + S + ", 0,0,0,1") + "," +
           rect("0,0," + S + ",-" + S + ", " + S + ",0,0,0, 0," + S + ",0,0, 0,0,0,1") +
           "," +
           rect("0,0,-" + S + "," + S + ", 0," + S + ",0,0, " + S + ",0,0,0, 0,0,0,1") +
           "," + rect(S + ",0,0,0, 0,0," + S + ",-" + S + ", 0,-" + S + ",0,0, 0,0,0,1") +
           "," + rect(S + ",0,0,0, 0,0,-" + S + "," + S + ", 0," + S + ",0,0, 0,0,0,1") +
           "]}";
}

// An emissive diffuse sphere of radius r seen from inside, off its centre.
inline std::string EmissiveSphereText(double r) {
    return R"({"camera": {"type": "perspective", "eye": [)" + Num(0.2 * r) + "," +
           Num(0.1 * r) + R"(,0], "target": [0,0,-1],
        "up": [0,1,0], "fov": 70, "near_clip": )" +
           Num(1e-2 * r) + R"(, "far_clip": )" + Num(1e4 * r) +
           R"(, "width": 16, "height": 12},
      "materials": {"Half": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]}},
      "shapes": [{"type": "sphere", "center": [0,0,0], "radius": )" +
           Num(r) + R"(, "flip_normals": true, "material": "Half",
        "emitter": {"type": "area", "radiance": [1,1,1]}}]})";
}

// A unit sphere of material `material` filling a distant camera's view (the image's
// corners are 5.3 degrees off axis, inside the silhouette's asin(1 / 10) = 5.7), so that
// the view takes in much of the sphere and light paths land in it often, under a
// constant, rotated environment of radiance 0.7. The map is read at parse time; its file
// does not outlive the call.
inline Scene SkySphereScene(const std::string& material) {
    const TempDir dir("lumenfarm_sky");
    const std::string sky = dir / "flat_sky.exr";
    WriteEXR(sky, ImageRGB{8, 4, std::vector<float>(8 * 4 * 3, 0.7f)});
    // Rotation by 30 degrees about z then 50 about y, row-major.
    const std::string rotation =
        "[0.55667, -0.32139, 0.76604, 0,  0.5, 0.86603, 0, 0,"
        " -0.66341, 0.38302, 0.64279, 0,  0, 0, 0, 1]";
    return ParseScene(
        R"({"camera": {"type": "perspective", "eye": [0,0,10], "target": [0,0,0],
        "up": [0,1,0], "fov": 7.5, "width": 28, "height": 28},
      "materials": {"M": )" +
            material + R"(},
      "shapes": [{"type": "sphere", "center": [0,0,0], "radius": 1, "material": "M"}],
      "lights": [{"type": "envmap", "file": ")" +
            sky + R"(", "transform": )" + rotation + "}]}",
        dir / "sky.json");
}

// Caustic: a diffuse floor (y = 0), an ideal mirror of reflectance R = 0.8 facing it at
// height H = 2, a point light of intensity 1 at height h = 1 between them, and a camera
// at height 1.5 above the light looking straight down. With at most 3 segments the floor
// gets the light directly and once through the mirror (from the light's image at height
// 2 H - h); a camera facing a plane maps the image onto it affinely, and the box filter
// partitions the image, so the image mean is the mean over the floor's footprint, a
// rectangle [-X, X] x [-Z, Z]:
//     L = a / pi * I / (4 X Z) * (Omega(h) + R Omega(2 H - h)),
// Omega(d) = 4 atan(X Z / (d sqrt(d^2 + X^2 + Z^2))) being the solid angle of the
// rectangle seen from height d above its centre.
constexpr double kCausticFov = 60;  // degrees, along the image's x (32 x 24 pixels)
inline std::string CausticText() {
    return R"({"camera": {"type": "perspective", "eye": [0,1.5,0], "target": [0,0,0],
        "up": [0,0,-1], "fov": )" +
           Num(kCausticFov) + R"(, "width": 32, "height": 24},
      "materials": {"Half": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]},
                    "Mirror": {"type": "conductor",
                               "specular_reflectance": [0.8,0.8,0.8]}},
      "shapes": [
        {"type": "rectangle", "material": "Half",
         "transform": [10,0,0,0, 0,0,10,0, 0,-10,0,0, 0,0,0,1]},
        {"type": "rectangle", "material": "Mirror",
         "transform": [10,0,0,0, 0,0,-10,2, 0,10,0,0, 0,0,0,1]}],
      "lights": [{"type": "point", "position": [0,1,0], "intensity": [1,1,1]}]})";
}
inline double CausticRadiance() {
    const double pi = 3.14159265358979, X = 1.5 * std::tan(kCausticFov / 2 * pi / 180),
                 Z = X * 24 / 32;
    auto omega = [&](double d) {
        return 4 * std::atan(X * Z / (d * std::sqrt(d * d + X * X + Z * Z)));
    };
    return 0.5 / pi / (4 * X * Z) * (omega(1) + 0.8 * omega(3));
}

inline std::function<Scene()> FromText(std::string text) {
    return [text] { return ParseScene(text, "analytic.json"); };
}

// Every analytic scene, each with a unique name.
inline std::vector<AnalyticScene> AnalyticScenes() {
    const int kUnbounded = 1000;
    return {
        {"point furnace", FromText(PointFurnaceText(1)), kUnbounded, 1.0, 0.05f},
        {"point furnace, 1 segment", FromText(PointFurnaceText(1)), 1, 0.0, 0.05f},
        {"point furnace, 2 segments", FromText(PointFurnaceText(1)), 2, 0.5, 0.05f},
        {"point furnace, 3 segments", FromText(PointFurnaceText(1)), 3, 0.75, 0.05f},
        {"point furnace r=1e-3", FromText(PointFurnaceText(1e-3)), kUnbounded, 1.0,
         0.05f},
        {"point furnace r=1e4", FromText(PointFurnaceText(1e4)), kUnbounded, 1.0, 0.05f},
        {"emissive box", FromText(EmissiveBoxText(1)), kUnbounded, 2.0, 0.05f},
        {"emissive box, 1 segment", FromText(EmissiveBoxText(1)), 1, 1.0, 0.05f},
        {"emissive box, 3 segments", FromText(EmissiveBoxText(1)), 3, 1.75, 0.05f},
        {"emissive box s=1e-3", FromText(EmissiveBoxText(1e-3)), kUnbounded, 2.0, 0.05f},
        {"emissive box s=1e4", FromText(EmissiveBoxText(1e4)), kUnbounded, 2.0, 0.05f},
        {"emissive sphere", FromText(EmissiveSphereText(1)), kUnbounded, 2.0, 0.05f},
        {"emissive sphere r=1e-3", FromText(EmissiveSphereText(1e-3)), kUnbounded, 2.0,
         0.05f},
        {"emissive sphere r=1e4", FromText(EmissiveSphereText(1e4)), kUnbounded, 2.0,
         0.05f},
        {"diffuse sphere under a sky",
         [] {
             return SkySphereScene(
                 R"({"type": "diffuse", "reflectance": [0.5,0.5,0.5]})");
         },
         kUnbounded, 0.35, 0.02f},
        {"mirror sphere under a sky",
         [] {
             return SkySphereScene(
                 R"({"type": "conductor", "specular_reflectance": [0.8,0.8,0.8]})");
         },
         kUnbounded, 0.56, 0.02f},
        {"mirror caustic, 3 segments", FromText(CausticText()), 3, CausticRadiance(),
         0.005f},
    };
}

}  // namespace lumenfarm::test
