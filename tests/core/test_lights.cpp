// LightSet (core/lights.h) on its own: the probabilities of choosing each light follow
// the documented power rule and sum to one, every sample's pdf is the density it was
// drawn from (the solid angle the lights subtend, and the power they emit, come out of
// the estimators), and the pdfs the integrators look up for MIS agree with the samples.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "core/envmap.h"
#include "core/lights.h"
#include "core/shape.h"

using namespace lumenfarm;

namespace {

constexpr double kPiD = 3.14159265358979323846;

// The u of sample i of n: stratified in the light choice, scrambled (a Kronecker
// sequence) in the point and the direction, so that means converge fast and
// deterministically.
struct Us {
    float select, u1, u2, u3, u4;
};
Us Stratified(int i, int n) {
    auto frac = [](double v) { return float(v - std::floor(v)); };
    return {float((i + 0.5) / n), frac(i * 0.7548776662), frac(i * 0.5698402910),
            frac(i * 0.4301597090 + 0.31), frac(i * 0.2451223338 + 0.77)};
}

bool Same(const Vec3& a, const Vec3& b) { return a.x == b.x && a.y == b.y && a.z == b.z; }

Shape Mesh(std::vector<Vec3> positions, std::vector<uint32_t> indices, Color radiance) {
    Shape s;
    s.kind = Shape::Kind::kMesh;
    s.mesh.positions = std::move(positions);
    s.mesh.indices = std::move(indices);
    s.radiance = radiance;
    return s;
}

// A non-emissive triangle (so that emissive shapes do not start at index 0), two emissive
// triangles facing +z of areas 1 and 1.5 in one mesh, an emissive sphere, two point
// lights and an environment (a constant image with a sun).
struct Fixture {
    std::vector<Shape> shapes;
    std::vector<PointLight> points;
    EnvMap env;
    Bounds3 bounds;
    explicit Fixture(bool with_env = true)
        : env(8, 4, std::vector<float>(8 * 4 * 3, 0.25f), Transform(), 1.0f) {
        shapes.push_back(
            Mesh({{0, 0, -1}, {1, 0, -1}, {0, 1, -1}}, {0, 1, 2}, Color(0.0f)));
        shapes.push_back(
            Mesh({{0, 0, 0}, {2, 0, 0}, {0, 1, 0}, {3, 0, 0}, {4, 0, 0}, {3, 3, 0}},
                 {0, 1, 2, 3, 4, 5}, Color(1, 2, 0.5f)));
        Shape sphere;
        sphere.kind = Shape::Kind::kSphere;
        sphere.center = Vec3(-2, 0, 1);
        sphere.radius = 0.5f;
        sphere.radiance = Color(0.3f, 0.3f, 0.3f);
        shapes.push_back(sphere);
        points = {{Vec3(1, 1, 3), Color(2, 2, 2)}, {Vec3(-1, 0, 2), Color(0.5f, 1, 4)}};
        env.SetSun(Normalize(Vec3(0.3f, 1, 0.2f)), 0.05, Color(50, 40, 30));
        bounds.Extend(Vec3(-3, -3, -3));
        bounds.Extend(Vec3(5, 3, 3));
        if (!with_env) env_ptr = nullptr;
    }
    const EnvMap* env_ptr = &env;
    double SceneRadius() const { return 0.5 * Length(bounds.Diagonal()) * 1.001; }
    Vec3 Center() const { return (bounds.lo + bounds.hi) * 0.5f; }
};

// Which light a sample or emission came from: 0, 1 the triangles, 2 the sphere, 3, 4 the
// points, 5 the environment, -1 none.
int Which(const Fixture& f, const Vec3& p, bool delta, bool infinite) {
    if (infinite) return 5;
    if (delta) {
        for (int i = 0; i < 2; ++i)
            if (Same(p, f.points[size_t(i)].position)) return 3 + i;
        return -1;
    }
    if (std::fabs(p.z) < 1e-6f) return p.x < 2.5f ? 0 : 1;
    if (std::fabs(Length(p - f.shapes[2].center) - 0.5f) < 1e-5f) return 2;
    return -1;
}

// The documented selection weights: area x pi x luminance for area elements, 4 pi x
// luminance for points, pi R^2 x pi x mean luminance for the environment (Power() being
// 4 pi times that mean).
std::vector<double> Weights(const Fixture& f) {
    const double lum_tri = Luminance(Color(1, 2, 0.5f)), lum_sph = Luminance(Color(0.3f));
    const double R = f.SceneRadius();
    std::vector<double> w = {1.0 * kPiD * lum_tri, 1.5 * kPiD * lum_tri,
                             4 * kPiD * 0.25 * kPiD * lum_sph,
                             4 * kPiD * Luminance(f.points[0].intensity),
                             4 * kPiD * Luminance(f.points[1].intensity)};
    if (f.env_ptr) w.push_back(double(f.env.Power()) / (4 * kPiD) * kPiD * kPiD * R * R);
    return w;
}

// Solid angle of triangle (a, b, c) seen from o (Van Oosterom and Strackee 1983).
double TriangleSolidAngle(const Vec3& o, const Vec3& a, const Vec3& b, const Vec3& c) {
    const Vec3 A = a - o, B = b - o, C = c - o;
    const double la = Length(A), lb = Length(B), lc = Length(C);
    const double num = std::fabs(Dot(A, Cross(B, C)));
    const double den = la * lb * lc + Dot(A, B) * lc + Dot(A, C) * lb + Dot(B, C) * la;
    return 2 * std::atan2(num, den);
}

struct Mean {
    double sum = 0, sum2 = 0;
    int n = 0;
    void Add(double v) { sum += v, sum2 += v * v, ++n; }
    double mean() const { return sum / n; }
    double se() const { return std::sqrt(std::max(0.0, sum2 / n - mean() * mean()) / n); }
};

}  // namespace

