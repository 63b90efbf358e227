#include "core/bsdfs/plastic.h"

namespace lumenfarm {

void Plastic::Prepare() {
    const float d_mean = Mean(diffuse_reflectance), s_mean = Mean(specular_reflectance);
    specular_sampling_weight = d_mean + s_mean > 0 ? s_mean / (d_mean + s_mean) : 0.5f;
    internal_reflectance = FresnelDiffuseReflectance(1 / Eta());
}

Color Plastic::Eval(const Vec3& wo, const Vec3& wi, TransportMode) const {
    // Diffuse part only: (R_base / pi) (1 - F(wo)) (1 - F(wi)) / eta^2 (the coat delta
    // lobe is not a function).
    const float eta = Eta();
    return CoatedBase(diffuse_reflectance, internal_reflectance, nonlinear) *
           (kInvPi * (1 - Fresnel(wo.z, eta)) * (1 - Fresnel(wi.z, eta)) / (eta * eta));
}

float Plastic::Pdf(const Vec3& wo, const Vec3& wi) const {
    return (1 - CoatProbability(Fresnel(wo.z, Eta()), specular_sampling_weight)) * wi.z *
           kInvPi;
}

BSDFSample Plastic::Sample(const Vec3& wo, float u_lobe, float u1, float u2,
                           TransportMode mode) const {
    BSDFSample bs;
    const float F_o = Fresnel(wo.z, Eta());
    const float P_s = CoatProbability(F_o, specular_sampling_weight);
    if (u_lobe < P_s) {
        bs.wi = Vec3(-wo.x, -wo.y, wo.z);
        bs.delta = true;
        bs.pdfW = P_s;
        bs.weight = specular_reflectance * (F_o / P_s);
        return bs;
    }
    const Vec3 wi = SampleCosineHemisphere(u1, u2);
    if (wi.z <= 0) return bs;
    bs.wi = wi;
    bs.pdfW = (1 - P_s) * wi.z * kInvPi;
    bs.weight = Eval(wo, wi, mode) * (wi.z / bs.pdfW);
    return bs;
}

}  // namespace lumenfarm
