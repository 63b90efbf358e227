#include "coordinator/report.h"

#include "coordinator/local_render.h"
#include "core/image_io.h"
#include "proto/content_hash.h"
#include "util/process.h"

namespace lumenfarm {

nlohmann::json JobReport(const JobOutcome& o) {
    const RenderSettings& st = o.plan.job.settings;
    nlohmann::json r;
    r["scene"] = o.plan.job.scene_path;
    r["scene_hash"] = HashHex(o.plan.job.scene_hash);
    uint32_t threads = 0;
    for (const WorkerStats& w : o.workers) threads += w.device.threads;
    r["settings"] = {{"algorithm", AlgorithmName(st.algorithm)},
                     {"width", st.width},
                     {"height", st.height},
                     {"seed", st.seed},
                     {"max_depth", st.max_depth},
                     {"rr_depth", st.rr_depth},
                     {"threads", threads},
                     {"workers", o.workers.size()},
                     {"iterations_requested", o.plan.iterations},
                     {"time_budget_s", o.plan.time_budget_s}};
    const double secs = o.seconds > 0 ? o.seconds : 1e-9;
    double load = 0;
    uint64_t rss = PeakRSSBytes();
    for (const WorkerStats& w : o.workers) {
        load = std::max(load, w.load_seconds);
        rss = std::max(rss, w.peak_rss_bytes);
    }
    r["mode"] = "farm";
    r["iterations"] = o.film.iterations();
    r["interrupted"] = o.interrupted;
    if (!o.stopped_because.empty()) r["stopped_because"] = o.stopped_because;
    r["load_seconds"] = load;
    r["wall_seconds"] = o.seconds;
    r["iterations_per_second"] = double(o.film.iterations()) / secs;
    r["rays"] = o.rays;
    r["rays_per_second"] = double(o.rays) / secs;
    r["samples"] = o.samples;
    r["invalid_samples"] = o.invalid_samples;
    if (st.algorithm != Algorithm::kPT) {
        r["light_vertices"] = o.bidir.light_vertices;
        r["merges"] = o.bidir.merges;
        r["photon_map_bytes"] = o.bidir.photon_map_bytes;
        r["light_pass_seconds"] = double(o.bidir.light_pass_ns) * 1e-9;
        r["grid_build_seconds"] = double(o.bidir.grid_build_ns) * 1e-9;
    }
    r["peak_rss_bytes"] = rss;
    r["coordinator_peak_rss_bytes"] = PeakRSSBytes();
    r["flushes_dropped"] = o.flushes_dropped;
    r["messages_dropped"] = o.messages_dropped;
    r["iterations_requeued"] = o.iterations_requeued;
    r["iterations_from_checkpoint"] = o.iterations_from_checkpoint;
    // The coordinator's cost per accepted flush: validating the frame and summing it.
    r["coordinator_frames_summed"] = o.frames_summed;
    r["coordinator_receive_seconds"] = o.receive_seconds;
    r["coordinator_receive_ms_per_flush"] =
        o.frames_summed ? 1000 * o.receive_seconds / double(o.frames_summed) : 0.0;
    nlohmann::json ws = nlohmann::json::array();
    for (const WorkerStats& w : o.workers) {
        ws.push_back(
            {{"name", w.name},
             {"pid", w.pid},
             {"build_version", w.build_version},
             {"host", w.device.host},
             {"device_cores", w.device.cores},
             {"numa_node", w.device.numa_node},
             {"threads", w.device.threads},
             {"iterations_done", w.iterations_done},
             {"iterations_per_second", double(w.iterations_done) / secs},
             {"iterations_lost_and_redone", w.iterations_lost},
             {"bytes_sent", w.bytes_received},
             {"bytes_per_second", double(w.bytes_received) / secs},
             {"flushes_accepted", w.flushes_accepted},
             {"flushes_dropped", w.flushes_dropped},
             {"rays", w.rays},
             {"render_seconds", w.render_seconds},
             {"convert_seconds", w.convert_seconds},
             {"pack_seconds", w.pack_seconds},
             {"pack_ms_per_flush",
              w.flushes_accepted ? 1000 * w.pack_seconds / double(w.flushes_accepted)
                                 : 0.0},
             {"wait_seconds", w.wait_seconds},
             {"load_seconds", w.load_seconds},
             {"peak_rss_bytes", w.peak_rss_bytes},
             {"refusal", w.refusal}});
    }
    r["workers"] = ws;
    return r;
}

std::vector<std::string> WriteJobOutputs(const FixedFilm& film, nlohmann::json r,
                                         const OutputPlan& plan) {
    const Film f = film.ToFilm();
    return WriteOutputs(plan, ImageRGB{f.width(), f.height(), f.MeanRGB()}, std::move(r));
}

std::string WriteJobOutputs(const FixedFilm& film, nlohmann::json r, const std::string& out,
                            const std::string& report) {
    const OutputPlan plan = PlanOutputNames(out, report);
    WriteJobOutputs(film, std::move(r), plan);
    return plan.report;
}

}  // namespace lumenfarm
