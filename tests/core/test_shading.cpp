// Mesh attributes as Mitsuba 3 reads them (texture coordinates, shading normals, usemtl
// groups), the pixel filter, and the integrators' agreement where shading normals and the
// tent filter make light tracing and merging need their corrections.
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include "core/camera.h"
#include "core/image_io.h"
#include "core/scene.h"
#include "render_test_util.h"

using namespace lumenfarm;
using namespace lumenfarm::test;
namespace fs = std::filesystem;

namespace {

// A scratch folder for files a test writes, removed at the end.
struct TempDir {
    fs::path path;
    TempDir() {
        path = fs::temp_directory_path() /
               ("lumenfarm_shading_" + std::to_string(::getpid()) + "_" +
                std::to_string(reinterpret_cast<uintptr_t>(this)));
        fs::create_directories(path);
    }
    ~TempDir() {
        std::error_code ec;
        fs::remove_all(path, ec);
    }
    std::string Write(const std::string& name, const std::string& text) const {
        std::ofstream(path / name) << text;
        return (path / name).string();
    }
};

Vec3 Unit(const Vec3& v) { return v / Length(v); }

// A UV sphere of few facets (flat faces far from the interpolated normals), no `vn`.
std::string LowPolySphereOBJ(const Vec3& c, float r, int stacks, int slices) {
    std::string s;
    char buf[128];
    std::snprintf(buf, sizeof(buf), "v %.9g %.9g %.9g\n", c.x, c.y + r, c.z);
    s += buf;
    for (int i = 1; i < stacks; ++i)
        for (int j = 0; j < slices; ++j) {
            const double th = kPi * i / stacks, ph = 2 * kPi * j / slices;
            std::snprintf(buf, sizeof(buf), "v %.9g %.9g %.9g\n",
                          c.x + r * std::sin(th) * std::cos(ph), c.y + r * std::cos(th),
                          c.z + r * std::sin(th) * std::sin(ph));
            s += buf;
        }
    std::snprintf(buf, sizeof(buf), "v %.9g %.9g %.9g\n", c.x, c.y - r, c.z);
    s += buf;
    auto ring = [&](int i, int j) { return 2 + (i - 1) * slices + (j % slices); };
    const int bottom = 2 + (stacks - 1) * slices;
    for (int j = 0; j < slices; ++j) {
        s += "f 1 " + std::to_string(ring(1, j + 1)) + " " + std::to_string(ring(1, j)) +
             "\n";
        for (int i = 1; i + 1 < stacks; ++i)
            s += "f " + std::to_string(ring(i, j)) + " " +
                 std::to_string(ring(i, j + 1)) + " " +
                 std::to_string(ring(i + 1, j + 1)) + " " +
                 std::to_string(ring(i + 1, j)) + "\n";
        s += "f " + std::to_string(bottom) + " " + std::to_string(ring(stacks - 1, j)) +
             " " + std::to_string(ring(stacks - 1, j + 1)) + "\n";
    }
    return s;
}

RenderSettings ShadingSettings(Algorithm a, int W, int H) {
    RenderSettings s;
    s.algorithm = a;
    s.width = W;
    s.height = H;
    s.seed = 77;
    s.max_depth = 12;
    s.radius = 0.01f;
    return s;
}

}  // namespace

