// Microfacet normal distributions for the rough models (rough conductor, rough
// dielectric, rough plastic), with Mitsuba 3's definitions (mitsuba/render/microfacet.h):
// isotropic Beckmann and GGX (Trowbridge-Reitz) with roughness alpha, and Smith's
// separable shadowing-masking G(wo, wi, m) = G1(wo, m) G1(wi, m) [Walter et al. 2007, eq.
// 23].
//
// Directions are in the local frame (+z = the macro normal); m is a microfacet normal on
// the +z side. The two distributions are sampled differently, each exactly:
// - GGX: the distribution of normals visible from w, D_w(m) = G1(w, m) max(0, w.m) D(m) /
//   cos w [Heitz 2018, "Sampling the GGX distribution of visible normals", eq. 1 and
//   listing 1]. Its pdf is closed-form because G1 is the exact GGX Smith term.
// - Beckmann: the full distribution D(m) cos(theta_m) [Walter et al. 2007, eq. 28].
// (Mitsuba
//   samples Beckmann's visible normals too; Mitsuba's Beckmann G1 is a rational fit, so a
//   visible-normal pdf built on it would not match its sampler exactly. The BSDF value is
//   the same either way; only the variance differs.)
#pragma once

#include <algorithm>
#include <cmath>

#include "core/math.h"

namespace lumenfarm {

enum class MicrofacetType { kBeckmann, kGGX };

struct MicrofacetDistribution {
    MicrofacetType type = MicrofacetType::kBeckmann;
    float alpha = 0.1f;

    // D(m), normalised so that integral D(m) cos(theta_m) dm = 1 [Walter (24)/(33)].
    // (Inline, as G1: the rough models' Eval and Pdf call them per direction pair.)
    float D(const Vec3& m) const {
        if (m.z <= 0) return 0;
        const float c2 = m.z * m.z, a2 = alpha * alpha;
        const float t2 = Tan2Theta(m);
        if (type == MicrofacetType::kBeckmann)  // exp(-tan^2 / a^2) / (pi a^2 cos^4)
            return std::exp(-t2 / a2) / (kPi * a2 * c2 * c2);
        const float s = 1 + t2 / a2;  // 1 / (pi a^2 cos^4 (1 + tan^2 / a^2)^2)
        return 1 / (kPi * a2 * c2 * c2 * s * s);
    }
    // Smith G1(v, m), zero when v sees the back of m [Walter (25)/(34)]. Beckmann uses
    // Mitsuba's (and Walter's eq. 27) rational approximation of the exact erf form.
    float G1(const Vec3& v, const Vec3& m) const {
        if (Dot(v, m) * v.z <= 0) return 0;
        return G1Value(v);
    }
    // G1(v, m) where v sees the front of m: a function of v alone (so a fixed direction's
    // is computed once for many m, as RoughPlastic::AtWo does).
    float G1Value(const Vec3& v) const {
        const float t2 = Tan2Theta(v);
        if (t2 == 0) return 1;
        if (type == MicrofacetType::kBeckmann) {
            const float a = 1 / (alpha * std::sqrt(t2));
            if (a >= 1.6f) return 1;
            return (3.535f * a + 2.181f * a * a) / (1 + 2.276f * a + 2.577f * a * a);
        }
        return 2 / (1 + std::sqrt(1 + alpha * alpha * t2));
    }
    float G(const Vec3& wo, const Vec3& wi, const Vec3& m) const {
        return G1(wo, m) * G1(wi, m);
    }
    // A microfacet normal for the direction w (w.z > 0), and its density (per solid angle
    // of m) under this sampler.
    Vec3 Sample(const Vec3& w, float u1, float u2) const;
    float Pdf(const Vec3& w, const Vec3& m) const;

  private:
    static float Tan2Theta(const Vec3& v) {
        const float c2 = v.z * v.z;
        return std::max(0.0f, 1 - c2) / c2;
    }
};

// The "visibility ratio" of a sampled microfacet normal m for the fixed direction wo:
// G(wo, wi, m) |wo.m| D(m) / (|cos wo| pdf(m)). Times the Fresnel factor it is the sample
// weight of a reflection (and of a refraction, up to the radiance scale), since the
// Jacobians of eq. 14 / 17 cancel between f and the pdf [Walter (38)-(41)].
inline float VisibleRatio(const MicrofacetDistribution& d, const Vec3& wo, const Vec3& wi,
                          const Vec3& m, float pdf_m) {
    return d.G(wo, wi, m) * std::fabs(Dot(wo, m)) * d.D(m) / (std::fabs(wo.z) * pdf_m);
}

}  // namespace lumenfarm
