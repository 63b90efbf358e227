// The live error estimate (core/error_metrics.h, coordinator/local_estimate.h,
// coordinator/half_sums.h), the target-error stop, snapshots and `lumenfarm compare`.
//
// Accuracy: a tiny image (48x32) is rendered to 16, 32 and 64 iterations with one seed;
// the reference is the same scene rendered much longer with another seed (independent
// noise). The reference's own noise adds to the measured error, so its own estimated MSE
// is subtracted: true MSE ~ MSE(image, reference) - estimated MSE(reference). The
// estimate must be within a factor 2 of that RMSE.
#include <tbb/task_arena.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>

#include "coordinator/half_sums.h"
#include "coordinator/local_estimate.h"
#include "coordinator/snapshots.h"
#include "core/image_io.h"
#include "core/integrator.h"
#include "core/scene.h"
#include "scheduler_harness.h"
#include "tests/coordinator/cli.h"

using namespace lumenfarm;
using namespace lumenfarm::test;
namespace fs = std::filesystem;

namespace {

const std::string kRepoScenes = std::string(LUMENFARM_TEST_SCENES) + "/../../scenes";

// The reference length in iterations (`fallback`: 8x or 4x the longest image, its own
// noise subtracted); LUMENFARM_TEST_REFERENCE_ITERATIONS overrides it.
uint64_t ReferenceIterations(uint64_t fallback) {
    const char* v = std::getenv("LUMENFARM_TEST_REFERENCE_ITERATIONS");
    return v && *v ? std::strtoull(v, nullptr, 10) : fallback;
}

struct Rendered {
    std::vector<float> mean;
    std::optional<ErrorEstimate> estimate;
};

// Renders `scene` with `algo` and `seed` and returns its mean image and estimate after
// each count in `at` (ascending).
std::vector<Rendered> RenderAt(const Scene& scene, Algorithm algo, uint64_t seed,
                               const std::vector<uint64_t>& at) {
    RenderSettings s;
    s.algorithm = algo;
    s.width = 48;
    s.height = 32;
    s.seed = seed;
    s.max_depth = 8;
    RenderContext ctx(scene, s);
    auto integ = MakeIntegrator(ctx);
    tbb::task_arena arena(2);
    Film film(ctx.settings.width, ctx.settings.height);
    LocalHalves halves(film);
    std::vector<Rendered> out;
    uint64_t it = 0;
    for (const uint64_t n : at) {
        for (; it < n; ++it) {
            halves.BeforeIteration(it, film, arena);
            integ->RunIteration(it, film, arena);
            halves.AfterIteration(it, film, arena);
        }
        out.push_back({film.MeanRGB(), halves.Estimate(film)});
    }
    return out;
}

void CheckEstimateAgainstReference(const std::string& scene_path,
                                   uint64_t ref_iterations) {
    const Scene scene = LoadScene(scene_path);
    for (const Algorithm algo : {Algorithm::kPT, Algorithm::kBPT}) {
        const Rendered ref =
            RenderAt(scene, algo, 1001, {ReferenceIterations(ref_iterations)})[0];
        REQUIRE(ref.estimate);
        const std::vector<Rendered> runs = RenderAt(scene, algo, 7, {16, 32, 64});
        const uint64_t counts[] = {16, 32, 64};
        for (size_t k = 0; k < runs.size(); ++k) {
            REQUIRE(runs[k].estimate);
            const ImageDifference d =
                CompareImages(runs[k].mean.data(), ref.mean.data(), ref.mean.size());
            const double ref_mse = ref.estimate->rmse * ref.estimate->rmse;
            const double true_rmse =
                std::sqrt(std::max(d.rmse * d.rmse - ref_mse, 1e-30));
            const double ratio = runs[k].estimate->rmse / true_rmse;
            INFO(scene_path << " " << AlgorithmName(algo) << " at " << counts[k]
                            << " iterations: estimated RMSE " << runs[k].estimate->rmse
                            << ", true " << true_rmse << " (vs reference " << d.rmse
                            << ", reference's own " << ref.estimate->rmse << "), ratio "
                            << ratio);
            CHECK(ratio >= 0.5);
            CHECK(ratio <= 2.0);
            // The relative MSE is not checked: where most samples are still zero (a
            // dark room lit through windows) or one is a firefly, the image's own mean
            // in its denominator makes it low (README, "Error estimate").
            const double rel_ratio =
                std::sqrt(runs[k].estimate->rel_mse / std::max(d.rel_mse, 1e-30));
            WARN(scene_path << " " << AlgorithmName(algo) << " at " << counts[k]
                            << ": RMSE ratio " << ratio
                            << ", sqrt relative MSE ratio (reference noise included) "
                            << rel_ratio);
        }
    }
}

nlohmann::json ReadJson(const std::string& path) {
    return nlohmann::json::parse(std::ifstream(path));
}

}  // namespace

