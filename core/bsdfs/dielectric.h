// dielectric: a smooth dielectric interface, ideal reflection and refraction weighted by
// the Fresnel reflectance F (Mitsuba 3 dielectric.cpp). A delta model: Eval and Pdf are
// zero, and a sample picks one of the two lobes.
//
// Parameters
//   int_ior                 interior IOR, default 1.5046 (Mitsuba's bk7)
//   ext_ior                 exterior IOR, default 1.000277 (air); eta = int_ior / ext_ior
//   specular_reflectance    RGB scale of the reflected part F, in [0, 1], default 1
//   specular_transmittance  RGB scale of the refracted part 1 - F, in [0, 1], default 1
// Transmissive: both sides, the normal pointing to the exterior.
//
// Mitsuba 3 picks reflection with probability F and transmission with 1 - F whatever
// specular_reflectance and specular_transmittance are, and scales the chosen lobe's
// weight by them: with specular_transmittance = 0 (living-room-2's "zero-transmittance"
// glass) a fraction 1 - F of its samples carries zero weight and ends the path. We choose
// the lobe with ReflectProbability instead (as roughdielectric and thindielectric do): F
// when both scales are non-black, else the non-black lobe with probability 1. The
// expected weight of either lobe is the same as Mitsuba's (F R_s reflected, (1 - F) T_s
// transmitted), so the image is Mitsuba's; but no path is spent on a lobe that carries
// nothing (a light or camera sub-path that meets such glass is reflected, weight F R_s,
// instead of dying with probability 1 - F). The lobe probability is the same from both
// ends of the sample (F at |cos wo| equals F at |cos wi|, on either side of the
// interface), so the reverse pdf of bsdf.h's delta contract still equals pdfW.
#pragma once

#include <algorithm>

#include "core/bsdfs/common.h"

namespace lumenfarm {

// The parameters dielectric and thindielectric share (above); each adds its Sample.
struct SmoothInterface {
    float int_ior = 1.5046f, ext_ior = 1.000277f;
    Color specular_reflectance{1.0f};
    Color specular_transmittance{1.0f};

    float Eta() const { return int_ior / ext_ior; }
    float AlbedoBound() const {
        return AlbedoBoundOf(specular_reflectance, specular_transmittance);
    }
};

struct Dielectric : SmoothInterface {
    static constexpr bool kDelta = true, kTransmissive = true;

    BSDFSample Sample(const Vec3& wo, float u_lobe, float u1, float u2,
                      TransportMode mode) const;
};

}  // namespace lumenfarm
