// One scene, measured: load time (JSON, meshes, textures), BVH build time and memory,
// then iterations/s of PT, BPT and VCM at a resolution and thread count, with a check
// that no sample was NaN or infinite; optionally (--agree) the three algorithms' region
// means at a low resolution with standard errors from per-iteration variance (each
// iteration one sample), to show they converge to the same image.
//
//   bench_scene SCENE.json [--width 1024 --height 768] [--threads 2] [--seconds 20]
//               [--max-iterations 64] [--algos pt,bpt,vcm]
//               [--agree W H ITERATIONS] [--max-depth D]
//
// Memory is the process's resident set (VmRSS / VmHWM from /proc/self/status): run one
// scene per process (bench/bench_scenes.sh does).
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "core/integrator.h"
#include "core/scene.h"

using namespace lumenfarm;
using Clock = std::chrono::steady_clock;

namespace {

double Seconds(Clock::time_point t0) {
    return std::chrono::duration<double>(Clock::now() - t0).count();
}

// A /proc/self/status field in MiB.
double StatusMiB(const char* key) {
    std::ifstream in("/proc/self/status");
    std::string k;
    double kb = 0;
    std::string rest;
    while (in >> k) {
        if (k == key) {
            in >> kb;
            return kb / 1024.0;
        }
        std::getline(in, rest);
    }
    return -1;
}

std::vector<std::string> Split(const std::string& s) {
    std::vector<std::string> out;
    size_t b = 0;
    while (b <= s.size()) {
        const size_t e = std::min(s.find(',', b), s.size());
        if (e > b) out.push_back(s.substr(b, e - b));
        b = e + 1;
    }
    return out;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: bench_scene SCENE.json [options]\n");
        return 2;
    }
    const std::string path = argv[1];
    int W = 1024, H = 768, threads = 2, max_iterations = 64, max_depth = 64;
    double seconds = 20;
    std::vector<std::string> algos = {"pt", "bpt", "vcm"};
    int agree_w = 0, agree_h = 0, agree_n = 0;
    for (int i = 2; i < argc; ++i) {
        const std::string a = argv[i];
        auto next = [&]() -> std::string {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "%s needs a value\n", a.c_str());
                std::exit(2);
            }
            return argv[++i];
        };
        if (a == "--width")
            W = std::stoi(next());
        else if (a == "--height")
            H = std::stoi(next());
        else if (a == "--threads")
            threads = std::stoi(next());
        else if (a == "--seconds")
            seconds = std::stod(next());
        else if (a == "--max-iterations")
            max_iterations = std::stoi(next());
        else if (a == "--max-depth")
            max_depth = std::stoi(next());
        else if (a == "--algos")
            algos = Split(next());
        else if (a == "--agree") {
            agree_w = std::stoi(next());
            agree_h = std::stoi(next());
            agree_n = std::stoi(next());
        } else {
            std::fprintf(stderr, "unknown option %s\n", a.c_str());
            return 2;
        }
    }

    // Load, then build the BVH (RenderContext builds it).
    const double rss0 = StatusMiB("VmRSS:");
    auto t0 = Clock::now();
    Scene scene;
    try {
        scene = LoadScene(path);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "%s\n", e.what());
        return 1;
    }
    const double load_s = Seconds(t0);
    const double rss_scene = StatusMiB("VmRSS:");
    RenderSettings base;
    base.width = W;
    base.height = H;
    base.max_depth = max_depth;
    base.seed = 1;
    t0 = Clock::now();
    RenderContext probe(scene, base);
    const double bvh_s = Seconds(t0);
    std::printf("scene,%s\ntriangles,%zu\nshapes,%zu\nmaterials,%zu\n", path.c_str(),
                scene.triangle_count(), scene.shapes.size(), scene.materials.size());
    std::printf(
        "load_s,%.3f\nbvh_build_s,%.3f\nrss_after_load_MiB,%.1f\nrss_after_bvh_MiB,%."
        "1f\n",
        load_s, bvh_s, rss_scene - rss0, StatusMiB("VmRSS:") - rss0);

    bool all_finite = true;
    tbb::task_arena arena(threads);
    for (const std::string& name : algos) {
        RenderSettings s = base;
        try {
            s.algorithm = ParseAlgorithm(name);
        } catch (const std::exception& e) {
            std::fprintf(stderr, "%s\n", e.what());
            return 2;
        }
        RenderContext ctx(scene, s);
        auto integ = MakeIntegrator(ctx);
        Film film(W, H);
        int n = 0;
        const auto t = Clock::now();
        while (n < max_iterations && (n < 2 || Seconds(t) < seconds)) {
            integ->RunIteration(uint64_t(n), film, arena);
            ++n;
        }
        const double el = Seconds(t);
        const RenderStats& st = integ->stats();
        bool finite = true;
        for (double v : film.sums()) finite &= std::isfinite(v);
        all_finite &= finite && st.invalid_samples == 0;
        std::printf(
            "%s,%dx%d,threads,%d,iterations,%d,seconds,%.2f,it_per_s,%.4f,"
            "rays_per_s,%.3g,invalid_samples,%llu,film_finite,%s,peak_rss_MiB,%.1f\n",
            name.c_str(), W, H, threads, n, el, n / el, double(st.rays.load()) / el,
            (unsigned long long)st.invalid_samples.load(), finite ? "yes" : "NO",
            StatusMiB("VmHWM:"));
        std::fflush(stdout);
    }

    if (agree_n > 1) {
        // Region means (a 4 x 3 grid and the whole image) per channel.
        const int gx = 4, gy = 3, regions = gx * gy + 1;
        struct Est {
            std::vector<double> mean, se;
        };
        std::vector<Est> est;
        for (const std::string& name : algos) {
            RenderSettings s = base;
            s.algorithm = ParseAlgorithm(name);
            s.width = agree_w;
            s.height = agree_h;
            RenderContext ctx(scene, s);
            auto integ = MakeIntegrator(ctx);
            std::vector<double> sum(regions * 3, 0), sum2(regions * 3, 0);
            for (int i = 0; i < agree_n; ++i) {
                Film f(agree_w, agree_h);
                integ->RunIteration(uint64_t(i), f, arena);
                std::vector<double> m(regions * 3, 0);
                for (int y = 0; y < agree_h; ++y)
                    for (int x = 0; x < agree_w; ++x) {
                        const int r = (y * gy / agree_h) * gx + x * gx / agree_w;
                        for (int c = 0; c < 3; ++c) {
                            const double v =
                                f.sums()[3 * size_t(y * agree_w + x) + size_t(c)];
                            m[3 * size_t(r) + size_t(c)] += v;
                            m[3 * size_t(regions - 1) + size_t(c)] += v;
                        }
                    }
                for (int r = 0; r < regions; ++r)
                    for (int c = 0; c < 3; ++c) {
                        const double area = r == regions - 1
                                                ? double(agree_w) * agree_h
                                                : double(agree_w) * agree_h / (gx * gy);
                        const double v = m[3 * size_t(r) + size_t(c)] / area;
                        sum[3 * size_t(r) + size_t(c)] += v;
                        sum2[3 * size_t(r) + size_t(c)] += v * v;
                    }
            }
            Est e;
            for (size_t k = 0; k < sum.size(); ++k) {
                const double mean = sum[k] / agree_n;
                const double var =
                    std::max(0.0, (sum2[k] - sum[k] * mean) / (agree_n - 1));
                e.mean.push_back(mean);
                e.se.push_back(std::sqrt(var / agree_n));
            }
            est.push_back(e);
        }
        std::printf(
            "agree,%dx%d,iterations,%d (region r = row * %d + column, %d = whole "
            "image)\n",
            agree_w, agree_h, agree_n, gx, regions - 1);
        for (size_t a = 1; a < algos.size(); ++a) {
            double worst = 0;
            size_t worst_k = 0;
            for (size_t k = 0; k < est[0].mean.size(); ++k) {
                const double se = std::hypot(est[0].se[k], est[a].se[k]);
                const double z =
                    se > 0 ? std::fabs(est[a].mean[k] - est[0].mean[k]) / se : 0;
                if (z > worst) {
                    worst = z;
                    worst_k = k;
                }
            }
            const double whole = est[0].mean[3 * size_t(regions - 1) + 1];
            std::printf(
                "agree,%s_vs_%s,worst_z,%.2f,region,%zu,channel,%zu,%s,%.5g,%s,%.5g,"
                "whole_image_green_rel_diff,%.4f\n",
                algos[a].c_str(), algos[0].c_str(), worst, worst_k / 3, worst_k % 3,
                algos[0].c_str(), est[0].mean[worst_k], algos[a].c_str(),
                est[a].mean[worst_k],
                whole > 0 ? (est[a].mean[3 * size_t(regions - 1) + 1] - whole) / whole
                          : 0.0);
        }
    }
    return all_finite ? 0 : 1;
}
