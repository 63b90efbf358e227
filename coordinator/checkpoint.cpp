#include "coordinator/checkpoint.h"

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "proto/codec.h"
#include "proto/content_hash.h"

namespace lumenfarm {

namespace fs = std::filesystem;

namespace {

constexpr char kMagic[8] = {'L', 'F', 'C', 'K', 'P', 'T', '0', '1'};
constexpr int kFormat = 1;

std::string Hex(std::string_view bytes) {
    static const char* const kDigits = "0123456789abcdef";
    std::string out;
    out.reserve(bytes.size() * 2);
    for (const char c : bytes) {
        out.push_back(kDigits[(static_cast<unsigned char>(c) >> 4) & 15]);
        out.push_back(kDigits[static_cast<unsigned char>(c) & 15]);
    }
    return out;
}

std::string Unhex(const std::string& hex, const std::string& path) {
    const auto digit = [&](char c) -> int {
        if (c >= '0' && c <= '9') return c - '0';
        if (c >= 'a' && c <= 'f') return c - 'a' + 10;
        throw CheckpointError(path + ": bad hex in the header");
    };
    if (hex.size() % 2) throw CheckpointError(path + ": bad hex in the header");
    std::string out(hex.size() / 2, '\0');
    for (size_t i = 0; i < out.size(); ++i)
        out[i] = char(digit(hex[2 * i]) * 16 + digit(hex[2 * i + 1]));
    return out;
}

// Writes header and blobs to `path` through a temporary file, fsync and rename.
uint64_t WriteAtomically(const std::string& path, const std::string& header,
                         const std::vector<std::string_view>& blobs) {
    const std::string tmp = path + ".tmp";
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) throw CheckpointError(tmp + ": cannot create: " + std::strerror(errno));
    uint64_t fnv = kFnv1aBasis;  // the checksum, fed piece by piece
    uint64_t written = 0;
    const auto put = [&](std::string_view bytes) {
        fnv = Fnv1a64(bytes, fnv);
        size_t off = 0;
        while (off < bytes.size()) {
            const ssize_t n = ::write(fd, bytes.data() + off, bytes.size() - off);
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0) {
                const std::string why = std::strerror(errno);
                ::close(fd);
                ::unlink(tmp.c_str());
                throw CheckpointError(tmp + ": cannot write: " + why);
            }
            off += size_t(n);
        }
        written += bytes.size();
    };
    const auto put_u64 = [&](uint64_t v) {
        char b[8];
        std::memcpy(b, &v, 8);  // little-endian host (fixed_film.cpp asserts it)
        put({b, 8});
    };
    put({kMagic, 8});
    put_u64(header.size());
    put(header);
    put_u64(blobs.size());
    for (const std::string_view b : blobs) {
        put_u64(b.size());
        put(b);
    }
    const uint64_t sum = fnv;
    char b[8];
    std::memcpy(b, &sum, 8);
    put({b, 8});
    if (::fsync(fd) != 0 || ::close(fd) != 0) {
        ::unlink(tmp.c_str());
        throw CheckpointError(tmp + ": cannot flush to disk");
    }
    if (::rename(tmp.c_str(), path.c_str()) != 0) {
        ::unlink(tmp.c_str());
        throw CheckpointError(path +
                              ": cannot rename into place: " + std::strerror(errno));
    }
    // Make the rename itself durable.
    const int dfd = ::open(fs::path(path).parent_path().c_str(), O_RDONLY | O_DIRECTORY);
    if (dfd >= 0) {
        ::fsync(dfd);
        ::close(dfd);
    }
    return written;
}

struct Parsed {
    nlohmann::json header;
    std::vector<std::string> blobs;
};

