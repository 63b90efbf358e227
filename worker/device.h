// Binding a worker to its device: a set of cores sharing one memory node.
//
// By default a device is one NUMA node (hwloc): its cores that this process may run on
// (sched_getaffinity, so taskset, cgroups and Slurm's binding are respected) and its
// memory. An explicit core list replaces the node; it must lie inside the allowed set.
// Binding sets the process's CPU affinity before any render thread exists (threads
// inherit it) and binds memory to the device's node where the OS allows (a refusal is
// logged, not fatal).
#pragma once

#include <string>
#include <vector>

namespace lumenfarm {

struct DeviceBinding {
    std::vector<int> cores;  // OS CPU indices
    int numa_node = -1;      // -1: none or several
};

// "0-3,6,8-9" -> {0,1,2,3,6,8,9}; throws std::invalid_argument.
std::vector<int> ParseCoreList(const std::string& text);
std::string FormatCoreList(const std::vector<int>& cores);

// The CPUs this process may use.
std::vector<int> AllowedCores();
// Per NUMA node (hwloc), its allowed cores, for nodes that have any; one entry holding
// all allowed cores if hwloc sees no nodes.
std::vector<DeviceBinding> NumaDevices();

// Picks the device: `cores` if non-empty, else NUMA node `numa_node` (-1: the first node
// with allowed cores). Throws std::invalid_argument if the choice is empty or not
// allowed.
DeviceBinding ResolveDevice(const std::vector<int>& cores, int numa_node);
// Binds this process (CPU affinity; memory to the node where possible).
void BindToDevice(const DeviceBinding& device);

// Splits `cores` into `n` contiguous groups (round-robin reuse when n > cores).
std::vector<std::vector<int>> SplitCores(const std::vector<int>& cores, int n);

}  // namespace lumenfarm
