#include "core/envmap.h"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace lumenfarm {

namespace {
constexpr double kPiD = 3.14159265358979323846;

Vec3 Apply(const double m[3][3], const Vec3& v) {
    return {float(m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z),
            float(m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z),
            float(m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z)};
}

// Index i with cdf[i] <= u < cdf[i + 1] (cdf has n + 1 entries from 0 to 1).
size_t FindInterval(const float* cdf, size_t n, float u) {
    const float* it = std::upper_bound(cdf, cdf + n + 1, u);
    const size_t i = size_t(it - cdf);
    return std::min(i == 0 ? 0 : i - 1, n - 1);
}
}  // namespace

EnvMap::EnvMap(int width, int height, std::vector<float> rgb, const Transform& to_world,
               float scale)
    : width_(width), height_(height), rgb_(std::move(rgb)), scale_(scale) {
    assert(width >= 2 && height >= 3);
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
            to_world_[r][c] = to_world.m[r][c];
            to_local_[c][r] = to_world.m[r][c];  // a rotation's inverse is its transpose
        }

    // Cell weights: luminance at the cell centre times sin(theta), with a floor.
    const size_t W = size_t(width), H = size_t(height);
    std::vector<double> w(W * H);
    double total = 0, lum_sum = 0;
    for (size_t j = 0; j < H; ++j) {
        const double v = (double(j) + 0.5) / double(H);
        const double sin_theta = std::sin(v * kPiD);
        for (size_t i = 0; i < W; ++i) {
            const double lum =
                std::max(0.0f, Luminance(EvalUV((float(i) + 0.5f) / float(W), float(v))));
            w[j * W + i] = lum * sin_theta;
            total += w[j * W + i];
            lum_sum += lum * sin_theta;
        }
    }
    // Mean radiance over the sphere: sum L sin(theta) dtheta dphi / 4 pi.
    const double mean =
        lum_sum * (kPiD / double(H)) * (2 * kPiD / double(W)) / (4 * kPiD);
    image_power_ = float(4 * kPiD * mean);
    const double floor = total > 0 ? 1e-3 * total / double(W * H) : 1.0;
    total = 0;
    for (size_t j = 0; j < H; ++j) {
        const double sin_theta = std::sin((double(j) + 0.5) / double(H) * kPiD);
        for (size_t i = 0; i < W; ++i) {
            w[j * W + i] += floor * sin_theta;
            total += w[j * W + i];
        }
    }
    row_cdf_.assign(H + 1, 0);
    col_cdf_.assign(H * (W + 1), 0);
    cell_pdf_.assign(W * H, 0);
    double acc = 0;
    for (size_t j = 0; j < H; ++j) {
        double row = 0;
        for (size_t i = 0; i < W; ++i) row += w[j * W + i];
        double c = 0;
        for (size_t i = 0; i < W; ++i) {
            col_cdf_[j * (W + 1) + i] = float(c / row);
            c += w[j * W + i];
            // pdf in uv space: probability of the cell over its area 1 / (W H).
            cell_pdf_[j * W + i] = float(w[j * W + i] / total * double(W * H));
        }
        col_cdf_[j * (W + 1) + W] = 1;
        row_cdf_[j] = float(acc / total);
        acc += row;
    }
    row_cdf_[H] = 1;
}

Color EnvMap::EvalUV(float u, float v) const {
    // Mitsuba's lookup: shift by half a texel in u, wrap, scale to (W, H - 1) and blend
    // the four neighbours (column W is column 0 again).
    u -= 0.5f / float(width_);
    u -= std::floor(u);
    const float x = u * float(width_), y = v * float(height_ - 1);
    const int x0 = std::min(int(x), width_ - 1), y0 = std::clamp(int(y), 0, height_ - 2);
    const float fx = x - float(x0), fy = y - float(y0);
    const int x1 = (x0 + 1) % width_;
    const Color top = Texel(x0, y0) * (1 - fx) + Texel(x1, y0) * fx;
    const Color bottom = Texel(x0, y0 + 1) * (1 - fx) + Texel(x1, y0 + 1) * fx;
    return (top * (1 - fy) + bottom * fy) * scale_;
}

EnvMap::EnvMap() = default;

void EnvMap::SetSun(const Vec3& direction, double angular_radius, const Color& radiance) {
    assert(angular_radius > 0 && angular_radius < kPiD / 2);
    sun_dir_ = Normalize(direction);
    sun_frame_ = Frame(sun_dir_);
    sun_radiance_ = radiance;
    // 1 - cos r = 2 sin^2(r / 2), free of cancellation for tiny radii.
    const double h = std::sin(0.5 * angular_radius);
    sun_one_minus_cos_ = 2 * h * h;
    sun_chord2_ = float(4 * h * h);
    sun_solid_angle_ = 2 * kPiD * sun_one_minus_cos_;
    sun_power_ = float(std::max(0.0, double(Luminance(radiance))) * sun_solid_angle_);
    // The mixture weight by power, kept away from 0 and 1 while both parts exist.
    if (!has_image()) {
        p_sun_ = 1;
    } else {
        const double total = double(sun_power_) + double(image_power_);
        p_sun_ =
            float(std::clamp(total > 0 ? double(sun_power_) / total : 0.5, 0.1, 0.9));
    }
}

