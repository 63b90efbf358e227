#!/usr/bin/env python3
"""Render a Mitsuba 3 reference image of a scene XML at a chosen resolution (dev-only tool).

Usage:
  python3 tools/render_mitsuba_ref.py SCENE.xml --width W --height H --spp N --seed S --out OUT.exr
                                      [-D NAME=VALUE ...] [--threads 2] [--halves]

It needs the `mitsuba` PyPI package (3.9.1, variant scalar_rgb) and numpy. It is optional tooling:
the product never imports mitsuba.

What it renders is the XML as Mitsuba 3 loads it (`-D` sets `<default>` parameters, like
`mitsuba -D`), with only two things changed:
- the film size, set to W x H through `mi.traverse` (`film.size`, `film.crop_size`); the XML's
  reconstruction filter, fov and camera are kept. W/H must be the film's aspect ratio (within
  0.5 %), so that the fov means the same whatever its axis;
- the sample count, passed to `mi.render(spp=N, seed=S)`.
The integrator must be Mitsuba 3's `path` (its max_depth and rr_depth are the file's and are
printed). The output is a linear RGB float32 OpenEXR.

Seeds: Mitsuba 3 (scalar variants) seeds pixel i of block b with seed * W * H + b * B^2 + i
(B = block size, 32 here). Because the blocks overhang the image, two renders whose seeds
differ by 1 can share random streams; `seed_spacing()` is the smallest difference that cannot.
`--halves` renders two independent images of N/2 spp each, with seeds S and S + spacing, writes
them as OUT_a.exr and OUT_b.exr, and OUT.exr as their mean (for a box filter exactly the N-spp
estimate; for tent, the mean of two normalised halves, equally unbiased). tools/compare_scene.py
estimates the standard error of region means from the two halves.
"""

import argparse
import math
import os
import sys
import time

BLOCK = 32   # Mitsuba 3's MI_BLOCK_SIZE (kept unless there are fewer blocks than threads)


def seed_spacing(width, height, block=BLOCK):
    blocks = math.ceil(width / block) * math.ceil(height / block)
    return math.ceil(blocks * block * block / (width * height))


def load_scene(mi, xml, defines, width, height):
    scene = mi.load_file(xml, **defines)
    sensors = scene.sensors()
    if len(sensors) != 1:
        raise SystemExit("%s: expected one sensor, got %d" % (xml, len(sensors)))
    sensor = sensors[0]
    film = sensor.film()
    fw, fh = film.size()
    if abs((width / height) / (fw / fh) - 1.0) > 0.005:
        raise SystemExit("%s: %dx%d does not have the film's aspect (%dx%d); the fov would "
                         "change meaning" % (xml, width, height, fw, fh))
    if list(film.crop_size()) != list(film.size()) or list(film.crop_offset()) != [0, 0]:
        raise SystemExit("%s: the film has a crop window; not supported" % xml)
    params = mi.traverse(sensor)
    params["film.size"] = mi.ScalarVector2u(width, height)
    params["film.crop_size"] = mi.ScalarVector2u(width, height)
    params.update()
    integ = scene.integrator()
    if integ.class_name() != "PathIntegrator":
        raise SystemExit("%s: integrator is %s; the references use path" % (xml, integ.class_name()))
    return scene, sensor, film, integ


def render(mi, scene, spp, seed):
    import numpy as np
    t0 = time.time()
    img = np.array(mi.render(scene, spp=spp, seed=seed), dtype=np.float32)
    return img[:, :, :3], time.time() - t0


def write_exr(mi, img, path):
    import numpy as np
    bmp = mi.Bitmap(np.ascontiguousarray(img, dtype=np.float32), mi.Bitmap.PixelFormat.RGB)
    bmp.write(path)


def main(argv=None):
    ap = argparse.ArgumentParser(description="Mitsuba 3 reference render (dev tool).")
    ap.add_argument("xml")
    ap.add_argument("--width", type=int, required=True)
    ap.add_argument("--height", type=int, required=True)
    ap.add_argument("--spp", type=int, required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True, help="output .exr")
    ap.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--variant", default="scalar_rgb")
    ap.add_argument("--halves", action="store_true",
                    help="render two independent N/2-spp images (OUT_a.exr, OUT_b.exr) and "
                         "write their mean as OUT")
    args = ap.parse_args(argv)
    if args.spp <= 0 or (args.halves and args.spp % 2):
        ap.error("--spp must be positive (and even with --halves)")
    defines = {}
    for d in args.defines:
        if "=" not in d:
            ap.error("-D expects NAME=VALUE")
        k, v = d.split("=", 1)
        defines[k] = v

    import drjit as dr
    import mitsuba as mi
    mi.set_variant(args.variant)
    dr.set_thread_count(args.threads)
    t0 = time.time()
    scene, sensor, film, integ = load_scene(mi, args.xml, defines, args.width, args.height)
    ip = str(integ)
    print("scene %s loaded in %.1f s; mitsuba %s %s, %d threads" % (
        args.xml, time.time() - t0, mi.__version__, args.variant, args.threads))
    print("film %dx%d, rfilter %s (radius %g); integrator %s" % (
        args.width, args.height, film.rfilter().class_name(), film.rfilter().radius(),
        " ".join(ip.split())))
    spacing = seed_spacing(args.width, args.height)
    if not args.halves:
        img, dt = render(mi, scene, args.spp, args.seed)
        write_exr(mi, img, args.out)
        print("rendered %d spp, seed %d, in %.1f s -> %s (next independent seed: %d)"
              % (args.spp, args.seed, dt, args.out, args.seed + spacing))
        return 0
    base, ext = os.path.splitext(args.out)
    imgs = []
    for k, seed in enumerate((args.seed, args.seed + spacing)):
        img, dt = render(mi, scene, args.spp // 2, seed)
        path = "%s_%s%s" % (base, "ab"[k], ext)
        write_exr(mi, img, path)
        print("half %s: %d spp, seed %d, %.1f s -> %s" % ("ab"[k], args.spp // 2, seed, dt, path))
        imgs.append(img)
    write_exr(mi, 0.5 * (imgs[0] + imgs[1]), args.out)
    print("mean of the halves -> %s (next independent seed: %d)" % (args.out,
                                                                     args.seed + 2 * spacing))
    return 0


if __name__ == "__main__":
    sys.exit(main())
