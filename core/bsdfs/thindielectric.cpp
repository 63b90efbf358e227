#include "core/bsdfs/thindielectric.h"

namespace lumenfarm {

BSDFSample ThinDielectric::Sample(const Vec3& wo, float u_lobe, float, float,
                                  TransportMode) const {
    BSDFSample bs;
    if (wo.z == 0) return bs;
    // Infinitely many bounces inside the slab: R' = R + T^2 R / (1 - R^2) (a geometric
    // series of internal reflections), T' = 1 - R'; the ray leaves unrefracted.
    float R = Fresnel(std::fabs(wo.z), Eta());
    const float T = 1 - R;
    if (R < 1) R += T * T * R / (1 - R * R);
    const float P_r = ReflectProbability(specular_reflectance, specular_transmittance, R);
    bs.delta = true;
    if (u_lobe < P_r) {
        bs.wi = Vec3(-wo.x, -wo.y, wo.z);
        bs.pdfW = P_r;
        bs.weight = specular_reflectance * (R / P_r);
    } else {
        bs.wi = -wo;
        bs.pdfW = 1 - P_r;
        bs.weight = specular_transmittance * ((1 - R) / (1 - P_r));
    }
    return bs;
}

}  // namespace lumenfarm
