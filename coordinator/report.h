// The JSON report of a render, from one serialiser for `render --in-process` and for
// the farm (`render`, `coordinator` and `submit`), so the two keep the same keys.
// RenderReport writes the common part from a RenderFacts; the in-process loop adds its
// one device as "device"; the farm (JobReport) adds an entry per worker in "workers" and
// the coordinator's own counters; outputs.h's WriteOutputs adds "outputs" as it writes
// the files. `submit` writes the report the coordinator sent, with "scene" as given to
// it. (A farm report too large for a Result message, codec.h's kMaxReportBytes, arrives
// as {}.)
//
// Keys of every report (times in seconds, sizes in bytes):
//   scene              the scene file: the path given (the embedded farm: absolute)
//   scene_hash         FNV-1a 64 of the scene file's bytes in 16 hex digits
//                      (content_hash.h)
//   mode               "in-process" or "farm"
//   settings           every RenderSettings field, for every algorithm: algorithm, width,
//                      height, seed, max_depth, rr_depth, tile_size, radius, alpha; and
//                      threads (summed over the devices), workers (the devices that
//                      rendered: 1 in-process), iterations_requested and time_budget_s
//                      (0: no such limit)
//   iterations         iterations summed into the image
//   interrupted        stopped by a signal (what was finished is written)
//   stopped_because    only when a job ended early without a signal (the farm: every
//                      worker refused the rest): the reason
//   load_seconds       loading and building the scene (the farm: the slowest worker)
//   wall_seconds       the render (the farm: from the first ready worker to the end)
//   iterations_per_second, rays (closest-hit and shadow queries), rays_per_second,
//   samples            camera paths
//   invalid_samples    non-finite estimates dropped (0 unless there is a bug)
//   light_vertices, merges, photon_map_bytes (the largest iteration's),
//   light_pass_seconds, grid_build_seconds   the bidirectional algorithms only (not pt)
//   peak_rss_bytes     the largest peak resident memory of the processes that rendered
//   outputs            exr (when written), png, report: the files written
// Only in-process:
//   device             the one device, shaped as a farm worker entry with its device keys
//                      (below): name "in-process", numa_node -1, device_cores the CPUs
//                      this process may use
// Only the farm:
//   workers            an entry per worker: the device keys (name, pid, build_version,
//                      host, device_cores, numa_node, threads, iterations_done,
//                      iterations_per_second, rays, render_seconds, load_seconds,
//                      peak_rss_bytes) and iterations_lost_and_redone, bytes_sent,
//                      bytes_per_second, flushes_accepted, flushes_dropped,
//                      convert_seconds, pack_seconds, pack_ms_per_flush, wait_seconds,
//                      refusal (its last reason to refuse a job; "" if none)
//   coordinator_peak_rss_bytes, coordinator_frames_summed, coordinator_receive_seconds,
//   coordinator_receive_ms_per_flush   the coordinator's cost of the accepted flushes
//   flushes_dropped, messages_dropped, iterations_requeued, iterations_from_checkpoint
//   job_id, priority   the coordinator's job id and the job's priority
//   cancelled          ended by `lumenfarm cancel` (interrupted is then true too)
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/integrator.h"

namespace lumenfarm {

// What one device (the in-process arena, or one farm worker) did.
struct DeviceFacts {
    std::string name;
    uint32_t pid = 0;
    std::string build_version;
    std::string host;
    std::vector<uint32_t> cores;  // the OS CPUs it may run on
    int32_t numa_node = -1;       // -1: not bound to one
    uint32_t threads = 0;
    uint64_t iterations_done = 0;
    uint64_t rays = 0;
    double render_seconds = 0, load_seconds = 0;
    uint64_t peak_rss_bytes = 0;
};

// What a whole render did: the common part of the report.
struct RenderFacts {
    std::string scene;
    uint64_t scene_hash = 0;
    std::string mode;         // "in-process" or "farm"
    RenderSettings settings;  // as rendered: the resolution resolved from the scene
    uint32_t threads = 0;     // summed over the devices
    uint64_t devices = 0;
    uint64_t iterations_requested = 0;
    double time_budget_s = 0;
    uint64_t iterations = 0;
    bool interrupted = false;
    std::string stopped_because;  // "" : not stopped early
    double load_seconds = 0, wall_seconds = 0;
    uint64_t rays = 0, samples = 0, invalid_samples = 0;
    uint64_t light_vertices = 0, merges = 0, photon_map_bytes = 0;
    uint64_t light_pass_ns = 0, grid_build_ns = 0;
    uint64_t peak_rss_bytes = 0;
};

// The keys common to every report, as documented above (without "outputs").
nlohmann::json RenderReport(const RenderFacts& facts);
// A device's entry; `wall_seconds` is the render's, for its iterations per second.
nlohmann::json DeviceReport(const DeviceFacts& device, double wall_seconds);

// The farm's report: RenderReport of the job plus "workers" and the coordinator's
// counters. Defined with the scheduler (job_report.cpp), whose JobOutcome it reads.
struct JobOutcome;
nlohmann::json JobReport(const JobOutcome& outcome);

}  // namespace lumenfarm
