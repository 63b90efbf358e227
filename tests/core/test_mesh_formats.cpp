// PLY and Mitsuba serialized meshes: each encoding, written here, loads to the same
// triangles as the equivalent OBJ; broken files are refused naming the file; a scene with
// both shape types loads and renders.
#include <unistd.h>
#include <zlib.h>

#include <bit>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/accel.h"
#include "core/scene.h"
#include "render_test_util.h"
#include "test_files.h"

using namespace lumenfarm;
namespace fs = std::filesystem;
using lumenfarm::test::ErrorOf;
using TempDir = lumenfarm::test::TempDir;

namespace {

// The test mesh: 5 vertices, a quad (0 1 2 3) and a triangle (1 4 2); fan-triangulated:
// (0 1 2) (0 2 3) (1 4 2).
const float kP[5][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0.5f}, {2, 0.5f, 0.25f}};
const float kN[5][3] = {
    {0, 0, 1}, {0, 0.6f, 0.8f}, {0.6f, 0, 0.8f}, {0, 0, 2}, {1, 1, 1}};
const float kUV[5][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}, {0.25f, 0.75f}};
const std::vector<uint32_t> kTriangles = {0, 1, 2, 0, 2, 3, 1, 4, 2};

// The same mesh as an OBJ (vt holds 1 - v: the OBJ reader flips it, PLY keeps it).
std::string ObjText() {
    std::string s;
    for (auto& p : kP)
        s +=
            "v " + test::Num(p[0]) + " " + test::Num(p[1]) + " " + test::Num(p[2]) + "\n";
    for (auto& n : kN)
        s += "vn " + test::Num(n[0]) + " " + test::Num(n[1]) + " " + test::Num(n[2]) +
             "\n";
    for (auto& t : kUV)
        s += "vt " + test::Num(t[0]) + " " + test::Num(1.0 - double(t[1])) + "\n";
    s += "f 1/1/1 2/2/2 3/3/3 4/4/4\nf 2/2/2 5/5/5 3/3/3\n";
    return s;
}

template <typename T>
void Put(std::string& out, T v, bool big) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    if (big != (std::endian::native == std::endian::big))
        for (size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
    out.append(reinterpret_cast<const char*>(b), sizeof(T));
}

// The mesh as PLY in `format`, with an ignored colour property and an ignored element.
std::string PlyText(const std::string& format, const char* uv_names = "u v") {
    const std::string un(uv_names, std::strchr(uv_names, ' '));
    const std::string vn(std::strchr(uv_names, ' ') + 1);
    std::string s =
        "ply\nformat " + format +
        " 1.0\ncomment written by the test\n"
        "element vertex 5\nproperty float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty float nx\nproperty float ny\n"
        "property float nz\nproperty float " +
        un + "\nproperty double " + vn +
        "\n"
        "element face 2\nproperty list uchar int vertex_indices\n"
        "property uint flags\n"
        "element edge 1\nproperty int vertex1\nproperty list uint uint more\n"
        "end_header\n";
    if (format == "ascii") {
        for (int i = 0; i < 5; ++i) {
            s += test::Num(kP[i][0]) + " " + test::Num(kP[i][1]) + " " +
                 test::Num(kP[i][2]) + " 255 ";
            s += test::Num(kN[i][0]) + " " + test::Num(kN[i][1]) + " " +
                 test::Num(kN[i][2]) + " " + test::Num(kUV[i][0]) + " " +
                 test::Num(kUV[i][1]) + "\n";
        }
        s += "4 0 1 2 3 7\n3 1 4 2 0\n";
        s += "0 2 5 6\n";
        return s;
    }
    const bool big = format == "binary_big_endian";
    for (int i = 0; i < 5; ++i) {
        for (float c : kP[i]) Put(s, c, big);
        Put<uint8_t>(s, 255, big);
        for (float c : kN[i]) Put(s, c, big);
        Put(s, kUV[i][0], big);
        Put(s, double(kUV[i][1]), big);
    }
    Put<uint8_t>(s, 4, big);
    for (int32_t v : {0, 1, 2, 3}) Put(s, v, big);
    Put<uint32_t>(s, 7, big);
    Put<uint8_t>(s, 3, big);
    for (int32_t v : {1, 4, 2}) Put(s, v, big);
    Put<uint32_t>(s, 0, big);
    Put<int32_t>(s, 0, big);
    Put<uint32_t>(s, 2, big);
    Put<uint32_t>(s, 5, big);
    Put<uint32_t>(s, 6, big);
    return s;
}