TEST_CASE("the half-sum estimator recovers a known variance", "[estimate]") {
    std::mt19937_64 rng(5);
    std::normal_distribution<double> noise(0.0, 1.0);
    const uint64_t n_a = 10, n_b = 6;  // unequal halves, as the farm makes them
    const double sigma = 0.5, mean = 2.0;
    HalfSumEstimator est(n_a, n_b);
    for (int v = 0; v < 20000; ++v) {
        double a = 0, b = 0;
        for (uint64_t i = 0; i < n_a; ++i) a += mean + sigma * noise(rng);
        for (uint64_t i = 0; i < n_b; ++i) b += mean + sigma * noise(rng);
        est.Add(a, b);
    }
    const ErrorEstimate e = est.Finish();
    const double expected = sigma / std::sqrt(double(n_a + n_b));
    CHECK(e.rmse == Approx(expected).epsilon(0.03));
    CHECK(e.rel_mse ==
          Approx(expected * expected / (mean * mean + kRelMseEpsilon)).epsilon(0.06));
    CHECK(e.iterations_a == n_a);
    CHECK(e.iterations_b == n_b);
    CHECK_FALSE(HalvesEstimable(1, 5));
    CHECK(HalvesEstimable(2, 2));
}

TEST_CASE("CompareImages gives RMSE, relative MSE and the largest difference",
          "[estimate]") {
    const float img[] = {1, 2, 3, 0};
    const float ref[] = {1, 1, 3, 2};
    const ImageDifference d = CompareImages(img, ref, 4);
    CHECK(d.rmse == Approx(std::sqrt(5.0 / 4)));
    CHECK(d.rel_mse == Approx((1 / (1 + 0.01) + 4 / (4 + 0.01)) / 4));
    CHECK(d.max_abs_diff == 2);
}

TEST_CASE("the farm's halves give the exact total and the estimate", "[estimate]") {
    // Two halves of integer-valued iterations: the total's film is the one sum.
    Film one(4, 2);
    FixedFilm a(4, 2), b(4, 2), all(4, 2);
    for (int it = 0; it < 6; ++it) {
        one.Clear();
        for (int y = 0; y < 2; ++y)
            for (int x = 0; x < 4; ++x) one.Add(x, y, Color(it + x, 2 * it + y, 1));
        one.set_iterations(1);
        HalfFor(a, b).AddIteration(one);
        all.AddIteration(one);
    }
    CHECK(a.iterations() == 3);
    CHECK(b.iterations() == 3);
    CHECK(FilmOfHalves(a, b).sums() == all.ToFilm().sums());
    CHECK(DenseOfHalves(a, b) == std::string(all.dense()));
    FixedFilm back = all;
    back.Subtract(b);
    CHECK(back.sums() == a.sums());
    REQUIRE(EstimateFromHalves(a, b));
    CHECK(EstimateFromHalves(a, b)->rmse > 0);
}