Parsed ReadFile(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw CheckpointError(path + ": cannot open");
    std::ostringstream ss;
    ss << in.rdbuf();
    const std::string data = ss.str();
    size_t pos = 0;
    const auto take = [&](size_t n) -> std::string_view {
        if (data.size() - pos < n) throw CheckpointError(path + ": truncated");
        const std::string_view v(data.data() + pos, n);
        pos += n;
        return v;
    };
    const auto take_u64 = [&]() {
        uint64_t v;
        std::memcpy(&v, take(8).data(), 8);
        return v;
    };
    if (data.size() < 8 + 8 + 8 + 8 || std::memcmp(data.data(), kMagic, 8) != 0)
        throw CheckpointError(path + ": not a lumenfarm checkpoint");
    pos = 8;
    uint64_t stored = 0;
    std::memcpy(&stored, data.data() + data.size() - 8, 8);
    if (Fnv1a64(std::string_view(data.data(), data.size() - 8)) != stored)
        throw CheckpointError(path + ": checksum mismatch");
    Parsed p;
    const uint64_t hn = take_u64();
    if (hn > codec::kMaxHeaderBytes * 4)
        throw CheckpointError(path + ": header too large");
    p.header = nlohmann::json::parse(take(hn), nullptr, false);
    if (p.header.is_discarded() || !p.header.is_object())
        throw CheckpointError(path + ": malformed header");
    const uint64_t k = take_u64();
    if (k > 4) throw CheckpointError(path + ": too many sections");
    for (uint64_t i = 0; i < k; ++i) {
        const uint64_t n = take_u64();
        p.blobs.emplace_back(take(n));
    }
    if (pos != data.size() - 8) throw CheckpointError(path + ": trailing bytes");
    return p;
}

// Only the JSON header (for the index of kept results); no checksum check.
nlohmann::json ReadHeader(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    char magic[8];
    uint64_t n = 0;
    if (!in.read(magic, 8) || std::memcmp(magic, kMagic, 8) != 0 ||
        !in.read(reinterpret_cast<char*>(&n), 8) || n > codec::kMaxHeaderBytes * 4)
        throw CheckpointError(path + ": not a lumenfarm checkpoint");
    std::string h(n, '\0');
    if (!in.read(h.data(), std::streamsize(n)))
        throw CheckpointError(path + ": truncated");
    nlohmann::json j = nlohmann::json::parse(h, nullptr, false);
    if (j.is_discarded() || !j.is_object())
        throw CheckpointError(path + ": malformed header");
    return j;
}

template <class T>
T Field(const nlohmann::json& j, const char* key, const std::string& path) {
    try {
        return j.at(key).get<T>();
    } catch (const nlohmann::json::exception&) {
        throw CheckpointError(path + ": header field '" + key + "' missing or malformed");
    }
}

// "job-12.lfck" -> 12 for `prefix` "job-"; 0 if the name is not of that form.
uint64_t IdOf(const std::string& name, const std::string& prefix) {
    if (name.rfind(prefix, 0) != 0 || name.size() <= prefix.size() + 5 ||
        name.substr(name.size() - 5) != ".lfck")
        return 0;
    const std::string digits =
        name.substr(prefix.size(), name.size() - prefix.size() - 5);
    if (digits.empty() || digits.size() > 19 ||
        !std::all_of(digits.begin(), digits.end(),
                     [](char c) { return c >= '0' && c <= '9'; }))
        return 0;
    return std::stoull(digits);
}

}  // namespace

void WriteJobCheckpoint(const std::string& path, const JobView& job) {
    // The priority travels in the Submit (a field older files lack: priority 0).
    msg::Submit sub{job.plan.job, job.plan.iterations, job.plan.time_budget_s,
                    job.plan.priority};
    nlohmann::json h = {{"kind", "job"},
                        {"format", kFormat},
                        {"job_id", job.plan.job.job_id},
                        {"client", Hex(job.plan.client)},
                        {"submit", Hex(codec::Encode(msg::Message{0, sub}))},
                        {"next_fresh", job.next_fresh},
                        {"elapsed_s", job.elapsed_s},
                        {"done_count", job.done_count}};
    std::vector<std::string_view> blobs;
    if (job.done_bits && job.film && job.done_count > 0) {
        blobs.emplace_back(reinterpret_cast<const char*>(job.done_bits->data()),
                           job.done_bits->size() * sizeof(uint64_t));
        blobs.push_back(job.film->dense());
    }
    WriteAtomically(path, h.dump(), blobs);
}

