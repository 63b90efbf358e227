// Daylight: the Preetham sky against the paper's formulas (typed in again here,
// independently of core/sky.cpp), the sun + sky mixture's pdf (normalised, and what
// sampling produces), the irradiance a sun disk casts on a plane (E = L pi sin^2 r cos
// theta_z, exact for a uniform disk wholly above the horizon), agreement of PT, BPT and
// VCM under sun and sky, and the scene keys' errors.
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "core/bsdf.h"
#include "core/envmap.h"
#include "core/rng.h"
#include "core/sky.h"
#include "render_test_util.h"

using namespace lumenfarm;
using namespace lumenfarm::test;

namespace {

constexpr double kPiD = 3.14159265358979323846;

// ---- The paper's model, written out once more for the test (PSS = Preetham, Shirley,
// Smits 1999, appendix A.2). ----
struct RefYxy {
    double Y, x, y;
};

double RefPerez(const double c[5], double theta, double gamma) {
    return (1 + c[0] * std::exp(c[1] / std::cos(theta))) *
           (1 + c[2] * std::exp(c[3] * gamma) + c[4] * std::cos(gamma) * std::cos(gamma));
}

void RefCoefficients(double T, double cY[5], double cx[5], double cy[5]) {
    const double Y[5] = {0.1787 * T - 1.4630, -0.3554 * T + 0.4275, -0.0227 * T + 5.3251,
                         0.1206 * T - 2.5771, -0.0670 * T + 0.3703};
    const double x[5] = {-0.0193 * T - 0.2592, -0.0665 * T + 0.0008, -0.0004 * T + 0.2125,
                         -0.0641 * T - 0.8989, -0.0033 * T + 0.0452};
    const double y[5] = {-0.0167 * T - 0.2608, -0.0950 * T + 0.0092, -0.0079 * T + 0.2102,
                         -0.0441 * T - 1.6537, -0.0109 * T + 0.0529};
    for (int i = 0; i < 5; ++i) {
        cY[i] = Y[i];
        cx[i] = x[i];
        cy[i] = y[i];
    }
}

RefYxy RefZenith(double T, double ts) {
    const double chi = (4.0 / 9.0 - T / 120.0) * (kPiD - 2 * ts);
    const double Yz = (4.0453 * T - 4.9710) * std::tan(chi) - 0.2155 * T + 2.4192;
    const double t3 = ts * ts * ts, t2 = ts * ts;
    const double xz = (0.00166 * t3 - 0.00375 * t2 + 0.00209 * ts) * T * T +
                      (-0.02903 * t3 + 0.06377 * t2 - 0.03202 * ts + 0.00394) * T +
                      (0.11693 * t3 - 0.21196 * t2 + 0.06052 * ts + 0.25886);
    const double yz = (0.00275 * t3 - 0.00610 * t2 + 0.00317 * ts) * T * T +
                      (-0.04214 * t3 + 0.08970 * t2 - 0.04153 * ts + 0.00516) * T +
                      (0.15346 * t3 - 0.26756 * t2 + 0.06670 * ts + 0.26688);
    return {Yz, xz, yz};
}

// The sky's Yxy at zenith angle theta, angle gamma from a sun at zenith angle ts (PSS eq.
// 4).
RefYxy RefSky(double T, double ts, double theta, double gamma) {
    double cY[5], cx[5], cy[5];
    RefCoefficients(T, cY, cx, cy);
    const RefYxy z = RefZenith(T, ts);
    return {z.Y * RefPerez(cY, theta, gamma) / RefPerez(cY, 0, ts),
            z.x * RefPerez(cx, theta, gamma) / RefPerez(cx, 0, ts),
            z.y * RefPerez(cy, theta, gamma) / RefPerez(cy, 0, ts)};
}

// Yxy -> XYZ -> linear sRGB (the sRGB standard's matrix), clamped at 0 as the model is.
Color RefRGB(const RefYxy& c) {
    const double X = c.x * c.Y / c.y, Y = c.Y, Z = (1 - c.x - c.y) * c.Y / c.y;
    const double r = 3.2404542 * X - 1.5371385 * Y - 0.4985314 * Z;
    const double g = -0.9692660 * X + 1.8760108 * Y + 0.0415560 * Z;
    const double b = 0.0556434 * X - 0.2040259 * Y + 1.0572252 * Z;
    return {float(std::max(0.0, r)), float(std::max(0.0, g)), float(std::max(0.0, b))};
}

Vec3 SunAt(double elevation_deg, double azimuth_deg) {
    const double e = elevation_deg * kPiD / 180, a = azimuth_deg * kPiD / 180;
    return {float(std::cos(e) * std::cos(a)), float(std::sin(e)),
            float(std::cos(e) * std::sin(a))};
}

// A direction at angle `theta` from `axis`, at azimuth `phi` in the frame around it.
Vec3 AroundAxis(const Frame& f, double theta, double phi) {
    return Normalize(f.s * float(std::sin(theta) * std::cos(phi)) +
                     f.t * float(std::sin(theta) * std::sin(phi)) +
                     f.n * float(std::cos(theta)));
}

// Midpoint quadrature of g(w) over the band theta in [t0, t1] of the frame around f.n.
template <class G>
double BandIntegral(const Frame& f, double t0, double t1, double p0, double p1, int nt,
                    int np, const G& g) {
    double sum = 0;
    for (int j = 0; j < nt; ++j) {
        const double t = t0 + (j + 0.5) * (t1 - t0) / nt;
        const double dA = std::sin(t) * (t1 - t0) / nt * (p1 - p0) / np;
        for (int i = 0; i < np; ++i)
            sum += g(AroundAxis(f, t, p0 + (i + 0.5) * (p1 - p0) / np)) * dA;
    }
    return sum;
}

std::shared_ptr<EnvMap> SunSky(double radius_deg, bool with_sky, const Vec3& sun,
                               float sun_radiance) {
    std::shared_ptr<EnvMap> env;
    if (with_sky) {
        const PreethamSky sky(3.0, sun);
        env = std::make_shared<EnvMap>(128, 64, BakeSky(sky, 128, 64, 1.0f), Transform(),
                                       1.0f);
    } else {
        env = std::make_shared<EnvMap>();
    }
    env->SetSun(sun, radius_deg * kPiD / 180, Color(sun_radiance));
    return env;
}

}  // namespace

