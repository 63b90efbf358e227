// conductor: a smooth conductor, the perfect mirror direction weighted by the Fresnel
// reflectance of a complex IOR (Mitsuba 3 conductor.cpp). A delta model: Eval and Pdf are
// zero, and its one lobe is sampled with probability 1.
//
// Parameters
//   eta, k                  RGB complex IOR relative to the exterior; both zero (the
//                           default) is Mitsuba's `material: none`, reflectance 1
//   specular_reflectance    RGB scale in [0, 1], default 1
// Reflection only (Material applies `twosided`).
#pragma once

#include <algorithm>

#include "core/bsdfs/common.h"

namespace lumenfarm {

// The conductor's Fresnel reflectance at cos_i, 1 for Mitsuba's `material: none`.
inline Color ConductorFresnel(const Color& eta, const Color& k, float cos_i) {
    const bool ideal = IsBlack(eta) && IsBlack(k);
    return ideal ? Color(1.0f) : FresnelConductor(cos_i, eta, k);
}

struct Conductor {
    static constexpr bool kDelta = true, kTransmissive = false;

    Color eta{0.0f}, k{0.0f};
    Color specular_reflectance{1.0f};

    // wo.z > 0.
    BSDFSample Sample(const Vec3& wo, float, float, float, TransportMode) const {
        BSDFSample bs;
        bs.wi = Vec3(-wo.x, -wo.y, wo.z);
        bs.delta = true;
        bs.pdfW = 1;
        bs.weight = specular_reflectance * ConductorFresnel(eta, k, wo.z);
        return bs;
    }
    float AlbedoBound() const {
        return std::min(1.0f, MaxComponent(specular_reflectance));
    }
};

}  // namespace lumenfarm