std::string Compress(const std::string& raw) {
    uLongf n = compressBound(uLong(raw.size()));
    std::string out(n, '\0');
    REQUIRE(compress(reinterpret_cast<Bytef*>(out.data()), &n,
                     reinterpret_cast<const Bytef*>(raw.data()),
                     uLong(raw.size())) == Z_OK);
    out.resize(n);
    return out;
}

// One shape's zlib payload. `vertices` / `triangles` override the counts (for corrupt
// files).
std::string SerializedPayload(int version, bool dbl, uint64_t vertices = 5,
                              uint64_t triangles = 3) {
    std::string raw;
    Put<uint32_t>(raw, 0x0001 | 0x0002 | 0x0008 | (dbl ? 0x2000u : 0x1000u), false);
    if (version == 4) raw += std::string("shape name") + '\0';
    Put<uint64_t>(raw, vertices, false);
    Put<uint64_t>(raw, triangles, false);
    auto reals = [&](const float* v, int n) {
        for (int i = 0; i < n; ++i)
            dbl ? Put(raw, double(v[i]), false) : Put(raw, v[i], false);
    };
    reals(&kP[0][0], 15);
    reals(&kN[0][0], 15);
    reals(&kUV[0][0], 10);
    reals(&kN[0][0], 15);  // colours: any numbers
    for (uint32_t i : kTriangles) Put(raw, i, false);
    return raw;
}

// A serialized file of the given payloads (each compressed) with its offset table.
std::string SerializedFile(int version, const std::vector<std::string>& payloads) {
    std::string s;
    std::vector<uint64_t> offsets;
    for (const std::string& p : payloads) {
        offsets.push_back(s.size());
        Put<uint16_t>(s, 0x041C, false);
        Put<uint16_t>(s, uint16_t(version), false);
        s += Compress(p);
    }
    for (uint64_t o : offsets)
        version == 3 ? Put(s, uint32_t(o), false) : Put(s, o, false);
    Put<uint32_t>(s, uint32_t(payloads.size()), false);
    return s;
}

void CheckSameMesh(const TriangleMesh& a, const TriangleMesh& b) {
    REQUIRE(a.positions.size() == b.positions.size());
    REQUIRE(a.normals.size() == b.normals.size());
    REQUIRE(a.uvs.size() == b.uvs.size());
    CHECK(a.indices == b.indices);
    for (size_t i = 0; i < a.positions.size(); ++i)
        for (int k = 0; k < 3; ++k) CHECK(a.positions[i][k] == b.positions[i][k]);
    for (size_t i = 0; i < a.normals.size(); ++i)
        for (int k = 0; k < 3; ++k)
            CHECK(a.normals[i][k] == Approx(b.normals[i][k]).margin(1e-6));
    for (size_t i = 0; i < a.uvs.size(); ++i) {
        CHECK(a.uvs[i].x == Approx(b.uvs[i].x).margin(1e-6));
        CHECK(a.uvs[i].y == Approx(b.uvs[i].y).margin(1e-6));
    }
}

}  // namespace

TEST_CASE("PLY in every encoding loads as the equivalent OBJ", "[mesh]") {
    TempDir dir;
    const TriangleMesh obj = LoadOBJ(dir.Write("m.obj", ObjText())).mesh;
    REQUIRE(obj.indices == kTriangles);
    for (const char* format : {"ascii", "binary_little_endian", "binary_big_endian"}) {
        INFO(format);
        const TriangleMesh ply = LoadPLY(dir.Write("m.ply", PlyText(format)));
        CheckSameMesh(ply, obj);
        // face_normals drops the shading normals, as in the OBJ reader.
        const TriangleMesh flat = LoadPLY(dir.Write("m.ply", PlyText(format)), true);
        CHECK(flat.normals.empty());
        CHECK(flat.indices == kTriangles);
    }
    for (const char* names : {"s t", "texture_u texture_v"}) {
        INFO(names);
        CheckSameMesh(LoadPLY(dir.Write("st.ply", PlyText("ascii", names))), obj);
    }
}

