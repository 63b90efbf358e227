#include "app/study_plan.h"

#include <sys/sysinfo.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>

#include "worker/device.h"

namespace lumenfarm {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// One JSON object of the plan: every key read is marked, and Finish() refuses the rest.
class Section {
  public:
    Section(const std::string& file, const std::string& where, const json& j)
        : file_(file), where_(where), j_(j) {
        if (!j.is_object()) Fail("", "must be an object");
    }
    [[noreturn]] void Fail(const std::string& key, const std::string& why) const {
        throw std::runtime_error(file_ + ": " + where_ + (key.empty() ? "" : key) + " " +
                                 why);
    }
    const json* Get(const std::string& key) {
        seen_.insert(key);
        auto it = j_.find(key);
        return it == j_.end() ? nullptr : &*it;
    }
    void Number(const std::string& key, double& v, double lo, double hi) {
        if (const json* x = Get(key)) {
            if (!x->is_number() || !(x->get<double>() >= lo && x->get<double>() <= hi))
                Fail(key, "must be a number in [" + Text(lo) + ", " + Text(hi) + "]");
            v = x->get<double>();
        }
    }
    template <class Int>
    void Integer(const std::string& key, Int& v, int64_t lo, int64_t hi) {
        if (const json* x = Get(key)) {
            if (!x->is_number_integer() || x->get<int64_t>() < lo ||
                x->get<int64_t>() > hi)
                Fail(key, "must be an integer in [" + std::to_string(lo) + ", " +
                              std::to_string(hi) + "]");
            v = Int(x->get<int64_t>());
        }
    }
    void Bool(const std::string& key, bool& v) {
        if (const json* x = Get(key)) {
            if (!x->is_boolean()) Fail(key, "must be true or false");
            v = x->get<bool>();
        }
    }
    void String(const std::string& key, std::string& v) {
        if (const json* x = Get(key)) {
            if (!x->is_string() || x->get<std::string>().empty())
                Fail(key, "must be a non-empty string");
            v = x->get<std::string>();
        }
    }
    void Strings(const std::string& key, std::vector<std::string>& v) {
        if (const json* x = Get(key)) {
            if (!x->is_array() || x->empty()) Fail(key, "must be a non-empty list");
            v.clear();
            for (const json& e : *x) {
                if (!e.is_string()) Fail(key, "must list strings");
                v.push_back(e.get<std::string>());
            }
        }
    }
    template <class T>
    void Numbers(const std::string& key, std::vector<T>& v, double lo, double hi) {
        if (const json* x = Get(key)) {
            if (!x->is_array() || x->empty()) Fail(key, "must be a non-empty list");
            v.clear();
            for (const json& e : *x) {
                if (!e.is_number() || !(e.get<double>() >= lo && e.get<double>() <= hi) ||
                    (std::is_integral_v<T> && !e.is_number_integer()))
                    Fail(key, std::string("must list ") +
                                  (std::is_integral_v<T> ? "integers" : "numbers") +
                                  " in [" + Text(lo) + ", " + Text(hi) + "]");
                v.push_back(e.get<T>());
            }
        }
    }
    // An optional sub-object; nullptr when absent.
    const json* Object(const std::string& key) {
        const json* x = Get(key);
        if (x && !x->is_object()) Fail(key, "must be an object");
        return x;
    }
    void Finish() const {
        for (auto it = j_.begin(); it != j_.end(); ++it)
            if (!seen_.count(it.key())) Fail(it.key(), "is not a plan key");
    }
    const std::string& file() const { return file_; }

