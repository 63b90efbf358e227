// MIS weights of VCM sum to one: for random diffuse paths, every strategy that can make
// the path gets its weight from the incremental quantities (vcm.h's mis:: functions,
// exactly as the integrator calls them), and the weights are compared, one by one, with
// the balance heuristic evaluated by brute force from the products of every vertex's area
// pdfs.
#include <catch2/catch.hpp>
#include <cmath>
#include <random>
#include <vector>

#include "core/vcm.h"

using namespace lumenfarm;

namespace {

struct V3 {
    double x, y, z;
};
V3 operator-(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
V3 operator+(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
V3 operator*(V3 a, double s) { return {a.x * s, a.y * s, a.z * s}; }
double Dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
V3 Unit(V3 a) { return a * (1 / std::sqrt(Dot(a, a))); }
constexpr double kPiD = 3.14159265358979323846;

struct Path {
    std::vector<V3> x, n;      // x[0] camera ... x[k] on the light; n[0] = view direction
    std::vector<double> cont;  // survival probability per diffuse vertex
    double light_pdfA;         // pdf of the light point (element choice x 1 / area)
    double image_plane_dist;   // pixel area one at this distance
    int k() const { return int(x.size()) - 1; }
    V3 Dir(int from, int to) const { return Unit(x[size_t(to)] - x[size_t(from)]); }
    double Dist2(int a, int b) const {
        const V3 d = x[size_t(a)] - x[size_t(b)];
        return Dot(d, d);
    }
    double Cos(int at, int towards) const {
        return std::fabs(Dot(n[size_t(at)], Dir(at, towards)));
    }
    // Diffuse pdf at vertex `at` of the direction towards `to`, with the survival
    // probability.
    double PdfW(int at, int to) const { return Cos(at, to) / kPiD * cont[size_t(at)]; }
    double CameraPdfW() const {
        const double c = Dot(n[0], Dir(0, 1));
        return image_plane_dist * image_plane_dist / (c * c * c);
    }
};

Path RandomPath(std::mt19937& rng, int k) {
    std::uniform_real_distribution<double> u(-1, 1), a(0.2, 0.95);
    Path p;
    for (int i = 0; i <= k; ++i) p.x.push_back({u(rng) * 2, u(rng) * 2, u(rng) * 2});
    p.n.resize(size_t(k) + 1);
    p.cont.resize(size_t(k) + 1, 1);
    // Normals facing both neighbours (so that each diffuse vertex can scatter between
    // them), tilted at random.
    for (int i = 1; i <= k; ++i) {
        V3 s = p.Dir(i, i - 1);
        if (i < k) s = s + p.Dir(i, i + 1);
        p.n[size_t(i)] = Unit(Unit(s) + V3{u(rng), u(rng), u(rng)} * 0.3);
        if (i < k && (Dot(p.n[size_t(i)], p.Dir(i, i - 1)) <= 0.05 ||
                      Dot(p.n[size_t(i)], p.Dir(i, i + 1)) <= 0.05))
            return RandomPath(rng,
                              k);  // a vertex that cannot scatter this way: draw again
        p.cont[size_t(i)] = a(rng);
    }
    if (Dot(p.n[size_t(k)], p.Dir(k, k - 1)) <= 0.05) return RandomPath(rng, k);
    p.n[0] =
        Unit(p.Dir(0, 1) + V3{u(rng), u(rng), u(rng)} * 0.2);  // camera looks near x1
    if (Dot(p.n[0], p.Dir(0, 1)) < 0.5) return RandomPath(rng, k);
    p.light_pdfA = 0.1 + 2 * (u(rng) + 1);
    p.image_plane_dist = 50 + 100 * (u(rng) + 1);
    return p;
}

struct Weights {
    std::vector<double> vc;  // by s = 0..k (t = k + 1 - s); -1 where not a strategy
    std::vector<double> vm;  // merging at x_i, i = 1..k-1 (index i); -1 where not one
};

// The balance heuristic from the area pdfs of each strategy.
Weights BruteForce(const Path& p, double eta, double n_light, bool vc, bool vm) {
    const int k = p.k();
    std::vector<double> fwd(size_t(k) + 1), bwd(size_t(k) + 1);
    fwd[1] = p.CameraPdfW() * p.Cos(1, 0) / p.Dist2(0, 1);
    for (int j = 2; j <= k; ++j)
        fwd[size_t(j)] = p.PdfW(j - 1, j) * p.Cos(j, j - 1) / p.Dist2(j - 1, j);
    bwd[size_t(k)] = p.light_pdfA;
    bwd[size_t(k) - 1] = p.Cos(k, k - 1) / kPiD * p.Cos(k - 1, k) / p.Dist2(k, k - 1);
    for (int j = k - 2; j >= 1; --j)
        bwd[size_t(j)] = p.PdfW(j + 1, j) * p.Cos(j, j + 1) / p.Dist2(j, j + 1);
    auto prod_fwd = [&](int to) {
        double r = 1;
        for (int j = 1; j <= to; ++j) r *= fwd[size_t(j)];
        return r;
    };
    auto prod_bwd = [&](int from) {
        double r = 1;
        for (int j = from; j <= k; ++j) r *= bwd[size_t(j)];
        return r;
    };
    Weights w;
    w.vc.assign(size_t(k) + 1, -1);
    w.vm.assign(size_t(k), -1);
    double total = 0;
    std::vector<double> pvc(size_t(k) + 1, 0), pvm(size_t(k), 0);
    for (int s = 0; s <= k; ++s) {
        const int t = k + 1 - s;
        if (s == 0)
            pvc[0] = prod_fwd(k);  // the camera path hits the light
        else if (!vc)
            continue;
        else if (t >= 2)
            pvc[size_t(s)] = prod_fwd(t - 1) * prod_bwd(t);
        else
            pvc[size_t(s)] = n_light * prod_bwd(1);  // light tracing: n_light samples
        if (s == 0 && !vc) continue;                 // merging-only has no s = 0 here
        total += pvc[size_t(s)];
    }
    if (vm)
        for (int i = 1; i <= k - 1; ++i) {
            pvm[size_t(i)] = eta * prod_fwd(i) * prod_bwd(i);
            total += pvm[size_t(i)];
        }
    for (int s = 0; s <= k; ++s)
        if (vc) w.vc[size_t(s)] = pvc[size_t(s)] / total;
    if (vm)
        for (int i = 1; i <= k - 1; ++i) w.vm[size_t(i)] = pvm[size_t(i)] / total;
    return w;
}

// The weights as the integrator computes them, from the sub-paths' incremental
// quantities.
Weights Incremental(const Path& p, const mis::Factors& f, bool vc, bool vm) {
    const int k = p.k();
    // Light sub-path from x_k down to x_1.
    std::vector<mis::State> ls(size_t(k) + 1), cs(size_t(k) + 1);
    const double emission_pdfW = p.light_pdfA * p.Cos(k, k - 1) / kPiD;
    mis::State L =
        mis::LightStart(p.light_pdfA, emission_pdfW, p.Cos(k, k - 1), false, f);
    mis::AfterSegment(L, p.Dist2(k, k - 1), p.Cos(k - 1, k));
    ls[size_t(k) - 1] = L;
    for (int j = k - 1; j >= 2; --j) {
        mis::AfterScatter(L, p.Cos(j, j - 1), p.PdfW(j, j - 1), p.PdfW(j, j + 1), false,
                          f);
        mis::AfterSegment(L, p.Dist2(j, j - 1), p.Cos(j - 1, j));
        ls[size_t(j) - 1] = L;
    }
    // Camera sub-path from x_0 up to x_k.
    mis::State C = mis::CameraStart(p.CameraPdfW(), f);
    mis::AfterSegment(C, p.Dist2(0, 1), p.Cos(1, 0));
    cs[1] = C;
    for (int j = 1; j <= k - 1; ++j) {
        mis::AfterScatter(C, p.Cos(j, j + 1), p.PdfW(j, j + 1), p.PdfW(j, j - 1), false,
                          f);
        mis::AfterSegment(C, p.Dist2(j, j + 1), p.Cos(j + 1, j));
        cs[size_t(j) + 1] = C;
    }
    Weights w;
    w.vc.assign(size_t(k) + 1, -1);
    w.vm.assign(size_t(k), -1);
    if (vc) {
        w.vc[0] = mis::WeightEmitterHit(cs[size_t(k)], p.light_pdfA, emission_pdfW);
        const double light_pdfW = p.light_pdfA * p.Dist2(k, k - 1) / p.Cos(k, k - 1);
        w.vc[1] = mis::WeightLightSample(cs[size_t(k) - 1], p.PdfW(k - 1, k),
                                         p.PdfW(k - 1, k - 2), light_pdfW, emission_pdfW,
                                         p.Cos(k - 1, k), p.Cos(k, k - 1), f);
        for (int t = 2; t <= k - 1; ++t) {
            const double d2 = p.Dist2(t - 1, t);
            w.vc[size_t(k + 1 - t)] = mis::WeightConnect(
                ls[size_t(t)], cs[size_t(t) - 1], p.PdfW(t - 1, t) * p.Cos(t, t - 1) / d2,
                p.PdfW(t - 1, t - 2), p.PdfW(t, t - 1) * p.Cos(t - 1, t) / d2,
                p.PdfW(t, t + 1), f);
        }
        const double camera_pdfA = p.CameraPdfW() * p.Cos(1, 0) / p.Dist2(0, 1);
        w.vc[size_t(k)] = mis::WeightToCamera(ls[1], camera_pdfA, p.PdfW(1, 2), f);
    }
    if (vm)
        for (int i = 1; i <= k - 1; ++i)
            w.vm[size_t(i)] = mis::WeightMerge(ls[size_t(i)], cs[size_t(i)],
                                               p.PdfW(i, i + 1), p.PdfW(i, i - 1), f);
    return w;
}

}  // namespace

TEST_CASE("VCM MIS weights sum to one and match a brute-force balance heuristic",
          "[vcm][mis]") {
    std::mt19937 rng(2012);
    std::uniform_real_distribution<double> u(0, 1);
    int checked = 0;
    for (int mode = 0; mode < 3; ++mode) {  // VCM, BPT, merging only
        const bool vc = mode != 2, vm = mode != 1;
        for (int trial = 0; trial < 300; ++trial) {
            const int k = 2 + trial % 7;  // 2 to 8 segments
            const Path p = RandomPath(rng, k);
            const double n_light = 1000 + 1e6 * u(rng);
            const double r = 1e-3 + 0.1 * u(rng);
            const double eta = kPiD * r * r * n_light;
            mis::Factors f;
            f.light_paths = n_light;
            f.vm_weight = vm ? eta : 0;
            f.vc_weight = vc ? 1 / eta : 0;
            const Weights inc = Incremental(p, f, vc, vm);
            const Weights ref = BruteForce(p, eta, n_light, vc, vm);
            double sum = 0;
            for (size_t s = 0; s < inc.vc.size(); ++s) {
                if (ref.vc[s] < 0) continue;
                INFO("mode " << mode << " k " << k << " s " << s);
                CHECK(inc.vc[s] == Approx(ref.vc[s]).margin(1e-5).epsilon(1e-5));
                sum += inc.vc[s];
            }
            for (size_t i = 1; i < inc.vm.size(); ++i) {
                if (ref.vm[i] < 0) continue;
                INFO("mode " << mode << " k " << k << " merge at " << i);
                CHECK(inc.vm[i] == Approx(ref.vm[i]).margin(1e-5).epsilon(1e-5));
                sum += inc.vm[i];
            }
            INFO("mode " << mode << " k " << k);
            CHECK(sum == Approx(1.0).margin(1e-5));
            ++checked;
        }
    }
    CHECK(checked == 900);
}