TEST_CASE("PLY without normals gets Mitsuba's vertex normals", "[mesh]") {
    TempDir dir;
    const std::string ply =
        "ply\r\nformat ascii 1.0\r\nelement vertex 3\r\nproperty float x\r\n"
        "property float y\r\nproperty float z\r\nelement face 1\r\n"
        "property list uchar uint vertex_index\r\nend_header\r\n"
        "0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n";
    const TriangleMesh m = LoadPLY(dir.Write("n.ply", ply));
    REQUIRE(m.normals.size() == 3);
    CHECK(m.normals[1].z == Approx(1.0f));
    CHECK_FALSE(m.has_uvs());
}

TEST_CASE("broken PLY files are refused naming the file", "[mesh]") {
    TempDir dir;
    const std::string good = PlyText("binary_little_endian");
    const std::string header_end = "end_header\n";
    const size_t body = good.find(header_end) + header_end.size();
    struct Case {
        std::string bytes, message;
    };
    std::string bad_index = PlyText("ascii");
    bad_index.replace(bad_index.find("3 1 4 2 0"), 9, "3 1 5 2 0");
    std::string nan = PlyText("ascii");
    nan.replace(nan.find("\n1 0 0 255") + 1, 1, "nan");
    std::string inf = PlyText("ascii");
    inf.replace(inf.find("\n1 0 0 255") + 1, 1, "1e39");
    std::string huge = good;
    huge.replace(huge.find("vertex 5"), 8, "vertex 1152921504606846976");
    std::string two_vertices = PlyText("ascii");
    two_vertices.replace(two_vertices.find("3 1 4 2 0"), 9, "2 1 4 0");
    const std::vector<Case> cases = {
        {good.substr(0, good.size() - 3), "truncated"},
        {good.substr(0, body + 30), "claims 5 records, more than the 30 bytes left"},
        {good.substr(0, body + 5 * 37 + 20),
         "element 'face' 0 (byte offset " + std::to_string(body + 5 * 37 + 17) + ")"},
        {good + "x", "1 bytes after the last element"},
        {"plx\n" + good.substr(4), "not a PLY file"},
        {good.substr(0, body - 11), "no end_header"},
        {bad_index, "element 'face' 1: vertex index 5 out of range (5 vertices)"},
        {nan, "element 'vertex' 1: property 'x' is nan"},
        {inf, "property 'x' is"},
        {huge, "claims 1152921504606846976 records"},
        {two_vertices, "at least 3 vertices"},
        {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n",
         "needs properties x, y and z"},
        {"ply\nformat ascii 2.0\nend_header\n", "unknown PLY version"},
        {"ply\nformat ascii 1.0\nelement vertex 0\nproperty quad x\nend_header\n",
         "unknown property type"},
    };
    for (size_t i = 0; i < cases.size(); ++i) {
        INFO("case " << i);
        const std::string file =
            dir.Write("bad" + std::to_string(i) + ".ply", cases[i].bytes);
        const std::string msg = ErrorOf([&] { LoadPLY(file); });
        CHECK_THAT(msg, Catch::Contains(file));
        CHECK_THAT(msg, Catch::Contains(cases[i].message));
    }
}

