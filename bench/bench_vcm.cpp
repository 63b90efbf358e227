// Bidirectional throughput on one scene, in one run, as medians over repeats:
//   - iterations/s of PT, BPT and VCM with 1 and T threads (scaling, and VCM's cost per
//     iteration relative to BPT);
//   - the light-tracing splat strategies (ordered per-chunk bands, the default and the
//   only
//     deterministic one; atomic adds; one spin lock), as BPT light-pass time with 1 and
//     T;
//   - light-vertex memory: bytes per stored vertex, vertices per light path, photon-map
//     bytes per iteration, and the projection to 10 vertices per path at 1024x768 and at
//     the bench's resolution.
// Each measure times the second of two iterations on one integrator (a render's steady
// state: the first allocates the vertex and splat buffers the later ones reuse).
//
//   bench_vcm [--scene S] [--width W --height H] [--threads T] [--repeats R]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <string>
#include <vector>

#include "core/path_tracer.h"
#include "core/vcm.h"

using namespace lumenfarm;
using Clock = std::chrono::steady_clock;

namespace {

double Median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

struct Measure {
    double its_per_s = 0, light_pass_s = 0, vertices_per_path = 0, photon_bytes = 0;
    double cpu_s = 0;  // process CPU seconds of the timed iteration, all threads
};

Measure Run(const RenderContext& ctx, Algorithm a, int threads, uint64_t iteration,
            VertexCM::SplatMode splat) {
    std::unique_ptr<Integrator> integ;
    if (a == Algorithm::kPT)
        integ = std::make_unique<PathTracer>(ctx);
    else {
        auto v = std::make_unique<VertexCM>(
            ctx, a == Algorithm::kBPT ? VertexCM::Mode::kBPT : VertexCM::Mode::kVCM);
        v->set_splat_mode(splat);
        integ = std::move(v);
    }
    tbb::task_arena arena(threads);
    Film film(ctx.settings.width, ctx.settings.height);
    integ->RunIteration(2 * iteration, film, arena);  // warm-up
    const uint64_t light_ns = integ->stats().light_pass_ns.load();
    const uint64_t vertices = integ->stats().light_vertices.load();
    const std::clock_t c0 = std::clock();
    const auto t0 = Clock::now();
    integ->RunIteration(2 * iteration + 1, film, arena);
    const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
    Measure m;
    m.its_per_s = 1 / secs;
    m.cpu_s = double(std::clock() - c0) / CLOCKS_PER_SEC;
    m.light_pass_s = double(integ->stats().light_pass_ns.load() - light_ns) * 1e-9;
    m.vertices_per_path = double(integ->stats().light_vertices.load() - vertices) /
                          (double(ctx.settings.width) * ctx.settings.height);
    m.photon_bytes = double(integ->stats().photon_map_bytes.load());
    return m;
}

}  // namespace