JobState ReadJobCheckpoint(const std::string& path) {
    const Parsed p = ReadFile(path);
    const nlohmann::json& h = p.header;
    if (Field<std::string>(h, "kind", path) != "job" ||
        Field<int>(h, "format", path) != kFormat)
        throw CheckpointError(path + ": not a job checkpoint of format " +
                              std::to_string(kFormat));
    JobState s;
    msg::Message m;
    try {
        m = codec::Decode(Unhex(Field<std::string>(h, "submit", path), path));
    } catch (const ProtocolError& e) {
        throw CheckpointError(path + ": job: " + e.what());
    }
    const auto* sub = std::get_if<msg::Submit>(&m.body);
    if (!sub) throw CheckpointError(path + ": job: not a Submit");
    s.plan.job = sub->job;
    s.plan.iterations = sub->iterations;
    s.plan.time_budget_s = sub->time_budget_s;
    s.plan.priority = sub->priority;
    s.plan.client = Unhex(Field<std::string>(h, "client", path), path);
    s.plan.job.job_id = Field<uint64_t>(h, "job_id", path);
    if (s.plan.job.job_id == 0 || s.plan.job.job_id != sub->job.job_id)
        throw CheckpointError(path + ": job id disagrees with the job");
    s.next_fresh = Field<uint64_t>(h, "next_fresh", path);
    s.elapsed_s = Field<double>(h, "elapsed_s", path);
    s.done_count = Field<uint64_t>(h, "done_count", path);
    const uint64_t limit =
        s.plan.iterations ? s.plan.iterations : FixedFilm::kMaxIterations;
    if (s.next_fresh > limit || !(s.elapsed_s >= 0 && s.elapsed_s < 1e12))
        throw CheckpointError(path + ": progress out of range");
    if (s.done_count == 0) {
        if (!p.blobs.empty()) throw CheckpointError(path + ": a film without iterations");
        return s;
    }
    if (p.blobs.size() != 2 || p.blobs[0].size() % 8)
        throw CheckpointError(path + ": done set or film missing");
    const std::string& bits = p.blobs[0];
    s.done_bits.resize(bits.size() / 8);
    std::memcpy(s.done_bits.data(), bits.data(), bits.size());
    uint64_t count = 0;
    for (size_t w = 0; w < s.done_bits.size(); ++w) {
        count += uint64_t(std::popcount(s.done_bits[w]));
        // No iteration at or above next_fresh was ever handed out, so none is done.
        for (int b = 0; b < 64; ++b)
            if ((s.done_bits[w] >> b) & 1 && w * 64 + uint64_t(b) >= s.next_fresh)
                throw CheckpointError(path + ": done set beyond the handed-out range");
    }
    if (count != s.done_count)
        throw CheckpointError(path + ": done set disagrees with count");
    const auto& st = s.plan.job.settings;
    if (!FixedFilm::FromDense(p.blobs[1], st.width, st.height, s.done_count, s.film))
        throw CheckpointError(path + ": film of the wrong size or out of range");
    return s;
}

CheckpointStore::CheckpointStore(std::string dir) : dir_(std::move(dir)) {
    std::error_code ec;
    fs::create_directories(dir_, ec);
    if (ec || !fs::is_directory(dir_))
        throw CheckpointError(dir_ + ": cannot create the checkpoint folder");
    for (const auto& e : fs::directory_iterator(dir_)) {
        const uint64_t id = IdOf(e.path().filename().string(), "result-");
        if (!id) continue;
        try {
            const nlohmann::json h = ReadHeader(e.path().string());
            results_[Unhex(Field<std::string>(h, "client", e.path()), e.path())] = id;
        } catch (const CheckpointError& err) {
            spdlog::warn("{}", err.what());
        }
    }
}

