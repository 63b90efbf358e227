// A worker's per-iteration cost against the in-process renderer's, in one process: the
// same integrator renders iterations alternately (a) into a plain film, as `render
// --in-process` does, and (b) into a worker's scratch film whose tile sink rounds each
// tile into the exact flush sums (FlushFilm), ended by EndIteration, with a flush packed
// every K iterations. Alternating cancels most of the machine's drift; the medians and
// their ratio are printed. No ZeroMQ, no coordinator: what is left of the farm's cost
// (bench/farm_bench.sh) beyond this ratio is transport and the coordinator.
//
//   bench_farm_iteration [SCENE.json] [--algo pt] [--width 1024] [--height 768]
//                        [--threads 2] [--iterations 40] [--flush-every 8]
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "core/integrator.h"
#include "core/scene.h"
#include "proto/fixed_film.h"

using namespace lumenfarm;

namespace {
using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) {
    return std::chrono::duration<double>(Clock::now() - t).count();
}
double Median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0 : v[v.size() / 2];
}
}  // namespace

int main(int argc, char** argv) {
    std::string scene_path = std::string(LUMENFARM_SCENES) + "/cornell-box.json";
    RenderSettings st;
    st.width = 1024;
    st.height = 768;
    st.seed = 1;
    int threads = 2, iterations = 40, flush_every = 8;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        const auto next = [&]() -> std::string {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "%s needs a value\n", a.c_str());
                std::exit(2);
            }
            return argv[++i];
        };
        if (a == "--algo")
            st.algorithm = ParseAlgorithm(next());
        else if (a == "--width")
            st.width = std::stoi(next());
        else if (a == "--height")
            st.height = std::stoi(next());
        else if (a == "--threads")
            threads = std::stoi(next());
        else if (a == "--iterations")
            iterations = std::stoi(next());
        else if (a == "--flush-every")
            flush_every = std::max(1, std::stoi(next()));
        else if (a[0] != '-')
            scene_path = a;
        else {
            std::fprintf(stderr, "unknown option %s\n", a.c_str());
            return 2;
        }
    }
    const Scene scene = LoadScene(scene_path);
    const RenderContext ctx(scene, st);
    auto plain_integrator = MakeIntegrator(ctx);
    auto worker_integrator = MakeIntegrator(ctx);
    tbb::task_arena arena(threads);

    Film plain(st.width, st.height), scratch(st.width, st.height);
    FlushFilm sum(st.width, st.height);
    FlushTileSink rounder(&sum);
    scratch.set_tile_sink(&rounder);
    std::string frame;
    std::vector<double> t_plain, t_worker, t_pack;
    for (int it = 0; it < 2 * iterations; ++it) {
        const uint64_t i = uint64_t(it / 2);
        const auto t0 = Clock::now();
        if (it % 2 == 0) {
            plain_integrator->RunIteration(i, plain, arena);
            t_plain.push_back(Since(t0));
        } else {
            worker_integrator->RunIteration(i, scratch, arena);
            sum.EndIteration(scratch, arena);
            t_worker.push_back(Since(t0));
            if (sum.iterations() == uint64_t(flush_every)) {
                const auto t1 = Clock::now();
                sum.TakeFrame(frame, arena);
                t_pack.push_back(Since(t1));
            }
        }
    }
    const double a = Median(t_plain), b = Median(t_worker), p = Median(t_pack);
    std::printf("scene %s, %s %dx%d, %d thread(s), %d iterations each\n",
                scene_path.c_str(), AlgorithmName(st.algorithm), st.width, st.height,
                threads, iterations);
    std::printf("median ms per iteration: in-process %.2f, worker %.2f (ratio %.4f)\n",
                1e3 * a, 1e3 * b, a / b);
    std::printf(
        "pack ms per flush of %d: %.2f (%.2f per iteration); with it the ratio is %.4f\n",
        flush_every, 1e3 * p, 1e3 * p / flush_every, a / (b + p / flush_every));
    return 0;
}
