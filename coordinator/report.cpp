#include "coordinator/report.h"

#include <algorithm>

#include "proto/content_hash.h"
#include "util/process.h"

namespace lumenfarm {

namespace {

// A rate over a run that may have taken no measurable time.
double PerSecond(double count, double seconds) { return count / std::max(seconds, 1e-9); }

}  // namespace

nlohmann::json RenderReport(const RenderFacts& f) {
    const RenderSettings& st = f.settings;
    nlohmann::json r;
    r["scene"] = f.scene;
    r["scene_hash"] = HashHex(f.scene_hash);
    r["mode"] = f.mode;
    r["settings"] = {{"algorithm", AlgorithmName(st.algorithm)},
                     {"width", st.width},
                     {"height", st.height},
                     {"seed", st.seed},
                     {"max_depth", st.max_depth},
                     {"rr_depth", st.rr_depth},
                     {"tile_size", st.tile_size},
                     {"radius", st.radius},
                     {"alpha", st.alpha},
                     {"threads", f.threads},
                     {"workers", f.devices},
                     {"iterations_requested", f.iterations_requested},
                     {"time_budget_s", f.time_budget_s}};
    r["iterations"] = f.iterations;
    r["interrupted"] = f.interrupted;
    if (!f.stopped_because.empty()) r["stopped_because"] = f.stopped_because;
    r["load_seconds"] = f.load_seconds;
    r["wall_seconds"] = f.wall_seconds;
    r["iterations_per_second"] = PerSecond(double(f.iterations), f.wall_seconds);
    r["rays"] = f.rays;
    r["rays_per_second"] = PerSecond(double(f.rays), f.wall_seconds);
    r["samples"] = f.samples;
    r["invalid_samples"] = f.invalid_samples;
    if (st.algorithm != Algorithm::kPT) {
        r["light_vertices"] = f.light_vertices;
        r["merges"] = f.merges;
        r["photon_map_bytes"] = f.photon_map_bytes;
        r["light_pass_seconds"] = double(f.light_pass_ns) * 1e-9;
        r["grid_build_seconds"] = double(f.grid_build_ns) * 1e-9;
    }
    r["peak_rss_bytes"] = f.peak_rss_bytes;
    r["error_estimate_rel_mse"] = nullptr;
    r["error_estimate_rmse"] = nullptr;
    r["error_estimate_iterations"] = nullptr;
    if (f.error_estimate) {
        r["error_estimate_rel_mse"] = f.error_estimate->rel_mse;
        r["error_estimate_rmse"] = f.error_estimate->rmse;
        r["error_estimate_iterations"] = {f.error_estimate->iterations_a,
                                          f.error_estimate->iterations_b};
    }
    return r;
}

nlohmann::json DeviceReport(const DeviceFacts& d, double wall_seconds) {
    return {{"name", d.name},
            {"pid", d.pid},
            {"build_version", d.build_version},
            {"host", d.host},
            {"device_cores", d.cores},
            {"numa_node", d.numa_node},
            {"threads", d.threads},
            {"iterations_done", d.iterations_done},
            {"iterations_per_second", PerSecond(double(d.iterations_done), wall_seconds)},
            {"rays", d.rays},
            {"render_seconds", d.render_seconds},
            {"load_seconds", d.load_seconds},
            {"peak_rss_bytes", d.peak_rss_bytes}};
}

}  // namespace lumenfarm
