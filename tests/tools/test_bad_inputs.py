#!/usr/bin/env python3
"""The bad-input table: every input a user or a client can get wrong, fed to the real
`lumenfarm` binary, with the exit code and the message each must give: memory (4),
outputs (5), texels (6), files (7) and messages (10), as the table groups them. A case passes when the process exits with the expected code
within its time limit, its stderr matches the expected pattern (naming the file, line, key
or flag and the accepted range), and it leaves no process behind (each case runs in a
process group of its own, which must be empty afterwards).

Run: python3 tests/tools/test_bad_inputs.py [--show]   (LUMENFARM_BIN overrides the binary;
--show prints each case's message instead of checking it)."""

import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
import unittest
import zlib

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.environ.get("LUMENFARM_BIN", os.path.join(ROOT, "build", "ci", "app", "lumenfarm"))
MIXED = os.path.join(ROOT, "tests", "scenes", "mixed.json")
SHOW = "--show" in sys.argv

# --- files the cases need --------------------------------------------------------------


def write_exr(path, width, height, rgb):
    """A minimal uncompressed scanline OpenEXR file of float R, G, B (rgb: a flat list of
    width*height*3 values, rows from the top); written by hand so that the table needs no
    EXR library and can hold any float, NaN and infinity included."""

    def attr(name, kind, data):
        return name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(data)) + data

    channels = b"".join(c + b"\0" + struct.pack("<iBBBBii", 2, 0, 0, 0, 0, 1, 1) for c in (b"B", b"G", b"R"))
    channels += b"\0"
    box = struct.pack("<iiii", 0, 0, width - 1, height - 1)
    header = b"".join([
        struct.pack("<ii", 20000630, 2),
        attr("channels", "chlist", channels),
        attr("compression", "compression", b"\0"),
        attr("dataWindow", "box2i", box),
        attr("displayWindow", "box2i", box),
        attr("lineOrder", "lineOrder", b"\0"),
        attr("pixelAspectRatio", "float", struct.pack("<f", 1.0)),
        attr("screenWindowCenter", "v2f", struct.pack("<ff", 0, 0)),
        attr("screenWindowWidth", "float", struct.pack("<f", 1.0)),
        b"\0",
    ])
    line_bytes = 4 * 3 * width
    table_end = len(header) + 8 * height
    offsets = [table_end + y * (8 + line_bytes) for y in range(height)]
    body = b""
    for y in range(height):
        row = rgb[3 * width * y: 3 * width * (y + 1)]
        data = b""
        for c in (2, 1, 0):  # channels in alphabetical order: B, G, R
            data += struct.pack("<%df" % width, *row[c::3])
        body += struct.pack("<ii", y, len(data)) + data
    with open(path, "wb") as f:
        f.write(header + struct.pack("<%dQ" % height, *offsets) + body)


def write_png_header(path, width, height):
    """The signature and an IHDR chunk claiming width x height, and no pixel data."""

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    idat = zlib.compress(b"\0" * 64)  # a start of pixel data, far from all of it
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b""))


SCENE_HEAD = """{
  "format": "lumenfarm-scene-1",
  "camera": {"type": "perspective", "eye": %s, "target": [0, 0.8, 0], "up": [0, 1, 0],
             "fov": 50, "fov_axis": "y", "width": 16, "height": 12},
"""


def scene(path, eye="[0, 1, 4]", materials=None, shapes=None, lights=None):
    materials = materials or '"White": {"type": "diffuse", "reflectance": [0.8, 0.8, 0.8]}'
    shapes = shapes or ('{"type": "rectangle", "material": "White",'
                        ' "transform": [3,0,0,0, 0,0,3,0, 0,-3,0,0, 0,0,0,1]}')
    text = SCENE_HEAD % eye + '  "materials": {%s},\n  "shapes": [%s],\n' % (materials, shapes)
    lights = lights or '{"type": "point", "position": [1, 2, 1], "intensity": [2, 2, 2]}'
    text += '  "lights": [%s]\n}\n' % lights
    with open(path, "w") as f:
        f.write(text)
    return path


