// Fetching a job's missing files from the coordinator (PROTOCOL.md, "Assets"): the
// worker's side of the transfer, without a socket or a clock (the session sends the
// requests it returns and hands it the chunks that come back).
//
// Files are asked for by SHA-256 in chunks of at most `chunk_bytes` (4 MiB), with at
// most `window` requests in flight (4), so at most window x chunk_bytes of file data is
// queued between the two processes, whatever the files' sizes. Each chunk is written at
// its offset into the file's temporary path in the cache; a file whose bytes have all
// come is checked (size and hash) and renamed into the cache (AssetCache::Commit). A
// chunk with an error, one that does not match an outstanding request, or a download
// whose hash differs ends the fetch with a reason that names the file.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "proto/messages.h"
#include "worker/asset_cache.h"

namespace lumenfarm {

struct FetchConfig {
    uint32_t window = 4;              // requests in flight
    uint32_t chunk_bytes = 4u << 20;  // bytes per request (at most kMaxAssetChunkBytes)
};

class AssetFetcher {
  public:
    AssetFetcher(AssetCache& cache, FetchConfig config = {});
    ~AssetFetcher() { Cancel(); }

    // Starts fetching `files` (duplicates by hash are fetched once) for `job_id`;
    // returns the first requests. Cancels any fetch in progress.
    std::vector<msg::AssetRequest> Begin(uint64_t job_id,
                                         std::vector<msg::AssetFile> files);
    // A chunk from the coordinator and its bytes: returns the next requests.
    std::vector<msg::AssetRequest> OnChunk(const msg::AssetChunk& c,
                                           std::string_view data);
    // Drops the fetch in progress and its temporary files.
    void Cancel();

    bool active() const { return active_; }
    bool done() const {
        return active_ && error_.empty() && next_ == files_.size() &&
               outstanding_.empty();
    }
    const std::string& error() const { return error_; }
    uint64_t bytes_received() const { return bytes_; }
    size_t files() const { return files_.size(); }

  private:
    struct File {
        msg::AssetFile f;
        std::string temp;
        int fd = -1;
        uint64_t requested = 0, received = 0;
    };
    std::vector<msg::AssetRequest> Refill();
    void Fail(const std::string& why);
    bool Finish(File& file);

    AssetCache& cache_;
    FetchConfig cfg_;
    bool active_ = false;
    uint64_t job_id_ = 0;
    std::vector<File> files_;
    size_t next_ = 0;  // files_[next_] is the first not fully requested
    std::map<std::pair<Sha256Digest, uint64_t>, std::pair<size_t, uint32_t>>
        outstanding_;  // (hash, offset) -> (file index, length)
    std::string error_;
    uint64_t bytes_ = 0;
};

}  // namespace lumenfarm
