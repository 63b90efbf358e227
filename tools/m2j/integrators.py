"""Integrators: the render settings they carry, printed as notes (not part of the scene file)."""


class IntegratorMixin:
    """Integrators (a Converter part)."""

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
