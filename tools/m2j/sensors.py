"""The sensor (perspective camera), its film and reconstruction filter, and its sampler."""

import math


class SensorMixin:
    """Sensor, film and sampler (a Converter part)."""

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
