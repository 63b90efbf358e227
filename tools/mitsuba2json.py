#!/usr/bin/env python3
"""Convert a Mitsuba scene (XML, versions 3.x/2.x and 0.5/0.6) into lumenfarm scene JSON.

Usage: python3 tools/mitsuba2json.py IN.xml OUT.json [--assets-root DIR] [-D NAME=VALUE ...]
       [--any-integrator] [--all-errors] ...

The conversion is exact or it fails: every element, attribute and parameter of the input is
either translated into the vocabulary of scenes/FORMAT.md with the same meaning it has in
Mitsuba, or rejected with an error that names the XML element and its line. Render settings
(integrator max_depth, sampler sample_count) have no place in the scene format; they are
printed as notes on stderr. See tools/README.md for the rules.

Standard library only.
"""

import argparse
import json
import math
import os
import re
import sys
import xml.parsers.expat

FORMAT_ID = "lumenfarm-scene-1"

# Mitsuba's table of named indices of refraction (include/mitsuba/render/ior.h in Mitsuba 3,
# the same values in Mitsuba 0.5/0.6). Names are matched case-insensitively, as Mitsuba does.
# Checked against the mitsuba 3.9.1 PyPI package (scalar_rgb): every entry loads with this value.
NAMED_IOR = {
    "vacuum": 1.0,
    "helium": 1.000036,
    "hydrogen": 1.000132,
    "air": 1.000277,
    "carbon dioxide": 1.00045,
    "water": 1.3330,
    "acetone": 1.36,
    "ethanol": 1.361,
    "carbon tetrachloride": 1.461,
    "glycerol": 1.4729,
    "benzene": 1.501,
    "silicone oil": 1.52045,
    "bromine": 1.661,
    "water ice": 1.31,
    "fused quartz": 1.458,
    "pyrex": 1.470,
    "acrylic glass": 1.49,
    "polypropylene": 1.49,
    "bk7": 1.5046,
    "sodium chloride": 1.544,
    "amber": 1.55,
    "pet": 1.5750,
    "diamond": 2.419,
}

# Mitsuba 3's named conductors (conductor / roughconductor `material`) as the RGB eta and k that
# the rgb variants use: Mitsuba converts each spectral table (data/ior/*.spd) to linear sRGB when
# the plugin loads, clamping out-of-gamut components to 0. Generated from the mitsuba 3.9.1 PyPI
# package (scalar_rgb): mi.traverse(mi.load_dict({"type": "conductor", "material": NAME})),
# eta.value and k.value, written as the shortest decimals of those float32 values. Names are
# case-sensitive (they are file names). Mitsuba 0.x's RGB conversion differs, so 0.x presets
# remain errors.
CONDUCTOR_RGB = {
    "a-C": ((2.9440458, 2.2271364, 1.9681617), (0.8874649, 0.7992985, 0.81529)),
    "Ag": ((0.1552762, 0.116727956, 0.13838764), (4.8283544, 3.1222224, 2.1469011)),
    "Al": ((1.6575009, 0.8804047, 0.52124447), (9.223811, 6.269502, 4.837004)),
    "AlAs": ((3.605296, 3.2329378, 2.2163186), (0.0006794373, 0.0, 0.007512709)),
    "AlAs_palik": ((3.605296, 3.2329378, 2.2163186), (0.0006794373, 0.0, 0.007512709)),
    "AlSb": ((0.0, 4.1393747, 4.6692543), (0.0, 0.09400908, 1.30057)),
    "AlSb_palik": ((0.0, 4.1393747, 4.6692543), (0.0, 0.09400908, 1.30057)),
    "Au": ((0.14303598, 0.37530708, 1.4420453), (3.982997, 2.3855565, 1.6033592)),
    "Be": ((4.1850123, 3.1850293, 2.7840612), (3.835466, 3.0101223, 2.868994)),
    "Cr": ((4.3696675, 2.9165053, 1.6549046), (5.206547, 4.231306, 3.7546988)),
    "CsI": ((2.1448996, 1.7023189, 1.6624272), (0.0, 0.0, 0.0)),
    "Cu": ((0.20100547, 0.9237495, 1.1022154), (3.9132621, 2.4530451, 2.1420898)),
    "Cu_palik": ((0.21322851, 0.9197154, 1.1024108), (3.9218733, 2.4573317, 2.136584)),
    "Cu2O": ((3.5517726, 2.9498696, 2.7518754), (0.11420702, 0.19389686, 0.6061339)),
    "Cu2O_palik": ((3.5517726, 2.9498696, 2.7518754), (0.11420702, 0.19389686, 0.6061339)),
    "CuO": ((3.247541, 2.4478052, 2.2102196), (0.52108955, 0.57003075, 0.72217894)),
    "CuO_palik": ((3.247541, 2.4478052, 2.2102196), (0.52108955, 0.57003075, 0.72217894)),
    "d-C": ((2.7087197, 2.3188257, 2.2288976), (0.0, 0.0, 0.0)),
    "d-C_palik": ((2.7087197, 2.3188257, 2.2288976), (0.0, 0.0, 0.0)),
    "Hg": ((2.3989387, 1.440028, 0.9095704), (6.327587, 4.371925, 3.4217637)),
    "Hg_palik": ((2.3989387, 1.440028, 0.9095704), (6.327587, 4.371925, 3.4217637)),
    "HgTe": ((4.77904, 3.2311962, 2.6599011), (1.6316127, 1.5808104, 1.7292874)),
    "HgTe_palik": ((4.77904, 3.2311962, 2.6599011), (1.6316127, 1.5808104, 1.7292874)),
    "Ir": ((3.0863, 2.0821905, 1.6179146), (5.592153, 4.067088, 3.267312)),
    "Ir_palik": ((3.0863, 2.0821905, 1.6179146), (5.592153, 4.067088, 3.267312)),
    "K": ((0.06404319, 0.046409767, 0.038184915), (2.1041996, 1.34894, 0.9131259)),
    "K_palik": ((0.06404319, 0.046409767, 0.038184915), (2.1041996, 1.34894, 0.9131259)),
    "Li": ((0.26579094, 0.19561832, 0.22094862), (3.540155, 2.3111234, 1.6686072)),
    "Li_palik": ((0.26579094, 0.19561832, 0.22094862), (3.540155, 2.3111234, 1.6686072)),
    "MgO": ((2.0895839, 1.6507235, 1.594879), (4.3326952e-12, 0.0, 2.4986457e-11)),
    "MgO_palik": ((2.0895839, 1.6507235, 1.594879), (4.3326952e-12, 0.0, 2.4986457e-11)),
    "Mo": ((4.483974, 3.5251307, 2.7763104), (4.1114373, 3.420827, 3.1506073)),
    "Mo_palik": ((4.483974, 3.5251307, 2.7763104), (4.1114373, 3.420827, 3.1506073)),
    "Na_palik": ((0.060269356, 0.056140948, 0.061988432), (3.1792734, 2.1124904, 1.5790411)),
    "Nb": ((3.420074, 2.7900932, 2.3956294), (3.4413946, 2.7376661, 2.5797458)),
    "Nb_palik": ((3.420074, 2.7900932, 2.3956294), (3.4413946, 2.7376661, 2.5797458)),
    "Ni_palik": ((2.3673046, 1.6633731, 1.4670781), (4.4988117, 3.050153, 2.3454392)),
    "Rh": ((2.5857935, 1.8602164, 1.5542634), (6.7822604, 4.702987, 3.976073)),
    "Rh_palik": ((2.5857935, 1.8602164, 1.5542634), (6.7822604, 4.702987, 3.976073)),
    "Se": ((4.0583115, 2.842935, 2.8208535), (0.75404954, 0.6384435, 0.52180755)),
    "Se_palik": ((4.0583115, 2.842935, 2.8208535), (0.75404954, 0.6384435, 0.52180755)),
    "SiC": ((3.1723416, 2.5259717, 2.4793706), (0.00000075376636, 0.0, 0.000010192531)),
    "SiC_palik": ((3.1723416, 2.5259717, 2.4793706), (0.00000075376636, 0.0, 0.000010192531)),
    "SnTe": ((4.5242496, 1.981645, 1.2815913), (0.0, 0.0, 0.0)),
    "SnTe_palik": ((4.5242496, 1.981645, 1.2815913), (0.0, 0.0, 0.0)),
    "Ta": ((2.062721, 2.3929389, 2.6279287), (2.4083598, 1.7414864, 1.9470278)),
    "Ta_palik": ((2.062721, 2.3929389, 2.6279287), (2.4083598, 1.7414864, 1.9470278)),
    "Te": ((7.3902335, 4.482105, 2.637106), (3.2560222, 3.5270588, 3.2920542)),
    "Te_palik": ((7.3902335, 4.482105, 2.637106), (3.2560222, 3.5270588, 3.2920542)),
    "ThF4": ((1.8307136, 1.4422286, 1.3876476), (0.0, 0.0, 0.0)),
    "ThF4_palik": ((1.8307136, 1.4422286, 1.3876476), (0.0, 0.0, 0.0)),
    "TiC": ((3.7005284, 2.8374221, 2.582287), (3.265635, 2.3515892, 2.1727905)),
    "TiC_palik": ((3.7005284, 2.8374221, 2.582287), (3.265635, 2.3515892, 2.1727905)),
    "TiN": ((1.6484497, 1.150516, 1.3798234), (3.368328, 1.9434981, 1.1020677)),
    "TiN_palik": ((1.6484497, 1.150516, 1.3798234), (3.368328, 1.9434981, 1.1020677)),
    "TiO2": ((3.45661, 2.8017359, 2.905175), (0.00010526484, 0.0, 0.0006528865)),
    "TiO2_palik": ((3.45661, 2.8017359, 2.905175), (0.00010526484, 0.0, 0.0006528865)),
    "VC": ((3.657566, 2.752736, 2.532672), (3.0683007, 2.1986873, 1.9631927)),
    "VC_palik": ((3.657566, 2.752736, 2.532672), (3.0683007, 2.1986873, 1.9631927)),
    "V_palik": ((4.277582, 3.5129488, 2.7610714), (3.4913008, 2.8894548, 3.111522)),
    "VN": ((2.8656023, 2.119189, 1.9400911), (3.0322425, 2.0561156, 1.6163063)),
    "VN_palik": ((2.8656023, 2.119189, 1.9400911), (3.0322425, 2.0561156, 1.6163063)),
    "W": ((4.3708167, 3.3002465, 2.9984074), (3.5006406, 2.604874, 2.2732332)),
}