  private:
    static std::string Text(double d) {
        char buf[32];
        std::snprintf(buf, sizeof(buf), "%g", d);
        return buf;
    }
    std::string file_, where_;
    const json& j_;
    std::set<std::string> seen_;
};

const std::set<std::string> kAlgorithms = {"pt", "bpt", "vcm", "lt", "bpm"};

void CheckAlgorithms(Section& s, const std::string& key,
                     const std::vector<std::string>& algos) {
    for (const std::string& a : algos)
        if (!kAlgorithms.count(a)) s.Fail(key, "has an unknown algorithm '" + a + "'");
}

// A section's own "scenes" (names of the plan's scenes) and "algorithms".
void Subsets(Section& s, const StudyPlan& plan, std::vector<std::string>& scenes,
             std::vector<std::string>& algorithms) {
    s.Strings("scenes", scenes);
    for (const std::string& n : scenes)
        if (std::none_of(plan.scenes.begin(), plan.scenes.end(),
                         [&](const StudyScene& p) { return p.name == n; }))
            s.Fail("scenes", "names '" + n + "', not one of the plan's scenes");
    s.Strings("algorithms", algorithms);
    CheckAlgorithms(s, "algorithms", algorithms);
}

void CheckLayoutName(Section& s, const std::string& key, const std::string& name) {
    if (name != "in-process" && name != "1p" && name != "2p")
        s.Fail(key, "'" + name + "' is not a layout (in-process, 1p, 2p)");
}

void ParseThroughput(const json& j, const std::string& file, const std::string& where,
                     StudyPlan& plan) {
    Section s(file, where, j);
    ThroughputPlan& t = plan.throughput.emplace_back();
    s.Number("budget_s", t.budget_s, 1e-3, 86400);
    s.Integer("k", t.k, 1, 100);
    s.Integer("max_runs", t.max_runs, 1, 100);
    s.Number("agree", t.agree, 0, 1);
    s.Strings("layouts", t.layouts);
    for (const std::string& l : t.layouts) CheckLayoutName(s, "layouts", l);
    Subsets(s, plan, t.scenes, t.algorithms);
    if (t.k > t.max_runs) s.Fail("k", "is larger than max_runs");
    s.Finish();
}

void ParseScaling(const json& j, const std::string& file, const std::string& where,
                  StudyPlan& plan) {
    Section s(file, where, j);
    ScalingPlan& c = plan.scaling.emplace_back();
    s.Number("budget_s", c.budget_s, 1e-3, 86400);
    s.Bool("threads", c.threads);
    s.Bool("sockets", c.sockets);
    s.Bool("devices", c.devices);
    s.Bool("heterogeneous", c.heterogeneous);
    s.Integer("max_devices", c.max_devices, 1, 1024);
    Subsets(s, plan, c.scenes, c.algorithms);
    s.Finish();
}

void ParseError(const json& j, const std::string& file, const std::string& where,
                StudyPlan& plan) {
    Section s(file, where, j);
    ErrorPlan& e = plan.error.emplace_back();
    s.Numbers("seconds", e.seconds, 1e-3, 86400);
    s.Numbers("iterations", e.iterations, 1, double(int64_t(1) << 39));
    if (e.seconds.empty() == e.iterations.empty())
        s.Fail("seconds", "or iterations: give exactly one of the two");
    s.Number("target_rel_mse", e.target_rel_mse, 1e-12, 1e6);
    s.Bool("snapshots", e.snapshots);
    if (e.snapshots && e.seconds.empty()) s.Fail("snapshots", "needs seconds");
    s.String("layout", e.layout);
    CheckLayoutName(s, "layout", e.layout);
    Subsets(s, plan, e.scenes, e.algorithms);
    s.Finish();
}

void ParseTrade(const json& j, const std::string& file, const std::string& where,
                StudyPlan& plan) {
    Section s(file, where, j);
    TradePlan& t = plan.trade.emplace_back();
    s.Number("budget_s", t.budget_s, 1e-3, 86400);
    s.Numbers("max_depth", t.max_depth, 1, 65535);
    s.Numbers("rr_depth", t.rr_depth, 1, 65535);
    s.Numbers("radius", t.radius, 1e-7, 1);
    s.Numbers("alpha", t.alpha, 1e-6, 1);
    s.String("layout", t.layout);
    CheckLayoutName(s, "layout", t.layout);
    Subsets(s, plan, t.scenes, t.algorithms);
    s.Finish();
}

void ParseSettings(Section& top, StudyPlan& plan) {
    const json* j = top.Object("settings");
    if (!j) return;
    Section s(top.file(), "settings.", *j);
    s.Integer("max_depth", plan.settings.max_depth, 1, 65535);
    s.Integer("rr_depth", plan.settings.rr_depth, 1, 65535);
    s.Number("radius", plan.settings.radius, 1e-7, 1);
    s.Number("alpha", plan.settings.alpha, 1e-6, 1);
    s.Finish();
}

void ParseReference(Section& top, StudyPlan& plan, const fs::path& base) {
    const json* j = top.Object("reference");
    if (!j) return;
    Section s(top.file(), "reference.", *j);
    s.String("algorithm", plan.reference.algorithm);
    CheckAlgorithms(s, "algorithm", {plan.reference.algorithm});
    s.Number("budget_s", plan.reference.budget_s, 2e-3, 1e7);
    s.String("dir", plan.reference.dir);
    if (!plan.reference.dir.empty())
        plan.reference.dir = (base / plan.reference.dir).lexically_normal().string();
    s.Finish();
}

void ParseScenes(Section& top, StudyPlan& plan, const fs::path& base) {
    std::vector<std::string> scenes;
    top.Strings("scenes", scenes);
    if (scenes.empty()) top.Fail("scenes", "is required (a list of scene files)");
    for (const std::string& p : scenes) {
        const fs::path path = (base / p).lexically_normal();
        std::error_code ec;
        if (!fs::is_regular_file(path, ec))
            top.Fail("scenes", "lists '" + p + "': no such file (" + path.string() + ")");
        for (const StudyScene& o : plan.scenes)
            if (o.name == path.stem().string())
                top.Fail("scenes", "names two scenes '" + o.name + "'");
        plan.scenes.push_back(StudyScene{path.stem().string(), path.string()});
    }
}

}  // namespace

