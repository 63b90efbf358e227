#include "core/bsdfs/dielectric.h"

namespace lumenfarm {

BSDFSample Dielectric::Sample(const Vec3& wo, float u_lobe, float, float,
                              TransportMode mode) const {
    BSDFSample bs;
    if (wo.z == 0) return bs;
    float cos_t, eta_it;
    const float F = FresnelDielectric(wo.z, Eta(), cos_t, eta_it);
    const float P_r = ReflectProbability(specular_reflectance, specular_transmittance, F);
    bs.delta = true;
    if (u_lobe < P_r) {
        bs.wi = Vec3(-wo.x, -wo.y, wo.z);
        bs.pdfW = P_r;
        bs.weight = specular_reflectance * (F / P_r);  // R_s with both lobes on
        return bs;
    }
    if (F >= 1) return BSDFSample{};  // total internal reflection: nothing is transmitted
    // Refraction: wi = -wo / eta_it + (cos_i / eta_it + cos_t) n, with signs that keep wi
    // on the other side.
    const float inv = 1 / eta_it;
    bs.wi = Vec3(-wo.x * inv, -wo.y * inv, cos_t);
    bs.pdfW = 1 - P_r;
    // T_s (1 - F) / (1 - P_r), and radiance is compressed into the denser medium.
    const float scale = mode == TransportMode::kRadiance ? inv * inv : 1.0f;
    bs.weight = specular_transmittance * ((1 - F) / (1 - P_r) * scale);
    return bs;
}

}  // namespace lumenfarm