TEST_CASE("serialized meshes (versions 3 and 4) load as the equivalent OBJ", "[mesh]") {
    TempDir dir;
    TriangleMesh obj = LoadOBJ(dir.Write("m.obj", ObjText())).mesh;
    for (int version : {3, 4}) {
        for (bool dbl : {false, true}) {
            INFO("version " << version << " double " << dbl);
            const std::string other = SerializedPayload(version, !dbl);
            const std::string file = dir.Write(
                "m.serialized",
                SerializedFile(version, {other, SerializedPayload(version, dbl)}));
            CHECK(SerializedShapeCount(file) == 2);
            for (uint64_t index : {0, 1}) CheckSameMesh(LoadSerialized(file, index), obj);
            CHECK(LoadSerialized(file, 1, true).normals.empty());
        }
    }
}

TEST_CASE("broken serialized files are refused naming the file", "[mesh]") {
    TempDir dir;
    const std::string good = SerializedFile(4, {SerializedPayload(4, false)});
    // The stream's adler32 (its last 4 bytes, before the 12-byte table), and its header.
    std::string corrupt = good, corrupt_header = good;
    for (size_t i = good.size() - 16; i < good.size() - 12; ++i)
        corrupt[i] = char(corrupt[i] ^ 0x5a);
    corrupt_header[5] = char(corrupt_header[5] ^ 0x01);
    std::string bad_index_payload = SerializedPayload(4, false);
    bad_index_payload[bad_index_payload.size() - 4] = 9;  // the last index: 9 of 5
    std::string nan_payload = SerializedPayload(3, false);
    const float nan = std::nanf("");
    std::memcpy(&nan_payload[4 + 16 + 4], &nan, 4);  // vertex 0's y
    // The compressed stream ends early: the table still points at the right places.
    const std::string full = SerializedPayload(3, false);
    std::string short_stream;
    Put<uint16_t>(short_stream, 0x041C, false);
    Put<uint16_t>(short_stream, 3, false);
    const std::string z = Compress(full);
    short_stream += z.substr(0, z.size() / 2);
    Put<uint32_t>(short_stream, 0, false);
    Put<uint32_t>(short_stream, 1, false);
    std::string short_payload = full.substr(0, full.size() - 6);
    struct Case {
        std::string bytes;
        uint64_t index;
        std::string message;
    };
    const std::vector<Case> cases = {
        {good, 1, "shape_index 1 out of range (the file holds 1 shapes)"},
        {"xx" + good.substr(2), 0, "no 0x041C header"},
        {corrupt, 0, "corrupt zlib stream"},
        {corrupt_header, 0, "corrupt zlib stream in the flags"},
        {good.substr(0, good.size() - 5), 0, "shape table"},
        {short_stream, 0, "truncated"},
        {SerializedFile(3, {short_payload}), 0, "ends inside the indices"},
        {SerializedFile(4, {bad_index_payload}), 0,
         "triangle 2 has vertex index 9 out of range"},
        {SerializedFile(3, {nan_payload}), 0, "position of vertex 0 is nan"},
        {SerializedFile(4, {SerializedPayload(4, false, uint64_t(1) << 31)}), 0,
         "cannot fit in its"},
        {SerializedFile(4, {SerializedPayload(4, false, 5, uint64_t(1) << 61)}), 0,
         "cannot fit in its"},
    };
    for (size_t i = 0; i < cases.size(); ++i) {
        INFO("case " << i);
        const std::string file =
            dir.Write("bad" + std::to_string(i) + ".serialized", cases[i].bytes);
        const std::string msg = ErrorOf([&] { LoadSerialized(file, cases[i].index); });
        CHECK_THAT(msg, Catch::Contains(file));
        CHECK_THAT(msg, Catch::Contains(cases[i].message));
    }
}

