#include "coordinator/outputs.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <functional>
#include <optional>

#include "coordinator/local_render.h"
#include "core/image_io.h"
#include "util/usage_error.h"

namespace lumenfarm {

namespace fs = std::filesystem;

namespace {

std::string Lower(std::string s) {
    for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
    return s;
}

std::string Ext(const std::string& path) {
    return Lower(fs::path(path).extension().string());
}

std::string WithExt(const std::string& path, const char* ext) {
    return fs::path(path).replace_extension(ext).string();
}

// The file a path names, absolute and through symlinks, also a link to a file not yet
// made (weakly_canonical alone leaves a dangling last link as it is).
fs::path Resolved(const std::string& path) {
    std::error_code ec;
    fs::path p = fs::absolute(path, ec);
    for (int hops = 0; hops < 40 && fs::is_symlink(p, ec); ++hops) {
        const fs::path to = fs::read_symlink(p, ec);
        if (ec) break;
        p = to.is_absolute() ? to : p.parent_path() / to;
    }
    const fs::path c = fs::weakly_canonical(p, ec);
    return ec ? p : c;
}

std::optional<struct stat> Stat(const fs::path& p) {
    struct stat st {};
    if (::stat(p.c_str(), &st) != 0) return std::nullopt;
    return st;
}

const char* KindOf(mode_t m) {
    if (S_ISDIR(m)) return "a folder";
    if (S_ISCHR(m) || S_ISBLK(m)) return "a device";
    if (S_ISFIFO(m)) return "a FIFO";
    if (S_ISSOCK(m)) return "a socket";
    return "not a regular file";
}

struct Output {
    std::string label;  // how the user named it: "--out a.exr", "the PNG preview of ..."
    std::string path;
};

void CheckWritable(const Output& o) {
    const fs::path target = Resolved(o.path);
    if (const auto st = Stat(target)) {
        if (!S_ISREG(st->st_mode))
            throw UsageError(o.label + " is " + KindOf(st->st_mode) +
                             ", not a regular file; give a file path");
        if (access(target.c_str(), W_OK) != 0)
            throw UsageError(o.label + ": the existing file " + target.string() +
                             " is not writable (" + std::strerror(errno) + ")");
    }
    const fs::path dir = target.parent_path();
    const auto dst = Stat(dir);
    if (!dst)
        throw UsageError(o.label + ": the folder " + dir.string() + " does not exist");
    if (!S_ISDIR(dst->st_mode))
        throw UsageError(o.label + ": " + dir.string() + " is not a folder");
    // Permissions are not the whole story (read-only mounts, ACLs, quotas): try it.
    std::string probe = (dir / ".lumenfarm-probe-XXXXXX").string();
    const int fd = mkstemp(probe.data());
    if (fd < 0)
        throw UsageError(o.label + ": cannot create a file in the folder " +
                         dir.string() + " (" + std::strerror(errno) + ")");
    close(fd);
    unlink(probe.c_str());
}

bool SameFile(const std::string& a, const std::string& b) {
    const fs::path ra = Resolved(a), rb = Resolved(b);
    if (ra == rb) return true;
    const auto sa = Stat(ra), sb = Stat(rb);  // hard links: one inode, two names
    return sa && sb && sa->st_dev == sb->st_dev && sa->st_ino == sb->st_ino;
}

std::vector<Output> Named(const OutputPlan& plan, const std::string& out,
                          const std::string& report) {
    std::vector<Output> v;
    if (!plan.exr.empty()) {
        v.push_back({"--out " + out, plan.exr});
        v.push_back(
            {"the PNG preview of --out " + out + " (" + plan.png + ")", plan.png});
    } else {
        v.push_back({"--out " + out, plan.png});
    }
    v.push_back({report.empty()
                     ? "the report beside --out " + out + " (" + plan.report + ")"
                     : "--report " + report,
                 plan.report});
    return v;
}

std::string Errno(const std::string& what) { return what + ": " + std::strerror(errno); }

// The mode a new file gets (0666 less the umask), or the existing file's.
mode_t NewFileMode(const fs::path& target) {
    if (const auto st = Stat(target)) return st->st_mode & 07777;
    const mode_t mask = umask(022);
    umask(mask);
    return 0666 & ~mask;
}

// Writes `path` with `write_tmp` (which writes and checks the file named by its argument)
// into a temporary file beside it, syncs it and renames it into place. Throws
// OutputWriteError naming `path`.
using FileWriter = std::function<void(const std::string& tmp)>;

void WriteReplacing(const std::string& path, const FileWriter& write_tmp) {
    const fs::path target = Resolved(path);
    if (const auto st = Stat(target); st && !S_ISREG(st->st_mode))
        throw OutputWriteError(path + " is " + KindOf(st->st_mode) +
                               ", not a regular file");
    const std::string hidden = "." + target.filename().string() + ".tmp-XXXXXX";
    std::string tmp = (target.parent_path() / hidden).string();
    const int fd = mkstemp(tmp.data());
    if (fd < 0) throw OutputWriteError(Errno(path + ": cannot create a file beside it"));
    const bool mode_ok = fchmod(fd, NewFileMode(target)) == 0;
    close(fd);
    try {
        if (!mode_ok) throw OutputWriteError(Errno(path + ": cannot set the file mode"));
        write_tmp(tmp);
        // The data must be on disk before the name points at it.
        const int rfd = open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
        if (rfd < 0 || fsync(rfd) != 0) {
            const std::string e = Errno(path + ": cannot sync");
            if (rfd >= 0) close(rfd);
            throw OutputWriteError(e);
        }
        close(rfd);
        if (std::rename(tmp.c_str(), target.c_str()) != 0)
            throw OutputWriteError(Errno(path + ": cannot rename the file into place"));
    } catch (const OutputWriteError&) {
        unlink(tmp.c_str());
        throw;
    } catch (const std::exception& e) {
        unlink(tmp.c_str());
        throw OutputWriteError(path + ": " + e.what());
    }
}

void WriteAll(const std::string& tmp, const std::string& text, const std::string& path) {
    const int fd = open(tmp.c_str(), O_WRONLY | O_TRUNC | O_CLOEXEC);
    if (fd < 0) throw OutputWriteError(Errno(path + ": cannot open"));
    size_t done = 0;
    while (done < text.size()) {
        const ssize_t n = write(fd, text.data() + done, text.size() - done);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) {
            const std::string e = Errno(path + ": cannot write the report");
            close(fd);
            throw OutputWriteError(e);
        }
        done += size_t(n);
    }
    if (close(fd) != 0) throw OutputWriteError(Errno(path + ": cannot write the report"));
}

// The image writers do not report a failed final flush (core/image_io.cpp), so read the
// file back: a short file fails to decode. Only up to 2^24 pixels (16 Mpixel, 200 MB of
// floats to decode), so the check stays small beside the job's own buffers and within the
// readers' limits; a larger image is checked for being there and not empty.
void CheckImage(const std::string& tmp, const ImageRGB& image, const std::string& path) {
    if (uint64_t(image.width) * uint64_t(image.height) > (uint64_t(1) << 24)) {
        std::error_code ec;
        const auto size = std::filesystem::file_size(tmp, ec);
        if (ec || size == 0) throw OutputWriteError(path + ": the written file is empty");
        return;
    }
    const Image back = ReadImage(tmp);
    if (back.width != image.width || back.height != image.height)
        throw OutputWriteError(path + ": the written file reads back as " +
                               std::to_string(back.width) + "x" +
                               std::to_string(back.height));
}

}  // namespace

