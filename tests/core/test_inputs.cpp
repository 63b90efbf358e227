// Input validation: whatever a job names, the loader either loads it or throws
// its typed error naming the file and the line, key or texel at fault — never a crash, a
// bare std::bad_alloc, a read of gigabytes, or NaN in the image.
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "core/image_io.h"
#include "core/scene.h"
#include "test_files.h"
#include "util/file_access.h"

using namespace lumenfarm;
namespace fs = std::filesystem;
using lumenfarm::test::ErrorOf;
using TempDir = lumenfarm::test::TempDir;

namespace {

const char* kCamera =
    R"("camera": {"type": "perspective", "eye": [0,0,5], "target": [0,0,0],
    "up": [0,1,0], "fov": 40, "width": 16, "height": 12})";
const char* kLight = R"({"type": "rectangle", "material": "W", "emitter": {"type": "area",
    "radiance": [1,1,1]}})";

// A scene whose one material W is `material` (JSON), lit by an emissive rectangle.
std::string SceneWithMaterial(const std::string& material,
                              const std::string& extra = "") {
    return std::string("{") + kCamera + R"(, "materials": {"W": )" + material +
           R"(}, "shapes": [)" + kLight + "]" + extra + "}";
}
std::string SceneWithShapes(const std::string& shapes) {
    return std::string("{") + kCamera +
           R"(, "materials": {"W": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]}},)" +
           R"( "shapes": [)" + shapes + "]}";
}

#define CHECK_HAS(msg, fragment) CHECK_THAT(msg, Catch::Contains(fragment))

// A 4x4 RGB float EXR, 0.5 everywhere except texel (x, y) channel c = v.
std::string WriteTexture(const TempDir& dir, const std::string& name, int x, int y, int c,
                         float v) {
    ImageRGB img;
    img.width = img.height = 4;
    img.rgb.assign(48, 0.5f);
    img.rgb[size_t(3 * (4 * y + x) + c)] = v;
    const std::string path = dir / name;
    WriteEXR(path, img);
    return path;
}

// A PNG chunk: length, type, data, CRC-32 of type and data.
void AppendChunk(std::string& out, const char* type, const std::string& data) {
    auto be32 = [&](uint32_t v) {
        for (int s = 24; s >= 0; s -= 8) out.push_back(char((v >> s) & 0xff));
    };
    be32(uint32_t(data.size()));
    const std::string body = std::string(type, 4) + data;
    uint32_t crc = 0xffffffffu;
    for (unsigned char b : body) {
        crc ^= b;
        for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
    }
    out += body;
    be32(crc ^ 0xffffffffu);
}

}  // namespace

// ---- Bad texel values ---------------------------------------------------------------

TEST_CASE("reflectance textures with NaN, Inf or negative texels are refused",
          "[inputs]") {
    TempDir dir;
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const float inf = std::numeric_limits<float>::infinity();
    const std::string origin = dir / "scene.json";
    struct Case {
        const char* material;
        float value;
        const char* shown;
    } cases[] = {{"diffuse", nan, "nan"},
                 {"roughdiffuse", inf, "inf"},
                 {"plastic", -0.25f, "-0.25"}};
    for (const Case& c : cases) {
        WriteTexture(dir, "bad.exr", 2, 1, 1, c.value);
        const std::string key =
            std::string(c.material) == "plastic" ? "diffuse_reflectance" : "reflectance";
        const std::string text =
            SceneWithMaterial(std::string(R"({"type": ")") + c.material + R"(", ")" +
                              key + R"(": {"type": "bitmap", "file": "bad.exr"}})");
        const std::string msg = ErrorOf([&] { ParseScene(text, origin); });
        INFO(msg);
        CHECK_HAS(msg, "materials.W." + key + ".file");
        CHECK_HAS(msg, dir / "bad.exr");
        CHECK_HAS(msg, "texel (2, 1) channel 1 is " + std::string(c.shown));
        CHECK_HAS(msg, "[0, 1]");
    }
}