# A constant <spectrum value="1"/> inside an emitter in Mitsuba 3's RGB variants: D65 in RGB,
# mitsuba 3.9.1 scalar_rgb, load_dict({'type': 'constant', 'radiance': {'type': 'spectrum',
# 'value': 1.0}}).eval(SurfaceInteraction3f()), the float32 values.
D65_RGB = (1.2047939, 0.948291, 0.90891606)

RIGID_TOL = 1e-5          # camera to_world: orthonormality / det / scale tolerance
SIMILARITY_TOL = 1e-6     # sphere to_world: relative tolerance for "uniform scale + rotation"

OBJECT_TAGS = {"scene", "bsdf", "shape", "emitter", "sensor", "film", "sampler", "integrator",
               "rfilter", "texture", "medium", "phase", "volume", "subsurface"}
PROPERTY_TAGS = {"boolean", "integer", "float", "string", "point", "vector", "rgb", "srgb",
                 "spectrum", "blackbody", "transform"}
TRANSFORM_OPS = {"translate", "rotate", "scale", "matrix", "lookat"}
OTHER_TAGS = {"ref", "default", "include", "alias", "path", "null"}


class ConversionError(Exception):
    pass


# --------------------------------------------------------------------------------------------
# XML tree with line numbers

class Node:
    __slots__ = ("tag", "attrs", "children", "line", "col", "parent")

    def __init__(self, tag, attrs, line, col, parent):
        self.tag = tag
        self.attrs = dict(attrs)
        self.children = []
        self.line = line
        self.col = col
        self.parent = parent

    def describe(self):
        shown = []
        for key in ("type", "name", "id", "value"):
            if key in self.attrs:
                val = self.attrs[key]
                if len(val) > 40:
                    val = val[:37] + "..."
                shown.append('%s="%s"' % (key, val))
        return "<%s%s>" % (self.tag, "".join(" " + s for s in shown))


