"""The command line of tools/mitsuba2json.py."""

import argparse
import sys

from .converter import convert_file
from .errors import ConversionError
from .jsonout import to_json
from .transforms import RIGID_TOL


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
