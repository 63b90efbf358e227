// The scattering models the scenes use, as one closed set (STYLE.md rule 3): diffuse, smooth
// conductor and smooth dielectric. Directions are in the local frame of the geometric normal
// (front side = +z); `wo` points away from the surface towards where the path came from,
// `wi` towards where it goes next.
//
// Conventions (Veach's thesis, ch. 5): Eval returns the BSDF value f(wo, wi) without the
// cosine; Sample returns weight = f |cos wi| / pdfW, so the path throughput update is
// beta *= weight. Smooth lobes are deltas: Eval and Pdf return 0 for them and Sample marks
// them `delta`, with pdfW standing for the discrete probability of the chosen lobe.
// TransportMode matters only for refraction, where radiance is scaled by (eta_i / eta_t)^2
// and importance is not (Veach section 5.2).
#pragma once

#include <cmath>

#include "core/math.h"

namespace lumenfarm {

enum class TransportMode { kRadiance, kImportance };

struct Material {
    enum class Type { kDiffuse, kConductor, kDielectric };
    Type type = Type::kDiffuse;
    bool twosided = false;
    Color reflectance{0.5f};            // diffuse albedo
    Color eta{0.0f}, k{0.0f};           // conductor complex IOR (both zero: ideal mirror)
    Color specular_reflectance{1.0f};   // conductor scale
    float int_ior = 1.5046f, ext_ior = 1.000277f;  // dielectric
    bool IsDelta() const { return type != Type::kDiffuse; }
};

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

Color EvalBSDF(const Material& m, const Vec3& wo, const Vec3& wi);
// EvalBSDF with the pdfs bidirectional MIS needs: `pdf_dir` of sampling wi given wo, and
// `pdf_rev` of sampling wo given wi (solid angle).
Color EvalBSDF(const Material& m, const Vec3& wo, const Vec3& wi, float& pdf_dir,
               float& pdf_rev);
// Russian roulette survival probability of bidirectional paths at a vertex of this material.
// It depends on the material only, so it is the same in both directions along a path and
// the MIS pdfs stay exact.
float ContinuationProbability(const Material& m);
float PdfBSDF(const Material& m, const Vec3& wo, const Vec3& wi);
BSDFSample SampleBSDF(const Material& m, const Vec3& wo, float u_lobe, float u1, float u2,
                      TransportMode mode);

// Cosine-weighted hemisphere direction (+z), pdf cos / pi.
Vec3 SampleCosineHemisphere(float u1, float u2);
// Uniform sphere direction, pdf 1 / (4 pi).
Vec3 SampleUniformSphere(float u1, float u2);

}  // namespace lumenfarm
