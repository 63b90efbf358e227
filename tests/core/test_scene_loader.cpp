// The loader's contract: every broken input is a SceneError naming the file and the
// field.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/scene.h"

using namespace lumenfarm;
namespace fs = std::filesystem;

namespace {

const char* kCamera =
    R"("camera": {"type": "perspective", "eye": [0,0,5], "target": [0,0,0],
    "up": [0,1,0], "fov": 40, "width": 16, "height": 12})";
const char* kMaterials =
    R"("materials": {"W": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]}})";
const char* kLight = R"({"type": "rectangle", "material": "W", "emitter": {"type": "area",
    "radiance": [1,1,1]}})";

std::string SceneWith(const std::string& shapes, const std::string& extra = "") {
    return std::string("{") + kCamera + "," + kMaterials + ", \"shapes\": [" + shapes +
           "]" + extra + "}";
}

// Asserts that parsing fails with a message containing every fragment.
void ExpectError(const std::string& text, std::initializer_list<std::string> fragments,
                 const std::string& origin = "/tmp/lf_test/scene.json") {
    try {
        ParseScene(text, origin);
        FAIL("no error for: " << text);
    } catch (const SceneError& e) {
        const std::string msg = e.what();
        INFO(msg);
        CHECK(msg.find(origin) != std::string::npos);
        for (const auto& f : fragments) CHECK(msg.find(f) != std::string::npos);
    }
}

}  // namespace

TEST_CASE("a valid scene loads", "[scene]") {
    const Scene s = ParseScene(SceneWith(kLight), "/tmp/lf_test/scene.json");
    REQUIRE(s.shapes.size() == 1);
    CHECK(s.shapes[0].mesh.triangle_count() == 2);
    CHECK(s.shapes[0].emissive());
    CHECK(s.camera.width == 16);
}

TEST_CASE("JSON syntax errors give the line and column", "[scene]") {
    ExpectError("{\n  \"camera\": {\n   \"type\": ,\n}", {":3:"});
}

TEST_CASE("unknown keys are errors and never ignored", "[scene]") {
    ExpectError(SceneWith(kLight, R"(, "integrator": {})"),
                {"integrator", "unknown key"});
    ExpectError(SceneWith(R"({"type": "rectangle", "material": "W", "materal": "W"})"),
                {"shapes[0].materal", "unknown key"});
    ExpectError(SceneWith(R"({"type": "sphere", "center": [0,0,0], "radius": 1,
        "material": "W", "emitter": {"type": "area", "radiance": [1,1,1], "scale": 2}})"),
                {"shapes[0].emitter.scale", "unknown key"});
    ExpectError(SceneWith(R"({"type": "sphere", "center": [0,0,0], "radius": 1,
        "material": "W", "file": "x.obj"})",
                          R"(, "lights": [])"),
                {"shapes[0]", "file", "unknown key"});
}

TEST_CASE("bad numbers name their field", "[scene]") {
    ExpectError(SceneWith(R"({"type": "sphere", "center": [0,0,0], "radius": -1,
        "material": "W", "emitter": {"type": "area", "radiance": [1,1,1]}})"),
                {"shapes[0].radius"});
    ExpectError(SceneWith(R"({"type": "sphere", "center": [0,"a",0], "radius": 1,
        "material": "W", "emitter": {"type": "area", "radiance": [1,1,1]}})"),
                {"shapes[0].center", "element 1"});
    ExpectError(SceneWith(R"({"type": "sphere", "center": [0,0,0], "radius": 1,
        "material": "W", "emitter": {"type": "area", "radiance": [1,-1,1]}})"),
                {"shapes[0].emitter.radiance", "component 1"});
    // Reflectance above one would create energy.
    ExpectError(
        std::string("{") + kCamera +
            R"(, "materials": {"W": {"type": "diffuse", "reflectance": [1.2,0.5,0.5]}},
        "shapes": [)" +
            kLight + "]}",
        {"materials.W.reflectance"});
    ExpectError(SceneWith(kLight).replace(SceneWith(kLight).find("\"fov\": 40"), 9,
                                          "\"fov\": 200"),
                {"camera.fov"});
}

TEST_CASE("degenerate and inconsistent input is refused", "[scene]") {
    ExpectError(SceneWith(R"({"type": "rectangle", "material": "W",
        "transform": [1,0,0,0, 0,1,0,0, 0,0,0,0, 0,0,0,1],
        "emitter": {"type": "area", "radiance": [1,1,1]}})"),
                {"shapes[0].transform", "singular"});
    ExpectError(SceneWith(R"({"type": "rectangle", "material": "Nope"})"),
                {"shapes[0].material", "Nope"});
    ExpectError(SceneWith(R"({"type": "rectangle", "material": "W"})"), {"no emitter"});
    ExpectError(SceneWith(R"({"type": "torus", "material": "W"})"),
                {"shapes[0].type", "torus"});
    ExpectError(SceneWith(kLight).replace(SceneWith(kLight).find("\"target\": [0,0,0]"),
                                          17, "\"target\": [0,0,5]"),
                {"camera.target"});
}

TEST_CASE("OBJ files: missing or malformed or degenerate", "[scene]") {
    const fs::path dir = fs::temp_directory_path() / "lf_scene_test";
    fs::create_directories(dir);
    const std::string origin = (dir / "scene.json").string();
    auto obj_scene = [](const std::string& file) {
        return SceneWith(std::string(kLight) +
                         R"(, {"type": "obj", "material": "W", "file": ")" + file +
                         "\"}");
    };
    ExpectError(obj_scene("missing.obj"), {"shapes[1].file", "missing.obj", "not found"},
                origin);

    std::ofstream(dir / "bad.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n";
    ExpectError(obj_scene("bad.obj"), {"bad.obj:4", "out of range"}, origin);
    std::ofstream(dir / "nan.obj") << "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n";
    ExpectError(obj_scene("nan.obj"), {"nan.obj:2", "non-finite"}, origin);
    std::ofstream(dir / "flat.obj") << "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n";
    ExpectError(obj_scene("flat.obj"), {"shapes[1]", "degenerate"}, origin);
    std::ofstream(dir / "curve.obj") << "v 0 0 0\ncurv 0 1 1 2\n";
    ExpectError(obj_scene("curve.obj"), {"curve.obj:2", "curv"}, origin);

    // A good quad with negative indices, found through the assets path.
    const fs::path assets = dir / "assets";
    fs::create_directories(assets);
    std::ofstream(assets / "quad.obj") << "o q\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 "
                                          "0 1\nf -4//1 -3//1 -2//1 -1//1\n";
    const Scene s = ParseScene(obj_scene("quad.obj"), origin, assets.string());
    REQUIRE(s.shapes.size() == 2);
    CHECK(s.shapes[1].mesh.triangle_count() == 2);
    fs::remove_all(dir);
}
