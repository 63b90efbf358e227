// roughdielectric: a rough dielectric interface (Mitsuba 3 roughdielectric.cpp; Walter et
// al. 2007): microfacet reflection [eq. 20] and refraction [eq. 21] about the generalised
// half vector [eq. 16], each weighted by the Fresnel term at the microfacet.
//
// Parameters
//   distribution, alpha     beckmann (default) or ggx; roughness in [1e-4, 1], 0.1
//   int_ior, ext_ior        as for dielectric (defaults 1.5046, 1.000277)
//   specular_reflectance    RGB scale of the reflected part, in [0, 1], default 1
//   specular_transmittance  RGB scale of the refracted part, in [0, 1], default 1; black
//                           makes it a rough reflector (transmission is never sampled)
// Transmissive: both sides. TransportMode matters here: radiance is scaled by
// (eta_i / eta_t)^2 on refraction, importance is not (core/bsdf.h).
#pragma once

#include <algorithm>

#include "core/bsdfs/common.h"
#include "core/microfacet.h"

namespace lumenfarm {

struct RoughDielectric {
    static constexpr bool kDelta = false, kTransmissive = true;

    MicrofacetDistribution distribution;
    float int_ior = 1.5046f, ext_ior = 1.000277f;
    Color specular_reflectance{1.0f};
    Color specular_transmittance{1.0f};

    float Eta() const { return int_ior / ext_ior; }
    Color Eval(const Vec3& wo, const Vec3& wi, TransportMode mode) const;
    float Pdf(const Vec3& wo, const Vec3& wi) const;
    BSDFSample Sample(const Vec3& wo, float u_lobe, float u1, float u2,
                      TransportMode mode) const;
    float AlbedoBound() const {
        return AlbedoBoundOf(specular_reflectance, specular_transmittance);
    }

  private:
    bool HalfVector(const Vec3& wo, const Vec3& wi, Vec3& h, float& eta_rel) const;
};

}  // namespace lumenfarm
