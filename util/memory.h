// Memory budgets: what a job's large buffers need is checked against what the process may
// use before any of them is allocated (DESIGN.md invariant 6), so a job that cannot fit
// is refused with the bytes it needs and the budget, instead of ending a process in
// bad_alloc.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

namespace lumenfarm {

// A job does not fit the memory budget; what() names the bytes needed and the budget.
class MemoryBudgetError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

// What this process may still allocate: the machine's MemAvailable (/proc/meminfo),
// capped by the room left under its cgroup's memory.max (containers, Slurm, Kubernetes)
// and under the address-space limit (RLIMIT_AS, `ulimit -v`) where these are set.
uint64_t MemoryAvailableBytes();

// `configured` (a --memory-budget-mib setting) when non-zero, else
// MemoryAvailableBytes().
uint64_t MemoryBudgetBytes(uint64_t configured);

// "3.2 GiB", "512 MiB", "12 KiB", "800 B".
std::string FormatBytes(uint64_t bytes);

// Throws MemoryBudgetError "WHAT needs N bytes (X GiB) but the budget is M bytes (Y GiB)
// (HINT)" when need > budget.
void CheckMemoryBudget(const std::string& what, uint64_t need, uint64_t budget,
                       const std::string& hint);

// Bytes per pixel of the buffers a render holds for the whole job, by who holds them:
// in-process (the double film, its second half-sum for the error estimate, and the
// output image), a worker (its double scratch film, its 64-bit flush sums with room for
// every block to widen, and the frame it packs) and the coordinator (two half-sums for
// the error estimate, each 128-bit sums and 64-bit staging sums, and the Result frame,
// whose room also holds a checkpoint's or snapshot's transient total). Bidirectional
// jobs add at least one light vertex per pixel (64 B) and its hash-grid keys (16 B); the
// VCM light pass checks the rest per iteration (core/vcm.cpp).
constexpr uint64_t kLocalBytesPerPixel = 24 + 24 + 12;
constexpr uint64_t kWorkerBytesPerPixel = 24 + 24 + 48 + 48;
constexpr uint64_t kCoordinatorBytesPerPixel = 2 * (48 + 24) + 48;
constexpr uint64_t kBidirBytesPerPixel = 64 + 16;

}  // namespace lumenfarm