def textured(path, tex, key="reflectance"):
    return scene(path, materials='"T": {"type": "diffuse", "%s": {"type": "bitmap", "file": "%s"}}' % (key, tex),
                 shapes='{"type": "rectangle", "material": "T", "transform": [3,0,0,0, 0,0,3,0, 0,-3,0,0, 0,0,0,1]}')


def obj_scene(path, obj):
    return scene(path, shapes='{"type": "obj", "file": "%s", "material": "White"}' % obj)


class Case:
    def __init__(self, name, args, code, pattern, timeout=20):
        self.name, self.args, self.code, self.pattern, self.timeout = name, args, code, pattern, timeout


def cases(d):
    """(item, case) pairs; `d` is a fresh folder for their files."""
    j = lambda n: os.path.join(d, n)
    out = ["--out", j("out.exr"), "--no-progress"]
    small = ["--width", "16", "--height", "12", "--iterations", "1"]
    inproc = ["--in-process"]

    # Texels.
    nan, inf = float("nan"), float("inf")
    write_exr(j("nan.exr"), 4, 2, [0.5] * 12 + [nan] + [0.5] * 11)
    write_exr(j("allnan.exr"), 2, 2, [nan] * 12)
    write_exr(j("inf.exr"), 2, 2, [0.5] * 5 + [inf] + [0.5] * 6)
    write_exr(j("neg.exr"), 2, 2, [0.5] * 7 + [-0.25] + [0.5] * 4)
    write_exr(j("two.exr"), 2, 2, [0.5] * 3 + [2.0] * 3 + [0.5] * 6)
    write_exr(j("envnan.exr"), 4, 3, [1.0] * 15 + [nan] * 21)
    # Files.
    os.mkdir(j("folder.obj"))
    os.symlink(j("o.exr"), j("link.json"))
    with open(j("huge.json"), "wb") as f:
        f.truncate((64 << 20) + 1)  # sparse: a regular file one byte over the scene limit
    # Messages.
    with open(j("range.obj"), "w") as f:
        f.write("v 0 0 0\nv 1 0 0\nv 0 1e39 0\nf 1 2 3\n")
    with open(j("nanobj.obj"), "w") as f:
        f.write("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n")
    write_png_header(j("claims.png"), 100000, 100000)
    with open(MIXED) as f:
        mixed = f.read()
    with open(j("e400.json"), "w") as f:
        f.write(mixed.replace('"fov": 50', '"fov": 1e400'))
    with open(j("dup.json"), "w") as f:
        f.write(mixed.replace('"fov": 50,', '"fov": 50, "fov": 60,'))

    R = ["render"]
    return [
        # 4: memory
        ("4", Case("in-process render larger than the machine",
                   R + [MIXED, "--width", "32768", "--height", "32768"] + inproc + out, 1,
                   r"a 32768x32768 pt render needs 38654705664 bytes .* memory budget is \d+ bytes")),
        ("4", Case("embedded farm job larger than the coordinator's budget",
                   R + [MIXED, "--width", "32768", "--height", "32768"] + out, 1,
                   r"32768x32768 job's sums at the coordinator needs 128849018880 bytes .*--memory-budget-mib")),
        ("4", Case("render over an explicit budget", R + [MIXED, "--width", "512", "--height", "512",
                   "--memory-budget-mib", "1"] + inproc + out, 1,
                   r"needs 9437184 bytes \(9\.0 MiB\) but the memory budget is 1048576 bytes")),
        ("4", Case("bidirectional render over an explicit budget", R + [MIXED, "--algo", "vcm",
                   "--width", "256", "--height", "256", "--memory-budget-mib", "5"] + inproc + out, 1,
                   r"256x256 vcm render needs 7602176 bytes")),
        # 5: outputs
        ("5", Case("--out into a missing folder", R + [MIXED] + small + inproc + ["--out", j("no/such/x.exr")], 2,
                   r"--out .*no/such/x\.exr: the folder .*no/such does not exist")),
        ("5", Case("--out into a missing folder (farm)", R + [MIXED] + small + ["--out", j("no/x.exr")], 2,
                   r"the folder .*/no does not exist")),
        ("5", Case("--out with an unknown format", R + [MIXED] + small + ["--out", j("x.tiff")], 2,
                   r"unknown image format '\.tiff' \(known: \.exr.*\.png")),
        ("5", Case("--report that is not JSON", R + [MIXED] + small + ["--out", j("s.exr"), "--report", j("s.exr")], 2,
                   r"--report .*s\.exr: the report is JSON")),
        ("5", Case("--report on a device", R + [MIXED] + small + ["--report", "/dev/full"], 2,
                   r"--report /dev/full")),
        ("5", Case("--out whose report would overwrite the scene", R + [j("e400.json"), "--out", j("e400.png")]
                   + small, 2, r"would overwrite the scene file .*e400\.json")),
        ("5", Case("two outputs one file, through a link", R + [MIXED] + small + ["--out", j("o.exr"), "--report",
                   j("link.json")], 2, r"--out .*o\.exr and --report .*link\.json are the same file")),
        # 6: texels
        ("6", Case("NaN reflectance texel", R + [textured(j("t_nan.json"), "nan.exr")] + small + inproc + out, 1,
                   r"/nan\.exr: texel \(0, 1\) channel 0 is nan.*\[0, 1\]")),
        ("6", Case("all-NaN texture", R + [textured(j("t_allnan.json"), "allnan.exr")] + small + inproc + out, 1,
                   r"allnan\.exr: texel \(0, 0\) channel 0 is nan")),
        ("6", Case("infinite reflectance texel", R + [textured(j("t_inf.json"), "inf.exr")] + small + inproc + out, 1,
                   r"inf\.exr.*texel \(1, 0\).*inf")),
        ("6", Case("negative reflectance texel", R + [textured(j("t_neg.json"), "neg.exr")] + small + inproc + out, 1,
                   r"neg\.exr.*texel \(0, 1\).*-0\.25")),
        ("6", Case("opacity above 1", R + [scene(j("t_op.json"), materials=(
                   '"T": {"type": "diffuse", "reflectance": [0.5, 0.5, 0.5], "opacity": {"type": "bitmap", "file": "two.exr"}}'),
                   shapes='{"type": "rectangle", "material": "T", "transform": [3,0,0,0, 0,0,3,0, 0,-3,0,0, 0,0,0,1]}')]
                   + small + inproc + out, 1, r"two\.exr.*texel \(1, 0\).*\[0, 1\]")),
        ("6", Case("NaN environment map texel", R + [scene(j("t_env.json"),
                   lights='{"type": "envmap", "file": "envnan.exr"}')] + small + inproc + out, 1,
                   r"envnan\.exr.*texel \(1, 1\)")),
        # 7: files
        ("7", Case("a device as the scene", R + ["/dev/zero"] + small + out, 1,
                   r"/dev/zero: not a regular file", timeout=10)),
        ("7", Case("a device as the scene (in-process)", R + ["/dev/zero"] + small + inproc + out, 1,
                   r"/dev/zero: not a regular file", timeout=10)),
        ("7", Case("a folder as the scene", R + [d] + small + out, 1, re.escape(d) + r" is a folder, not a scene file")),
        ("7", Case("a scene over the size limit", R + [j("huge.json")] + small + inproc + out, 1,
                   r"huge\.json: 67108865 bytes, more than the limit of 67108864 bytes for a scene")),
        ("7", Case("a device as a mesh", R + [obj_scene(j("m_dev.json"), "/dev/zero")] + small + inproc + out, 1,
                   r"/dev/zero: not a regular file.*mesh", timeout=10)),
        ("7", Case("a folder as a mesh", R + [obj_scene(j("m_dir.json"), "folder.obj")] + small + inproc + out, 1,
                   r"folder\.obj is a folder, not a mesh file")),
        ("7", Case("a submit naming a device", ["submit", "--coordinator", "ipc://" + j("none.sock"), "/dev/zero",
                   "--iterations", "1", "--out", j("s.exr")], 1, r"/dev/zero: not a regular file", timeout=10)),
        # 10: messages
        ("10", Case("a number out of range in a scene", R + [j("e400.json")] + small + inproc + out, 1,
                    r"e400\.json:4:\d+: .*1e400")),
        ("10", Case("a duplicate key in a scene", R + [j("dup.json")] + small + inproc + out, 1,
                    r"dup\.json:4:\d+: .*duplicate.*fov")),
        ("10", Case("an eye far out", R + [scene(j("eye.json"), eye="[0, 1e308, 4]")] + small + inproc + out, 1,
                    r"eye\.json.*camera.*eye.*1e\+?18")),
        ("10", Case("an OBJ value beyond float", R + [obj_scene(j("m_range.json"), "range.obj")] + small + inproc + out, 1,
                    r"range\.obj:3: .*1e39.*3\.4")),
        ("10", Case("a NaN OBJ value", R + [obj_scene(j("m_nan.json"), "nanobj.obj")] + small + inproc + out, 1,
                    r"nanobj\.obj:2: ")),
        ("10", Case("a PNG claiming 100000x100000", R + [textured(j("t_png.json"), "claims.png")] + small + inproc + out, 1,
                    r"claims\.png: .*100000x100000 pixels, more than the limit of 32768 per side")),
        ("10", Case("--radius bounds", R + [MIXED, "--radius", "0"], 2, r"--radius: '0' is not a number in \[1e-07, 1\]")),
        ("10", Case("a missing CURVE key folder", ["coordinator", "--curve-keys", j("nokeys")], 1,
                    r"--curve-keys: the folder .*nokeys does not exist")),
        ("10", Case("--bind port 99999", ["coordinator", "--bind", "tcp://127.0.0.1:99999"], 2,
                    r"--bind tcp://127\.0\.0\.1:99999: port '99999' is outside \[1, 65535\]")),
        ("10", Case("--connect port 0", ["worker", "--connect", "tcp://localhost:0"], 2,
                    r"--connect tcp://localhost:0: port '0' is outside \[1, 65535\]")),
        ("10", Case("--threads beyond the cores", R + [MIXED, "--threads", "1000"] + inproc, 2,
                    r"--threads: 1000 is outside \[1, \d+\]")),
        ("10", Case("a --client-id that is not a plain name", ["submit", "--coordinator", "ipc://" + j("c.sock"),
                    MIXED, "--client-id", "a b"], 2, r"--client-id: 'a b' is not 1 to 64 letters, digits")),
        ("10", Case("--serve a missing folder", ["worker", "--connect", "ipc://" + j("w.sock"), "--serve", j("nope")], 2,
                    r"--serve: .*nope is not a folder")),
    ]


