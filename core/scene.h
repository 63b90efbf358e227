// A scene in memory: camera, materials, shapes (in world space) and point lights, as loaded
// from the JSON format of scenes/FORMAT.md by LoadScene. The loader is strict: any unknown key,
// missing file, bad number or degenerate geometry throws SceneError naming the file and the
// JSON path (or OBJ line) at fault.
#pragma once

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/bsdf.h"
#include "core/camera.h"
#include "core/envmap.h"
#include "core/lights.h"
#include "core/shape.h"

namespace lumenfarm {

class SceneError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

struct Scene {
    std::string path;  // the file it came from
    CameraDesc camera;
    std::vector<Material> materials;
    std::vector<std::string> material_names;
    std::vector<Shape> shapes;
    std::vector<PointLight> point_lights;
    std::shared_ptr<const EnvMap> envmap;  // at most one; null if none

    Bounds3 bounds() const;
    size_t triangle_count() const;
};

// Loads a scene file. Mesh paths resolve against the scene's folder, then the folders of
// `assets_path` (colon-separated; LUMENFARM_ASSETS when empty).
Scene LoadScene(const std::string& path, const std::string& assets_path = "");
// Parses scene JSON text; `origin` names it in messages and is the folder meshes resolve
// against.
Scene ParseScene(const std::string& text, const std::string& origin,
                 const std::string& assets_path = "");

// Reads a Wavefront OBJ file into a triangle mesh (positions and faces).
TriangleMesh LoadOBJ(const std::string& path);

}  // namespace lumenfarm
