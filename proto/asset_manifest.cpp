#include "proto/asset_manifest.h"

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <stdexcept>

namespace lumenfarm {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

void Walk(const json& j, const std::string& where, std::set<std::string>& seen,
          std::vector<SceneFileRef>& out) {
    if (j.is_object()) {
        for (auto it = j.begin(); it != j.end(); ++it) {
            const std::string at = where.empty() ? it.key() : where + "." + it.key();
            if (it.key() == "file" && it->is_string()) {
                if (seen.insert(it->get<std::string>()).second)
                    out.push_back({it->get<std::string>(), at});
            } else {
                Walk(*it, at, seen, out);
            }
        }
    } else if (j.is_array()) {
        for (size_t i = 0; i < j.size(); ++i)
            Walk(j[i], where + "[" + std::to_string(i) + "]", seen, out);
    }
}

// The input kind of a file from where the scene names it (for its size limit).
InputKind KindAt(const std::string& where) {
    if (where.rfind("shapes", 0) == 0) return InputKind::kMesh;
    if (where.rfind("lights", 0) == 0) return InputKind::kEnvMap;
    return InputKind::kTexture;
}

}  // namespace

std::vector<SceneFileRef> SceneFileRefs(const std::string& text,
                                        const std::string& origin) {
    const json root = json::parse(text, nullptr, false);
    if (root.is_discarded()) throw SceneError(origin + ": not valid JSON");
    std::set<std::string> seen;
    std::vector<SceneFileRef> out;
    Walk(root, "", seen, out);
    return out;
}

std::vector<std::string> AssetCandidates(const std::string& name,
                                         const std::string& scene_dir,
                                         const std::string& assets_path) {
    const fs::path rel(name);
    if (rel.is_absolute()) return {name};
    std::vector<std::string> out = {(fs::path(scene_dir) / rel).string()};
    std::string roots = assets_path;
    if (roots.empty())
        if (const char* env = std::getenv("LUMENFARM_ASSETS")) roots = env;
    std::stringstream ss(roots);
    std::string root;
    while (std::getline(ss, root, ':'))
        if (!root.empty()) out.push_back((fs::path(root) / rel).string());
    return out;
}

std::string FirstExisting(const std::vector<std::string>& candidates) {
    for (const std::string& c : candidates) {
        std::error_code ec;
        if (fs::exists(c, ec)) return c;
    }
    return "";
}

bool ShippableName(const std::string& name) {
    if (name.empty() || name.front() == '/' || name.find('\0') != std::string::npos)
        return false;
    size_t start = 0;
    while (start <= name.size()) {
        const size_t end = std::min(name.find('/', start), name.size());
        const std::string part = name.substr(start, end - start);
        if (part.empty() || part == "." || part == "..") return false;
        start = end + 1;
    }
    return true;
}

uint64_t ManifestBytes(const std::vector<msg::AssetFile>& manifest) {
    uint64_t total = 0;
    for (const msg::AssetFile& f : manifest) total += f.size;
    return total;
}

void CheckManifest(const std::vector<msg::AssetFile>& manifest) {
    const auto fail = [](const std::string& why) { throw std::invalid_argument(why); };
    if (manifest.size() > kMaxManifestFiles)
        fail("the manifest lists " + std::to_string(manifest.size()) +
             " files, more than " + std::to_string(kMaxManifestFiles));
    size_t path_bytes = 0;
    uint64_t total = 0;
    std::set<std::string> seen;
    for (size_t i = 0; i < manifest.size(); ++i) {
        const msg::AssetFile& f = manifest[i];
        if (f.path.empty()) fail("manifest entry " + std::to_string(i) + ": empty path");
        if (f.path.size() > kMaxManifestPathBytes)
            fail("manifest entry " + std::to_string(i) + ": a path longer than " +
                 std::to_string(kMaxManifestPathBytes) + " bytes");
        if (f.path.find('\0') != std::string::npos)
            fail("manifest entry " + std::to_string(i) + ": a NUL byte in its path");
        if (!seen.insert(f.path).second) fail("manifest: " + f.path + " listed twice");
        const uint64_t limit = i == 0 ? kMaxSceneBytes : kMaxAssetBytes;
        if (f.size > limit)
            fail("manifest: " + f.path + ": " + std::to_string(f.size) +
                 " bytes, more than the limit of " + std::to_string(limit));
        path_bytes += f.path.size();
        total += f.size;
    }
    if (!manifest.empty() && (!ShippableName(manifest[0].path) ||
                              manifest[0].path.find('/') != std::string::npos))
        fail("manifest: the first entry (the scene) must be a plain file name, not '" +
             manifest[0].path + "'");
    if (path_bytes > kMaxManifestPathTotal)
        fail("the manifest's paths are " + std::to_string(path_bytes) +
             " bytes together, more than " + std::to_string(kMaxManifestPathTotal));
    if (total > kMaxManifestBytes)
        fail("the manifest's files are " + std::to_string(total) +
             " bytes together, more than " + std::to_string(kMaxManifestBytes));
}

std::vector<msg::AssetFile> BuildManifest(const std::string& scene_path,
                                          const std::string& assets_path) {
    std::vector<msg::AssetFile> out;
    msg::AssetFile scene;
    scene.path = fs::path(scene_path).filename().string();
    const uint64_t scene_size =
        CheckInputFile(scene_path, InputKind::kScene, FileAccess{});
    std::string text;
    {
        std::ifstream in(scene_path, std::ios::binary);
        std::ostringstream ss;
        ss << in.rdbuf();
        if (!in || in.bad())
            throw SceneError(scene_path + ": cannot read the scene file");
        text = ss.str();
    }
    if (text.size() != scene_size)
        throw SceneError(scene_path + ": changed while it was read");
    scene.size = text.size();
    scene.sha256 = Sha256Of(text);
    out.push_back(scene);
    const std::string dir = fs::path(scene_path).parent_path().string();
    for (const SceneFileRef& ref : SceneFileRefs(text, scene_path)) {
        const std::vector<std::string> tried =
            AssetCandidates(ref.name, dir, assets_path);
        const std::string found = FirstExisting(tried);
        if (found.empty()) {
            std::string msg = scene_path + ": " + ref.where + ": file '" + ref.name +
                              "' not found (tried";
            for (const std::string& t : tried) msg += " " + t;
            throw SceneError(msg + "; set LUMENFARM_ASSETS to the assets root)");
        }
        msg::AssetFile f;
        f.path = ref.name;
        try {
            CheckInputFile(found, KindAt(ref.where), FileAccess{});
            f.sha256 = Sha256File(found, &f.size);
        } catch (const std::exception& e) {
            throw SceneError(scene_path + ": " + ref.where + ": " + e.what());
        }
        out.push_back(std::move(f));
    }
    try {
        CheckManifest(out);
    } catch (const std::invalid_argument& e) {
        throw SceneError(scene_path + ": " + e.what());
    }
    return out;
}

Sha256Digest ManifestDigest(const std::vector<msg::AssetFile>& manifest) {
    Sha256 h;
    for (const msg::AssetFile& f : manifest) {
        h.Update(f.path);
        h.Update(std::string_view("\0", 1));
        h.Update(std::to_string(f.size));
        h.Update(std::string_view("\0", 1));
        h.Update(DigestHex(f.sha256));
        h.Update("\n");
    }
    return h.Final();
}

}  // namespace lumenfarm
