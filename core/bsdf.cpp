#include "core/bsdf.h"

#include <algorithm>

namespace lumenfarm {

float FresnelDielectric(float cos_i, float eta, float& cos_t, float& eta_it) {
    // Seen from the incident side, the interface has relative IOR eta_it = eta_t / eta_i.
    eta_it = cos_i >= 0 ? eta : 1 / eta;
    const float ci = std::fabs(cos_i);
    const float sin2_t = (1 - ci * ci) / (eta_it * eta_it);
    if (sin2_t >= 1) {  // total internal reflection
        cos_t = 0;
        return 1;
    }
    const float ct = std::sqrt(1 - sin2_t);
    const float rs = (ci - eta_it * ct) / (ci + eta_it * ct);
    const float rp = (eta_it * ci - ct) / (eta_it * ci + ct);
    cos_t = cos_i >= 0 ? -ct : ct;
    return 0.5f * (rs * rs + rp * rp);
}

Color FresnelConductor(float cos_i, const Color& eta, const Color& k) {
    // Exact unpolarised reflectance for a complex IOR (e.g. Mitsuba's fresnel_conductor).
    Color out;
    const float c2 = cos_i * cos_i, s2 = 1 - c2;
    for (int ch = 0; ch < 3; ++ch) {
        const float e = eta[ch], kk = k[ch];
        const float t0 = e * e - kk * kk - s2;
        const float a2b2 = std::sqrt(std::max(t0 * t0 + 4 * e * e * kk * kk, 0.0f));
        const float a = std::sqrt(std::max(0.5f * (a2b2 + t0), 0.0f));
        const float t1 = a2b2 + c2, t2 = 2 * cos_i * a;
        const float rs = (t1 - t2) / (t1 + t2);
        const float t3 = c2 * a2b2 + s2 * s2, t4 = t2 * s2;
        const float rp = rs * (t3 - t4) / (t3 + t4);
        out[ch] = 0.5f * (rs + rp);
    }
    return out;
}

Vec3 SampleCosineHemisphere(float u1, float u2) {
    // Concentric-free form: r = sqrt(u1) and z = sqrt(1 - u1) (Malley's method).
    const float r = std::sqrt(u1), phi = 2 * kPi * u2;
    return {r * std::cos(phi), r * std::sin(phi), std::sqrt(std::max(0.0f, 1 - u1))};
}

Vec3 SampleUniformSphere(float u1, float u2) {
    const float z = 1 - 2 * u1;
    const float r = std::sqrt(std::max(0.0f, 1 - z * z)), phi = 2 * kPi * u2;
    return {r * std::cos(phi), r * std::sin(phi), z};
}

namespace {
// One-sided lobes see the surface from the front only; two-sided ones mirror the back side
// onto the front.
bool Orient(const Material& m, Vec3& wo, Vec3& wi) {
    if (wo.z < 0) {
        if (!m.twosided) return false;
        wo.z = -wo.z;
        wi.z = -wi.z;
    }
    return true;
}
}  // namespace

Color EvalBSDF(const Material& m, const Vec3& wo_in, const Vec3& wi_in) {
    if (m.type != Material::Type::kDiffuse) return Color(0.0f);
    Vec3 wo = wo_in, wi = wi_in;
    if (!Orient(m, wo, wi) || wi.z <= 0 || wo.z == 0) return Color(0.0f);
    return m.reflectance * kInvPi;
}

Color EvalBSDF(const Material& m, const Vec3& wo_in, const Vec3& wi_in, float& pdf_dir,
               float& pdf_rev) {
    pdf_dir = pdf_rev = 0;
    if (m.type != Material::Type::kDiffuse) return Color(0.0f);
    Vec3 wo = wo_in, wi = wi_in;
    if (!Orient(m, wo, wi) || wi.z <= 0 || wo.z <= 0) return Color(0.0f);
    pdf_dir = wi.z * kInvPi;
    pdf_rev = wo.z * kInvPi;
    return m.reflectance * kInvPi;
}

float ContinuationProbability(const Material& m) {
    switch (m.type) {
        case Material::Type::kDiffuse: return std::min(1.0f, MaxComponent(m.reflectance));
        case Material::Type::kConductor:
            return std::min(1.0f, MaxComponent(m.specular_reflectance));
        case Material::Type::kDielectric: return 1.0f;
    }
    return 1.0f;
}

float PdfBSDF(const Material& m, const Vec3& wo_in, const Vec3& wi_in) {
    if (m.type != Material::Type::kDiffuse) return 0;
    Vec3 wo = wo_in, wi = wi_in;
    if (!Orient(m, wo, wi) || wi.z <= 0 || wo.z == 0) return 0;
    return wi.z * kInvPi;
}

BSDFSample SampleBSDF(const Material& m, const Vec3& wo, float u_lobe, float u1, float u2,
                      TransportMode mode) {
    BSDFSample bs;
    switch (m.type) {
        case Material::Type::kDiffuse: {
            if (wo.z == 0 || (wo.z < 0 && !m.twosided)) return bs;
            Vec3 wi = SampleCosineHemisphere(u1, u2);
            if (wi.z <= 0) return bs;
            bs.pdfW = wi.z * kInvPi;
            if (wo.z < 0) wi.z = -wi.z;
            bs.wi = wi;
            bs.weight = m.reflectance;  // (R / pi) cos / (cos / pi)
            return bs;
        }
        case Material::Type::kConductor: {
            if (wo.z == 0 || (wo.z < 0 && !m.twosided)) return bs;
            bs.wi = Vec3(-wo.x, -wo.y, wo.z);
            bs.delta = true;
            bs.pdfW = 1;
            const bool ideal = IsBlack(m.eta) && IsBlack(m.k);
            bs.weight = m.specular_reflectance *
                        (ideal ? Color(1.0f) : FresnelConductor(std::fabs(wo.z), m.eta, m.k));
            return bs;
        }
        case Material::Type::kDielectric: {
            if (wo.z == 0) return bs;
            float cos_t, eta_it;
            const float F = FresnelDielectric(wo.z, m.int_ior / m.ext_ior, cos_t, eta_it);
            bs.delta = true;
            if (u_lobe < F) {
                bs.wi = Vec3(-wo.x, -wo.y, wo.z);
                bs.pdfW = F;
                bs.weight = Color(1.0f);  // F / F
            } else {
                // Refraction: wi = -wo / eta_it + (cos_i / eta_it + cos_t) n, with signs
                // that keep wi on the other side.
                const float inv = 1 / eta_it;
                bs.wi = Vec3(-wo.x * inv, -wo.y * inv, cos_t);
                bs.pdfW = 1 - F;
                // (1 - F) / (1 - F), and radiance is compressed into the denser medium.
                bs.weight = Color(mode == TransportMode::kRadiance ? inv * inv : 1.0f);
            }
            return bs;
        }
    }
    return bs;
}

}  // namespace lumenfarm
