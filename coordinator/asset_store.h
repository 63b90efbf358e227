// The coordinator's side of shipping a job's files to workers (PROTOCOL.md, "Assets").
//
// At Submit, Admit finds every file of the job's manifest where the loader would look
// for it from here (the scene's folder, then the coordinator's assets folders:
// `coordinator --assets`, else LUMENFARM_ASSETS) and checks its size and SHA-256; a job
// with a file it cannot find or whose content differs is refused, naming the file. So
// the coordinator must be able to read every file of a job it takes (a client on another
// machine needs the same files under the coordinator's --assets). Hashes of files read
// before are remembered by (path, size, modification time), so a scene submitted again
// is not read again.
//
// Serve answers a worker's AssetRequest for a file of the running job, by hash: at most
// codec::kMaxAssetChunkBytes read with pread from the admitted path, sent as the frame
// of an AssetChunk. Nothing is held between requests: the worker's window of requests
// in flight bounds what is queued. A request for a file not in the running job's
// manifest, past its end, or whose file changed (size or modification time) since the
// job was admitted, is answered with an error (no frame).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <tuple>

#include "proto/content_hash.h"
#include "proto/messages.h"

namespace lumenfarm {

class AssetStore {
  public:
    // `assets_path`: colon-separated folders (LUMENFARM_ASSETS when empty).
    explicit AssetStore(std::string assets_path = "")
        : assets_path_(std::move(assets_path)) {}

    // Checks the job's files (see above); throws std::invalid_argument naming the first
    // one that is missing or differs. A job without a manifest passes (nothing to serve).
    void Admit(const msg::Job& job);
    bool Admitted(uint64_t job_id) const { return jobs_.count(job_id) > 0; }
    void Forget(uint64_t job_id) { jobs_.erase(job_id); }

    // The answer to `r` for the running job `running_job`, and its bytes.
    msg::AssetChunk Serve(uint64_t running_job, const msg::AssetRequest& r,
                          std::string& bytes) const;

    uint64_t bytes_served() const { return bytes_served_; }

  private:
    struct Source {
        std::string path;
        uint64_t size = 0;
        int64_t mtime_ns = 0;  // when admitted: a file changed since is not served
    };
    Sha256Digest HashOf(const std::string& path, uint64_t& size, int64_t& mtime_ns);

    std::string assets_path_;
    std::map<uint64_t, std::map<Sha256Digest, Source>> jobs_;  // job id -> hash -> file
    // (path, size, mtime ns) -> hash of files read before.
    std::map<std::tuple<std::string, uint64_t, int64_t>, Sha256Digest> known_;
    mutable uint64_t bytes_served_ = 0;
};

}  // namespace lumenfarm
