// roughplastic: a diffuse base under a rough dielectric coat (Mitsuba 3
// roughplastic.cpp): a glossy microfacet coat [Walter eq. 20] over the base seen through
// the rough coat's transmittance in both directions. Sampling picks the coat's microfacet
// lobe or the cosine hemisphere; the pdf is the mixture's.
//
// Parameters
//   distribution, alpha     the coat's, as for roughconductor (beckmann, 0.1)
//   diffuse_reflectance     RGB base albedo in [0, 1], default 0.5; may be a texture
//   specular_reflectance    RGB scale of the coat's reflection, in [0, 1], default 1
//   int_ior, ext_ior        the coat's interface, defaults 1.49 (polypropylene), 1.000277
//   nonlinear               as for plastic
// Reflection only (Material applies `twosided`). Derived by Prepare, as Mitsuba 3.9: the
// coat's sampling weight s_mean / (d_mean + s_mean), its transmittance t(mu) tabulated at
// kRoughTransmittanceRes angles, and its internal reflectance 2 mean(R(mu, 1 / eta) mu).
#pragma once

#include <algorithm>
#include <array>

#include "core/bsdfs/common.h"
#include "core/microfacet.h"

namespace lumenfarm {

// Rough plastic's tabulated coat transmittance, as Mitsuba 3
// (MTS_ROUGH_TRANSMITTANCE_RES).
constexpr int kRoughTransmittanceRes = 64;

struct RoughPlastic {
    static constexpr bool kDelta = false, kTransmissive = false;

    MicrofacetDistribution distribution;
    Color diffuse_reflectance{0.5f};
    Color specular_reflectance{1.0f};
    float int_ior = 1.49f, ext_ior = 1.000277f;
    bool nonlinear = false;
    // Derived by Prepare.
    float specular_sampling_weight = 0.5f;
    float internal_reflectance = 0;
    std::array<float, kRoughTransmittanceRes> external_transmittance{};

    float Eta() const { return int_ior / ext_ior; }
    Color& TexturedReflectance() { return diffuse_reflectance; }
    void Prepare();
    // wo.z > 0 and wi.z > 0.
    Color Eval(const Vec3& wo, const Vec3& wi, TransportMode mode) const;
    float Pdf(const Vec3& wo, const Vec3& wi) const;
    // wo.z > 0.
    BSDFSample Sample(const Vec3& wo, float u_lobe, float u1, float u2,
                      TransportMode mode) const;
    // The parts of Eval and Pdf that depend on wo alone, for evaluating many wi at one
    // wo (merging's photons at a camera vertex): EvalPdfs gives exactly the bits of
    // Eval(wo, wi), Pdf(wo, wi) and Pdf(wi, wo), with one half vector, one D and one
    // transmittance lookup per direction instead of three and four.
    struct AtWo {
        Vec3 wo;
        float four_cos_o;  // 4 wo.z
        float p_coat;      // the coat's sampling probability at wo
        float base_scale;  // 1 / (pi eta^2) t(wo.z)
        float g1_o;        // G1(wo, m) for m facing wo
        Color base;        // the coated base's albedo term
    };
    AtWo FixWo(const Vec3& wo) const;  // wo.z > 0
    // wo.z > 0 and wi.z > 0 (as Eval).
    Color EvalPdfs(const AtWo& a, const Vec3& wi, float& pdf_dir, float& pdf_rev) const;
    float AlbedoBound() const {
        return AlbedoBoundOf(specular_reflectance, diffuse_reflectance);
    }

  private:
    // Mitsuba 3's lerp_gather over the transmittance table, at cos theta in [0, 1].
    float CoatTransmittance(float cos_theta) const;
};

}  // namespace lumenfarm
