#include "worker/device.h"

#include <hwloc.h>
#include <sched.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <set>
#include <stdexcept>

namespace lumenfarm {

std::vector<int> ParseCoreList(const std::string& text) {
    std::set<int> out;
    size_t pos = 0;
    auto number = [&](size_t& p) {
        size_t used = 0;
        int v = -1;
        try {
            v = std::stoi(text.substr(p), &used);
        } catch (const std::exception&) {
            used = 0;
        }
        if (used == 0 || v < 0 || v >= CPU_SETSIZE || text[p] == '+' || text[p] == '-')
            throw std::invalid_argument("core list '" + text + "' is not like 0-3,6");
        p += used;
        return v;
    };
    while (pos < text.size()) {
        const int a = number(pos);
        int b = a;
        if (pos < text.size() && text[pos] == '-') {
            ++pos;
            b = number(pos);
        }
        if (b < a)
            throw std::invalid_argument("core list '" + text + "': range goes down");
        for (int c = a; c <= b; ++c) out.insert(c);
        if (pos < text.size()) {
            if (text[pos] != ',')
                throw std::invalid_argument("core list '" + text + "' is not like 0-3,6");
            ++pos;
        }
    }
    if (out.empty()) throw std::invalid_argument("empty core list");
    return {out.begin(), out.end()};
}

std::string FormatCoreList(const std::vector<int>& cores) {
    std::string s;
    for (const int c : cores) {
        if (!s.empty()) s.push_back(',');
        s.append(std::to_string(c));
    }
    return s;
}

std::vector<int> AllowedCores() {
    cpu_set_t set;
    CPU_ZERO(&set);
    std::vector<int> out;
    if (sched_getaffinity(0, sizeof(set), &set) == 0) {
        for (int c = 0; c < CPU_SETSIZE; ++c)
            if (CPU_ISSET(c, &set)) out.push_back(c);
    }
    if (out.empty()) out.push_back(0);
    return out;
}

namespace {
class Topology {
  public:
    Topology() {
        hwloc_topology_init(&topo_);
        ok_ = hwloc_topology_load(topo_) == 0;
    }
    ~Topology() { hwloc_topology_destroy(topo_); }
    hwloc_topology_t get() const { return topo_; }
    bool ok() const { return ok_; }

  private:
    hwloc_topology_t topo_{};
    bool ok_ = false;
};
}  // namespace

std::vector<DeviceBinding> NumaDevices() {
    const std::vector<int> allowed = AllowedCores();
    const std::set<int> allowed_set(allowed.begin(), allowed.end());
    std::vector<DeviceBinding> out;
    Topology topo;
    if (topo.ok()) {
        const int n = hwloc_get_nbobjs_by_type(topo.get(), HWLOC_OBJ_NUMANODE);
        for (int k = 0; k < n; ++k) {
            hwloc_obj_t node =
                hwloc_get_obj_by_type(topo.get(), HWLOC_OBJ_NUMANODE, unsigned(k));
            DeviceBinding d;
            d.numa_node = int(node->os_index);
            unsigned id;
            hwloc_bitmap_foreach_begin(id, node->cpuset) {
                if (allowed_set.count(int(id))) d.cores.push_back(int(id));
            }
            hwloc_bitmap_foreach_end();
            if (!d.cores.empty()) out.push_back(d);
        }
    }
    if (out.empty()) out.push_back(DeviceBinding{allowed, -1});
    return out;
}

DeviceBinding ResolveDevice(const std::vector<int>& cores, int numa_node) {
    const std::vector<int> allowed = AllowedCores();
    if (!cores.empty()) {
        for (const int c : cores)
            if (!std::binary_search(allowed.begin(), allowed.end(), c))
                throw std::invalid_argument("core " + std::to_string(c) +
                                            " is outside this process's CPU set (" +
                                            FormatCoreList(allowed) + ")");
        DeviceBinding d{cores, -1};
        for (const DeviceBinding& n : NumaDevices()) {
            bool inside = true;
            for (const int c : cores)
                if (!std::binary_search(n.cores.begin(), n.cores.end(), c))
                    inside = false;
            if (inside) d.numa_node = n.numa_node;
        }
        return d;
    }
    const std::vector<DeviceBinding> nodes = NumaDevices();
    if (numa_node < 0) return nodes.front();
    for (const DeviceBinding& n : nodes)
        if (n.numa_node == numa_node) return n;
    throw std::invalid_argument("NUMA node " + std::to_string(numa_node) +
                                " has no core this process may use");
}

void BindToDevice(const DeviceBinding& d) {
    cpu_set_t set;
    CPU_ZERO(&set);
    for (const int c : d.cores) CPU_SET(c, &set);
    if (sched_setaffinity(0, sizeof(set), &set) != 0)
        throw std::runtime_error("cannot bind to cores " + FormatCoreList(d.cores));
    if (d.numa_node < 0 || NumaDevices().size() < 2)
        return;  // one node: nothing to choose
    Topology topo;
    if (!topo.ok()) return;
    hwloc_bitmap_t nodeset = hwloc_bitmap_alloc();
    hwloc_bitmap_only(nodeset, unsigned(d.numa_node));
    if (hwloc_set_membind(topo.get(), nodeset, HWLOC_MEMBIND_BIND,
                          HWLOC_MEMBIND_PROCESS | HWLOC_MEMBIND_BYNODESET) != 0)
        spdlog::warn("cannot bind memory to NUMA node {} (continuing unbound)",
                     d.numa_node);
    hwloc_bitmap_free(nodeset);
}

std::vector<std::vector<int>> SplitCores(const std::vector<int>& cores, int n) {
    std::vector<std::vector<int>> out(size_t(std::max(1, n)));
    if (int(cores.size()) >= n) {
        // Contiguous groups whose sizes differ by at most one.
        size_t pos = 0;
        for (size_t k = 0; k < out.size(); ++k) {
            const size_t len =
                cores.size() / out.size() + (k < cores.size() % out.size());
            out[k].assign(cores.begin() + long(pos), cores.begin() + long(pos + len));
            pos += len;
        }
    } else {
        for (size_t k = 0; k < out.size(); ++k) out[k] = {cores[k % cores.size()]};
    }
    return out;
}

}  // namespace lumenfarm
