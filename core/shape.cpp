#include "core/shape.h"

namespace lumenfarm {

Bounds3 Shape::bounds() const {
    Bounds3 b;
    if (kind == Kind::kMesh) {
        for (const Vec3& p : mesh.positions) b.Extend(p);
    } else {
        b.Extend(center - Vec3(radius));
        b.Extend(center + Vec3(radius));
    }
    return b;
}

float PrimitiveArea(const Shape& s, uint32_t prim) {
    if (s.kind == Shape::Kind::kSphere) return 4 * kPi * s.radius * s.radius;
    Vec3 p0, p1, p2;
    TriangleVertices(s, prim, p0, p1, p2);
    return 0.5f * Length(Cross(p1 - p0, p2 - p0));
}

}  // namespace lumenfarm
