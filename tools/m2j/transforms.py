"""<transform> elements as 4x4 matrices (translate, scale, rotate, matrix, lookat), and the
matrix helpers the shapes, the sensor and the envmap use."""

import math


RIGID_TOL = 1e-5          # camera to_world: orthonormality / det / scale tolerance
SIMILARITY_TOL = 1e-6     # sphere to_world: relative tolerance for "uniform scale + rotation"


class TransformMixin:
    """Matrices and <transform> (a Converter part)."""

    @staticmethod
    def identity():
        return [[1.0 if i == j else 0.0 for j in range(4)] for i in range(4)]

    @staticmethod
    def matmul(a, b):
        return [[sum(a[i][k] * b[k][j] for k in range(4)) for j in range(4)] for i in range(4)]

    @staticmethod
    def det3(m):
        return (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))

    @staticmethod
    def normalize(v):
        n = math.sqrt(sum(c * c for c in v))
        if n == 0.0 or not math.isfinite(n):
            return None
        return [c / n for c in v]

    @staticmethod
    def cross(a, b):
        return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]

    def parse_vec3_attr(self, node, key):
        return self.parse_floats(node, node.attrs[key], (3,))

    def coordinate_system(self, n):
        # Mitsuba's coordinate_system() (Duff et al. 2017); its first vector is used as "up"
        # by <lookat> when no up is given.
        sign = math.copysign(1.0, n[2])
        a = -1.0 / (sign + n[2])
        b = n[0] * n[1] * a
        return [1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]]

    def lookat_matrix(self, node):
        self.check_attrs(node, {"origin", "target", "up"}, required={"origin", "target"})
        origin = self.parse_vec3_attr(node, "origin")
        target = self.parse_vec3_attr(node, "target")
        d = self.normalize([t - o for t, o in zip(target, origin)])
        if d is None:
            self.error(node, "origin and target coincide")
        up = self.parse_vec3_attr(node, "up") if "up" in node.attrs else [0.0, 0.0, 0.0]
        if all(c == 0.0 for c in up):
            up = self.coordinate_system(d)
        left = self.normalize(self.cross(up, d))
        if left is None:
            self.error(node, "up is parallel to the viewing direction")
        new_up = self.cross(d, left)
        return [[left[0], new_up[0], d[0], origin[0]],
                [left[1], new_up[1], d[1], origin[1]],
                [left[2], new_up[2], d[2], origin[2]],
                [0.0, 0.0, 0.0, 1.0]]

    def rotate_matrix(self, node):
        self.check_attrs(node, {"x", "y", "z", "value", "angle"}, required={"angle"})
        axis = self.parse_xyz(node, 0.0)
        angle = self.parse_float(node, node.attrs["angle"])
        norm = math.sqrt(sum(c * c for c in axis))
        if norm == 0.0:
            self.error(node, "rotation axis is zero")
        if self.version < (2, 0, 0):
            # Mitsuba 0.x normalises the axis.
            x, y, z = (c / norm for c in axis)
        else:
            # Mitsuba 3 does not: with a non-unit axis the result is Rodrigues' formula with
            # the raw axis, i.e. not a rotation (checked against mitsuba 3.9.1).
            x, y, z = axis
            if abs(norm - 1.0) > 1e-6:
                self.note("line %d: rotate axis has length %r; Mitsuba 3 does not normalise it, "
                          "so this is not a pure rotation (converted as Mitsuba 3 does)"
                          % (node.line, norm))
        t = math.radians(angle)
        s, c = math.sin(t), math.cos(t)
        cm = 1.0 - c
        return [[c + x * x * cm, x * y * cm - z * s, x * z * cm + y * s, 0.0],
                [y * x * cm + z * s, c + y * y * cm, y * z * cm - x * s, 0.0],
                [z * x * cm - y * s, z * y * cm + x * s, c + z * z * cm, 0.0],
                [0.0, 0.0, 0.0, 1.0]]

    def parse_transform(self, node):
        """A <transform>: each operation is applied after the previous ones (M = op * M)."""
        self.check_attrs(node, {"name"}, required={"name"})
        m = self.identity()
        for op in node.children:
            if op.tag == "translate":
                self.check_attrs(op, {"x", "y", "z", "value"})
                v = self.parse_xyz(op, 0.0)
                t = self.identity()
                for i in range(3):
                    t[i][3] = v[i]
            elif op.tag == "scale":
                self.check_attrs(op, {"x", "y", "z", "value"})
                v = self.parse_xyz(op, 1.0)
                t = self.identity()
                for i in range(3):
                    t[i][i] = v[i]
            elif op.tag == "rotate":
                t = self.rotate_matrix(op)
            elif op.tag == "matrix":
                self.check_attrs(op, {"value"}, required={"value"})
                vals = self.parse_floats(op, op.attrs["value"], (16, 9))
                if len(vals) == 16:
                    t = [vals[4 * i:4 * i + 4] for i in range(4)]
                else:
                    t = self.identity()
                    for i in range(3):
                        t[i][:3] = vals[3 * i:3 * i + 3]
            elif op.tag == "lookat":
                t = self.lookat_matrix(op)
            else:
                self.error(op, "not a transform operation (expected translate, rotate, scale, "
                               "matrix or lookat)")
            if op.children:
                self.error(op.children[0], "transform operations cannot have children")
            m = self.matmul(t, m)
        return m