TEST_CASE("Distribution1D: probabilities sum to one and zero weights are never drawn",
          "[lights]") {
    const Distribution1D d({1, 0, 3, 0});
    CHECK(d.size() == 4);
    CHECK(d.total() == 4);
    CHECK(d.Probability(0) == 0.25f);
    CHECK(d.Probability(1) == 0);
    CHECK(d.Probability(2) == 0.75f);
    float prob;
    CHECK(d.Sample(0.0f, prob) == 0);
    CHECK(prob == 0.25f);
    CHECK(d.Sample(0.2499f, prob) == 0);
    CHECK(d.Sample(0.25f, prob) == 2);  // the CDF's step at 0.25 skips the empty entry 1
    CHECK(prob == 0.75f);
    CHECK(d.Sample(0.99999994f, prob) == 2);
    const Distribution1D first_empty({0, 1});
    CHECK(first_empty.Sample(0.0f, prob) == 1);
    CHECK(prob == 1);
}

// Sample's guide table must find exactly the index a search of the whole CDF finds, for
// u on the CDF's steps, next to them and anywhere, with empty entries and uneven weights.
TEST_CASE("Distribution1D: the guided search picks what a full search picks",
          "[lights]") {
    uint64_t state = 12345;
    auto next = [&] {
        state = state * 6364136223846793005ULL + 1442695040888963407ULL;
        return double(state >> 11) * 0x1.0p-53;
    };
    for (int n : {1, 2, 3, 7, 64, 1000}) {
        std::vector<double> w(static_cast<size_t>(n));
        for (double& v : w) {
            const double r = next();
            v = r < 0.2 ? 0 : r < 0.3 ? 1e-9 * r : r < 0.4 ? 1e6 * r : r;
        }
        w[size_t(n) / 2] += 1;  // never all zero
        const Distribution1D d(w);
        // The reference: the same CDF, searched whole.
        std::vector<double> cdf(w.size());
        double sum = 0;
        for (size_t i = 0; i < w.size(); ++i) cdf[i] = sum += w[i];
        for (double& c : cdf) c /= sum;
        cdf.back() = 1;
        std::vector<float> us = {0.0f, 0.99999994f};
        for (double c : cdf) {
            const float f = float(c);
            us.insert(us.end(), {f, std::nextafter(f, 0.0f), std::nextafter(f, 1.0f)});
        }
        for (int k = 0; k < 2000; ++k) us.push_back(float(next()));
        for (float u : us) {
            if (!(u >= 0 && u < 1)) continue;
            size_t want = std::min(
                size_t(std::upper_bound(cdf.begin(), cdf.end(), double(u)) - cdf.begin()),
                cdf.size() - 1);
            while (d.Probability(want) == 0 && want + 1 < d.size()) ++want;
            float prob;
            INFO("n " << n << " u " << u);
            REQUIRE(d.Sample(u, prob) == want);
            CHECK(prob == d.Probability(want));
        }
    }
}

