// The BSDFs of core/bsdf.h: evaluation, pdfs and sampling of every model in the closed set.
//
// Each model follows its Mitsuba definition (plugin source named at its block) with Mitsuba's
// roles renamed to ours: Mitsuba's si.wi is our `wo` (the fixed direction), its `wo` our
// `wi` (the generated one), and Mitsuba's eval (which includes |cos wi|) is our f |cos wi|.
// The microfacet models use the generalised half vector of Walter et al. 2007 ("Microfacet
// models for refraction through rough surfaces", eqs. 13 and 16), the reflection and
// refraction Jacobians |dm/dwi| (eqs. 14 and 17) and their BSDFs (eqs. 20 and 21).
// Sampling a mixture (plastic, roughplastic, phong) picks a lobe with probabilities Mitsuba
// computes from the Fresnel reflectance at `wo` and specular_sampling_weight; the pdfs
// returned include that choice. The opacity mask wraps every model at the public entry
// points (the end of this file).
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

float FresnelDiffuseReflectance(float eta) {
    // Polynomial fits to the cosine-weighted hemispherical average of FresnelDielectric
    // (Mitsuba's fresnel_diffuse_reflectance, after d'Eon and Irving 2011).
    if (eta < 1)
        return -1.4399f * eta * eta + 0.7099f * eta + 0.6681f + 0.0636f / eta;
    const float i1 = 1 / eta, i2 = i1 * i1, i3 = i2 * i1, i4 = i3 * i1, i5 = i4 * i1;
    return 0.919317f - 3.4793f * i1 + 6.75335f * i2 - 7.80989f * i3 + 4.98554f * i4 -
           1.36881f * i5;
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

inline float Mean(const Color& c) { return (c.x + c.y + c.z) / 3; }
inline Vec3 Reflect(const Vec3& w, const Vec3& m) { return m * (2 * Dot(w, m)) - w; }
inline float Fresnel(float cos_i, float eta) {
    float cos_t, eta_it;
    return FresnelDielectric(cos_i, eta, cos_t, eta_it);
}
inline float Eta(const Material& m) { return m.int_ior / m.ext_ior; }
inline Color ConductorFresnel(const Material& m, float cos_i) {
    const bool ideal = IsBlack(m.eta) && IsBlack(m.k);  // Mitsuba's `material: none`
    return ideal ? Color(1.0f) : FresnelConductor(cos_i, m.eta, m.k);
}
// The "visibility ratio" of a sampled microfacet normal m for the fixed direction wo:
// G(wo, wi, m) |wo.m| D(m) / (|cos wo| pdf(m)). Times the Fresnel factor it is the sample
// weight of a reflection (and of a refraction, up to the radiance scale), since the
// Jacobians of eq. 14 / 17 cancel between f and the pdf [Walter (38)-(41)].
inline float VisibleRatio(const MicrofacetDistribution& d, const Vec3& wo, const Vec3& wi,
                          const Vec3& m, float pdf_m) {
    return d.G(wo, wi, m) * std::fabs(Dot(wo, m)) * d.D(m) / (std::fabs(wo.z) * pdf_m);
}

// ---- roughconductor (Mitsuba 3 roughconductor.cpp): wo.z > 0 and wi.z > 0 here. -------

Color EvalRoughConductor(const Material& m, const Vec3& wo, const Vec3& wi) {
    const Vec3 h = Normalize(wo + wi);
    const MicrofacetDistribution& d = m.distribution;
    // f = F(wo.h) D(h) G / (4 cos wo cos wi) [Walter (20)].
    return m.specular_reflectance * ConductorFresnel(m, Dot(wo, h)) *
           (d.D(h) * d.G(wo, wi, h) / (4 * wo.z * wi.z));
}

float PdfRoughConductor(const Material& m, const Vec3& wo, const Vec3& wi) {
    const Vec3 h = Normalize(wo + wi);
    return m.distribution.Pdf(wo, h) / (4 * Dot(wi, h));  // Jacobian 1 / (4 |wi.h|) [(14)]
}

BSDFSample SampleRoughConductor(const Material& m, const Vec3& wo, float u1, float u2) {
    BSDFSample bs;
    const MicrofacetDistribution& d = m.distribution;
    const Vec3 h = d.Sample(wo, u1, u2);
    const float pdf_m = d.Pdf(wo, h), dot_o = Dot(wo, h);
    if (!(pdf_m > 0) || dot_o <= 0) return bs;
    const Vec3 wi = Reflect(wo, h);
    if (wi.z <= 0) return bs;
    bs.wi = wi;
    bs.pdfW = pdf_m / (4 * dot_o);
    bs.weight = m.specular_reflectance * ConductorFresnel(m, dot_o) *
                VisibleRatio(d, wo, wi, h, pdf_m);
    return bs;
}

// ---- roughdielectric (Mitsuba 3 roughdielectric.cpp): both sides. ----------------------

// Probability of choosing reflection given the Fresnel reflectance F at the sampled normal.
// A lobe whose scale is black is never chosen (the "zero-transmittance" glass reflects only).
inline float ReflectProbability(const Material& m, float F) {
    const bool has_r = !IsBlack(m.specular_reflectance), has_t = !IsBlack(m.specular_transmittance);
    if (has_r && has_t) return F;
    return has_r ? 1.0f : 0.0f;
}

// The microfacet normal that maps wo to wi (generalised half vector, eq. 16, turned to +z),
// with eta_rel = eta on wi's side over eta on wo's side (1 for reflection).
inline bool HalfVector(const Material& m, const Vec3& wo, const Vec3& wi, Vec3& h,
                       float& eta_rel) {
    const bool reflect = wo.z * wi.z > 0;
    eta_rel = reflect ? 1.0f : (wo.z > 0 ? Eta(m) : 1 / Eta(m));
    const Vec3 hv = wo + wi * eta_rel;
    if (!(LengthSquared(hv) > 0)) return false;
    h = Normalize(hv);
    if (h.z < 0) h = -h;
    // Neither direction may see the back of the microfacet.
    return Dot(wo, h) * wo.z > 0 && Dot(wi, h) * wi.z > 0;
}

Color EvalRoughDielectric(const Material& m, const Vec3& wo, const Vec3& wi, TransportMode mode) {
    if (wo.z == 0 || wi.z == 0) return Color(0.0f);
    Vec3 h;
    float eta_rel;
    if (!HalfVector(m, wo, wi, h, eta_rel)) return Color(0.0f);
    const MicrofacetDistribution& d = m.distribution;
    const float D = d.D(h), G = d.G(wo, wi, h), dot_o = Dot(wo, h), dot_i = Dot(wi, h);
    const float F = Fresnel(dot_o, Eta(m));
    const float cos2 = std::fabs(wo.z * wi.z);
    if (wo.z * wi.z > 0) return m.specular_reflectance * (F * D * G / (4 * cos2));  // (20)
    // f_t = |wo.h| |wi.h| (1 - F) D G / (|cos wo| |cos wi| (wo.h + eta_rel wi.h)^2) for
    // radiance [Walter (21) with n_o / n_i folded in]; importance carries eta_rel^2 more.
    const float denom = dot_o + eta_rel * dot_i;
    const float scale = mode == TransportMode::kRadiance ? 1.0f : eta_rel * eta_rel;
    return m.specular_transmittance *
           (std::fabs(dot_o * dot_i) * (1 - F) * D * G * scale / (cos2 * denom * denom));
}

float PdfRoughDielectric(const Material& m, const Vec3& wo, const Vec3& wi) {
    if (wo.z == 0 || wi.z == 0) return 0;
    Vec3 h;
    float eta_rel;
    if (!HalfVector(m, wo, wi, h, eta_rel)) return 0;
    const Vec3 w_up = wo.z > 0 ? wo : -wo;
    const float pdf_m = m.distribution.Pdf(w_up, h);
    const float dot_o = Dot(wo, h), dot_i = Dot(wi, h);
    const float P_r = ReflectProbability(m, Fresnel(dot_o, Eta(m)));
    if (wo.z * wi.z > 0) return P_r * pdf_m / (4 * std::fabs(dot_i));  // (14)
    const float denom = dot_o + eta_rel * dot_i;
    return (1 - P_r) * pdf_m * eta_rel * eta_rel * std::fabs(dot_i) / (denom * denom);  // (17)
}

BSDFSample SampleRoughDielectric(const Material& m, const Vec3& wo, float u_lobe, float u1,
                                 float u2, TransportMode mode) {
    BSDFSample bs;
    if (wo.z == 0) return bs;
    const MicrofacetDistribution& d = m.distribution;
    const Vec3 w_up = wo.z > 0 ? wo : -wo;
    const Vec3 h = d.Sample(w_up, u1, u2);
    const float pdf_m = d.Pdf(w_up, h), dot_o = Dot(wo, h);
    if (!(pdf_m > 0) || dot_o * wo.z <= 0) return bs;
    float cos_t, eta_it;
    const float F = FresnelDielectric(dot_o, Eta(m), cos_t, eta_it);
    const float P_r = ReflectProbability(m, F);
    if (u_lobe < P_r) {
        const Vec3 wi = Reflect(wo, h);
        if (wi.z * wo.z <= 0) return bs;
        bs.wi = wi;
        bs.pdfW = P_r * pdf_m / (4 * std::fabs(dot_o));
        bs.weight = m.specular_reflectance * (VisibleRatio(d, wo, wi, h, pdf_m) * F / P_r);
        return bs;
    }
    if (F >= 1) return bs;  // total internal reflection: nothing is transmitted
    // Refraction about h: wi = -wo / eta_it + (wo.h / eta_it + cos_t) h (Snell's law in
    // vector form; cos_t carries the sign of the far side).
    const float inv = 1 / eta_it;
    const Vec3 wi = Normalize(-wo * inv + h * (dot_o * inv + cos_t));
    if (wi.z * wo.z >= 0) return bs;
    const float dot_i = Dot(wi, h), denom = dot_o + eta_it * dot_i;
    bs.wi = wi;
    bs.pdfW = (1 - P_r) * pdf_m * eta_it * eta_it * std::fabs(dot_i) / (denom * denom);
    const float scale = mode == TransportMode::kRadiance ? inv * inv : 1.0f;
    bs.weight = m.specular_transmittance *
                (VisibleRatio(d, wo, wi, h, pdf_m) * (1 - F) / (1 - P_r) * scale);
    return bs;
}

// ---- thindielectric (Mitsuba 3 thindielectric.cpp): a delta material. -------------------

BSDFSample SampleThinDielectric(const Material& m, const Vec3& wo, float u_lobe) {
    BSDFSample bs;
    if (wo.z == 0) return bs;
    // Infinitely many bounces inside the slab: R' = R + T^2 R / (1 - R^2) (a geometric
    // series of internal reflections), T' = 1 - R'; the ray leaves unrefracted.
    float R = Fresnel(std::fabs(wo.z), Eta(m));
    const float T = 1 - R;
    if (R < 1) R += T * T * R / (1 - R * R);
    const float P_r = ReflectProbability(m, R);
    bs.delta = true;
    if (u_lobe < P_r) {
        bs.wi = Vec3(-wo.x, -wo.y, wo.z);
        bs.pdfW = P_r;
        bs.weight = m.specular_reflectance * (R / P_r);
    } else {
        bs.wi = -wo;
        bs.pdfW = 1 - P_r;
        bs.weight = m.specular_transmittance * ((1 - R) / (1 - P_r));
    }
    return bs;
}

// ---- plastic and roughplastic (Mitsuba 3 plastic.cpp, roughplastic.cpp). ----------------

// The base albedo after the coat's internal reflections: R / (1 - Fdr_int), or with
// `nonlinear` R / (1 - R Fdr_int) (Mitsuba's plastic documentation).
inline Color Base(const Material& m) {
    const Color& R = m.diffuse_reflectance;
    const float Fdr = m.internal_reflectance;
    if (m.nonlinear) return R / (Color(1.0f) - R * Fdr);
    return R / (1 - Fdr);
}
// Probability of the coat's lobe given its reflected fraction at wo.
inline float CoatProbability(const Material& m, float coat) {
    const float ps = coat * m.specular_sampling_weight;
    const float pd = (1 - coat) * (1 - m.specular_sampling_weight);
    return ps + pd > 0 ? ps / (ps + pd) : 0.0f;
}
// Mitsuba 3's lerp_gather over the transmittance table, at cos theta in [0, 1].
inline float CoatTransmittance(const Material& m, float cos_theta) {
    const float x = std::clamp(cos_theta, 0.0f, 1.0f) * float(kRoughTransmittanceRes - 1);
    const int i = std::min(int(x), kRoughTransmittanceRes - 2);
    const float w1 = x - float(i);
    return (1 - w1) * m.external_transmittance[size_t(i)] +
           w1 * m.external_transmittance[size_t(i) + 1];
}

Color EvalPlastic(const Material& m, const Vec3& wo, const Vec3& wi) {
    // Diffuse part only: (R_base / pi) (1 - F(wo)) (1 - F(wi)) / eta^2 (the coat delta lobe
    // is not a function).
    const float eta = Eta(m);
    return Base(m) * (kInvPi * (1 - Fresnel(wo.z, eta)) * (1 - Fresnel(wi.z, eta)) / (eta * eta));
}

float PdfPlastic(const Material& m, const Vec3& wo, const Vec3& wi) {
    return (1 - CoatProbability(m, Fresnel(wo.z, Eta(m)))) * wi.z * kInvPi;
}

BSDFSample SamplePlastic(const Material& m, const Vec3& wo, float u_lobe, float u1, float u2) {
    BSDFSample bs;
    const float F_o = Fresnel(wo.z, Eta(m));
    const float P_s = CoatProbability(m, F_o);
    if (u_lobe < P_s) {
        bs.wi = Vec3(-wo.x, -wo.y, wo.z);
        bs.delta = true;
        bs.pdfW = P_s;
        bs.weight = m.specular_reflectance * (F_o / P_s);
        return bs;
    }
    const Vec3 wi = SampleCosineHemisphere(u1, u2);
    if (wi.z <= 0) return bs;
    bs.wi = wi;
    bs.pdfW = (1 - P_s) * wi.z * kInvPi;
    bs.weight = EvalPlastic(m, wo, wi) * (wi.z / bs.pdfW);
    return bs;
}

Color EvalRoughPlastic(const Material& m, const Vec3& wo, const Vec3& wi) {
    const MicrofacetDistribution& d = m.distribution;
    const float eta = Eta(m);
    const Vec3 h = Normalize(wo + wi);
    // Glossy coat [Walter (20)] over the base seen through the rough coat's tabulated
    // transmittance in both directions.
    const Color coat =
        m.specular_reflectance * (Fresnel(Dot(wo, h), eta) * d.D(h) * d.G(wo, wi, h) /
                                  (4 * wo.z * wi.z));
    const Color base = Base(m) * (kInvPi / (eta * eta) * CoatTransmittance(m, wo.z) *
                                  CoatTransmittance(m, wi.z));
    return coat + base;
}

float PdfRoughPlastic(const Material& m, const Vec3& wo, const Vec3& wi) {
    const float P_s = CoatProbability(m, 1 - CoatTransmittance(m, wo.z));
    const Vec3 h = Normalize(wo + wi);
    return P_s * m.distribution.Pdf(wo, h) / (4 * Dot(wi, h)) + (1 - P_s) * wi.z * kInvPi;
}

BSDFSample SampleRoughPlastic(const Material& m, const Vec3& wo, float u_lobe, float u1,
                              float u2) {
    BSDFSample bs;
    const float P_s = CoatProbability(m, 1 - CoatTransmittance(m, wo.z));
    const Vec3 wi = u_lobe < P_s ? Reflect(wo, m.distribution.Sample(wo, u1, u2))
                                 : SampleCosineHemisphere(u1, u2);
    if (wi.z <= 0) return bs;
    // Either lobe could have produced wi: the pdf is the mixture's.
    const float pdf = PdfRoughPlastic(m, wo, wi);
    if (!(pdf > 0)) return bs;
    bs.wi = wi;
    bs.pdfW = pdf;
    bs.weight = EvalRoughPlastic(m, wo, wi) * (wi.z / pdf);
    return bs;
}

// A stratified midpoint rule over the microfacet sampler from w: the mean of
// g(h, w.h, pdf(h)) over its normals h, where g returns the integrand divided by the sampler's
// density (VisibleRatio does that conversion), or 0 for a normal that contributes nothing.
template <class G>
float VisibleNormalMean(const MicrofacetDistribution& d, const Vec3& w, G&& g) {
    constexpr int n = 48;
    double sum = 0;
    for (int a = 0; a < n; ++a)
        for (int b = 0; b < n; ++b) {
            const Vec3 h = d.Sample(w, (float(a) + 0.5f) / n, (float(b) + 0.5f) / n);
            const float pdf_m = d.Pdf(w, h), dot_w = Dot(w, h);
            if (!(pdf_m > 0) || dot_w <= 0) continue;
            sum += double(g(h, dot_w, pdf_m));
        }
    return float(sum / (n * n));
}

// The reflectance of a rough dielectric coat seen from w, integral of F D G / (4 cos wo)
// over the hemisphere (Mitsuba 3 tabulates the same integral by Gauss-Legendre quadrature:
// eval_reflectance).
float CoatReflectance(const MicrofacetDistribution& d, const Vec3& w, float eta) {
    return VisibleNormalMean(d, w, [&](const Vec3& h, float dot_w, float pdf_m) {
        const Vec3 wi = Reflect(w, h);
        return wi.z <= 0 ? 0.0f : Fresnel(dot_w, eta) * VisibleRatio(d, w, wi, h, pdf_m);
    });
}

// Mitsuba 3's eval_transmittance (microfacet.h): the energy a rough dielectric interface
// transmits from w, E[(1 - F(w.m)) G1(w_t, m)] over the normals m visible from w, w_t the
// refracted direction. It is less than 1 - CoatReflectance: the masking of the refracted
// ray loses energy too, most at grazing angles (at alpha 0.15 and cos 0.05 the two differ
// by 12%).
float CoatTransmittance(const MicrofacetDistribution& d, const Vec3& w, float eta) {
    return VisibleNormalMean(d, w, [&](const Vec3& h, float dot_w, float pdf_m) {
        float cos_t, eta_it;
        const float F = FresnelDielectric(dot_w, eta, cos_t, eta_it);
        if (F >= 1) return 0.0f;
        const float inv = 1 / eta_it;
        const Vec3 wt = Normalize(-w * inv + h * (dot_w * inv + cos_t));
        if (wt.z * w.z >= 0) return 0.0f;
        return (1 - F) * VisibleRatio(d, w, wt, h, pdf_m);
    });
}

// ---- roughdiffuse (Mitsuba 0.6 roughdiffuse.cpp, the complete Oren-Nayar model). -------

Color EvalRoughDiffuse(const Material& m, const Vec3& wo, const Vec3& wi) {
    // Beckmann-style RMS roughness to Oren-Nayar's slope deviation: sigma = alpha / sqrt 2.
    const float sigma = m.alpha * 0.70710678f, s2 = sigma * sigma;
    const float sin_o = std::sqrt(std::max(0.0f, 1 - wo.z * wo.z));
    const float sin_i = std::sqrt(std::max(0.0f, 1 - wi.z * wi.z));
    float cos_phi = 0;  // cos(phi_o - phi_i)
    if (sin_o > 1e-4f && sin_i > 1e-4f)
        cos_phi = std::clamp((wo.x * wi.x + wo.y * wi.y) / (sin_o * sin_i), -1.0f, 1.0f);
    const float theta_o = std::acos(std::clamp(wo.z, -1.0f, 1.0f));
    const float theta_i = std::acos(std::clamp(wi.z, -1.0f, 1.0f));
    const float alpha = std::max(theta_o, theta_i), beta = std::min(theta_o, theta_i);
    // sin(alpha), sin(beta) and tan(beta) of the larger and smaller polar angles.
    float sin_alpha, sin_beta, tan_beta;
    if (wi.z > wo.z) {
        sin_alpha = sin_o;
        sin_beta = sin_i;
        tan_beta = sin_i / wi.z;
    } else {
        sin_alpha = sin_i;
        sin_beta = sin_o;
        tan_beta = sin_o / wo.z;
    }
    // Oren and Nayar 1994, eqs. 30 (C1..C3, single scattering) and 38 (C4, interreflection).
    const float tmp = s2 / (s2 + 0.09f), tmp2 = 4 * kInvPi * kInvPi * alpha * beta,
                tmp3 = 2 * beta * kInvPi;
    const float C1 = 1 - 0.5f * s2 / (s2 + 0.33f);
    float C2 = 0.45f * tmp;
    const float C3 = 0.125f * tmp * tmp2 * tmp2;
    const float C4 = 0.17f * s2 / (s2 + 0.13f);
    C2 *= cos_phi > 0 ? sin_alpha : sin_alpha - tmp3 * tmp3 * tmp3;
    const float tan_half = (sin_alpha + sin_beta) /
                           (std::sqrt(std::max(0.0f, 1 - sin_alpha * sin_alpha)) +
                            std::sqrt(std::max(0.0f, 1 - sin_beta * sin_beta)));
    const Color& rho = m.reflectance;
    const Color single =
        rho * (C1 + cos_phi * C2 * tan_beta + (1 - std::fabs(cos_phi)) * C3 * tan_half);
    const Color twice = rho * rho * (C4 * (1 - cos_phi * tmp3 * tmp3));
    return (single + twice) * kInvPi;
}

// ---- phong (Mitsuba 0.6 phong.cpp, Lafortune and Willems 1994): wo.z > 0, wi.z > 0. -----

// cos alpha, the cosine between wi and the mirror direction of wo (symmetric in wo, wi).
inline float PhongCosAlpha(const Vec3& wo, const Vec3& wi) {
    return -wo.x * wi.x - wo.y * wi.y + wo.z * wi.z;
}

Color EvalPhong(const Material& m, const Vec3& wo, const Vec3& wi) {
    // f = d / pi + s (n + 2) / (2 pi) cos^n alpha: the energy-normalised lobe, whose
    // cosine-weighted integral is at most 1 (the maximum at normal incidence).
    const float c = PhongCosAlpha(wo, wi), n = m.exponent;
    Color f = m.diffuse_reflectance * kInvPi;
    if (c > 0) f += m.specular_reflectance * ((n + 2) * (0.5f * kInvPi) * std::pow(c, n));
    return f * m.energy_scale;
}

float PdfPhong(const Material& m, const Vec3& wo, const Vec3& wi) {
    // Mixture of the lobe (n + 1) / (2 pi) cos^n alpha around the mirror direction (whose
    // part below the horizon is lost: those samples fail) and the cosine hemisphere.
    const float c = PhongCosAlpha(wo, wi), n = m.exponent;
    const float spec = c > 0 ? (n + 1) * (0.5f * kInvPi) * std::pow(c, n) : 0.0f;
    const float w_s = m.specular_sampling_weight;
    return w_s * spec + (1 - w_s) * wi.z * kInvPi;
}

BSDFSample SamplePhong(const Material& m, const Vec3& wo, float u_lobe, float u1,
                       float u2) {
    BSDFSample bs;
    Vec3 wi;
    if (u_lobe < m.specular_sampling_weight) {
        // cos alpha = u^(1 / (n + 1)) inverts the lobe's cdf 1 - cos^(n+1) alpha; the lobe
        // is centred on the mirror direction of wo.
        const float n = m.exponent;
        const float cos_a = std::pow(u2, 1 / (n + 1));
        const float sin_a = std::sqrt(std::max(0.0f, 1 - cos_a * cos_a));
        const float phi = 2 * kPi * u1;
        const Frame lobe(Vec3(-wo.x, -wo.y, wo.z));
        wi = lobe.ToWorld(Vec3(sin_a * std::cos(phi), sin_a * std::sin(phi), cos_a));
    } else {
        wi = SampleCosineHemisphere(u1, u2);
    }
    if (wi.z <= 0) return bs;
    const float pdf = PdfPhong(m, wo, wi);
    if (!(pdf > 0)) return bs;
    bs.wi = wi;
    bs.pdfW = pdf;
    bs.weight = EvalPhong(m, wo, wi) * (wi.z / pdf);
    return bs;
}

// The non-delta models' f and pdf after orientation (wo.z > 0 and wi.z > 0 for reflection).
// (By type: a mask's null lobe does not make its model transmissive here.)
bool IsReflectionOnly(const Material& m) {
    using T = Material::Type;
    return m.type != T::kDielectric && m.type != T::kRoughDielectric &&
           m.type != T::kThinDielectric;
}

Color EvalOriented(const Material& m, const Vec3& wo, const Vec3& wi, TransportMode mode) {
    switch (m.type) {
        case Material::Type::kRoughConductor: return EvalRoughConductor(m, wo, wi);
        case Material::Type::kRoughDielectric: return EvalRoughDielectric(m, wo, wi, mode);
        case Material::Type::kPlastic: return EvalPlastic(m, wo, wi);
        case Material::Type::kRoughPlastic: return EvalRoughPlastic(m, wo, wi);
        case Material::Type::kRoughDiffuse: return EvalRoughDiffuse(m, wo, wi);
        case Material::Type::kPhong: return EvalPhong(m, wo, wi);
        default: return Color(0.0f);
    }
}

float PdfOriented(const Material& m, const Vec3& wo, const Vec3& wi) {
    switch (m.type) {
        case Material::Type::kRoughConductor: return PdfRoughConductor(m, wo, wi);
        case Material::Type::kRoughDielectric: return PdfRoughDielectric(m, wo, wi);
        case Material::Type::kPlastic: return PdfPlastic(m, wo, wi);
        case Material::Type::kRoughPlastic: return PdfRoughPlastic(m, wo, wi);
        case Material::Type::kRoughDiffuse: return wi.z * kInvPi;
        case Material::Type::kPhong: return PdfPhong(m, wo, wi);
        default: return 0;
    }
}

// Orientation for the new models: reflection-only ones mirror a two-sided back onto the
// front and need both directions above it; transmissive ones take both sides as they are.
bool OrientNew(const Material& m, Vec3& wo, Vec3& wi) {
    if (!IsReflectionOnly(m)) return true;
    if (!Orient(m, wo, wi)) return false;
    return wo.z > 0 && wi.z > 0;
}

bool IsFoundationModel(const Material& m) {
    return m.type == Material::Type::kDiffuse || m.type == Material::Type::kConductor ||
           m.type == Material::Type::kDielectric;
}

// ---- Russian roulette (ContinuationProbability). -----------------------------------------

float UnmaskedContinuation(const Material& m) {
    switch (m.type) {
        case Material::Type::kDiffuse: return std::min(1.0f, MaxComponent(m.reflectance));
        case Material::Type::kConductor:
            return std::min(1.0f, MaxComponent(m.specular_reflectance));
        case Material::Type::kRoughConductor:
            return std::min(1.0f, MaxComponent(m.specular_reflectance));
        case Material::Type::kDielectric:
        case Material::Type::kRoughDielectric:
        case Material::Type::kThinDielectric:
            return std::min(1.0f, std::max(MaxComponent(m.specular_reflectance),
                                           MaxComponent(m.specular_transmittance)));
        case Material::Type::kPlastic:
        case Material::Type::kRoughPlastic:
            return std::min(1.0f, std::max(MaxComponent(m.specular_reflectance),
                                           MaxComponent(m.diffuse_reflectance)));
        case Material::Type::kRoughDiffuse: return std::min(1.0f, MaxComponent(m.reflectance));
        case Material::Type::kPhong:
            // The albedo is at most max(d + s) energy_scale (the lobe is normalised).
            return std::min(1.0f, m.energy_scale * MaxComponent(m.diffuse_reflectance +
                                                                m.specular_reflectance));
    }
    return 1.0f;
}

// ContinuationProbability from the parameters. A masked material survives always: its null
// lobe passes with weight one, and a value that followed the per-hit opacity would differ
// between a material and its per-hit copies (VCM compares the two when merging).
// Elsewhere: the largest weight the model's parameters allow.
float ContinuationOf(const Material& m) {
    if (m.IsMasked()) return 1.0f;
    return UnmaskedContinuation(m);
}
}  // namespace

