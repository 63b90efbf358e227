// roughdiffuse: the complete Oren-Nayar model of a rough diffuse surface (Mitsuba 0.6
// roughdiffuse.cpp with useFastApprox = false; Oren and Nayar 1994, eqs. 30 and 38).
//
// Parameters
//   reflectance   RGB albedo rho in [0, 1], default 0.5; may be a texture
//   alpha         RMS roughness in [0, 1], default 0.2 (Oren-Nayar's sigma =
//                 alpha / sqrt 2)
// Reflection only (Material applies `twosided`); sampled by the cosine hemisphere. With
// white rho the interreflection term lets it reflect up to about 2% more than it receives
// at grazing incidence (as in Mitsuba).
#pragma once

#include <algorithm>

#include "core/bsdfs/common.h"

namespace lumenfarm {

struct RoughDiffuse {
    static constexpr bool kDelta = false, kTransmissive = false;

    Color reflectance{0.5f};
    float alpha = 0.2f;

    Color& TexturedReflectance() { return reflectance; }
    // wo.z > 0 and wi.z > 0.
    Color Eval(const Vec3& wo, const Vec3& wi, TransportMode mode) const;
    float Pdf(const Vec3&, const Vec3& wi) const { return wi.z * kInvPi; }
    // wo.z > 0.
    BSDFSample Sample(const Vec3& wo, float u_lobe, float u1, float u2,
                      TransportMode mode) const;
    float AlbedoBound() const { return std::min(1.0f, MaxComponent(reflectance)); }
};

}  // namespace lumenfarm
