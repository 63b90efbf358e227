// Every integrator against every analytic scene (analytic_scenes.h), after pbrt-v4's
// integrator test matrix: each (scene, algorithm) pair is a section of its own, with its
// own number of iterations and the error it must resolve, or an explicit skip with the
// reason that algorithm has no estimator for the scene.
//
// Each iteration is one sample of the image mean (render_test_util.h), so the standard
// error of the mean over iterations is the estimator's own; a pair passes when its mean
// is within 5 standard errors of the closed form (plus 1e-4 relative for float rounding,
// which is all a deterministic estimator leaves). A pair must also resolve its stated
// error: its tolerance (those 5 standard errors and the floor) may not exceed `resolves`
// times the expected radiance, so that a mean off by more than that always fails. Each
// `resolves` is the pair's tolerance as measured, with a quarter of headroom; the seeds
// are fixed, so the numbers are the same on every run.
#include <catch2/catch.hpp>
#include <cmath>
#include <iterator>

#include "analytic_scenes.h"

using namespace lumenfarm;
using namespace lumenfarm::test;

namespace {

// The columns of the matrix, in this order.
const Algorithm kAlgorithms[] = {Algorithm::kPT, Algorithm::kBPT, Algorithm::kVCM,
                                 Algorithm::kLT, Algorithm::kBPM};

struct Cell {
    int iterations = 0;   // samples of the image mean; 0: skipped
    double resolves = 0;  // the largest error of the mean that can pass, relative to
                          // the expected radiance (absolute where that is zero)
    const char* skip = nullptr;  // why the algorithm has no estimator for the scene
};
constexpr Cell Skip(const char* why) { return {0, 0, why}; }

struct Row {
    const char* scene;  // AnalyticScene::name
    Cell cells[5];      // per kAlgorithms
};

// Light tracing joins light paths to the camera only at non-specular vertices, and adds
// only the emission a camera ray meets at once: a mirror's image of the sky (paths L S E)
// has no estimator in it.
const char kLTSkip[] = "light tracing has no estimator for L S E paths";
// Next-event estimation cannot pass a mirror to a point light, and no sampled direction
// hits a point: the path tracer sees the floor's direct light only (paths L D E).
const char kPTSkip[] =
    "the path tracer has no estimator for L S D E paths from a point light";

// clang-format off
const Row kMatrix[] = {
    // scene: {iterations, resolves} for each algorithm, or the reason it is skipped
    // pt             bpt           vcm           lt             bpm
    {"point furnace",
     {{300, .0052},  {200, .012},  {200, .014},  {500, .049},   {400, .051}}},
    {"point furnace, 1 segment",
     {{8, .001},     {8, .001},    {8, .001},    {8, .001},     {8, .001}}},
    {"point furnace, 2 segments",
     {{16, .001},    {100, .012},  {100, .028},  {200, .11},    {200, .12}}},
    {"point furnace, 3 segments",
     {{16, .001},    {100, .009},  {100, .02},   {200, .085},   {200, .079}}},
    {"point furnace r=1e-3",
     {{50, .013},    {50, .026},   {50, .034},   {100, .11},    {100, .092}}},
    {"point furnace r=1e4",
     {{50, .013},    {50, .026},   {50, .034},   {100, .11},    {100, .092}}},
    {"emissive box",
     {{200, .0063},  {200, .012},  {200, .012},  {300, .024},   {300, .034}}},
    {"emissive box, 1 segment",
     {{4, .001},     {4, .001},    {4, .001},    {4, .001},     {4, .001}}},
    {"emissive box, 3 segments",
     {{100, .0048},  {100, .013},  {100, .014},  {200, .026},   {200, .041}}},
    {"emissive box s=1e-3",
     {{50, .014},    {50, .028},   {50, .027},   {100, .045},   {100, .051}}},
    {"emissive box s=1e4",
     {{50, .014},    {50, .028},   {50, .027},   {100, .045},   {100, .051}}},
    {"emissive sphere",
     {{200, .0049},  {200, .0088}, {200, .0094}, {300, .033},   {300, .029}}},
    {"emissive sphere r=1e-3",
     {{50, .0098},   {50, .021},   {50, .023},   {100, .059},   {100, .046}}},
    {"emissive sphere r=1e4",
     {{50, .0098},   {50, .02},    {50, .021},   {100, .047},   {100, .04}}},
    {"diffuse sphere under a sky",
     {{60, .0077},   {60, .024},   {60, .024},   {200, .08},    {200, .11}}},
    {"mirror sphere under a sky",
     {{50, .001},    {50, .013},   {50, .013},   Skip(kLTSkip), {50, .013}}},
    {"mirror caustic, 3 segments",
     {Skip(kPTSkip), {100, .023},  {100, .027},  {100, .055},   {100, .063}}},
};
// clang-format on

const AnalyticScene* Find(const std::vector<AnalyticScene>& scenes,
                          const std::string& name) {
    for (const AnalyticScene& s : scenes)
        if (s.name == name) return &s;
    return nullptr;
}

}  // namespace

TEST_CASE("the integrator matrix has one row per analytic scene",
          "[integrators][analytic]") {
    const std::vector<AnalyticScene> scenes = AnalyticScenes();
    CHECK(std::size(kMatrix) == scenes.size());
    for (const AnalyticScene& s : scenes) {
        int rows = 0;
        for (const Row& r : kMatrix) rows += s.name == r.scene;
        INFO(s.name);
        CHECK(rows == 1);
    }
    for (const Row& r : kMatrix)
        for (const Cell& c : r.cells) {
            INFO(r.scene);
            CHECK((c.skip != nullptr) == (c.iterations == 0));
            CHECK((c.skip != nullptr || c.resolves > 0));
        }
}

TEST_CASE("every integrator solves every analytic scene", "[integrators][analytic]") {
    const size_t row = GENERATE(range(size_t(0), std::size(kMatrix)));
    const size_t col = GENERATE(range(size_t(0), std::size(kAlgorithms)));
    const Row& r = kMatrix[row];
    const Algorithm a = kAlgorithms[col];
    const Cell& cell = r.cells[col];
    DYNAMIC_SECTION(r.scene << " / " << AlgorithmName(a)) {
        if (cell.skip) {
            SUCCEED("skipped: " << cell.skip);
            return;
        }
        const std::vector<AnalyticScene> scenes = AnalyticScenes();
        const AnalyticScene* as = Find(scenes, r.scene);
        REQUIRE(as != nullptr);
        const Scene scene = as->build();
        RenderSettings s;
        s.algorithm = a;
        s.max_depth = as->max_depth;
        s.seed = 7;
        s.radius = as->radius;
        const Estimate e = RenderMean(scene, s, cell.iterations);
        const double tolerance = 5 * e.stderr_ + 1e-4 * std::fabs(as->expected);
        const double allowed =
            cell.resolves * (as->expected != 0 ? std::fabs(as->expected) : 1.0);
        INFO(e.mean << " +- " << e.stderr_ << " over " << e.n << " iterations, expected "
                    << as->expected << "; tolerance " << tolerance << ", allowed "
                    << allowed);
        CHECK(Agrees(e, as->expected));
        CHECK(tolerance <= allowed);
    }
}