TEST_CASE("the Preetham sky follows the paper's formulas", "[sky]") {
    for (double T : {2.0, 3.0, 6.0, 10.0}) {
        for (double elevation : {5.0, 30.0, 60.0, 88.0}) {
            const Vec3 sun = SunAt(elevation, 20);
            const PreethamSky sky(T, sun);
            const double ts = (90 - elevation) * kPiD / 180;
            const RefYxy z = RefZenith(T, ts);
            INFO("T " << T << " elevation " << elevation);
            CHECK(PreethamSky::ZenithLuminance(T, ts) == Approx(z.Y).epsilon(1e-9));
            CHECK(PreethamSky::ZenithX(T, ts) == Approx(z.x).epsilon(1e-9));
            CHECK(PreethamSky::ZenithY(T, ts) == Approx(z.y).epsilon(1e-9));
            for (double theta_deg : {0.0, 20.0, 45.0, 70.0, 89.0}) {
                for (double phi_deg : {20.0, 100.0, 200.0}) {
                    const double th = theta_deg * kPiD / 180, ph = phi_deg * kPiD / 180;
                    const Vec3 w(float(std::sin(th) * std::cos(ph)), float(std::cos(th)),
                                 float(std::sin(th) * std::sin(ph)));
                    const double gamma =
                        std::acos(std::clamp(double(Dot(w, Normalize(sun))), -1.0, 1.0));
                    const RefYxy ref = RefSky(T, ts, std::acos(double(w.y)), gamma);
                    const Yxy got = sky.SkyYxy(w);
                    INFO("theta " << theta_deg << " phi " << phi_deg);
                    CHECK(got.Y == Approx(ref.Y).epsilon(1e-5));
                    CHECK(got.x == Approx(ref.x).epsilon(1e-5));
                    CHECK(got.y == Approx(ref.y).epsilon(1e-5));
                    const Color rgb = sky.Radiance(w), rgb_ref = RefRGB(ref);
                    for (int c = 0; c < 3; ++c)
                        CHECK(rgb[c] == Approx(rgb_ref[c]).epsilon(1e-4).margin(1e-6));
                    // Rec. 709 luminance of the RGB is Y wherever no channel was clamped
                    // (to the 4 digits of Luminance()'s weights).
                    if (rgb.x > 0 && rgb.y > 0 && rgb.z > 0)
                        CHECK(Luminance(rgb) == Approx(ref.Y).epsilon(5e-4));
                }
            }
            // Below the horizon: black.
            CHECK(IsBlack(sky.Radiance(Normalize(Vec3(0.3f, -0.01f, 0.2f)))));
        }
    }
}

