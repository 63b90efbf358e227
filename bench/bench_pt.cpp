// Path tracer throughput against raw Embree throughput, and thread scaling, in one run on
// one scene:
//   (a) raw: Accel::Intersect/Occluded (one rtcIntersect1/rtcOccluded1 each) on
//       (a1) random rays inside the scene bounds and (a2) the path tracer's own rays,
//       recorded from one iteration and replayed one by one (rtcIntersect1 /
//       rtcOccluded1) and (a3) in the batches the path tracer cast them, through
//       Accel's packet queries with its coherence hints;
//   (b) the path tracer's rays/s and iterations/s with 1 and T threads;
//   (c) the machine's own scaling ceiling: a pure-ALU loop on 1 and T threads.
// Each figure is the median of --repeats runs. Prints a CSV block and a summary.
//
//   bench_pt [--scene S] [--width W --height H] [--threads T] [--repeats R] [--iterations
//   N]
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "core/bsdf.h"
#include "core/path_tracer.h"
#include "core/rng.h"

using namespace lumenfarm;
using Clock = std::chrono::steady_clock;

namespace {

double Seconds(Clock::time_point t0) {
    return std::chrono::duration<double>(Clock::now() - t0).count();
}

double Median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

struct RecordedRay {
    Ray ray;
    bool shadow;
};

// The path tracer's rays as it cast them: in batches (a run of `n` rays from `start`).
struct RecordedBatch {
    size_t start;
    int n;
    bool shadow, coherent;
};
struct Recording {
    std::vector<RecordedRay> rays;
    std::vector<RecordedBatch> batches;
};

void Record(void* user, const Ray* rays, int n, bool shadow, bool coherent) {
    auto& rec = *static_cast<Recording*>(user);
    rec.batches.push_back({rec.rays.size(), n, shadow, coherent});
    for (int i = 0; i < n; ++i) rec.rays.push_back({rays[i], shadow});
}

// Rays per second for replaying `rays` one by one with `threads` threads.
double ReplayRate(const Accel& accel, const std::vector<RecordedRay>& rays, int threads) {
    tbb::task_arena arena(threads);
    std::atomic<uint64_t> sink{0};
    const auto t0 = Clock::now();
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, rays.size(), 4096),
                          [&](const tbb::blocked_range<size_t>& r) {
                              uint64_t hits = 0;
                              for (size_t i = r.begin(); i != r.end(); ++i) {
                                  const RecordedRay& rr = rays[i];
                                  if (rr.shadow)
                                      hits += accel.Occluded(rr.ray);
                                  else
                                      hits += accel.Intersect(rr.ray).valid();
                              }
                              sink += hits;
                          });
    });
    return double(rays.size()) / Seconds(t0);
}

// Rays per second for replaying the recording batch by batch, through Accel's batch
// queries with the path tracer's coherence hints, with `threads` threads.
double BatchReplayRate(const Accel& accel, const Recording& rec, int threads) {
    tbb::task_arena arena(threads);
    std::atomic<uint64_t> sink{0};
    const auto t0 = Clock::now();
    arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<size_t>(0, rec.batches.size(), 16),
            [&](const tbb::blocked_range<size_t>& r) {
                std::vector<Ray> rays;
                std::vector<SurfaceHit> hits;
                std::vector<char> occluded;
                uint64_t count = 0;
                for (size_t b = r.begin(); b != r.end(); ++b) {
                    const RecordedBatch& batch = rec.batches[b];
                    rays.resize(size_t(batch.n));
                    for (int i = 0; i < batch.n; ++i)
                        rays[size_t(i)] = rec.rays[batch.start + size_t(i)].ray;
                    if (batch.shadow) {
                        occluded.resize(size_t(batch.n));
                        accel.Occluded(rays.data(), batch.n,
                                       reinterpret_cast<bool*>(occluded.data()),
                                       batch.coherent);
                        for (char o : occluded) count += o != 0;
                    } else {
                        hits.resize(size_t(batch.n));
                        accel.Intersect(rays.data(), batch.n, hits.data(),
                                        batch.coherent);
                        for (const SurfaceHit& h : hits) count += h.valid();
                    }
                }
                sink += count;
            });
    });
    return double(rec.rays.size()) / Seconds(t0);
}

double SpinRate(int threads) {
    // Independent ALU work per thread: the best scaling this machine can give.
    const auto t0 = Clock::now();
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t)
        pool.emplace_back([] {
            volatile double x = 0;
            for (long i = 0; i < 100000000; ++i) x = x + double(i) * 1e-9;
        });
    for (auto& th : pool) th.join();
    return threads / Seconds(t0);
}

}  // namespace

