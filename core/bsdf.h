// The scattering models the scenes use, as one closed set (STYLE.md rule 3), each with
// Mitsuba's definition and parameter names:
//   diffuse, conductor, dielectric          smooth models of the foundation
//   roughconductor, roughdielectric         microfacet models (core/microfacet.h), Mitsuba 3
//   thindielectric                          both interfaces of a thin slab, Mitsuba 3
//   plastic, roughplastic                   a diffuse base under a dielectric coat, Mitsuba 3
//   roughdiffuse                            Oren-Nayar, Mitsuba 0.6 (useFastApprox = false)
//   phong                                   modified Phong, Mitsuba 0.6 (Lafortune 1994)
// and, on any of them, an opacity mask (Mitsuba 3's `mask` adapter, below).
// Directions are in the local frame of the geometric normal (front side = +z); `wo` points
// away from the surface towards where the path came from (the fixed direction), `wi`
// towards where it goes next (the generated one).
//
// Conventions (Veach's thesis, ch. 5): Eval returns the BSDF value f(wo, wi) without the
// cosine; Sample returns weight = f |cos wi| / pdf, so the path throughput update is
// beta *= weight.
//
// Delta lobes. conductor, dielectric and thindielectric are delta materials (IsDelta()):
// Eval and Pdf return 0 and every Sample is marked `delta`, with pdfW standing for the
// discrete probability of the chosen lobe. plastic mixes a delta coat reflection with a
// diffuse lobe: it is NOT a delta material. Its Sample may return a delta sample
// (delta = true, pdfW = the probability of choosing the coat, weight = F R_s / pdfW), and
// its Eval/Pdf describe only the non-delta (diffuse) part, with pdfs that include the
// probability of choosing that lobe. So next-event estimation and connections at such a
// vertex see only the diffuse part, and a delta sample must be treated as specular
// (no MIS against next-event estimation). For every delta sample the reverse lobe
// probability equals pdfW (mirror and straight-through directions keep |cos|).
//
// Opacity (Mitsuba 3's mask.cpp). With opacity o < 1, SampleBSDF takes a delta "null" lobe
// with probability 1 - o: wi = -wo (the ray goes on unchanged), weight 1, pdfW = 1 - o,
// delta = true; otherwise the material's own model samples, its pdfW (a density, or a lobe
// probability for a delta lobe) times o and its weight unchanged (o f |cos| / (o pdf)).
// Eval, Pdf, pdf_dir and pdf_rev are the model's times o. So a masked non-delta material is
// mixed like plastic (not IsDelta(); its null samples are delta samples), a masked delta
// material stays delta, and o = 0 makes every material delta (nothing but the null lobe).
// The null lobe passes from both sides, so a masked material counts as transmissive (it is
// never dead from the back, even when one-sided: there only the null lobe acts).
//
// TransportMode matters only for refraction (dielectric, roughdielectric), where radiance
// is scaled by (eta_i / eta_t)^2 and importance is not (Veach section 5.2): EvalBSDF of a
// light-path (importance) vertex must pass kImportance. Then f_importance(wo, wi) =
// f_radiance(wi, wo) (the adjoint, Veach eq. 5.21), and the radiance BSDF obeys the
// generalised reciprocity f(wo, wi) / eta_wo^2 = f(wi, wo) / eta_wi^2 (Veach eq. 5.14).
//
// Sidedness: `twosided` (Mitsuba's twosided adapter) applies to the reflection-only models;
// a one-sided surface is black seen from the back. The transmissive models (dielectric,
// roughdielectric, thindielectric) always respond on both sides; PrepareMaterial sets
// `twosided` for the new ones so that "front-only" is exactly !twosided && !transmissive
// (IsTransmissive() is also true for a masked material, whose null lobe acts on both sides).
//
// Textures. A material's scene parameters are constants; where a texture gives a parameter
// (opacity_texture, reflectance_texture), the integrator looks it up at the hit and puts the
// value into a per-hit copy of the Material before calling the functions below. The copy
// keeps everything else, derived fields and texture indices included: PrepareMaterial is
// not run on it, so lobe-sampling weights and ContinuationProbability stay functions of the
// material, not of the hit.
#pragma once

#include <array>
#include <cmath>

#include "core/math.h"
#include "core/microfacet.h"

namespace lumenfarm {

enum class TransportMode { kRadiance, kImportance };

// Rough plastic's tabulated coat transmittance, as Mitsuba 3 (MTS_ROUGH_TRANSMITTANCE_RES).
constexpr int kRoughTransmittanceRes = 64;

struct Material {
    enum class Type {
        kDiffuse, kConductor, kDielectric,
        kRoughConductor, kRoughDielectric, kThinDielectric,
        kPlastic, kRoughPlastic, kRoughDiffuse, kPhong
    };
    Type type = Type::kDiffuse;
    bool twosided = false;
    Color reflectance{0.5f};            // diffuse and roughdiffuse albedo
    Color eta{0.0f}, k{0.0f};           // conductor complex IOR (both zero: ideal mirror)
    // Scale of every specular/glossy reflection lobe. Default 1; phong's is 0.2 (Mitsuba
    // 0.6), which the scene loader sets.
    Color specular_reflectance{1.0f};
    Color specular_transmittance{1.0f}; // dielectric, roughdielectric, thindielectric
    Color diffuse_reflectance{0.5f};    // plastic, roughplastic base; phong's diffuse lobe
    float int_ior = 1.5046f, ext_ior = 1.000277f;  // dielectric interfaces (eta = int / ext)
    MicrofacetDistribution distribution;           // rough models: type and alpha
    float alpha = 0.2f;                 // roughdiffuse (Mitsuba 0.6 default 0.2)
    bool nonlinear = false;             // plastic, roughplastic (Mitsuba's `nonlinear`)
    float exponent = 30;                // phong's lobe exponent n (Mitsuba 0.6 default 30)
    // Opacity mask (Mitsuba 3's `mask`), any type: the probability that a ray interacts with
    // the surface rather than passing straight through. In [0, 1]; 1 (no mask) by default.
    float opacity = 1;
    // Textures (indices into the scene's textures; -1: none). The integrator substitutes a
    // texture's value at the hit into a per-hit copy of this Material (`opacity`, and
    // `reflectance` or `diffuse_reflectance`, whichever the type uses) before calling the
    // BSDF functions; they only read the scalar fields. See "Textures" above.
    int opacity_texture = -1;
    int reflectance_texture = -1;