Color EnvMap::Eval(const Vec3& w) const {
    Color L = has_image() ? ImageEval(w) : Color(0.0f);
    if (has_sun() && InSun(w)) L += sun_radiance_;
    return L;
}

Vec3 EnvMap::Sample(float u1, float u2, float& pdfW) const {
    Vec3 w;
    if (has_sun() && u1 < p_sun_) {
        // Uniform in the cone: 1 - cos(theta) = c uniform in [0, 1 - cos r], so
        // sin^2(theta) = c (2 - c); w - s is formed first so that w keeps the small
        // offset.
        const double c = double(std::min(u1 / p_sun_, 1.0f)) * sun_one_minus_cos_;
        const double sin_theta = std::sqrt(std::max(0.0, c * (2 - c)));
        const double phi = 2 * kPiD * double(u2);
        const Vec3 offset = sun_frame_.s * float(sin_theta * std::cos(phi)) +
                            sun_frame_.t * float(sin_theta * std::sin(phi)) -
                            sun_dir_ * float(c);
        w = sun_dir_ + offset;
    } else {
        if (!has_image()) {
            pdfW = 0;
            return Vec3(0, 1, 0);
        }
        const float u =
            has_sun() ? std::min((u1 - p_sun_) / (1 - p_sun_), 0.99999994f) : u1;
        bool ok;
        w = ImageSample(u, u2, ok);
        if (!ok) {
            pdfW = 0;
            return w;
        }
    }
    // The pdf of the direction as PdfW sees it: a sample that rounding puts across a cell
    // or cone boundary then still gets the pdf that MIS will use for the same direction.
    pdfW = PdfW(w);
    return w;
}

float EnvMap::PdfW(const Vec3& w) const {
    float pdf = 0;
    if (has_image()) pdf = (1 - p_sun_) * ImagePdfW(w);
    if (has_sun() && InSun(w)) pdf += float(double(p_sun_) / sun_solid_angle_);
    return pdf;
}

Color EnvMap::ImageEval(const Vec3& w) const {
    const Vec3 d = Apply(to_local_, w);
    float u = std::atan2(d.x, -d.z) * float(0.5 / kPiD);
    u -= std::floor(u);
    const float v = std::acos(std::clamp(d.y, -1.0f, 1.0f)) * float(1 / kPiD);
    return EvalUV(u, v);
}

Vec3 EnvMap::ImageSample(float u1, float u2, bool& ok) const {
    const size_t W = size_t(width_), H = size_t(height_);
    const size_t j = FindInterval(row_cdf_.data(), H, u1);
    const float row_lo = row_cdf_[j], row_hi = row_cdf_[j + 1];
    const float v =
        (float(j) +
         std::clamp((u1 - row_lo) / std::max(row_hi - row_lo, 1e-30f), 0.0f, 1.0f)) /
        float(H);
    const float* cdf = &col_cdf_[j * (W + 1)];
    const size_t i = FindInterval(cdf, W, u2);
    const float u =
        (float(i) +
         std::clamp((u2 - cdf[i]) / std::max(cdf[i + 1] - cdf[i], 1e-30f), 0.0f, 1.0f)) /
        float(W);
    const double theta = double(v) * kPiD, phi = double(u) * 2 * kPiD;
    const double sin_theta = std::sin(theta);
    ok = sin_theta > 0;
    if (!ok) return Vec3(0, 1, 0);
    const Vec3 local(float(std::sin(phi) * sin_theta), float(std::cos(theta)),
                     float(-std::cos(phi) * sin_theta));
    return Normalize(Apply(to_world_, local));
}

float EnvMap::ImagePdfW(const Vec3& w) const {
    const Vec3 d = Apply(to_local_, w);
    float u = std::atan2(d.x, -d.z) * float(0.5 / kPiD);
    u -= std::floor(u);
    const float v = std::acos(std::clamp(d.y, -1.0f, 1.0f)) * float(1 / kPiD);
    const double sin_theta = std::sqrt(std::max(0.0, 1.0 - double(d.y) * d.y));
    if (sin_theta <= 0) return 0;
    const size_t i = std::min(size_t(u * float(width_)), size_t(width_) - 1);
    const size_t j = std::min(size_t(v * float(height_)), size_t(height_) - 1);
    return float(cell_pdf_[j * size_t(width_) + i] / (2 * kPiD * kPiD * sin_theta));
}

}  // namespace lumenfarm