StudyPlan ParseStudyPlan(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path + ": cannot read the plan");
    json j;
    try {
        j = json::parse(in);
    } catch (const json::parse_error& e) {
        throw std::runtime_error(path + ": not JSON: " + e.what());
    }
    StudyPlan plan;
    plan.path = path;
    const fs::path base = fs::absolute(path).parent_path();
    Section top(path, "", j);
    ParseScenes(top, plan, base);
    top.Strings("algorithms", plan.algorithms);
    CheckAlgorithms(top, "algorithms", plan.algorithms);
    top.Integer("width", plan.width, 1, 1 << 15);
    top.Integer("height", plan.height, 1, 1 << 15);
    if ((plan.width > 0) != (plan.height > 0))
        top.Fail("width", "and height: give both or neither");
    top.Integer("seed", plan.seed, 0, INT64_MAX);
    top.Number("run_timeout_s", plan.run_timeout_s, 1, 1e7);
    top.Bool("keep_images", plan.keep_images);
    ParseSettings(top, plan);
    ParseReference(top, plan, base);
    using Parser =
        void (*)(const json&, const std::string&, const std::string&, StudyPlan&);
    const std::pair<const char*, Parser> sections[] = {{"throughput", ParseThroughput},
                                                       {"scaling", ParseScaling},
                                                       {"error", ParseError},
                                                       {"trade", ParseTrade}};
    for (const auto& [key, parse] : sections) {
        const json* s = top.Get(key);
        if (!s) continue;
        if (s->is_array()) {
            if (s->empty())
                top.Fail(key, "must be an object or a non-empty list of them");
            for (size_t i = 0; i < s->size(); ++i)
                parse((*s)[i], path, std::string(key) + "[" + std::to_string(i) + "].",
                      plan);
        } else {
            parse(*s, path, std::string(key) + ".", plan);
        }
    }
    top.Finish();
    return plan;
}

namespace {

// Distinct "physical id" lines of /proc/cpuinfo (1 when there are none), and the model.
std::pair<int, std::string> CpuInfo() {
    std::ifstream in("/proc/cpuinfo");
    std::set<std::string> ids;
    std::string line, model = "unknown CPU";
    bool have_model = false;
    while (std::getline(in, line)) {
        const size_t colon = line.find(':');
        if (colon == std::string::npos) continue;
        std::string key = line.substr(0, colon), value = line.substr(colon + 1);
        key.erase(key.find_last_not_of(" \t") + 1);
        value.erase(0, value.find_first_not_of(" \t"));
        if (key == "physical id") ids.insert(value);
        if (key == "model name" && !have_model) {
            model = value;
            have_model = true;
        }
    }
    return {std::max<int>(1, int(ids.size())), model};
}

std::vector<int> Range(const std::vector<int>& cores, size_t from, size_t n) {
    return std::vector<int>(cores.begin() + long(from), cores.begin() + long(from + n));
}

}  // namespace

