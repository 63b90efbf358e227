// plastic: a diffuse base under a smooth dielectric coat (Mitsuba 3 plastic.cpp). The
// coat reflects F(wo) R_s in the mirror direction (a delta lobe); the rest enters,
// reflects diffusely off the base (with the coat's internal reflections) and leaves with
// 1 - F(wi). Not a delta model: a sample may be the coat's delta lobe, and Eval and Pdf
// describe the diffuse part only (core/bsdf.h, "Delta lobes").
//
// Parameters
//   diffuse_reflectance     RGB base albedo in [0, 1], default 0.5; may be a texture
//   specular_reflectance    RGB scale of the coat's reflection, in [0, 1], default 1
//   int_ior, ext_ior        the coat's interface, defaults 1.49 (polypropylene), 1.000277
//   nonlinear               false (default): base albedo R / (1 - Fdr); true:
//                           R / (1 - R Fdr), Fdr the coat's internal diffuse reflectance
// Reflection only (Material applies `twosided`). Derived by Prepare: the coat's sampling
// weight s_mean / (d_mean + s_mean) and Fdr(1 / eta).
#pragma once

#include <algorithm>

#include "core/bsdfs/common.h"

namespace lumenfarm {

// The base albedo after the coat's internal reflections: R / (1 - Fdr_int), or with
// `nonlinear` R / (1 - R Fdr_int) (Mitsuba's plastic documentation).
inline Color CoatedBase(const Color& R, float Fdr, bool nonlinear) {
    if (nonlinear) return R / (Color(1.0f) - R * Fdr);
    return R / (1 - Fdr);
}
// Probability of the coat's lobe given its reflected fraction at wo.
inline float CoatProbability(float coat, float specular_sampling_weight) {
    const float ps = coat * specular_sampling_weight;
    const float pd = (1 - coat) * (1 - specular_sampling_weight);
    return ps + pd > 0 ? ps / (ps + pd) : 0.0f;
}

struct Plastic {
    static constexpr bool kDelta = false, kTransmissive = false;

    Color diffuse_reflectance{0.5f};
    Color specular_reflectance{1.0f};
    float int_ior = 1.49f, ext_ior = 1.000277f;
    bool nonlinear = false;
    // Derived by Prepare.
    float specular_sampling_weight = 0.5f;
    float internal_reflectance = 0;  // Fdr(1 / eta)

    float Eta() const { return int_ior / ext_ior; }
    Color& TexturedReflectance() { return diffuse_reflectance; }
    void Prepare();
    // wo.z > 0 and wi.z > 0.
    Color Eval(const Vec3& wo, const Vec3& wi, TransportMode mode) const;
    float Pdf(const Vec3& wo, const Vec3& wi) const;
    // wo.z > 0.
    BSDFSample Sample(const Vec3& wo, float u_lobe, float u1, float u2,
                      TransportMode mode) const;
    float AlbedoBound() const {
        return AlbedoBoundOf(specular_reflectance, diffuse_reflectance);
    }
};

}  // namespace lumenfarm
