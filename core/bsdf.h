// The scattering models the scenes use, as one closed set (STYLE.md rule 3): a Material
// is one model's parameters (a std::variant of one struct per model, each in its own
// header under core/bsdfs/ with Mitsuba's definition and parameter names documented at
// its top) and the two adapters applied once around whichever model it holds:
// two-sidedness (Mitsuba's `twosided`) and an opacity mask (Mitsuba 3's `mask`, below).
//   diffuse, roughdiffuse        Lambert (Mitsuba 3); Oren-Nayar (Mitsuba 0.6)
//   conductor, roughconductor    smooth and microfacet conductors, Mitsuba 3
//   dielectric, roughdielectric  smooth and microfacet glass, Mitsuba 3
//   thindielectric               both interfaces of a thin slab, Mitsuba 3
//   plastic, roughplastic        a diffuse base under a dielectric coat, Mitsuba 3
//   phong                        modified Phong, Mitsuba 0.6 (Lafortune 1994)
// The microfacet models use core/microfacet.h.
//
// A model struct M provides (the functions below call nothing else):
//   M::kDelta         Eval and Pdf are zero everywhere and every sample is delta; such a
//                     model defines Sample only.
//   M::kTransmissive  it responds on both sides and takes directions as they come; if
//                     not (a reflection-only model) it sees the front only: Eval and Pdf
//                     are called with wo.z > 0 and wi.z > 0, Sample with wo.z > 0, and
//                     the sidedness adapter maps the back side onto the front or makes
//                     it black.
//   Eval(wo, wi, mode), Pdf(wo, wi), Sample(wo, u_lobe, u1, u2, mode): the model itself.
//   AlbedoBound()     the largest albedo its parameters allow, at most 1 (for Russian
//                     roulette).
//   Prepare()         optional: computes its derived quantities from its parameters.
//   TexturedReflectance()  optional: the colour parameter a reflectance texture gives.
// Directions are in the local frame of the geometric normal (front side = +z); `wo`
// points away from the surface towards where the path came from (the fixed direction),
// `wi` towards where it goes next (the generated one).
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
// Opacity (Mitsuba 3's mask.cpp). With opacity o < 1, SampleBSDF takes a delta "null"
// lobe with probability 1 - o: wi = -wo (the ray goes on unchanged), weight 1, pdfW = 1 -
// o, delta = true; otherwise the material's own model samples, its pdfW (a density, or a
// lobe probability for a delta lobe) times o and its weight unchanged (o f |cos| / (o
// pdf)). Eval, Pdf, pdf_dir and pdf_rev are the model's times o. So a masked non-delta
// material is mixed like plastic (not IsDelta(); its null samples are delta samples), a
// masked delta material stays delta, and o = 0 makes every material delta (nothing but
// the null lobe). The null lobe passes from both sides, so a masked material counts as
// transmissive (it is never dead from the back, even when one-sided: there only the null
// lobe acts).
//
// TransportMode matters only for refraction (dielectric, roughdielectric), where radiance
// is scaled by (eta_i / eta_t)^2 and importance is not (Veach section 5.2): EvalBSDF of a
// light-path (importance) vertex must pass kImportance. Then f_importance(wo, wi) =
// f_radiance(wi, wo) (the adjoint, Veach eq. 5.21), and the radiance BSDF obeys the
// generalised reciprocity f(wo, wi) / eta_wo^2 = f(wi, wo) / eta_wi^2 (Veach eq. 5.14).
//
// Sidedness: `twosided` (Mitsuba's twosided adapter) applies to the reflection-only
// models (a two-sided one mirrors the back side onto the front); a one-sided surface is
// black seen from the back. The transmissive models (dielectric, roughdielectric,
// thindielectric) always respond on both sides, whatever `twosided` says, so a surface
// responds from the front only exactly when !twosided && !IsTransmissive()
// (IsTransmissive() is also true for a masked material, whose null lobe acts on both
// sides).
//
// Textures. A material's scene parameters are constants; where a texture gives a
// parameter (opacity_texture, reflectance_texture: the model's TexturedReflectance()),
// the integrator looks it up at the hit and puts the value into a per-hit copy of the
// Material before calling the functions below. The copy keeps everything else, derived
// fields and texture indices included: PrepareMaterial is not run on it, so lobe-sampling
// weights and ContinuationProbability stay functions of the material, not of the hit.
#pragma once

#include <cstdint>
#include <variant>

#include "core/bsdfs/common.h"
#include "core/bsdfs/conductor.h"
#include "core/bsdfs/dielectric.h"
#include "core/bsdfs/diffuse.h"
#include "core/bsdfs/phong.h"
#include "core/bsdfs/plastic.h"
#include "core/bsdfs/roughconductor.h"
#include "core/bsdfs/roughdielectric.h"
#include "core/bsdfs/roughdiffuse.h"
#include "core/bsdfs/roughplastic.h"
#include "core/bsdfs/thindielectric.h"
#include "core/math.h"

