"""Shapes: rectangle, cube, sphere, disk and the mesh files (obj, ply, serialized), with
their materials and area emitters."""

from .transforms import SIMILARITY_TOL


class ShapeMixin:
    """Shapes (a Converter part)."""

    def convert_shape(self, node, index):
        stype = node.attrs.get("type")
        p = self.props(node)
        shape = {"type": stype}
        if stype == "rectangle":
            m = p.transform("to_world")
            flip = p.boolean("flip_normals", False)
            d = self.det3(m)
            if d == 0.0:
                p.error_prop("to_world", "degenerate (singular) to_world")
            if m[3] != [0.0, 0.0, 0.0, 1.0]:
                p.error_prop("to_world", "projective to_world cannot be expressed")
            # Mitsuba shades and emits with the inverse-transpose +z normal (the shading frame
            # and sample_position's normal; checked against mitsuba 3.9.1, also for mirrored
            # matrices, where only its geometric si.n, used for ray offsets, differs), as
            # FORMAT.md does. flip_normals negates it: M * diag(1, 1, -1) is the same set of
            # points with the negated inverse-transpose normal.
            if flip:
                m = self.matmul(m, [[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, -1.0, 0],
                                    [0, 0, 0, 1.0]])
            shape["transform"] = [v for row in m for v in row]
        elif stype == "cube":
            m = p.transform("to_world")
            if p.boolean("flip_normals", False):
                p.error_prop("flip_normals", "flipped cube normals cannot be expressed")
            if m[3] != [0.0, 0.0, 0.0, 1.0]:
                p.error_prop("to_world", "projective to_world cannot be expressed")
            d = self.det3(m)
            if d <= 0.0:
                p.error_prop("to_world", "cube to_world with determinant %r <= 0 (mirrored): "
                                         "its normals' orientation cannot be expressed" % d)
            shape["transform"] = [v for row in m for v in row]
        elif stype == "sphere":
            center = p.point("center", [0.0, 0.0, 0.0])
            radius = p.float("radius", 1.0)
            m = p.transform("to_world")
            flip = p.boolean("flip_normals", False)
            if radius <= 0.0:
                p.error_prop("radius", "radius must be > 0")
            if m != self.identity():
                if m[3] != [0.0, 0.0, 0.0, 1.0]:
                    p.error_prop("to_world", "projective to_world cannot be expressed")
                d = self.det3(m)
                if d <= 0.0:
                    p.error_prop("to_world", "sphere to_world must have a positive determinant")
                s = d ** (1.0 / 3.0)
                for i in range(3):
                    for j in range(3):
                        dot = sum(m[r][i] * m[r][j] for r in range(3)) / (s * s)
                        if abs(dot - (1.0 if i == j else 0.0)) > SIMILARITY_TOL:
                            p.error_prop("to_world", "sphere to_world must be a rotation, "
                                                     "uniform scale and translation")
                center = [sum(m[i][j] * center[j] for j in range(3)) + m[i][3] for i in range(3)]
                radius = radius * s
            shape = {"type": "sphere", "center": center, "radius": radius,
                     "flip_normals": flip}
        elif stype == "obj":
            filename = p.string("filename", None)
            if filename is None:
                self.error(node, 'obj shape needs a "filename" string')
            m = p.transform("to_world")
            face_normals = p.boolean("face_normals", False)
            if p.boolean("flip_normals", False):
                p.error_prop("flip_normals", "flipped obj normals cannot be expressed")
            # FORMAT.md's uv is Mitsuba's default reading of "vt u v": (u, 1 - v)
            if not p.boolean("flip_tex_coords", True):
                p.error_prop("flip_tex_coords", "flip_tex_coords=false cannot be expressed "
                                                "(lumenfarm reads vt u v as uv = (u, 1 - v), "
                                                "Mitsuba's default)")
            if m[3] != [0.0, 0.0, 0.0, 1.0]:
                p.error_prop("to_world", "projective to_world cannot be expressed")
            if self.det3(m) <= 0.0:
                p.error_prop("to_world", "obj to_world with determinant <= 0 (mirrored): the "
                                         "orientation of its face normals is ambiguous")
            # Without face_normals Mitsuba shades with interpolated vertex normals (the file's
            # vn, or computed as Mitsuba 3 does), as the lumenfarm loader does.
            shape["file"] = self.resolve_asset(node, filename)
            shape["transform"] = [v for row in m for v in row]
            if face_normals:
                shape["face_normals"] = True
            if self.version < (2, 0, 0) and p.has("max_smooth_angle"):
                p.error_prop("max_smooth_angle", "maxSmoothAngle on an obj shape is not "
                                                 "converted (Mitsuba 0.6 rebuilds each OBJ "
                                                 "group's mesh on its own; lumenfarm's "
                                                 "max_smooth_angle rebuilds the whole file)")
        elif stype in ("ply", "serialized"):
            # FORMAT.md's ply and serialized shapes read the file as Mitsuba does (PLY and
            # serialized uvs are taken as stored, with no flip), so the reference is kept.
            filename = p.string("filename", None)
            if filename is None:
                self.error(node, '%s shape needs a "filename" string' % stype)
            m = p.transform("to_world")
            face_normals = p.boolean("face_normals", False)
            flip = p.boolean("flip_normals", False)
            shape_index = p.integer("shape_index", 0) if stype == "serialized" else None
            if shape_index is not None and shape_index < 0:
                p.error_prop("shape_index", "shape_index must be >= 0")
            if m[3] != [0.0, 0.0, 0.0, 1.0]:
                p.error_prop("to_world", "projective to_world cannot be expressed")
            if self.det3(m) <= 0.0:
                p.error_prop("to_world", "%s to_world with determinant <= 0 (mirrored): the "
                                         "orientation of its face normals is ambiguous" % stype)
            shape["file"] = self.resolve_asset(node, filename)
            if shape_index is not None:
                shape["shape_index"] = shape_index
            shape["transform"] = [v for row in m for v in row]
            if face_normals:
                shape["face_normals"] = True
            if flip:
                shape["flip_normals"] = True
            if stype == "ply" and self.version < (2, 0, 0) and p.has("max_smooth_angle"):
                p.error_prop("max_smooth_angle", "maxSmoothAngle on a ply shape is not "
                                                 "converted (Mitsuba 0.6 also welds by vertex "
                                                 "colour, which lumenfarm does not read)")
            if stype == "serialized" and self.version < (2, 0, 0) and p.has("max_smooth_angle"):
                # Mitsuba 0.6's maxSmoothAngle: the file's normals are rebuilt (weld by
                # position and uv, split at creases), as FORMAT.md's max_smooth_angle does.
                angle = p.float("max_smooth_angle", None)
                if not (0.0 <= angle <= 180.0):
                    p.error_prop("max_smooth_angle", "maxSmoothAngle %r outside [0, 180] "
                                                     "cannot be expressed" % angle)
                if face_normals:
                    p.error_prop("max_smooth_angle", "maxSmoothAngle and faceNormals together "
                                                     "(Mitsuba 0.6 refuses the shape)")
                shape["max_smooth_angle"] = angle
        else:
            self.error(node, 'unsupported shape type "%s" (supported: rectangle, cube, sphere, '
                             "obj, ply, serialized)" % stype)

        bsdf_nodes = [o for o in p.objects() if o.tag == "bsdf"]
        emitter_nodes = [o for o in p.objects() if o.tag == "emitter"]
        for o in p.objects():
            if o.tag not in ("bsdf", "emitter"):
                self.error(o, "unsupported <%s> inside a shape" % o.tag)
        if len(bsdf_nodes) > 1:
            self.error(bsdf_nodes[1], "a shape can have only one bsdf")
        if len(emitter_nodes) > 1:
            self.error(emitter_nodes[1], "a shape can have only one emitter")
        p.finish()

        if bsdf_nodes:
            base = node.attrs.get("id", "shape%d" % index) + "-bsdf"
            shape["material"] = self.material_for(bsdf_nodes[0], base)
        else:
            # Mitsuba's default: a one-sided diffuse, reflectance 0.5, or 0 (black) on emitters
            shape["material"] = self.default_material(bool(emitter_nodes))
        if emitter_nodes:
            shape["emitter"] = self.convert_area_emitter(emitter_nodes[0])
        return shape

    def default_material(self, emitter):
        name = "default-black-diffuse" if emitter else "default-diffuse"
        value = 0.0 if emitter else 0.5
        while name in self.materials and self.material_nodes.get(name) is not None:
            name += "_"
        if name not in self.materials:
            self.materials[name] = {"type": "diffuse", "reflectance": [value, value, value],
                                    "twosided": False}
            self.material_nodes[name] = None
        return name
