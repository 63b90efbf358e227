"""The XML side: the element tree with line numbers (expat), the 0.x version upgrade
(camelCase names), $parameter substitution, and the attribute and number parsers."""

import math
import re
import xml.parsers.expat

from .errors import ConversionError


OBJECT_TAGS = {"scene", "bsdf", "shape", "emitter", "sensor", "film", "sampler", "integrator",
               "rfilter", "texture", "medium", "phase", "volume", "subsurface"}
PROPERTY_TAGS = {"boolean", "integer", "float", "string", "point", "vector", "rgb", "srgb",
                 "spectrum", "blackbody", "transform"}
TRANSFORM_OPS = {"translate", "rotate", "scale", "matrix", "lookat"}
OTHER_TAGS = {"ref", "default", "include", "alias", "path", "null"}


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


class XmlMixin:
    """Parsing, version upgrade, $parameters and small parsers (a Converter part)."""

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