TEST_CASE("a scene with ply and serialized shapes loads, intersects and renders",
          "[mesh]") {
    TempDir dir;
    dir.Write("m.ply", PlyText("binary_big_endian"));
    dir.Write("m.serialized", SerializedFile(3, {SerializedPayload(3, false)}));
    // The quad (0 1 2) (0 2 3) of each mesh, one moved to z = -1, facing the camera at
    // +z.
    const std::string text = R"({
      "camera": {"type": "perspective", "eye": [0.5, 0.5, 5], "target": [0.5, 0.5, 0],
                 "up": [0, 1, 0], "fov": 30, "width": 8, "height": 8},
      "materials": {"W": {"type": "diffuse", "reflectance": [0.5, 0.5, 0.5]}},
      "shapes": [
        {"type": "ply", "file": "m.ply", "material": "W", "face_normals": true},
        {"type": "serialized", "file": "m.serialized", "shape_index": 0, "material": "W",
         "flip_normals": true,
         "transform": [1,0,0,0, 0,1,0,0, 0,0,1,-1, 0,0,0,1]},
        {"type": "rectangle", "material": "W", "emitter": {"type": "area", "radiance": [1,1,1]},
         "transform": [1,0,0,0.5, 0,-1,0,0.5, 0,0,-1,10, 0,0,0,1]}
      ]})";
    const Scene scene = ParseScene(text, (dir.path / "scene.json").string());
    REQUIRE(scene.shapes.size() == 3);
    CHECK(scene.shapes[0].mesh.triangle_count() == 3);
    CHECK(scene.shapes[1].mesh.triangle_count() == 3);
    CHECK(scene.shapes[1].mesh.positions[0].z == Approx(-1.0f));
    // flip_normals: the winding is reversed and the shading normals turned round.
    CHECK(scene.shapes[1].mesh.indices[1] == 2);
    CHECK(scene.shapes[1].mesh.normals[0].z == Approx(-1.0f));

    const Accel accel(scene.shapes);
    const SurfaceHit h = accel.Intersect(Ray{{0.6f, 0.3f, 5}, {0, 0, -1}});
    REQUIRE(h.valid());
    CHECK(h.p.z == Approx(0.0f).margin(1e-5));
    CHECK(h.ng.z > 0);  // the ply's counter-clockwise quad faces +z

    RenderSettings settings;
    const test::Estimate e = test::RenderMean(scene, settings, 2);
    CHECK(std::isfinite(e.mean));
    CHECK(e.mean > 0);

    // Keys the type does not take, and a shape_index the file does not have.
    const std::string bad_key = ErrorOf([&] {
        ParseScene(
            R"({"camera": {"type": "perspective", "eye": [0,0,5], "target": [0,0,0],
          "up": [0,1,0], "fov": 30, "width": 8, "height": 8},
          "materials": {"W": {"type": "diffuse", "reflectance": [0.5, 0.5, 0.5]}},
          "shapes": [{"type": "ply", "file": "m.ply", "material": "W", "shape_index": 1}]})",
            (dir.path / "scene.json").string());
    });
    CHECK_THAT(bad_key, Catch::Contains("shapes[0].shape_index: unknown key"));
    const std::string bad_index = ErrorOf([&] {
        ParseScene(
            R"({"camera": {"type": "perspective", "eye": [0,0,5], "target": [0,0,0],
          "up": [0,1,0], "fov": 30, "width": 8, "height": 8},
          "materials": {"W": {"type": "diffuse", "reflectance": [0.5, 0.5, 0.5]}},
          "shapes": [{"type": "serialized", "file": "m.serialized", "material": "W",
                      "shape_index": 3}]})",
            (dir.path / "scene.json").string());
    });
    CHECK_THAT(bad_index, Catch::Contains("shapes[0].file"));
    CHECK_THAT(bad_index, Catch::Contains("m.serialized: shape_index 3 out of range"));
}

// The real Sponza (if the shared scenes are there): every shape of sponza.serialized
// loads.
TEST_CASE("sponza.serialized loads shape by shape", "[mesh][.shared]") {
    const std::string file = "/work/shared/scenes/sponza-dabrovic/sponza.serialized";
    if (!fs::exists(file)) return;
    const uint32_t count = SerializedShapeCount(file);
    size_t triangles = 0, vertices = 0;
    for (uint32_t i = 0; i < count; ++i) {
        const TriangleMesh m = LoadSerialized(file, i);
        triangles += m.triangle_count();
        vertices += m.positions.size();
        UNSCOPED_INFO("shape " << i << ": " << m.triangle_count() << " triangles, "
                               << m.positions.size() << " vertices, uvs " << m.has_uvs());
    }
    UNSCOPED_INFO(count << " shapes, " << triangles << " triangles, " << vertices
                        << " vertices");
    CHECK(count == 37);
    WARN(count << " shapes, " << triangles << " triangles, " << vertices << " vertices");
}

