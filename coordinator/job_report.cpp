// The farm's report (report.h): the common part from a finished job's outcome, one entry
// per worker, and the coordinator's own counters.
#include <algorithm>

#include "coordinator/local_render.h"
#include "coordinator/report.h"
#include "coordinator/scheduler.h"
#include "util/process.h"

namespace lumenfarm {

nlohmann::json JobReport(const JobOutcome& o) {
    RenderFacts f;
    f.scene = o.plan.job.scene_path;
    f.scene_hash = o.plan.job.scene_hash;
    f.mode = "farm";
    f.settings = o.plan.job.settings;
    for (const WorkerStats& w : o.workers) {
        f.threads += w.device.threads;
        f.load_seconds = std::max(f.load_seconds, w.load_seconds);
    }
    f.devices = o.workers.size();
    f.iterations_requested = o.plan.iterations;
    f.time_budget_s = o.plan.time_budget_s;
    f.iterations = o.film.iterations();
    f.interrupted = o.interrupted;
    f.stopped_because = o.stopped_because;
    f.wall_seconds = o.seconds;
    f.rays = o.rays;
    f.samples = o.samples;
    f.invalid_samples = o.invalid_samples;
    f.light_vertices = o.bidir.light_vertices;
    f.merges = o.bidir.merges;
    f.photon_map_bytes = o.bidir.photon_map_bytes;
    f.light_pass_ns = o.bidir.light_pass_ns;
    f.grid_build_ns = o.bidir.grid_build_ns;
    const uint64_t coordinator_rss = PeakRSSBytes();
    f.peak_rss_bytes = coordinator_rss;
    for (const WorkerStats& w : o.workers)
        f.peak_rss_bytes = std::max(f.peak_rss_bytes, w.peak_rss_bytes);
    nlohmann::json r = RenderReport(f);

    r["coordinator_peak_rss_bytes"] = coordinator_rss;
    r["job_id"] = o.plan.job.job_id;
    r["priority"] = o.plan.priority;
    r["cancelled"] = o.cancelled;  // ended by `lumenfarm cancel` (interrupted too)
    r["flushes_dropped"] = o.flushes_dropped;
    r["messages_dropped"] = o.messages_dropped;
    r["iterations_requeued"] = o.iterations_requeued;
    r["iterations_from_checkpoint"] = o.iterations_from_checkpoint;
    // The coordinator's cost per accepted flush: validating the frame and summing it.
    r["coordinator_frames_summed"] = o.frames_summed;
    r["coordinator_receive_seconds"] = o.receive_seconds;
    r["coordinator_receive_ms_per_flush"] =
        o.frames_summed ? 1000 * o.receive_seconds / double(o.frames_summed) : 0.0;
    const double secs = std::max(o.seconds, 1e-9);
    nlohmann::json ws = nlohmann::json::array();
    for (const WorkerStats& w : o.workers) {
        const DeviceFacts d{.name = w.name,
                            .pid = w.pid,
                            .build_version = w.build_version,
                            .host = w.device.host,
                            .cores = w.device.cores,
                            .numa_node = w.device.numa_node,
                            .threads = w.device.threads,
                            .iterations_done = w.iterations_done,
                            .rays = w.rays,
                            .render_seconds = w.render_seconds,
                            .load_seconds = w.load_seconds,
                            .peak_rss_bytes = w.peak_rss_bytes};
        nlohmann::json e = DeviceReport(d, o.seconds);
        e["iterations_lost_and_redone"] = w.iterations_lost;
        e["bytes_sent"] = w.bytes_received;
        e["bytes_per_second"] = double(w.bytes_received) / secs;
        e["flushes_accepted"] = w.flushes_accepted;
        e["flushes_dropped"] = w.flushes_dropped;
        e["convert_seconds"] = w.convert_seconds;
        e["pack_seconds"] = w.pack_seconds;
        e["pack_ms_per_flush"] =
            w.flushes_accepted ? 1000 * w.pack_seconds / double(w.flushes_accepted) : 0.0;
        e["wait_seconds"] = w.wait_seconds;
        e["refusal"] = w.refusal;
        ws.push_back(std::move(e));
    }
    r["workers"] = ws;
    return r;
}

}  // namespace lumenfarm
