// A worker's content-addressed cache of job files (PROTOCOL.md, "Assets"), and the plan
// of where each file of a job comes from.
//
// Layout under the cache folder (`worker --cache DIR`; default $XDG_CACHE_HOME/lumenfarm,
// else ~/.cache/lumenfarm):
//   objects/<sha256 hex>      a file's bytes, named by their SHA-256
//   tmp/<hex>.<pid>.<n>       a download in progress; renamed into objects/ once its
//                             size and hash are checked, removed if they differ
//   jobs/<pid>-<job id>/      the folder a job is loaded from when any of its files
//                             comes from the cache: each path the scene names is a
//                             symlink to the object (or to this worker's own verified
//                             copy), so the scene loader works unchanged
// An object is hashed again every time a job is about to use it: one altered on disk is
// removed and fetched again. Nothing is evicted; the folder may be removed whenever no
// worker using it runs.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "proto/content_hash.h"
#include "proto/messages.h"
#include "util/file_access.h"

namespace lumenfarm {

class AssetCache {
  public:
    explicit AssetCache(std::string dir = "");  // "" : DefaultDir()
    // $XDG_CACHE_HOME/lumenfarm, else $HOME/.cache/lumenfarm, else
    // /tmp/lumenfarm-cache-UID.
    static std::string DefaultDir();
    const std::string& dir() const { return dir_; }
    std::string objects_dir() const { return dir_ + "/objects"; }
    std::string ObjectPath(const Sha256Digest& d) const;

    // Whether objects/ holds `f` (size and SHA-256 checked now). One that differs is
    // removed (and `damaged` set), so that it is fetched again.
    bool Verify(const msg::AssetFile& f, bool* damaged = nullptr) const;
    // A fresh temporary path for downloading `f` (folders made; throws naming them).
    std::string TempPath(const msg::AssetFile& f);
    // Checks the download's size and hash, then renames it into objects/; removes it and
    // throws std::runtime_error naming the file and both hashes if they differ.
    void Commit(const std::string& temp, const msg::AssetFile& f) const;
    // Makes jobs/<pid>-<job_id>/ afresh with `links` (relative path, target) and returns
    // it.
    std::string MakeJobFolder(
        uint64_t job_id, const std::vector<std::pair<std::string, std::string>>& links);
    void RemoveJobFolder(uint64_t job_id);

  private:
    std::string dir_;
    uint64_t temp_counter_ = 0;
};

// Where a job's files come from on this worker.
struct JobFiles {
    std::vector<msg::AssetFile> missing;  // to fetch: absent here, or different
    std::vector<msg::AssetFile> damaged;  // of those, cached objects that were altered
    bool all_local = true;  // every file is this worker's own, where the loader finds it
    size_t local = 0, cached = 0;  // files found here, and in the cache
    // Otherwise, once nothing is missing: the job folder to load the scene from.
    std::string scene_path, assets_path;
    FileAccess access;
};

// Looks for each file of `job.manifest` where the loader would (the job's scene path;
// the scene's folder, then `assets_path` or LUMENFARM_ASSETS), checked under `access` and
// by hash, then in the cache. With nothing missing and not all local, makes the job
// folder. Throws SceneError for a file that cannot be shipped (an absolute name, or one
// with "..") that this worker lacks.
JobFiles PlanJobFiles(const msg::Job& job, const std::string& assets_path,
                      const FileAccess& access, AssetCache& cache);

}  // namespace lumenfarm
