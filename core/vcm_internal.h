// The private parts of VertexCM (core/vcm.h) that its source files share: the BSDF at a
// path vertex, the state of a sub-path, the constants of an iteration. Included only by
// core/vcm*.cpp.
#pragma once

#include <optional>
#include <vector>

#include "core/bsdf.h"
#include "core/bsdf_inline.h"
#include "core/vcm.h"

namespace lumenfarm {

// ---------------------------------------------------------------------------------------
// Per-vertex state
// ---------------------------------------------------------------------------------------

// The BSDF at a path vertex, in the shading frame (Mitsuba's sh_frame: the interpolated
// normal), with its fixed direction (towards the previous vertex) and its Russian
// roulette survival probability.
//
// Shading normals (Veach's thesis, section 5.3). Throughputs use shading cosines on
// camera sub-paths; on light sub-paths the adjoint BSDF needs the correction |wo.ns|
// |wi.ng| / (|wo.ng| |wi.ns|), so a light vertex's factor for an outgoing direction w is
// f |w.ng| |wo.ns| / |wo.ng| (ThroughputCos). The MIS pdfs convert between solid angle
// and area with GEOMETRIC cosines (the true densities, as pbrt's ConvertDensity), the
// same on both sub-paths, so the weights still sum to one. Merging estimates the
// irradiance on the geometric surface, so the merged estimate is scaled by |wl.ns| /
// |wl.ng| at the camera vertex. Without shading normals (ns = ng) all of this reduces to
// the usual formulas.
struct VertexBSDF {
    const Material* m = nullptr;
    Frame frame;
    Vec3 ng;  // geometric normal (world)
    Vec3 wo_local;
    float cos_wo_geo = 0;  // |wo . ng|
    float wo_ratio = 1;    // |wo . ns| / |wo . ng| (importance only; 1 for radiance)
    float cont = 1;
    bool valid = false;

    TransportMode mode;  // importance on light sub-paths, radiance on camera sub-paths

    VertexBSDF(const Material& mat, const Vec3& ng_world, const Vec3& ns_world,
               const Vec3& wo_world, TransportMode tm)
        : m(&mat),
          frame(ns_world),
          ng(ng_world),
          wo_local(frame.ToLocal(wo_world)),
          cos_wo_geo(std::fabs(Dot(ng_world, wo_world))),
          cont(ContinuationProbability(mat)),
          mode(tm) {
        // (A black material, cont = 0, scatters nothing: every strategy at it is zero.)
        // A grazing or back-facing fixed direction on a one-sided surface scatters
        // nothing.
        valid = std::fabs(wo_local.z) > 1e-7f && cos_wo_geo > 1e-7f &&
                !(!mat.IsTransmissive() && !mat.twosided && wo_local.z < 0);
        if (tm == TransportMode::kImportance && valid)
            wo_ratio = std::fabs(wo_local.z) / cos_wo_geo;
    }
    bool delta() const { return m->IsDelta(); }
    // The cosine factor of the throughput for an outgoing world direction w whose shading
    // cosine is cos_shading (see above).
    float ThroughputCos(const Vec3& w, float cos_shading) const {
        return mode == TransportMode::kRadiance ? cos_shading
                                                : std::fabs(Dot(ng, w)) * wo_ratio;
    }
    // f(wo, w) without the cosine; cos_shading = |cos w| in the shading frame, cos_geo
    // its geometric cosine; the pdfs of generating w from wo and wo from w, both times
    // the survival probability. The BSDF's code is inlined (core/bsdf_inline.h: the same
    // bits as the out-of-line functions): it runs at every connection, twice.
    [[gnu::always_inline]] Color Evaluate(const Vec3& w, float& cos_shading,
                                          float& cos_geo, float& pdf_dir,
                                          float& pdf_rev) const {
        const Vec3 wl = frame.ToLocal(w);
        cos_shading = std::fabs(wl.z);
        cos_geo = std::fabs(Dot(ng, w));
        const Color f = bsdf_inline::EvalBSDF(*m, wo_local, wl, pdf_dir, pdf_rev, mode);
        pdf_dir *= cont;
        pdf_rev *= cont;
        return f;
    }
};

struct VertexCM::PathState {
    SurfaceHit at;  // the vertex the next ray leaves from (invalid: a light/camera)
    Ray ray;
    Color beta{1.0f};
    int length = 1;  // segments, including the one being traced
    bool specular_path = true;
    mis::State mis;
};

struct VertexCM::Constants {
    uint64_t iteration;
    double light_paths;  // n_VM: light sub-paths per iteration (one per pixel)
    float radius, radius2;
    mis::Factors mis;  // eta_VCM = pi r^2 n_VM [VCM (20)] and its inverse, as enabled
    double vm_normalization;  // 1 / (pi r^2 n_VM)
    int bands;
};

// A stored vertex's MIS quantities: its second one is dVC when connecting (and then
// dVM = dVC / eta_VCM, light_vertex.h), else dVM.
inline mis::State VertexCM::LightState(const LightVertex& v, const Constants& k) const {
    const double second = v.dVC_or_dVM();
    if (use_vc_) return {v.dVCM(), second, second * k.mis.vc_weight};
    return {v.dVCM(), 0.0, second};
}

}  // namespace lumenfarm