TEST_CASE("OBJ texture coordinates and normals are read as Mitsuba 3 reads them",
          "[obj]") {
    TempDir dir;
    SECTION(
        "vt becomes (u, 1 - v); vn is normalised; each (v, vt, vn) triple is one "
        "vertex") {
        const std::string f = dir.Write("a.obj",
                                        "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
                                        "vt 0.1 0.2\nvt 0.3 0.4\nvt 0.5 0.6\n"
                                        "vn 0 0 2\nvn 0 1 1\n"
                                        "f 1/1/1 2/2/1 3/3/2\nf 1/1/1 3/3/2 2/3/1\n");
        const OBJMesh m = LoadOBJ(f);
        // Corners (1,1,1) (2,2,1) (3,3,2) (2,3,1): four distinct triples.
        REQUIRE(m.mesh.positions.size() == 4);
        REQUIRE(m.mesh.uvs.size() == 4);
        REQUIRE(m.mesh.normals.size() == 4);
        CHECK(m.mesh.uvs[0].x == Approx(0.1f));
        CHECK(m.mesh.uvs[0].y == Approx(0.8f));
        CHECK(m.mesh.uvs[3].y == Approx(0.4f));
        CHECK(m.mesh.normals[0].z == Approx(1.0f));
        CHECK(m.mesh.normals[2].y == Approx(std::sqrt(0.5f)));
        CHECK(m.mesh.indices == std::vector<uint32_t>{0, 1, 2, 0, 2, 3});
        // Face normals asked for: the file's normals are dropped.
        CHECK(LoadOBJ(f, true).mesh.normals.empty());
    }
    SECTION("without vn, angle-weighted vertex normals") {
        // Mitsuba 3.9.1's vertex_normals_buffer() for this file equals the angle-weighted
        // normals to 6e-8 (area- or unit-weighted ones differ by 0.17).
        const std::string f = dir.Write("b.obj",
                                        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 2 1 0.3\n"
                                        "f 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 5 3\n");
        const OBJMesh m = LoadOBJ(f);
        REQUIRE(m.mesh.normals.size() == 5);
        const Vec3 n0 = m.mesh.normals[0];
        CHECK(n0.x == Approx(1 / std::sqrt(3.0f)));
        CHECK(n0.y == Approx(1 / std::sqrt(3.0f)));
        CHECK(n0.z == Approx(1 / std::sqrt(3.0f)));
        // Vertex 2 = (1, 0, 0): 45 degrees in faces with normals +z and +y, and the
        // corner of the last face, whose edges (1, 1, 0.3) and (-1, 1, 0) meet at 90
        // degrees.
        const Vec3 n4 = Unit(Cross(Vec3(1, 1, 0.3f), Vec3(-1, 1, 0)));
        const Vec3 expected =
            Unit(Vec3(0, 0, 1) * (kPi / 4) + Vec3(0, 1, 0) * (kPi / 4) + n4 * (kPi / 2));
        const Vec3 n1 = m.mesh.normals[1];
        CHECK(n1.x == Approx(expected.x).margin(1e-6));
        CHECK(n1.y == Approx(expected.y).margin(1e-6));
        CHECK(n1.z == Approx(expected.z).margin(1e-6));
    }
    SECTION("bad files are refused with the line") {
        auto fails_with = [&](const std::string& text, const std::string& what) {
            const std::string f = dir.Write("bad.obj", text);
            try {
                LoadOBJ(f);
                FAIL("accepted: " << text);
            } catch (const SceneError& e) {
                INFO(e.what());
                CHECK(std::string(e.what()).find(what) != std::string::npos);
            }
        };
        fails_with("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/2 2/1 3/1\n",
                   "bad.obj:5: texture coordinate index 2");
        fails_with("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 0\n",
                   "bad.obj:4: zero-length normal");
        fails_with("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf 1 2 3\n",
                   "some faces have texture coordinates and some do not");
        fails_with("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n",
                   "bad.obj:4: bad face index 'x'");
    }
}