TEST_CASE("the in-process halves are alternating blocks, exact at every iteration",
          "[estimate]") {
    // Block lengths: pairs of 1, 1, 2, 2, 4, 4, 8, 8, then 16 for ever.
    std::vector<uint64_t> lengths;
    for (uint64_t b = 0; b < 20; ++b) lengths.push_back(LocalHalves::BlockLength(b));
    CHECK(lengths == std::vector<uint64_t>{1, 1, 1, 1, 2, 2, 2,  2,  4,  4,
                                           4, 4, 8, 8, 8, 8, 16, 16, 16, 16});
    // Integer-valued iterations (exact sums): after every iteration the estimate equals
    // the one of halves built directly from the schedule, inside B blocks too.
    const int w = 5, h = 3;
    Film film(w, h);
    LocalHalves halves(film);
    FixedFilm a(w, h), b(w, h);
    Film one(w, h);
    tbb::task_arena arena(2);
    std::mt19937 rng(3);
    std::vector<bool> in_b;  // the schedule, iteration by iteration
    for (uint64_t block = 0; in_b.size() < 100; ++block)
        for (uint64_t k = 0; k < LocalHalves::BlockLength(block); ++k)
            in_b.push_back(block % 2 == 1);
    for (uint64_t it = 0; it < 100; ++it) {
        one.Clear();
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x)
                one.Add(x, y, Color(float(rng() % 64), float(rng() % 64), 1));
        one.set_iterations(1);
        halves.BeforeIteration(it, film, arena);
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                const size_t i = 3 * (size_t(y) * w + x);
                film.Add(x, y,
                         Color(float(one.sums()[i]), float(one.sums()[i + 1]),
                               float(one.sums()[i + 2])));
            }
        film.AddIterations(1);
        halves.AfterIteration(it, film, arena);
        (in_b[it] ? b : a).AddIteration(one);
        INFO("iteration " << it);
        REQUIRE(halves.b_iterations() == b.iterations());
        const auto want = EstimateFromHalves(a, b), got = halves.Estimate(film);
        REQUIRE(bool(want) == bool(got));
        if (!want) continue;
        CHECK(got->iterations_a == want->iterations_a);
        CHECK(got->iterations_b == want->iterations_b);
        CHECK(got->rel_mse == Approx(want->rel_mse).epsilon(1e-12));
        CHECK(got->rmse == Approx(want->rmse).epsilon(1e-12));
    }
}

TEST_CASE("snapshot times parse and bad ones are refused", "[estimate]") {
    CHECK(ParseSnapshotTimes("pow2:3") == std::vector<double>{1, 2, 4, 8});
    CHECK(ParseSnapshotTimes("0.5,1,3") == std::vector<double>{0.5, 1, 3});
    CHECK_THROWS_WITH(ParseSnapshotTimes("2,1"), Catch::Contains("ascend"));
    CHECK_THROWS_WITH(ParseSnapshotTimes("1,x"), Catch::Contains("'x'"));
    CHECK_THROWS_WITH(ParseSnapshotTimes("pow2:-1"), Catch::Contains("pow2:K"));
    CHECK_THROWS(ParseSnapshotTimes("0"));
    CHECK_THROWS(ParseSnapshotTimes(""));
}

TEST_CASE("the live estimate is within a factor 2 of the true RMSE on the Cornell box",
          "[estimate][slow]") {
    CheckEstimateAgainstReference(kRepoScenes + "/cornell-box.json", 512);
}

TEST_CASE("the live estimate is within a factor 2 of the true RMSE in a living room",
          "[estimate][slow]") {
    const char* assets = std::getenv("LUMENFARM_ASSETS");
    if (!assets || !*assets || !fs::is_directory(assets)) {
        WARN("skipped: set LUMENFARM_ASSETS to the shared scenes");
        return;
    }
    CheckEstimateAgainstReference(kRepoScenes + "/living-room.json", 256);
}

