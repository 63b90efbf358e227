// The BSDF functions of core/bsdf.h as inline code, for the hot loops that want the
// dispatch on the model and the adapters inlined into them (the path tracer's shading):
// the sidedness adapter (Mitsuba's twosided) and the opacity mask around whichever model
// a Material holds. core/bsdf.cpp defines the public functions with exactly these, so
// both give the same bits. The dispatch is a switch on the variant's index rather than
// std::visit: libstdc++ visits through a table of function pointers, which the compiler
// cannot inline, so every result (a BSDFSample of 32 bytes) went through memory.
#pragma once

#include <algorithm>
#include <variant>

#include "core/bsdf.h"

namespace lumenfarm::bsdf_inline {

// fn(model) for the model a Material holds, as a switch that inlines.
template <class Fn>
[[gnu::always_inline]] inline decltype(auto) VisitModel(const BSDFModel& model, Fn&& fn) {
    static_assert(std::variant_size_v<BSDFModel> == 10, "one case per model");
    switch (model.index()) {
        case 0:
            return fn(*std::get_if<0>(&model));
        case 1:
            return fn(*std::get_if<1>(&model));
        case 2:
            return fn(*std::get_if<2>(&model));
        case 3:
            return fn(*std::get_if<3>(&model));
        case 4:
            return fn(*std::get_if<4>(&model));
        case 5:
            return fn(*std::get_if<5>(&model));
        case 6:
            return fn(*std::get_if<6>(&model));
        case 7:
            return fn(*std::get_if<7>(&model));
        case 8:
            return fn(*std::get_if<8>(&model));
        default:
            return fn(*std::get_if<9>(&model));
    }
}

// ---- Sidedness (Mitsuba's twosided adapter) around one model. ---------------------
// A reflection-only model sees the front (+z) only: a two-sided surface mirrors the back
// side onto the front, a one-sided one is black from the back, and both directions must
// be above the surface. Transmissive models take both sides as they are.

template <class M>
[[gnu::always_inline]] inline bool ToModelSide(bool twosided, Vec3& wo, Vec3& wi) {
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
[[gnu::always_inline]] inline Color SidedEval(const M& model, bool twosided, Vec3 wo,
                                              Vec3 wi, TransportMode mode) {
    if constexpr (M::kDelta) {
        return Color(0.0f);
    } else {
        if (!ToModelSide<M>(twosided, wo, wi)) return Color(0.0f);
        return model.Eval(wo, wi, mode);
    }
}

// f with the pdf of sampling wi from wo and, with kReverse, of wo from wi. A model that
// shares its terms between Eval and the Pdfs computes them in one call (the same bits).
// Without kReverse (next-event estimation's) the forward pdf is only computed where f is
// not black (the caller stops there) and the reverse one is left at 0.
template <bool kReverse, class M>
[[gnu::always_inline]] inline Color SidedEvalPdfs(const M& model, bool twosided, Vec3 wo,
                                                  Vec3 wi, float& pdf_dir, float& pdf_rev,
                                                  TransportMode mode) {
    pdf_dir = pdf_rev = 0;
    if constexpr (M::kDelta) {
        return Color(0.0f);
    } else {
        if (!ToModelSide<M>(twosided, wo, wi)) return Color(0.0f);
        if constexpr (requires { model.EvalPdfs(model.FixWo(wo), wi, pdf_dir, pdf_rev); })
            return model.EvalPdfs(model.FixWo(wo), wi, pdf_dir, pdf_rev);
        const Color f = model.Eval(wo, wi, mode);
        if (kReverse || !IsBlack(f)) pdf_dir = model.Pdf(wo, wi);
        if constexpr (kReverse) pdf_rev = model.Pdf(wi, wo);
        return f;
    }
}

template <class M>
[[gnu::always_inline]] inline float SidedPdf(const M& model, bool twosided, Vec3 wo,
                                             Vec3 wi) {
    if constexpr (M::kDelta) {
        return 0;
    } else {
        if (!ToModelSide<M>(twosided, wo, wi)) return 0;
        return model.Pdf(wo, wi);
    }
}

template <class M>
[[gnu::always_inline]] inline BSDFSample SidedSample(const M& model, bool twosided,
                                                     const Vec3& wo, float u_lobe,
                                                     float u1, float u2,
                                                     TransportMode mode) {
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
[[gnu::always_inline]] inline Color ModelEval(const Material& m, const Vec3& wo,
                                              const Vec3& wi, TransportMode mode) {
    return VisitModel(m.model, [&](const auto& model) {
        return SidedEval(model, m.twosided, wo, wi, mode);
    });
}

[[gnu::always_inline]] inline Color ModelEval(const Material& m, const Vec3& wo,
                                              const Vec3& wi, float& pdf_dir,
                                              float& pdf_rev, TransportMode mode) {
    return VisitModel(m.model, [&](const auto& model) {
        return SidedEvalPdfs<true>(model, m.twosided, wo, wi, pdf_dir, pdf_rev, mode);
    });
}

[[gnu::always_inline]] inline Color ModelEvalPdf(const Material& m, const Vec3& wo,
                                                 const Vec3& wi, float& pdf,
                                                 TransportMode mode) {
    float pdf_rev;
    return VisitModel(m.model, [&](const auto& model) {
        return SidedEvalPdfs<false>(model, m.twosided, wo, wi, pdf, pdf_rev, mode);
    });
}

[[gnu::always_inline]] inline float ModelPdf(const Material& m, const Vec3& wo,
                                             const Vec3& wi) {
    return VisitModel(
        m.model, [&](const auto& model) { return SidedPdf(model, m.twosided, wo, wi); });
}

[[gnu::always_inline]] inline BSDFSample ModelSample(const Material& m, const Vec3& wo,
                                                     float u_lobe, float u1, float u2,
                                                     TransportMode mode) {
    return VisitModel(m.model, [&](const auto& model) {
        return SidedSample(model, m.twosided, wo, u_lobe, u1, u2, mode);
    });
}

// ---- The opacity mask (Mitsuba 3 mask.cpp) around the sided model. ----------------
// Eval and the pdfs are the model's times the opacity o (exact, and free, for o = 1).

[[gnu::always_inline]] inline Color EvalBSDF(const Material& m, const Vec3& wo,
                                             const Vec3& wi, TransportMode mode) {
    return ModelEval(m, wo, wi, mode) * m.opacity;
}

[[gnu::always_inline]] inline Color EvalBSDF(const Material& m, const Vec3& wo,
                                             const Vec3& wi, float& pdf_dir,
                                             float& pdf_rev, TransportMode mode) {
    const Color f = ModelEval(m, wo, wi, pdf_dir, pdf_rev, mode);
    pdf_dir *= m.opacity;
    pdf_rev *= m.opacity;
    return f * m.opacity;
}

// EvalBSDF and, where it is not black, PdfBSDF(m, wo, wi) in `pdf` (the same bits).
[[gnu::always_inline]] inline Color EvalBSDFPdf(const Material& m, const Vec3& wo,
                                                const Vec3& wi, float& pdf,
                                                TransportMode mode) {
    const Color f = ModelEvalPdf(m, wo, wi, pdf, mode);
    pdf *= m.opacity;
    return f * m.opacity;
}

[[gnu::always_inline]] inline float PdfBSDF(const Material& m, const Vec3& wo,
                                            const Vec3& wi) {
    return ModelPdf(m, wo, wi) * m.opacity;
}

[[gnu::always_inline]] inline BSDFSample SampleBSDF(const Material& m, const Vec3& wo,
                                                    float u_lobe, float u1, float u2,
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

}  // namespace lumenfarm::bsdf_inline

namespace lumenfarm {

// bsdf_inline::EvalBSDF with pdfs at the fixed wo (see BSDFAtWo): the sidedness adapter's
// decision about wo was made once, the mask's opacity applies as there.
[[gnu::always_inline]] inline Color BSDFAtWo::Eval(const Vec3& wi, float& pdf_dir,
                                                   float& pdf_rev) const {
    switch (kind_) {
        case Kind::kBlack:
            pdf_dir = pdf_rev = 0;
            return Color(0.0f);
        case Kind::kRoughPlastic: {
            const Vec3 w(wi.x, wi.y, flip_ ? -wi.z : wi.z);
            Color f(0.0f);
            pdf_dir = pdf_rev = 0;
            if (w.z > 0)
                f = std::get_if<RoughPlastic>(&m_->model)
                        ->EvalPdfs(rough_plastic_, w, pdf_dir, pdf_rev);
            pdf_dir *= m_->opacity;
            pdf_rev *= m_->opacity;
            return f * m_->opacity;
        }
        default:
            return bsdf_inline::EvalBSDF(*m_, wo_, wi, pdf_dir, pdf_rev, mode_);
    }
}

}  // namespace lumenfarm