TEST_CASE("an obj material_map gives each usemtl group its material", "[obj][scene]") {
    TempDir dir;
    dir.Write(
        "two.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
        "usemtl red\nf 1 2 3\nusemtl blue\nf 1 3 4\nf 1 4 2\nusemtl red\nf 2 4 3\n");
    auto scene_with = [&](const std::string& shape) {
        return R"({"camera": {"type": "perspective", "eye": [0,0,5], "target": [0,0,0],
            "up": [0,1,0], "fov": 40, "width": 8, "height": 6},
          "materials": {"R": {"type": "diffuse", "reflectance": [0.5,0,0]},
                        "B": {"type": "diffuse", "reflectance": [0,0,0.5]}},
          "shapes": [)" +
               shape + R"(],
          "lights": [{"type": "point", "position": [0,0,3], "intensity": [1,1,1]}]})";
    };
    const std::string origin = (dir.path / "s.json").string();
    const Scene s = ParseScene(
        scene_with(
            R"({"type": "obj", "file": "two.obj", "material_map": {"red": "R", "blue": "B"}})"),
        origin);
    REQUIRE(s.shapes.size() == 2);
    CHECK(s.material_names[size_t(s.shapes[0].material)] == "R");
    CHECK(s.shapes[0].mesh.triangle_count() == 2);
    CHECK(s.material_names[size_t(s.shapes[1].material)] == "B");
    CHECK(s.shapes[1].mesh.triangle_count() == 2);
    CHECK(s.shapes[1].mesh.positions.size() == 4);  // compacted: the vertices it uses

    auto fails_with = [&](const std::string& shape, const std::string& what) {
        try {
            ParseScene(scene_with(shape), origin);
            FAIL("accepted: " << shape);
        } catch (const SceneError& e) {
            INFO(e.what());
            CHECK(std::string(e.what()).find(what) != std::string::npos);
        }
    };
    fails_with(R"({"type": "obj", "file": "two.obj", "material_map": {"red": "R"}})",
               "usemtl group 'blue' of the OBJ file has no entry");
    fails_with(
        R"({"type": "obj", "file": "two.obj", "material_map": {"red": "R", "blue": "B", "green": "R"}})",
        "shapes[0].material_map.green: the OBJ file has no usemtl group 'green'");
    fails_with(
        R"({"type": "obj", "file": "two.obj", "material_map": {"red": "R", "blue": "X"}})",
        "shapes[0].material_map.blue: no material named 'X'");
    fails_with(
        R"({"type": "obj", "file": "two.obj", "material": "R", "material_map": {"red": "R"}})",
        "either material or material_map");
}

TEST_CASE("the pixel filters sample their own densities, restricted to the image",
          "[camera]") {
    for (PixelFilter f : {PixelFilter::kBox, PixelFilter::kTent}) {
        for (int n : {1, 2, 7}) {
            for (int i = 0; i < n; ++i) {
                // The density integrates to one over the image.
                const int steps = 20000;
                double integral = 0;
                for (int s = 0; s < steps; ++s) {
                    const float x = float(n) * (float(s) + 0.5f) / steps;
                    integral += FilterPdf(f, i, n, x) * double(n) / steps;
                }
                INFO("filter " << int(f) << " pixel " << i << " of " << n);
                CHECK(integral == Approx(1.0).epsilon(1e-3));
                // Stratified samples: their histogram matches the density, and the pdf
                // they report is FilterPdf at the sample.
                const int bins = 8, samples = 40000;
                const float lo = std::max(0.0f, float(i) + 0.5f - FilterRadius(f));
                const float hi = std::min(float(n), float(i) + 0.5f + FilterRadius(f));
                std::vector<double> hist(bins, 0);
                for (int s = 0; s < samples; ++s) {
                    float pdf;
                    const float x =
                        SampleFilter(f, i, n, (float(s) + 0.5f) / samples, pdf);
                    REQUIRE(x >= lo);
                    REQUIRE(x <= hi);
                    if (s % 97 == 0)
                        CHECK(pdf == Approx(FilterPdf(f, i, n, x)).margin(1e-4));
                    hist[std::min(bins - 1, int((x - lo) / (hi - lo) * bins))] +=
                        1.0 / samples;
                }
                for (int b = 0; b < bins; ++b) {
                    double expected = 0;
                    for (int s = 0; s < 1000; ++s) {
                        const float x =
                            lo + (hi - lo) * (float(b) + (float(s) + 0.5f) / 1000) / bins;
                        expected += FilterPdf(f, i, n, x) * (hi - lo) / bins / 1000;
                    }
                    CHECK(hist[size_t(b)] == Approx(expected).margin(2e-3));
                }
            }
        }
    }
}