TEST_CASE("a target error stops the render once the estimate is below it",
          "[estimate][cli]") {
    const std::string scene = kRepoScenes + "/cornell-box.json";
    const std::string common =
        "render " + scene + " --width 24 --height 16 --seed 7 --no-progress --threads 1 ";
    // The estimate after 40 iterations is the target.
    REQUIRE(
        Run(common + "--in-process --iterations 40 --out " + Tmp("lf_te_40.exr")).code ==
        0);
    const double target = ReadJson(Tmp("lf_te_40.json"))["error_estimate_rel_mse"];
    const std::string reference = Tmp("lf_te_ref.exr");
    REQUIRE(Run("render " + scene +
                " --width 24 --height 16 --seed 1001 --no-progress --in-process "
                "--iterations 2048 --out " +
                reference)
                .code == 0);
    // In-process the check follows every iteration: the stop is within 20 % of the
    // target. On the farm the check follows every summed flush and the estimate moves by
    // a flush's iterations at a time: the estimate that stopped it (the coordinator's
    // log) measured 0.84-1.00 of the target here in 30 runs, bounded at 0.7. The final
    // flushes collected after the stop add iterations, and the final estimate, noisy (a
    // bright path in one half moves it), measured 0.71-1.63 of the target: not bounded.
    for (const std::string layout :
         {"--in-process", "--workers 2 --flush-ms 1 --credits 1"}) {
        INFO(layout);
        const bool farm = layout != "--in-process";
        const std::string out = Tmp("lf_te_stop.exr");
        const Result r = Run(common + layout + " --iterations 100000 --target-error " +
                             std::to_string(target) + " --out " + out);
        INFO(r.output);
        REQUIRE(r.code == 0);
        const auto rep = ReadJson(Tmp("lf_te_stop.json"));
        CHECK(rep["stopped_because"] == "target error reached");
        const double final_estimate = rep["error_estimate_rel_mse"];
        double at_stop = final_estimate;
        if (farm) {
            std::smatch m;
            const std::regex line(
                "estimated relative MSE ([0-9.e+-]+) below the target [0-9.e+-]+ after "
                "([0-9]+) iterations");
            REQUIRE(std::regex_search(r.output, m, line));
            at_stop = std::stod(m[1]);
            CHECK(std::stoull(m[2]) <= rep["iterations"].get<uint64_t>());
            CHECK(std::isfinite(final_estimate));
            CHECK(final_estimate > 0);
        }
        INFO("estimate at stop " << at_stop << " for a target " << target << " after "
                                 << rep["iterations"] << " iterations");
        CHECK(at_stop <= target * (farm ? 1 + 1e-5 : 1));  // the log prints 6 digits
        CHECK(at_stop >= (farm ? 0.7 : 0.8) * target);
        // Stated, not checked (the estimate's own accuracy is the test above): the true
        // relative MSE at the stop against a 2048-iteration reference.
        const ImageRGB img = ReadEXR(out), ref = ReadEXR(reference);
        WARN(layout
             << ": stopped after " << rep["iterations"] << " iterations, estimate "
             << at_stop / target << " x the target at the stop, "
             << final_estimate / target << " at the end, true relative MSE "
             << CompareImages(img.rgb.data(), ref.rgb.data(), ref.rgb.size()).rel_mse /
                    target
             << " x the target");
    }
    // RMSE as the target; --target-rmse alone is refused.
    const Result r = Run(common + "--in-process --target-error 1e9 --target-rmse --out " +
                         Tmp("lf_te_rmse.exr"));
    INFO(r.output);
    CHECK(r.code == 0);
    CHECK(ReadJson(Tmp("lf_te_rmse.json"))["iterations"] == 4);  // 2 per half
    CHECK(Run(common + "--target-rmse --out " + Tmp("lf_te_x.exr")).code == 2);
}