std::vector<std::string> OutputPlan::files() const {
    std::vector<std::string> v;
    if (!exr.empty()) v.push_back(exr);
    v.push_back(png);
    v.push_back(report);
    return v;
}

OutputPlan PlanOutputNames(const std::string& out, const std::string& report) {
    OutputPlan plan;
    if (out.empty()) throw UsageError("--out: give a file name (NAME.exr or NAME.png)");
    const std::string ext = Ext(out);
    if (ext == ".exr") {
        plan.exr = out;
        plan.png = WithExt(out, ".png");
    } else if (ext == ".png") {
        plan.png = out;
    } else {
        throw UsageError("--out " + out + ": unknown image format '" + ext +
                         "' (known: .exr, linear EXR plus a PNG preview beside it; .png, "
                         "PNG only)");
    }
    if (report.empty()) {
        plan.report = WithExt(out, ".json");
    } else {
        if (Ext(report) != ".json")
            throw UsageError("--report " + report +
                             ": the report is JSON; give a name ending "
                             "in .json");
        plan.report = report;
    }
    return plan;
}

OutputPlan PlanOutputs(const std::string& out, const std::string& report,
                       const std::string& scene_path) {
    const OutputPlan plan = PlanOutputNames(out, report);
    const std::vector<Output> named = Named(plan, out, report);
    for (size_t i = 0; i < named.size(); ++i) {
        if (!scene_path.empty() && SameFile(named[i].path, scene_path))
            throw UsageError(named[i].label + " would overwrite the scene file " +
                             scene_path + " (choose another --out or --report)");
        for (size_t j = 0; j < i; ++j)
            if (SameFile(named[i].path, named[j].path))
                throw UsageError(named[j].label + " and " + named[i].label +
                                 " are the same file (choose another --out or --report)");
    }
    for (const Output& o : named) CheckWritable(o);
    return plan;
}

OutputPlan PlanOutputs(const RenderJob& job) {
    return PlanOutputs(job.out, job.report, job.scene_path);
}

std::vector<std::string> WriteOutputs(const OutputPlan& plan, const Film& film,
                                      nlohmann::json report) {
    const ImageRGB image{film.width(), film.height(), film.MeanRGB()};
    std::vector<std::string> written;
    std::string failure;
    const auto attempt = [&](const std::string& path, const FileWriter& write_tmp) {
        try {
            WriteReplacing(path, write_tmp);
            written.push_back(path);
        } catch (const OutputWriteError& e) {
            if (failure.empty()) failure = e.what();
        }
    };
    if (!plan.exr.empty())
        attempt(plan.exr, [&](const std::string& tmp) {
            WriteEXR(tmp, image);
            CheckImage(tmp, image, plan.exr);
        });
    attempt(plan.png, [&](const std::string& tmp) {
        WritePNG(tmp, image);
        CheckImage(tmp, image, plan.png);
    });
    // The report lists what is on disk: the images that were written, and itself.
    nlohmann::json files = nlohmann::json::object();
    for (const std::string& w : written) files[w == plan.exr ? "exr" : "png"] = w;
    files["report"] = plan.report;
    report["outputs"] = files;
    const std::string text = report.dump(2) + "\n";
    attempt(plan.report,
            [&](const std::string& tmp) { WriteAll(tmp, text, plan.report); });
    if (!failure.empty())
        throw OutputWriteError(failure + (written.empty()
                                              ? "; nothing was written"
                                              : "; wrote only " + JoinPaths(written)));
    return written;
}

std::string JoinPaths(const std::vector<std::string>& paths) {
    std::string s;
    for (const std::string& p : paths) s += (s.empty() ? "" : ", ") + p;
    return s;
}

}  // namespace lumenfarm