std::string DescribeMachine() {
    const auto [sockets, model] = CpuInfo();
    struct sysinfo si {};
    sysinfo(&si);
    const double gib = double(si.totalram) * si.mem_unit / double(1 << 30);
    char buf[512];
    std::snprintf(buf, sizeof(buf),
                  "%s; %d socket(s); %d core(s) allowed of %ld online; %zu NUMA node(s) "
                  "(hwloc); %.1f GiB memory",
                  model.c_str(), sockets, int(AllowedCores().size()),
                  long(sysconf(_SC_NPROCESSORS_ONLN)), NumaDevices().size(), gib);
    return buf;
}

StudyLayout NamedLayout(const std::string& name) {
    StudyLayout l;
    l.name = name;
    if (name == "in-process") return l;
    if (name == "1p") {
        l.devices = {AllowedCores()};
        return l;
    }
    if (name != "2p") throw std::invalid_argument("unknown layout '" + name + "'");
    for (const DeviceBinding& d : NumaDevices()) l.devices.push_back(d.cores);
    if (l.devices.size() < 2) {  // one node: split its cores in two
        l.devices = SplitCores(AllowedCores(), 2);
        l.emulated = true;
    }
    return l;
}

std::vector<StudyLayout> ThreadLayouts() {
    // One device: the first NUMA node's cores (every core on a one-node machine).
    const std::vector<int> cores = NumaDevices().front().cores;
    std::vector<StudyLayout> out;
    for (int t = 1; t <= int(cores.size()); ++t)
        out.push_back(StudyLayout{
            "1 device, " + std::to_string(t) + " thread(s)", {cores}, t, false});
    return out;
}

std::vector<StudyLayout> DeviceLayouts(int max_devices) {
    std::vector<std::vector<int>> units;
    bool emulated = false;
    for (const DeviceBinding& d : NumaDevices()) units.push_back(d.cores);
    if (units.size() < 2) {
        const std::vector<int> all = AllowedCores();
        units = SplitCores(all, std::min<int>(max_devices, int(all.size())));
        emulated = true;
    }
    std::vector<StudyLayout> out;
    for (size_t n = 1; n <= units.size(); ++n) {
        StudyLayout l{std::to_string(n) + " device(s)", {}, 0, emulated && n > 1};
        l.devices.assign(units.begin(), units.begin() + long(n));
        out.push_back(l);
    }
    return out;
}

std::vector<StudyLayout> HeterogeneousLayouts(std::vector<std::string>& notes) {
    const std::vector<int> all = AllowedCores();
    if (all.size() < 3) {
        notes.push_back("heterogeneous layouts skipped: they need 3 or more cores, " +
                        std::to_string(all.size()) + " allowed");
        return {};
    }
    // Two devices of unequal size: two thirds and one third of the cores.
    const size_t big = (2 * all.size() + 2) / 3;
    StudyLayout l{"unequal devices", {}, 0, NumaDevices().size() < 2};
    l.devices = {Range(all, 0, big), Range(all, big, all.size() - big)};
    return {l};
}

std::string DevicesText(const StudyLayout& layout) {
    if (layout.devices.empty()) return "in-process";
    std::string out;
    for (const std::vector<int>& d : layout.devices) {
        if (!out.empty()) out += "|";
        std::string part;
        for (size_t i = 0; i < d.size();) {
            size_t j = i;
            while (j + 1 < d.size() && d[j + 1] == d[j] + 1) ++j;
            if (!part.empty()) part += ",";
            part += std::to_string(d[i]) + "-" + std::to_string(d[j]);
            i = j + 1;
        }
        out += part;
    }
    return out;
}

}  // namespace lumenfarm