int main(int argc, char** argv) {
    std::string scene_path = std::string(LUMENFARM_SCENES) + "/cornell-box.json";
    int width = 1024, height = 768, threads = 2, repeats = 3;
    for (int i = 1; i < argc; ++i) {
        const bool has = i + 1 < argc;
        if (!std::strcmp(argv[i], "--scene") && has)
            scene_path = argv[++i];
        else if (!std::strcmp(argv[i], "--width") && has)
            width = std::atoi(argv[++i]);
        else if (!std::strcmp(argv[i], "--height") && has)
            height = std::atoi(argv[++i]);
        else if (!std::strcmp(argv[i], "--threads") && has)
            threads = std::atoi(argv[++i]);
        else if (!std::strcmp(argv[i], "--repeats") && has)
            repeats = std::atoi(argv[++i]);
        else {
            std::fprintf(stderr,
                         "usage: bench_vcm [--scene S] [--width W --height H] "
                         "[--threads T] [--repeats R]\n");
            return 2;
        }
    }
    const Scene scene = LoadScene(scene_path);
    RenderSettings st;
    st.width = width;
    st.height = height;
    st.max_depth = 64;
    const RenderContext ctx(scene, st);
    std::printf(
        "# %s at %dx%d, %d repeats (medians), iteration = %d camera + %d light paths\n",
        scene_path.c_str(), width, height, repeats, width * height, width * height);
    std::printf("measure,algorithm,threads,median,unit\n");

    const Algorithm algos[] = {Algorithm::kPT, Algorithm::kBPT, Algorithm::kVCM};
    double its[3][2] = {};
    Measure vcm_mem;
    for (int ai = 0; ai < 3; ++ai)
        for (int ti = 0; ti < 2; ++ti) {
            const int t = ti == 0 ? 1 : threads;
            std::vector<double> v, cpu;
            for (int r = 0; r < repeats; ++r) {
                const Measure m =
                    Run(ctx, algos[ai], t, uint64_t(r), VertexCM::SplatMode::kOrdered);
                v.push_back(m.its_per_s);
                cpu.push_back(m.cpu_s);
                if (algos[ai] == Algorithm::kVCM) vcm_mem = m;
            }
            its[ai][ti] = Median(v);
            std::printf("iterations_per_s,%s,%d,%.4g,it/s\n", AlgorithmName(algos[ai]), t,
                        its[ai][ti]);
            // On a shared machine wall time includes waiting for a core; CPU time not.
            std::printf("cpu_s_per_iteration,%s,%d,%.4g,s\n", AlgorithmName(algos[ai]), t,
                        Median(cpu));
        }

    const char* splat_names[] = {"ordered", "atomic", "spinlock"};
    double splat[3][2] = {};
    for (int si = 0; si < 3; ++si)
        for (int ti = 0; ti < 2; ++ti) {
            const int t = ti == 0 ? 1 : threads;
            std::vector<double> v;
            for (int r = 0; r < repeats; ++r)
                v.push_back(
                    Run(ctx, Algorithm::kBPT, t, uint64_t(r), VertexCM::SplatMode(si))
                        .light_pass_s);
            splat[si][ti] = Median(v);
            std::printf("bpt_light_pass_s,%s,%d,%.4g,s\n", splat_names[si], t,
                        splat[si][ti]);
        }

    // Bytes per stored light vertex: BPT keeps one copy (read where the light pass wrote
    // it); VCM a second in the grid's slot order, as positions and merge records
    // (light_vertex.h's MergeVertex), and the grid 4 bytes per bucket (a power of two at
    // or above the vertex count).
    const double per_vertex_bpt = sizeof(LightVertex);
    const double per_vertex_vcm =
        double(sizeof(LightVertex) + sizeof(Vec3) + sizeof(MergeVertex));
    auto pow2_at_least = [](double n) {
        double p = 1;
        while (p < n) p *= 2;
        return p;
    };
    auto mib = [](double b) { return b / (1 << 20); };
    std::printf("\nsummary:\n");
    for (int ai = 0; ai < 3; ++ai)
        std::printf("  %-4s %d vs 1 thread: %.2fx (%.3g -> %.3g it/s)\n",
                    AlgorithmName(algos[ai]), threads, its[ai][1] / its[ai][0],
                    its[ai][0], its[ai][1]);
    std::printf("  VCM / BPT time per iteration: %.2f (1 thread), %.2f (%d threads)\n",
                its[1][0] / its[2][0], its[1][1] / its[2][1], threads);
    for (int si = 0; si < 3; ++si)
        std::printf("  splats %-8s light pass %.3f s (1 thread), %.3f s (%d threads)%s\n",
                    splat_names[si], splat[si][0], splat[si][1], threads,
                    si == 0 ? "  [deterministic, kept]" : "  [order-dependent sums]");
    std::printf(
        "  light vertex: %zu bytes (BPT: %.0f bytes per vertex; VCM: %.0f, with "
        "its slot-ordered copy of %zu + %zu bytes, plus 4 per grid bucket)\n",
        sizeof(LightVertex), per_vertex_bpt, per_vertex_vcm, sizeof(Vec3),
        sizeof(MergeVertex));
    std::printf(
        "  measured: %.2f stored vertices per light path, photon map %.1f "
        "MiB/iteration (VCM)\n",
        vcm_mem.vertices_per_path, mib(vcm_mem.photon_bytes));
    const double sizes[2][2] = {{1024, 768}, {double(width), double(height)}};
    const int n_sizes = width == 1024 && height == 768 ? 1 : 2;
    for (int si = 0; si < n_sizes; ++si) {
        const double* wh = sizes[si];
        const double v = wh[0] * wh[1] * 10;  // one light path per pixel
        std::printf(
            "  projected at %.0fx%.0f, 10 vertices per path: %zu bytes/vertex -> "
            "%.0f MiB of light vertices (BPT); VCM %.0f MiB + %.1f MiB of grid "
            "buckets\n",
            wh[0], wh[1], sizeof(LightVertex), mib(v * per_vertex_bpt),
            mib(v * per_vertex_vcm), mib(pow2_at_least(v) * 4.0));
    }
    return 0;
}
