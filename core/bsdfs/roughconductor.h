// roughconductor: a microfacet conductor (Mitsuba 3 roughconductor.cpp, Walter et al.
// 2007 eq. 20): f = R_s F(wo.h) D(h) G(wo, wi, h) / (4 cos wo cos wi), h the half vector.
//
// Parameters
//   distribution, alpha     beckmann (default) or ggx; roughness in [1e-4, 1], 0.1
//   eta, k                  RGB complex IOR as for conductor (both zero: reflectance 1)
//   specular_reflectance    RGB scale in [0, 1], default 1
// Reflection only (Material applies `twosided`); samples the distribution's normals
// (core/microfacet.h) and reflects wo about them.
#pragma once

#include <algorithm>

#include "core/bsdfs/common.h"
#include "core/microfacet.h"

namespace lumenfarm {

struct RoughConductor {
    static constexpr bool kDelta = false, kTransmissive = false;

    MicrofacetDistribution distribution;
    Color eta{0.0f}, k{0.0f};
    Color specular_reflectance{1.0f};

    // wo.z > 0 and wi.z > 0.
    Color Eval(const Vec3& wo, const Vec3& wi, TransportMode mode) const;
    float Pdf(const Vec3& wo, const Vec3& wi) const;
    // wo.z > 0.
    BSDFSample Sample(const Vec3& wo, float u_lobe, float u1, float u2,
                      TransportMode mode) const;
    float AlbedoBound() const {
        return std::min(1.0f, MaxComponent(specular_reflectance));
    }
};

}  // namespace lumenfarm