TEST_CASE("the baked sky reproduces the model at its texels", "[sky]") {
    const Vec3 sun = SunAt(40, 70);
    const PreethamSky sky(4.0, sun);
    const int W = 64, H = 33;
    const EnvMap env(W, H, BakeSky(sky, W, H, 2.0f), Transform(), 1.0f);
    for (int j : {0, 5, 12, 16}) {
        for (int i : {0, 7, 31, 63}) {
            const double th = double(j) / (H - 1) * kPiD, ph = (i + 0.5) / W * 2 * kPiD;
            const Vec3 d(float(std::sin(ph) * std::sin(th)), float(std::cos(th)),
                         float(-std::cos(ph) * std::sin(th)));
            const double gamma =
                std::acos(std::clamp(double(Dot(d, Normalize(sun))), -1.0, 1.0));
            const Color ref = RefRGB(RefSky(4.0, 50 * kPiD / 180, th, gamma)) * 2.0f;
            const Color got = env.Eval(d);
            INFO("texel " << i << ", " << j);
            for (int c = 0; c < 3; ++c)
                CHECK(got[c] == Approx(ref[c]).epsilon(1e-3).margin(1e-5));
        }
    }
    // Row 32 is the nadir, rows below the horizon row 16 are black.
    CHECK(IsBlack(env.Eval(Vec3(0, -1, 0))));
}

TEST_CASE("zenith luminance and colour stay in the paper's published range", "[sky]") {
    // PSS fig. 6-7 (zenith luminance against solar altitude for several turbidities): a
    // few kcd/m^2 for mid-high suns on clear days, rising with the sun and with
    // turbidity.
    for (double T = 2; T <= 6; T += 1) {
        double last = 0;
        for (double elevation = 5; elevation <= 85; elevation += 10) {
            const double ts = (90 - elevation) * kPiD / 180;
            const double Yz = PreethamSky::ZenithLuminance(T, ts);
            INFO("T " << T << " elevation " << elevation << " Y_z " << Yz);
            CHECK(Yz > 0);
            CHECK(Yz > last);  // brighter as the sun rises
            CHECK(Yz < 60);
            last = Yz;
            // Zenith chromaticity: a bluish white (D65 is x 0.3127, y 0.3290).
            CHECK(PreethamSky::ZenithX(T, ts) > 0.2);
            CHECK(PreethamSky::ZenithX(T, ts) < 0.33);
            CHECK(PreethamSky::ZenithY(T, ts) > 0.2);
            CHECK(PreethamSky::ZenithY(T, ts) < 0.36);
        }
        const double at30 = PreethamSky::ZenithLuminance(T, 60 * kPiD / 180);
        CHECK(at30 > 2);
        CHECK(at30 < 12);
        CHECK(PreethamSky::ZenithLuminance(T + 1, 60 * kPiD / 180) > at30);
    }
    // A clear sky's zenith is blue.
    const PreethamSky clear(2.0, SunAt(45, 0));
    const Color zenith = clear.Radiance(Vec3(0, 1, 0));
    CHECK(zenith.z > zenith.y);
    CHECK(zenith.y > zenith.x);
}