TEST_CASE("an all-NaN reflectance texture is not called black", "[inputs]") {
    TempDir dir;
    ImageRGB img;
    img.width = img.height = 3;
    img.rgb.assign(27, std::numeric_limits<float>::quiet_NaN());
    WriteEXR(dir / "nan.exr", img);
    const std::string msg = ErrorOf([&] {
        ParseScene(
            SceneWithMaterial(
                R"({"type": "diffuse", "reflectance": {"type": "bitmap", "file": "nan.exr"}})"),
            dir / "scene.json");
    });
    CHECK_HAS(msg, "texel (0, 0) channel 0 is nan");
    CHECK_THAT(msg, !Catch::Contains("black"));
}

TEST_CASE("opacity textures outside [0, 1] are refused", "[inputs]") {
    TempDir dir;
    for (float v : {1.5f, -0.1f, std::numeric_limits<float>::quiet_NaN()}) {
        WriteTexture(dir, "mask.exr", 3, 2, 0, v);
        const std::string msg = ErrorOf([&] {
            ParseScene(
                SceneWithMaterial(R"({"type": "diffuse", "reflectance": [0.5, 0.5, 0.5],
                "opacity": {"type": "bitmap", "file": "mask.exr"}})"),
                dir / "scene.json");
        });
        INFO(msg);
        CHECK_HAS(msg, "materials.W.opacity.file");
        CHECK_HAS(msg, "texel (3, 2) channel 0");
        CHECK_HAS(msg, "an opacity texture must stay in [0, 1]");
    }
    // In range the texture loads (the scene then fails later: its rectangle has no uvs).
    WriteTexture(dir, "mask.exr", 3, 2, 0, 1.0f);
    CHECK_HAS(ErrorOf([&] {
                  ParseScene(SceneWithMaterial(
                                 R"({"type": "diffuse", "reflectance": [0.5, 0.5, 0.5],
                "opacity": {"type": "bitmap", "file": "mask.exr"}})"),
                             dir / "scene.json");
              }),
              "has no texture coordinates");
}

TEST_CASE("environment maps with NaN, Inf or negative texels name the texel",
          "[inputs]") {
    TempDir dir;
    for (float v : {std::numeric_limits<float>::quiet_NaN(),
                    std::numeric_limits<float>::infinity(), -1.0f}) {
        WriteTexture(dir, "sky.exr", 1, 3, 2, v);
        const std::string msg = ErrorOf([&] {
            ParseScene(SceneWithMaterial(
                           R"({"type": "diffuse", "reflectance": [0.5, 0.5, 0.5]})",
                           R"(, "lights": [{"type": "envmap", "file": "sky.exr"}])"),
                       dir / "scene.json");
        });
        INFO(msg);
        CHECK_HAS(msg, "lights[0].file");
        CHECK_HAS(msg, dir / "sky.exr");
        CHECK_HAS(msg, "texel (1, 3) channel 2");
        CHECK_HAS(msg, "finite and >= 0");
    }
}

// ---- Regular files under a size limit, inside the served folders ----------------------

TEST_CASE("CheckInputFile refuses folders, devices, FIFOs and oversized files",
          "[inputs]") {
    TempDir dir;
    const FileAccess any;
    CHECK_HAS(ErrorOf([&] { CheckInputFile(dir / "none.json", InputKind::kScene, any); }),
              "no such file");
    CHECK_HAS(ErrorOf([&] { CheckInputFile(dir.path.string(), InputKind::kScene, any); }),
              dir.path.string() + " is a folder, not a scene file");
    CHECK_HAS(ErrorOf([&] { CheckInputFile("/dev/zero", InputKind::kTexture, any); }),
              "/dev/zero: not a regular file");
    REQUIRE(::mkfifo((dir / "fifo").c_str(), 0600) == 0);
    CHECK_HAS(ErrorOf([&] { CheckInputFile(dir / "fifo", InputKind::kMesh, any); }),
              "not a regular file");

    const std::string big = dir.Write("big.obj", std::string(1000, '#'));
    FileAccess small;
    small.max_asset_bytes = 999;
    CHECK_HAS(ErrorOf([&] { CheckInputFile(big, InputKind::kMesh, small); }),
              big + ": 1000 bytes, more than the limit of 999 bytes for a mesh");
    CHECK(CheckInputFile(big, InputKind::kScene, small) ==
          1000);  // the scene limit is 64 MiB
    CHECK(any.max_scene_bytes == kMaxSceneBytes);
    CHECK(any.max_asset_bytes == kMaxAssetBytes);
}