TEST_CASE("with shading normals and the tent filter, PT, LT, BPT, BPM and VCM agree",
          "[vcm][agreement][shading]") {
    // A closed box lit by a ceiling rectangle, with two coarse spheres (12 x 6 facets)
    // shaded with interpolated normals, one diffuse, one a GGX conductor, on a floor
    // plate whose shading normal leans 35 degrees. Shading and geometric normals differ
    // that much, so without Veach's correction on light paths (and the irradiance
    // correction when merging) LT, BPT and BPM would disagree with PT.
    TempDir dir;
    dir.Write("ball.obj", LowPolySphereOBJ(Vec3(-0.45f, -0.55f, 0.1f), 0.42f, 6, 12));
    dir.Write("ball2.obj", LowPolySphereOBJ(Vec3(0.45f, -0.5f, -0.2f), 0.45f, 6, 12));
    // A floor plate whose normals all lean 35 degrees away from its geometric normal.
    dir.Write(
        "plate.obj",
        "v -0.95 -0.97 -0.95\nv 0.95 -0.97 -0.95\nv 0.95 -0.97 0.9\nv -0.95 -0.97 0.9\n"
        "vn 0.7 1 0.2\nf 1//1 4//1 3//1 2//1\n");
    const std::string text = R"({"camera": {"type": "perspective", "eye": [0,0,0.9],
        "target": [0,0,0], "up": [0,1,0], "fov": 60, "width": 48, "height": 36, "filter": "tent"},
      "materials": {"White": {"type": "diffuse", "reflectance": [0.7,0.7,0.7], "twosided": true},
                    "Red": {"type": "diffuse", "reflectance": [0.7,0.2,0.2]},
                    "Gold": {"type": "roughconductor", "distribution": "ggx", "alpha": 0.3,
                             "eta": [0.2,0.4,1.4], "k": [3.6,2.4,1.8]},
                    "Black": {"type": "diffuse", "reflectance": [0,0,0]}},
      "shapes": [
        {"type": "cube", "material": "White"},
        {"type": "obj", "file": "plate.obj", "material": "White"},
        {"type": "obj", "file": "ball.obj", "material": "Red"},
        {"type": "obj", "file": "ball2.obj", "material": "Gold"},
        {"type": "rectangle", "transform": [0.3,0,0,0, 0,0,-1,0.999, 0,0.3,0,0, 0,0,0,1],
         "material": "Black", "emitter": {"type": "area", "radiance": [12,12,12]}}]})";
    const Scene scene = ParseScene(text, (dir.path / "s.json").string());
    REQUIRE(scene.shapes[2].mesh.has_normals());
    const int W = 48, H = 36, iterations = 160;
    // Regions: the lower quadrants hold the spheres (where shading normals matter).
    const Region regions[] = {{"lower left (red sphere)", 0, H / 2, W / 2, H},
                              {"lower right (gold sphere)", W / 2, H / 2, W, H},
                              {"upper half", 0, 0, W, H / 2},
                              {"whole image", 0, 0, W, H}};
    auto run = [&](Algorithm a) {
        return RegionMeans(scene, ShadingSettings(a, W, H), iterations, regions,
                           std::size(regions));
    };
    const auto pt = run(Algorithm::kPT);
    for (Algorithm a :
         {Algorithm::kLT, Algorithm::kBPT, Algorithm::kBPM, Algorithm::kVCM}) {
        const auto e = run(a);
        for (size_t i = 0; i < e.size(); ++i) {
            const double se =
                std::sqrt(e[i].stderr_ * e[i].stderr_ + pt[i].stderr_ * pt[i].stderr_);
            INFO(AlgorithmName(a)
                 << " " << regions[i / 3].name << " channel " << i % 3 << ": "
                 << e[i].mean << " vs pt " << pt[i].mean << " (se " << se << ")");
            CHECK(std::fabs(e[i].mean - pt[i].mean) <= 5 * se);
            // The error bars are tight enough to see a 10% bias (dropping the corrections
            // shifts BPT, BPM and VCM by 2-4%, 5 to 15 standard errors). Pure merging is
            // the exception: its irradiance correction |wl.ns| / |wl.ng| is large for
            // photons grazing the leaning plate, so BPM is checked for agreement only.
            if (a != Algorithm::kBPM) CHECK(5 * se < 0.1 * pt[i].mean + 1e-6);
        }
    }
}

