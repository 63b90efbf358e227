"""Textures: Mitsuba's bitmap as a FORMAT.md texture object."""


class TextureMixin:
    """Textures (a Converter part)."""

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