TEST_CASE("snapshots are the exact running image, listed in snapshots.json",
          "[estimate][cli]") {
    const std::string scene = kRepoScenes + "/cornell-box.json";
    const std::string dir = Tmp("lf_snapshots");
    fs::remove_all(dir);
    const std::string common =
        "render " + scene + " --width 24 --height 16 --seed 7 --no-progress --threads 1 ";
    for (const std::string layout : {"--in-process", "--workers 2 --flush-ms 20"}) {
        INFO(layout);
        fs::remove_all(dir);
        const Result r = Run(common + layout + " --time 1.6 --snapshot-at 0.3,0.6,1.2 " +
                             "--snapshot-dir " + dir + " --out " + Tmp("lf_snap.exr"));
        INFO(r.output);
        REQUIRE(r.code == 0);
        const auto list = ReadJson(dir + "/snapshots.json");
        REQUIRE(list.size() == 3);
        uint64_t last = 0;
        for (size_t i = 0; i < list.size(); ++i) {
            CHECK(list[i]["index"] == i);
            CHECK(list[i]["seconds"].get<double>() >= list[i]["requested_seconds"]);
            const uint64_t n = list[i]["iterations"];
            CHECK(n > last);
            last = n;
            REQUIRE(fs::exists(dir + "/" + list[i]["file"].get<std::string>()));
        }
        CHECK(list[2]["error_estimate_rel_mse"].is_number());
        if (std::string(layout) == "--in-process") {
            // The snapshot of N iterations is the N-iteration render, bit for bit.
            const uint64_t n = list[1]["iterations"];
            REQUIRE(Run(common + "--in-process --iterations " + std::to_string(n) +
                        " --out " + Tmp("lf_snap_n.exr"))
                        .code == 0);
            CHECK(ReadEXR(dir + "/" + list[1]["file"].get<std::string>()).rgb ==
                  ReadEXR(Tmp("lf_snap_n.exr")).rgb);
        }
    }
    CHECK(Run(common + "--in-process --snapshot-at 1 --snapshot-dir /proc/nope").code ==
          2);
    CHECK(Run(common + "--in-process --snapshot-at 2,1 --snapshot-dir " + dir).code == 2);
}

TEST_CASE("compare prints the metrics and refuses missing or mismatched files",
          "[estimate][cli]") {
    const std::string scene = kRepoScenes + "/cornell-box.json";
    const std::string a = Tmp("lf_cmp_a.exr"), b = Tmp("lf_cmp_b.exr"),
                      c = Tmp("lf_cmp_c.exr");
    REQUIRE(Run("render " + scene +
                " --in-process --width 24 --height 16 --iterations 2 "
                "--no-progress --out " +
                a)
                .code == 0);
    REQUIRE(Run("render " + scene +
                " --in-process --width 24 --height 16 --iterations 2 "
                "--seed 9 --no-progress --out " +
                b)
                .code == 0);
    REQUIRE(Run("render " + scene +
                " --in-process --width 20 --height 16 --iterations 1 "
                "--no-progress --out " +
                c)
                .code == 0);
    Result r = Run("compare " + a + " " + a + " --json");
    REQUIRE(r.code == 0);
    auto j = nlohmann::json::parse(r.output);
    CHECK(j["rmse"] == 0.0);
    CHECK(j["max_abs_diff"] == 0.0);
    r = Run("compare " + a + " " + b + " --json");
    REQUIRE(r.code == 0);
    j = nlohmann::json::parse(r.output);
    const ImageRGB ia = ReadEXR(a), ib = ReadEXR(b);
    const ImageDifference d = CompareImages(ia.rgb.data(), ib.rgb.data(), ia.rgb.size());
    CHECK(j["rmse"].get<double>() == Approx(d.rmse));
    CHECK(j["rel_mse"].get<double>() == Approx(d.rel_mse));
    CHECK(d.rmse > 0);
    r = Run("compare " + a + " " + b);
    CHECK(Has(r.output, "rmse "));
    r = Run("compare " + a + " " + c);
    CHECK(r.code == 1);
    CHECK(Has(r.output, "24x16"));
    CHECK(Has(r.output, "20x16"));
    r = Run("compare " + a + " " + Tmp("lf_cmp_missing.exr"));
    CHECK(r.code == 1);
    CHECK(Has(r.output, "no such file"));
    CHECK(Run("compare " + a).code == 2);
}

