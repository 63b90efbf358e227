#include "core/bsdfs/roughdielectric.h"

namespace lumenfarm {

// The microfacet normal that maps wo to wi (generalised half vector, eq. 16, turned to
// +z), with eta_rel = eta on wi's side over eta on wo's side (1 for reflection).
bool RoughDielectric::HalfVector(const Vec3& wo, const Vec3& wi, Vec3& h,
                                 float& eta_rel) const {
    const bool reflect = wo.z * wi.z > 0;
    eta_rel = reflect ? 1.0f : (wo.z > 0 ? Eta() : 1 / Eta());
    const Vec3 hv = wo + wi * eta_rel;
    if (!(LengthSquared(hv) > 0)) return false;
    h = Normalize(hv);
    if (h.z < 0) h = -h;
    // Neither direction may see the back of the microfacet.
    return Dot(wo, h) * wo.z > 0 && Dot(wi, h) * wi.z > 0;
}

Color RoughDielectric::Eval(const Vec3& wo, const Vec3& wi, TransportMode mode) const {
    if (wo.z == 0 || wi.z == 0) return Color(0.0f);
    Vec3 h;
    float eta_rel;
    if (!HalfVector(wo, wi, h, eta_rel)) return Color(0.0f);
    const MicrofacetDistribution& d = distribution;
    const float D = d.D(h), G = d.G(wo, wi, h), dot_o = Dot(wo, h), dot_i = Dot(wi, h);
    const float F = Fresnel(dot_o, Eta());
    const float cos2 = std::fabs(wo.z * wi.z);
    if (wo.z * wi.z > 0) return specular_reflectance * (F * D * G / (4 * cos2));  // (20)
    // f_t = |wo.h| |wi.h| (1 - F) D G / (|cos wo| |cos wi| (wo.h + eta_rel wi.h)^2) for
    // radiance [Walter (21) with n_o / n_i folded in]; importance carries eta_rel^2 more.
    const float denom = dot_o + eta_rel * dot_i;
    const float scale = mode == TransportMode::kRadiance ? 1.0f : eta_rel * eta_rel;
    return specular_transmittance *
           (std::fabs(dot_o * dot_i) * (1 - F) * D * G * scale / (cos2 * denom * denom));
}

float RoughDielectric::Pdf(const Vec3& wo, const Vec3& wi) const {
    if (wo.z == 0 || wi.z == 0) return 0;
    Vec3 h;
    float eta_rel;
    if (!HalfVector(wo, wi, h, eta_rel)) return 0;
    const Vec3 w_up = wo.z > 0 ? wo : -wo;
    const float pdf_m = distribution.Pdf(w_up, h);
    const float dot_o = Dot(wo, h), dot_i = Dot(wi, h);
    const float P_r = ReflectProbability(specular_reflectance, specular_transmittance,
                                         Fresnel(dot_o, Eta()));
    if (wo.z * wi.z > 0) return P_r * pdf_m / (4 * std::fabs(dot_i));  // (14)
    const float denom = dot_o + eta_rel * dot_i;
    return (1 - P_r) * pdf_m * eta_rel * eta_rel * std::fabs(dot_i) /
           (denom * denom);  // (17)
}

BSDFSample RoughDielectric::Sample(const Vec3& wo, float u_lobe, float u1, float u2,
                                   TransportMode mode) const {
    BSDFSample bs;
    if (wo.z == 0) return bs;
    const MicrofacetDistribution& d = distribution;
    const Vec3 w_up = wo.z > 0 ? wo : -wo;
    const Vec3 h = d.Sample(w_up, u1, u2);
    const float pdf_m = d.Pdf(w_up, h), dot_o = Dot(wo, h);
    if (!(pdf_m > 0) || dot_o * wo.z <= 0) return bs;
    float cos_t, eta_it;
    const float F = FresnelDielectric(dot_o, Eta(), cos_t, eta_it);
    const float P_r = ReflectProbability(specular_reflectance, specular_transmittance, F);
    if (u_lobe < P_r) {
        const Vec3 wi = Reflect(wo, h);
        if (wi.z * wo.z <= 0) return bs;
        bs.wi = wi;
        bs.pdfW = P_r * pdf_m / (4 * std::fabs(dot_o));
        bs.weight = specular_reflectance * (VisibleRatio(d, wo, wi, h, pdf_m) * F / P_r);
        return bs;
    }
    if (F >= 1) return bs;  // total internal reflection: nothing is transmitted
    // Refraction about h: wi = -wo / eta_it + (wo.h / eta_it + cos_t) h (Snell's law in
    // vector form; cos_t carries the sign of the far side).
    const float inv = 1 / eta_it;
    const Vec3 wi = Normalize(-wo * inv + h * (dot_o * inv + cos_t));
    if (wi.z * wo.z >= 0) return bs;
    const float dot_i = Dot(wi, h), denom = dot_o + eta_it * dot_i;
    bs.wi = wi;
    bs.pdfW = (1 - P_r) * pdf_m * eta_it * eta_it * std::fabs(dot_i) / (denom * denom);
    const float scale = mode == TransportMode::kRadiance ? inv * inv : 1.0f;
    bs.weight = specular_transmittance *
                (VisibleRatio(d, wo, wi, h, pdf_m) * (1 - F) / (1 - P_r) * scale);
    return bs;
}

}  // namespace lumenfarm