class Converter:
    def __init__(self, xml_path, out_path, assets_root=None, defines=None, rigid_tol=RIGID_TOL,
                 allow_box_filter=False, all_errors=False, bilinear_textures=False,
                 luminance_opacity=False, any_integrator=False):
        self.rigid_tol = rigid_tol
        self.any_integrator = any_integrator
        self.xml_path = xml_path
        self.out_path = out_path
        self.assets_root = assets_root
        self.defines = dict(defines or {})
        self.notes = []
        self.version = None
        self.ids = {}                 # id -> Node
        self.material_of_node = {}    # id(Node) -> material name
        self.materials = {}           # name -> material dict (insertion ordered)
        self.material_nodes = {}      # name -> Node that produced it
        self.envmap_seen = None       # the envmap emitter Node, once converted
        self.allow_box_filter = allow_box_filter
        self.bilinear_textures = bilinear_textures
        self.luminance_opacity = luminance_opacity
        self.texture_of_node = {}     # id(Node) -> texture dict (a texture is converted once)
        self.all_errors = all_errors
        self.errors = []              # collected ConversionErrors (all_errors mode)

    # ---------------------------------------------------------------- errors and notes
    def error(self, node, msg):
        if node is None:
            e = ConversionError("%s: error: %s" % (self.xml_path, msg))
        else:
            e = ConversionError("%s:%d:%d: error: %s: %s"
                                % (self.xml_path, node.line, node.col + 1, node.describe(), msg))
            e.where = (node.line, node.col)
        raise e

    def soft_error(self, node, msg):
        """An error after which the element's conversion can go on: in --all-errors mode it is
        recorded and the element's further errors are found too; otherwise it is raised."""
        try:
            self.error(node, msg)
        except ConversionError as e:
            if not self.all_errors:
                raise
            self.record(e)

    def record(self, e):
        if all(str(e) != text for _, text in self.errors):
            # sorted by position at the end: document order (errors without one come last)
            self.errors.append((getattr(e, "where", (float("inf"), 0)), str(e)))

    def note(self, msg):
        self.notes.append(msg)

    def warn(self, msg):
        # an approximation the user asked for; printed as "warning:" on stderr
        self.notes.append("warning: " + msg)

    # ---------------------------------------------------------------- parsing
    def parse(self, data):
        parser = xml.parsers.expat.ParserCreate()
        root_holder = []
        stack = []

        def start(tag, attrs):
            parent = stack[-1] if stack else None
            node = Node(tag, attrs, parser.CurrentLineNumber, parser.CurrentColumnNumber, parent)
            if parent is None:
                if root_holder:
                    raise ConversionError("%s:%d: error: more than one root element"
                                          % (self.xml_path, parser.CurrentLineNumber))
                root_holder.append(node)
            else:
                parent.children.append(node)
            stack.append(node)

        def end(tag):
            stack.pop()

        def chars(text):
            if text.strip():
                node = stack[-1] if stack else None
                if node is None:
                    raise ConversionError("%s:%d: error: unexpected text %r"
                                          % (self.xml_path, parser.CurrentLineNumber, text.strip()))
                raise ConversionError("%s:%d:%d: error: %s: unexpected text content %r"
                                      % (self.xml_path, parser.CurrentLineNumber,
                                         parser.CurrentColumnNumber + 1, node.describe(),
                                         text.strip()[:40]))

        parser.StartElementHandler = start
        parser.EndElementHandler = end
        parser.CharacterDataHandler = chars
        try:
            parser.Parse(data, True)
        except xml.parsers.expat.ExpatError as e:
            raise ConversionError("%s:%d:%d: error: malformed XML: %s"
                                  % (self.xml_path, e.lineno, e.offset + 1,
                                     xml.parsers.expat.ErrorString(e.code)))
        if not root_holder:
            raise ConversionError("%s: error: no root element" % self.xml_path)
        return root_holder[0]

    # ---------------------------------------------------------------- version upgrade
    @staticmethod
    def parse_version(text):
        parts = text.strip().split(".")
        if len(parts) != 3 or not all(p.isdigit() for p in parts):
            return None
        return tuple(int(p) for p in parts)

    @staticmethod
    def camel_to_snake(name):
        # Mitsuba 3's rule for pre-2.0 scenes: a lower-case letter followed by an upper-case
        # one gets an underscore in between, and the run of upper-case letters is lowered
        # ("toWorld" -> "to_world", "intIOR" -> "int_ior").
        out = list(name)
        i = 0
        while i < len(out) - 1:
            if out[i].islower() and out[i + 1].isupper():
                out.insert(i + 1, "_")
                i += 2
                while i < len(out) and out[i].isupper():
                    out[i] = out[i].lower()
                    i += 1
            else:
                i += 1
        return "".join(out)

    def upgrade(self, node):
        for child in self.walk(node):
            if child is node:
                continue
            if child.tag == "lookAt":
                child.tag = "lookat"
            if "name" in child.attrs and child.tag != "default":
                child.attrs["name"] = self.camel_to_snake(child.attrs["name"])
        # diffuse's old parameter name
        for child in self.walk(node):
            if child.tag == "bsdf" and child.attrs.get("type") in ("diffuse", "roughdiffuse"):
                for prop in child.children:
                    if prop.attrs.get("name") == "diffuse_reflectance":
                        prop.attrs["name"] = "reflectance"

    @staticmethod
    def walk(node):
        stack = [node]
        while stack:
            n = stack.pop()
            yield n
            stack.extend(reversed(n.children))

    # ---------------------------------------------------------------- $parameters
    def substitute(self, root):
        params = list(self.defines.items())

        def visit(node):
            if params:
                ordered = sorted(params, key=lambda kv: -len(kv[0]))
                for key, value in list(node.attrs.items()):
                    if "$" not in value:
                        continue
                    for pname, pval in ordered:
                        value = value.replace("$" + pname, pval)
                    if "$" in value:
                        self.error(node, 'undefined parameter(s) in attribute %s="%s"'
                                   % (key, value))
                    node.attrs[key] = value
            else:
                for key, value in node.attrs.items():
                    if "$" in value:
                        self.error(node, 'undefined parameter(s) in attribute %s="%s"'
                                   % (key, value))
            if node.tag == "default":
                self.check_attrs(node, {"name", "value"}, required={"name", "value"})
                name = node.attrs["name"]
                if not name:
                    self.error(node, "<default> name must be non-empty")
                if name not in (k for k, _ in params):
                    params.append((name, node.attrs["value"]))
                if node.children:
                    self.error(node.children[0], "<default> cannot have children")
            for child in node.children:
                visit(child)

        visit(root)

    # ---------------------------------------------------------------- small parsers
    def check_attrs(self, node, allowed, required=()):
        for key in node.attrs:
            if key not in allowed:
                self.error(node, 'unexpected attribute "%s"' % key)
        for key in required:
            if key not in node.attrs:
                self.error(node, 'missing attribute "%s"' % key)

    @staticmethod
    def tokens(text):
        return [t for t in re.split(r"[\s,]+", text.strip()) if t]

    def parse_float(self, node, text):
        try:
            value = float(text.strip())
        except ValueError:
            self.error(node, 'could not parse floating point value "%s"' % text)
        if not math.isfinite(value):
            self.error(node, 'non-finite value "%s"' % text)
        return value

    def parse_floats(self, node, text, counts):
        toks = self.tokens(text)
        if len(toks) not in counts:
            self.error(node, "expected %s numbers, got %d"
                       % (" or ".join(str(c) for c in counts), len(toks)))
        return [self.parse_float(node, t) for t in toks]

    def parse_xyz(self, node, default):
        """x/y/z attributes, or value with 1 or 3 numbers (Mitsuba's expand_value_to_xyz)."""
        if "value" in node.attrs:
            if any(k in node.attrs for k in ("x", "y", "z")):
                self.error(node, 'cannot mix "value" and "x"/"y"/"z" attributes')
            vals = self.parse_floats(node, node.attrs["value"], (1, 3))
            return vals * 3 if len(vals) == 1 else vals
        return [self.parse_float(node, node.attrs[k]) if k in node.attrs else default
                for k in ("x", "y", "z")]

    # ---------------------------------------------------------------- matrices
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

    # ---------------------------------------------------------------- object properties
    def props(self, node):
        return Props(self, node)

    # ---------------------------------------------------------------- materials
    def material_for(self, bsdf_node, suggested_name):
        """Converts a bsdf node (memoised) into a named entry of the materials map."""
        key = id(bsdf_node)
        if key in self.material_of_node:
            return self.material_of_node[key]
        mat = self.convert_bsdf(bsdf_node)
        name = bsdf_node.attrs.get("id") or suggested_name
        if name in self.materials:
            if "id" in bsdf_node.attrs:
                self.error(bsdf_node, 'material name "%s" already used' % name)
            base, k = name, 2
            while "%s-%d" % (base, k) in self.materials:
                k += 1
            name = "%s-%d" % (base, k)
        self.materials[name] = mat
        self.material_nodes[name] = bsdf_node
        self.material_of_node[key] = name
        return name

    # The reflection-only types, which take "twosided" (FORMAT.md).
    TWOSIDED_OK = ("diffuse", "roughdiffuse", "conductor", "roughconductor", "plastic",
                   "roughplastic", "phong")
    SUPPORTED_BSDFS = ("diffuse, roughdiffuse (0.x), conductor, roughconductor, dielectric, "
                       "roughdielectric, thindielectric, plastic, roughplastic, phong (0.x), "
                       "twosided(one reflection-only bsdf), mask")

    def convert_bsdf(self, node):
        btype = node.attrs.get("type")
        old = self.version < (2, 0, 0)
        if btype == "mask":
            return self.convert_mask(node)
        if btype in ("blendbsdf", "bumpmap", "normalmap", "hair", "principled",
                     "principledthin", "polarizer", "retarder", "circular", "measured",
                     "pplastic", "null", "ward", "coating", "roughcoating",
                     "difftrans", "irawan", "hk", "dipole", "mixturebsdf"):
            self.error(node, 'unsupported bsdf type "%s" (supported: %s)'
                       % (btype, self.SUPPORTED_BSDFS))
        p = self.props(node)
        if btype == "twosided":
            children = p.objects()
            if len(children) != 1:
                self.error(node, "twosided needs exactly one nested bsdf (got %d); a twosided "
                                 "with different front and back BSDFs cannot be expressed"
                           % len(children))
            inner = children[0]
            if inner.tag != "bsdf":
                self.error(inner, "twosided expects a nested <bsdf>")
            itype = inner.attrs.get("type")
            if itype == "mask":
                # twosided(mask(X)) = mask(twosided(X)): the null lobe passes straight through
                # on either side, and X sees the side flipped to its front.
                p.finish()
                mat = self.convert_mask(inner)
                if mat.get("twosided") is True:
                    self.error(inner, "a twosided around a mask around a twosided cannot be "
                                      "expressed (nested twosided)")
                if mat["type"] not in self.TWOSIDED_OK:
                    self.error(inner, "twosided %s (inside the mask) cannot be expressed"
                               % mat["type"])
                mat["twosided"] = True
                return mat
            if itype not in self.TWOSIDED_OK:
                if itype in ("dielectric", "roughdielectric", "thindielectric", "twosided"):
                    self.error(inner, "twosided %s cannot be expressed" % itype)
                self.error(inner, 'unsupported bsdf type "%s" (supported: %s)'
                           % (itype, self.SUPPORTED_BSDFS))
            p.finish()
            mat = self.convert_bsdf(inner)
            mat["twosided"] = True
            return mat
        if btype == "diffuse":
            refl = p.color("reflectance", [0.5, 0.5, 0.5], lo=0.0, hi=1.0, texture=True)
            p.finish()
            return {"type": "diffuse", "reflectance": refl, "twosided": False}
        if btype == "roughdiffuse":
            if not old:
                self.error(node, "roughdiffuse is a Mitsuba 0.x plugin; Mitsuba 3 has none (the "
                                 "scene does not load there), so its meaning in a version %s "
                                 "scene is undefined" % ".".join(map(str, self.version)))
            refl = p.color("reflectance", [0.5, 0.5, 0.5], lo=0.0, hi=1.0, texture=True)
            alpha = p.float("alpha", 0.2)
            if not (0.0 <= alpha <= 1.0):
                p.error_prop("alpha", "roughdiffuse alpha %r outside [0, 1] cannot be expressed"
                             % alpha)
            if p.boolean("use_fast_approx", False):
                p.error_prop("use_fast_approx", "the fast Oren-Nayar approximation cannot be "
                                                "expressed (lumenfarm has the complete model)")
            p.finish()
            return {"type": "roughdiffuse", "reflectance": refl, "alpha": alpha,
                    "twosided": False}
        if btype == "phong":
            if not old:
                self.error(node, "phong is a Mitsuba 0.x plugin; Mitsuba 3 has none, so its "
                                 "meaning in a version %s scene is undefined"
                           % ".".join(map(str, self.version)))
            diff = p.color("diffuse_reflectance", [0.5, 0.5, 0.5], lo=0.0, hi=1.0, texture=True)
            spec = p.color("specular_reflectance", [0.2, 0.2, 0.2], lo=0.0, hi=1.0)
            exponent = p.float("exponent", 30.0)
            p.finish()
            if not (0.0 <= exponent <= 1e5):
                p.error_prop("exponent", "phong exponent %r outside [0, 1e5] cannot be "
                                         "expressed" % exponent)
            # A diffuse + specular sum above 1 is rescaled by the loader exactly as 0.6's
            # ensureEnergyConservation does (FORMAT.md), so it is copied as given.
            return {"type": "phong", "diffuse_reflectance": diff, "specular_reflectance": spec,
                    "exponent": exponent, "twosided": False}
        if btype in ("conductor", "roughconductor"):
            rough = btype == "roughconductor"
            if rough:
                dist, alpha = self.microfacet(p, node)
            eta, k = self.conductor_ior(p, node)
            spec = p.color("specular_reflectance", [1.0, 1.0, 1.0], lo=0.0, hi=1.0)
            p.finish()
            mat = {"type": btype}
            if rough:
                mat["distribution"] = dist
                mat["alpha"] = alpha
            if eta is not None:
                mat["eta"] = eta
                mat["k"] = k
            mat["specular_reflectance"] = spec
            mat["twosided"] = False
            return mat
        if btype == "dielectric":
            int_ior, ext_ior = self.interface_ior(p, node, "bk7")
            spec_r = p.color("specular_reflectance", [1.0, 1.0, 1.0], lo=0.0, hi=1.0)
            spec_t = p.color("specular_transmittance", [1.0, 1.0, 1.0], lo=0.0, hi=1.0)
            p.finish()
            return {"type": "dielectric", "int_ior": int_ior, "ext_ior": ext_ior,
                    "specular_reflectance": spec_r, "specular_transmittance": spec_t}
        if btype in ("roughdielectric", "thindielectric"):
            rough = btype == "roughdielectric"
            if rough:
                dist, alpha = self.microfacet(p, node)
            int_ior, ext_ior = self.interface_ior(p, node, "bk7")
            spec_r = p.color("specular_reflectance", [1.0, 1.0, 1.0], lo=0.0, hi=1.0)
            spec_t = p.color("specular_transmittance", [1.0, 1.0, 1.0], lo=0.0, hi=1.0)
            p.finish()
            mat = {"type": btype}
            if rough:
                mat["distribution"] = dist
                mat["alpha"] = alpha
            mat.update({"int_ior": int_ior, "ext_ior": ext_ior, "specular_reflectance": spec_r,
                        "specular_transmittance": spec_t})
            return mat
        if btype in ("plastic", "roughplastic"):
            rough = btype == "roughplastic"
            if rough:
                dist, alpha = self.microfacet(p, node)
            int_ior, ext_ior = self.interface_ior(p, node, "polypropylene")
            diff = p.color("diffuse_reflectance", [0.5, 0.5, 0.5], lo=0.0, hi=1.0, texture=True)
            spec = p.color("specular_reflectance", [1.0, 1.0, 1.0], lo=0.0, hi=1.0)
            nonlinear = p.boolean("nonlinear", False)
            p.finish()
            mat = {"type": btype}
            if rough:
                mat["distribution"] = dist
                mat["alpha"] = alpha
            mat.update({"int_ior": int_ior, "ext_ior": ext_ior, "diffuse_reflectance": diff,
                        "specular_reflectance": spec, "nonlinear": nonlinear,
                        "twosided": False})
            return mat
        self.error(node, 'unsupported bsdf type "%s" (supported: %s)'
                   % (btype, self.SUPPORTED_BSDFS))

    def convert_mask(self, node):
        """Mitsuba's mask: the nested material with "opacity" (number or texture).
        Mitsuba 3's opacity is a scalar (a float texture: an RGB image gives its luminance,
        the alpha channel is dropped; checked with mitsuba 3.9.1). Mitsuba 0.x's is per
        channel (a Spectrum: eval = opacity * f, null lobe 1 - opacity, its luminance the
        sampling probability), the same only when it is grey."""
        old = self.version < (2, 0, 0)
        p = self.props(node)
        opacity = p.color("opacity", [0.5, 0.5, 0.5], lo=0.0, hi=1.0, texture=True)
        children = p.objects()
        p.finish()
        if len(children) != 1 or children[0].tag != "bsdf":
            self.error(node, "mask needs exactly one nested bsdf (got %d objects)"
                       % len(children))
        inner = children[0]
        if isinstance(opacity, dict):
            if old:
                where = p.ref_of.get("opacity", node)
                if not self.luminance_opacity:
                    self.error(where, "a Mitsuba 0.x mask opacity texture is per colour channel "
                                      "(RGB of the image, alpha dropped); lumenfarm's opacity is "
                                      "one number (Mitsuba 3: the luminance); cannot be expressed "
                                      "exactly (--luminance-opacity substitutes Mitsuba 3's "
                                      "luminance, an approximation)")
                self.warn("line %d: mask opacity texture %s: Mitsuba 0.x's per-channel opacity "
                          "SUBSTITUTED by Mitsuba 3's scalar (luminance) opacity "
                          "(--luminance-opacity)" % (where.line, opacity["file"]))
            value = opacity
        else:
            if len(set(opacity)) != 1:
                self.error(self.prop_node(node, "opacity") or node,
                           "a coloured opacity %r cannot be expressed (lumenfarm's opacity is "
                           "one number)" % (opacity,))
            value = opacity[0]
        itype = inner.attrs.get("type")
        if itype == "mask":
            self.error(inner, "a mask inside a mask cannot be expressed")
        mat = self.convert_bsdf(inner)
        mat["opacity"] = value
        return mat

    TEXTURE_EXTS = (".png", ".jpg", ".jpeg", ".exr")

    def convert_texture(self, node):
        """A <texture type="bitmap"> as a FORMAT.md texture object (memoised per node)."""
        key = id(node)
        if key in self.texture_of_node:
            return dict(self.texture_of_node[key])
        old = self.version < (2, 0, 0)
        ttype = node.attrs.get("type")
        if ttype != "bitmap":
            self.error(node, 'texture type "%s" cannot be expressed (supported: bitmap)' % ttype)
        p = self.props(node)
        filename = p.string("filename", None)
        if filename is None:
            self.error(node, 'bitmap texture needs a "filename" string')
        if not filename.lower().endswith(self.TEXTURE_EXTS):
            p.error_prop("filename", 'texture file "%s": lumenfarm reads PNG, JPEG and OpenEXR '
                                     "only" % filename)
        # Mitsuba 3: bilinear (default) or nearest. Mitsuba 0.x: ewa (default), trilinear,
        # nearest, and an undocumented bilinear; 0.x's nearest and bilinear read MIP level 0
        # exactly as Mitsuba 3 does (texel centres at (i + 0.5) / size, wrap repeat), its ewa
        # and trilinear filter with the ray footprint, which lumenfarm does not have.
        filt = p.string("filter_type", "ewa" if old else "bilinear").lower()
        if filt in ("ewa", "trilinear") and old:
            where = self.prop_node(node, "filter_type") or node
            if not self.bilinear_textures:
                self.error(where, 'texture filter "%s" (Mitsuba 0.x, %s) cannot be expressed: '
                                  "it filters over the ray footprint (MIP map); lumenfarm "
                                  "textures are bilinear or nearest (--bilinear-textures "
                                  "substitutes bilinear, an approximation)"
                           % (filt, "its default" if where is node else "given"))
            self.warn('line %d: texture "%s": filter "%s" SUBSTITUTED by bilinear '
                      "(--bilinear-textures)" % (where.line, filename, filt))
            filt = "bilinear"
        if filt not in ("bilinear", "nearest"):
            p.error_prop("filter_type", 'texture filter "%s" cannot be expressed (supported: '
                                        "bilinear, nearest)" % filt)
        raw = False
        if old:
            if p.has("gamma"):
                p.error_prop("gamma", "a 0.x bitmap gamma override cannot be expressed")
            if p.has("channel"):
                p.error_prop("channel", "a single-channel texture (0.x channel) cannot be "
                                        "expressed")
            for name, neutral in (("uscale", 1.0), ("vscale", 1.0), ("uoffset", 0.0),
                                  ("voffset", 0.0)):
                if p.float(name, neutral) != neutral:
                    p.error_prop(name, "%s (a uv transform) cannot be expressed" % name)
            p.float("max_anisotropy", 20.0)   # ewa only: replaced or refused above
            p.boolean("cache", False)         # MIP map cache file
            wraps = [p.string(n, None) for n in ("wrap_mode", "wrap_mode_u", "wrap_mode_v")]
        else:
            raw = p.boolean("raw", False)
            m = p.transform("to_uv")
            if m != self.identity():
                p.error_prop("to_uv", "a texture to_uv transform cannot be expressed")
            fmt = p.string("format", "variant")
            if fmt != "variant":
                p.error_prop("format", 'bitmap format "%s" cannot be expressed' % fmt)
            p.boolean("accel", True)          # lookup acceleration only
            wraps = [p.string("wrap_mode", None)]
        for name, w in zip(("wrap_mode", "wrap_mode_u", "wrap_mode_v"), wraps):
            if w is not None and w != "repeat":
                p.error_prop(name, 'wrap mode "%s" cannot be expressed (lumenfarm: repeat)' % w)
        if p.objects():
            self.error(p.objects()[0], "unexpected nested object in a texture")
        p.finish()
        tex = {"type": "bitmap", "file": self.resolve_asset(node, filename), "raw": raw,
               "filter": filt}
        self.texture_of_node[key] = tex
        return dict(tex)

    def interface_ior(self, p, node, int_default):
        """int_ior / ext_ior as numbers (named IORs resolved), with Mitsuba's and the loader's
        constraints: both positive (FORMAT.md: in [1e-3, 100]) and different."""
        int_ior = p.ior("int_ior", int_default)
        ext_ior = p.ior("ext_ior", "air")
        for name, v in (("int_ior", int_ior), ("ext_ior", ext_ior)):
            if v < 0:
                p.error_prop(name, "negative index of refraction")
            if not (1e-3 <= v <= 100.0):
                p.error_prop(name, "index of refraction %r outside [0.001, 100] cannot be "
                                   "expressed" % v)
        if int_ior == ext_ior:
            self.error(node, "int_ior equals ext_ior (%r): an invisible interface cannot be "
                             "expressed (lumenfarm refuses it; Mitsuba 3 too, for dielectrics)"
                       % int_ior)
        return int_ior, ext_ior

    def microfacet(self, p, node):
        """distribution and isotropic alpha of Mitsuba's microfacet models (default beckmann,
        0.1). alpha_u = alpha_v is isotropic; anything anisotropic is an error."""
        dist = p.string("distribution", "beckmann")
        if dist not in ("beckmann", "ggx"):
            p.error_prop("distribution", 'microfacet distribution "%s" cannot be expressed '
                                         "(supported: beckmann, ggx)" % dist)
        has_a, has_u, has_v = p.has("alpha"), p.has("alpha_u"), p.has("alpha_v")
        if has_a and (has_u or has_v):
            self.error(node, 'give either "alpha" or "alpha_u"/"alpha_v", not both')
        if has_u != has_v:
            self.error(node, 'give both "alpha_u" and "alpha_v"')
        if has_u:
            au, av = p.float("alpha_u", None), p.float("alpha_v", None)
            if au != av:
                p.error_prop("alpha_v", "anisotropic roughness (alpha_u %r != alpha_v %r) "
                                        "cannot be expressed" % (au, av))
            alpha, name = au, "alpha_u"
        else:
            alpha, name = p.float("alpha", 0.1), "alpha"
        if not (1e-4 <= alpha <= 1.0):
            p.error_prop(name, "roughness %r outside [1e-4, 1] cannot be expressed" % alpha)
        # Visible-normal sampling changes how directions are sampled, not the image.
        p.boolean("sample_visible", True)
        return dist, alpha

    def conductor_ior(self, p, node):
        """(eta, k) of a conductor or roughconductor, or (None, None) for material "none"."""
        old = self.version < (2, 0, 0)
        material = p.string("material", "Cu" if old else "none")
        has_eta, has_k = p.has("eta"), p.has("k")
        # Mitsuba's conductor Fresnel term (fresnel_conductor in Mitsuba 3,
        # fresnelConductorExact in 0.x) depends on eta^2, k^2 and (eta k)^2 only, so the signs
        # of fitted RGB data do not matter: eta is kept (FORMAT.md allows [-100, 100]) and a
        # negative k is written as |k|, the same reflectance.
        eta = p.color("eta", None, lo=-100.0, hi=100.0)
        k = p.color("k", None, lo=-100.0, hi=100.0)
        if k is not None and any(c < 0 for c in k):
            self.note("line %d: conductor k %r has a negative component; written as |k| (the "
                      "Fresnel term depends on k^2 only)" % (self.prop_node(node, "k").line, k))
            k = [abs(c) for c in k]
        if old:
            ext_eta = p.ior("ext_eta", "air")
            # Mitsuba 0.x: eta/k default to the material preset (copper by default) and
            # both are divided by ext_eta.
            if material.lower() != "none" and not (has_eta and has_k):
                self.error(node, 'conductor preset material "%s" (Mitsuba 0.x default: Cu) '
                                 "is spectral data whose 0.x RGB conversion is not known "
                                 "here; give both eta and k, or material \"none\"" % material)
            if material.lower() == "none" and not (has_eta or has_k):
                return None, None
            if eta is None:
                eta = [0.0, 0.0, 0.0]
            if k is None:
                k = [1.0, 1.0, 1.0]
            if ext_eta <= 0:
                p.error_prop("ext_eta", "ext_eta must be positive")
            if ext_eta != 1.0:
                eta = [c / ext_eta for c in eta]
                k = [c / ext_eta for c in k]
            return eta, k
        if material != "none":
            if has_eta or has_k:
                self.error(node, "conductor: give either (eta, k) or material, not both")
            if material not in CONDUCTOR_RGB:
                p.error_prop("material", 'unknown conductor material "%s" (known: none, %s)'
                             % (material, ", ".join(sorted(CONDUCTOR_RGB))))
            eta, k = CONDUCTOR_RGB[material]
            return list(eta), list(k)
        if has_eta or has_k:
            if eta is None:
                eta = [0.0, 0.0, 0.0]   # Mitsuba 3's default
            if k is None:
                k = [1.0, 1.0, 1.0]     # Mitsuba 3's default
            return eta, k
        return None, None

    # ---------------------------------------------------------------- shapes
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

    def resolve_asset(self, node, filename):
        xml_dir = os.path.dirname(os.path.abspath(self.xml_path))
        path = filename if os.path.isabs(filename) else os.path.join(xml_dir, filename)
        path = os.path.normpath(path)
        if not os.path.isfile(path):
            self.error(node, 'file "%s" not found (looked for %s)' % (filename, path))
        if self.assets_root is not None:
            root = os.path.abspath(self.assets_root)
            rel = os.path.relpath(path, root)
            if rel.startswith(os.pardir + os.sep) or rel == os.pardir or os.path.isabs(rel):
                self.error(node, 'file "%s" (%s) is not under --assets-root %s'
                           % (filename, path, root))
            return rel.replace(os.sep, "/")
        out_dir = os.path.dirname(os.path.abspath(self.out_path))
        return os.path.relpath(path, out_dir).replace(os.sep, "/")

    # ---------------------------------------------------------------- emitters
    def convert_area_emitter(self, node):
        etype = node.attrs.get("type")
        if etype != "area":
            self.error(node, 'unsupported emitter type "%s" on a shape (supported: area)' % etype)
        p = self.props(node)
        radiance = p.color("radiance", None, lo=0.0, emitter=True)
        if radiance is None:
            self.error(node, 'area emitter needs "radiance"')
        p.float("sampling_weight", 1.0)   # changes sampling only, not the image
        if p.objects():
            self.error(p.objects()[0], "unexpected nested object in an emitter")
        p.finish()
        return {"type": "area", "radiance": radiance}

    def convert_top_emitter(self, node):
        etype = node.attrs.get("type")
        if etype == "envmap":
            return self.convert_envmap(node)
        if etype != "point":
            if etype == "area":
                self.error(node, "an area emitter must be nested in a shape")
            self.error(node, 'unsupported emitter type "%s" (supported: point, envmap; area '
                             "inside a shape)" % etype)
        p = self.props(node)
        has_pos, has_tw = p.has("position"), p.has("to_world")
        if has_pos and has_tw:
            self.error(node, 'give only one of "position" and "to_world"')
        if has_tw:
            m = p.transform("to_world")
            position = [m[0][3], m[1][3], m[2][3]]
        else:
            position = p.point("position", [0.0, 0.0, 0.0])
        intensity = p.color("intensity", None, lo=0.0, emitter=True)
        if intensity is None:
            self.error(node, 'point emitter needs "intensity"')
        p.float("sampling_weight", 1.0)
        if p.objects():
            self.error(p.objects()[0], "unexpected nested object in an emitter")
        p.finish()
        return {"type": "point", "position": position, "intensity": intensity}

    def convert_envmap(self, node):
        """Mitsuba 3's envmap: filename (a linear OpenEXR), scale, to_world (a rotation)."""
        old = self.version < (2, 0, 0)
        if old:
            # Mitsuba 0.x's envmap is not Mitsuba 3's: rays with differentials (camera rays)
            # get a filtered MIP-map lookup (filterType, EWA by default), and sampleDirect()
            # interpolates with texel centres at integer positions while eval() uses
            # uv * size - 0.5. Neither can be expressed.
            if not self.bilinear_textures:
                self.error(node, "a Mitsuba 0.x envmap cannot be expressed: 0.x filters the "
                                 "lookups of camera rays through its MIP map (filterType, EWA "
                                 "by default) and its direct sampling interpolates texels "
                                 "differently from its evaluation; lumenfarm's envmap is "
                                 "Mitsuba 3's (bilinear) (--bilinear-textures substitutes it, "
                                 "an approximation)")
            self.warn("line %d: Mitsuba 0.x envmap SUBSTITUTED by Mitsuba 3's (bilinear "
                      "lookups everywhere, --bilinear-textures)" % node.line)
        if self.envmap_seen is not None:
            self.error(node, "more than one envmap (previous at line %d): Mitsuba 3 allows one "
                             "environment emitter" % self.envmap_seen.line)
        self.envmap_seen = node
        p = self.props(node)
        filename = p.string("filename", None)
        if filename is None:
            if p.objects():
                self.error(p.objects()[0], "an envmap from a nested bitmap cannot be expressed "
                                           "(give a filename)")
            self.error(node, 'envmap needs a "filename" string')
        if not filename.lower().endswith((".exr", ".hdr")):
            p.soft_error_prop("filename", "envmap file \"%s\" is not an OpenEXR (.exr) or RGBE "
                                          "(.hdr) file: Mitsuba would convert an 8-bit/sRGB "
                                          "image, lumenfarm reads linear OpenEXR and Radiance "
                                          "RGBE only" % filename)
        scale = p.float("scale", 1.0)
        if scale < 0.0:
            p.soft_error_prop("scale", "negative scale")
        m = p.transform("to_world")
        filt = p.string("filter_type", "ewa" if old else "bilinear")
        if old and filt in ("ewa", "trilinear"):
            filt = "bilinear"          # substituted (warned above)
        if old:
            if p.has("gamma"):
                p.soft_error_prop("gamma", "a 0.x envmap gamma override cannot be expressed")
            p.boolean("cache", False)
            p.float("max_anisotropy", 20.0)
        if filt != "bilinear":
            p.soft_error_prop("filter_type", 'envmap filter_type "%s" cannot be expressed (lumenfarm '
                                        "interpolates bilinearly, Mitsuba 3's default)" % filt)
        p.boolean("mis_compensation", False)   # changes the sampling density only
        p.float("sampling_weight", 1.0)
        if p.objects():
            self.error(p.objects()[0], "unexpected nested object in an envmap")
        p.finish()
        where = self.prop_node(node, "to_world") or node
        if m[3] != [0.0, 0.0, 0.0, 1.0]:
            self.error(where, "projective envmap to_world cannot be expressed")
        for i in range(3):
            for j in range(3):
                dot = sum(m[r][i] * m[r][j] for r in range(3))
                if abs(dot - (1.0 if i == j else 0.0)) > self.rigid_tol:
                    self.error(where, "envmap to_world must be a rotation (Mitsuba 3 does not "
                                      "normalise the looked-up direction, so a scale or shear "
                                      "is not expressible): dot(column %d, column %d) = %r"
                               % (i, j, dot))
        if self.det3(m) <= 0.0:
            self.error(where, "envmap to_world must be a rotation (determinant %r, mirrored)"
                       % self.det3(m))
        light = {"type": "envmap", "file": self.resolve_asset(node, filename)}
        # Directions ignore the translation column; it is copied as given.
        light["transform"] = [v for row in m for v in row]
        light["scale"] = scale
        return light

    @staticmethod
    def prop_node(node, name):
        for prop in node.children:
            if prop.attrs.get("name") == name:
                return prop
        return None

    # ---------------------------------------------------------------- sensor and settings
    def convert_sensor(self, node):
        stype = node.attrs.get("type")
        if stype != "perspective":
            self.error(node, 'unsupported sensor type "%s" (supported: perspective)' % stype)
        p = self.props(node)
        fov, axis = self.sensor_fov(node, p)
        # Mitsuba 3's ProjectiveCamera: near_clip (default 1e-2) and far_clip (default 1e4),
        # 0 < near < far; lumenfarm's camera keys of the same names and defaults clip camera
        # rays and light tracing's connections to the camera as Mitsuba's perspective does.
        near = p.float("near_clip", 1e-2)
        far = p.float("far_clip", 1e4)
        if not (math.isfinite(near) and near > 0.0):
            p.soft_error_prop("near_clip", "near_clip must be greater than zero (and finite)")
        elif not (math.isfinite(far) and near < far):
            p.soft_error_prop("far_clip" if p.has("far_clip") else "near_clip",
                              "near_clip (%r) must be smaller than far_clip (%r), both finite"
                              % (near, far))
        if p.has("focus_distance"):
            p.float("focus_distance", far)
            self.note("line %d: sensor focus_distance has no effect on a pinhole (perspective) "
                      "camera" % self.prop_node(node, "focus_distance").line)
        m = p.transform("to_world")
        p.float("shutter_open", 0.0)
        p.float("shutter_close", 0.0)
        for name in ("principal_point_offset_x", "principal_point_offset_y"):
            if p.has(name) and p.float(name, 0.0) != 0.0:
                p.soft_error_prop(name, "a principal point offset cannot be expressed")
        film = sampler = None
        for o in p.objects():
            if o.tag == "film" and film is None:
                film = o
            elif o.tag == "sampler" and sampler is None:
                sampler = o
            else:
                self.soft_error(o, "unexpected <%s> in the sensor" % o.tag)
        p.finish()   # every other parameter is an error here

        camera = {"type": "perspective"}
        camera.update(self.camera_frame(node, m))
        camera["fov"] = fov
        camera["fov_axis"] = axis
        if p.has("near_clip"):
            camera["near_clip"] = near     # the defaults are Mitsuba's and are not written
        if p.has("far_clip"):
            camera["far_clip"] = far
        width, height, filt = self.convert_film(film, node)
        camera["width"] = width
        camera["height"] = height
        if filt != "box":
            camera["filter"] = filt      # box is the default and is not written
        if sampler is not None:
            self.convert_sampler(sampler)
        else:
            self.note("no sampler: Mitsuba's default is independent with 4 spp")
        return camera

    # 36 x 24 mm film: a focal length gives the fov along its diagonal (Mitsuba 3).
    FILM_DIAGONAL_MM = math.sqrt(36.0 * 36.0 + 24.0 * 24.0)

    def sensor_fov(self, node, p):
        """(fov, fov_axis) as Mitsuba 3's parse_fov (src/render/sensor.cpp) reads them: "fov"
        along "fov_axis", or else "focal_length" (default "50mm"; a trailing "mm" is dropped)
        as fov = 2 atan(sqrt(36^2 + 24^2) / (2 f)) along the diagonal, "fov_axis" unread."""
        if p.has("fov") and p.has("focal_length"):
            self.soft_error(node, 'give either "focal_length" or "fov", not both (Mitsuba '
                                  "refuses both)")
        if p.has("fov"):
            fov = p.float("fov", None)
            if not (0.0 < fov < 180.0):
                p.soft_error_prop("fov", "fov must be in (0, 180)")
            axis = p.string("fov_axis", "x")
            if axis.lower() not in ("x", "y", "diagonal", "smaller", "larger"):
                p.soft_error_prop("fov_axis", 'unknown fov_axis "%s"' % axis)
            return fov, axis.lower()
        text = p.string("focal_length", "50mm")
        if p.has("fov_axis"):
            p.string("fov_axis", "x")
            self.note("line %d: sensor fov_axis is ignored with a focal_length (Mitsuba 3 "
                      "measures the focal length's fov along the 36x24 mm film's diagonal)"
                      % self.prop_node(node, "fov_axis").line)
        num = text[:-2] if text.endswith("mm") else text
        try:
            f = float(num)
        except ValueError:
            f = None
        if f is None or not math.isfinite(f) or f <= 0.0:
            p.soft_error_prop("focal_length", 'could not parse the focal length "%s" (must be '
                                              "<x>mm with x > 0)" % text)
            return 45.0, "x"
        fov = 2.0 * math.degrees(math.atan(self.FILM_DIAGONAL_MM / (2.0 * f)))
        if not p.has("focal_length"):
            self.note("sensor without fov or focal_length: Mitsuba's default focal_length "
                      "50mm, fov %r along the diagonal" % fov)
        return fov, "diagonal"

    def camera_frame(self, node, m):
        where = node
        for prop in node.children:
            if prop.tag == "transform" and prop.attrs.get("name") == "to_world":
                where = prop
        if any(abs(m[3][j] - (1.0 if j == 3 else 0.0)) > 0.0 for j in range(4)):
            self.error(where, "camera to_world has a projective last row %r" % (m[3],))
        cols = [[m[i][j] for i in range(3)] for j in range(3)]
        for i in range(3):
            for j in range(3):
                dot = sum(a * b for a, b in zip(cols[i], cols[j]))
                want = 1.0 if i == j else 0.0
                if abs(dot - want) > self.rigid_tol:
                    self.error(where, "camera to_world is not a rigid look-at: dot(column %d, "
                                      "column %d) = %r, should be %r within %g (scale or shear "
                                      "cannot be expressed)"
                               % (i, j, dot, want, self.rigid_tol))
        d = self.det3(m)
        if abs(d - 1.0) > self.rigid_tol:
            self.error(where, "camera to_world determinant is %r, not +1 (mirrored camera)" % d)
        eye = [m[0][3], m[1][3], m[2][3]]
        direction, up = cols[2], cols[1]
        return {"eye": eye, "target": [e + v for e, v in zip(eye, direction)], "up": list(up)}

    def convert_film(self, film, sensor):
        if film is None:
            self.note("no film: Mitsuba's default is 768x576")
            self.error(sensor, "the sensor has no <film>: Mitsuba's default film uses a "
                               "gaussian reconstruction filter, which cannot be expressed")
        ftype = film.attrs.get("type")
        if ftype not in ("hdrfilm", "ldrfilm"):
            self.error(film, 'unsupported film type "%s" (supported: hdrfilm, ldrfilm)' % ftype)
        p = self.props(film)
        width = p.integer("width", 768)
        height = p.integer("height", 576)
        if width <= 0 or height <= 0:
            self.error(film, "film size must be positive")
        # output encodings only: they do not change the linear image
        for name in ("file_format", "pixel_format", "component_format", "tonemap_method"):
            p.string(name, None)
        for name in ("gamma", "exposure", "key", "burn"):
            p.float(name, 0.0)
        p.boolean("banner", False)
        for name in ("sample_border", "high_quality_edges"):
            if p.boolean(name, False):
                p.error_prop(name, "%s cannot be expressed" % name)
        rfilters = [o for o in p.objects() if o.tag == "rfilter"]
        for o in p.objects():
            if o.tag != "rfilter":
                self.error(o, "unexpected <%s> in the film" % o.tag)
        p.finish()   # crop_* etc. are errors here
        if len(rfilters) > 1:
            self.error(rfilters[1], "more than one rfilter")
        hint = " (--allow-box-filter substitutes lumenfarm's box filter, an approximation)"
        if not rfilters:
            if self.allow_box_filter:
                self.warn("line %d: the film has no <rfilter> (Mitsuba's default is gaussian): "
                          "APPROXIMATED by lumenfarm's box filter (--allow-box-filter); the "
                          "image is not Mitsuba's" % film.line)
                return width, height, "box"
            self.error(film, "the film has no <rfilter>: Mitsuba's default is gaussian, "
                             "lumenfarm uses a box filter" + hint)
        rf = rfilters[0]
        if rf.attrs.get("type") == "tent":
            # Mitsuba's tent, radius 1 (its default) is FORMAT.md's "tent"
            rp = self.props(rf)
            radius = rp.float("radius", 1.0)
            if radius == 1.0:
                rp.finish()
                return width, height, "tent"
            if not self.allow_box_filter:
                rp.error_prop("radius", "tent filter radius %r cannot be expressed (lumenfarm's "
                                        "tent has radius 1)" % radius + hint)
        if rf.attrs.get("type") != "box":
            if self.allow_box_filter:
                rp = self.props(rf)
                rp.used.update(rp.entries)      # the whole filter is replaced
                rp.finish()
                self.warn('line %d: reconstruction filter "%s" APPROXIMATED by lumenfarm\'s box '
                          "filter (--allow-box-filter); the image is not Mitsuba's"
                          % (rf.line, rf.attrs.get("type")))
                return width, height, "box"
            self.error(rf, 'reconstruction filter "%s" cannot be expressed (lumenfarm uses box)'
                       % rf.attrs.get("type") + hint)
        rp = self.props(rf)
        if rp.has("radius") and rp.float("radius", 0.5) != 0.5:
            rp.error_prop("radius", "box filter radius other than 0.5 cannot be expressed")
        rp.finish()
        return width, height, "box"

    def convert_sampler(self, node):
        stype = node.attrs.get("type")
        known = ("independent", "stratified", "multijitter", "orthogonal", "ldsampler",
                 "halton", "hammersley", "sobol")
        if stype not in known:
            self.error(node, 'unknown sampler type "%s"' % stype)
        p = self.props(node)
        spp = p.integer("sample_count", 4)
        p.integer("seed", 0)
        p.boolean("jitter", True)
        p.integer("scramble", 0)
        p.integer("dimension", 0)
        p.float("strength", 0.0)
        p.finish()
        self.spp = spp
        self.note("sampler %s sample_count=%d (not part of the scene file; use the command line)"
                  % (stype, spp))

    # The integrators whose image lumenfarm reproduces, and the --algo that renders it: the
    # integrator is a command-line choice, not part of the scene file. Mitsuba 3 has no bdpt;
    # volpath without media is path.
    INTEGRATOR_ALGO = {"path": "pt", "volpath": "pt"}
    INTEGRATOR_ALGO_0X = {"path": "pt", "volpath": "pt", "bdpt": "bpt"}

    def convert_integrator(self, node):
        itype = node.attrs.get("type")
        old = self.version < (2, 0, 0)
        table = self.INTEGRATOR_ALGO_0X if old else self.INTEGRATOR_ALGO
        if itype not in table:
            if not self.any_integrator:
                self.error(node, 'integrator type "%s" cannot be expressed (its image differs '
                                 "from a path tracer's; supported: %s); --any-integrator "
                                 "converts the scene anyway and leaves the integrator to the "
                                 "command line" % (itype, ", ".join(sorted(table))))
            self.convert_other_integrator(node, itype)
            return
        p = self.props(node)
        max_depth = p.integer("max_depth", -1)
        p.integer("rr_depth", 5)                 # Russian roulette: unbiased
        if old and p.boolean("strict_normals", False):
            # Mitsuba 0.5/0.6's strictNormals drops a path vertex whose direction is on
            # different sides of the geometric and the shading normal. lumenfarm (as
            # Mitsuba 3) does not; it matters only where shading normals are inconsistent.
            self.warn("line %d: integrator strict_normals=true IGNORED: it changes Mitsuba "
                      "0.5/0.6's result only at shading-normal inconsistencies (directions on "
                      "different sides of the geometric and the shading normal), which "
                      "lumenfarm, like Mitsuba 3, shades as they come"
                      % self.prop_node(node, "strict_normals").line)
        if p.boolean("hide_emitters", False):
            p.error_prop("hide_emitters", "hide_emitters cannot be expressed")
        if p.objects():
            self.error(p.objects()[0], "unexpected nested object in the integrator")
        p.finish()
        self.max_depth = max_depth
        self.note("integrator %s max_depth=%d (path segments; -1 = unlimited). Not part of the "
                  "scene file: pass it on the command line (render with --algo %s%s)"
                  % (itype, max_depth, table[itype],
                     "" if max_depth < 0 else " --max-depth %d" % max_depth))

    def convert_other_integrator(self, node, itype):
        """--any-integrator: an integrator lumenfarm lacks (direct, sppm, ...) is left out of
        the conversion with a note; its parameters are not read (the scene itself is still
        converted exactly)."""
        self.check_object_attrs(node)
        self.note("line %d: integrator %s is not available in lumenfarm; render with --algo "
                  "pt|bpt|vcm (--any-integrator: its parameters are not converted; the image "
                  "is that of the chosen algorithm)" % (node.line, itype))

    # ---------------------------------------------------------------- top level
    def convert(self):
        with open(self.xml_path, "rb") as f:
            data = f.read()
        root = self.parse(data)
        if root.tag != "scene":
            self.error(root, "root element must be <scene>")
        for key, value in root.attrs.items():
            if "$" in value:
                for pname, pval in sorted(self.defines.items(), key=lambda kv: -len(kv[0])):
                    value = value.replace("$" + pname, pval)
                root.attrs[key] = value
        self.check_attrs(root, {"version"}, required={"version"})
        self.version = self.parse_version(root.attrs["version"])
        if self.version is None:
            self.error(root, 'could not parse version "%s"' % root.attrs["version"])
        if self.version < (2, 0, 0):
            self.upgrade(root)
        self.substitute(root)

        # ids (forward references are allowed, as in Mitsuba)
        for n in self.walk(root):
            if n is root:
                continue
            if n.tag in OBJECT_TAGS and "id" in n.attrs:
                ident = n.attrs["id"]
                if ident in self.ids:
                    self.error(n, 'duplicate id "%s" (previous at line %d)'
                               % (ident, self.ids[ident].line))
                if not ident:
                    self.error(n, "empty id")
                if ident.startswith("_") and self.version >= (2, 0, 0):
                    self.error(n, "ids starting with '_' are reserved in Mitsuba")
                self.ids[ident] = n

        state = {"camera": None, "integrator": False, "sensor_failed": False}
        shapes, lights = [], []
        self.max_depth = None
        self.spp = None

        def top(child):
            tag = child.tag
            if tag == "default":
                return
            if tag == "integrator":
                if state["integrator"]:
                    self.error(child, "more than one integrator")
                state["integrator"] = True
                self.convert_integrator(child)
            elif tag == "sensor":
                if state["camera"] is not None or state["sensor_failed"]:
                    self.error(child, "more than one sensor")
                self.check_object_attrs(child)
                try:
                    state["camera"] = self.convert_sensor(child)
                except ConversionError:
                    state["sensor_failed"] = True
                    raise
            elif tag == "bsdf":
                self.check_object_attrs(child)
                suggested = child.attrs.get("id") or "bsdf-line%d" % child.line
                self.material_for(child, suggested)
            elif tag == "shape":
                self.check_object_attrs(child)
                try:
                    shapes.append(self.convert_shape(child, len(shapes)))
                except ConversionError:
                    if self.all_errors:
                        # also report the shape's inline bsdfs, which it did not reach
                        for o in child.children:
                            if o.tag == "bsdf":
                                self.collect(lambda: self.material_for(
                                    o, child.attrs.get("id", "shape") + "-bsdf"))
                    raise
            elif tag == "emitter":
                self.check_object_attrs(child)
                lights.append(self.convert_top_emitter(child))
            elif tag == "texture":
                self.check_object_attrs(child)
                self.convert_texture(child)        # checked; used where it is referenced
            elif tag in ("medium", "phase", "volume", "spectrum"):
                self.error(child, "<%s> is not supported (media and spectra cannot be "
                                  "expressed)" % tag)
            elif tag in ("include", "alias", "path"):
                self.error(child, "<%s> is not supported" % tag)
            elif tag in PROPERTY_TAGS or tag == "ref":
                self.error(child, "unexpected <%s> at the top level of the scene" % tag)
            else:
                self.error(child, 'unexpected tag "%s"' % tag)

        for child in root.children:
            self.collect(lambda: top(child))
        camera = state["camera"]
        if camera is None and not state["sensor_failed"]:
            self.collect(lambda: self.error(root, "the scene has no <sensor>: Mitsuba's automatic "
                                                  "default camera cannot be expressed"))
        if self.errors:
            self.errors.sort(key=lambda e: e[0])    # stable: document order
            raise ConversionError("\n".join(text for _, text in self.errors) +
                                  "\n%s: %d error(s)" % (self.xml_path, len(self.errors)))
        integrator_seen = state["integrator"]
        if not integrator_seen:
            self.note("no integrator: Mitsuba's default is path with max_depth=-1 (unlimited); "
                      "render with --algo pt")
        return {"format": FORMAT_ID, "camera": camera, "materials": self.materials,
                "shapes": shapes, "lights": lights}

    def collect(self, fn):
        """Runs fn; in --all-errors mode a ConversionError is recorded (once) and conversion
        goes on with the next element, otherwise it propagates."""
        try:
            fn()
        except ConversionError as e:
            if not self.all_errors:
                raise
            self.record(e)

    def check_object_attrs(self, node):
        self.check_attrs(node, {"type", "id", "name"}, required={"type"})