int main(int argc, char** argv) {
    std::string scene_path = std::string(LUMENFARM_SCENES) + "/cornell-box.json";
    int width = 512, height = 384, threads = 2, repeats = 5, iterations = 8;
    for (int i = 1; i < argc; ++i) {
        auto next = [&] {
            return i + 1 < argc
                       ? argv[++i]
                       : (std::fprintf(stderr, "missing value\n"), std::exit(2), nullptr);
        };
        if (!std::strcmp(argv[i], "--scene"))
            scene_path = next();
        else if (!std::strcmp(argv[i], "--width"))
            width = std::atoi(next());
        else if (!std::strcmp(argv[i], "--height"))
            height = std::atoi(next());
        else if (!std::strcmp(argv[i], "--threads"))
            threads = std::atoi(next());
        else if (!std::strcmp(argv[i], "--repeats"))
            repeats = std::atoi(next());
        else if (!std::strcmp(argv[i], "--iterations"))
            iterations = std::atoi(next());
        else {
            std::fprintf(stderr, "unknown option %s\n", argv[i]);
            return 2;
        }
    }
    const Scene scene = LoadScene(scene_path);
    RenderSettings st;
    st.width = width;
    st.height = height;
    const RenderContext ctx(scene, st);
    PathTracer pt(ctx);

    // The path tracer's own rays: one iteration on one thread, recorded.
    Recording rec;
    rec.rays.reserve(size_t(width) * height * 8);
    {
        tbb::task_arena one(1);
        Film film(width, height);
        pt.set_ray_recorder(&Record, &rec);
        pt.RunIteration(1000, film, one);
        pt.set_ray_recorder(nullptr, nullptr);
    }
    const std::vector<RecordedRay>& pt_rays = rec.rays;
    size_t shadow = 0;
    for (const auto& r : pt_rays) shadow += r.shadow;

    // Random rays inside the scene bounds, as many as the path tracer cast.
    std::vector<RecordedRay> random_rays(pt_rays.size());
    const Bounds3 b = ctx.accel.bounds();
    for (size_t i = 0; i < random_rays.size(); ++i) {
        Sampler s(StreamKey(1, 0, StreamPurpose::kTest, i));
        const Vec3 o = b.lo + b.Diagonal() * Vec3(s.Get1D(), s.Get1D(), s.Get1D());
        random_rays[i] = {Ray{o, SampleUniformSphere(s.Get1D(), s.Get1D())}, false};
    }

    std::printf(
        "# scene %s, %dx%d, %zu rays per PT iteration (%.0f%% shadow), %d repeats\n",
        scene_path.c_str(), width, height, pt_rays.size(),
        100.0 * double(shadow) / double(pt_rays.size()), repeats);
    std::printf("measure,threads,median,unit\n");
    struct Row {
        double random, replay, batch, pt_rays, pt_its, spin;
    };
    std::vector<Row> rows;
    for (int t : {1, threads}) {
        std::vector<double> rnd, rep, bat, prs, pis, spn;
        for (int r = 0; r < repeats; ++r) {
            // Interleave the measurements so that machine noise hits all of them alike.
            rnd.push_back(ReplayRate(ctx.accel, random_rays, t));
            rep.push_back(ReplayRate(ctx.accel, pt_rays, t));
            bat.push_back(BatchReplayRate(ctx.accel, rec, t));
            tbb::task_arena arena(t);
            Film film(width, height);
            const uint64_t rays0 = pt.stats().rays;
            const auto t0 = Clock::now();
            for (int it = 0; it < iterations; ++it)
                pt.RunIteration(uint64_t(r * iterations + it), film, arena);
            const double secs = Seconds(t0);
            prs.push_back(double(pt.stats().rays - rays0) / secs);
            pis.push_back(iterations / secs);
            spn.push_back(SpinRate(t));
        }
        Row row{Median(rnd), Median(rep), Median(bat),
                Median(prs), Median(pis), Median(spn)};
        rows.push_back(row);
        std::printf("embree_random_rays_per_s,%d,%.4g,rays/s\n", t, row.random);
        std::printf("embree_pt_distribution_rays_per_s,%d,%.4g,rays/s\n", t, row.replay);
        std::printf("embree_pt_batches_rays_per_s,%d,%.4g,rays/s\n", t, row.batch);
        std::printf("pt_rays_per_s,%d,%.4g,rays/s\n", t, row.pt_rays);
        std::printf("pt_iterations_per_s,%d,%.4g,it/s\n", t, row.pt_its);
        std::printf("alu_loop_rate,%d,%.4g,loops/s\n", t, row.spin);
    }
    const Row& r1 = rows[0];
    const Row& rt = rows[1];
    std::printf("\nsummary (%d threads):\n", threads);
    std::printf("  PT rays/s vs raw Embree on PT's own rays: %.1f%%\n",
                100 * rt.pt_rays / rt.replay);
    std::printf("  PT rays/s vs raw Embree on PT's batches:  %.1f%%\n",
                100 * rt.pt_rays / rt.batch);
    std::printf("  Embree on PT's rays, batches vs one by one: %.2fx\n",
                rt.batch / rt.replay);
    std::printf("  PT rays/s vs raw Embree on random rays:   %.1f%%\n",
                100 * rt.pt_rays / rt.random);
    std::printf("  PT iterations/s, %d vs 1 thread:          %.2fx\n", threads,
                rt.pt_its / r1.pt_its);
    std::printf("  Embree replay, %d vs 1 thread:            %.2fx\n", threads,
                rt.replay / r1.replay);
    std::printf("  ALU loop (machine ceiling), %d vs 1:      %.2fx\n", threads,
                rt.spin / r1.spin);
    std::printf("  PT scaling relative to the ceiling:       %.1f%%\n",
                100 * (rt.pt_its / r1.pt_its) / (rt.spin / r1.spin));
    return 0;
}
