#include "app/study.h"

#include <fcntl.h>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "app/study_plan.h"
#include "coordinator/local_render.h"
#if __has_include("core/error_metrics.h")
#include "core/error_metrics.h"
#endif
#include "core/image_io.h"
#include "proto/content_hash.h"
#include "worker/device.h"

namespace lumenfarm {

#if __has_include("core/error_metrics.h")
// The live error estimate's metrics (`lumenfarm compare`) are the one implementation.
ImageErrors CompareImages(const std::vector<float>& image,
                          const std::vector<float>& ref) {
    if (image.size() != ref.size() || image.empty())
        throw std::runtime_error("the image and the reference differ in size");
    const ImageDifference d = CompareImages(image.data(), ref.data(), image.size());
    return ImageErrors{d.rmse, d.rel_mse, d.max_abs_diff};
}
#else
// Until core/error_metrics.h exists: the same definitions, here.
ImageErrors CompareImages(const std::vector<float>& image,
                          const std::vector<float>& ref) {
    if (image.size() != ref.size() || image.empty())
        throw std::runtime_error("the image and the reference differ in size");
    ImageErrors e;
    double se = 0, rel = 0;
    for (size_t i = 0; i < image.size(); ++i) {
        const double d = double(image[i]) - double(ref[i]);
        se += d * d;
        rel += d * d / (double(ref[i]) * ref[i] + 0.01);
        e.max_abs = std::max(e.max_abs, std::abs(d));
    }
    e.rmse = std::sqrt(se / double(image.size()));
    e.rel_mse = rel / double(image.size());
    return e;
}
#endif

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

double Now() {
    return std::chrono::duration<double>(Clock::now().time_since_epoch()).count();
}

// The columns of runs.csv, in order (docs/study.md says what each holds).
const std::vector<std::string> kRunColumns = {"experiment",       "scene",
                                              "algorithm",        "layout",
                                              "devices",          "threads",
                                              "max_depth",        "rr_depth",
                                              "radius",           "alpha",
                                              "varied",           "width",
                                              "height",           "budget_s",
                                              "iterations",       "seconds",
                                              "iterations_per_s", "rays_per_s",
                                              "peak_rss_bytes",   "rmse",
                                              "rel_mse",          "estimate_rel_mse",
                                              "emulated",         "kbest",
                                              "selected",         "repeat",
                                              "machine"};
const std::vector<std::string> kErrorColumns = {
    "scene",          "algorithm",      "seconds",  "iterations",
    "rmse",           "rel_mse",        "estimate", "reference_rel_mse",
    "reference_rmse", "target_rel_mse", "budget_s"};

std::string Csv(const std::string& v) {
    if (v.find_first_of(",\"\n") == std::string::npos) return v;
    std::string out = "\"";
    for (char c : v) out += c == '"' ? std::string("\"\"") : std::string(1, c);
    return out + "\"";
}

std::string Num(double v) {
    char buf[40];
    std::snprintf(buf, sizeof(buf), "%.9g", v);
    return buf;
}

// Settings stored as float: six digits, so 0.003 reads 0.003.
std::string Short(double v) {
    char buf[40];
    std::snprintf(buf, sizeof(buf), "%.6g", v);
    return buf;
}

// One render of the plan.
struct RunSpec {
    std::string experiment, scene, scene_path, algorithm, varied = "base";
    StudyLayout layout;
    StudySettings settings;
    int width = 0, height = 0;
    uint64_t seed = 1;
    double budget_s = 0;             // --time; 0: --iterations
    uint64_t iterations = 0;         // --iterations
    std::string out_exr;             // "" : the study's runs/ folder
    std::vector<std::string> extra;  // more render flags
};

// What a run's report says, and its error against the reference where one exists.
struct RunResult {
    json report;
    std::string exr;
    double rmse = -1, rel_mse = -1, estimate = -1;
};

struct Reference {
    std::vector<float> rgb;
    int width = 0, height = 0;
    double noise_rel_mse = 0, noise_rmse = 0;
};

std::vector<std::string> RenderArgs(const RunSpec& r, const std::string& exr,
                                    const std::string& report) {
    std::vector<std::string> a = {"lumenfarm", "render", r.scene_path,          "--algo",
                                  r.algorithm, "--seed", std::to_string(r.seed)};
    if (r.width > 0)
        a.insert(a.end(), {"--width", std::to_string(r.width), "--height",
                           std::to_string(r.height)});
    const StudySettings& s = r.settings;
    if (s.max_depth > 0) a.insert(a.end(), {"--max-depth", std::to_string(s.max_depth)});
    if (s.rr_depth > 0) a.insert(a.end(), {"--rr-depth", std::to_string(s.rr_depth)});
    if (s.radius > 0) a.insert(a.end(), {"--radius", Num(s.radius)});
    if (s.alpha > 0) a.insert(a.end(), {"--alpha", Num(s.alpha)});
    if (r.budget_s > 0)
        a.insert(a.end(), {"--time", Num(r.budget_s)});
    else
        a.insert(a.end(), {"--iterations", std::to_string(r.iterations)});
    if (r.layout.devices.empty()) {
        a.push_back("--in-process");
    } else {
        std::string devices;
        for (const std::vector<int>& d : r.layout.devices)
            devices += (devices.empty() ? "" : ":") + FormatCoreList(d);
        // One iteration of a large scene may take minutes on a small machine: the run's
        // own timeout bounds it, not the farm's lease (60 s by default).
        a.insert(a.end(), {"--devices", devices, "--lease-ms", "86400000"});
    }
    if (r.layout.threads > 0)
        a.insert(a.end(), {"--threads", std::to_string(r.layout.threads)});
    a.insert(a.end(), r.extra.begin(), r.extra.end());
    a.insert(a.end(), {"--out", exr, "--report", report, "--no-progress"});
    return a;
}

// Runs `args` (this binary) with output to `log`; waits at most `timeout_s`. Returns the
// exit status, or -1 after a timeout (the child is killed).
int RunChild(const std::string& self, const std::vector<std::string>& args,
             const std::string& log, double timeout_s) {
    std::vector<char*> argv;
    for (const std::string& s : args) argv.push_back(const_cast<char*>(s.c_str()));
    argv.push_back(nullptr);
    const pid_t parent = getpid();
    const pid_t pid = fork();
    if (pid < 0) throw std::runtime_error("cannot start a render process");
    if (pid == 0) {
        prctl(PR_SET_PDEATHSIG, SIGKILL);
        if (getppid() != parent) _exit(1);
        const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (fd >= 0) {
            dup2(fd, 1);
            dup2(fd, 2);
            close(fd);
        }
        execv(self.c_str(), argv.data());
        _exit(127);
    }
    const double until = Now() + timeout_s;
    bool signalled = false;
    while (true) {
        int status = 0;
        if (waitpid(pid, &status, WNOHANG) == pid)
            return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        if (g_stop_requested.load() && !signalled) {  // the child stops and writes
            kill(pid, SIGTERM);
            signalled = true;
        }
        if (Now() > until) {
            kill(pid, SIGKILL);
            waitpid(pid, &status, 0);
            return -1;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
}

std::string ReferenceKey(const RunSpec& r, const ReferencePlan& p) {
    std::string text = HashHex(HashFile(r.scene_path)) + "|" + std::to_string(r.width) +
                       "x" + std::to_string(r.height) + "|" + p.algorithm + "|" +
                       Num(p.budget_s) + "|" + std::to_string(r.settings.max_depth) +
                       "|" + std::to_string(r.settings.rr_depth) + "|" +
                       Num(r.settings.radius) + "|" + Num(r.settings.alpha) + "|" +
                       std::to_string(r.seed);
    return r.scene + "-" + HashHex(Fnv1a64(text));
}

void WriteCsv(const std::string& path, const std::vector<std::string>& columns,
              const std::vector<std::vector<std::string>>& rows) {
    const std::string tmp = path + ".tmp";
    {
        std::ofstream out(tmp);
        for (size_t i = 0; i < columns.size(); ++i) out << (i ? "," : "") << columns[i];
        out << "\n";
        for (const auto& row : rows) {
            for (size_t i = 0; i < row.size(); ++i) out << (i ? "," : "") << Csv(row[i]);
            out << "\n";
        }
        if (!out) throw std::runtime_error(path + ": cannot write");
    }
    fs::rename(tmp, path);
}

std::string FormatDuration(double s) {
    char buf[32];
    if (s >= 3600)
        std::snprintf(buf, sizeof(buf), "%dh%02dm", int(s / 3600), int(s / 60) % 60);
    else if (s >= 60)
        std::snprintf(buf, sizeof(buf), "%dm%02ds", int(s / 60), int(s) % 60);
    else
        std::snprintf(buf, sizeof(buf), "%.0fs", s);
    return buf;
}

double Get(const json& j, const char* key) {
    auto it = j.find(key);
    return it != j.end() && it->is_number() ? it->get<double>() : 0.0;
}

class Study {
  public:
    Study(StudyPlan plan, std::string out, std::string refs, std::string self)
        : plan_(std::move(plan)),
          out_(std::move(out)),
          refs_(std::move(refs)),
          self_(std::move(self)),
          machine_(DescribeMachine()) {}
    int Run(bool dry_run);

  private:
    RunSpec Base(const StudyScene& scene, const std::string& algorithm,
                 const std::string& experiment) const;
    std::vector<const StudyScene*> Scenes(const std::vector<std::string>& names) const;
    const std::vector<std::string>& Algorithms(const std::vector<std::string>& a) const {
        return a.empty() ? plan_.algorithms : a;
    }
    void CountPlanned();
    std::vector<const StudyScene*> ReferenceScenes() const;
    bool Stopped() const { return g_stop_requested.load(); }
    RunResult Execute(const RunSpec& r);
    void Progress(const RunSpec& r, const RunResult& res);
    std::vector<std::string> Row(const RunSpec& r, const RunResult& res) const;
    void Flush() const;
    void MakeReference(const StudyScene& scene);
    void RunThroughput(const ThroughputPlan& t);
    void RunKBest(const ThroughputPlan& t, const RunSpec& base);
    void RunScaling(const ScalingPlan& c);
    void RunLayouts(const ScalingPlan& c, const std::string& experiment,
                    const std::vector<StudyLayout>& ls);
    void RunErrors(const ErrorPlan& e);
    void RunErrorSnapshots(const ErrorPlan& e, const StudyScene& scene,
                           const std::string& algo, const Reference& ref);
    void RunTrade(const TradePlan& t);
    void Plot() const;

    StudyPlan plan_;
    std::string out_, refs_, self_, machine_;
    std::map<std::string, Reference> references_;  // by scene name
    std::vector<std::vector<std::string>> rows_, errors_;
    std::vector<std::string> notes_;
    int planned_ = 0, done_ = 0;
    double planned_budget_ = 0, done_budget_ = 0, start_ = Now();
};

std::vector<const StudyScene*> Study::Scenes(
    const std::vector<std::string>& names) const {
    std::vector<const StudyScene*> out;
    for (const StudyScene& s : plan_.scenes)
        if (names.empty() || std::find(names.begin(), names.end(), s.name) != names.end())
            out.push_back(&s);
    return out;
}

RunSpec Study::Base(const StudyScene& scene, const std::string& algorithm,
                    const std::string& experiment) const {
    RunSpec r;
    r.experiment = experiment;
    r.scene = scene.name;
    r.scene_path = scene.path;
    r.algorithm = algorithm;
    r.settings = plan_.settings;
    r.width = plan_.width;
    r.height = plan_.height;
    r.seed = plan_.seed;
    r.layout = NamedLayout("1p");
    return r;
}

RunResult Study::Execute(const RunSpec& r) {
    const std::string stem = out_ + "/runs/" + [&] {
        char buf[16];
        std::snprintf(buf, sizeof(buf), "%04d", done_ + 1);
        return std::string(buf);
    }();
    RunResult res;
    res.exr = r.out_exr.empty() ? stem + ".exr" : r.out_exr;
    const std::string report = stem + ".json", log = stem + ".log";
    const double timeout =
        plan_.run_timeout_s > 0 ? plan_.run_timeout_s + r.budget_s : 120 + 2 * r.budget_s;
    const int code = RunChild(self_, RenderArgs(r, res.exr, report), log, timeout);
    if (Stopped()) return res;
    if (code != 0)
        throw std::runtime_error(
            "run " + std::to_string(done_ + 1) + " (" + r.experiment + ", " + r.scene +
            ", " + r.algorithm + ") " +
            (code < 0 ? "timed out" : "exited " + std::to_string(code)) +
            "; its log is " + log);
    std::ifstream in(report);
    res.report = json::parse(in, nullptr, false);
    if (res.report.is_discarded()) throw std::runtime_error(report + ": not JSON");
    if (res.report.contains("error_estimate_rel_mse") &&
        res.report["error_estimate_rel_mse"].is_number())  // null: not estimable yet
        res.estimate = Get(res.report, "error_estimate_rel_mse");
    auto ref = references_.find(r.scene);
    if (ref != references_.end() && r.experiment != "reference") {
        const ImageRGB img = ReadEXR(res.exr);
        if (img.width == ref->second.width && img.height == ref->second.height) {
            const ImageErrors e = CompareImages(img.rgb, ref->second.rgb);
            res.rmse = e.rmse;
            res.rel_mse = e.rel_mse;
        }
    }
    if (!plan_.keep_images && r.out_exr.empty()) {
        std::error_code ec;
        fs::remove(res.exr, ec);
        fs::remove(fs::path(res.exr).replace_extension(".png"), ec);
    }
    Progress(r, res);
    return res;
}

void Study::Progress(const RunSpec& r, const RunResult& res) {
    ++done_;
    done_budget_ += r.budget_s;
    const double elapsed = Now() - start_;
    // Left: the budgets still planned plus this study's overhead per run so far.
    const double overhead = std::max(0.0, (elapsed - done_budget_) / done_);
    const int left_runs = std::max(0, planned_ - done_);
    const double left =
        std::max(0.0, planned_budget_ - done_budget_) + overhead * left_runs;
    std::string err;
    if (res.rel_mse >= 0) err = ", rel. MSE " + Num(res.rel_mse);
    std::fprintf(stderr,
                 "study: [%d/%d] %s %s %s %s%s: %s it in %.2f s (%.1f it/s)%s; "
                 "about %s left\n",
                 done_, std::max(planned_, done_), r.experiment.c_str(), r.scene.c_str(),
                 r.algorithm.c_str(), r.layout.name.c_str(),
                 r.varied == "base" ? "" : (" " + r.varied).c_str(),
                 Num(Get(res.report, "iterations")).c_str(),
                 Get(res.report, "wall_seconds"),
                 Get(res.report, "iterations_per_second"), err.c_str(),
                 FormatDuration(left).c_str());
}

std::vector<std::string> Study::Row(const RunSpec& r, const RunResult& res) const {
    const json& rep = res.report;
    const json s = rep.value("settings", json::object());
    const auto opt = [](double v) { return v >= 0 ? Num(v) : std::string(); };
    const int threads = int(Get(s, "threads"));
    return {r.experiment,
            r.scene,
            r.algorithm,
            r.layout.name,
            DevicesText(r.layout),
            std::to_string(threads),
            Num(Get(s, "max_depth")),
            Num(Get(s, "rr_depth")),
            Short(Get(s, "radius")),
            Short(Get(s, "alpha")),
            r.varied,
            Num(Get(s, "width")),
            Num(Get(s, "height")),
            r.budget_s > 0 ? Num(r.budget_s) : "",
            Num(Get(rep, "iterations")),
            Num(Get(rep, "wall_seconds")),
            Num(Get(rep, "iterations_per_second")),
            Num(Get(rep, "rays_per_second")),
            Num(Get(rep, "peak_rss_bytes")),
            opt(res.rmse),
            opt(res.rel_mse),
            opt(res.estimate),
            r.layout.emulated ? "true" : "false",
            "",
            "",
            "",
            machine_};
}

void Study::Flush() const {
    WriteCsv(out_ + "/runs.csv", kRunColumns, rows_);
    WriteCsv(out_ + "/errors.csv", kErrorColumns, errors_);
}

// The reference of a scene at the plan's resolution and settings: two halves of the
// budget with their own seeds, in-process on every allowed core, averaged by their
// iteration counts; their difference gives the reference's own error. Cached by key.
void Study::MakeReference(const StudyScene& scene) {
    if (references_.count(scene.name)) return;
    RunSpec r = Base(scene, plan_.reference.algorithm, "reference");
    r.layout = NamedLayout("in-process");
    r.seed = plan_.seed + 1000;
    const std::string dir = refs_ + "/" + ReferenceKey(r, plan_.reference);
    fs::create_directories(dir);
    const std::string meta_path = dir + "/reference.json";
    Reference ref;
    std::ifstream meta_in(meta_path);
    json meta = meta_in ? json::parse(meta_in, nullptr, false) : json();
    if (meta.is_object() && fs::exists(dir + "/reference.exr")) {
        spdlog::info("study: reference for {} from the cache, {}", scene.name, dir);
    } else {
        r.budget_s = plan_.reference.budget_s / 2;
        std::vector<ImageRGB> halves;
        std::vector<double> n;
        for (int h = 0; h < 2; ++h) {
            r.seed = plan_.seed + 1000 + uint64_t(h);
            r.out_exr = dir + "/half-" + std::to_string(h) + ".exr";
            r.varied = "half " + std::to_string(h);
            const RunResult res = Execute(r);
            if (Stopped()) return;
            rows_.push_back(Row(r, res));
            halves.push_back(ReadEXR(r.out_exr));
            n.push_back(Get(res.report, "iterations"));
        }
        ImageRGB avg = halves[0];
        for (size_t i = 0; i < avg.rgb.size(); ++i)
            avg.rgb[i] = float((n[0] * halves[0].rgb[i] + n[1] * halves[1].rgb[i]) /
                               (n[0] + n[1]));
        // |A - B|^2 estimates s^2 (1/n0 + 1/n1); the average's error is s^2 / (n0 + n1).
        const double f = n[0] * n[1] / ((n[0] + n[1]) * (n[0] + n[1]));
        const ImageErrors d = CompareImages(halves[0].rgb, halves[1].rgb);
        WriteEXR(dir + "/reference.exr", avg);
        meta = {
            {"scene", scene.path},
            {"algorithm", r.algorithm},
            {"budget_s", plan_.reference.budget_s},
            {"iterations", n[0] + n[1]},
            {"noise_rmse", std::sqrt(d.rmse * d.rmse * f)},
            {"noise_rel_mse", CompareImages(halves[0].rgb, halves[1].rgb).rel_mse * f},
            {"halves", {dir + "/half-0.exr", dir + "/half-1.exr"}}};
        std::ofstream(meta_path) << meta.dump(2) << "\n";
        Flush();
    }
    const ImageRGB img = ReadEXR(dir + "/reference.exr");
    ref.rgb = img.rgb;
    ref.width = img.width;
    ref.height = img.height;
    ref.noise_rmse = Get(meta, "noise_rmse");
    ref.noise_rel_mse = Get(meta, "noise_rel_mse");
    references_[scene.name] = std::move(ref);
}

// The paper's K-best rule: repeat until the best k runs agree within `agree` (relative
// to the fastest of them), at most max_runs runs. Every run is a row; the k agreeing
// runs are marked selected; kbest says "runs taken/runs agreeing".
void Study::RunKBest(const ThroughputPlan& t, const RunSpec& base) {
    std::vector<std::vector<std::string>> rows;
    std::vector<double> rate;
    size_t first = 0, agreeing = 0;
    std::vector<size_t> order;
    for (int run = 0; run < t.max_runs && !Stopped(); ++run) {
        const RunResult res = Execute(base);
        if (Stopped()) break;
        rows.push_back(Row(base, res));
        rows.back()[25] = std::to_string(run + 1);
        rate.push_back(Get(res.report, "iterations_per_second"));
        order.resize(rate.size());
        for (size_t i = 0; i < order.size(); ++i) order[i] = i;
        std::sort(order.begin(), order.end(),
                  [&](size_t a, size_t b) { return rate[a] > rate[b]; });
        // The fastest window of sorted rates whose spread is within `agree`.
        agreeing = 1;
        for (size_t i = 0; i < order.size(); ++i) {
            size_t j = i;
            while (j + 1 < order.size() &&
                   rate[order[i]] - rate[order[j + 1]] <= t.agree * rate[order[i]])
                ++j;
            if (j - i + 1 > agreeing ||
                (j - i + 1 >= size_t(t.k) && agreeing < size_t(t.k))) {
                agreeing = j - i + 1;
                first = i;
            }
            if (agreeing >= size_t(t.k)) break;
        }
        if (agreeing >= size_t(t.k)) break;
        if (run + 1 < t.max_runs) planned_ += run + 1 >= t.k ? 1 : 0;
    }
    agreeing = std::min(agreeing, size_t(t.k));
    for (size_t i = 0; i < rows.size(); ++i) {
        rows[i][23] = std::to_string(rows.size()) + "/" + std::to_string(agreeing);
        const auto pos = std::find(order.begin(), order.end(), i) - order.begin();
        rows[i][24] = size_t(pos) >= first && size_t(pos) < first + agreeing &&
                              agreeing >= size_t(t.k)
                          ? "true"
                          : "false";
        rows_.push_back(rows[i]);
    }
    Flush();
}

void Study::RunThroughput(const ThroughputPlan& t) {
    for (const StudyScene* scene : Scenes(t.scenes))
        for (const std::string& algo : Algorithms(t.algorithms))
            for (const std::string& layout : t.layouts) {
                if (Stopped()) return;
                RunSpec r = Base(*scene, algo, "throughput");
                r.layout = NamedLayout(layout);
                r.budget_s = t.budget_s;
                RunKBest(t, r);
            }
}

void Study::RunLayouts(const ScalingPlan& c, const std::string& experiment,
                       const std::vector<StudyLayout>& ls) {
    for (const StudyScene* scene : Scenes(c.scenes))
        for (const std::string& algo : Algorithms(c.algorithms))
            for (const StudyLayout& l : ls) {
                if (Stopped()) return;
                RunSpec r = Base(*scene, algo, experiment);
                r.layout = l;
                r.budget_s = c.budget_s;
                const RunResult res = Execute(r);
                if (Stopped()) return;
                rows_.push_back(Row(r, res));
                Flush();
            }
}

std::vector<StudyLayout> SocketLayouts() {
    return {NamedLayout("1p"), NamedLayout("2p")};
}

void Study::RunScaling(const ScalingPlan& c) {
    if (c.threads) RunLayouts(c, "threads", ThreadLayouts());
    if (c.sockets) RunLayouts(c, "sockets", SocketLayouts());
    if (c.devices) RunLayouts(c, "devices", DeviceLayouts(c.max_devices));
    if (c.heterogeneous) {
        std::vector<StudyLayout> ls = HeterogeneousLayouts(notes_);
        if (!ls.empty()) {
            // Against the same cores as one device and as two equal ones.
            ls.insert(ls.begin(), NamedLayout("2p"));
            ls.insert(ls.begin(), NamedLayout("1p"));
            RunLayouts(c, "heterogeneous", ls);
        }
    }
}

// Error over time: one render per point (--time or --iterations), each against the
// scene's reference; a row in runs.csv and in errors.csv.
void Study::RunErrors(const ErrorPlan& e) {
    for (const StudyScene* scene : Scenes(e.scenes)) {
        MakeReference(*scene);
        if (Stopped()) return;
        const Reference& ref = references_.at(scene->name);
        for (const std::string& algo : Algorithms(e.algorithms)) {
            if (e.snapshots && !e.seconds.empty()) {
                RunErrorSnapshots(e, *scene, algo, ref);
                continue;
            }
            const size_t points =
                e.seconds.empty() ? e.iterations.size() : e.seconds.size();
            for (size_t p = 0; p < points && !Stopped(); ++p) {
                RunSpec r = Base(*scene, algo, "error");
                r.layout = NamedLayout(e.layout);
                if (e.seconds.empty())
                    r.iterations = e.iterations[p];
                else
                    r.budget_s = e.seconds[p];
                const RunResult res = Execute(r);
                if (Stopped()) return;
                rows_.push_back(Row(r, res));
                errors_.push_back(
                    {scene->name, algo, Num(Get(res.report, "wall_seconds")),
                     Num(Get(res.report, "iterations")), Num(res.rmse), Num(res.rel_mse),
                     res.estimate >= 0 ? Num(res.estimate) : "", Num(ref.noise_rel_mse),
                     Num(ref.noise_rmse), Num(e.target_rel_mse),
                     r.budget_s > 0 ? Num(r.budget_s) : std::to_string(r.iterations)});
                Flush();
            }
        }
    }
}

// Error over time from one render: `--time` the last point, `--snapshot-at` every
// point, each snapshot (snapshots.json) compared with the reference; the snapshot's own
// error estimate is the `estimate` column.
void Study::RunErrorSnapshots(const ErrorPlan& e, const StudyScene& scene,
                              const std::string& algo, const Reference& ref) {
    RunSpec r = Base(scene, algo, "error");
    r.layout = NamedLayout(e.layout);
    r.budget_s = e.seconds.back();
    const std::string dir = out_ + "/runs/snapshots-" + std::to_string(done_ + 1) + "-" +
                            scene.name + "-" + algo;
    std::string at;
    for (double s : e.seconds) at += (at.empty() ? "" : ",") + Num(s);
    // The coordinator's image lags the workers by their flush interval (1 s by default):
    // flush at least four times per first snapshot interval (at most every 50 ms).
    const int flush_ms = std::clamp(int(e.seconds.front() * 250), 50, 1000);
    r.extra = {"--snapshot-at", at, "--snapshot-dir", dir};
    if (!r.layout.devices.empty())
        r.extra.insert(r.extra.end(), {"--flush-ms", std::to_string(flush_ms)});
    const RunResult res = Execute(r);
    if (Stopped()) return;
    rows_.push_back(Row(r, res));
    std::ifstream in(dir + "/snapshots.json");
    const json snaps = json::parse(in, nullptr, false);
    if (!snaps.is_array())
        throw std::runtime_error(dir + "/snapshots.json: missing or not a JSON list");
    for (size_t i = 0; i < snaps.size(); ++i) {
        const json& s = snaps[i];
        const std::string file = dir + "/" + s.value("file", std::string());
        const ImageRGB img = ReadEXR(file);
        const ImageErrors err = CompareImages(img.rgb, ref.rgb);
        const json& est =
            s.contains("error_estimate_rel_mse") ? s["error_estimate_rel_mse"] : json();
        const size_t k = std::min(i, e.seconds.size() - 1);
        errors_.push_back(
            {scene.name, algo, Num(Get(s, "seconds")), Num(Get(s, "iterations")),
             Num(err.rmse), Num(err.rel_mse),
             est.is_number() ? Num(est.get<double>()) : "", Num(ref.noise_rel_mse),
             Num(ref.noise_rmse), Num(e.target_rel_mse),
             Num(s.contains("requested_seconds") ? Get(s, "requested_seconds")
                                                 : e.seconds[k])});
        if (!plan_.keep_images) {
            std::error_code ec;
            fs::remove(file, ec);
        }
    }
    Flush();
}

// The trade of each setting: the base settings and each listed value of one setting at
// a time, at a fixed budget, against the reference (made with the base settings).
void Study::RunTrade(const TradePlan& t) {
    for (const StudyScene* scene : Scenes(t.scenes)) {
        MakeReference(*scene);
        for (const std::string& algo : Algorithms(t.algorithms)) {
            std::vector<std::pair<std::string, StudySettings>> variants = {
                {"base", plan_.settings}};
            for (int v : t.max_depth) {
                variants.push_back({"max_depth=" + std::to_string(v), plan_.settings});
                variants.back().second.max_depth = v;
            }
            for (int v : t.rr_depth) {
                variants.push_back({"rr_depth=" + std::to_string(v), plan_.settings});
                variants.back().second.rr_depth = v;
            }
            const bool merges = algo == "vcm" || algo == "bpm";
            for (double v : merges ? t.radius : std::vector<double>{}) {
                variants.push_back({"radius=" + Num(v), plan_.settings});
                variants.back().second.radius = v;
            }
            for (double v : merges ? t.alpha : std::vector<double>{}) {
                variants.push_back({"alpha=" + Num(v), plan_.settings});
                variants.back().second.alpha = v;
            }
            for (const auto& [name, settings] : variants) {
                if (Stopped()) return;
                RunSpec r = Base(*scene, algo, "trade");
                r.layout = NamedLayout(t.layout);
                r.varied = name;
                r.settings = settings;
                r.budget_s = t.budget_s;
                const RunResult res = Execute(r);
                if (Stopped()) return;
                rows_.push_back(Row(r, res));
                Flush();
            }
        }
    }
}

// The scenes of the error and trade sections, which need a reference.
std::vector<const StudyScene*> Study::ReferenceScenes() const {
    std::vector<const StudyScene*> out;
    const auto take = [&](const std::vector<std::string>& names) {
        for (const StudyScene* s : Scenes(names))
            if (std::find(out.begin(), out.end(), s) == out.end()) out.push_back(s);
    };
    for (const ErrorPlan& e : plan_.error) take(e.scenes);
    for (const TradePlan& t : plan_.trade) take(t.scenes);
    return out;
}

// Runs per section as planned (the K-best groups counted at k runs; more are added to
// the count as they happen), for the progress line.
void Study::CountPlanned() {
    const auto add = [&](int runs, double budget) {
        planned_ += runs;
        planned_budget_ += runs * budget;
    };
    const StudyPlan& p = plan_;
    add(2 * int(ReferenceScenes().size()), p.reference.budget_s / 2);
    const auto combos = [&](const std::vector<std::string>& s,
                            const std::vector<std::string>& a) {
        return int(Scenes(s).size() * Algorithms(a).size());
    };
    for (const ThroughputPlan& t : p.throughput)
        add(combos(t.scenes, t.algorithms) * int(t.layouts.size()) * t.k, t.budget_s);
    for (const ScalingPlan& c : p.scaling) {
        std::vector<std::string> ignored;
        const size_t het = HeterogeneousLayouts(ignored).size();
        const int layouts = (c.threads ? int(ThreadLayouts().size()) : 0) +
                            (c.sockets ? 2 : 0) +
                            (c.devices ? int(DeviceLayouts(c.max_devices).size()) : 0) +
                            (c.heterogeneous && het ? int(het) + 2 : 0);
        add(combos(c.scenes, c.algorithms) * layouts, c.budget_s);
    }
    for (const ErrorPlan& e : p.error) {
        double sum = 0;
        for (double s : e.seconds) sum += s;
        const int points =
            int(e.seconds.empty() ? e.iterations.size() : e.seconds.size());
        if (e.snapshots)  // one render per curve
            add(combos(e.scenes, e.algorithms), e.seconds.back());
        else
            add(combos(e.scenes, e.algorithms) * points, sum / points);
    }
    for (const TradePlan& tr : p.trade)
        for (const std::string& a : Algorithms(tr.algorithms)) {
            const bool merges = a == "vcm" || a == "bpm";
            const size_t v = 1 + tr.max_depth.size() + tr.rr_depth.size() +
                             (merges ? tr.radius.size() + tr.alpha.size() : 0);
            add(int(Scenes(tr.scenes).size() * v), tr.budget_s);
        }
}

std::string PlotScript() {
    if (const char* env = std::getenv("LUMENFARM_PLOT_SCRIPT")) return env;
    return LUMENFARM_PLOT_SCRIPT;
}

// $LUMENFARM_PYTHON, else Debian's /usr/bin/python3 (where python3-matplotlib is), else
// python3 on the PATH.
std::string Python() {
    if (const char* env = std::getenv("LUMENFARM_PYTHON")) return env;
    std::error_code ec;
    return fs::exists("/usr/bin/python3", ec) ? "/usr/bin/python3" : "python3";
}

void Study::Plot() const {
    const std::string script = PlotScript();
    if (script == "none") return;
    std::vector<std::string> args = {
        Python(), script, "--out", out_, out_ + "/runs.csv", out_ + "/errors.csv"};
    std::vector<char*> argv;
    for (const std::string& s : args) argv.push_back(const_cast<char*>(s.c_str()));
    argv.push_back(nullptr);
    const pid_t pid = fork();
    if (pid < 0) throw std::runtime_error("cannot start the plot script");
    if (pid == 0) {
        execvp(argv[0], argv.data());
        _exit(127);
    }
    int status = 0;
    waitpid(pid, &status, 0);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
        throw std::runtime_error("the plot script " + script + " failed (exit " +
                                 std::to_string(WEXITSTATUS(status)) + ")");
}

int Study::Run(bool dry_run) {
    CountPlanned();
    std::fprintf(stderr, "study: %s: %d run(s) planned, about %s of render budgets; %s\n",
                 plan_.path.c_str(), planned_, FormatDuration(planned_budget_).c_str(),
                 machine_.c_str());
    if (dry_run) return 0;
    fs::create_directories(out_ + "/runs");
    fs::create_directories(refs_);
    Flush();
    // References first, so that every run of their scenes gets its error.
    for (const StudyScene* s : ReferenceScenes())
        if (!Stopped()) MakeReference(*s);
    for (const ThroughputPlan& t : plan_.throughput)
        if (!Stopped()) RunThroughput(t);
    for (const ScalingPlan& c : plan_.scaling)
        if (!Stopped()) RunScaling(c);
    for (const ErrorPlan& e : plan_.error)
        if (!Stopped()) RunErrors(e);
    for (const TradePlan& t : plan_.trade)
        if (!Stopped()) RunTrade(t);
    Flush();
    std::sort(notes_.begin(), notes_.end());
    notes_.erase(std::unique(notes_.begin(), notes_.end()), notes_.end());
    for (const std::string& n : notes_)
        std::fprintf(stderr, "study: note: %s\n", n.c_str());
    if (Stopped()) {
        std::fprintf(stderr, "study: stopped; %d run(s) in %s/runs.csv\n", done_,
                     out_.c_str());
        return 128 + (g_stop_signal.load() ? g_stop_signal.load() : SIGINT);
    }
    Plot();
    std::fprintf(stderr, "study: %d run(s) in %s; wrote %s/runs.csv, errors.csv, plots\n",
                 done_, FormatDuration(Now() - start_).c_str(), out_.c_str());
    return 0;
}

}  // namespace

int RunStudy(const std::string& plan_path, const std::string& out_dir,
             const std::string& references, bool dry_run, const std::string& self) {
    StudyPlan plan = ParseStudyPlan(plan_path);
    std::string refs = references;
    if (refs.empty()) refs = plan.reference.dir;
    if (refs.empty())
        refs = (fs::absolute(out_dir).lexically_normal().parent_path() / "references")
                   .string();
    Study study(std::move(plan), fs::absolute(out_dir).lexically_normal().string(), refs,
                self);
    return study.Run(dry_run);
}

}  // namespace lumenfarm