class Props:
    """The parameters of one Mitsuba object; every one must be consumed (or it is an error)."""

    def __init__(self, conv, node):
        self.conv = conv
        self.node = node
        self.entries = {}      # name -> property Node
        self.nested = []       # nested object Nodes (refs resolved), in order
        self.nested_src = []   # the node that introduced each (the object itself or the <ref>)
        self.used = set()
        self.ref_of = {}       # name -> the <ref> that brought a texture in (for messages)
        conv.check_attrs(node, {"type", "id", "name"}, required={"type"})
        for child in node.children:
            tag = child.tag
            if tag in PROPERTY_TAGS:
                if "type" in child.attrs:
                    conv.error(child, "<%s type=...> (a texture or spectrum plugin) is not "
                                      "supported" % tag)
                name = child.attrs.get("name")
                if not name:
                    conv.error(child, 'property without a "name"')
                if name.startswith("_"):
                    conv.error(child, "parameter names starting with '_' are reserved")
                if name in self.entries:
                    conv.error(child, 'parameter "%s" given twice (first at line %d)'
                               % (name, self.entries[name].line))
                if tag != "transform" and child.children:
                    conv.error(child.children[0], "a <%s> property cannot have children" % tag)
                self.entries[name] = child
            elif tag == "ref":
                conv.check_attrs(child, {"id", "name"}, required={"id"})
                target = conv.ids.get(child.attrs["id"])
                if target is None:
                    conv.error(child, 'reference to unknown id "%s"' % child.attrs["id"])
                if target.tag == "spectrum":
                    conv.error(child, "spectrum objects are not supported")
                if target.tag == "texture":
                    self._add_texture(child.attrs.get("name"), target, child)
                    continue
                self.nested.append(target)
                self.nested_src.append(child)
            elif tag in OBJECT_TAGS:
                conv.check_attrs(child, {"type", "id", "name"}, required={"type"})
                if tag == "texture":
                    self._add_texture(child.attrs.get("name"), child, child)
                    continue
                self.nested.append(child)
                self.nested_src.append(child)
            elif tag in TRANSFORM_OPS:
                conv.error(child, "transform operations can only occur in a <transform>")
            elif tag == "default":
                conv.error(child, "<default> is only supported at the top level of the scene")
            else:
                conv.error(child, 'unexpected tag "%s"' % tag)

    def _add_texture(self, name, tex, where):
        # A texture is a parameter value: <texture name="reflectance" type="bitmap"> or
        # <ref name="reflectance" id="tex"/> to a top-level <texture id="tex">.
        if not name:
            self.conv.error(where, 'a texture needs a "name" (the parameter it gives)')
        if name in self.entries:
            self.conv.error(where, 'parameter "%s" given twice (first at line %d)'
                            % (name, self.entries[name].line))
        self.entries[name] = tex
        self.ref_of[name] = where

    def objects(self):
        self.used.add("__objects__")
        return list(self.nested)

    def has(self, name):
        return name in self.entries

    def error_prop(self, name, msg):
        self.conv.error(self.entries.get(name, self.node), msg)

    def soft_error_prop(self, name, msg):
        """error_prop where the conversion can go on (see Converter.soft_error)."""
        self.conv.soft_error(self.entries.get(name, self.node), msg)

    def _take(self, name, tags):
        node = self.entries.get(name)
        if node is None:
            return None
        self.used.add(name)
        if node.tag == "texture" and "texture" not in tags:
            self.conv.error(self.ref_of.get(name, node),
                            'parameter "%s" of %s type "%s" cannot be a texture (lumenfarm '
                            "textures: diffuse/roughdiffuse reflectance, plastic/roughplastic "
                            "diffuse_reflectance, mask opacity)"
                            % (name, self.node.tag, self.node.attrs.get("type")))
        if node.tag not in tags:
            self.conv.error(node, 'parameter "%s" must be given as %s'
                            % (name, " or ".join("<%s>" % t for t in tags)))
        return node

    def _value(self, node):
        self.conv.check_attrs(node, {"name", "value"}, required={"name", "value"})
        return node.attrs["value"]

    def float(self, name, default):
        node = self._take(name, ("float", "integer"))
        if node is None:
            return default
        return self.conv.parse_float(node, self._value(node))

    def integer(self, name, default):
        node = self._take(name, ("integer",))
        if node is None:
            return default
        text = self._value(node).strip()
        if not re.fullmatch(r"[+-]?\d+", text):
            self.conv.error(node, 'could not parse integer value "%s"' % text)
        return int(text)

    def boolean(self, name, default):
        node = self._take(name, ("boolean",))
        if node is None:
            return default
        text = self._value(node).strip().lower()
        if text not in ("true", "false"):
            self.conv.error(node, 'boolean must be "true" or "false"')
        return text == "true"

    def string(self, name, default):
        node = self._take(name, ("string",))
        if node is None:
            return default
        return self._value(node)

    def point(self, name, default):
        node = self._take(name, ("point", "vector"))
        if node is None:
            return default
        self.conv.check_attrs(node, {"name", "x", "y", "z", "value"})
        if "value" not in node.attrs and not all(k in node.attrs for k in "xyz"):
            self.conv.error(node, "a point needs x, y and z (or value)")
        return self.conv.parse_xyz(node, 0.0)

    def transform(self, name):
        node = self._take(name, ("transform",))
        if node is None:
            return self.conv.identity()
        return self.conv.parse_transform(node)

    def color(self, name, default, lo=None, hi=None, emitter=False, texture=False):
        tags = ("rgb", "float", "integer", "spectrum", "srgb", "blackbody")
        node = self._take(name, tags + (("texture",) if texture else ()))
        if node is None:
            return default
        if node.tag == "texture":
            return self.conv.convert_texture(node)
        if node.tag in ("srgb", "blackbody"):
            self.conv.error(node, "<%s> colours are not supported (use <rgb>)" % node.tag)
        if node.tag == "spectrum":
            self.conv.check_attrs(node, {"name", "value", "filename"})
            if "filename" in node.attrs or "value" not in node.attrs:
                self.conv.error(node, "spectral data cannot be expressed (only a constant "
                                      "<spectrum value=\"v\"/>)")
            toks = self.conv.tokens(node.attrs["value"])
            if len(toks) != 1 or ":" in toks[0]:
                self.conv.error(node, "spectral data (wavelength:value pairs) cannot be "
                                      "expressed; only a constant spectrum")
            v = self.conv.parse_float(node, toks[0])
            rgb = [v, v, v]
            if emitter:
                # Mitsuba 3's RGB variants read a constant <spectrum> inside an emitter as the
                # value times the D65 illuminant, not grey (checked with mitsuba 3.9.1).
                rgb = [v * c for c in D65_RGB]
                self.conv.note("line %d: constant <spectrum> %s %s read as %s x D65 = (%s), "
                               "as Mitsuba 3's RGB variants do (Mitsuba 0.6's RGB builds "
                               "normalise it differently); write <rgb> to choose the colour"
                               % (node.line, name, fmt_number(v), fmt_number(v),
                                  ", ".join(fmt_number(c) for c in rgb)))
        elif node.tag == "rgb":
            self.conv.check_attrs(node, {"name", "value"}, required={"name", "value"})
            if node.attrs["value"].strip().startswith("#"):
                self.conv.error(node, "hexadecimal colours are not supported")
            vals = self.conv.parse_floats(node, node.attrs["value"], (1, 3))
            rgb = vals * 3 if len(vals) == 1 else vals
        else:
            v = self.conv.parse_float(node, self._value(node))
            rgb = [v, v, v]
        for c in rgb:
            if lo is not None and c < lo:
                self.conv.error(node, "value %r below %r" % (c, lo))
            if hi is not None and c > hi:
                self.conv.error(node, "value %r above %r" % (c, hi))
        return rgb

    def ior(self, name, default_name):
        node = self._take(name, ("float", "integer", "string"))
        if node is None:
            return NAMED_IOR[default_name]
        text = self._value(node)
        if node.tag == "string":
            key = text.strip().lower()
            if key not in NAMED_IOR:
                self.conv.error(node, 'unknown named IOR "%s" (known: %s)'
                                % (text, ", ".join(sorted(NAMED_IOR))))
            return NAMED_IOR[key]
        return self.conv.parse_float(node, text)

    def finish(self):
        for name, node in self.entries.items():
            if name not in self.used:
                self.conv.soft_error(node, 'unknown or unsupported parameter "%s" for %s type "%s"'
                                % (name, self.node.tag, self.node.attrs.get("type")))
        if self.nested and "__objects__" not in self.used:
            self.conv.error(self.nested_src[0], "unexpected nested object in %s type \"%s\""
                            % (self.node.tag, self.node.attrs.get("type")))