void PrepareMaterial(Material& m) {
    using T = Material::Type;
    if (m.type == T::kRoughDielectric || m.type == T::kThinDielectric) m.twosided = true;
    if (m.type == T::kPlastic || m.type == T::kRoughPlastic) {
        const float d_mean = Mean(m.diffuse_reflectance), s_mean = Mean(m.specular_reflectance);
        m.specular_sampling_weight = d_mean + s_mean > 0 ? s_mean / (d_mean + s_mean) : 0.5f;
    }
    if (m.type == T::kPhong) {
        // Mitsuba 0.6 phong.cpp configure(): ensureEnergyConservation(specular, diffuse, 1)
        // scales both by 0.99 / max(d + s) when that maximum exceeds one; the lobe weight is
        // the luminance (Mitsuba 0.6's sRGB coefficients) of the averages. Both are ratios
        // or bounds of the unscaled reflectances, so energy_scale does not enter the weight.
        const float max_sum = MaxComponent(m.diffuse_reflectance + m.specular_reflectance);
        m.energy_scale = max_sum > 1 ? 0.99f / max_sum : 1.0f;
        const auto lum = [](const Color& c) {
            return c.x * 0.212671f + c.y * 0.715160f + c.z * 0.072169f;
        };
        const float d_lum = lum(m.diffuse_reflectance), s_lum = lum(m.specular_reflectance);
        m.specular_sampling_weight = d_lum + s_lum > 0 ? s_lum / (d_lum + s_lum) : 0.5f;
    }
    const float eta = Eta(m);
    if (m.type == T::kPlastic) m.internal_reflectance = FresnelDiffuseReflectance(1 / eta);
    if (m.type == T::kRoughPlastic) {
        // Mitsuba 3.9: t(mu) = eval_transmittance(mu, eta) at mu = i / (N - 1), and the
        // internal reflectance 2 * mean(R(mu, 1 / eta) mu), both for the rough coat.
        double internal = 0;
        for (int i = 0; i < kRoughTransmittanceRes; ++i) {
            const float mu = std::max(1e-6f, float(i) / float(kRoughTransmittanceRes - 1));
            const Vec3 w(std::sqrt(1 - mu * mu), 0, mu);
            m.external_transmittance[size_t(i)] = CoatTransmittance(m.distribution, w, eta);
            internal += double(CoatReflectance(m.distribution, w, 1 / eta) * mu);
        }
        m.internal_reflectance = float(2 * internal / kRoughTransmittanceRes);
    }
    m.continuation = ContinuationOf(m);
    m.prepared = true;
}