std::string CheckpointStore::JobPath(uint64_t id) const {
    return (fs::path(dir_) / ("job-" + std::to_string(id) + ".lfck")).string();
}
std::string CheckpointStore::ResultPath(uint64_t id) const {
    return (fs::path(dir_) / ("result-" + std::to_string(id) + ".lfck")).string();
}

std::vector<JobState> CheckpointStore::LoadJobs() {
    std::vector<JobState> jobs;
    for (const auto& e : fs::directory_iterator(dir_)) {
        const std::string name = e.path().filename().string();
        if (!IdOf(name, "job-")) continue;
        try {
            jobs.push_back(ReadJobCheckpoint(e.path().string()));
        } catch (const CheckpointError& err) {
            spdlog::error("{}; set aside as .bad", err.what());
            std::error_code ec;
            fs::rename(e.path(), e.path().string() + ".bad", ec);
        }
    }
    std::sort(jobs.begin(), jobs.end(), [](const JobState& a, const JobState& b) {
        return a.plan.job.job_id < b.plan.job.job_id;
    });
    return jobs;
}

uint64_t CheckpointStore::Save(const Scheduler& sched, double now) {
    std::vector<uint64_t> live;
    uint64_t bytes = 0;
    sched.ForEachJob(now, [&](const JobView& v) {
        WriteJobCheckpoint(JobPath(v.plan.job.job_id), v);
        live.push_back(v.plan.job.job_id);
        bytes += v.film ? v.film->dense_bytes() : 0;
    });
    for (const auto& e : fs::directory_iterator(dir_)) {
        const uint64_t id = IdOf(e.path().filename().string(), "job-");
        if (id && std::find(live.begin(), live.end(), id) == live.end()) {
            std::error_code ec;
            fs::remove(e.path(), ec);
        }
    }
    return bytes;
}

void CheckpointStore::Forget(uint64_t job_id) {
    std::error_code ec;
    fs::remove(JobPath(job_id), ec);
}

void CheckpointStore::Keep(const std::string& client, const msg::Result& result,
                           std::string_view frame) {
    nlohmann::json h = {{"kind", "result"},
                        {"format", kFormat},
                        {"job_id", result.job_id},
                        {"client", Hex(client)},
                        {"result", Hex(codec::Encode(msg::Message{0, result}))}};
    std::vector<std::string_view> blobs;
    if (!frame.empty()) blobs.push_back(frame);
    try {
        WriteAtomically(ResultPath(result.job_id), h.dump(), blobs);
        results_[client] = result.job_id;
        Forget(result.job_id);
    } catch (const CheckpointError& e) {
        spdlog::error("cannot keep the result of job {}: {}", result.job_id, e.what());
    }
    // Keep the newest kKeptResults.
    std::vector<uint64_t> ids;
    for (const auto& e : fs::directory_iterator(dir_))
        if (const uint64_t id = IdOf(e.path().filename().string(), "result-"))
            ids.push_back(id);
    std::sort(ids.begin(), ids.end());
    for (size_t i = 0; i + kKeptResults < ids.size(); ++i) {
        std::error_code ec;
        fs::remove(ResultPath(ids[i]), ec);
        std::erase_if(results_, [&](const auto& kv) { return kv.second == ids[i]; });
    }
}

bool CheckpointStore::Find(const std::string& client, msg::Result& result,
                           std::string& frame) {
    const auto it = results_.find(client);
    if (it == results_.end()) return false;
    const std::string path = ResultPath(it->second);
    try {
        Parsed p = ReadFile(path);
        if (Unhex(Field<std::string>(p.header, "client", path), path) != client)
            return false;
        const msg::Message m =
            codec::Decode(Unhex(Field<std::string>(p.header, "result", path), path));
        const auto* r = std::get_if<msg::Result>(&m.body);
        if (!r || p.blobs.size() != (r->error.empty() ? 1u : 0u))
            throw CheckpointError(path + ": not a result");
        result = *r;
        frame = r->error.empty() ? std::move(p.blobs[0]) : std::string();
        return true;
    } catch (const std::exception& err) {
        spdlog::warn("{}: {}", path, err.what());
        return false;
    }
}

}  // namespace lumenfarm
