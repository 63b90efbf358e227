#include "core/microfacet.h"

namespace lumenfarm {

Vec3 MicrofacetDistribution::Sample(const Vec3& w, float u1, float u2) const {
    const float phi = 2 * kPi * u2;
    if (type == MicrofacetType::kBeckmann) {
        // tan^2 theta_m = -alpha^2 log(1 - u1) inverts the CDF of D cos [Walter (28)].
        const float t2 = -alpha * alpha * std::log(std::max(1 - u1, 1e-30f));
        const float c = 1 / std::sqrt(1 + t2), s = std::sqrt(std::max(0.0f, 1 - c * c));
        return {s * std::cos(phi), s * std::sin(phi), c};
    }
    // Heitz 2018, listing 1: stretch w to the hemisphere configuration, sample a
    // projected disk whose upper half is warped by the visible fraction, unstretch.
    const Vec3 vh = Normalize(Vec3(alpha * w.x, alpha * w.y, w.z));
    const float len2 = vh.x * vh.x + vh.y * vh.y;
    const Vec3 t1 = len2 > 0 ? Vec3(-vh.y, vh.x, 0) / std::sqrt(len2) : Vec3(1, 0, 0);
    const Vec3 t2 = Cross(vh, t1);
    const float r = std::sqrt(u1);
    const float p1 = r * std::cos(phi);
    float p2 = r * std::sin(phi);
    const float s = 0.5f * (1 + vh.z);
    p2 = (1 - s) * std::sqrt(std::max(0.0f, 1 - p1 * p1)) + s * p2;
    const Vec3 nh =
        t1 * p1 + t2 * p2 + vh * std::sqrt(std::max(0.0f, 1 - p1 * p1 - p2 * p2));
    return Normalize(Vec3(alpha * nh.x, alpha * nh.y, std::max(1e-7f, nh.z)));
}

float MicrofacetDistribution::Pdf(const Vec3& w, const Vec3& m) const {
    if (type == MicrofacetType::kBeckmann) return D(m) * std::max(0.0f, m.z);
    // D_w(m) = G1(w, m) max(0, w.m) D(m) / cos w [Heitz 2018, eq. 1].
    if (w.z <= 0) return 0;
    return G1(w, m) * std::max(0.0f, Dot(w, m)) * D(m) / w.z;
}

}  // namespace lumenfarm
