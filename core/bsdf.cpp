// The public BSDF functions of core/bsdf.h: the two adapters (sidedness, then the opacity
// mask) applied once around whichever model a Material holds, dispatched by std::visit.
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

namespace lumenfarm {

namespace {

// ---- Sidedness (Mitsuba's twosided adapter) around one model. ---------------------
// A reflection-only model sees the front (+z) only: a two-sided surface mirrors the back
// side onto the front, a one-sided one is black from the back, and both directions must
// be above the surface. Transmissive models take both sides as they are.

template <class M>
bool ToModelSide(bool twosided, Vec3& wo, Vec3& wi) {
    if constexpr (M::kTransmissive) {
        return true;
    } else {
        if (wo.z < 0) {
            if (!twosided) return false;
            wo.z = -wo.z;
            wi.z = -wi.z;
        }
        return wo.z > 0 && wi.z > 0;
    }
}

template <class M>
Color SidedEval(const M& model, bool twosided, Vec3 wo, Vec3 wi, TransportMode mode) {
    if constexpr (M::kDelta) {
        return Color(0.0f);
    } else {
        if (!ToModelSide<M>(twosided, wo, wi)) return Color(0.0f);
        return model.Eval(wo, wi, mode);
    }
}

template <class M>
Color SidedEval(const M& model, bool twosided, Vec3 wo, Vec3 wi, float& pdf_dir,
                float& pdf_rev, TransportMode mode) {
    pdf_dir = pdf_rev = 0;
    if constexpr (M::kDelta) {
        return Color(0.0f);
    } else {
        if (!ToModelSide<M>(twosided, wo, wi)) return Color(0.0f);
        pdf_dir = model.Pdf(wo, wi);
        pdf_rev = model.Pdf(wi, wo);
        return model.Eval(wo, wi, mode);
    }
}

template <class M>
float SidedPdf(const M& model, bool twosided, Vec3 wo, Vec3 wi) {
    if constexpr (M::kDelta) {
        return 0;
    } else {
        if (!ToModelSide<M>(twosided, wo, wi)) return 0;
        return model.Pdf(wo, wi);
    }
}

template <class M>
BSDFSample SidedSample(const M& model, bool twosided, const Vec3& wo, float u_lobe,
                       float u1, float u2, TransportMode mode) {
    if constexpr (M::kTransmissive) {
        return model.Sample(wo, u_lobe, u1, u2, mode);
    } else {
        if (wo.z == 0 || (wo.z < 0 && !twosided)) return BSDFSample{};
        const bool back = wo.z < 0;
        BSDFSample bs =
            model.Sample(back ? Vec3(wo.x, wo.y, -wo.z) : wo, u_lobe, u1, u2, mode);
        if (back) bs.wi.z = -bs.wi.z;
        return bs;
    }
}

// The sided model of a material, without its mask.
Color ModelEval(const Material& m, const Vec3& wo, const Vec3& wi, TransportMode mode) {
    return std::visit(
        [&](const auto& model) { return SidedEval(model, m.twosided, wo, wi, mode); },
        m.model);
}

Color ModelEval(const Material& m, const Vec3& wo, const Vec3& wi, float& pdf_dir,
                float& pdf_rev, TransportMode mode) {
    return std::visit(
        [&](const auto& model) {
            return SidedEval(model, m.twosided, wo, wi, pdf_dir, pdf_rev, mode);
        },
        m.model);
}

float ModelPdf(const Material& m, const Vec3& wo, const Vec3& wi) {
    return std::visit(
        [&](const auto& model) { return SidedPdf(model, m.twosided, wo, wi); }, m.model);
}

BSDFSample ModelSample(const Material& m, const Vec3& wo, float u_lobe, float u1,
                       float u2, TransportMode mode) {
    return std::visit(
        [&](const auto& model) {
            return SidedSample(model, m.twosided, wo, u_lobe, u1, u2, mode);
        },
        m.model);
}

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

// ---- The opacity mask (Mitsuba 3 mask.cpp) around the sided model. ----------------
// Eval and the pdfs are the model's times the opacity o (exact, and free, for o = 1).

Color EvalBSDF(const Material& m, const Vec3& wo, const Vec3& wi, TransportMode mode) {
    return ModelEval(m, wo, wi, mode) * m.opacity;
}

Color EvalBSDF(const Material& m, const Vec3& wo, const Vec3& wi, float& pdf_dir,
               float& pdf_rev, TransportMode mode) {
    const Color f = ModelEval(m, wo, wi, pdf_dir, pdf_rev, mode);
    pdf_dir *= m.opacity;
    pdf_rev *= m.opacity;
    return f * m.opacity;
}

float ContinuationProbability(const Material& m) {
    return m.prepared ? m.continuation : ContinuationOf(m);
}

float PdfBSDF(const Material& m, const Vec3& wo, const Vec3& wi) {
    return ModelPdf(m, wo, wi) * m.opacity;
}

BSDFSample SampleBSDF(const Material& m, const Vec3& wo, float u_lobe, float u1, float u2,
                      TransportMode mode) {
    const float o = m.opacity;
    if (o >= 1) return ModelSample(m, wo, u_lobe, u1, u2, mode);
    if (!(u_lobe < o)) {
        // The null lobe, taken with probability 1 - o: straight through, on either side.
        BSDFSample bs;
        bs.wi = -wo;
        bs.weight = Color(1.0f);  // (1 - o) / (1 - o)
        bs.pdfW = 1 - o;
        bs.delta = true;
        return bs;
    }
    // The model itself, with u_lobe rescaled to [0, 1) (as Mitsuba's sample1 / opacity).
    constexpr float kOneMinusEpsilon = 0x1.fffffep-1f;
    const float u_model = std::min(u_lobe / o, kOneMinusEpsilon);
    BSDFSample bs = ModelSample(m, wo, u_model, u1, u2, mode);
    bs.pdfW *= o;  // weight: o f |cos| / (o pdf), the model's own
    return bs;
}

}  // namespace lumenfarm
