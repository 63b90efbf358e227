#include "coordinator/asset_store.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <stdexcept>

#include "proto/asset_manifest.h"
#include "proto/codec.h"
#include "util/file_access.h"

namespace lumenfarm {

namespace fs = std::filesystem;

namespace {
int64_t MtimeNs(const struct stat& st) {
    return int64_t(st.st_mtim.tv_sec) * 1000000000 + int64_t(st.st_mtim.tv_nsec);
}
}  // namespace

Sha256Digest AssetStore::HashOf(const std::string& path, uint64_t& size,
                                int64_t& mtime_ns) {
    struct stat st {};
    if (stat(path.c_str(), &st) != 0) throw std::runtime_error(path + ": cannot inspect");
    mtime_ns = MtimeNs(st);
    const auto key = std::make_tuple(fs::absolute(path).lexically_normal().string(),
                                     uint64_t(st.st_size), mtime_ns);
    if (const auto it = known_.find(key); it != known_.end()) {
        size = uint64_t(st.st_size);
        return it->second;
    }
    const Sha256Digest d = Sha256File(path, &size);
    if (size == uint64_t(st.st_size)) known_[key] = d;
    return d;
}

void AssetStore::Admit(const msg::Job& job) {
    std::map<Sha256Digest, Source> files;
    const std::string dir = fs::path(job.scene_path).parent_path().string();
    for (size_t i = 0; i < job.manifest.size(); ++i) {
        const msg::AssetFile& f = job.manifest[i];
        const std::vector<std::string> tried =
            i == 0 ? std::vector<std::string>{job.scene_path}
                   : AssetCandidates(f.path, dir, assets_path_);
        const std::string found = FirstExisting(tried);
        const std::string what = i == 0 ? "the scene file" : "file '" + f.path + "'";
        if (found.empty()) {
            std::string msg = "the coordinator cannot find " + what + " (tried";
            for (const std::string& t : tried) msg += " " + t;
            throw std::invalid_argument(
                msg +
                "); it serves the job's files to workers, so it must read them: "
                "give it the assets with --assets or LUMENFARM_ASSETS");
        }
        uint64_t size = 0;
        int64_t mtime_ns = 0;
        Sha256Digest d{};
        try {
            CheckInputFile(found, i == 0 ? InputKind::kScene : InputKind::kMesh,
                           FileAccess{});
            d = HashOf(found, size, mtime_ns);
        } catch (const std::exception& e) {
            throw std::invalid_argument("the coordinator cannot read " + what + ": " +
                                        e.what());
        }
        // The coordinator's own hash is not told: the client names the paths.
        if (d != f.sha256 || size != f.size)
            throw std::invalid_argument("the coordinator's copy of " + what + " (" +
                                        found + ") differs from the client's (" +
                                        std::to_string(f.size) + " bytes, SHA-256 " +
                                        DigestHex(f.sha256) + ")");
        files[d] = Source{found, size, mtime_ns};
    }
    jobs_[job.job_id] = std::move(files);
}

msg::AssetChunk AssetStore::Serve(uint64_t running_job, const msg::AssetRequest& r,
                                  std::string& bytes) const {
    msg::AssetChunk c{r.job_id, r.sha256, r.offset, 0, ""};
    bytes.clear();
    const Source* found = nullptr;
    if (const auto job = jobs_.find(running_job);
        r.job_id == running_job && job != jobs_.end())
        if (const auto src = job->second.find(r.sha256); src != job->second.end())
            found = &src->second;
    if (!found) {
        c.error = "no file with SHA-256 " + DigestHex(r.sha256) + " in running job " +
                  std::to_string(running_job);
        return c;
    }
    const Source& s = *found;
    c.file_size = s.size;
    if (r.offset > s.size) {
        c.error = s.path + ": offset " + std::to_string(r.offset) + " past its end";
        return c;
    }
    const uint64_t n = std::min<uint64_t>(
        {uint64_t(r.length), s.size - r.offset, uint64_t(codec::kMaxAssetChunkBytes)});
    const int fd = open(s.path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        c.error = "the coordinator cannot open " + s.path;
        return c;
    }
    struct stat st {};
    if (fstat(fd, &st) != 0 || uint64_t(st.st_size) != s.size ||
        MtimeNs(st) != s.mtime_ns) {
        close(fd);
        c.error = s.path + " changed since the job was submitted";
        return c;
    }
    bytes.resize(n);
    uint64_t got = 0;
    while (got < n) {
        const ssize_t k = pread(fd, bytes.data() + got, n - got, off_t(r.offset + got));
        if (k <= 0) break;
        got += uint64_t(k);
    }
    close(fd);
    if (got < n) {
        bytes.clear();
        c.error = "the coordinator cannot read " + s.path + " (it shrank?)";
        return c;
    }
    bytes_served_ += n;
    return c;
}

}  // namespace lumenfarm
