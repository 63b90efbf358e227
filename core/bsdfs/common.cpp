#include "core/bsdfs/common.h"

#include <algorithm>

namespace lumenfarm {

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
    if (eta < 1) return -1.4399f * eta * eta + 0.7099f * eta + 0.6681f + 0.0636f / eta;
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

}  // namespace lumenfarm
