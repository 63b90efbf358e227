#include "core/sky.h"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace lumenfarm {

namespace {
constexpr double kPiD = 3.14159265358979323846;

// PSS appendix A.2: each Perez coefficient is a T + b. Rows A..E, columns (a, b).
constexpr double kCoeffY[5][2] = {{0.1787, -1.4630},
                                  {-0.3554, 0.4275},
                                  {-0.0227, 5.3251},
                                  {0.1206, -2.5771},
                                  {-0.0670, 0.3703}};
constexpr double kCoeffX[5][2] = {{-0.0193, -0.2592},
                                  {-0.0665, 0.0008},
                                  {-0.0004, 0.2125},
                                  {-0.0641, -0.8989},
                                  {-0.0033, 0.0452}};
constexpr double kCoeffYc[5][2] = {{-0.0167, -0.2608},
                                   {-0.0950, 0.0092},
                                   {-0.0079, 0.2102},
                                   {-0.0441, -1.6537},
                                   {-0.0109, 0.0529}};

// PSS appendix A.2: x_z = [T^2 T 1] M [theta_s^3 theta_s^2 theta_s 1]^T.
constexpr double kZenithX[3][4] = {{0.00166, -0.00375, 0.00209, 0.0},
                                   {-0.02903, 0.06377, -0.03202, 0.00394},
                                   {0.11693, -0.21196, 0.06052, 0.25886}};
constexpr double kZenithY[3][4] = {{0.00275, -0.00610, 0.00317, 0.0},
                                   {-0.04214, 0.08970, -0.04153, 0.00516},
                                   {0.15346, -0.26756, 0.06670, 0.26688}};

PreethamSky::Perez MakePerez(const double c[5][2], double T) {
    return {c[0][0] * T + c[0][1], c[1][0] * T + c[1][1], c[2][0] * T + c[2][1],
            c[3][0] * T + c[3][1], c[4][0] * T + c[4][1]};
}

double ZenithChromaticity(const double m[3][4], double T, double ts) {
    const double t[3] = {T * T, T, 1};
    const double s[4] = {ts * ts * ts, ts * ts, ts, 1};
    double sum = 0;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) sum += t[r] * m[r][c] * s[c];
    return sum;
}
}  // namespace

double PreethamSky::Perez::F(double cos_theta, double gamma) const {
    // PSS eq. 3. At the horizon (cos theta -> 0+) B < 0 makes e^(B / cos theta) -> 0: the
    // limit is finite and the division gives exactly that in double precision.
    const double cg = std::cos(gamma);
    return (1 + A * std::exp(B / cos_theta)) *
           (1 + C * std::exp(D * gamma) + E * cg * cg);
}

double PreethamSky::ZenithLuminance(double T, double theta_s) {
    const double chi = (4.0 / 9.0 - T / 120.0) * (kPiD - 2 * theta_s);
    return (4.0453 * T - 4.9710) * std::tan(chi) - 0.2155 * T + 2.4192;
}
double PreethamSky::ZenithX(double T, double theta_s) {
    return ZenithChromaticity(kZenithX, T, theta_s);
}
double PreethamSky::ZenithY(double T, double theta_s) {
    return ZenithChromaticity(kZenithY, T, theta_s);
}

PreethamSky::PreethamSky(double turbidity, const Vec3& sun)
    : turbidity_(turbidity), sun_(Normalize(sun)) {
    assert(sun_.y >= 0);
    theta_s_ = std::acos(std::clamp(double(sun_.y), -1.0, 1.0));
    perez_Y_ = MakePerez(kCoeffY, turbidity);
    perez_x_ = MakePerez(kCoeffX, turbidity);
    perez_y_ = MakePerez(kCoeffYc, turbidity);
    zenith_ = {ZenithLuminance(turbidity, theta_s_), ZenithX(turbidity, theta_s_),
               ZenithY(turbidity, theta_s_)};
    // PSS eq. 4's denominator: F at the zenith (theta = 0), whose angle to the sun is
    // theta_s.
    F0_Y_ = perez_Y_.F(1.0, theta_s_);
    F0_x_ = perez_x_.F(1.0, theta_s_);
    F0_y_ = perez_y_.F(1.0, theta_s_);
}

Yxy PreethamSky::SkyYxy(const Vec3& w) const {
    const double cos_theta = w.y;
    if (!(cos_theta > 0)) return {};  // below the horizon: black (see the file comment)
    const double cos_gamma = std::clamp(
        double(w.x) * sun_.x + double(w.y) * sun_.y + double(w.z) * sun_.z, -1.0, 1.0);
    const double gamma = std::acos(cos_gamma);
    // PSS eq. 4 for each of Y, x, y.
    return {zenith_.Y * perez_Y_.F(cos_theta, gamma) / F0_Y_,
            zenith_.x * perez_x_.F(cos_theta, gamma) / F0_x_,
            zenith_.y * perez_y_.F(cos_theta, gamma) / F0_y_};
}

Color XYZToLinearSRGB(double X, double Y, double Z) {
    // IEC 61966-2-1 (sRGB), the inverse of the Rec. 709 / D65 primaries matrix.
    return {float(3.2404542 * X - 1.5371385 * Y - 0.4985314 * Z),
            float(-0.9692660 * X + 1.8760108 * Y + 0.0415560 * Z),
            float(0.0556434 * X - 0.2040259 * Y + 1.0572252 * Z)};
}

Color PreethamSky::Radiance(const Vec3& w) const {
    const Yxy c = SkyYxy(w);
    if (!(c.Y > 0) || !(c.y > 0)) return Color(0.0f);
    const double X = c.x / c.y * c.Y, Z = (1 - c.x - c.y) / c.y * c.Y;
    const Color rgb = XYZToLinearSRGB(X, c.Y, Z);
    return {std::max(0.0f, rgb.x), std::max(0.0f, rgb.y), std::max(0.0f, rgb.z)};
}

std::vector<float> BakeSky(const PreethamSky& sky, int width, int height, float scale) {
    assert(width >= 2 && height >= 3);
    std::vector<float> rgb(3 * size_t(width) * size_t(height));
    for (int j = 0; j < height; ++j) {
        // EnvMap's texel centres: rows at v = j / (H - 1), columns at u = (i + 1/2) / W,
        // and its mapping d = (sin phi sin theta, cos theta, -cos phi sin theta).
        const double theta = double(j) / double(height - 1) * kPiD;
        for (int i = 0; i < width; ++i) {
            const double phi = (double(i) + 0.5) / double(width) * 2 * kPiD;
            const Vec3 d(float(std::sin(phi) * std::sin(theta)), float(std::cos(theta)),
                         float(-std::cos(phi) * std::sin(theta)));
            const Color L = sky.Radiance(d) * scale;
            float* p = &rgb[3 * (size_t(j) * size_t(width) + size_t(i))];
            p[0] = L.x;
            p[1] = L.y;
            p[2] = L.z;
        }
    }
    return rgb;
}

}  // namespace lumenfarm
