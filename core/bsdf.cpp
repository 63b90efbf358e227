// The public BSDF functions of core/bsdf.h: the two adapters (sidedness, then the opacity
// mask) applied once around whichever model a Material holds, dispatched by std::visit
// (the code itself is in core/bsdf_inline.h, which hot loops may inline).
//
// Each model (core/bsdfs/) follows its Mitsuba definition with Mitsuba's roles renamed to
// ours: Mitsuba's si.wi is our `wo` (the fixed direction), its `wo` our `wi` (the
// generated one), and Mitsuba's eval (which includes |cos wi|) is our f |cos wi|. The
// microfacet models use the generalised half vector of Walter et al. 2007 ("Microfacet
// models for refraction through rough surfaces", eqs. 13 and 16), the reflection and
// refraction Jacobians |dm/dwi| (eqs. 14 and 17) and their BSDFs (eqs. 20 and 21).
// Sampling a mixture (plastic, roughplastic, phong) picks a lobe with probabilities
// Mitsuba computes from the Fresnel reflectance at `wo` and the model's
// specular_sampling_weight; the pdfs returned include that choice.
#include "core/bsdf.h"

#include <algorithm>

#include "core/bsdf_inline.h"

namespace lumenfarm {

namespace {

// ContinuationProbability from the parameters. A masked material survives always: its
// null lobe passes with weight one, and a value that followed the per-hit opacity would
// differ between a material and its per-hit copies (VCM compares the two when merging).
// Elsewhere: the largest weight the model's parameters allow.
float ContinuationOf(const Material& m) {
    if (m.IsMasked()) return 1.0f;
    return std::visit([](const auto& model) { return model.AlbedoBound(); }, m.model);
}

}  // namespace

void PrepareMaterial(Material& m) {
    std::visit(
        [](auto& model) {
            if constexpr (requires { model.Prepare(); }) model.Prepare();
        },
        m.model);
    m.continuation = ContinuationOf(m);
    m.prepared = true;
}

// The public entry points: core/bsdf_inline.h's code, out of line.

Color EvalBSDF(const Material& m, const Vec3& wo, const Vec3& wi, TransportMode mode) {
    return bsdf_inline::EvalBSDF(m, wo, wi, mode);
}

Color EvalBSDF(const Material& m, const Vec3& wo, const Vec3& wi, float& pdf_dir,
               float& pdf_rev, TransportMode mode) {
    return bsdf_inline::EvalBSDF(m, wo, wi, pdf_dir, pdf_rev, mode);
}

float ContinuationProbability(const Material& m) {
    return m.prepared ? m.continuation : ContinuationOf(m);
}

float PdfBSDF(const Material& m, const Vec3& wo, const Vec3& wi) {
    return bsdf_inline::PdfBSDF(m, wo, wi);
}

BSDFSample SampleBSDF(const Material& m, const Vec3& wo, float u_lobe, float u1, float u2,
                      TransportMode mode) {
    return bsdf_inline::SampleBSDF(m, wo, u_lobe, u1, u2, mode);
}

BSDFAtWo::BSDFAtWo(const Material& m, const Vec3& wo, TransportMode mode)
    : m_(&m), wo_(wo), mode_(mode) {
    if (!m.Is<RoughPlastic>()) return;  // the generic path: EvalBSDF itself
    // The sidedness adapter's decision at wo (bsdf_inline::ToModelSide).
    Vec3 w = wo;
    if (w.z < 0) {
        if (!m.twosided) {
            kind_ = Kind::kBlack;
            return;
        }
        w.z = -w.z;
        flip_ = true;
    }
    if (!(w.z > 0)) {
        kind_ = Kind::kBlack;
        return;
    }
    kind_ = Kind::kRoughPlastic;
    rough_plastic_ = std::get_if<RoughPlastic>(&m.model)->FixWo(w);
}

}  // namespace lumenfarm
