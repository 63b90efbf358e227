// phong: the modified Phong model (Mitsuba 0.6 phong.cpp; Lafortune and Willems 1994),
// f = d / pi + s (n + 2) / (2 pi) cos^n alpha, alpha the angle between wi and the mirror
// direction of wo: the energy-normalised lobe, whose cosine-weighted integral is at
// most 1.
//
// Parameters
//   diffuse_reflectance     RGB d in [0, 1], default 0.5; may be a texture
//   specular_reflectance    RGB s in [0, 1], default 0.2
//   exponent                n in [0, 1e5], default 30
// Reflection only (Material applies `twosided`). Derived by Prepare, as Mitsuba 0.6's
// configure(): energy_scale, a factor 0.99 / max(d + s) on both lobes where that maximum
// exceeds 1 (ensureEnergyConservation; for a textured d the loader puts the texture's
// maximum there first), and the lobe's sampling weight lum(s) / (lum(d) + lum(s)) (the
// luminance of the reflectances' averages). Sampling picks the lobe (n + 1) / (2 pi)
// cos^n alpha around the mirror direction with that weight, the cosine hemisphere
// otherwise.
#pragma once

#include <algorithm>

#include "core/bsdfs/common.h"

namespace lumenfarm {

struct Phong {
    static constexpr bool kDelta = false, kTransmissive = false;

    Color diffuse_reflectance{0.5f};
    Color specular_reflectance{0.2f};
    float exponent = 30;
    // Derived by Prepare.
    float energy_scale = 1;
    float specular_sampling_weight = 0.5f;

    Color& TexturedReflectance() { return diffuse_reflectance; }
    void Prepare();
    // wo.z > 0 and wi.z > 0.
    Color Eval(const Vec3& wo, const Vec3& wi, TransportMode mode) const;
    float Pdf(const Vec3& wo, const Vec3& wi) const;
    // wo.z > 0.
    BSDFSample Sample(const Vec3& wo, float u_lobe, float u1, float u2,
                      TransportMode mode) const;
    // The albedo is at most max(d + s) energy_scale (the lobe is normalised).
    float AlbedoBound() const {
        return std::min(1.0f, energy_scale * MaxComponent(diffuse_reflectance +
                                                          specular_reflectance));
    }
};

}  // namespace lumenfarm
