"""The converter's state and its reporting: errors (the first one, or every one with
--all-errors), notes and warnings (substitutions, settings), and asset paths."""

import os

from .errors import ConversionError
from .props import Props
from .transforms import RIGID_TOL


class ConverterCore:
    """State, errors, notes and asset paths (a Converter part)."""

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

    def props(self, node):
        return Props(self, node)

    @staticmethod
    def prop_node(node, name):
        for prop in node.children:
            if prop.attrs.get("name") == name:
                return prop
        return None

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
