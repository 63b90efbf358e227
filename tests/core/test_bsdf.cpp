// The foundation's scattering models: sampling agrees with evaluation, energy is
// conserved where it must be, and Fresnel has its known limits.
#include <catch2/catch.hpp>

#include "core/bsdf.h"
#include "core/rng.h"

using namespace lumenfarm;

namespace {
Vec3 Dir(float theta_deg, float phi_deg) {
    const float t = theta_deg * kPi / 180, p = phi_deg * kPi / 180;
    return {std::sin(t) * std::cos(p), std::sin(t) * std::sin(p), std::cos(t)};
}
}  // namespace

TEST_CASE("diffuse: the sample weight is f cos / pdf and the pdf integrates to one",
          "[bsdf]") {
    Material m;
    std::get<Diffuse>(m.model).reflectance = {0.2f, 0.5f, 0.8f};
    const Vec3 wo = Dir(30, 10);
    // Monte Carlo integral of pdf over the sphere with uniform directions: mean 4 pi pdf
    // = 1, standard error sqrt(Var / n) with Var <= E[(4 pi pdf)^2] = 4/3 * ... bounded
    // by 4.
    const int n = 100000;
    double sum = 0;
    for (int i = 0; i < n; ++i) {
        Sampler s(StreamKey(0, 0, StreamPurpose::kTest, uint64_t(i)));
        const Vec3 wi = SampleUniformSphere(s.Get1D(), s.Get1D());
        sum += 4 * kPi * PdfBSDF(m, wo, wi);
        const BSDFSample bs =
            SampleBSDF(m, wo, s.Get1D(), s.Get1D(), s.Get1D(), TransportMode::kRadiance);
        REQUIRE(bs.valid());
        const Color expect = EvalBSDF(m, wo, bs.wi) * bs.wi.z / PdfBSDF(m, wo, bs.wi);
        REQUIRE(bs.weight.y == Approx(expect.y).epsilon(1e-4));
    }
    CHECK(sum / n == Approx(1.0).margin(5 * std::sqrt(4.0 / n)));
}

TEST_CASE("one-sided surfaces are black from the back and two-sided ones are not",
          "[bsdf]") {
    Material m;
    const Vec3 wo{0, 0, -1}, wi{0, 0, -1};
    CHECK(IsBlack(EvalBSDF(m, wo, wi)));
    CHECK_FALSE(SampleBSDF(m, wo, 0.5f, 0.5f, 0.5f, TransportMode::kRadiance).valid());
    m.twosided = true;
    CHECK(EvalBSDF(m, wo, wi).x == Approx(0.5f * kInvPi));
    const BSDFSample bs = SampleBSDF(m, wo, 0.5f, 0.3f, 0.7f, TransportMode::kRadiance);
    REQUIRE(bs.valid());
    CHECK(bs.wi.z < 0);
}

TEST_CASE("dielectric Fresnel: normal incidence and total internal reflection and energy",
          "[bsdf]") {
    float cos_t, eta_it;
    // ((n - 1) / (n + 1))^2 at normal incidence.
    CHECK(FresnelDielectric(1, 1.5f, cos_t, eta_it) == Approx(0.04f).epsilon(1e-5));
    CHECK(cos_t == Approx(-1));
    // From inside, beyond the critical angle asin(1/1.5) = 41.8 degrees.
    CHECK(FresnelDielectric(-std::cos(50 * kPi / 180), 1.5f, cos_t, eta_it) == 1);
    // Sampling both lobes: the expected importance weight (no radiance scaling) is one,
    // and the refracted direction obeys Snell's law.
    Material glass;
    Dielectric& model = glass.model.emplace<Dielectric>();
    model.int_ior = 1.5f;
    model.ext_ior = 1.0f;
    const Vec3 wo = Dir(60, 0);
    const BSDFSample t = SampleBSDF(glass, wo, 0.999f, 0, 0, TransportMode::kImportance);
    REQUIRE(t.delta);
    const float sin_t = std::sqrt(1 - t.wi.z * t.wi.z);
    CHECK(std::sin(60 * kPi / 180) == Approx(1.5f * sin_t).epsilon(1e-5));
    CHECK(t.weight.x == Approx(1));
    const BSDFSample tr = SampleBSDF(glass, wo, 0.999f, 0, 0, TransportMode::kRadiance);
    CHECK(tr.weight.x == Approx(1 / (1.5f * 1.5f)));
    const BSDFSample r = SampleBSDF(glass, wo, 0.0f, 0, 0, TransportMode::kRadiance);
    CHECK(r.wi.z == Approx(wo.z));
    CHECK(r.pdfW + t.pdfW == Approx(1));
}

TEST_CASE(
    "conductor Fresnel: k = 0 matches the dielectric formula and a mirror is lossless",
    "[bsdf]") {
    float cos_t, eta_it;
    for (float deg : {0.0f, 30.0f, 60.0f, 85.0f}) {
        const float c = std::cos(deg * kPi / 180);
        const Color fc = FresnelConductor(c, Color(1.5f), Color(0.0f));
        CHECK(fc.x == Approx(FresnelDielectric(c, 1.5f, cos_t, eta_it)).epsilon(1e-4));
    }
    // Reflectance of a conductor tends to one at grazing incidence.
    CHECK(FresnelConductor(1e-4f, Color(0.2f), Color(3.9f)).x == Approx(1).margin(1e-2));
    Material mirror;
    mirror.model = Conductor{};
    const BSDFSample bs =
        SampleBSDF(mirror, Dir(40, 20), 0.5f, 0.5f, 0.5f, TransportMode::kRadiance);
    CHECK(bs.weight.x == 1);
    CHECK(bs.wi.z == Approx(std::cos(40 * kPi / 180)));
}
