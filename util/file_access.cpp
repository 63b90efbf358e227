#include "util/file_access.h"

#include <cstdlib>
#include <filesystem>
#include <sstream>

namespace lumenfarm {

namespace fs = std::filesystem;

const char* InputKindName(InputKind kind) {
    switch (kind) {
        case InputKind::kScene:
            return "scene";
        case InputKind::kMesh:
            return "mesh";
        case InputKind::kTexture:
            return "texture";
        case InputKind::kEnvMap:
            return "environment map";
    }
    return "input";
}

namespace {
// Whether `path` is `root` or below it, both canonical (compared component by component,
// so that /data/scenes2 is not under /data/scenes).
bool IsUnder(const fs::path& path, const fs::path& root) {
    auto p = path.begin();
    for (auto r = root.begin(); r != root.end(); ++r, ++p) {
        if (r->empty()) continue;  // a trailing separator
        if (p == path.end() || *p != *r) return false;
    }
    return true;
}
}  // namespace

FileAccess SceneAndAssetsAccess(const std::string& scene_path,
                                const std::string& assets_path) {
    FileAccess access;
    fs::path folder = fs::path(scene_path).parent_path();
    access.roots.push_back(folder.empty() ? "." : folder.string());
    std::string list = assets_path;
    if (list.empty())
        if (const char* env = std::getenv("LUMENFARM_ASSETS")) list = env;
    std::stringstream ss(list);
    std::string root;
    while (std::getline(ss, root, ':'))
        if (!root.empty()) access.roots.push_back(root);
    return access;
}

uint64_t CheckInputFile(const std::string& path, InputKind kind,
                        const FileAccess& access) {
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);  // follows symlinks; opens nothing
    if (ec || !fs::exists(st)) {
        if (ec && ec != std::errc::no_such_file_or_directory)
            throw SceneError(path + ": cannot inspect: " + ec.message());
        throw SceneError(path + ": no such file");
    }
    if (fs::is_directory(st))
        throw SceneError(path + " is a folder, not a " + InputKindName(kind) + " file");
    if (!fs::is_regular_file(st))
        throw SceneError(path +
                         ": not a regular file (a device, FIFO or socket), so not a " +
                         InputKindName(kind) + " file");
    const uint64_t size = fs::file_size(path, ec);
    if (ec) throw SceneError(path + ": cannot inspect: " + ec.message());
    if (size > access.MaxBytes(kind))
        throw SceneError(path + ": " + std::to_string(size) +
                         " bytes, more than the limit of " +
                         std::to_string(access.MaxBytes(kind)) + " bytes for a " +
                         InputKindName(kind));
    if (!access.roots.empty()) {
        const fs::path canonical = fs::canonical(path, ec);
        if (ec) throw SceneError(path + ": cannot resolve: " + ec.message());
        std::string list;
        for (const std::string& root : access.roots) {
            list += (list.empty() ? "" : ":") + root;
            std::error_code rec;
            const fs::path r = fs::canonical(root, rec);
            if (!rec && IsUnder(canonical, r)) return size;
        }
        const std::string resolved = canonical.string() == path
                                         ? ""
                                         : " (it resolves to " + canonical.string() + ")";
        throw SceneError(path + " is outside the folders this process serves (" + list +
                         ")" + resolved);
    }
    return size;
}

}  // namespace lumenfarm
