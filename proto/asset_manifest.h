// A job's manifest: the scene file and every file it names (meshes, textures,
// environment maps), each with its size and SHA-256 (PROTOCOL.md, "Assets").
//
// The submitter (`submit`, `render --workers`) builds it before anything is sent, so a
// scene that names a file the client lacks fails there, naming the file. The coordinator
// checks that it can read every file with the manifest's hash (it serves them to the
// workers); a worker looks for each file where the loader would (the scene's folder,
// then its assets folders), uses those whose hash matches and fetches the others by hash.
//
// Which files a scene names is read from its JSON without the renderer: every string
// under a key "file" (FORMAT.md: a shape's mesh, a bitmap texture, an environment map;
// the loader refuses unknown keys, so "file" means nothing else). Each resolves as the
// loader resolves it (core/scene_loader.cpp, ResolveAsset): the scene's folder, then each
// folder of the assets path (LUMENFARM_ASSETS when empty), the first that exists.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "proto/content_hash.h"
#include "proto/messages.h"
#include "util/file_access.h"

namespace lumenfarm {

// Limits, checked when a manifest is built and when one is decoded: the Job must fit an
// Envelope (64 KiB) with room to spare.
inline constexpr size_t kMaxManifestFiles = 512;
inline constexpr size_t kMaxManifestPathBytes = 1024;              // one path
inline constexpr size_t kMaxManifestPathTotal = 24 * 1024;         // all paths together
inline constexpr uint64_t kMaxManifestBytes = uint64_t(64) << 30;  // all files together

// A file a scene names: the name as written and where in the scene ("shapes[3].file").
struct SceneFileRef {
    std::string name;
    std::string where;
};

// Every distinct file name under a "file" key of the scene text, in the order of a walk
// with each object's keys sorted (nlohmann::json's order), so the same text always gives
// the same list.
// Throws SceneError naming `origin` if the text is not JSON.
std::vector<SceneFileRef> SceneFileRefs(const std::string& text,
                                        const std::string& origin);

// Where the loader looks for `name`, in order (an absolute name: itself only).
std::vector<std::string> AssetCandidates(const std::string& name,
                                         const std::string& scene_dir,
                                         const std::string& assets_path);
// The first candidate that exists ("" : none).
std::string FirstExisting(const std::vector<std::string>& candidates);

// A name a worker can be sent: relative, with no "..", "." or empty component and no
// NUL byte. Other names (absolute ones, "../x") are listed and verified, never shipped.
bool ShippableName(const std::string& name);

// The manifest of the scene at `scene_path`: the scene (its file name) first, then each
// file it names, resolved as the loader resolves it and checked as an input file of its
// kind (util/file_access.h). Throws SceneError naming the scene, the key and the file
// when one is missing or unreadable, or when the manifest exceeds the limits.
std::vector<msg::AssetFile> BuildManifest(const std::string& scene_path,
                                          const std::string& assets_path = "");

// Throws std::invalid_argument unless the manifest is within the limits: at most
// kMaxManifestFiles entries, no name empty, longer than kMaxManifestPathBytes or listed
// twice, names kMaxManifestPathTotal bytes at most, sizes within kMaxAssetBytes (the
// scene: kMaxSceneBytes) and kMaxManifestBytes together; the first entry (the scene) a
// plain file name.
void CheckManifest(const std::vector<msg::AssetFile>& manifest);

// The job's content hash: SHA-256 over each entry's "path\0size\0hex\n", in order.
Sha256Digest ManifestDigest(const std::vector<msg::AssetFile>& manifest);

uint64_t ManifestBytes(const std::vector<msg::AssetFile>& manifest);

}  // namespace lumenfarm