TEST_CASE("sun + sky: the mixture pdf is normalised and is what sampling does", "[sky]") {
    struct Case {
        double radius_deg;
        bool with_sky;
    };
    const Vec3 sun = Normalize(SunAt(35, 120));
    const Frame f(sun);
    for (const Case c : {Case{0.2666, true}, Case{0.2666, false}, Case{0.01, true},
                         Case{5.0, true}, Case{5.0, false}}) {
        const double r = c.radius_deg * kPiD / 180;
        // Radiance giving a sun a few times the sky's power, as daylight has.
        const float L = float(20.0 / (kPiD * std::sin(r) * std::sin(r)));
        const auto env = SunSky(c.radius_deg, c.with_sky, sun, L);
        INFO("radius " << c.radius_deg << " deg, sky " << c.with_sky << ", p_sun "
                       << env->sun_probability());
        auto pdf = [&](const Vec3& w) { return double(env->PdfW(w)); };
        // (1) Normalisation, by quadrature in the sun's frame with the cone edge on a
        // grid line, so that the quadrature sees the cone exactly.
        const double inside = BandIntegral(f, 0, r, 0, 2 * kPiD, 64, 64, pdf);
        const double outside = BandIntegral(f, r, kPiD, 0, 2 * kPiD, 1500, 600, pdf);
        // The cone holds the sun's share, plus the sky's pdf inside it.
        if (c.with_sky)
            CHECK(inside > env->sun_probability());
        else
            CHECK(inside == Approx(1.0).epsilon(1e-3));
        CHECK(inside + outside == Approx(1.0).epsilon(3e-3));
        CHECK(std::isfinite(env->Eval(sun).y));
        CHECK(env->Eval(sun).y ==
              Approx((c.with_sky ? env->Eval(AroundAxis(f, 1.5 * r, 0)).y : 0) + L)
                  .epsilon(0.05));

        // (2) Sampling: a histogram over bands around the sun (x 4 azimuth sectors)
        // against the pdf's integral over each bin; Pearson's chi-square with bins of
        // expected count < 5 pooled, accepted below dof + 5 sqrt(2 dof) (5 sigma of its
        // normal limit).
        std::vector<double> edges = {0, r / std::sqrt(2.0), r};
        for (double e : {2.0, 10.0, 20.0, 40.0, 60.0, 80.0, 90.0, 110.0, 140.0, 180.0})
            if (e * kPiD / 180 > 1.5 * r) edges.push_back(e * kPiD / 180);
        const int nsec = 4, nb = int(edges.size() - 1) * nsec;
        std::vector<double> expected(static_cast<size_t>(nb), 0.0);
        std::vector<double> observed(static_cast<size_t>(nb), 0.0);
        const int n = 200000;
        for (size_t b = 0; b + 1 < edges.size(); ++b)
            for (int s = 0; s < nsec; ++s)
                expected[b * nsec + size_t(s)] =
                    n * BandIntegral(f, edges[b], edges[b + 1], s * kPiD / 2,
                                     (s + 1) * kPiD / 2, b < 2 ? 32 : 400, 100, pdf);
        int failed = 0;
        for (int i = 0; i < n; ++i) {
            Sampler smp(StreamKey(21, 0, StreamPurpose::kTest, uint64_t(i)));
            float p;
            const Vec3 w = env->Sample(smp.Get1D(), smp.Get1D(), p);
            if (!(p > 0)) {
                ++failed;
                continue;
            }
            REQUIRE(std::isfinite(p));
            CHECK(p == Approx(env->PdfW(w)));
            const Vec3 l = f.ToLocal(w);
            // The angle to the sun from the chord |w - s| = 2 sin(theta / 2): acos of a
            // float cosine would resolve only ~0.02 degree near the sun.
            const Vec3 chord = w - sun;
            const double theta =
                2 * std::asin(std::min(1.0, 0.5 * std::sqrt(double(Dot(chord, chord)))));
            double phi = std::atan2(double(l.y), double(l.x));
            if (phi < 0) phi += 2 * kPiD;
            size_t b = size_t(std::upper_bound(edges.begin(), edges.end(), theta) -
                              edges.begin());
            b = std::min(std::max<size_t>(b, 1), edges.size() - 1) - 1;
            const size_t s = std::min(size_t(phi / (kPiD / 2)), size_t(nsec - 1));
            observed[b * nsec + s] += 1;
        }
        CHECK(failed < n / 10000);
        double chi2 = 0, pooled_e = 0, pooled_o = 0;
        int dof = -1;
        for (int b = 0; b < nb; ++b) {
            if (expected[size_t(b)] < 5) {
                pooled_e += expected[size_t(b)];
                pooled_o += observed[size_t(b)];
                continue;
            }
            const double d = observed[size_t(b)] - expected[size_t(b)];
            chi2 += d * d / expected[size_t(b)];
            ++dof;
        }
        if (pooled_e >= 5) {
            chi2 += (pooled_o - pooled_e) * (pooled_o - pooled_e) / pooled_e;
            ++dof;
        } else {
            CHECK(pooled_o <=
                  20);  // hardly any samples where the pdf has hardly any mass
        }
        INFO("chi2 " << chi2 << " dof " << dof);
        CHECK(dof > 4);
        CHECK(chi2 < dof + 5 * std::sqrt(2.0 * dof));
    }
}

