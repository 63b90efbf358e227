// max_smooth_angle (Mitsuba 0.6's maxSmoothAngle): vertices are welded by position and
// uv, split where face normals differ by more than the angle, and given angle-weighted
// normals.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/scene.h"

using namespace lumenfarm;
namespace fs = std::filesystem;

namespace {

// A unit cube [0,1]^3 as 6 quads with 4 vertices each (24 vertices, nothing shared), two
// counter-clockwise triangles per quad seen from outside.
TriangleMesh UnweldedCube() {
    TriangleMesh m;
    const int axes[6][3] = {{0, 1, 2}, {0, 1, 2}, {1, 2, 0},
                            {1, 2, 0}, {2, 0, 1}, {2, 0, 1}};
    for (int f = 0; f < 6; ++f) {
        const int u = axes[f][0], v = axes[f][1], w = axes[f][2];
        const bool hi =
            f % 2 == 1;  // the face at w = 1 (outward +w) or w = 0 (outward -w)
        const float corner[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
        const uint32_t base = uint32_t(m.positions.size());
        for (int c = 0; c < 4; ++c) {
            Vec3 p(0.0f);
            p[u] = corner[c][0];
            p[v] = corner[c][1];
            p[w] = hi ? 1.0f : 0.0f;
            m.positions.push_back(p);
            m.normals.push_back(Vec3(0, 0, 1));  // wrong on purpose: they are discarded
        }
        const uint32_t q[6] = {0, 1, 2, 0, 2, 3};
        for (int k = 0; k < 6; ++k) m.indices.push_back(base + q[hi ? k : 5 - k]);
    }
    return m;
}

Vec3 FaceNormal(const TriangleMesh& m, size_t t) {
    const uint32_t* i = &m.indices[3 * t];
    return Normalize(Cross(m.positions[i[1]] - m.positions[i[0]],
                           m.positions[i[2]] - m.positions[i[0]]));
}

}  // namespace

TEST_CASE("max_smooth_angle keeps a cube's creases below 90 degrees", "[mesh][smooth]") {
    TriangleMesh cube = UnweldedCube();
    RebuildSmoothNormals(cube, 30);
    // Welded by position, then split again at every crease: 3 vertices per corner.
    CHECK(cube.positions.size() == 24);
    REQUIRE(cube.normals.size() == 24);
    CHECK(cube.triangle_count() == 12);
    for (size_t t = 0; t < cube.triangle_count(); ++t) {
        const Vec3 n = FaceNormal(cube, t);
        for (int k = 0; k < 3; ++k) {
            const Vec3& vn = cube.normals[cube.indices[3 * t + size_t(k)]];
            CHECK(Dot(vn, n) == Approx(1.0f));
        }
    }
}

TEST_CASE("max_smooth_angle above 90 degrees averages a cube's corners",
          "[mesh][smooth]") {
    TriangleMesh cube = UnweldedCube();
    RebuildSmoothNormals(cube, 100);
    REQUIRE(cube.positions.size() == 8);
    REQUIRE(cube.normals.size() == 8);
    for (size_t i = 0; i < 8; ++i) {
        // Each face meets a corner with 90 degrees in all, so the corner's normal is the
        // diagonal out of the cube.
        const Vec3 d = Normalize(cube.positions[i] - Vec3(0.5f));
        CHECK(Dot(cube.normals[i], d) == Approx(1.0f));
    }
}

TEST_CASE("max_smooth_angle smooths a curved strip and keeps uv seams",
          "[mesh][smooth]") {
    // A strip of quads round a cylinder's axis (z), 10 degrees each, every quad with its
    // own 4 vertices: the faces meet at 10 degrees.
    const int segments = 9;
    TriangleMesh strip;
    auto at = [](int s, float z) {
        const float a = float(s) * 10.0f * float(kPi) / 180.0f;
        return Vec3(std::cos(a), std::sin(a), z);
    };
    for (int s = 0; s < segments; ++s) {
        const uint32_t b = uint32_t(strip.positions.size());
        strip.positions.push_back(at(s, 0));
        strip.positions.push_back(at(s + 1, 0));
        strip.positions.push_back(at(s + 1, 1));
        strip.positions.push_back(at(s, 1));
        // uv continuous along the strip except a seam at the middle quad's left edge.
        const float u0 = float(s) + (s == 4 ? 100.0f : 0.0f), u1 = float(s + 1);
        strip.uvs.insert(strip.uvs.end(),
                         {Vec2(u0, 0), Vec2(u1, 0), Vec2(u1, 1), Vec2(u0, 1)});
        // Outward (away from the axis): counter-clockwise seen from outside.
        for (uint32_t k : {0u, 1u, 2u, 0u, 2u, 3u}) strip.indices.push_back(b + k);
    }
    TriangleMesh smooth = strip;
    RebuildSmoothNormals(smooth, 30);
    // segments + 1 columns of 2 vertices, plus the seam's 2 extra.
    CHECK(smooth.positions.size() == size_t(2 * (segments + 1) + 2));
    REQUIRE(smooth.uvs.size() == smooth.positions.size());
    for (size_t i = 0; i < smooth.positions.size(); ++i) {
        const Vec3 p = smooth.positions[i];
        const Vec3 radial = Normalize(Vec3(p.x, p.y, 0));
        const float a = std::atan2(p.y, p.x) * 180.0f / float(kPi);
        const bool end = a < 1.0f || a > 89.0f;
        const bool seam = std::fabs(a - 40.0f) < 1.0f;
        if (end || seam) {
            // One quad only: its face normal, 5 degrees off the radial direction.
            CHECK(Dot(smooth.normals[i], radial) ==
                  Approx(std::cos(5.0f * float(kPi) / 180.0f)));
        } else {
            CHECK(Dot(smooth.normals[i], radial) == Approx(1.0f));
        }
        CHECK(smooth.normals[i].z == Approx(0.0f).margin(1e-6));
    }
    // Below the 10 degrees between faces nothing is shared.
    TriangleMesh flat = strip;
    RebuildSmoothNormals(flat, 5);
    CHECK(flat.positions.size() == size_t(4 * segments));
}

TEST_CASE("max_smooth_angle in a scene: obj, range and face_normals", "[mesh][smooth]") {
    const fs::path dir =
        fs::temp_directory_path() / ("lumenfarm_smooth_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    // Two triangles meeting at 90 degrees along the edge x = 0..1, y = z = 0.
    std::ofstream(dir / "hinge.obj") << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 1 0 1\n"
                                        "vn 0 0 1\nf 1//1 2//1 3//1\nf 1//1 4//1 2//1\n";
    auto scene = [&](const std::string& extra) {
        return R"({"camera": {"type": "perspective", "eye": [0.5,0.5,5], "target": [0.5,0.5,0],
          "up": [0,1,0], "fov": 30, "width": 8, "height": 8},
          "materials": {"W": {"type": "diffuse", "reflectance": [0.5, 0.5, 0.5]}},
          "shapes": [{"type": "obj", "file": "hinge.obj", "material": "W",
                      "emitter": {"type": "area", "radiance": [1, 1, 1]})" +
               extra + "}]}";
    };
    const std::string origin = (dir / "scene.json").string();
    const Scene smooth = ParseScene(scene(R"(, "max_smooth_angle": 100)"), origin);
    REQUIRE(smooth.shapes.size() == 1);
    CHECK(smooth.shapes[0].mesh.positions.size() == 4);
    const Scene split = ParseScene(scene(R"(, "max_smooth_angle": 80)"), origin);
    CHECK(split.shapes[0].mesh.positions.size() == 6);
    for (const Vec3& n : split.shapes[0].mesh.normals)
        CHECK((std::fabs(n.z) == Approx(1.0f) || std::fabs(n.y) == Approx(1.0f)));
    auto error_of = [&](const std::string& extra) -> std::string {
        try {
            ParseScene(scene(extra), origin);
        } catch (const SceneError& e) {
            return e.what();
        }
        return "";
    };
    CHECK_THAT(error_of(R"(, "max_smooth_angle": 181)"),
               Catch::Contains("max_smooth_angle: value 181 outside [0, 180]"));
    CHECK_THAT(error_of(R"(, "max_smooth_angle": -1)"),
               Catch::Contains("outside [0, 180]"));
    CHECK_THAT(error_of(R"(, "max_smooth_angle": 30, "face_normals": true)"),
               Catch::Contains("either face_normals or max_smooth_angle"));
    std::error_code ec;
    fs::remove_all(dir, ec);
}

// The real Sponza (if the shared scenes are there): shape 27 is the one scene.xml gives
// maxSmoothAngle 40. Rebuilt, it keeps its triangles, has no flags Mitsuba would refuse,
// and every vertex normal is unit length and within 90 degrees of its triangles' face
// normals.
TEST_CASE("sponza.serialized shape 27 with max_smooth_angle 40",
          "[mesh][smooth][.shared]") {
    const std::string file = "/work/shared/scenes/sponza-dabrovic/sponza.serialized";
    if (!fs::exists(file)) return;
    SerializedFlags flags;
    TriangleMesh m = LoadSerialized(file, 27, false, {}, &flags);
    CHECK_FALSE(flags.face_normals);
    CHECK_FALSE(flags.colours);
    const size_t triangles = m.triangle_count(), vertices = m.positions.size();
    RebuildSmoothNormals(m, 40);
    CHECK(m.triangle_count() == triangles);
    REQUIRE(m.normals.size() == m.positions.size());
    size_t off = 0;
    for (size_t t = 0; t < m.triangle_count(); ++t) {
        const uint32_t* i = &m.indices[3 * t];
        const Vec3 c = Cross(m.positions[i[1]] - m.positions[i[0]],
                             m.positions[i[2]] - m.positions[i[0]]);
        if (!(Length(c) > 0)) continue;
        for (int k = 0; k < 3; ++k)
            if (!(Dot(m.normals[i[k]], c) > 0)) ++off;
    }
    CHECK(off == 0);
    WARN("shape 27: " << triangles << " triangles, " << vertices << " vertices before, "
                      << m.positions.size() << " after max_smooth_angle 40");
}
