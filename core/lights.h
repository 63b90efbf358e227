// Emitters and their sampling for next-event estimation.
//
// Three kinds, exactly those the scenes use: area emission from the front side of a shape
// (each triangle, or a whole sphere, is one light element), point lights (deltas, for
// analytic tests) and the background at infinity (envmap.h; one element: an environment
// map or a baked sky, a sun disk, or both, as one emitter). One discrete distribution
// over all elements, proportional to emitted power (area x pi x luminance of radiance for
// area elements, 4 pi x luminance of intensity for points), picks an element; a point on
// it is then chosen uniformly by area. The pdf of reaching an area element by any other
// means (BSDF sampling, for MIS) is available per element, so the two strategies can be
// weighed against each other (Veach, ch. 9).
#pragma once

#include <cstdint>
#include <vector>

#include "core/accel.h"
#include "core/envmap.h"
#include "core/shape.h"

namespace lumenfarm {

struct PointLight {
    Vec3 position;
    Color intensity;
};

// A point chosen on a light, seen from a reference point.
struct LightSample {
    Vec3 p, p_error,
        n;     // point on the light, its error bound and unit normal (0 for delta)
    Color Le;  // radiance (area) or intensity (point) towards the reference point
    Vec3 wi;   // unit direction from the reference point to p
    float dist = 0;
    float pdfW = 0;  // solid-angle pdf at the reference point (incl. element choice)
    float emission_pdfW =
        0;                // pdf that emission sampling makes this point and direction
                          // (area measure for the point, solid angle for the direction)
    float cos_light = 1;  // cosine at the light (1 for a point light)
    bool delta = false;
    bool infinite = false;  // the environment: wi is all there is (p, dist are nominal)
    bool valid() const { return pdfW > 0; }
};

// A light path's first vertex, from emission sampling (used by light tracing, BPT, VCM).
struct EmissionSample {
    Vec3 p, p_error, n;       // n = 0 for a point light
    Vec3 w;                   // emitted direction
    Color Le_cos;             // Le cos(theta) for area lights, intensity for point lights
    float emission_pdfW = 0;  // pdfA(point) x pdfW(direction), incl. element choice
    float direct_pdfA = 0;  // pdf of the point under Sample (area measure; 1 for deltas)
    float cos_light = 1;
    bool delta = false;
    bool infinite = false;  // from the environment: no distance on the first segment
    bool valid() const { return emission_pdfW > 0; }
};

// The pdfs of an emitter point found by a camera path, for MIS.
struct EmitterPdfs {
    float direct_pdfA = 0;  // pdf of choosing this point by LightSet::Sample (area)
    float emission_pdfW =
        0;  // pdf of emitting from it towards the path (area x solid angle)
};

class Distribution1D {
  public:
    Distribution1D() = default;
    explicit Distribution1D(const std::vector<double>& weights);
    // Index whose CDF interval holds u, and its probability.
    size_t Sample(float u, float& prob) const;
    float Probability(size_t i) const { return prob_[i]; }
    size_t size() const { return prob_.size(); }
    double total() const { return total_; }

  private:
    std::vector<double> cdf_;
    std::vector<float> prob_;
    // A guide table (Chen and Asau's cutpoint method): guide_[b] is the first index whose
    // CDF exceeds b / size(), so Sample searches only the entries between two guides, a
    // few at most, instead of the whole CDF (a cache miss per step for thousands of
    // emitter triangles). It finds the index the search of the whole CDF would.
    std::vector<uint32_t> guide_;
    static constexpr size_t kUnguided = 16;  // sizes searched without the guides
    double total_ = 0;
};

class LightSet {
  public:
    // `env` may be null; `scene_bounds` places the environment's emission disk.
    LightSet(const std::vector<Shape>& shapes, const std::vector<PointLight>& points,
             const EnvMap* env = nullptr, const Bounds3& scene_bounds = Bounds3());

    bool empty() const { return dist_.size() == 0; }
    LightSample Sample(const Vec3& ref, float u_select, float u1, float u2) const;
    // Emission: an element, a point on it uniformly by area, and a cosine-weighted
    // direction about its normal (uniform sphere for point lights).
    EmissionSample Emit(float u_select, float u1, float u2, float u3, float u4) const;
    // Pdfs of reaching point p (normal n) of primitive `prim` of emissive shape `shape`,
    // leaving it in direction w (towards the previous path vertex).
    EmitterPdfs Pdfs(int shape, uint32_t prim, const Vec3& n, const Vec3& w) const;

    // Solid-angle pdf that Sample picks the light point `p` on primitive `prim` of
    // emissive shape `shape` from `ref` (for MIS of BSDF-sampled hits on emitters).
    float PdfW(int shape, uint32_t prim, const Vec3& ref, const Vec3& p,
               const Vec3& n) const;

    // The environment, if any: its radiance towards -w (seen looking along w), and the
    // pdfs of Sample choosing direction w (solid angle, incl. element choice) and of Emit
    // making a ray that arrives along -w (that times the emission disk's 1 / (pi R^2)).
    const EnvMap* env() const { return env_; }
    Color EnvRadiance(const Vec3& w) const { return env_ ? env_->Eval(w) : Color(0.0f); }
    float EnvPdfW(const Vec3& w) const;
    float EnvEmissionPdfW(const Vec3& w) const { return EnvPdfW(w) * inv_disk_area_; }

  private:
    // One cache line: Sample reads one element at random per shading point.
    struct alignas(64) Element {
        int shape = -1;  // -1: point light `prim`; -2: the environment
        uint32_t prim = 0;
        float area = 0;
        // Triangles: p0 and the edges to p1, p2, the unit normal and the error bound
        // (isotropic: TriangleError's), kept so that sampling a point is a few
        // multiply-adds.
        Vec3 p0, e1, e2, n;
        float error = 0;
    };
    static_assert(sizeof(Element) == 64);
    const std::vector<Shape>& shapes_;
    const std::vector<PointLight>& points_;
    std::vector<Element> elements_;
    void SamplePoint(const Element& e, float u1, float u2, Vec3& p, Vec3& p_error,
                     Vec3& n) const;
    std::vector<size_t> first_element_;  // per shape: index of its first element
    Distribution1D dist_;
    const EnvMap* env_ = nullptr;
    size_t env_element_ = 0;
    Vec3 scene_center_;
    float scene_radius_ = 1, inv_disk_area_ = 1;
};

// Radiance leaving an emissive surface at a point with unit normal n towards direction w.
inline Color EmittedRadiance(const Shape& s, const Vec3& n, const Vec3& w) {
    return Dot(n, w) > 0 ? s.radiance : Color(0.0f);
}

}  // namespace lumenfarm