TEST_CASE("a sun disk gives a plane the irradiance L pi sin^2(r) cos(theta_z)", "[sky]") {
    // A diffuse plane (albedo 0.5) seen from above; the sun 40 degrees from the zenith.
    // The radiance leaving the plane is 0.5 / pi E with E = L pi sin^2 r cos theta_z.
    const double zenith_deg = 40;
    const Vec3 sun = SunAt(90 - zenith_deg, 30);
    for (double radius_deg : {0.2666, 0.01, 5.0}) {
        const double r = radius_deg * kPiD / 180;
        const double L = 2.0 / (kPiD * std::sin(r) * std::sin(r));  // E = 2 cos theta_z
        const double expected = 0.5 / kPiD * L * kPiD * std::sin(r) * std::sin(r) *
                                std::cos(zenith_deg * kPiD / 180);
        const std::string text = R"({"camera": {"type": "perspective", "eye": [0,2,0],
            "target": [0,0,0], "up": [0,0,-1], "fov": 20, "width": 16, "height": 16},
          "materials": {"Half": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]}},
          "shapes": [{"type": "rectangle", "material": "Half",
                      "transform": [1,0,0,0, 0,0,1,0, 0,-1,0,0, 0,0,0,1]}],
          "lights": [{"type": "sun", "direction": [)" +
                                 Num(sun.x) + "," + Num(sun.y) + "," + Num(sun.z) +
                                 R"(], "angular_radius": )" + Num(radius_deg) +
                                 R"(, "radiance": [)" + Num(L) + "," + Num(L) + "," +
                                 Num(L) + "]}]}";
        const Scene scene = ParseScene(text, "sun.json");
        for (Algorithm a : {Algorithm::kPT, Algorithm::kBPT, Algorithm::kVCM}) {
            RenderSettings s;
            s.algorithm = a;
            s.seed = 11;
            s.max_depth = 2;
            const Estimate e = RenderMean(scene, s, a == Algorithm::kPT ? 40 : 60);
            INFO(AlgorithmName(a) << " radius " << radius_deg << ": " << e.mean << " +- "
                                  << e.stderr_ << " expected " << expected);
            CHECK(std::isfinite(e.mean));
            // PT's estimate is nearly deterministic here (Le / pdf is constant over the
            // cone, only cos varies), so the 1e-4 float floor of Agrees matters for it.
            CHECK(Agrees(e, expected, 5, 1e-4));
            CHECK(e.stderr_ < 0.02 * expected);
        }
    }
}

TEST_CASE("PT, BPT and VCM agree under sun and sky", "[sky]") {
    // A sphere on a ground square, the sun low enough to cast a shadow into view, the sky
    // (turbidity 3) lighting the rest; depth 4 includes interreflection.
    const std::string text = R"({"camera": {"type": "perspective", "eye": [0,2.5,4],
        "target": [0,0.3,0], "up": [0,1,0], "fov": 50, "width": 24, "height": 18},
      "materials": {"Ground": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]},
                    "Ball": {"type": "diffuse", "reflectance": [0.8,0.6,0.3]}},
      "shapes": [{"type": "rectangle", "material": "Ground",
                  "transform": [2,0,0,0, 0,0,2,0, 0,-2,0,0, 0,0,0,1]},
                 {"type": "sphere", "center": [0,0.6,0], "radius": 0.6, "material": "Ball"}],
      "lights": [{"type": "sky", "turbidity": 3, "sun_direction": [0.5, 0.6, 0.4],
                  "scale": 0.1, "resolution": [128, 64]},
                 {"type": "sun", "scale": 0.005}]})";
    const Scene scene = ParseScene(text, "sunsky.json");
    REQUIRE(scene.envmap);
    REQUIRE(scene.envmap->has_sun());
    REQUIRE(scene.envmap->has_image());
    Estimate est[3];
    const Algorithm algs[3] = {Algorithm::kPT, Algorithm::kBPT, Algorithm::kVCM};
    for (int k = 0; k < 3; ++k) {
        RenderSettings s;
        s.algorithm = algs[k];
        s.seed = 5;
        s.max_depth = 4;
        s.radius = 0.01f;
        est[k] = RenderMean(scene, s, 48);
        INFO(AlgorithmName(algs[k]) << ": " << est[k].mean << " +- " << est[k].stderr_);
        CHECK(std::isfinite(est[k].mean));
        CHECK(est[k].stderr_ < 0.02 * est[k].mean);
    }
    for (int a = 0; a < 3; ++a)
        for (int b = a + 1; b < 3; ++b) {
            const double se = std::sqrt(est[a].stderr_ * est[a].stderr_ +
                                        est[b].stderr_ * est[b].stderr_);
            INFO(AlgorithmName(algs[a])
                 << " " << est[a].mean << " vs " << AlgorithmName(algs[b]) << " "
                 << est[b].mean << " (se " << se << ")");
            // VCM's merging is consistent, not unbiased: its radius adds a small blur
            // bias.
            CHECK(std::fabs(est[a].mean - est[b].mean) <= 5 * se + 2e-3 * est[a].mean);
        }
}

