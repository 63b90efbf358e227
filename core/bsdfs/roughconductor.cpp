#include "core/bsdfs/roughconductor.h"

#include "core/bsdfs/conductor.h"

namespace lumenfarm {

Color RoughConductor::Eval(const Vec3& wo, const Vec3& wi, TransportMode) const {
    const Vec3 h = Normalize(wo + wi);
    const MicrofacetDistribution& d = distribution;
    // f = F(wo.h) D(h) G / (4 cos wo cos wi) [Walter (20)].
    return specular_reflectance * ConductorFresnel(eta, k, Dot(wo, h)) *
           (d.D(h) * d.G(wo, wi, h) / (4 * wo.z * wi.z));
}

float RoughConductor::Pdf(const Vec3& wo, const Vec3& wi) const {
    const Vec3 h = Normalize(wo + wi);
    return distribution.Pdf(wo, h) / (4 * Dot(wi, h));  // Jacobian 1 / (4 |wi.h|) [(14)]
}

BSDFSample RoughConductor::Sample(const Vec3& wo, float, float u1, float u2,
                                  TransportMode) const {
    BSDFSample bs;
    const MicrofacetDistribution& d = distribution;
    const Vec3 h = d.Sample(wo, u1, u2);
    const float pdf_m = d.Pdf(wo, h), dot_o = Dot(wo, h);
    if (!(pdf_m > 0) || dot_o <= 0) return bs;
    const Vec3 wi = Reflect(wo, h);
    if (wi.z <= 0) return bs;
    bs.wi = wi;
    bs.pdfW = pdf_m / (4 * dot_o);
    bs.weight = specular_reflectance * ConductorFresnel(eta, k, dot_o) *
                VisibleRatio(d, wo, wi, h, pdf_m);
    return bs;
}

}  // namespace lumenfarm