def run_case(case, cwd):
    t0 = time.monotonic()
    proc = subprocess.Popen([BIN] + case.args, cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=case.timeout)
        timed_out = False
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        timed_out = True
    # Nothing of it may be left: its group (workers of the embedded farm included) is gone.
    left = True
    for _ in range(100):
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            left = False
            break
        time.sleep(0.02)
    if left:
        os.killpg(proc.pid, signal.SIGKILL)
    return proc.returncode, (out + err).decode(errors="replace"), timed_out, left, time.monotonic() - t0


class BadInputs(unittest.TestCase):
    def test_table(self):
        self.assertTrue(os.access(BIN, os.X_OK), BIN + " is not built")
        d = tempfile.mkdtemp(prefix="lf_bad_")
        try:
            failures = []
            for item, c in cases(d):
                code, text, timed_out, left, secs = run_case(c, d)
                lines = [l for l in text.splitlines() if l.startswith("lumenfarm:")] or text.splitlines()[-3:]
                if SHOW:
                    print("[%s] %s: exit %s in %.1f s\n    %s" % (item, c.name, code, secs, "\n    ".join(lines)))
                    continue
                problems = []
                if timed_out:
                    problems.append("still running after %g s" % c.timeout)
                if left:
                    problems.append("left a process behind")
                if code != c.code:
                    problems.append("exit %s, expected %s" % (code, c.code))
                if not re.search(c.pattern, text, re.S):
                    problems.append("no match for /%s/" % c.pattern)
                if problems:
                    failures.append("[item %s] %s: %s\n    %s" % (item, c.name, "; ".join(problems), "\n    ".join(lines)))
            self.assertFalse(failures, "\n" + "\n".join(failures))
        finally:
            shutil.rmtree(d, ignore_errors=True)


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0]])
