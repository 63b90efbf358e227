#include "core/bsdfs/phong.h"

namespace lumenfarm {

namespace {
// cos alpha, the cosine between wi and the mirror direction of wo (symmetric in wo, wi).
inline float PhongCosAlpha(const Vec3& wo, const Vec3& wi) {
    return -wo.x * wi.x - wo.y * wi.y + wo.z * wi.z;
}
}  // namespace

void Phong::Prepare() {
    // Both are ratios or bounds of the unscaled reflectances, so energy_scale does not
    // enter the weight.
    const float max_sum = MaxComponent(diffuse_reflectance + specular_reflectance);
    energy_scale = max_sum > 1 ? 0.99f / max_sum : 1.0f;
    const auto lum = [](const Color& c) {
        return c.x * 0.212671f + c.y * 0.715160f + c.z * 0.072169f;
    };
    const float d_lum = lum(diffuse_reflectance), s_lum = lum(specular_reflectance);
    specular_sampling_weight = d_lum + s_lum > 0 ? s_lum / (d_lum + s_lum) : 0.5f;
}

Color Phong::Eval(const Vec3& wo, const Vec3& wi, TransportMode) const {
    const float c = PhongCosAlpha(wo, wi), n = exponent;
    Color f = diffuse_reflectance * kInvPi;
    if (c > 0) f += specular_reflectance * ((n + 2) * (0.5f * kInvPi) * std::pow(c, n));
    return f * energy_scale;
}

float Phong::Pdf(const Vec3& wo, const Vec3& wi) const {
    // Mixture of the lobe (n + 1) / (2 pi) cos^n alpha around the mirror direction (whose
    // part below the horizon is lost: those samples fail) and the cosine hemisphere.
    const float c = PhongCosAlpha(wo, wi), n = exponent;
    const float spec = c > 0 ? (n + 1) * (0.5f * kInvPi) * std::pow(c, n) : 0.0f;
    const float w_s = specular_sampling_weight;
    return w_s * spec + (1 - w_s) * wi.z * kInvPi;
}

BSDFSample Phong::Sample(const Vec3& wo, float u_lobe, float u1, float u2,
                         TransportMode mode) const {
    Vec3 wi;
    if (u_lobe < specular_sampling_weight) {
        // cos alpha = u^(1 / (n + 1)) inverts the lobe's cdf 1 - cos^(n+1) alpha; the
        // lobe is centred on the mirror direction of wo.
        const float n = exponent;
        const float cos_a = std::pow(u2, 1 / (n + 1));
        const float sin_a = std::sqrt(std::max(0.0f, 1 - cos_a * cos_a));
        const float phi = 2 * kPi * u1;
        const Frame lobe(Vec3(-wo.x, -wo.y, wo.z));
        wi = lobe.ToWorld(Vec3(sin_a * std::cos(phi), sin_a * std::sin(phi), cos_a));
    } else {
        wi = SampleCosineHemisphere(u1, u2);
    }
    return SampleOfDirection(*this, wo, wi, mode);
}

}  // namespace lumenfarm
