"""The converter: the scene's top level (ids, then each element converted on its own) and
convert_file, the entry point of the conversion."""

from .bsdfs import BsdfMixin
from .core import ConverterCore
from .emitters import EmitterMixin
from .errors import ConversionError
from .integrators import IntegratorMixin
from .sensors import SensorMixin
from .shapes import ShapeMixin
from .textures import TextureMixin
from .transforms import RIGID_TOL, TransformMixin
from .xmlparse import OBJECT_TAGS, PROPERTY_TAGS, XmlMixin


FORMAT_ID = "lumenfarm-scene-1"


class Converter(ConverterCore, XmlMixin, TransformMixin, BsdfMixin, TextureMixin,
                ShapeMixin, EmitterMixin, SensorMixin, IntegratorMixin):
    """One conversion: a Mitsuba XML file to a lumenfarm scene (one plugin family per
    module, as in Mitsuba 3's source tree)."""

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