namespace {
// ---- Every model without its opacity mask. ----------------------------------------------

Color EvalUnmasked(const Material& m, const Vec3& wo_in, const Vec3& wi_in,
                   TransportMode mode) {
    if (!IsFoundationModel(m)) {
        Vec3 wo = wo_in, wi = wi_in;
        if (!OrientNew(m, wo, wi)) return Color(0.0f);
        return EvalOriented(m, wo, wi, mode);
    }
    if (m.type != Material::Type::kDiffuse) return Color(0.0f);
    Vec3 wo = wo_in, wi = wi_in;
    if (!Orient(m, wo, wi) || wi.z <= 0 || wo.z == 0) return Color(0.0f);
    return m.reflectance * kInvPi;
}

Color EvalUnmasked(const Material& m, const Vec3& wo_in, const Vec3& wi_in, float& pdf_dir,
                   float& pdf_rev, TransportMode mode) {
    pdf_dir = pdf_rev = 0;
    if (!IsFoundationModel(m)) {
        Vec3 wo = wo_in, wi = wi_in;
        if (!OrientNew(m, wo, wi)) return Color(0.0f);
        pdf_dir = PdfOriented(m, wo, wi);
        pdf_rev = PdfOriented(m, wi, wo);
        return EvalOriented(m, wo, wi, mode);
    }
    if (m.type != Material::Type::kDiffuse) return Color(0.0f);
    Vec3 wo = wo_in, wi = wi_in;
    if (!Orient(m, wo, wi) || wi.z <= 0 || wo.z <= 0) return Color(0.0f);
    pdf_dir = wi.z * kInvPi;
    pdf_rev = wo.z * kInvPi;
    return m.reflectance * kInvPi;
}

float PdfUnmasked(const Material& m, const Vec3& wo_in, const Vec3& wi_in) {
    if (!IsFoundationModel(m)) {
        Vec3 wo = wo_in, wi = wi_in;
        if (!OrientNew(m, wo, wi)) return 0;
        return PdfOriented(m, wo, wi);
    }
    if (m.type != Material::Type::kDiffuse) return 0;
    Vec3 wo = wo_in, wi = wi_in;
    if (!Orient(m, wo, wi) || wi.z <= 0 || wo.z == 0) return 0;
    return wi.z * kInvPi;
}

// Samples of the reflection-only new models, with wo already on the front (wo.z > 0).
BSDFSample SampleFront(const Material& m, const Vec3& wo, float u_lobe, float u1, float u2) {
    switch (m.type) {
        case Material::Type::kRoughConductor: return SampleRoughConductor(m, wo, u1, u2);
        case Material::Type::kPlastic: return SamplePlastic(m, wo, u_lobe, u1, u2);
        case Material::Type::kRoughPlastic: return SampleRoughPlastic(m, wo, u_lobe, u1, u2);
        case Material::Type::kPhong: return SamplePhong(m, wo, u_lobe, u1, u2);
        case Material::Type::kRoughDiffuse: {
            BSDFSample bs;
            const Vec3 wi = SampleCosineHemisphere(u1, u2);
            if (wi.z <= 0) return bs;
            bs.wi = wi;
            bs.pdfW = wi.z * kInvPi;
            bs.weight = EvalRoughDiffuse(m, wo, wi) * kPi;  // f cos / (cos / pi)
            return bs;
        }
        default: return BSDFSample{};
    }
}

// ---- dielectric (Mitsuba 3 dielectric.cpp): a delta material, both sides. ---------------
//
// Mitsuba 3 picks reflection with probability F and transmission with 1 - F whatever
// specular_reflectance and specular_transmittance are, and scales the chosen lobe's weight
// by them: with specular_transmittance = 0 (living-room-2's "zero-transmittance" glass) a
// fraction 1 - F of its samples carries zero weight and ends the path. We choose the lobe
// with ReflectProbability instead (as roughdielectric and thindielectric do): F when both
// scales are non-black, else the non-black lobe with probability 1. The expected weight of
// either lobe is the same as Mitsuba's (F R_s reflected, (1 - F) T_s transmitted), so the
// image is Mitsuba's; but no path is spent on a lobe that carries nothing (a light or camera
// sub-path that meets such glass is reflected, weight F R_s, instead of dying with
// probability 1 - F). The lobe probability is the same from both ends of the sample (F at
// |cos wo| equals F at |cos wi|, on either side of the interface), so the reverse pdf of
// bsdf.h's delta contract still equals pdfW.
BSDFSample SampleDielectric(const Material& m, const Vec3& wo, float u_lobe,
                            TransportMode mode) {
    BSDFSample bs;
    if (wo.z == 0) return bs;
    float cos_t, eta_it;
    const float F = FresnelDielectric(wo.z, Eta(m), cos_t, eta_it);
    const float P_r = ReflectProbability(m, F);
    bs.delta = true;
    if (u_lobe < P_r) {
        bs.wi = Vec3(-wo.x, -wo.y, wo.z);
        bs.pdfW = P_r;
        bs.weight = m.specular_reflectance * (F / P_r);  // R_s with both lobes on
        return bs;
    }
    if (F >= 1) return BSDFSample{};  // total internal reflection: nothing is transmitted
    // Refraction: wi = -wo / eta_it + (cos_i / eta_it + cos_t) n, with signs that keep wi
    // on the other side.
    const float inv = 1 / eta_it;
    bs.wi = Vec3(-wo.x * inv, -wo.y * inv, cos_t);
    bs.pdfW = 1 - P_r;
    // T_s (1 - F) / (1 - P_r), and radiance is compressed into the denser medium.
    const float scale = mode == TransportMode::kRadiance ? inv * inv : 1.0f;
    bs.weight = m.specular_transmittance * ((1 - F) / (1 - P_r) * scale);
    return bs;
}

BSDFSample SampleUnmasked(const Material& m, const Vec3& wo, float u_lobe, float u1, float u2,
                          TransportMode mode) {
    BSDFSample bs;
    switch (m.type) {
        case Material::Type::kRoughDielectric:
            return SampleRoughDielectric(m, wo, u_lobe, u1, u2, mode);
        case Material::Type::kThinDielectric: return SampleThinDielectric(m, wo, u_lobe);
        case Material::Type::kRoughConductor:
        case Material::Type::kPlastic:
        case Material::Type::kRoughPlastic:
        case Material::Type::kRoughDiffuse:
        case Material::Type::kPhong: {
            if (wo.z == 0 || (wo.z < 0 && !m.twosided)) return bs;
            const bool back = wo.z < 0;
            bs = SampleFront(m, back ? Vec3(wo.x, wo.y, -wo.z) : wo, u_lobe, u1, u2);
            if (back) bs.wi.z = -bs.wi.z;
            return bs;
        }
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
        case Material::Type::kDielectric: return SampleDielectric(m, wo, u_lobe, mode);
    }
    return bs;
}

}  // namespace

