// A scene in memory: camera, materials, shapes (in world space) and point lights, as
// loaded from the JSON format of scenes/FORMAT.md by LoadScene. The loader is strict: any
// unknown key, missing file, bad number or degenerate geometry throws SceneError naming
// the file and the JSON path (or OBJ line) at fault.
#pragma once

#include <algorithm>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/bsdf.h"
#include "core/camera.h"
#include "core/envmap.h"
#include "core/lights.h"
#include "core/shape.h"
#include "core/texture.h"
#include "util/file_access.h"  // SceneError, FileAccess

namespace lumenfarm {

// A textured material's values at a run of hits, for Scene::ShadingMaterial: a copy of
// material `index` whose textured fields alone are rewritten at each hit. A buffer kept
// between renders must be Reset() first (another scene's material may hold the index).
struct MaterialScratch {
    Material material;
    int index = -1;
    void Reset() { index = -1; }
};

struct Scene {
    std::string path;  // the file it came from
    CameraDesc camera;
    std::vector<Material> materials;
    std::vector<std::string> material_names;
    std::vector<Shape> shapes;
    std::vector<PointLight> point_lights;
    std::shared_ptr<const EnvMap> envmap;  // at most one; null if none
    // Textures the materials refer to (Material::reflectance_texture, opacity_texture).
    std::vector<std::shared_ptr<const Texture>> textures;

    // The material of a hit with texture coordinates uv: `materials[index]` itself, or,
    // for a textured one, a copy in `scratch` with the textures' values at uv substituted
    // (core/bsdf.h, "Textures"). The result lives as long as `scratch` and the scene.
    const Material& ShadingMaterial(int index, Vec2 uv, Material& scratch) const {
        const Material& m = materials[size_t(index)];
        if (m.reflectance_texture < 0 && m.opacity_texture < 0) return m;
        scratch = m;
        SetTexturedFields(m, uv, scratch);
        return scratch;
    }
    // The same, copying the material only when `s` holds another one (the textured fields
    // are then the only ones that change from hit to hit).
    const Material& ShadingMaterial(int index, Vec2 uv, MaterialScratch& s) const {
        const Material& m = materials[size_t(index)];
        if (m.reflectance_texture < 0 && m.opacity_texture < 0) return m;
        if (s.index != index) {
            s.material = m;
            s.index = index;
        }
        SetTexturedFields(m, uv, s.material);
        return s.material;
    }
    // The textures' values at uv in the fields of `out`, a copy of material m.
    void SetTexturedFields(const Material& m, Vec2 uv, Material& out) const {
        if (m.reflectance_texture >= 0)
            *out.TexturedReflectance() =
                textures[size_t(m.reflectance_texture)]->Eval(uv);
        if (m.opacity_texture >= 0)
            out.opacity = std::clamp(textures[size_t(m.opacity_texture)]->EvalScalar(uv),
                                     0.0f, 1.0f);
    }
    bool Textured(int index) const {
        const Material& m = materials[size_t(index)];
        return m.reflectance_texture >= 0 || m.opacity_texture >= 0;
    }

    Bounds3 bounds() const;
    size_t triangle_count() const;
};

// Loads a scene file. Mesh paths resolve against the scene's folder, then the folders of
// `assets_path` (colon-separated; LUMENFARM_ASSETS when empty). The scene and every file
// it names pass CheckInputFile (util/file_access.h) under `access` before they are read.
Scene LoadScene(const std::string& path, const std::string& assets_path = "",
                const FileAccess& access = {});
// Parses scene JSON text; `origin` names it in messages and is the folder meshes resolve
// against. The files it names are checked against `access` (the text itself is not).
Scene ParseScene(const std::string& text, const std::string& origin,
                 const std::string& assets_path = "", const FileAccess& access = {});
// Only the camera of a scene file (its resolution, for a coordinator): the file is
// checked, read and its top level and camera validated as LoadScene does, with the same
// messages; the rest (materials, shapes, lights) is neither read nor checked.
CameraDesc LoadSceneCamera(const std::string& path, const FileAccess& access = {});

// A Wavefront OBJ file as a triangle mesh with its usemtl groups: `groups` names them in
// order of first use ("" for faces before any usemtl) and `face_group` gives each
// triangle's.
struct OBJMesh {
    TriangleMesh mesh;
    std::vector<std::string> groups;
    std::vector<uint16_t> face_group;
    std::vector<uint32_t> corner_vt, corner_vn;  // load scratch (emptied)
};
// Reads an OBJ file (core/obj_loader.cpp says which statements, and how normals and
// texture coordinates follow Mitsuba 3). `face_normals` drops shading normals (flat
// shading). The file must pass CheckInputFile as a mesh under `access`.
OBJMesh LoadOBJ(const std::string& path, bool face_normals = false,
                const FileAccess& access = {});
// Reads a PLY file (ascii or binary, either byte order) as Mitsuba 3 does
// (core/ply_loader.cpp): positions, normals, texture coordinates, polygons
// fan-triangulated. `face_normals` drops shading normals. The file must pass
// CheckInputFile as a mesh.
TriangleMesh LoadPLY(const std::string& path, bool face_normals = false,
                     const FileAccess& access = {});
// Reads shape `shape_index` of a Mitsuba 0.6 serialized file
// (core/serialized_loader.cpp). `info`, when given, receives the file's face-normals and
// vertex-colour flags of the shape.
struct SerializedFlags {
    bool face_normals = false;
    bool colours = false;
};
TriangleMesh LoadSerialized(const std::string& path, uint64_t shape_index,
                            bool face_normals = false, const FileAccess& access = {},
                            SerializedFlags* info = nullptr);
// The number of shapes a serialized file's table claims (only the header and the table's
// count are checked).
uint32_t SerializedShapeCount(const std::string& path, const FileAccess& access = {});
// Angle-weighted vertex normals over the mesh's vertices, as Mitsuba 3 computes them for
// a mesh without normals.
void ComputeVertexNormals(TriangleMesh& mesh);
// Mitsuba 0.6's maxSmoothAngle: drops the mesh's normals, welds vertices with identical
// position and uv, splits each welded vertex between faces whose normals are more than
// `max_angle_deg` degrees from the first unassigned face there (Mitsuba's greedy
// clustering, TriMesh::rebuildTopology), then computes angle-weighted vertex normals.
void RebuildSmoothNormals(TriangleMesh& mesh, float max_angle_deg);

}  // namespace lumenfarm