// Every truncation and many single-byte corruptions of each file either load or are
// refused with a SceneError naming the file: never a crash, a hang or another exception.
TEST_CASE("truncated and corrupted mesh files never crash the loaders", "[mesh]") {
    TempDir dir;
    struct Input {
        std::string bytes;
        bool serialized;
    };
    const std::vector<Input> inputs = {
        {PlyText("ascii"), false},
        {PlyText("binary_little_endian"), false},
        {PlyText("binary_big_endian"), false},
        {SerializedFile(3, {SerializedPayload(3, false), SerializedPayload(3, true)}),
         true},
        {SerializedFile(4, {SerializedPayload(4, true), SerializedPayload(4, false)}),
         true},
    };
    const std::string file = (dir.path / "fuzz.bin").string();
    int refused = 0, loaded = 0;
    auto attempt = [&](const Input& in, const std::string& bytes) {
        dir.Write("fuzz.bin", bytes);
        try {
            if (in.serialized) {
                LoadSerialized(file, 0);
                LoadSerialized(file, 1);
            } else {
                LoadPLY(file);
            }
            ++loaded;
        } catch (const SceneError& e) {
            ++refused;
            if (std::string(e.what()).find(file) == std::string::npos) FAIL(e.what());
        }
    };
    for (const Input& in : inputs) {
        for (size_t n = 0; n < in.bytes.size(); ++n) attempt(in, in.bytes.substr(0, n));
        for (size_t i = 0; i < in.bytes.size(); i += 3) {
            std::string bad = in.bytes;
            bad[i] = char(bad[i] ^ (1 << (i % 8)));
            attempt(in, bad);
        }
    }
    CHECK(refused > 0);
    CHECK(loaded > 0);
}

TEST_CASE("ply and serialized files pass the same file checks as obj files", "[mesh]") {
    TempDir dir;
    fs::create_directories(dir.path / "served");
    fs::create_directories(dir.path / "private");
    fs::create_directories(dir.path / "served" / "folder.ply");
    dir.Write("private/m.ply", PlyText("ascii"));
    dir.Write("served/m.serialized", SerializedFile(3, {SerializedPayload(3, false)}));
    FileAccess served;
    served.roots = {(dir.path / "served").string()};
    auto scene = [&](const std::string& shape) {
        return std::string(R"({"camera": {"type": "perspective", "eye": [0,0,5],
          "target": [0,0,0], "up": [0,1,0], "fov": 30, "width": 8, "height": 8},
          "materials": {"W": {"type": "diffuse", "reflectance": [0.5, 0.5, 0.5]}},
          "shapes": [)") +
               shape + "]}";
    };
    const std::string origin = (dir.path / "served" / "scene.json").string();
    CHECK_THAT(ErrorOf([&] {
                   ParseScene(scene(R"({"type": "ply", "file": "../private/m.ply",
                                        "material": "W"})"),
                              origin, "", served);
               }),
               Catch::Contains("outside the folders this process serves"));
    CHECK_THAT(ErrorOf([&] {
                   ParseScene(
                       scene(R"({"type": "ply", "file": "folder.ply", "material": "W"})"),
                       origin, "", served);
               }),
               Catch::Contains("is a folder"));
    FileAccess small = served;
    small.max_asset_bytes = 16;
    CHECK_THAT(ErrorOf([&] {
                   ParseScene(scene(R"({"type": "serialized", "file": "m.serialized",
                                        "material": "W"})"),
                              origin, "", small);
               }),
               Catch::Contains("more than the limit"));
    CHECK(ParseScene(
              scene(R"({"type": "serialized", "file": "m.serialized", "material": "W",
                               "emitter": {"type": "area", "radiance": [1, 1, 1]}})"),
              origin, "", served)
              .shapes.size() == 1);
}