namespace lumenfarm {

// One alternative per model; the first (diffuse, reflectance 0.5) is the default.
using BSDFModel =
    std::variant<Diffuse, Conductor, Dielectric, RoughConductor, RoughDielectric,
                 ThinDielectric, Plastic, RoughPlastic, RoughDiffuse, Phong>;

// The models' static properties by the variant's index: a table lookup rather than a
// std::visit (which libstdc++ runs through a table of function pointers, once per hit).
template <class Variant>
struct ModelTraits;
template <class... M>
struct ModelTraits<std::variant<M...>> {
    static constexpr bool kDelta[] = {M::kDelta...};
    static constexpr bool kTransmissive[] = {M::kTransmissive...};
};

struct Material {
    BSDFModel model;
    // Mitsuba's twosided adapter (reflection-only models; see "Sidedness" above).
    bool twosided = false;
    // Opacity mask (Mitsuba 3's `mask`), any model: the probability that a ray interacts
    // with the surface rather than passing straight through. In [0, 1]; 1 (no mask) by
    // default.
    float opacity = 1;
    // Textures (indices into the scene's textures; -1: none). The integrator substitutes
    // a texture's value at the hit into a per-hit copy of this Material (`opacity`, and
    // the model's TexturedReflectance()) before calling the BSDF functions; they only
    // read the scalar fields. See "Textures" above.
    int opacity_texture = -1;
    int reflectance_texture = -1;
    // ContinuationProbability's value, fixed by PrepareMaterial so that per-hit copies
    // (whose texture values differ) share their material's. A textured reflectance takes
    // it from the value in the field when PrepareMaterial runs: the loader puts the
    // texture's maximum there.
    float continuation = 1;
    bool prepared = false;

    template <class M>
    bool Is() const {
        return std::holds_alternative<M>(model);
    }
    // An opacity below one somewhere (a constant, or a texture that may give one).
    bool IsMasked() const { return opacity < 1 || opacity_texture >= 0; }
    // Eval and Pdf are zero everywhere and every sample is delta.
    bool IsDelta() const {
        return ModelTraits<BSDFModel>::kDelta[model.index()] || opacity <= 0;
    }
    // Transmits (refraction, a thin slab, or a mask's null lobe), and so responds on both
    // sides whatever `twosided` says.
    bool IsTransmissive() const {
        return ModelTraits<BSDFModel>::kTransmissive[model.index()] || IsMasked();
    }
    // The colour parameter a reflectance texture gives (diffuse and roughdiffuse
    // `reflectance`; plastic, roughplastic and phong `diffuse_reflectance`), or null for
    // a model that takes none.
    Color* TexturedReflectance() {
        return std::visit(
            [](auto& mo) -> Color* {
                if constexpr (requires { mo.TexturedReflectance(); })
                    return &mo.TexturedReflectance();
                else
                    return nullptr;
            },
            model);
    }
};

// Computes a material's derived quantities (call once after setting its parameters; the
// scene loader does). Required for plastic, roughplastic and phong; harmless for the
// others.
void PrepareMaterial(Material& m);

Color EvalBSDF(const Material& m, const Vec3& wo, const Vec3& wi,
               TransportMode mode = TransportMode::kRadiance);
// EvalBSDF with the pdfs bidirectional MIS needs: `pdf_dir` of sampling wi given wo, and
// `pdf_rev` of sampling wo given wi (solid angle): PdfBSDF(wo, wi) and PdfBSDF(wi, wo).
Color EvalBSDF(const Material& m, const Vec3& wo, const Vec3& wi, float& pdf_dir,
               float& pdf_rev, TransportMode mode = TransportMode::kRadiance);
// Russian roulette survival probability of bidirectional paths at a vertex of this
// material. It depends on the material only, so it is the same in both directions along a
// path and the MIS pdfs stay exact: for a prepared material it is the value
// PrepareMaterial fixed (Material::continuation), so a per-hit copy with texture values
// substituted gets its material's. In (0, 1] wherever a sample can carry weight (0 only
// for a material that scatters nothing): the model's AlbedoBound(), and 1 for a masked
// material (IsMasked(): the null lobe's weight is exactly one, so roulette there would
// only add variance, and the value must not follow a per-hit opacity).
float ContinuationProbability(const Material& m);
float PdfBSDF(const Material& m, const Vec3& wo, const Vec3& wi);
BSDFSample SampleBSDF(const Material& m, const Vec3& wo, float u_lobe, float u1, float u2,
                      TransportMode mode);

// A material's BSDF at one fixed direction wo, for evaluating many directions wi at it
// (merging's photons at one camera vertex): Eval(wi, pdf_dir, pdf_rev) gives exactly the
// bits of EvalBSDF(m, wo, wi, pdf_dir, pdf_rev, mode), with what depends on wo alone (the
// side, and for roughplastic its coat's terms at wo: RoughPlastic::AtWo) computed once by
// the constructor. Eval is inline (core/bsdf_inline.h). Keeps a pointer to m.
class BSDFAtWo {
  public:
    BSDFAtWo(const Material& m, const Vec3& wo, TransportMode mode);
    inline Color Eval(const Vec3& wi, float& pdf_dir, float& pdf_rev) const;

  private:
    enum class Kind : uint8_t { kGeneric, kBlack, kRoughPlastic };
    const Material* m_;
    Vec3 wo_;
    TransportMode mode_;
    Kind kind_ = Kind::kGeneric;
    bool flip_ = false;  // wo on the back of a two-sided model: both mirrored
    RoughPlastic::AtWo rough_plastic_{};
};

}  // namespace lumenfarm
