"""Emitters: area lights (on shapes), point lights and the envmap."""


# A constant <spectrum value="1"/> inside an emitter in Mitsuba 3's RGB variants: D65 in RGB,
# mitsuba 3.9.1 scalar_rgb, load_dict({'type': 'constant', 'radiance': {'type': 'spectrum',
# 'value': 1.0}}).eval(SurfaceInteraction3f()), the float32 values.
D65_RGB = (1.2047939, 0.948291, 0.90891606)


class EmitterMixin:
    """Emitters (a Converter part)."""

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
