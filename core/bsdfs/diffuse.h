// diffuse: the ideal Lambertian reflector (Mitsuba 3 diffuse.cpp), f = reflectance / pi.
//
// Parameters
//   reflectance   RGB albedo in [0, 1], default 0.5; may be a texture.
// Reflection only (Material applies `twosided`); sampled by the cosine hemisphere, so a
// sample's weight is the reflectance itself.
#pragma once

#include <algorithm>

#include "core/bsdfs/common.h"

namespace lumenfarm {

struct Diffuse {
    static constexpr bool kDelta = false, kTransmissive = false;

    Color reflectance{0.5f};

    // The parameter a reflectance texture gives (core/bsdf.h, "Textures").
    Color& TexturedReflectance() { return reflectance; }

    // wo.z > 0 and wi.z > 0.
    Color Eval(const Vec3&, const Vec3&, TransportMode) const {
        return reflectance * kInvPi;
    }
    float Pdf(const Vec3&, const Vec3& wi) const { return wi.z * kInvPi; }
    // wo.z > 0.
    BSDFSample Sample(const Vec3&, float, float u1, float u2, TransportMode) const {
        BSDFSample bs;
        const Vec3 wi = SampleCosineHemisphere(u1, u2);
        if (wi.z <= 0) return bs;
        bs.pdfW = wi.z * kInvPi;
        bs.wi = wi;
        bs.weight = reflectance;  // (R / pi) cos / (cos / pi)
        return bs;
    }
    float AlbedoBound() const { return std::min(1.0f, MaxComponent(reflectance)); }
};

}  // namespace lumenfarm
