#include "core/lights.h"

#include <algorithm>
#include <cassert>

#include "core/bsdf.h"

namespace lumenfarm {

Distribution1D::Distribution1D(const std::vector<double>& weights) {
    cdf_.resize(weights.size());
    prob_.resize(weights.size());
    double sum = 0;
    for (size_t i = 0; i < weights.size(); ++i) {
        sum += weights[i];
        cdf_[i] = sum;
    }
    total_ = sum;
    for (size_t i = 0; i < weights.size(); ++i) {
        cdf_[i] /= sum;
        prob_[i] = float(weights[i] / sum);
    }
    if (!cdf_.empty()) cdf_.back() = 1.0;
    const size_t n = cdf_.size();
    guide_.resize(n + 1);
    size_t i = 0;
    for (size_t b = 0; b <= n; ++b) {
        const double edge = double(b) / double(n);
        while (i < n && !(cdf_[i] > edge)) ++i;
        guide_[b] = uint32_t(i);
    }
}

size_t Distribution1D::Sample(float u, float& prob) const {
    assert(!cdf_.empty());
    const size_t n = cdf_.size();
    const double du = double(u);
    // The first entry whose CDF exceeds u lies between the guides of u's bucket; one
    // bucket more each side covers the rounding of u * size() and of the edges. A few
    // entries are searched whole (cheaper than reading the guides).
    size_t lo = 0, hi = n;
    if (n > kUnguided) {
        const size_t b = size_t(std::clamp(du * double(n), 0.0, double(n)));
        lo = guide_[b > 0 ? b - 1 : 0];
        hi = std::min(n, size_t(guide_[std::min(n, b + 2)]) + 1);
    }
    auto it =
        std::upper_bound(cdf_.begin() + ptrdiff_t(lo), cdf_.begin() + ptrdiff_t(hi), du);
    size_t i = std::min(size_t(it - cdf_.begin()), n - 1);
    // Skip zero-probability entries that an upper_bound can land on only at u == cdf.
    while (prob_[i] == 0 && i + 1 < prob_.size()) ++i;
    prob = prob_[i];
    return i;
}

LightSet::LightSet(const std::vector<Shape>& shapes,
                   const std::vector<PointLight>& points, const EnvMap* env,
                   const Bounds3& scene_bounds)
    : shapes_(shapes), points_(points), env_(env) {
    if (!scene_bounds.Empty()) {
        scene_center_ = (scene_bounds.lo + scene_bounds.hi) * 0.5f;
        scene_radius_ = std::max(1e-6f, 0.5f * Length(scene_bounds.Diagonal()) * 1.001f);
    }
    inv_disk_area_ = 1 / (kPi * scene_radius_ * scene_radius_);
    std::vector<double> weights;
    first_element_.assign(shapes.size(), 0);
    for (size_t si = 0; si < shapes.size(); ++si) {
        const Shape& s = shapes[si];
        first_element_[si] = elements_.size();
        if (!s.emissive()) continue;
        const double lum = std::max(1e-6, double(Luminance(s.radiance)));
        for (uint32_t p = 0; p < s.primitive_count(); ++p) {
            const float area = PrimitiveArea(s, p);
            Element el{int(si), p, area, {}, {}, {}, {}, 0};
            if (s.kind == Shape::Kind::kMesh) {
                Vec3 p0, p1, p2;
                TriangleVertices(s, p, p0, p1, p2);
                el.p0 = p0;
                el.e1 = p1 - p0;
                el.e2 = p2 - p0;
                el.n = Normalize(Cross(el.e1, el.e2));
                el.error = TriangleError(p0, p1, p2).x;
            }
            elements_.push_back(el);
            weights.push_back(double(area) * kPi * lum);
        }
    }
    for (size_t i = 0; i < points.size(); ++i) {
        elements_.push_back({-1, uint32_t(i), 0, {}, {}, {}, {}, 0});
        weights.push_back(4 * kPi *
                          std::max(1e-6, double(Luminance(points[i].intensity))));
    }
    if (env_) {
        // Power through the scene's bounding disk: pi R^2 times the mean radiance times
        // pi.
        env_element_ = elements_.size();
        elements_.push_back({-2, 0, 0, {}, {}, {}, {}, 0});
        weights.push_back(std::max(1e-6, double(env_->Power()) / 4 * double(kPi) *
                                             double(scene_radius_) * scene_radius_));
    }
    if (!weights.empty()) dist_ = Distribution1D(weights);
}

float LightSet::EnvPdfW(const Vec3& w) const {
    if (!env_) return 0;
    return dist_.Probability(env_element_) * env_->PdfW(w);
}

LightSample LightSet::Sample(const Vec3& ref, float u_select, float u1, float u2) const {
    LightSample ls;
    if (empty()) return ls;
    float prob;
    const Element& e = elements_[dist_.Sample(u_select, prob)];
    if (e.shape == -2) {
        float pdf;
        ls.wi = env_->Sample(u1, u2, pdf);
        if (!(pdf > 0)) return ls;
        ls.Le = env_->Eval(ls.wi);
        ls.dist = 2 * (scene_radius_ + Length(ref - scene_center_));
        ls.p = ref + ls.wi * ls.dist;
        ls.n = -ls.wi;
        ls.pdfW = prob * pdf;
        ls.emission_pdfW = ls.pdfW * inv_disk_area_;
        ls.cos_light = 1;
        ls.infinite = true;
        return ls;
    }
    if (e.shape < 0) {
        const PointLight& pl = points_[e.prim];
        const Vec3 d = pl.position - ref;
        const float d2 = LengthSquared(d);
        if (d2 == 0) return ls;
        ls.p = pl.position;
        ls.dist = std::sqrt(d2);
        ls.wi = d / ls.dist;
        // The intensity arrives as irradiance I / r^2; folding 1 / r^2 into the pdf keeps
        // the estimator f Le cos / pdfW the same as for area lights.
        ls.Le = pl.intensity;
        ls.pdfW = prob * d2;
        ls.emission_pdfW = prob * (0.25f * kInvPi);
        ls.delta = true;
        return ls;
    }
    const Shape& s = shapes_[size_t(e.shape)];
    SamplePoint(e, u1, u2, ls.p, ls.p_error, ls.n);
    const Vec3 d = ls.p - ref;
    const float d2 = LengthSquared(d);
    if (d2 == 0) return ls;
    ls.dist = std::sqrt(d2);
    ls.wi = d / ls.dist;
    const float cos_l = -Dot(ls.n, ls.wi);
    if (cos_l <= 0)
        return ls;  // the back of an emitter: no light, pdf 0 marks it invalid
    ls.Le = s.radiance;
    ls.pdfW = prob / e.area * d2 / cos_l;
    ls.emission_pdfW = prob / e.area * cos_l * kInvPi;
    ls.cos_light = cos_l;
    return ls;
}

// A point uniformly by area on a light element, its error bound and normal.
void LightSet::SamplePoint(const Element& e, float u1, float u2, Vec3& p, Vec3& p_error,
                           Vec3& n) const {
    const Shape& s = shapes_[size_t(e.shape)];
    if (s.kind == Shape::Kind::kMesh) {
        // Uniform point on the triangle: b0 = 1 - sqrt(u1), b1 = u2 sqrt(u1), b2 = 1 - b0
        // - b1.
        const float su = std::sqrt(u1);
        const float b1 = u2 * su, b2 = su - b1;
        p = e.p0 + e.e1 * b1 + e.e2 * b2;
        p_error = Vec3(e.error);
        n = e.n;
    } else {
        const Vec3 d = SampleUniformSphere(u1, u2);
        p = s.center + d * s.radius;
        p_error = SphereError(s.center, s.radius);
        n = s.flip_normals ? -d : d;
    }
}

EmissionSample LightSet::Emit(float u_select, float u1, float u2, float u3,
                              float u4) const {
    EmissionSample es;
    if (empty()) return es;
    float prob;
    const Element& e = elements_[dist_.Sample(u_select, prob)];
    if (e.shape == -2) {
        // A direction w towards the environment; the ray arrives along -w through a point
        // chosen uniformly on the scene's bounding disk facing w.
        float pdf;
        const Vec3 w = env_->Sample(u3, u4, pdf);
        if (!(pdf > 0)) return es;
        const float r = std::sqrt(u1), phi = 2 * kPi * u2;
        const Frame f(w);
        es.p =
            scene_center_ +
            (w + f.s * (r * std::cos(phi)) + f.t * (r * std::sin(phi))) * scene_radius_;
        es.w = -w;
        es.Le_cos = env_->Eval(w);
        es.direct_pdfA = prob * pdf;  // solid angle: the first segment has no distance
        es.emission_pdfW = es.direct_pdfA * inv_disk_area_;
        es.cos_light = 1;
        es.infinite = true;
        return es;
    }
    if (e.shape < 0) {
        const PointLight& pl = points_[e.prim];
        es.p = pl.position;
        es.w = SampleUniformSphere(u3, u4);
        es.Le_cos = pl.intensity;
        es.emission_pdfW = prob * (0.25f * kInvPi);
        es.direct_pdfA = prob;  // a delta in position: only its discrete choice remains
        es.delta = true;
        return es;
    }
    const Shape& s = shapes_[size_t(e.shape)];
    SamplePoint(e, u1, u2, es.p, es.p_error, es.n);
    const Vec3 local = SampleCosineHemisphere(u3, u4);
    if (local.z <= 0) return es;
    es.w = Frame(es.n).ToWorld(local);
    es.cos_light = local.z;
    es.Le_cos = s.radiance * local.z;
    es.direct_pdfA = prob / e.area;
    es.emission_pdfW = es.direct_pdfA * local.z * kInvPi;
    return es;
}

EmitterPdfs LightSet::Pdfs(int shape, uint32_t prim, const Vec3& n, const Vec3& w) const {
    EmitterPdfs out;
    const Shape& s = shapes_[size_t(shape)];
    if (!s.emissive()) return out;
    const size_t idx =
        first_element_[size_t(shape)] + (s.kind == Shape::Kind::kMesh ? prim : 0);
    out.direct_pdfA = dist_.Probability(idx) / elements_[idx].area;
    out.emission_pdfW = out.direct_pdfA * std::max(0.0f, Dot(n, w)) * kInvPi;
    return out;
}

float LightSet::PdfW(int shape, uint32_t prim, const Vec3& ref, const Vec3& p,
                     const Vec3& n) const {
    const Shape& s = shapes_[size_t(shape)];
    if (!s.emissive()) return 0;
    const size_t idx =
        first_element_[size_t(shape)] + (s.kind == Shape::Kind::kMesh ? prim : 0);
    const Vec3 d = p - ref;
    const float d2 = LengthSquared(d);
    const float cos_l = std::fabs(Dot(n, d)) / std::sqrt(d2);
    if (cos_l == 0) return 0;
    return dist_.Probability(idx) / elements_[idx].area * d2 / cos_l;
}

}  // namespace lumenfarm
