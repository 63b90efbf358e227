"""BSDFs: Mitsuba's bsdf plugins as FORMAT.md materials (diffuse, conductors, dielectrics,
plastics, phong, twosided, mask), and their index-of-refraction parameters."""

from .ior import CONDUCTOR_RGB


class BsdfMixin:
    """Materials (a Converter part)."""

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