TEST_CASE(
    "LoadScene refuses /dev/zero, a folder and a scene over the limit before reading",
    "[inputs]") {
    TempDir dir;
    CHECK_HAS(ErrorOf([&] { LoadScene("/dev/zero"); }), "/dev/zero: not a regular file");
    CHECK_HAS(ErrorOf([&] { LoadScene(dir.path.string()); }),
              "is a folder, not a scene file");
    const std::string scene =
        dir.Write("scene.json",
                  SceneWithMaterial(R"({"type": "diffuse", "reflectance": [1,1,1]})"));
    FileAccess tight;
    tight.max_scene_bytes = 100;
    CHECK_HAS(ErrorOf([&] { LoadScene(scene, "", tight); }),
              "more than the limit of 100 bytes for a scene");
    CHECK_NOTHROW(LoadScene(scene));
}

TEST_CASE("meshes and textures must be regular files under the asset limit", "[inputs]") {
    TempDir dir;
    const std::string origin = dir / "scene.json";
    fs::create_directories(dir.path / "folder.obj");
    std::string msg = ErrorOf([&] {
        ParseScene(SceneWithShapes(
                       std::string(kLight) +
                       R"(, {"type": "obj", "material": "W", "file": "folder.obj"})"),
                   origin);
    });
    CHECK_HAS(msg, "shapes[1].file");
    CHECK_HAS(msg, "folder.obj is a folder, not a mesh file");

    dir.Write("quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n");
    FileAccess tight;
    tight.max_asset_bytes = 10;
    msg = ErrorOf([&] {
        ParseScene(
            SceneWithShapes(std::string(kLight) +
                            R"(, {"type": "obj", "material": "W", "file": "quad.obj"})"),
            origin, "", tight);
    });
    CHECK_HAS(msg, "more than the limit of 10 bytes for a mesh");
    // LoadOBJ checks on its own too.
    CHECK_HAS(ErrorOf([&] { LoadOBJ("/dev/zero"); }), "not a regular file");

    WriteTexture(dir, "t.exr", 0, 0, 0, 0.5f);
    msg = ErrorOf([&] {
        ParseScene(
            SceneWithMaterial(
                R"({"type": "diffuse", "reflectance": {"type": "bitmap", "file": "t.exr"}})"),
            origin, "", tight);
    });
    CHECK_HAS(msg, "materials.W.reflectance.file");
    CHECK_HAS(msg, "bytes for a texture");
    // An env map's path is a device: refused, not read.
    msg = ErrorOf([&] {
        ParseScene(
            SceneWithMaterial(R"({"type": "diffuse", "reflectance": [0.5, 0.5, 0.5]})",
                              R"(, "lights": [{"type": "envmap", "file": "/dev/zero"}])"),
            origin);
    });
    CHECK_HAS(msg, "lights[0].file");
    CHECK_HAS(msg, "/dev/zero: not a regular file");
}