# --------------------------------------------------------------------------------------------
# JSON output (numbers as Python's shortest round-trip repr; integral values without ".0")

def fmt_number(x):
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    if x == int(x) and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def to_json(value, indent=0):
    pad = "  " * indent
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = []
        for k, v in value.items():
            items.append("%s  %s: %s" % (pad, json.dumps(k), to_json(v, indent + 1)))
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(value, list):
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return "[" + ", ".join(fmt_number(v) for v in value) + "]"
        if not value:
            return "[]"
        return ("[\n" + ",\n".join(pad + "  " + to_json(v, indent + 1) for v in value)
                + "\n" + pad + "]")
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (bool, int, float)):
        return fmt_number(value)
    raise TypeError(type(value))


def convert_file(xml_path, out_path=None, assets_root=None, defines=None, rigid_tol=RIGID_TOL,
                 allow_box_filter=False, all_errors=False, bilinear_textures=False,
                 luminance_opacity=False, any_integrator=False):
    """Returns (scene dict, notes); a note starting with "warning: " is an approximation that
    was asked for (allow_box_filter, bilinear_textures, luminance_opacity) or a 0.x setting
    that is ignored (strict_normals). Raises ConversionError (in all_errors mode its message
    lists every error found, one per line, in document order)."""
    conv = Converter(xml_path, out_path or xml_path, assets_root, defines, rigid_tol,
                     allow_box_filter, all_errors, bilinear_textures, luminance_opacity,
                     any_integrator)
    scene = conv.convert()
    return scene, conv.notes


