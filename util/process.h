// Facts about this process that the render loops and the farm report: its peak resident
// memory and the CPUs it may run on.
#pragma once

#include <cstdint>

namespace lumenfarm {

// Peak resident memory of this process in bytes.
uint64_t PeakRSSBytes();
// CPUs this process may run on (its affinity mask: respects taskset, cgroups, Slurm).
int AllowedCPUCount();

}  // namespace lumenfarm
