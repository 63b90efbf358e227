#include "util/memory.h"

#include <sys/resource.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <limits>

namespace lumenfarm {

namespace {

uint64_t MemInfoAvailable() {
    std::ifstream in("/proc/meminfo");
    std::string key, unit;
    uint64_t kb = 0;
    while (in >> key >> kb >> unit)
        if (key == "MemAvailable:") return kb * 1024;
    return std::numeric_limits<uint64_t>::max();
}

// The process's current address-space size (VmSize), in bytes.
uint64_t VirtualSize() {
    std::ifstream in("/proc/self/status");
    std::string line;
    while (std::getline(in, line))
        if (line.rfind("VmSize:", 0) == 0) return std::stoull(line.substr(7)) * 1024;
    return 0;
}

// Room left under this process's cgroup (v2) memory limit, or max() if it has none.
uint64_t CgroupRoom() {
    std::ifstream cg("/proc/self/cgroup");
    std::string line, path;
    while (std::getline(cg, line))
        if (line.rfind("0::", 0) == 0) path = line.substr(3);
    if (path.empty()) return std::numeric_limits<uint64_t>::max();
    const std::string dir = "/sys/fs/cgroup" + path;
    std::ifstream max_in(dir + "/memory.max"), cur_in(dir + "/memory.current");
    std::string max_s;
    uint64_t cur = 0;
    if (!(max_in >> max_s) || max_s == "max" || !(cur_in >> cur))
        return std::numeric_limits<uint64_t>::max();
    try {
        const uint64_t max = std::stoull(max_s);
        return max > cur ? max - cur : 0;
    } catch (const std::exception&) {
        return std::numeric_limits<uint64_t>::max();
    }
}

}  // namespace

uint64_t MemoryAvailableBytes() {
    uint64_t avail = std::min(MemInfoAvailable(), CgroupRoom());
    rlimit lim{};
    if (getrlimit(RLIMIT_AS, &lim) == 0 && lim.rlim_cur != RLIM_INFINITY) {
        const uint64_t used = VirtualSize();
        const uint64_t room =
            uint64_t(lim.rlim_cur) > used ? uint64_t(lim.rlim_cur) - used : 0;
        avail = std::min(avail, room);
    }
    return avail;
}

uint64_t MemoryBudgetBytes(uint64_t configured) {
    return configured ? configured : MemoryAvailableBytes();
}

std::string FormatBytes(uint64_t bytes) {
    static const char* const kUnits[] = {"B", "KiB", "MiB", "GiB", "TiB", "PiB"};
    double v = double(bytes);
    int u = 0;
    while (v >= 1024 && u < 5) {
        v /= 1024;
        ++u;
    }
    char buf[32];
    std::snprintf(buf, sizeof(buf), u == 0 ? "%.0f %s" : "%.1f %s", v, kUnits[u]);
    return buf;
}

void CheckMemoryBudget(const std::string& what, uint64_t need, uint64_t budget,
                       const std::string& hint) {
    if (need <= budget) return;
    throw MemoryBudgetError(what + " needs " + std::to_string(need) + " bytes (" +
                            FormatBytes(need) + ") but the memory budget is " +
                            std::to_string(budget) + " bytes (" + FormatBytes(budget) +
                            ")" + (hint.empty() ? "" : " (" + hint + ")"));
}

}  // namespace lumenfarm
