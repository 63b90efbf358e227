// thindielectric: both interfaces of a thin slab, a window pane (Mitsuba 3
// thindielectric.cpp): the internal reflections are summed, R' = R + T^2 R / (1 - R^2),
// and the transmitted ray leaves unrefracted. A delta model: Eval and Pdf are zero.
//
// Parameters
//   int_ior, ext_ior        the slab's and the surrounding IOR, defaults 1.5046, 1.000277
//   specular_reflectance    RGB scale of the reflected part, in [0, 1], default 1
//   specular_transmittance  RGB scale of the transmitted part, in [0, 1], default 1
// Transmissive: both sides. The lobe is chosen as dielectric's (ReflectProbability).
#pragma once

#include "core/bsdfs/dielectric.h"

namespace lumenfarm {

// Its parameters are dielectric's (SmoothInterface).
struct ThinDielectric : SmoothInterface {
    static constexpr bool kDelta = true, kTransmissive = true;

    BSDFSample Sample(const Vec3& wo, float u_lobe, float u1, float u2,
                      TransportMode mode) const;
};

}  // namespace lumenfarm