def main(argv=None):
    ap = argparse.ArgumentParser(description="Convert a Mitsuba XML scene to lumenfarm JSON.")
    ap.add_argument("input", help="Mitsuba scene (.xml)")
    ap.add_argument("output", help="lumenfarm scene (.json) to write")
    ap.add_argument("--assets-root", metavar="DIR",
                    help="write mesh paths relative to DIR (to be found through "
                         "LUMENFARM_ASSETS=DIR) instead of relative to the output file")
    ap.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE",
                    help="set a scene parameter, overriding its <default> (like mitsuba -D)")
    ap.add_argument("--camera-tol", type=float, default=RIGID_TOL, metavar="EPS",
                    help="tolerance of the rigid look-at check of the camera to_world "
                         "(orthonormal columns, determinant +1); default %(default)g")
    ap.add_argument("--allow-box-filter", action="store_true",
                    help="APPROXIMATION: replace the film's reconstruction filter (tent, "
                         "gaussian, ...) by lumenfarm's box filter, with a warning on stderr; "
                         "the only approximation the converter makes, and only when asked")
    ap.add_argument("--bilinear-textures", action="store_true",
                    help="APPROXIMATION: Mitsuba 0.x texture filters ewa/trilinear (ray-"
                         "footprint MIP mapping) and 0.x envmaps become bilinear lookups "
                         "(Mitsuba 3's); each substitution is listed as a warning")
    ap.add_argument("--luminance-opacity", action="store_true",
                    help="APPROXIMATION: a Mitsuba 0.x mask opacity texture (per colour "
                         "channel) becomes Mitsuba 3's scalar opacity (its luminance), with a "
                         "warning")
    ap.add_argument("--any-integrator", action="store_true",
                    help="convert a scene whose integrator lumenfarm lacks (direct, sppm, "
                         "ptracer, ...) with a note: the integrator is a command-"
                         "line choice (--algo pt|bpt|vcm); without it such a scene is refused")
    ap.add_argument("--all-errors", action="store_true",
                    help="diagnostics: do not stop at the first error; report every error "
                         "of the file, several per element where its conversion can go on past "
                         "one, in document order")
    args = ap.parse_args(argv)
    defines = {}
    for d in args.defines:
        if "=" not in d:
            ap.error("-D expects NAME=VALUE, got %r" % d)
        k, v = d.split("=", 1)
        defines[k] = v
    try:
        scene, notes = convert_file(args.input, args.output, args.assets_root, defines,
                                    args.camera_tol, args.allow_box_filter, args.all_errors,
                                    args.bilinear_textures, args.luminance_opacity,
                                    args.any_integrator)
    except ConversionError as e:
        print(str(e), file=sys.stderr)
        return 1
    except OSError as e:
        print("%s: error: %s" % (args.input, e), file=sys.stderr)
        return 1
    text = to_json(scene) + "\n"
    with open(args.output, "w") as f:
        f.write(text)
    for n in notes:
        if n.startswith("warning: "):
            print("%s: %s" % (args.input, n), file=sys.stderr)
        else:
            print("%s: note: %s" % (args.input, n), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
