#include "worker/asset_cache.h"

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <stdexcept>

#include "proto/asset_manifest.h"

namespace lumenfarm {

namespace fs = std::filesystem;

AssetCache::AssetCache(std::string dir)
    : dir_(dir.empty() ? DefaultDir() : std::move(dir)) {}

std::string AssetCache::DefaultDir() {
    if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x)
        return std::string(x) + "/lumenfarm";
    if (const char* h = std::getenv("HOME"); h && *h)
        return std::string(h) + "/.cache/lumenfarm";
    return "/tmp/lumenfarm-cache-" + std::to_string(getuid());
}

std::string AssetCache::ObjectPath(const Sha256Digest& d) const {
    return objects_dir() + "/" + DigestHex(d);
}

bool AssetCache::Verify(const msg::AssetFile& f, bool* damaged) const {
    const std::string path = ObjectPath(f.sha256);
    std::error_code ec;
    if (!fs::is_regular_file(path, ec)) return false;
    uint64_t size = 0;
    Sha256Digest d{};
    try {
        d = Sha256File(path, &size);
    } catch (const std::exception&) {
        size = ~uint64_t(0);
    }
    if (size == f.size && d == f.sha256) return true;
    fs::remove(path, ec);
    if (damaged) *damaged = true;
    return false;
}

std::string AssetCache::TempPath(const msg::AssetFile& f) {
    for (const std::string& d : {objects_dir(), dir_ + "/tmp"}) {
        std::error_code ec;
        fs::create_directories(d, ec);
        if (ec)
            throw std::runtime_error("cannot make the cache folder " + d + ": " +
                                     ec.message() + " (see worker --cache)");
    }
    return dir_ + "/tmp/" + DigestHex(f.sha256) + "." + std::to_string(getpid()) + "." +
           std::to_string(++temp_counter_);
}

void AssetCache::Commit(const std::string& temp, const msg::AssetFile& f) const {
    uint64_t size = 0;
    const Sha256Digest d = Sha256File(temp, &size);
    std::error_code ec;
    if (size != f.size || d != f.sha256) {
        fs::remove(temp, ec);
        throw std::runtime_error(
            f.path + ": the downloaded file (" + std::to_string(size) +
            " bytes, SHA-256 " + DigestHex(d) + ") differs from the job's (" +
            std::to_string(f.size) + " bytes, " + DigestHex(f.sha256) + ")");
    }
    fs::rename(temp, ObjectPath(f.sha256), ec);
    if (ec) {
        fs::remove(temp, ec);
        throw std::runtime_error("cannot store " + f.path + " in the cache " +
                                 objects_dir() + ": " + ec.message());
    }
}

std::string AssetCache::MakeJobFolder(
    uint64_t job_id, const std::vector<std::pair<std::string, std::string>>& links) {
    const fs::path dir = fs::path(dir_) / "jobs" /
                         (std::to_string(getpid()) + "-" + std::to_string(job_id));
    std::error_code ec;
    fs::remove_all(dir, ec);
    fs::create_directories(dir, ec);
    if (ec)
        throw std::runtime_error("cannot make the job folder " + dir.string() + ": " +
                                 ec.message());
    for (const auto& [rel, target] : links) {
        const fs::path link = dir / rel;
        fs::create_directories(link.parent_path(), ec);
        fs::create_symlink(fs::absolute(target), link, ec);
        if (ec)
            throw std::runtime_error("cannot link " + link.string() + " to " + target +
                                     ": " + ec.message());
    }
    return dir.string();
}

void AssetCache::RemoveJobFolder(uint64_t job_id) {
    std::error_code ec;
    fs::remove_all(fs::path(dir_) / "jobs" /
                       (std::to_string(getpid()) + "-" + std::to_string(job_id)),
                   ec);
}

namespace {

// This worker's own copy of manifest entry `i`, if it is where the loader looks, readable
// under `access` and the same bytes ("" : none).
std::string LocalCopy(const msg::Job& job, size_t i, const std::string& assets_path,
                      const FileAccess& access) {
    const msg::AssetFile& f = job.manifest[i];
    const std::string scene_dir = fs::path(job.scene_path).parent_path().string();
    const std::string found =
        i == 0 ? job.scene_path
               : FirstExisting(AssetCandidates(f.path, scene_dir, assets_path));
    if (found.empty()) return "";
    try {
        CheckInputFile(found, i == 0 ? InputKind::kScene : InputKind::kMesh, access);
        uint64_t size = 0;
        if (Sha256File(found, &size) == f.sha256 && size == f.size) return found;
    } catch (const std::exception&) {
    }
    return "";
}

}  // namespace

JobFiles PlanJobFiles(const msg::Job& job, const std::string& assets_path,
                      const FileAccess& access, AssetCache& cache) {
    JobFiles out;
    std::vector<std::pair<std::string, std::string>> links;
    for (size_t i = 0; i < job.manifest.size(); ++i) {
        const msg::AssetFile& f = job.manifest[i];
        std::string target = LocalCopy(job, i, assets_path, access);
        if (!target.empty()) ++out.local;
        if (target.empty()) {
            out.all_local = false;
            if (!ShippableName(f.path))
                throw SceneError(f.path +
                                 ": this worker's copy is missing or differs, and a file "
                                 "named by an absolute path or with '..' is never "
                                 "shipped; name it relative to the scene's folder or an "
                                 "assets folder");
            bool damaged = false;
            if (cache.Verify(f, &damaged)) {
                target = cache.ObjectPath(f.sha256);
                ++out.cached;
            } else {
                out.missing.push_back(f);
                if (damaged) out.damaged.push_back(f);
                continue;
            }
        }
        if (ShippableName(f.path)) links.emplace_back(f.path, target);
    }
    if (out.all_local || !out.missing.empty()) return out;
    for (const msg::AssetFile& f : job.manifest)
        if (!ShippableName(f.path) && !fs::path(f.path).is_absolute())
            throw SceneError(
                f.path +
                ": a name with '..' cannot be loaded from the job folder the "
                "shipped files are in; name it relative to the scene's "
                "folder or an assets folder");
    const std::string dir = cache.MakeJobFolder(job.job_id, links);
    out.scene_path = dir + "/" + job.manifest[0].path;
    out.assets_path = dir;
    out.access = access;
    out.access.roots.push_back(dir);
    out.access.roots.push_back(cache.objects_dir());
    return out;
}

}  // namespace lumenfarm
