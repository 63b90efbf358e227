"""The parameters of one Mitsuba object, read by name and type; every one must be consumed."""

import re

from .emitters import D65_RGB
from .ior import NAMED_IOR
from .jsonout import fmt_number
from .xmlparse import OBJECT_TAGS, PROPERTY_TAGS, TRANSFORM_OPS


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
