#include "core/bsdfs/roughplastic.h"

#include "core/bsdfs/plastic.h"

namespace lumenfarm {

namespace {

// A stratified midpoint rule over the microfacet sampler from w: the mean of
// g(h, w.h, pdf(h)) over its normals h, where g returns the integrand divided by the
// sampler's density (VisibleRatio does that conversion), or 0 for a normal that
// contributes nothing.
template <class G>
float VisibleNormalMean(const MicrofacetDistribution& d, const Vec3& w, G&& g) {
    constexpr int n = 48;
    double sum = 0;
    for (int a = 0; a < n; ++a)
        for (int b = 0; b < n; ++b) {
            const Vec3 h = d.Sample(w, (float(a) + 0.5f) / n, (float(b) + 0.5f) / n);
            const float pdf_m = d.Pdf(w, h), dot_w = Dot(w, h);
            if (!(pdf_m > 0) || dot_w <= 0) continue;
            sum += double(g(h, dot_w, pdf_m));
        }
    return float(sum / (n * n));
}

// The reflectance of a rough dielectric coat seen from w, integral of F D G / (4 cos wo)
// over the hemisphere (Mitsuba 3 tabulates the same integral by Gauss-Legendre
// quadrature: eval_reflectance).
float CoatReflectance(const MicrofacetDistribution& d, const Vec3& w, float eta) {
    return VisibleNormalMean(d, w, [&](const Vec3& h, float dot_w, float pdf_m) {
        const Vec3 wi = Reflect(w, h);
        return wi.z <= 0 ? 0.0f : Fresnel(dot_w, eta) * VisibleRatio(d, w, wi, h, pdf_m);
    });
}

// Mitsuba 3's eval_transmittance (microfacet.h): the energy a rough dielectric interface
// transmits from w, E[(1 - F(w.m)) G1(w_t, m)] over the normals m visible from w, w_t the
// refracted direction. It is less than 1 - CoatReflectance: the masking of the refracted
// ray loses energy too, most at grazing angles (at alpha 0.15 and cos 0.05 the two differ
// by 12%).
float InterfaceTransmittance(const MicrofacetDistribution& d, const Vec3& w, float eta) {
    return VisibleNormalMean(d, w, [&](const Vec3& h, float dot_w, float pdf_m) {
        float cos_t, eta_it;
        const float F = FresnelDielectric(dot_w, eta, cos_t, eta_it);
        if (F >= 1) return 0.0f;
        const float inv = 1 / eta_it;
        const Vec3 wt = Normalize(-w * inv + h * (dot_w * inv + cos_t));
        if (wt.z * w.z >= 0) return 0.0f;
        return (1 - F) * VisibleRatio(d, w, wt, h, pdf_m);
    });
}

}  // namespace

void RoughPlastic::Prepare() {
    const float d_mean = Mean(diffuse_reflectance), s_mean = Mean(specular_reflectance);
    specular_sampling_weight = d_mean + s_mean > 0 ? s_mean / (d_mean + s_mean) : 0.5f;
    // Mitsuba 3.9: t(mu) = eval_transmittance(mu, eta) at mu = i / (N - 1), and the
    // internal reflectance 2 * mean(R(mu, 1 / eta) mu), both for the rough coat.
    const float eta = Eta();
    double internal = 0;
    for (int i = 0; i < kRoughTransmittanceRes; ++i) {
        const float mu = std::max(1e-6f, float(i) / float(kRoughTransmittanceRes - 1));
        const Vec3 w(std::sqrt(1 - mu * mu), 0, mu);
        external_transmittance[size_t(i)] = InterfaceTransmittance(distribution, w, eta);
        internal += double(CoatReflectance(distribution, w, 1 / eta) * mu);
    }
    internal_reflectance = float(2 * internal / kRoughTransmittanceRes);
}

float RoughPlastic::CoatTransmittance(float cos_theta) const {
    const float x = std::clamp(cos_theta, 0.0f, 1.0f) * float(kRoughTransmittanceRes - 1);
    const int i = std::min(int(x), kRoughTransmittanceRes - 2);
    const float w1 = x - float(i);
    return (1 - w1) * external_transmittance[size_t(i)] +
           w1 * external_transmittance[size_t(i) + 1];
}

Color RoughPlastic::Eval(const Vec3& wo, const Vec3& wi, TransportMode) const {
    const MicrofacetDistribution& d = distribution;
    const float eta = Eta();
    const Vec3 h = Normalize(wo + wi);
    // Glossy coat [Walter (20)] over the base seen through the rough coat's tabulated
    // transmittance in both directions.
    const Color coat = specular_reflectance * (Fresnel(Dot(wo, h), eta) * d.D(h) *
                                               d.G(wo, wi, h) / (4 * wo.z * wi.z));
    const Color base =
        CoatedBase(diffuse_reflectance, internal_reflectance, nonlinear) *
        (kInvPi / (eta * eta) * CoatTransmittance(wo.z) * CoatTransmittance(wi.z));
    return coat + base;
}

float RoughPlastic::Pdf(const Vec3& wo, const Vec3& wi) const {
    const float P_s =
        CoatProbability(1 - CoatTransmittance(wo.z), specular_sampling_weight);
    const Vec3 h = Normalize(wo + wi);
    return P_s * distribution.Pdf(wo, h) / (4 * Dot(wi, h)) + (1 - P_s) * wi.z * kInvPi;
}

BSDFSample RoughPlastic::Sample(const Vec3& wo, float u_lobe, float u1, float u2,
                                TransportMode mode) const {
    const float P_s =
        CoatProbability(1 - CoatTransmittance(wo.z), specular_sampling_weight);
    const Vec3 wi = u_lobe < P_s ? Reflect(wo, distribution.Sample(wo, u1, u2))
                                 : SampleCosineHemisphere(u1, u2);
    return SampleOfDirection(*this, wo, wi, mode);
}

}  // namespace lumenfarm
