// Daylight: the analytic sky of Preetham, Shirley and Smits, "A Practical Analytic Model
// for Daylight" (SIGGRAPH 1999; equations cited as "PSS" below, appendix A.2 for the
// fits).
//
// The model gives, for a sun at zenith angle theta_s and a turbidity T, the CIE Yxy
// colour of the sky in every direction above the horizon:
//   - the Perez et al. (1993) distribution (PSS eq. 3)
//       F(theta, gamma) = (1 + A e^(B / cos theta)) (1 + C e^(D gamma) + E cos^2 gamma),
//     theta the view direction's zenith angle, gamma its angle to the sun;
//   - each of Y, x, y is its zenith value times F(theta, gamma) / F(0, theta_s)
//     (PSS eq. 4), with its own coefficients A..E, linear in T (PSS appendix A.2, the
//     5 x 2 matrices);
//   - the zenith luminance Y_z (kcd/m^2) and chromaticities x_z, y_z are the fits of PSS
//     appendix A.2 (Y_z through chi = (4/9 - T/120)(pi - 2 theta_s); x_z, y_z cubic in
//     theta_s and quadratic in T).
// Yxy becomes XYZ (X = x Y / y, Z = (1 - x - y) Y / y) and then linear sRGB (Rec. 709
// primaries, D65 white; IEC 61966-2-1's matrix). One unit of RGB radiance is thus one
// kcd/m^2 of luminance (Rec. 709 luminance of the RGB = Y), before the scene's `scale`.
//
// Deliberate limits (documented in scenes/FORMAT.md): below the horizon (theta >= 90 deg)
// the sky is black (no ground albedo: scenes that need a ground model it as geometry),
// and an RGB component that the XYZ -> sRGB matrix makes negative (chromaticities outside
// the sRGB gamut) is clamped to 0; over T in [1.7, 10] and sun elevations 0..90 deg this
// happens only for a sun on the horizon at T <= 2, in ~0.1% of the sky's directions. The
// sun's disk is not part of the model; a `sun` light adds it (envmap.h).
#pragma once

#include <vector>

#include "core/math.h"

namespace lumenfarm {

// CIE Yxy.
struct Yxy {
    double Y = 0, x = 0, y = 0;
};

class PreethamSky {
  public:
    // `sun` points towards the sun (unit, world +y is the zenith, sun.y >= 0); turbidity
    // T in [1.7, 10], the range the paper's fits cover.
    PreethamSky(double turbidity, const Vec3& sun);

    // The five Perez coefficients A..E for one of Y, x, y (PSS appendix A.2).
    struct Perez {
        double A, B, C, D, E;
        double F(double cos_theta, double gamma) const;  // PSS eq. 3
    };

    // Zenith values (PSS appendix A.2).
    static double ZenithLuminance(double turbidity, double theta_s);  // kcd/m^2
    static double ZenithX(double turbidity, double theta_s);
    static double ZenithY(double turbidity, double theta_s);

    // The sky's colour seen looking along unit direction w; Y = 0 below the horizon.
    Yxy SkyYxy(const Vec3& w) const;
    // The same as linear sRGB radiance (kcd/m^2 units), negative components clamped to 0.
    Color Radiance(const Vec3& w) const;

    double turbidity() const { return turbidity_; }
    double theta_s() const { return theta_s_; }

  private:
    double turbidity_, theta_s_;
    Vec3 sun_;
    Perez perez_Y_, perez_x_, perez_y_;
    Yxy zenith_;
    double F0_Y_, F0_x_, F0_y_;  // F(0, theta_s) per quantity
};

// CIE XYZ -> linear sRGB (Rec. 709 primaries, D65), unclamped.
Color XYZToLinearSRGB(double X, double Y, double Z);

// The sky baked into an equirectangular image laid out as EnvMap expects with an identity
// transform: texel (i, j) holds the radiance of the direction at u = (i + 1/2) / W,
// v = j / (H - 1) (EnvMap's texel centres, so EnvMap reproduces the model exactly there),
// times `scale`. W x H interleaved RGB, top row (the zenith) first.
std::vector<float> BakeSky(const PreethamSky& sky, int width, int height, float scale);

}  // namespace lumenfarm