TEST_CASE("files outside the served folders are refused, symlinks resolved", "[inputs]") {
    TempDir dir;
    fs::create_directories(dir.path / "served");
    fs::create_directories(dir.path / "served2");
    fs::create_directories(dir.path / "private");
    const std::string tri = "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n";
    dir.Write("private/secret.obj", tri);
    dir.Write("served2/other.obj", tri);
    dir.Write("served/quad.obj", tri);
    fs::create_symlink(dir.path / "private/secret.obj", dir.path / "served/link.obj");
    auto scene_text = [&](const std::string& file) {
        return SceneWithShapes(std::string(kLight) +
                               R"(, {"type": "obj", "material": "W", "file": ")" + file +
                               "\"}");
    };
    const std::string scene = dir.Write("served/scene.json", scene_text("quad.obj"));
    FileAccess served;
    served.roots = {dir / "served"};

    CHECK_NOTHROW(LoadScene(scene, "", served));
    for (const std::string& file :
         {std::string("link.obj"), std::string("../private/secret.obj"),
          std::string("../served2/other.obj"), dir / "private/secret.obj"}) {
        dir.Write("served/scene.json", scene_text(file));
        const std::string msg = ErrorOf([&] { LoadScene(scene, "", served); });
        INFO(msg);
        CHECK_HAS(msg, "shapes[1].file");
        CHECK_HAS(
            msg, "is outside the folders this process serves (" + (dir / "served") + ")");
    }
    // The scene itself, and CheckInputFile directly.
    const std::string outside = dir.Write("private/scene.json", scene_text("secret.obj"));
    CHECK_HAS(ErrorOf([&] { LoadScene(outside, "", served); }),
              outside + " is outside the folders this process serves");
    CHECK_HAS(ErrorOf([&] { CheckInputFile(outside, InputKind::kScene, served); }),
              "outside the folders");
    served.roots.push_back(dir / "private");
    CHECK_NOTHROW(LoadScene(outside, "", served));
}

TEST_CASE("SceneAndAssetsAccess serves the scene's folder and the assets path",
          "[inputs]") {
    TempDir dir;
    fs::create_directories(dir.path / "scenes");
    fs::create_directories(dir.path / "assets");
    fs::create_directories(dir.path / "other");
    const std::string tri = "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n";
    dir.Write("assets/a.obj", tri);
    dir.Write("other/b.obj", tri);
    const std::string scene = dir.Write(
        "scenes/s.json",
        SceneWithShapes(std::string(kLight) +
                        R"(, {"type": "obj", "material": "W", "file": "a.obj"})"));
    const std::string assets = (dir / "other") + ":" + (dir / "assets");
    const FileAccess access = SceneAndAssetsAccess(scene, assets);
    REQUIRE(access.roots.size() == 3);
    CHECK(access.roots[0] == dir / "scenes");
    CHECK_NOTHROW(LoadScene(scene, assets, access));
    CHECK_HAS(ErrorOf([&] {
                  CheckInputFile(dir / "other/b.obj", InputKind::kMesh,
                                 SceneAndAssetsAccess(scene, dir / "assets"));
              }),
              "is outside the folders this process serves");
}

// ---- Messages that name the file, the line or key, and the range --------------

TEST_CASE("a JSON number out of range names the file and line", "[inputs]") {
    const std::string text = "{\n  \"camera\": {\n    \"fov\": 1e400\n  }\n}\n";
    const std::string msg = ErrorOf([&] { ParseScene(text, "/tmp/lf/scene.json"); });
    CHECK_HAS(msg, "/tmp/lf/scene.json:3:12: number 1e400 out of range");
}

TEST_CASE("duplicate JSON keys are refused with file, line and key", "[inputs]") {
    const std::string text = std::string("{") + kCamera +
                             R"(, "materials": {"W": {"type": "diffuse",
  "reflectance": [0.5, 0.5, 0.5],
  "reflectance": [1, 0, 0]}}, "shapes": [)" +
                             kLight + "]}";
    const std::string msg = ErrorOf([&] { ParseScene(text, "/tmp/lf/scene.json"); });
    CHECK_HAS(msg, "/tmp/lf/scene.json:4:");
    CHECK_HAS(msg, "duplicate key 'reflectance'");
    // The same key in different objects is fine.
    CHECK_NOTHROW(
        ParseScene(SceneWithMaterial(R"({"type": "diffuse", "reflectance": [1,1,1]})"),
                   "/tmp/lf/scene.json"));
}