TEST_CASE("textured and masked materials: PT, BPT and VCM agree",
          "[vcm][agreement][texture]") {
    // A closed box whose floor plate has a colour checker texture and in which a card
    // with an opacity gradient (opaque at the top, clear at the bottom) hangs between the
    // camera and the back wall. Light vertices must look the texture up at their own uv.
    TempDir dir;
    ImageRGB checker;
    checker.width = 4;
    checker.height = 4;
    for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 4; ++x) {
            const bool on = (x + y) % 2 == 0;
            checker.rgb.insert(checker.rgb.end(),
                               {on ? 0.9f : 0.1f, 0.5f, on ? 0.1f : 0.8f});
        }
    WriteEXR((dir.path / "checker.exr").string(), checker);
    ImageRGB gradient;
    gradient.width = 2;
    gradient.height = 8;
    for (int y = 0; y < 8; ++y)
        for (int x = 0; x < 2; ++x)
            gradient.rgb.insert(gradient.rgb.end(), 3, 1.0f - float(y) / 7.0f);
    WriteEXR((dir.path / "gradient.exr").string(), gradient);
    dir.Write(
        "plate.obj",
        "v -0.95 -0.97 -0.95\nv 0.95 -0.97 -0.95\nv 0.95 -0.97 0.9\nv -0.95 -0.97 0.9\n"
        "vt 0 0\nvt 3 0\nvt 3 3\nvt 0 3\nf 1/1 4/4 3/3 2/2\n");
    dir.Write("card.obj",
              "v -0.5 -0.6 -0.3\nv 0.5 -0.6 -0.3\nv 0.5 0.6 -0.3\nv -0.5 0.6 -0.3\n"
              "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3 4/4\n");
    const std::string text = R"({"camera": {"type": "perspective", "eye": [0,0,0.9],
        "target": [0,0,0], "up": [0,1,0], "fov": 60, "width": 48, "height": 36},
      "materials": {"White": {"type": "diffuse", "reflectance": [0.7,0.7,0.7], "twosided": true},
                    "Checker": {"type": "diffuse", "twosided": true,
                                "reflectance": {"type": "bitmap", "file": "checker.exr"}},
                    "Card": {"type": "roughplastic", "twosided": true, "distribution": "ggx",
                             "alpha": 0.2, "diffuse_reflectance": [0.8,0.3,0.3],
                             "opacity": {"type": "bitmap", "file": "gradient.exr"}},
                    "Black": {"type": "diffuse", "reflectance": [0,0,0]}},
      "shapes": [
        {"type": "cube", "material": "White"},
        {"type": "obj", "file": "plate.obj", "material": "Checker"},
        {"type": "obj", "file": "card.obj", "material": "Card"},
        {"type": "rectangle", "transform": [0.3,0,0,0, 0,0,-1,0.999, 0,0.3,0,0, 0,0,0,1],
         "material": "Black", "emitter": {"type": "area", "radiance": [12,12,12]}}]})";
    const Scene scene = ParseScene(text, (dir.path / "s.json").string());
    REQUIRE(scene.textures.size() == 2);
    // The material keeps the texture's maximum (it fixes the survival probability); a hit
    // gets the texel's value.
    const int checker_index = scene.shapes[1].material;
    CHECK(std::get<Diffuse>(scene.materials[size_t(checker_index)].model).reflectance.x ==
          Approx(0.9f));
    Material scratch;
    CHECK(std::get<Diffuse>(
              scene.ShadingMaterial(checker_index, Vec2(0.375f, 0.125f), scratch).model)
              .reflectance.x == Approx(0.1f));
    CHECK(scene.ShadingMaterial(scene.shapes[2].material, Vec2(0.5f, 1.0f / 16), scratch)
              .opacity == Approx(1.0f));
    const int W = 48, H = 36, iterations = 160;
    const Region regions[] = {{"floor", 0, 27, W, H},
                              {"card top", 18, 8, 30, 14},
                              {"card bottom", 18, 20, 30, 26},
                              {"whole image", 0, 0, W, H}};
    const auto pt = RegionMeans(scene, ShadingSettings(Algorithm::kPT, W, H), iterations,
                                regions, std::size(regions));
    for (Algorithm a : {Algorithm::kBPT, Algorithm::kVCM}) {
        const auto e = RegionMeans(scene, ShadingSettings(a, W, H), iterations, regions,
                                   std::size(regions));
        for (size_t i = 0; i < e.size(); ++i) {
            const double se =
                std::sqrt(e[i].stderr_ * e[i].stderr_ + pt[i].stderr_ * pt[i].stderr_);
            INFO(AlgorithmName(a)
                 << " " << regions[i / 3].name << " channel " << i % 3 << ": "
                 << e[i].mean << " vs pt " << pt[i].mean << " (se " << se << ")");
            CHECK(std::fabs(e[i].mean - pt[i].mean) <= 5 * se);
            CHECK(5 * se < 0.1 * pt[i].mean + 1e-6);
        }
    }
    // A textured material needs texture coordinates.
    const std::string on_sphere = R"({"camera": {"type": "perspective", "eye": [0,0,5],
        "target": [0,0,0], "up": [0,1,0], "fov": 40, "width": 8, "height": 6},
      "materials": {"C": {"type": "diffuse", "reflectance": {"type": "bitmap", "file": "checker.exr"}}},
      "shapes": [{"type": "sphere", "center": [0,0,0], "radius": 1, "material": "C"}],
      "lights": [{"type": "point", "position": [0,0,3], "intensity": [1,1,1]}]})";
    try {
        ParseScene(on_sphere, (dir.path / "t.json").string());
        FAIL("a textured sphere was accepted");
    } catch (const SceneError& e) {
        CHECK(std::string(e.what()).find(
                  "is textured but shapes[0] has no texture coordinates") !=
              std::string::npos);
    }
}

