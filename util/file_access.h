// Which input files a process may read, and how large they may be. A render job names a
// scene, and the scene names meshes, textures and an environment map; a worker reads them
// all from its own disk. Before reading one, the loader checks (CheckInputFile) that it
// is a regular file (not a folder, device, FIFO or socket: `render /dev/zero` must not
// read gigabytes first), no larger than the limit for its kind, and, when the caller
// gives an allow-list of folders, that its canonical path (symlinks resolved) lies under
// one of them. A worker serves the scene's folder and LUMENFARM_ASSETS; an empty list
// allows any folder, which is what the command-line renderer uses.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace lumenfarm {

// The error of everything that reads a scene (scene.h): the message names the file and
// the line, JSON path or key at fault.
class SceneError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

// Default size limits: a scene's JSON text, and each mesh, texture or environment map.
inline constexpr uint64_t kMaxSceneBytes = uint64_t(64) << 20;  // 64 MiB
inline constexpr uint64_t kMaxAssetBytes = uint64_t(2) << 30;   // 2 GiB

enum class InputKind { kScene, kMesh, kTexture, kEnvMap };
// "scene", "mesh", "texture", "environment map".
const char* InputKindName(InputKind kind);

struct FileAccess {
    // Folders whose files (at any depth) may be read; empty: any folder.
    std::vector<std::string> roots;
    uint64_t max_scene_bytes = kMaxSceneBytes;  // for InputKind::kScene
    uint64_t max_asset_bytes = kMaxAssetBytes;  // for meshes, textures and env maps
    uint64_t MaxBytes(InputKind kind) const {
        return kind == InputKind::kScene ? max_scene_bytes : max_asset_bytes;
    }
};

// What a worker serves a job by default: the folder of `scene_path` and each folder of
// `assets_path` (colon-separated; LUMENFARM_ASSETS when empty), with the default limits.
FileAccess SceneAndAssetsAccess(const std::string& scene_path,
                                const std::string& assets_path = "");

// Throws SceneError unless `path` is a regular file (symlinks followed) of at most
// access.MaxBytes(kind) bytes whose canonical path is under one of access.roots (if any):
//   "FILE: no such file", "FILE is a folder, not a scene file",
//   "FILE: not a regular file (a device, FIFO or socket)",
//   "FILE: N bytes, more than the limit of M bytes for a mesh",
//   "FILE is outside the folders this process serves (ROOT1:ROOT2)".
// Returns the file's size in bytes.
uint64_t CheckInputFile(const std::string& path, InputKind kind,
                        const FileAccess& access);

}  // namespace lumenfarm