TEST_CASE("LightSet chooses each light in proportion to its power", "[lights]") {
    for (bool with_env : {true, false}) {
        INFO("environment " << with_env);
        const Fixture f(with_env);
        const LightSet lights(f.shapes, f.points, f.env_ptr, f.bounds);
        REQUIRE_FALSE(lights.empty());
        const std::vector<double> w = Weights(f);
        double total = 0;
        for (double v : w) total += v;

        // The probabilities, read back through the pdfs the integrators use.
        const Vec3 ref(0.5f, 0.5f, 2), n(0, 0, 1), up(0, 0, 1);
        std::vector<double> prob = {
            lights.Pdfs(1, 0, n, up).direct_pdfA * 1.0,
            lights.Pdfs(1, 1, n, up).direct_pdfA * 1.5,
            lights.Pdfs(2, 0, n, up).direct_pdfA * 4 * kPiD * 0.25, 0, 0};
        if (with_env) {
            const Vec3 d = Normalize(Vec3(0.2f, -0.5f, 0.7f));
            prob.push_back(lights.EnvPdfW(d) / f.env.PdfW(d));
            CHECK(lights.EnvEmissionPdfW(d) ==
                  Approx(lights.EnvPdfW(d) / (kPiD * f.SceneRadius() * f.SceneRadius()))
                      .epsilon(1e-5));
        } else {
            CHECK(lights.EnvPdfW(Vec3(0, 0, 1)) == 0);
            CHECK(IsBlack(lights.EnvRadiance(Vec3(0, 0, 1))));
        }
        CHECK(lights.Pdfs(0, 0, n, up).direct_pdfA == 0);  // not an emitter
        CHECK(lights.PdfW(0, 0, ref, Vec3(0, 0, -1), n) == 0);

        // Stratified choices: each light's share of them is its probability, within the
        // 1/N of the strata (point lights' probabilities come out of their pdfW).
        const int N = 20000;
        std::vector<int> count(w.size(), 0);
        int unknown = 0;
        for (int i = 0; i < N; ++i) {
            const Us u = Stratified(i, N);
            const LightSample ls = lights.Sample(ref, u.select, u.u1, u.u2);
            const int k = Which(f, ls.p, ls.delta, ls.infinite);
            if (k < 0 || size_t(k) >= w.size()) {
                ++unknown;
                continue;
            }
            ++count[size_t(k)];
            if (ls.delta) prob[size_t(k)] = ls.pdfW / (ls.dist * ls.dist);
        }
        CHECK(unknown <= N / 10000);
        double sum = 0;
        for (size_t k = 0; k < w.size(); ++k) {
            INFO("light " << k << ": probability " << prob[k] << ", share " << count[k]
                          << " of " << N << ", documented " << w[k] / total);
            CHECK(prob[k] == Approx(w[k] / total).epsilon(1e-5));
            CHECK(std::fabs(double(count[k]) / N - w[k] / total) <= 2.0 / N + 1e-4);
            sum += prob[k];
        }
        CHECK(sum == Approx(1.0).epsilon(1e-6));
    }
}