TEST_CASE("camera eye, target and up are bounded and named", "[inputs]") {
    auto camera = [](const std::string& eye, const std::string& target,
                     const std::string& up) {
        return std::string(R"({"camera": {"type": "perspective", "eye": )") + eye +
               R"(, "target": )" + target + R"(, "up": )" + up +
               R"(, "fov": 40, "width": 16, "height": 12},
               "materials": {"W": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]}},
               "shapes": [)" +
               kLight + "]}";
    };
    std::string msg = ErrorOf(
        [&] { ParseScene(camera("[0, 0, 1e308]", "[0,0,0]", "[0,1,0]"), "s.json"); });
    CHECK_HAS(msg, "camera.eye: component 2 = 1e+308 outside [-1e+18, 1e+18]");
    CHECK_THAT(msg, !Catch::Contains("parallel"));
    msg = ErrorOf(
        [&] { ParseScene(camera("[0,0,5]", "[-2e19, 0, 0]", "[0,1,0]"), "s.json"); });
    CHECK_HAS(msg, "camera.target: component 0");
    msg = ErrorOf(
        [&] { ParseScene(camera("[0,0,5]", "[0,0,0]", "[0, 1e20, 0]"), "s.json"); });
    CHECK_HAS(msg, "camera.up: component 1");
    msg = ErrorOf([&] { ParseScene(camera("[1,2,3]", "[1,2,3]", "[0,1,0]"), "s.json"); });
    CHECK_HAS(msg, "camera.target: equals eye");
    // Large but in range, and a huge up vector: the parallel test must not overflow.
    CHECK_NOTHROW(
        ParseScene(camera("[0, 0, 1e18]", "[0, 0, -1e18]", "[0, 1e18, 0]"), "s.json"));
    msg = ErrorOf([&] {
        ParseScene(camera("[0, 0, 1e18]", "[0, 0, -1e18]", "[0, 0, 1e18]"), "s.json");
    });
    CHECK_HAS(msg, "camera.up: is zero or parallel");
}

TEST_CASE("OBJ numbers outside the float range or non-finite name the line", "[inputs]") {
    TempDir dir;
    const std::string tail = "v 1 0 0\nv 0 1 0\nf 1 2 3\n";
    dir.Write("big.obj", "# a comment\nv 1e39 0 0\n" + tail);
    std::string msg = ErrorOf([&] { LoadOBJ(dir / "big.obj"); });
    CHECK_HAS(msg, dir / "big.obj" + ":2: '1e39' is outside the float range");
    CHECK_HAS(msg, "3.4e38");
    dir.Write("huge.obj", "v 0 -1e400 0\n" + tail);
    CHECK_HAS(ErrorOf([&] { LoadOBJ(dir / "huge.obj"); }),
              dir / "huge.obj" + ":1: '-1e400' is outside the float range");
    for (const char* tok : {"nan", "inf", "-inf"}) {
        dir.Write("nf.obj", "v 0 0 0\n" + tail + "vt 0 " + tok + "\n");
        msg = ErrorOf([&] { LoadOBJ(dir / "nf.obj"); });
        INFO(msg);
        CHECK_HAS(msg, dir / "nf.obj" + ":5: non-finite coordinate '" + tok + "'");
    }
    // Tiny values underflow to zero, as strtof gives them; the float maximum itself is
    // fine.
    dir.Write("tiny.obj", "v 1e-50 0 0\nv 3.4e38 0 0\nv 0 1 0\nf 1 2 3\n");
    const OBJMesh mesh = LoadOBJ(dir / "tiny.obj");
    CHECK(mesh.mesh.positions[0].x == 0.0f);
    CHECK(mesh.mesh.positions[1].x == 3.4e38f);
}

