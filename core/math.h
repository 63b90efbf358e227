// Small vector algebra for the renderer: Vec3 (points, directions, normals and linear
// RGB), an orthonormal Frame for shading, and a 4x4 affine Transform for scene placement.
//
// Floats everywhere on the hot path; the film accumulates in double (film.h).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace lumenfarm {

constexpr float kPi = 3.14159265358979323846f;
constexpr float kInvPi = 0.31830988618379067154f;
constexpr float kInfinity = std::numeric_limits<float>::infinity();

struct Vec3 {
    float x = 0, y = 0, z = 0;
    constexpr Vec3() = default;
    constexpr Vec3(float x_, float y_, float z_) : x(x_), y(y_), z(z_) {}
    constexpr explicit Vec3(float v) : x(v), y(v), z(v) {}
    constexpr float operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    float& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
    constexpr Vec3 operator-() const { return {-x, -y, -z}; }
    Vec3& operator+=(const Vec3& b) {
        x += b.x;
        y += b.y;
        z += b.z;
        return *this;
    }
    Vec3& operator-=(const Vec3& b) {
        x -= b.x;
        y -= b.y;
        z -= b.z;
        return *this;
    }
    Vec3& operator*=(const Vec3& b) {
        x *= b.x;
        y *= b.y;
        z *= b.z;
        return *this;
    }
    Vec3& operator*=(float s) {
        x *= s;
        y *= s;
        z *= s;
        return *this;
    }
    Vec3& operator/=(float s) { return *this *= 1.0f / s; }
};

// Linear RGB radiometric quantities share the vector type.
using Color = Vec3;

// Texture coordinates.
struct Vec2 {
    float x = 0, y = 0;
    constexpr Vec2() = default;
    constexpr Vec2(float x_, float y_) : x(x_), y(y_) {}
};
constexpr Vec2 operator+(Vec2 a, const Vec2& b) { return {a.x + b.x, a.y + b.y}; }
constexpr Vec2 operator*(Vec2 a, float s) { return {a.x * s, a.y * s}; }

constexpr Vec3 operator+(Vec3 a, const Vec3& b) {
    return {a.x + b.x, a.y + b.y, a.z + b.z};
}
constexpr Vec3 operator-(Vec3 a, const Vec3& b) {
    return {a.x - b.x, a.y - b.y, a.z - b.z};
}
constexpr Vec3 operator*(Vec3 a, const Vec3& b) {
    return {a.x * b.x, a.y * b.y, a.z * b.z};
}
constexpr Vec3 operator/(Vec3 a, const Vec3& b) {
    return {a.x / b.x, a.y / b.y, a.z / b.z};
}
constexpr Vec3 operator*(Vec3 a, float s) { return {a.x * s, a.y * s, a.z * s}; }
constexpr Vec3 operator*(float s, Vec3 a) { return {a.x * s, a.y * s, a.z * s}; }
constexpr Vec3 operator/(Vec3 a, float s) { return {a.x / s, a.y / s, a.z / s}; }

constexpr float Dot(const Vec3& a, const Vec3& b) {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}
constexpr Vec3 Cross(const Vec3& a, const Vec3& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline float Length(const Vec3& a) { return std::sqrt(Dot(a, a)); }
inline float LengthSquared(const Vec3& a) { return Dot(a, a); }
inline Vec3 Normalize(const Vec3& a) { return a / Length(a); }
inline float AbsDot(const Vec3& a, const Vec3& b) { return std::fabs(Dot(a, b)); }
inline Vec3 Abs(const Vec3& a) {
    return {std::fabs(a.x), std::fabs(a.y), std::fabs(a.z)};
}
inline Vec3 Min(const Vec3& a, const Vec3& b) {
    return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)};
}
inline Vec3 Max(const Vec3& a, const Vec3& b) {
    return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)};
}
inline float MaxComponent(const Vec3& a) { return std::max(a.x, std::max(a.y, a.z)); }
inline bool IsBlack(const Color& c) { return c.x == 0 && c.y == 0 && c.z == 0; }
inline bool IsFinite(const Vec3& a) {
    return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z);
}
// Rec. 709 luminance, used to weigh emitters by power.
inline float Luminance(const Color& c) {
    return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z;
}

// An orthonormal basis (s, t, n); directions in local coordinates have n along +z.
struct Frame {
    Vec3 s, t, n;
    Frame() : s(1, 0, 0), t(0, 1, 0), n(0, 0, 1) {}
    // Builds a basis around a unit normal (Duff et al. 2017, "Building an orthonormal
    // basis, revisited"), continuous everywhere but on one half-line and free of
    // divisions by ~0.
    explicit Frame(const Vec3& normal) : n(normal) {
        const float sign = std::copysign(1.0f, n.z);
        const float a = -1.0f / (sign + n.z);
        const float b = n.x * n.y * a;
        s = Vec3(1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x);
        t = Vec3(b, sign + n.y * n.y * a, -n.y);
    }
    Vec3 ToLocal(const Vec3& v) const { return {Dot(v, s), Dot(v, t), Dot(v, n)}; }
    Vec3 ToWorld(const Vec3& v) const { return s * v.x + t * v.y + n * v.z; }
};

// Affine 4x4 transform, row-major, applied to column vectors (Mitsuba's <matrix> order).
struct Transform {
    double m[4][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}};

    Vec3 Point(const Vec3& p) const {
        return {float(m[0][0] * p.x + m[0][1] * p.y + m[0][2] * p.z + m[0][3]),
                float(m[1][0] * p.x + m[1][1] * p.y + m[1][2] * p.z + m[1][3]),
                float(m[2][0] * p.x + m[2][1] * p.y + m[2][2] * p.z + m[2][3])};
    }
    Vec3 Vector(const Vec3& v) const {
        return {float(m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z),
                float(m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z),
                float(m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z)};
    }
    double Determinant3() const {
        return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
               m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
               m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    }
    // Normals transform with the inverse transpose of the linear part; the cofactor
    // matrix is that up to the (positive or negative) determinant, whose sign we keep.
    Vec3 Normal(const Vec3& n) const {
        const double c[3][3] = {
            {m[1][1] * m[2][2] - m[1][2] * m[2][1], m[1][2] * m[2][0] - m[1][0] * m[2][2],
             m[1][0] * m[2][1] - m[1][1] * m[2][0]},
            {m[0][2] * m[2][1] - m[0][1] * m[2][2], m[0][0] * m[2][2] - m[0][2] * m[2][0],
             m[0][1] * m[2][0] - m[0][0] * m[2][1]},
            {m[0][1] * m[1][2] - m[0][2] * m[1][1], m[0][2] * m[1][0] - m[0][0] * m[1][2],
             m[0][0] * m[1][1] - m[0][1] * m[1][0]}};
        const double s = Determinant3() < 0 ? -1.0 : 1.0;
        return {float(s * (c[0][0] * n.x + c[0][1] * n.y + c[0][2] * n.z)),
                float(s * (c[1][0] * n.x + c[1][1] * n.y + c[1][2] * n.z)),
                float(s * (c[2][0] * n.x + c[2][1] * n.y + c[2][2] * n.z))};
    }
};

}  // namespace lumenfarm