TEST_CASE("LightSet samples carry the density they were drawn from", "[lights]") {
    const Fixture f;
    const LightSet lights(f.shapes, f.points, f.env_ptr, f.bounds);
    const Vec3 ref(0.5f, 0.5f, 2);
    // Over the samples of the environment, P Le / pdfW estimates its integral over
    // directions (pdfW includes its choice probability P).
    const std::vector<double> w = Weights(f);
    double total = 0;
    for (double v : w) total += v;
    Mean env;
    const int N = 200000;
    int failed = 0;
    for (int i = 0; i < N; ++i) {
        const Us u = Stratified(i, N);
        const LightSample ls = lights.Sample(ref, u.select, u.u1, u.u2);
        const int k = Which(f, ls.p, ls.delta, ls.infinite);
        if (ls.valid()) {
            REQUIRE(k >= 0);
            CHECK(Length(ls.wi) == Approx(1).epsilon(1e-5));
            if (k <= 2) {
                const int shape = k == 2 ? 2 : 1;
                const uint32_t prim = k == 1 ? 1 : 0;
                CHECK(Same(ls.Le, f.shapes[size_t(shape)].radiance));
                CHECK(
                    Same(EmittedRadiance(f.shapes[size_t(shape)], ls.n, -ls.wi), ls.Le));
                CHECK(ls.dist == Approx(Length(ls.p - ref)).epsilon(1e-5));
                CHECK(ls.cos_light == Approx(-Dot(ls.n, ls.wi)).epsilon(1e-5));
                // The pdf MIS looks up for a BSDF-sampled hit on the same point.
                CHECK(lights.PdfW(shape, prim, ref, ls.p, ls.n) ==
                      Approx(ls.pdfW).epsilon(1e-4));
                CHECK(ls.emission_pdfW ==
                      Approx(lights.Pdfs(shape, prim, ls.n, -ls.wi).emission_pdfW)
                          .epsilon(1e-4));
                CHECK_FALSE(ls.delta);
            } else if (k <= 4) {
                CHECK(ls.delta);
                CHECK(Same(ls.p, f.points[size_t(k - 3)].position));
                CHECK(Same(ls.Le, f.points[size_t(k - 3)].intensity));
            } else {
                // Sample's pdf and the lookup agree within the map's float resolution.
                CHECK(ls.pdfW == Approx(lights.EnvPdfW(ls.wi)).epsilon(2e-3));
                CHECK(Same(ls.Le, f.env.Eval(ls.wi)));
                CHECK(Same(ls.Le, lights.EnvRadiance(ls.wi)));
                env.Add(w[5] / total * ls.Le.y / double(ls.pdfW));
            }
        } else if (k != 2) {  // the far side of the sphere faces away from ref
            ++failed;         // a direction within float resolution of the map's poles
        }
    }
    CHECK(failed <= N / 10000);
    // With area lights alone, [valid] / pdfW estimates the solid angle their fronts
    // subtend at ref: the triangles face it whole; of the sphere, the cap inside its
    // silhouette.
    const Vec3 c = f.shapes[2].center;
    const double d = Length(c - ref), r = 0.5;
    const struct {
        const char* name;
        std::vector<Shape> shapes;
        double omega;
    } area_sets[] = {
        {"triangles",
         {f.shapes[0], f.shapes[1]},
         TriangleSolidAngle(ref, {0, 0, 0}, {2, 0, 0}, {0, 1, 0}) +
             TriangleSolidAngle(ref, {3, 0, 0}, {4, 0, 0}, {3, 3, 0})},
        {"sphere", {f.shapes[2]}, 2 * kPiD * (1 - std::sqrt(1 - r * r / (d * d)))}};
    const std::vector<PointLight> no_points;
    for (const auto& set : area_sets) {
        const LightSet area(set.shapes, no_points);
        Mean omega;
        for (int i = 0; i < N; ++i) {
            const Us u = Stratified(i, N);
            const LightSample ls = area.Sample(ref, u.select, u.u1, u.u2);
            omega.Add(ls.valid() ? 1 / double(ls.pdfW) : 0.0);
        }
        INFO(set.name << ": solid angle " << omega.mean() << " +- " << omega.se()
                      << ", exact " << set.omega);
        CHECK(std::fabs(omega.mean() - set.omega) <= 5 * omega.se() + 1e-4 * set.omega);
        CHECK(5 * omega.se() < 0.02 * set.omega);
    }
    const double sun_omega = 2 * kPiD * (1 - std::cos(0.05));
    const double integral = 0.25 * 4 * kPiD + 40 * sun_omega;
    INFO("environment " << env.mean() << " +- " << env.se() << ", exact " << integral);
    CHECK(std::fabs(env.mean() - integral) <= 5 * env.se() + 2e-3 * integral);
    CHECK(5 * env.se() < 0.01 * integral);
}

