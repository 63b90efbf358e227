// What every scattering model of core/bsdfs/ shares: the transport mode, the sample
// record, the Fresnel terms of a dielectric and a conductor interface, and the direction
// samplers and small vector helpers the models build on. The conventions (directions, pdf
// measures, delta lobes) are core/bsdf.h's.
#pragma once

#include <algorithm>

#include "core/math.h"

namespace lumenfarm {

enum class TransportMode { kRadiance, kImportance };

struct BSDFSample {
    Vec3 wi;
    Color weight;    // f |cos| / pdf
    float pdfW = 0;  // solid-angle pdf, or the lobe probability for a delta lobe
    bool delta = false;
    bool valid() const { return pdfW > 0; }
};

// Unpolarised Fresnel reflectance of a dielectric interface. cos_i is the cosine on the
// side of the incident direction (positive = from the exterior); eta = int_ior / ext_ior.
// Returns the reflectance and sets cos_t (its sign opposite to cos_i's) and the relative
// eta seen from the incident side.
// (Inline: the rough coats evaluate it per direction pair.)
inline float FresnelDielectric(float cos_i, float eta, float& cos_t, float& eta_it) {
    // Seen from the incident side, the interface has relative IOR eta_it = eta_t / eta_i.
    eta_it = cos_i >= 0 ? eta : 1 / eta;
    const float ci = std::fabs(cos_i);
    const float sin2_t = (1 - ci * ci) / (eta_it * eta_it);
    if (sin2_t >= 1) {  // total internal reflection
        cos_t = 0;
        return 1;
    }
    const float ct = std::sqrt(1 - sin2_t);
    const float rs = (ci - eta_it * ct) / (ci + eta_it * ct);
    const float rp = (eta_it * ci - ct) / (eta_it * ci + ct);
    cos_t = cos_i >= 0 ? -ct : ct;
    return 0.5f * (rs * rs + rp * rp);
}
// Fresnel reflectance of a conductor with complex IOR eta + i k, per channel.
Color FresnelConductor(float cos_i, const Color& eta, const Color& k);
// Mitsuba's fit of the hemispherical-average Fresnel reflectance Fdr(eta) of a dielectric
// interface with relative IOR eta (fresnel_diffuse_reflectance; d'Eon & Irving 2011).
float FresnelDiffuseReflectance(float eta);

// Cosine-weighted hemisphere direction (+z), pdf cos / pi.
Vec3 SampleCosineHemisphere(float u1, float u2);
// Uniform sphere direction, pdf 1 / (4 pi).
Vec3 SampleUniformSphere(float u1, float u2);

// FresnelDielectric's reflectance alone.
inline float Fresnel(float cos_i, float eta) {
    float cos_t, eta_it;
    return FresnelDielectric(cos_i, eta, cos_t, eta_it);
}
inline Vec3 Reflect(const Vec3& w, const Vec3& m) { return m * (2 * Dot(w, m)) - w; }
// The sample of a model without delta lobes from a direction wi one of its lobes drew:
// weighted by f cos / pdf with the pdf of the whole mixture (any lobe could have drawn
// wi); invalid below the horizon or where that pdf is 0.
template <class Model>
BSDFSample SampleOfDirection(const Model& model, const Vec3& wo, const Vec3& wi,
                             TransportMode mode) {
    BSDFSample bs;
    if (wi.z <= 0) return bs;
    const float pdf = model.Pdf(wo, wi);
    if (!(pdf > 0)) return bs;
    bs.wi = wi;
    bs.pdfW = pdf;
    bs.weight = model.Eval(wo, wi, mode) * (wi.z / pdf);
    return bs;
}
inline float Mean(const Color& c) { return (c.x + c.y + c.z) / 3; }
// The Russian-roulette bound of a model with two lobes scaled by a and b: the larger of
// their largest components, at most 1.
inline float AlbedoBoundOf(const Color& a, const Color& b) {
    return std::min(1.0f, std::max(MaxComponent(a), MaxComponent(b)));
}

// The probability of choosing reflection at an interface of Fresnel reflectance F whose
// reflected and transmitted parts are scaled by R_s and T_s: F when both are non-black,
// else the non-black lobe with probability 1 (a lobe that carries nothing is never
// chosen: the scenes' "zero-transmittance" glass reflects only).
inline float ReflectProbability(const Color& R_s, const Color& T_s, float F) {
    const bool has_r = !IsBlack(R_s), has_t = !IsBlack(T_s);
    if (has_r && has_t) return F;
    return has_r ? 1.0f : 0.0f;
}

}  // namespace lumenfarm
