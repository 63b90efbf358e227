// Shapes in world space: triangle meshes (rectangles, cubes and OBJ files become these at
// load time) and exact spheres. The front side of a surface is the side its normal points
// to: counter-clockwise triangle winding, or outward for a sphere unless flipped.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/math.h"

namespace lumenfarm {

struct Bounds3 {
    Vec3 lo{kInfinity}, hi{-kInfinity};
    void Extend(const Vec3& p) {
        lo = Min(lo, p);
        hi = Max(hi, p);
    }
    void Extend(const Bounds3& b) {
        lo = Min(lo, b.lo);
        hi = Max(hi, b.hi);
    }
    bool Empty() const { return !(lo.x <= hi.x); }
    Vec3 Diagonal() const { return hi - lo; }
};

// Per-vertex attributes are optional: `normals` (unit shading normals, interpolated
// across a triangle as Mitsuba 3 does) and `uvs` (texture coordinates in Mitsuba's
// convention) are either empty or as long as `positions`.
struct TriangleMesh {
    std::vector<Vec3> positions;
    std::vector<Vec3> normals;
    std::vector<Vec2> uvs;
    std::vector<uint32_t> indices;  // three per triangle
    size_t triangle_count() const { return indices.size() / 3; }
    bool has_normals() const { return !normals.empty(); }
    bool has_uvs() const { return !uvs.empty(); }
};

struct Shape {
    enum class Kind { kMesh, kSphere };
    Kind kind = Kind::kMesh;
    std::string name;   // for messages: "shapes[3] (file.obj)"
    TriangleMesh mesh;  // kMesh: world-space triangles
    Vec3 center;        // kSphere
    float radius = 0;   // kSphere
    bool flip_normals = false;
    int material = -1;  // index into Scene::materials
    Color radiance;     // area emission from the front side; black if not an emitter
    bool emissive() const { return !IsBlack(radiance); }
    size_t primitive_count() const {
        return kind == Kind::kMesh ? mesh.triangle_count() : 1;
    }
    Bounds3 bounds() const;
};

// Geometry of one triangle of a mesh shape.
inline void TriangleVertices(const Shape& s, uint32_t prim, Vec3& p0, Vec3& p1,
                             Vec3& p2) {
    const uint32_t* i = &s.mesh.indices[3 * size_t(prim)];
    p0 = s.mesh.positions[i[0]];
    p1 = s.mesh.positions[i[1]];
    p2 = s.mesh.positions[i[2]];
}

// Area of one primitive (a triangle, or the whole sphere).
float PrimitiveArea(const Shape& s, uint32_t prim);

}  // namespace lumenfarm