TEST_CASE("LightSet emission carries its pdfs and the lights' total power", "[lights]") {
    const Fixture f;
    const LightSet lights(f.shapes, f.points, f.env_ptr, f.bounds);
    const double R = f.SceneRadius();
    const Vec3 center = f.Center();
    // E[Le cos / emission_pdfW] is the power leaving the lights (green channel): area x
    // pi x L for each area element, 4 pi I for each point, and what the environment sends
    // through the disk of radius R facing it, pi R^2 x its integral over directions.
    Mean power;
    const int N = 200000;
    int invalid = 0;
    for (int i = 0; i < N; ++i) {
        const Us u = Stratified(i, N);
        const EmissionSample es = lights.Emit(u.select, u.u1, u.u2, u.u3, u.u4);
        if (!es.valid()) {
            ++invalid;
            power.Add(0);
            continue;
        }
        const int k = Which(f, es.p, es.delta, es.infinite);
        REQUIRE(k >= 0);
        CHECK(Length(es.w) == Approx(1).epsilon(1e-5));
        if (k <= 2) {
            const int shape = k == 2 ? 2 : 1;
            const uint32_t prim = k == 1 ? 1 : 0;
            const EmitterPdfs pdfs = lights.Pdfs(shape, prim, es.n, es.w);
            CHECK(es.cos_light == Approx(Dot(es.n, es.w)).epsilon(1e-4));
            CHECK(es.cos_light > 0);
            CHECK(es.direct_pdfA == Approx(pdfs.direct_pdfA).epsilon(1e-5));
            CHECK(es.emission_pdfW == Approx(pdfs.emission_pdfW).epsilon(1e-4));
            CHECK(
                es.Le_cos.y ==
                Approx(f.shapes[size_t(shape)].radiance.y * es.cos_light).epsilon(1e-5));
        } else if (k <= 4) {
            CHECK(es.delta);
            CHECK(Same(es.Le_cos, f.points[size_t(k - 3)].intensity));
            CHECK(es.emission_pdfW == Approx(es.direct_pdfA / (4 * kPiD)).epsilon(1e-5));
        } else {
            // A ray arriving along es.w through the disk of radius R at distance R from
            // the scene's centre, facing the environment direction -es.w.
            const Vec3 q = es.p - center, towards = -es.w;
            CHECK(Dot(q, towards) == Approx(R).epsilon(1e-4));
            CHECK(Length(q - towards * float(R)) <= R * (1 + 1e-4));
            CHECK(es.direct_pdfA == Approx(lights.EnvPdfW(towards)).epsilon(2e-3));
            CHECK(es.emission_pdfW ==
                  Approx(lights.EnvEmissionPdfW(towards)).epsilon(2e-3));
            CHECK(Same(es.Le_cos, f.env.Eval(towards)));
        }
        power.Add(es.Le_cos.y / double(es.emission_pdfW));
    }
    CHECK(invalid <= N / 10000);
    const double sun_omega = 2 * kPiD * (1 - std::cos(0.05));
    const double expected = (1.0 + 1.5) * kPiD * 2 + 4 * kPiD * 0.25 * kPiD * 0.3 +
                            4 * kPiD * (2 + 1) +
                            kPiD * R * R * (0.25 * 4 * kPiD + 40 * sun_omega);
    INFO("power " << power.mean() << " +- " << power.se() << ", exact " << expected);
    CHECK(std::fabs(power.mean() - expected) <= 5 * power.se() + 2e-3 * expected);
    CHECK(5 * power.se() < 0.02 * expected);
}

TEST_CASE("LightSet: no lights, and the back of an emitter", "[lights]") {
    const std::vector<Shape> none;
    const std::vector<PointLight> no_points;
    const LightSet empty(none, no_points);
    CHECK(empty.empty());
    CHECK_FALSE(empty.Sample(Vec3(0, 0, 1), 0.5f, 0.5f, 0.5f).valid());
    CHECK_FALSE(empty.Emit(0.5f, 0.5f, 0.5f, 0.5f, 0.5f).valid());
    CHECK(empty.env() == nullptr);

    // One triangle facing +z, seen from below: every sample is refused (pdf 0).
    const std::vector<Shape> one = {
        Mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {0, 1, 2}, Color(1.0f))};
    const LightSet lights(one, no_points);
    for (int i = 0; i < 100; ++i) {
        const Us u = Stratified(i, 100);
        CHECK_FALSE(lights.Sample(Vec3(0.2f, 0.2f, -1), u.select, u.u1, u.u2).valid());
        CHECK(lights.Sample(Vec3(0.2f, 0.2f, 1), u.select, u.u1, u.u2).valid());
    }
    CHECK(IsBlack(EmittedRadiance(one[0], Vec3(0, 0, 1), Vec3(0, 0, -1))));
    CHECK(Same(EmittedRadiance(one[0], Vec3(0, 0, 1), Vec3(0, 0.6f, 0.8f)), Color(1.0f)));
}
