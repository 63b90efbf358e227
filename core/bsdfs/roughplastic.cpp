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

RoughPlastic::AtWo RoughPlastic::FixWo(const Vec3& wo) const {
    AtWo a;
    a.wo = wo;
    a.four_cos_o = 4 * wo.z;
    const float t_o = CoatTransmittance(wo.z);
    a.p_coat = CoatProbability(1 - t_o, specular_sampling_weight);
    const float eta = Eta();
    a.base_scale = kInvPi / (eta * eta) * t_o;
    a.g1_o = distribution.G1Value(wo);
    a.base = CoatedBase(diffuse_reflectance, internal_reflectance, nonlinear);
    return a;
}

// Eval, Pdf(wo, wi) and Pdf(wi, wo) above with their shared terms computed once, each
// expression as there (the same bits: wo + wi and wi + wo are the same half vector).
Color RoughPlastic::EvalPdfs(const AtWo& a, const Vec3& wi, float& pdf_dir,
                             float& pdf_rev) const {
    const MicrofacetDistribution& d = distribution;
    const Vec3& wo = a.wo;
    const Vec3 h = Normalize(wo + wi);
    const float dot_o = Dot(wo, h), dot_i = Dot(wi, h);
    const float D = d.D(h);
    const float g1_o = dot_o * wo.z <= 0 ? 0.0f : a.g1_o;
    const float g1_i = dot_i * wi.z <= 0 ? 0.0f : d.G1Value(wi);
    const float t_i = CoatTransmittance(wi.z);
    // The microfacet sampler's densities of h from wo and from wi.
    float pdf_m_o, pdf_m_i;
    if (d.type == MicrofacetType::kBeckmann) {
        pdf_m_o = pdf_m_i = D * std::max(0.0f, h.z);
    } else {
        pdf_m_o = g1_o * std::max(0.0f, dot_o) * D / wo.z;
        pdf_m_i = wi.z <= 0 ? 0.0f : g1_i * std::max(0.0f, dot_i) * D / wi.z;
    }
    pdf_dir = a.p_coat * pdf_m_o / (4 * dot_i) + (1 - a.p_coat) * wi.z * kInvPi;
    const float p_coat_i = CoatProbability(1 - t_i, specular_sampling_weight);
    pdf_rev = p_coat_i * pdf_m_i / (4 * dot_o) + (1 - p_coat_i) * wo.z * kInvPi;
    const Color coat = specular_reflectance * (Fresnel(dot_o, Eta()) * D * (g1_o * g1_i) /
                                               (a.four_cos_o * wi.z));
    return coat + a.base * (a.base_scale * t_i);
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