// ---- The public entry points: the opacity mask (Mitsuba 3 mask.cpp) around every model. --
// Eval and the pdfs are the model's times the opacity o (exact, and free, for o = 1).

Color EvalBSDF(const Material& m, const Vec3& wo, const Vec3& wi, TransportMode mode) {
    return EvalUnmasked(m, wo, wi, mode) * m.opacity;
}

Color EvalBSDF(const Material& m, const Vec3& wo, const Vec3& wi, float& pdf_dir,
               float& pdf_rev, TransportMode mode) {
    const Color f = EvalUnmasked(m, wo, wi, pdf_dir, pdf_rev, mode);
    pdf_dir *= m.opacity;
    pdf_rev *= m.opacity;
    return f * m.opacity;
}

float ContinuationProbability(const Material& m) {
    return m.prepared ? m.continuation : ContinuationOf(m);
}

float PdfBSDF(const Material& m, const Vec3& wo, const Vec3& wi) {
    return PdfUnmasked(m, wo, wi) * m.opacity;
}

BSDFSample SampleBSDF(const Material& m, const Vec3& wo, float u_lobe, float u1, float u2,
                      TransportMode mode) {
    const float o = m.opacity;
    if (o >= 1) return SampleUnmasked(m, wo, u_lobe, u1, u2, mode);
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
    BSDFSample bs = SampleUnmasked(m, wo, u_model, u1, u2, mode);
    bs.pdfW *= o;  // weight: o f |cos| / (o pdf), the model's own
    return bs;
}

}  // namespace lumenfarm
