#include "core/bsdfs/roughdiffuse.h"

namespace lumenfarm {

Color RoughDiffuse::Eval(const Vec3& wo, const Vec3& wi, TransportMode) const {
    // Beckmann-style RMS roughness to Oren-Nayar's slope deviation: sigma = alpha /
    // sqrt 2.
    const float sigma = alpha * 0.70710678f, s2 = sigma * sigma;
    const float sin_o = std::sqrt(std::max(0.0f, 1 - wo.z * wo.z));
    const float sin_i = std::sqrt(std::max(0.0f, 1 - wi.z * wi.z));
    float cos_phi = 0;  // cos(phi_o - phi_i)
    if (sin_o > 1e-4f && sin_i > 1e-4f)
        cos_phi = std::clamp((wo.x * wi.x + wo.y * wi.y) / (sin_o * sin_i), -1.0f, 1.0f);
    const float theta_o = std::acos(std::clamp(wo.z, -1.0f, 1.0f));
    const float theta_i = std::acos(std::clamp(wi.z, -1.0f, 1.0f));
    // Oren-Nayar's alpha and beta: the larger and the smaller polar angle.
    const float theta_max = std::max(theta_o, theta_i),
                theta_min = std::min(theta_o, theta_i);
    // sin(alpha), sin(beta) and tan(beta) of the larger and smaller polar angles.
    float sin_alpha, sin_beta, tan_beta;
    if (wi.z > wo.z) {
        sin_alpha = sin_o;
        sin_beta = sin_i;
        tan_beta = sin_i / wi.z;
    } else {
        sin_alpha = sin_i;
        sin_beta = sin_o;
        tan_beta = sin_o / wo.z;
    }
    // Oren and Nayar 1994, eqs. 30 (C1..C3, single scattering) and 38 (C4,
    // interreflection).
    const float tmp = s2 / (s2 + 0.09f),
                tmp2 = 4 * kInvPi * kInvPi * theta_max * theta_min,
                tmp3 = 2 * theta_min * kInvPi;
    const float C1 = 1 - 0.5f * s2 / (s2 + 0.33f);
    float C2 = 0.45f * tmp;
    const float C3 = 0.125f * tmp * tmp2 * tmp2;
    const float C4 = 0.17f * s2 / (s2 + 0.13f);
    C2 *= cos_phi > 0 ? sin_alpha : sin_alpha - tmp3 * tmp3 * tmp3;
    const float tan_half =
        (sin_alpha + sin_beta) / (std::sqrt(std::max(0.0f, 1 - sin_alpha * sin_alpha)) +
                                  std::sqrt(std::max(0.0f, 1 - sin_beta * sin_beta)));
    const Color& rho = reflectance;
    const Color single =
        rho * (C1 + cos_phi * C2 * tan_beta + (1 - std::fabs(cos_phi)) * C3 * tan_half);
    const Color twice = rho * rho * (C4 * (1 - cos_phi * tmp3 * tmp3));
    return (single + twice) * kInvPi;
}

BSDFSample RoughDiffuse::Sample(const Vec3& wo, float, float u1, float u2,
                                TransportMode mode) const {
    BSDFSample bs;
    const Vec3 wi = SampleCosineHemisphere(u1, u2);
    if (wi.z <= 0) return bs;
    bs.wi = wi;
    bs.pdfW = wi.z * kInvPi;
    bs.weight = Eval(wo, wi, mode) * kPi;  // f cos / (cos / pi)
    return bs;
}

}  // namespace lumenfarm