TEST_CASE("sky and sun scene keys are strict", "[sky][scene]") {
    auto scene = [](const std::string& lights) {
        return R"({"camera": {"type": "perspective", "eye": [0,0,3], "target": [0,0,0],
            "up": [0,1,0], "fov": 10, "width": 4, "height": 4},
          "materials": {"M": {"type": "diffuse", "reflectance": [0.5,0.5,0.5]}},
          "shapes": [{"type": "sphere", "center": [0,0,0], "radius": 1, "material": "M"}],
          "lights": [)" +
               lights + "]}";
    };
    const std::string sky =
        R"({"type": "sky", "sun_direction": [1, 1, 0], "resolution": [16, 8]})";
    // The sun's direction comes from the sky when left out; it joins the same emitter.
    const Scene ok =
        ParseScene(scene(sky + R"(, {"type": "sun", "radiance": [7, 7, 7]})"), "s.json");
    const Scene sky_only = ParseScene(scene(sky), "s.json");
    REQUIRE(ok.envmap);
    CHECK(ok.envmap->has_image());
    CHECK_FALSE(sky_only.envmap->has_sun());
    for (const Vec3& w :
         {Normalize(Vec3(1, 1, 0)), Normalize(Vec3(1, 1, 0.1f)), Vec3(0, 1, 0)}) {
        const bool in_sun = w.z == 0 && w.y != 1;
        CHECK(ok.envmap->Eval(w).y - sky_only.envmap->Eval(w).y ==
              Approx(in_sun ? 7.0 : 0.0).margin(1e-4));
    }
    // The default sun: 100 klx at normal incidence.
    const Scene dflt =
        ParseScene(scene(R"({"type": "sun", "direction": [0, 1, 0]})"), "s.json");
    const double r = 0.2666 * kPiD / 180;
    CHECK(dflt.envmap->Eval(Vec3(0, 1, 0)).y ==
          Approx(100 / (kPiD * std::sin(r) * std::sin(r))).epsilon(1e-5));
    CHECK(dflt.envmap->sun_solid_angle() ==
          Approx(2 * kPiD * (1 - std::cos(r))).epsilon(1e-6));

    auto fails = [&](const std::string& lights, const char* path, const char* what) {
        CHECK_THROWS_WITH(ParseScene(scene(lights), "/tmp/s.json"),
                          Catch::Contains(path) && Catch::Contains(what));
    };
    fails(sky + ", " + sky, "lights[1].type", "only one envmap or sky");
    fails(R"({"type": "sky", "sun_direction": [0, 1, 0], "turbidity": 12})",
          "lights[0].turbidity", "outside [1.7, 10]");
    fails(R"({"type": "sky", "sun_direction": [0, -1, 0.2]})", "lights[0].sun_direction",
          "below the horizon");
    fails(R"({"type": "sky", "sun_direction": [0, 0, 0]})", "lights[0].sun_direction",
          "zero");
    fails(R"({"type": "sky"})", "lights[0].sun_direction", "missing");
    fails(R"({"type": "sky", "model": "hosek", "sun_direction": [0, 1, 0]})",
          "lights[0].model", "preetham");
    fails(R"({"type": "sky", "sun_direction": [0, 1, 0], "resolution": [16]})",
          "lights[0].resolution", "two integers");
    fails(R"({"type": "sky", "sun_direction": [0, 1, 0], "resolution": [16, 2]})",
          "lights[0].resolution", "height 2");
    fails(R"({"type": "sky", "sun_direction": [0, 1, 0], "direction": [0, 1, 0]})",
          "lights[0].direction", "unknown key");
    fails(R"({"type": "sun"})", "lights[0].direction", "next to a sky");
    fails(R"({"type": "sun", "direction": [0, 1, 0], "radiance": [1, 1, 1], "scale": 2})",
          "lights[0].scale", "not both");
    fails(R"({"type": "sun", "direction": [0, 1, 0], "angular_radius": 0})",
          "lights[0].angular_radius", "outside");
    fails(R"({"type": "sun", "direction": [0, 1, 0], "turbidity": 3})",
          "lights[0].turbidity", "unknown key");
    fails(
        R"({"type": "sun", "direction": [0, 1, 0]}, {"type": "sun", "direction": [1, 1, 0]})",
        "lights[1].type", "only one sun");
    fails(R"({"type": "moon"})", "lights[0].type", "point, envmap, sky or sun");
}
