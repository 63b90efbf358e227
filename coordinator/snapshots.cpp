#include "coordinator/snapshots.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "core/image_io.h"

namespace lumenfarm {

namespace fs = std::filesystem;

std::vector<double> ParseSnapshotTimes(const std::string& spec) {
    std::vector<double> times;
    if (spec.rfind("pow2:", 0) == 0) {
        const std::string k = spec.substr(5);
        size_t used = 0;
        int n = -1;
        try {
            n = std::stoi(k, &used);
        } catch (const std::exception&) {
            used = 0;
        }
        if (k.empty() || used != k.size() || n < 0 || n > 29)
            throw std::invalid_argument("'" + spec +
                                        "': pow2:K needs an integer K in [0, 29]");
        for (int i = 0; i <= n; ++i) times.push_back(std::ldexp(1.0, i));
        return times;
    }
    size_t start = 0;
    while (start <= spec.size()) {
        const size_t end = std::min(spec.find(',', start), spec.size());
        const std::string v = spec.substr(start, end - start);
        size_t used = 0;
        double t = 0;
        try {
            t = std::stod(v, &used);
        } catch (const std::exception&) {
            used = 0;
        }
        if (v.empty() || used != v.size() || !(t > 0 && t < 1e9))
            throw std::invalid_argument("'" + v +
                                        "' is not a time in seconds in (0, 1e9) (give "
                                        "T1,T2,... or pow2:K)");
        if (!times.empty() && t <= times.back())
            throw std::invalid_argument("times must ascend ('" + v + "' after " +
                                        std::to_string(times.back()) + ")");
        times.push_back(t);
        start = end + 1;
    }
    return times;
}

void CheckSnapshotDir(const std::string& dir) {
    if (dir.empty()) throw std::invalid_argument("an empty folder name");
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (!fs::is_directory(dir, ec))
        throw std::invalid_argument(dir + " is not a folder and cannot be made one" +
                                    (ec ? " (" + ec.message() + ")" : std::string()));
    const std::string probe = (fs::path(dir) / ".lumenfarm-probe").string();
    std::FILE* f = std::fopen(probe.c_str(), "wb");
    if (!f)
        throw std::invalid_argument(dir + ": cannot create a file there (" +
                                    std::strerror(errno) + ")");
    std::fclose(f);
    fs::remove(probe, ec);
}

SnapshotWriter::SnapshotWriter(std::string dir, std::vector<double> times,
                               double elapsed_before)
    : dir_(std::move(dir)), times_(std::move(times)) {
    if (elapsed_before <= 0) return;
    // Resumed: keep what an earlier run wrote, and skip the times it passed.
    while (next_ < times_.size() && times_[next_] <= elapsed_before) ++next_;
    std::ifstream in(fs::path(dir_) / "snapshots.json");
    if (!in) return;
    nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
    if (j.is_array()) entries_ = std::move(j);
}

bool SnapshotWriter::Write(double seconds, const Film& film,
                           const std::optional<ErrorEstimate>& est) {
    double requested = 0;
    while (Due(seconds)) requested = times_[next_++];
    char name[32];
    std::snprintf(name, sizeof(name), "snapshot-%03zu.exr", entries_.size());
    const fs::path exr = fs::path(dir_) / name;
    const fs::path list = fs::path(dir_) / "snapshots.json";
    try {
        // WriteEXR picks nothing from the name; the temporary keeps .exr anyway.
        const std::string tmp = (fs::path(dir_) / (std::string(".tmp-") + name)).string();
        WriteEXR(tmp, ImageRGB{film.width(), film.height(), film.MeanRGB()},
                 ExrCompression::kNone);
        fs::rename(tmp, exr);
        nlohmann::json e = {{"index", entries_.size()},
                            {"seconds", seconds},
                            {"requested_seconds", requested},
                            {"iterations", film.iterations()},
                            {"file", name},
                            {"error_estimate_rel_mse", nullptr},
                            {"error_estimate_rmse", nullptr}};
        if (est) {
            e["error_estimate_rel_mse"] = est->rel_mse;
            e["error_estimate_rmse"] = est->rmse;
        }
        nlohmann::json next = entries_;
        next.push_back(std::move(e));
        const std::string tmp_list = (fs::path(dir_) / ".tmp-snapshots.json").string();
        {
            std::ofstream out(tmp_list, std::ios::trunc);
            out << next.dump(1) << "\n";
            out.close();
            if (!out) throw std::runtime_error(tmp_list + ": cannot write");
        }
        fs::rename(tmp_list, list);
        entries_ = std::move(next);
    } catch (const std::exception& e) {
        spdlog::error("snapshot at {:.2f} s not written: {}", seconds, e.what());
        return false;
    }
    spdlog::info("snapshot {} at {:.2f} s ({} iterations): {}", entries_.size() - 1,
                 seconds, film.iterations(), exr.string());
    return true;
}

}  // namespace lumenfarm