    // Derived by PrepareMaterial (plastic, roughplastic, phong).
    // Probability of sampling the specular lobe: plastic, roughplastic s_mean / (d_mean +
    // s_mean) (Mitsuba 3); phong lum(s) / (lum(d) + lum(s)) (Mitsuba 0.6, luminance of the
    // reflectances' averages).
    float specular_sampling_weight = 0.5f;
    float internal_reflectance = 0;         // plastic: Fdr(1 / eta); roughplastic: tabulated
    std::array<float, kRoughTransmittanceRes> external_transmittance{};  // roughplastic
    // phong: Mitsuba 0.6's ensureEnergyConservation, a factor on both lobes of 0.99 / m
    // where m = max over channels of (diffuse + specular) exceeds 1 (else 1). For textured
    // reflectances m uses the texture's maximum (the loader's job, as Mitsuba's getMaximum).
    float energy_scale = 1;
    // ContinuationProbability's value, fixed here so that per-hit copies (whose texture
    // values differ) share their material's. A textured reflectance takes it from the value
    // in the field when PrepareMaterial runs: the loader puts the texture's maximum there.
    float continuation = 1;
    bool prepared = false;

    // An opacity below one somewhere (a constant, or a texture that may give one).
    bool IsMasked() const { return opacity < 1 || opacity_texture >= 0; }
    // Eval and Pdf are zero everywhere and every sample is delta.
    bool IsDelta() const {
        return type == Type::kConductor || type == Type::kDielectric ||
               type == Type::kThinDielectric || opacity <= 0;
    }
    // Transmits (refraction, a thin slab, or a mask's null lobe), and so responds on both
    // sides whatever `twosided` says.
    bool IsTransmissive() const {
        return type == Type::kDielectric || type == Type::kRoughDielectric ||
               type == Type::kThinDielectric || IsMasked();
    }
};

// Computes a material's derived quantities (call once after setting its parameters; the
// scene loader does). Required for plastic and roughplastic; harmless for the others.
void PrepareMaterial(Material& m);

struct BSDFSample {
    Vec3 wi;
    Color weight;     // f |cos| / pdf
    float pdfW = 0;   // solid-angle pdf, or the lobe probability for a delta lobe
    bool delta = false;
    bool valid() const { return pdfW > 0; }
};

// Unpolarised Fresnel reflectance of a dielectric interface. cos_i is the cosine on the side
// of the incident direction (positive = from the exterior); eta = int_ior / ext_ior.
// Returns the reflectance and sets cos_t (its sign opposite to cos_i's) and the relative eta
// seen from the incident side.
float FresnelDielectric(float cos_i, float eta, float& cos_t, float& eta_it);
// Fresnel reflectance of a conductor with complex IOR eta + i k, per channel.
Color FresnelConductor(float cos_i, const Color& eta, const Color& k);
// Mitsuba's fit of the hemispherical-average Fresnel reflectance Fdr(eta) of a dielectric
// interface with relative IOR eta (fresnel_diffuse_reflectance; d'Eon & Irving 2011).
float FresnelDiffuseReflectance(float eta);

Color EvalBSDF(const Material& m, const Vec3& wo, const Vec3& wi,
               TransportMode mode = TransportMode::kRadiance);
// EvalBSDF with the pdfs bidirectional MIS needs: `pdf_dir` of sampling wi given wo, and
// `pdf_rev` of sampling wo given wi (solid angle): PdfBSDF(wo, wi) and PdfBSDF(wi, wo).
Color EvalBSDF(const Material& m, const Vec3& wo, const Vec3& wi, float& pdf_dir,
               float& pdf_rev, TransportMode mode = TransportMode::kRadiance);
// Russian roulette survival probability of bidirectional paths at a vertex of this material.
// It depends on the material only, so it is the same in both directions along a path and
// the MIS pdfs stay exact: for a prepared material it is the value PrepareMaterial fixed
// (Material::continuation), so a per-hit copy with texture values substituted gets its
// material's. In (0, 1] wherever a sample can carry weight (0 only for a material that
// scatters nothing): the largest albedo the parameters allow, and 1 for a masked material
// (IsMasked(): the null lobe's weight is exactly one, so roulette there would only add
// variance, and the value must not follow a per-hit opacity).
float ContinuationProbability(const Material& m);
float PdfBSDF(const Material& m, const Vec3& wo, const Vec3& wi);
BSDFSample SampleBSDF(const Material& m, const Vec3& wo, float u_lobe, float u1, float u2,
                      TransportMode mode);

// Cosine-weighted hemisphere direction (+z), pdf cos / pi.
Vec3 SampleCosineHemisphere(float u1, float u2);
// Uniform sphere direction, pdf 1 / (4 pi).
Vec3 SampleUniformSphere(float u1, float u2);

}  // namespace lumenfarm
