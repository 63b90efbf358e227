// The plan of `lumenfarm study PLAN.json --out DIR` (docs/study.md has the format): which
// scenes, algorithms and settings, and which experiments (fixed-time throughput under the
// K-best rule, scaling, error over time against references the study renders itself,
// and the trade of each setting). Parsing is strict: an unknown key, a wrong type or a
// value out of range is an error naming the plan file and the key.
//
// Layouts come from the machine: "1p" is one worker on every allowed core, "2p" one
// worker per NUMA node (hwloc) or, on a machine with one node, the allowed cores split in
// two, then marked emulated.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace lumenfarm {

struct StudyScene {
    std::string name;  // the file's stem, e.g. "cornell-box"
    std::string path;  // as resolved against the plan's folder
};

// Settings given to `render`; a negative number means the render's default.
struct StudySettings {
    int max_depth = -1, rr_depth = -1;
    double radius = -1, alpha = -1;
};

// A set of devices: each a list of OS cores; empty: in-process on every allowed core.
struct StudyLayout {
    std::string name;
    std::vector<std::vector<int>> devices;
    int threads = 0;  // per device; 0: the render's default (every core of the device)
    bool emulated = false;
};

struct ThroughputPlan {
    double budget_s = 300;
    int k = 3, max_runs = 10;
    double agree = 0.03;
    std::vector<std::string> layouts = {"1p", "2p"};
    std::vector<std::string> scenes, algorithms;  // empty: the plan's
};

struct ScalingPlan {
    double budget_s = 10;
    bool threads = true, sockets = true, devices = true, heterogeneous = true;
    int max_devices = 4;  // emulated devices on a one-node machine, at most
    std::vector<std::string> scenes, algorithms;
};

struct ErrorPlan {
    std::vector<double> seconds;       // render times of the curve's points
    std::vector<uint64_t> iterations;  // or iteration counts (one of the two)
    double target_rel_mse = 0.01;      // time to reach it is reported
    // One render per curve with `render --snapshot-at` (the running image written at each
    // time) instead of one render per point; `seconds` only.
    bool snapshots = false;
    std::string layout = "1p";
    std::vector<std::string> scenes, algorithms;
};

struct ReferencePlan {
    std::string algorithm = "vcm";
    double budget_s = 60;  // in two halves of budget_s / 2, two seeds
    std::string dir;       // "" : OUT/../references (or --references)
};

struct TradePlan {
    double budget_s = 5;
    std::vector<int> max_depth, rr_depth;
    std::vector<double> radius, alpha;
    std::string layout = "1p";
    std::vector<std::string> scenes, algorithms;
};

struct StudyPlan {
    std::string path;
    std::vector<StudyScene> scenes;
    std::vector<std::string> algorithms = {"pt", "bpt", "vcm"};
    int width = 0, height = 0;  // 0: the scene's own
    uint64_t seed = 1;
    StudySettings settings;
    double run_timeout_s = 0;  // per run beyond its budget; 0: 120 + 2 x budget
    bool keep_images = false;
    ReferencePlan reference;
    // Each section may be given as an object or as a list of them (run in order), so
    // that, say, slow scenes get other algorithms or budgets than fast ones.
    std::vector<ThroughputPlan> throughput;
    std::vector<ScalingPlan> scaling;
    std::vector<ErrorPlan> error;
    std::vector<TradePlan> trade;
};

// Reads and checks PLAN.json; throws std::runtime_error naming the file and the key.
StudyPlan ParseStudyPlan(const std::string& path);

// The machine, for the CSV: CPU model, sockets, allowed cores, NUMA nodes, memory.
std::string DescribeMachine();

// The named layout ("in-process", "1p", "2p"); throws for another name.
StudyLayout NamedLayout(const std::string& name);
// Scaling layouts: one device with 1..cores threads; 1p and 2p; 1..D devices of equal
// cores; unequal devices (empty where fewer than 3 cores). `notes` gets what was skipped.
std::vector<StudyLayout> ThreadLayouts();
std::vector<StudyLayout> DeviceLayouts(int max_devices);
std::vector<StudyLayout> HeterogeneousLayouts(std::vector<std::string>& notes);
// "0-0|1-1": each device's cores as ranges, devices separated by '|'.
std::string DevicesText(const StudyLayout& layout);

}  // namespace lumenfarm
