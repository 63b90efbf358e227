#include "worker/asset_fetch.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <set>

namespace lumenfarm {

AssetFetcher::AssetFetcher(AssetCache& cache, FetchConfig config)
    : cache_(cache), cfg_(config) {
    cfg_.window = std::max<uint32_t>(1, cfg_.window);
    cfg_.chunk_bytes = std::clamp<uint32_t>(cfg_.chunk_bytes, 1, 4u << 20);
}

void AssetFetcher::Cancel() {
    for (File& file : files_) {
        if (file.fd >= 0) close(file.fd);
        file.fd = -1;
        if (!file.temp.empty()) {
            std::error_code ec;
            std::filesystem::remove(file.temp, ec);
        }
    }
    files_.clear();
    outstanding_.clear();
    next_ = 0;
    active_ = false;
    error_.clear();
    bytes_ = 0;
}

void AssetFetcher::Fail(const std::string& why) {
    if (error_.empty()) error_ = why;
    outstanding_.clear();
}

std::vector<msg::AssetRequest> AssetFetcher::Begin(uint64_t job_id,
                                                   std::vector<msg::AssetFile> files) {
    Cancel();
    active_ = true;
    job_id_ = job_id;
    std::set<Sha256Digest> seen;
    for (msg::AssetFile& f : files)
        if (seen.insert(f.sha256).second) files_.push_back(File{std::move(f)});
    for (File& file : files_) {
        try {
            file.temp = cache_.TempPath(file.f);
        } catch (const std::exception& e) {
            Fail(e.what());
            return {};
        }
        file.fd = open(file.temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
        if (file.fd < 0) {
            Fail("cannot write " + file.temp + " (see worker --cache)");
            return {};
        }
    }
    return Refill();
}

// Requests chunks until `window` are in flight; a file with nothing to ask for (empty)
// is finished here.
std::vector<msg::AssetRequest> AssetFetcher::Refill() {
    std::vector<msg::AssetRequest> out;
    while (error_.empty() && next_ < files_.size() && outstanding_.size() < cfg_.window) {
        File& file = files_[next_];
        if (file.requested >= file.f.size) {
            if (file.f.size == 0 && !Finish(file)) return {};
            ++next_;
            continue;
        }
        const uint32_t n =
            uint32_t(std::min<uint64_t>(cfg_.chunk_bytes, file.f.size - file.requested));
        out.push_back(msg::AssetRequest{job_id_, file.f.sha256, file.requested, n});
        outstanding_[{file.f.sha256, file.requested}] = {next_, n};
        file.requested += n;
    }
    return out;
}

// All of the file's bytes are in: check and store it.
bool AssetFetcher::Finish(File& file) {
    if (close(file.fd) != 0) {
        file.fd = -1;
        Fail("cannot write " + file.temp);
        return false;
    }
    file.fd = -1;
    try {
        cache_.Commit(file.temp, file.f);
    } catch (const std::exception& e) {
        Fail(e.what());
        return false;
    }
    file.temp.clear();
    return true;
}

std::vector<msg::AssetRequest> AssetFetcher::OnChunk(const msg::AssetChunk& c,
                                                     std::string_view data) {
    if (!active_ || !error_.empty() || c.job_id != job_id_) return {};
    const auto it = outstanding_.find({c.sha256, c.offset});
    if (it == outstanding_.end()) return {};  // late, of a cancelled fetch
    File& file = files_[it->second.first];
    const uint32_t expected = it->second.second;
    outstanding_.erase(it);
    if (!c.error.empty()) {
        Fail(file.f.path + ": the coordinator cannot send it: " + c.error);
        return {};
    }
    if (c.file_size != file.f.size || data.size() != expected) {
        Fail(file.f.path + ": the coordinator sent " + std::to_string(data.size()) +
             " bytes at offset " + std::to_string(c.offset) + " of a " +
             std::to_string(c.file_size) + "-byte file; expected " +
             std::to_string(expected) + " of " + std::to_string(file.f.size));
        return {};
    }
    size_t done = 0;
    while (done < data.size()) {
        const ssize_t k = pwrite(file.fd, data.data() + done, data.size() - done,
                                 off_t(c.offset + done));
        if (k <= 0) {
            Fail("cannot write " + file.temp + " (disk full? see worker --cache)");
            return {};
        }
        done += size_t(k);
    }
    file.received += data.size();
    bytes_ += data.size();
    if (file.received == file.f.size && !Finish(file)) return {};
    return Refill();
}

}  // namespace lumenfarm