TEST_CASE("the scheduler's halves keep the sums exact and stop at the target",
          "[estimate][scheduler]") {
    using test::Farm;
    const bool with_target = GENERATE(false, true);
    INFO("target: " << with_target);
    Farm f;
    JobPlan p;
    p.job.scene_path = "/s.json";
    p.job.settings.width = test::kW;
    p.job.settings.height = test::kH;
    p.iterations = 40;
    // Any estimate is below 1e9: the job stops once each half has 2 iterations.
    if (with_target) p.target_error = 1e9;
    f.sched.Submit(p, f.now);
    CHECK_FALSE(f.sched.RunningErrorEstimate());
    auto a = f.Join("A", 3), b = f.Join("B", 1);
    // Flushes of uneven sizes: each goes whole to the half with fewer iterations.
    for (int round = 0; round < 100 && f.sched.HasJob(); ++round) {
        f.RenderAndFlush(a, 3);
        if (!f.sched.HasJob()) break;
        f.RenderAndFlush(b, 1);
        if (!with_target && f.sched.HasJob() && f.sched.done_count() >= 8) {
            REQUIRE(f.sched.RunningErrorEstimate());
            const auto status = nlohmann::json::parse(f.sched.StatusJson(f.now));
            CHECK(status["job"]["error_estimate_rmse"].is_number());
            CHECK(status["job"]["error_estimate_rel_mse"].is_number());
        }
    }
    // Stopping at the target: the workers' final flushes end the job.
    for (Farm::Worker* w : {&a, &b}) {
        if (!f.sched.HasJob()) break;
        for (const uint64_t i : w->assigned) f.Send(*w, msg::Rendered{f.job_id, i, 0.01});
        f.sched.OnPacket(f.FlushPacket(*w, w->assigned, true), f.now);
        w->assigned.clear();
        f.Pump(*w);
    }
    REQUIRE_FALSE(f.sched.HasJob());
    const auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    REQUIRE(o->error_estimate);
    CHECK(o->error_estimate->iterations_a + o->error_estimate->iterations_b ==
          o->film.iterations());
    if (with_target) {
        CHECK(o->stopped_because == "target error reached");
        CHECK_FALSE(o->interrupted);
        CHECK(o->film.iterations() < 40);
        CHECK(o->error_estimate->iterations_b >= 2);
    } else {
        test::CheckExact(*o, 40);  // the halves' total is the one sum, bit for bit
    }
}

// Not run by default (`test_coordinator "[.overhead]"`): the added work per iteration,
// timed back to back with the iteration itself in one process, so the machine's other
// load hits both alike. Prints medians; bench/estimate_overhead.sh is the end-to-end
// comparison of builds.
TEST_CASE("the estimate's and snapshots' cost against an iteration", "[.overhead]") {
    const Scene scene = LoadScene(kRepoScenes + "/cornell-box.json");
    RenderSettings s;
    s.width = 512;
    s.height = 384;
    RenderContext ctx(scene, s);
    auto integ = MakeIntegrator(ctx);
    tbb::task_arena arena(2);
    Film film(s.width, s.height);
    LocalHalves halves(film);
    const std::string dir = Tmp("lf_overhead");
    fs::remove_all(dir);
    SnapshotWriter snaps(dir, {1e8});
    using Clock = std::chrono::steady_clock;
    const auto ms = [](Clock::time_point a, Clock::time_point b) {
        return std::chrono::duration<double, std::milli>(b - a).count();
    };
    std::vector<double> it_ms, halves_ms, estimate_ms, snapshot_ms;
    for (uint64_t it = 0; it < 24; ++it) {
        const auto t0 = Clock::now();
        halves.BeforeIteration(it, film, arena);
        const auto t1 = Clock::now();
        integ->RunIteration(it, film, arena);
        const auto t2 = Clock::now();
        halves.AfterIteration(it, film, arena);
        const auto t3 = Clock::now();
        const auto e = halves.Estimate(film);
        const auto t4 = Clock::now();
        snaps.Write(double(it), film, e);
        const auto t5 = Clock::now();
        it_ms.push_back(ms(t1, t2));
        halves_ms.push_back(ms(t0, t1) + ms(t2, t3));
        estimate_ms.push_back(ms(t3, t4));
        snapshot_ms.push_back(ms(t4, t5));
    }
    const auto median = [](std::vector<double> v) {
        std::sort(v.begin(), v.end());
        return v[v.size() / 2];
    };
    WARN("512x384 PT Cornell box, 2 threads, medians of 24: iteration "
         << median(it_ms) << " ms; half-sum passes " << median(halves_ms)
         << " ms; estimate " << median(estimate_ms) << " ms; snapshot (EXR + list) "
         << median(snapshot_ms) << " ms");
}