TEST_CASE("image headers claiming huge sizes are refused before allocating", "[inputs]") {
    TempDir dir;
    auto png = [&](uint32_t w, uint32_t h) {
        std::string out = "\x89PNG\r\n\x1a\n";
        std::string ihdr;
        for (uint32_t v : {w, h})
            for (int s = 24; s >= 0; s -= 8) ihdr.push_back(char((v >> s) & 0xff));
        ihdr += std::string("\x08\x02\x00\x00\x00", 5);  // 8-bit RGB, no interlace
        AppendChunk(out, "IHDR", ihdr);
        AppendChunk(out, "IDAT", "");
        AppendChunk(out, "IEND", "");
        return dir.Write("big.png", out);
    };
    std::string path = png(100000, 100000);
    try {
        ReadImage(path);
        FAIL("no error");
    } catch (const ImageError& e) {
        const std::string msg = e.what();
        CHECK_HAS(msg, path);
        CHECK_HAS(msg, "100000x100000 pixels, more than the limit of 32768 per side");
    }
    path = png(30000, 30000);  // within the side limit, above 2^28 pixels
    CHECK_THROWS_WITH(ReadImage(path), Catch::Contains("30000x30000 pixels") &&
                                           Catch::Contains("268435456 in all"));
    // Through the scene loader: the typed error names the scene key.
    const std::string msg = ErrorOf([&] {
        ParseScene(
            SceneWithMaterial(
                R"({"type": "diffuse", "reflectance": {"type": "bitmap", "file": "big.png"}})"),
            dir / "scene.json");
    });
    CHECK_HAS(msg, "materials.W.reflectance.file");
    CHECK_HAS(msg, "30000x30000");

    // A JPEG header (SOI, SOF0 of 60000 x 60000, 3 components) with no data.
    std::string jpeg = "\xff\xd8";
    jpeg += std::string(
        "\xff\xc0\x00\x11\x08\xea\x60\xea\x60\x03"
        "\x01\x11\x00\x02\x11\x00\x03\x11\x00",
        19);
    jpeg += std::string("\xff\xda\x00\x0c\x03\x01\x00\x02\x11\x03\x11\x00\x3f\x00", 14);
    jpeg += "\xff\xd9";
    path = dir.Write("big.jpg", jpeg);
    CHECK_THROWS_WITH(ReadImage(path),
                      Catch::Contains(path) && Catch::Contains("60000x60000 pixels"));
    // And the regular-file check of ReadImage itself.
    CHECK_THROWS_AS(ReadImage(dir.path.string()), ImageError);
}

TEST_CASE("LoadSceneCamera reads the camera as LoadScene does, and only the camera",
          "[inputs][scene]") {
    const TempDir dir;
    const std::string camera = R"("camera": {"type": "perspective", "eye": [0,0,5],
        "target": [0,0,0], "up": [0,1,0], "fov": 40, "width": 40, "height": 30})";
    // The shapes are broken: LoadScene refuses them, LoadSceneCamera does not look.
    const std::string path =
        dir.Write("scene.json",
                  "{" + camera + R"(, "materials": {}, "shapes": [{"type": "teapot"}]})");
    const CameraDesc cam = LoadSceneCamera(path);
    CHECK(cam.width == 40);
    CHECK(cam.height == 30);
    CHECK_THROWS_AS(LoadScene(path), SceneError);

    // A bad camera: the same message from both.
    const std::string bad =
        dir.Write("bad.json",
                  R"({"camera": {"type": "perspective", "eye": [0,0,5], "target": [0,0,0],
        "up": [0,1,0], "fov": 40, "width": 0, "height": 30}, "materials": {},
        "shapes": []})");
    const std::string msg = ErrorOf([&] { LoadSceneCamera(bad); });
    CHECK(msg == ErrorOf([&] { LoadScene(bad); }));
    CHECK_HAS(msg, bad);
    CHECK_HAS(msg, "camera.width");
    // The top level is checked too: unknown keys, the format, the JSON itself.
    CHECK_HAS(
        ErrorOf([&] {
            LoadSceneCamera(dir.Write("extra.json", "{" + camera + R"(, "lens": 1})"));
        }),
        "lens");
    CHECK_HAS(
        ErrorOf([&] { LoadSceneCamera(dir.Write("syntax.json", "{\"camera\": ,}")); }),
        "invalid JSON");
    CHECK_HAS(ErrorOf([&] { LoadSceneCamera(dir / "missing.json"); }), "missing.json");
}