TEST_CASE("a textured material's values are not kept from one scene's render to the next",
          "[pt][vcm][texture]") {
    // Two scenes alike but for the colour under a textured material's opacity, rendered
    // in the same thread: the path tracer and the light pass keep their buffers (and a
    // textured material's copy) from render to render, and must not shade the second
    // scene with the first one's copy.
    TempDir dir;
    WriteEXR((dir.path / "gradient.exr").string(),
             ImageRGB{2, 2, {1, 1, 1, 1, 1, 1, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f}});
    dir.Write("wall.obj",
              "v -0.9 -0.9 -0.5\nv 0.9 -0.9 -0.5\nv 0.9 0.9 -0.5\nv -0.9 0.9 -0.5\n"
              "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3 4/4\n");
    const auto scene_with = [&](const std::string& colour) {
        return ParseScene(R"({"camera": {"type": "perspective", "eye": [0,0,0.9],
            "target": [0,0,0], "up": [0,1,0], "fov": 60, "width": 16, "height": 12},
          "materials": {"Wall": {"type": "diffuse", "twosided": true,
                                 "reflectance": )" +
                              colour + R"(,
                                 "opacity": {"type": "bitmap", "file": "gradient.exr"}},
                        "White": {"type": "diffuse", "reflectance": [0.7,0.7,0.7],
                                  "twosided": true},
                        "Black": {"type": "diffuse", "reflectance": [0,0,0]}},
          "shapes": [
            {"type": "cube", "material": "White"},
            {"type": "obj", "file": "wall.obj", "material": "Wall"},
            {"type": "rectangle", "transform": [0.3,0,0,0, 0,0,-1,0.999, 0,0.3,0,0, 0,0,0,1],
             "material": "Black", "emitter": {"type": "area", "radiance": [12,12,12]}}]})",
                          (dir.path / "s.json").string());
    };
    const Scene red = scene_with("[0.8,0.1,0.1]"), blue = scene_with("[0.1,0.1,0.8]");
    for (Algorithm a : {Algorithm::kPT, Algorithm::kBPT}) {
        const RenderSettings st = ShadingSettings(a, 16, 12);
        // Renders the scenes one after the other in a thread of its own (whose buffers
        // start empty); the last one's film.
        const auto render_in_new_thread = [&](std::vector<const Scene*> scenes) {
            std::vector<double> sums;
            std::thread([&] {
                tbb::task_arena one(1);
                for (const Scene* scene : scenes) {
                    RenderContext ctx(*scene, st);
                    Film film(16, 12);
                    MakeIntegrator(ctx)->RunIteration(0, film, one);
                    sums = film.sums();
                }
            }).join();
            return sums;
        };
        const std::vector<double> blue_alone = render_in_new_thread({&blue});
        CHECK(render_in_new_thread({&red}) != blue_alone);
        CHECK(render_in_new_thread({&red, &blue}) == blue_alone);
    }
}
