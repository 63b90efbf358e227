#!/usr/bin/env python3
"""Tests for tools/mitsuba2json.py (stdlib unittest; each @test function is one test method).

Run: python3 tests/tools/test_mitsuba2json.py   (or through CTest: ctest -R tools.)
"""

import json
import math
import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
TOOL = os.path.join(REPO, "tools", "mitsuba2json.py")
sys.dont_write_bytecode = True   # leave no __pycache__ in tools/
sys.path.insert(0, os.path.join(REPO, "tools"))
import mitsuba2json as m2j  # noqa: E402


def shared_dir():
    for cand in (os.environ.get("LUMENFARM_SHARED"), os.path.join(REPO, "..", "shared"),
                 os.path.join(REPO, "shared"), "/work/shared"):
        if cand and os.path.isdir(os.path.join(cand, "scenes")):
            return os.path.abspath(cand)
    return None


TMP = tempfile.mkdtemp(prefix="m2j-test-")

SENSOR = """  <sensor type="perspective">
    <float name="fov" value="45"/>
    <transform name="to_world">
      <matrix value="-1 0 0 0 0 1 0 1 0 0 -1 6.8 0 0 0 1"/>
    </transform>
    <film type="hdrfilm">
      <integer name="width" value="160"/>
      <integer name="height" value="120"/>
      <rfilter type="box"/>
    </film>
  </sensor>
"""


def write(name, text):
    path = os.path.join(TMP, name)
    with open(path, "w") as f:
        f.write(text)
    return path


def scene_xml(body, version="3.0.0", sensor=SENSOR):
    return '<scene version="%s">\n%s%s</scene>\n' % (version, sensor, body)


def convert(text, name="t.xml", **kw):
    path = write(name, text)
    scene, notes = m2j.convert_file(path, path + ".json", **kw)
    return scene


def expect_error(text, *needles, name="t.xml", **kw):
    path = write(name, text)
    try:
        m2j.convert_file(path, path + ".json", **kw)
    except m2j.ConversionError as e:
        msg = str(e)
        for n in needles:
            assert n in msg, "error message %r lacks %r" % (msg, n)
        return msg
    raise AssertionError("conversion succeeded but should have failed (%s)" % (needles,))


def close(a, b, tol=1e-12):
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(close(x, y, tol) for x, y in zip(a, b))
    return abs(a - b) <= tol * max(1.0, abs(b))


class MitsubaToJson(unittest.TestCase):
    """test_NN_NAME runs the NN-th @test function below, NAME: they run in the order of this file
    (some read files that an earlier one wrote)."""


def test(fn):
    count = sum(1 for k in vars(MitsubaToJson) if k.startswith("test_"))
    setattr(MitsubaToJson, "test_%02d_%s" % (count + 1, fn.__name__), lambda self: fn())
    return fn


def line_of(text, needle):
    for i, line in enumerate(text.splitlines(), 1):
        if needle in line:
            return i
    raise AssertionError(needle)


# ------------------------------------------------------------------------------ camera

@test
def cornell_camera_inline():
    cam = convert(scene_xml(""))["camera"]
    assert cam["type"] == "perspective"
    assert close(cam["eye"], [0, 1, 6.8]), cam
    assert close(cam["target"], [0, 1, 5.8]), cam
    assert close(cam["up"], [0, 1, 0]), cam
    assert cam["fov"] == 45 and cam["fov_axis"] == "x", cam
    assert (cam["width"], cam["height"]) == (160, 120)


@test
def cornell_box_file():
    sd = shared_dir()
    assert sd is not None, "shared/ not found (set LUMENFARM_SHARED)"
    xml = os.path.join(sd, "scenes", "cornell-box", "scene_mitsuba3.xml")
    out = os.path.join(TMP, "cornell.json")
    r = subprocess.run([sys.executable, TOOL, xml, out], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "max_depth=65" in r.stderr, r.stderr
    with open(out) as f:
        text = f.read()
    scene = json.loads(text)
    cam = scene["camera"]
    assert cam["eye"] == [0, 1, 6.8] and cam["target"] == [0, 1, 5.8], cam
    assert cam["up"] == [0, 1, 0] and cam["fov"] == 45 and cam["fov_axis"] == "x", cam
    assert (cam["width"], cam["height"]) == (1920, 1080)
    mats = scene["materials"]
    assert list(mats) == ["LeftWallBSDF", "RightWallBSDF", "FloorBSDF", "CeilingBSDF",
                          "BackWallBSDF", "ShortBoxBSDF", "TallBoxBSDF", "LightBSDF"]
    assert mats["LightBSDF"] == {"type": "diffuse", "reflectance": [0, 0, 0], "twosided": True}
    assert mats["LeftWallBSDF"]["reflectance"] == [0.63, 0.065, 0.05]
    assert [s["type"] for s in scene["shapes"]] == ["rectangle"] * 5 + ["cube"] * 2 + ["rectangle"]
    light = scene["shapes"][-1]
    assert light["emitter"] == {"type": "area", "radiance": [17, 12, 4]}
    assert light["transform"] == [0.235, 0, 0, -0.005, 0, 0, -0.0893, 1.98, 0, 0.19, 0, -0.03,
                                  0, 0, 0, 1]
    assert scene["lights"] == []
    # the checked-in scene is this conversion
    checked_in = os.path.join(REPO, "scenes", "cornell-box.json")
    with open(checked_in) as f:
        assert f.read() == text, "scenes/cornell-box.json differs from a fresh conversion"


@test
def camera_lookat_and_fov_axis():
    sensor = """  <sensor type="perspective">
    <float name="fov" value="30"/>
    <string name="fov_axis" value="smaller"/>
    <transform name="to_world"><lookat origin="1, 2, 3" target="1, 2, 0" up="0, 1, 0"/></transform>
    <film type="hdrfilm"><rfilter type="box"/></film>
  </sensor>
"""
    cam = convert(scene_xml("", sensor=sensor))["camera"]
    assert close(cam["eye"], [1, 2, 3]) and close(cam["target"], [1, 2, 2]), cam
    assert close(cam["up"], [0, 1, 0]) and cam["fov_axis"] == "smaller"
    assert (cam["width"], cam["height"]) == (768, 576)   # Mitsuba's default film size


@test
def non_rigid_camera_refused():
    for matrix in ("-2 0 0 0 0 1 0 1 0 0 -1 6.8 0 0 0 1",       # scale
                   "1 0 0 0 0 1 0 1 0 0 -1 6.8 0 0 0 1",        # mirror (det -1)
                   "-1 0.1 0 0 0 1 0 1 0 0 -1 6.8 0 0 0 1",     # shear
                   "-1 0 0 0 0 1 0 1 0 0 -1 6.8 0 0 0.5 1"):    # projective
        text = scene_xml("", sensor=SENSOR.replace("-1 0 0 0 0 1 0 1 0 0 -1 6.8 0 0 0 1", matrix))
        msg = expect_error(text, "<transform", ":%d:" % line_of(text, "<transform"))
        assert "camera to_world" in msg, msg


@test
def nearly_rigid_camera_accepted():
    # 1e-6 off-orthonormal: inside the 1e-5 tolerance
    text = scene_xml("", sensor=SENSOR.replace("-1 0 0 0 0 1 0 1", "-1.000001 0 0 0 0 1 0 1"))
    convert(text)


@test
def camera_refusals():
    for bad, needle in (('<float name="near_clip" value="0"/>', "greater than zero"),
                        ('<float name="near_clip" value="-1"/>', "greater than zero"),
                        ('<float name="near_clip" value="5"/><float name="far_clip" value="2"/>',
                         "smaller than far_clip"),
                        ('<float name="far_clip" value="0.001"/>', "smaller than far_clip"),
                        ('<float name="far_clip" value="inf"/>', "far_clip"),
                        ('<float name="focal_length" value="35"/>', "focal_length"),
                        ('<string name="aperture_radius" value="1"/>', "aperture_radius")):
        expect_error(scene_xml("", sensor=SENSOR.replace(
            '<float name="fov" value="45"/>', '<float name="fov" value="45"/>' + bad)), needle)
    expect_error(scene_xml("", sensor=SENSOR.replace(
        '<float name="fov" value="45"/>', '<string name="focal_length" value="0mm"/>')),
        "focal length")
    expect_error(scene_xml("", sensor=SENSOR.replace('<rfilter type="box"/>',
                                                     '<rfilter type="gaussian"/>')), "gaussian")
    expect_error(scene_xml("", sensor=SENSOR.replace('<rfilter type="box"/>', "")), "rfilter")
    expect_error(scene_xml("", sensor=SENSOR.replace("perspective", "thinlens")), "thinlens")
    expect_error(scene_xml("", sensor=""), "no <sensor>")


@test
def sensor_clip_focus_and_focal_length():
    fov = '<float name="fov" value="45"/>'
    # near_clip / far_clip become camera keys; Mitsuba's defaults (1e-2, 1e4) are not written
    cam = convert(scene_xml("", sensor=SENSOR.replace(fov, fov + (
        '<float name="near_clip" value="0.5"/><float name="far_clip" value="250"/>'
        '<float name="focus_distance" value="3"/>'))))["camera"]
    assert cam["near_clip"] == 0.5 and cam["far_clip"] == 250.0, cam
    cam = convert(scene_xml(""))["camera"]
    assert "near_clip" not in cam and "far_clip" not in cam, cam
    # focus_distance is accepted on the pinhole, with a note
    path = write("focus.xml", scene_xml("", sensor=SENSOR.replace(
        fov, fov + '<float name="focus_distance" value="3"/>')))
    _, notes = m2j.convert_file(path)
    assert any("focus_distance has no effect" in n for n in notes), notes
    # focal_length: Mitsuba 3's parse_fov, 2 atan(sqrt(36^2 + 24^2) / (2 f)) on the diagonal
    for text, f in (("50mm", 50.0), ("35", 35.0), ("12.5mm", 12.5)):
        cam = convert(scene_xml("", sensor=SENSOR.replace(
            fov, '<string name="focal_length" value="%s"/>' % text)))["camera"]
        want = 2 * math.degrees(math.atan(math.sqrt(36 * 36 + 24 * 24) / (2 * f)))
        assert cam["fov_axis"] == "diagonal" and close(cam["fov"], want), (text, cam)
    assert close(want, 2 * math.degrees(math.atan(43.266615305567875 / 25.0)))
    # neither: Mitsuba's default 50mm, noted; fov_axis is not read with a focal length
    path = write("nofov.xml", scene_xml("", sensor=SENSOR.replace(
        fov, '<string name="fov_axis" value="y"/>')))
    scene, notes = m2j.convert_file(path)
    assert scene["camera"]["fov_axis"] == "diagonal", scene["camera"]
    assert close(scene["camera"]["fov"], 46.79300334396557, 1e-9), scene["camera"]
    assert any("50mm" in n for n in notes) and any("fov_axis is ignored" in n for n in notes)
    # both fov and focal_length: refused, as Mitsuba does
    expect_error(scene_xml("", sensor=SENSOR.replace(
        fov, fov + '<string name="focal_length" value="50mm"/>')), "not both")


@test
def integrator_is_a_command_line_choice():
    # supported integrators: a note naming the --algo (and the max depth)
    for version, itype, algo in (("3.0.0", "path", "pt"), ("3.0.0", "volpath", "pt"),
                                 ("0.5.0", "bdpt", "bpt"), ("0.5.0", "path", "pt")):
        sensor = SENSOR if version == "3.0.0" else SENSOR.replace("to_world", "toWorld")
        depth = "maxDepth" if version == "0.5.0" else "max_depth"
        text = scene_xml('<integrator type="%s"><integer name="%s" value="6"/></integrator>'
                         % (itype, depth), version=version, sensor=sensor)
        _, notes = m2j.convert_file(write("integ.xml", text))
        assert any("integrator %s max_depth=6" % itype in n
                   and "render with --algo %s --max-depth 6" % algo in n for n in notes), notes
    _, notes = m2j.convert_file(write("nointeg.xml", scene_xml("")))
    assert any("no integrator" in n and "--algo pt" in n for n in notes), notes
    # integrators lumenfarm lacks: refused with the reason unless --any-integrator
    for itype in ("direct", "sppm", "ptracer", "aov", "bdpt"):
        body = ('<integrator type="%s"><integer name="max_depth" value="4"/>'
                '<float name="initial_radius" value="0.1"/>'
                '<integrator type="path"/></integrator>' % itype)
        text = scene_xml(body)
        expect_error(text, 'integrator type "%s" cannot be expressed' % itype,
                     "supported: path, volpath", "--any-integrator")
        scene, notes = m2j.convert_file(write("other.xml", text), any_integrator=True)
        want = ("line %d: integrator %s is not available in lumenfarm; render with --algo "
                "pt|bpt|vcm" % (line_of(text, "<integrator"), itype))
        assert any(n.startswith(want) for n in notes), (want, notes)
        assert scene["camera"]["fov"] == 45 and "integrator" not in scene, scene
        # on the command line the note is printed and the scene written
        path = write("other-cli.xml", text)
        r = subprocess.run([sys.executable, TOOL, path, path + ".json", "--any-integrator"],
                           capture_output=True, text=True)
        assert r.returncode == 0 and "note: " + want in r.stderr, r.stderr
        r = subprocess.run([sys.executable, TOOL, path, path + ".json"],
                           capture_output=True, text=True)
        assert r.returncode == 1 and "--any-integrator" in r.stderr, r.stderr
    # --any-integrator changes nothing for a supported one: its parameters are still checked
    expect_error(scene_xml('<integrator type="path"><boolean name="hide_emitters" '
                           'value="true"/></integrator>'), "hide_emitters", any_integrator=True)


# ------------------------------------------------------------------------------ errors

@test
def unknown_bsdf_type_names_element_and_line():
    body = """  <bsdf type="blendbsdf" id="Blend">
    <float name="weight" value="0.1"/>
  </bsdf>
"""
    text = scene_xml(body)
    path = write("unknown_bsdf.xml", text)
    r = subprocess.run([sys.executable, TOOL, path, path + ".json"], capture_output=True,
                       text=True)
    assert r.returncode != 0
    line = line_of(text, "blendbsdf")
    assert ":%d:" % line in r.stderr, r.stderr
    assert '<bsdf type="blendbsdf" id="Blend">' in r.stderr, r.stderr
    assert "unsupported bsdf type" in r.stderr, r.stderr
    assert not os.path.exists(path + ".json")


@test
def unknown_parameter_names_element_and_line():
    body = """  <shape type="rectangle">
    <bsdf type="diffuse">
      <rgb name="reflectance" value="0.5"/>
      <float name="roughness" value="0.2"/>
    </bsdf>
  </shape>
"""
    text = scene_xml(body)
    expect_error(text, '<float name="roughness"', ":%d:" % line_of(text, "roughness"),
                 "unknown or unsupported parameter")


@test
def unsupported_things_are_errors():
    expect_error(scene_xml('<shape type="rectangle"><bsdf type="diffuse"><texture type="bitmap" '
                           'name="reflectance"><string name="filename" value="a.png"/>'
                           '</texture></bsdf></shape>'), 'file "a.png" not found')
    expect_error(scene_xml('<shape type="cylinder"/>'), "unsupported shape type")
    expect_error(scene_xml('<emitter type="envmap"/>'), "envmap", "filename")
    expect_error(scene_xml('<shape type="rectangle"><ref id="nope"/></shape>'), "unknown id")
    expect_error(scene_xml('<bsdf type="conductor" id="C"><string name="material" '
                           'value="Unobtainium"/></bsdf>'), "unknown conductor material")
    expect_error(scene_xml('<bsdf type="twosided" id="T"><bsdf type="dielectric"/></bsdf>'),
                 "twosided dielectric")
    expect_error(scene_xml('<bsdf type="dielectric" id="G"><string name="int_ior" '
                           'value="unobtainium"/></bsdf>'), "unknown named IOR")
    expect_error(scene_xml('<integrator type="path"><boolean name="hide_emitters" '
                           'value="true"/></integrator>'), "hide_emitters")
    expect_error(scene_xml('<integrator type="direct"/>'), "direct")
    expect_error(scene_xml('<shape type="cube"><transform name="to_world"><scale x="-1"/>'
                           '</transform></shape>'), "mirrored")
    expect_error(scene_xml('<shape type="rectangle"><rgb name="reflectance" value="1"/>'
                           '</shape>'), "reflectance")
    expect_error("<scene version=\"3.0.0\"><shape type='rectangle'>\n</scene>", "malformed XML")


# ------------------------------------------------------------------------------ $parameters

@test
def default_substitution():
    body = ""
    sensor = SENSOR.replace('value="160"', 'value="$resx"').replace('value="120"', 'value="$res"')
    sensor = sensor.replace('value="45"', 'value="$fov"')
    defaults = ('  <default name="res" value="12"/>\n  <default name="resx" value="34"/>\n'
                '  <default name="fov" value="50"/>\n')
    text = '<scene version="3.0.0">\n%s%s%s</scene>\n' % (defaults, sensor, body)
    cam = convert(text)["camera"]
    # "$resx" must not be read as "$res" followed by "x"
    assert (cam["width"], cam["height"], cam["fov"]) == (34, 12, 50), cam
    cam = convert(text, defines={"resx": "160", "fov": "60"})["camera"]
    assert (cam["width"], cam["height"], cam["fov"]) == (160, 12, 60), cam
    # the command line too
    path = write("defaults.xml", text)
    r = subprocess.run([sys.executable, TOOL, path, path + ".json", "-D", "res=77"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    with open(path + ".json") as f:
        assert json.load(f)["camera"]["height"] == 77
    # undefined parameter
    expect_error(text.replace("$fov", "$fovx").replace('<default name="fov" value="50"/>', ""),
                 "undefined parameter", "$fovx")


# ------------------------------------------------------------------------------ transforms

def rect_transform(ops, extra=""):
    body = ('  <shape type="rectangle">%s<transform name="to_world">%s</transform>'
            '</shape>\n' % (extra, ops))
    return convert(scene_xml(body))["shapes"][0]["transform"]


def mat_apply(m, p):
    return [sum(m[4 * i + j] * (p + [1.0])[j] for j in range(4)) for i in range(3)]


@test
def transform_order():
    # later elements apply after earlier ones: scale, then rotate, then translate
    m = rect_transform('<scale value="2"/><rotate y="1" angle="90"/><translate x="1" y="2" z="3"/>')
    p = mat_apply(m, [1.0, 0.0, 0.0])        # scale -> (2,0,0); rot y 90 -> (0,0,-2); +t
    assert close(p, [1, 2, 1], 1e-12), p
    m2 = rect_transform('<translate x="1" y="2" z="3"/><rotate y="1" angle="90"/>')
    p2 = mat_apply(m2, [0.0, 0.0, 0.0])      # (1,2,3) rotated about y by 90 -> (3,2,-1)
    assert close(p2, [3, 2, -1], 1e-12), p2
    # value="..." forms, single-value translate/scale, 9-value matrix
    m3 = rect_transform('<translate value="1, 2, 3"/><scale value="1 2 3"/>')
    assert close(mat_apply(m3, [1.0, 1.0, 1.0]), [2, 6, 12]), m3
    m4 = rect_transform('<matrix value="0 -1 0 1 0 0 0 0 1"/><translate value="5"/>')
    assert close(mat_apply(m4, [1.0, 0.0, 0.0]), [5, 6, 5]), m4
    m5 = rect_transform('<lookat origin="0,0,0" target="0,0,-1" up="0,1,0"/>')
    assert close(m5, [-1, 0, 0, 0, 0, 1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1]), m5


@test
def rectangle_flip_normals():
    m = rect_transform('<translate y="1"/>', extra='<boolean name="flip_normals" value="true"/>')
    # same points, normal -z (the z column is negated; the inverse-transpose +z becomes -z)
    assert m == [1, 0, 0, 0, 0, 1, 0, 1, 0, 0, -1, 0, 0, 0, 0, 1], m


@test
def sphere_transform():
    body = ('<shape type="sphere"><point name="center" x="1" y="0" z="0"/><float name="radius" '
            'value="0.5"/><transform name="to_world"><scale value="2"/><translate z="1"/>'
            '</transform><boolean name="flip_normals" value="true"/></shape>')
    sph = convert(scene_xml(body))["shapes"][0]
    assert close(sph["center"], [2, 0, 1]) and close(sph["radius"], 1.0), sph
    assert sph["flip_normals"] is True
    expect_error(scene_xml(body.replace('<scale value="2"/>', '<scale value="1 2 1"/>')),
                 "uniform scale")


# ------------------------------------------------------------------------------ materials

@test
def materials():
    body = """  <bsdf type="dielectric" id="Glass"/>
  <bsdf type="dielectric" id="Water"><string name="int_ior" value="Water"/>
    <float name="ext_ior" value="1"/></bsdf>
  <bsdf type="twosided" id="Mirror"><bsdf type="conductor"/></bsdf>
  <bsdf type="conductor" id="Gold"><rgb name="eta" value="0.2, 0.9, 1.1"/>
    <rgb name="k" value="3.9 2.4 2.2"/></bsdf>
  <bsdf type="conductor" id="EtaOnly"><rgb name="eta" value="0.5"/></bsdf>
  <shape type="rectangle"><ref id="Gold"/></shape>
  <shape type="rectangle"><bsdf type="diffuse"><float name="reflectance" value="0.25"/></bsdf></shape>
  <shape type="rectangle"/>
  <shape type="rectangle"><emitter type="area"><rgb name="radiance" value="1, 2, 3"/></emitter></shape>
  <emitter type="point"><point name="position" value="1, 2, 3"/><rgb name="intensity" value="4"/></emitter>
"""
    scene = convert(scene_xml(body))
    mats = scene["materials"]
    assert mats["Glass"] == {"type": "dielectric", "int_ior": 1.5046, "ext_ior": 1.000277,
                             "specular_reflectance": [1, 1, 1],
                             "specular_transmittance": [1, 1, 1]}, mats["Glass"]
    assert mats["Water"]["int_ior"] == 1.333 and mats["Water"]["ext_ior"] == 1
    assert mats["Mirror"] == {"type": "conductor", "specular_reflectance": [1, 1, 1],
                              "twosided": True}
    assert mats["Gold"]["eta"] == [0.2, 0.9, 1.1] and mats["Gold"]["k"] == [3.9, 2.4, 2.2]
    assert mats["EtaOnly"]["eta"] == [0.5] * 3 and mats["EtaOnly"]["k"] == [1, 1, 1]
    shapes = scene["shapes"]
    assert shapes[0]["material"] == "Gold"
    inline = mats[shapes[1]["material"]]
    assert inline == {"type": "diffuse", "reflectance": [0.25] * 3, "twosided": False}
    assert mats[shapes[2]["material"]]["reflectance"] == [0.5] * 3      # Mitsuba's default
    assert mats[shapes[3]["material"]]["reflectance"] == [0, 0, 0]      # default on emitters
    assert shapes[3]["emitter"] == {"type": "area", "radiance": [1, 2, 3]}
    assert scene["lights"] == [{"type": "point", "position": [1, 2, 3], "intensity": [4, 4, 4]}]
    for name in mats:
        assert set(mats[name]) <= {"type", "reflectance", "twosided", "eta", "k",
                                   "specular_reflectance", "specular_transmittance", "int_ior",
                                   "ext_ior"}


@test
def mitsuba05_scene():
    text = """<scene version="0.5.0">
  <integrator type="path"><integer name="maxDepth" value="7"/>
    <boolean name="strictNormals" value="true"/></integrator>
  <sensor type="perspective"><float name="fov" value="35"/><string name="fovAxis" value="y"/>
    <transform name="toWorld"><lookAt origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="64"/></sampler>
    <film type="ldrfilm"><integer name="width" value="64"/><integer name="height" value="32"/>
      <string name="fileFormat" value="png"/><float name="gamma" value="2.2"/>
      <boolean name="banner" value="false"/><rfilter type="box"/></film></sensor>
  <bsdf type="dielectric" id="Glass"><float name="intIOR" value="1.5"/>
    <float name="extIOR" value="1"/></bsdf>
  <bsdf type="diffuse" id="D"><rgb name="diffuseReflectance" value="0.1, 0.2, 0.3"/></bsdf>
  <bsdf type="conductor" id="M"><rgb name="eta" value="2, 2, 2"/><rgb name="k" value="4, 4, 4"/>
    <float name="extEta" value="2"/></bsdf>
  <shape type="rectangle"><ref id="D"/></shape>
</scene>
"""
    scene = convert(text, name="v05.xml")
    cam = scene["camera"]
    assert close(cam["eye"], [0, 0, 5]) and close(cam["target"], [0, 0, 4])
    assert cam["fov_axis"] == "y" and (cam["width"], cam["height"]) == (64, 32)
    mats = scene["materials"]
    assert mats["Glass"] == {"type": "dielectric", "int_ior": 1.5, "ext_ior": 1,
                             "specular_reflectance": [1, 1, 1],
                             "specular_transmittance": [1, 1, 1]}, mats["Glass"]
    assert mats["D"]["reflectance"] == [0.1, 0.2, 0.3]
    assert mats["M"]["eta"] == [1, 1, 1] and mats["M"]["k"] == [2, 2, 2]   # divided by extEta
    # 0.5 conductors default to copper: not expressible
    expect_error(text.replace('<rgb name="eta" value="2, 2, 2"/>', ""), "Cu")


@test
def obj_shapes():
    os.makedirs(os.path.join(TMP, "assets", "meshes"), exist_ok=True)
    with open(os.path.join(TMP, "assets", "meshes", "tri.obj"), "w") as f:
        f.write("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    body = ('<shape type="obj"><string name="filename" value="assets/meshes/tri.obj"/>'
            '<boolean name="face_normals" value="true"/></shape>')
    xml = write("obj.xml", scene_xml(body))
    out_dir = os.path.join(TMP, "out")
    os.makedirs(out_dir, exist_ok=True)
    scene, _ = m2j.convert_file(xml, os.path.join(out_dir, "s.json"))
    assert scene["shapes"][0]["file"] == "../assets/meshes/tri.obj", scene["shapes"][0]
    scene, _ = m2j.convert_file(xml, os.path.join(out_dir, "s.json"),
                                assets_root=os.path.join(TMP, "assets"))
    assert scene["shapes"][0]["file"] == "meshes/tri.obj", scene["shapes"][0]
    assert scene["shapes"][0]["face_normals"] is True, scene["shapes"][0]
    assert list(scene["shapes"][0]) == ["type", "file", "transform", "face_normals", "material"]
    # without face_normals: the loader interpolates vn (or computes normals as Mitsuba 3)
    shape = convert(scene_xml(body.replace("true", "false")))["shapes"][0]
    assert "face_normals" not in shape, shape
    shape = convert(scene_xml(body.replace('<boolean name="face_normals" value="true"/>', "")))
    assert "face_normals" not in shape["shapes"][0], shape
    # 0.x spelling
    text = scene_xml(body.replace("face_normals", "faceNormals"), version="0.5.0",
                     sensor=SENSOR.replace("to_world", "toWorld"))
    assert convert(text)["shapes"][0]["face_normals"] is True
    expect_error(scene_xml(body.replace("tri.obj", "missing.obj")), "not found")
    text = scene_xml(body.replace("</shape>", '<boolean name="flip_tex_coords" value="false"/>'
                                  "</shape>"))
    expect_error(text, "flip_tex_coords=false cannot be expressed",
                 ":%d:" % line_of(text, "flip_tex_coords"))


@test
def ply_and_serialized_shapes():
    os.makedirs(os.path.join(TMP, "assets", "meshes"), exist_ok=True)
    for name in ("m.ply", "m.serialized"):
        with open(os.path.join(TMP, "assets", "meshes", name), "wb") as f:
            f.write(b"placeholder")   # the converter only checks that the file exists
    tw = '<transform name="to_world"><translate x="1" y="2" z="3"/></transform>'
    body = ('<shape type="ply"><string name="filename" value="assets/meshes/m.ply"/>'
            '<boolean name="face_normals" value="true"/>'
            '<boolean name="flip_normals" value="true"/>%s</shape>\n'
            '<shape type="serialized"><string name="filename" value="assets/meshes/m.serialized"/>'
            '<integer name="shape_index" value="7"/></shape>\n'
            '<shape type="serialized"><string name="filename" value="assets/meshes/m.serialized"/>'
            '</shape>\n' % tw)
    xml = write("plyser.xml", scene_xml(body))
    scene, _ = m2j.convert_file(xml, os.path.join(TMP, "out", "s.json"),
                                assets_root=os.path.join(TMP, "assets"))
    ply, ser, ser0 = scene["shapes"]
    assert ply["type"] == "ply" and ply["file"] == "meshes/m.ply", ply
    assert ply["face_normals"] is True and ply["flip_normals"] is True, ply
    assert ply["transform"] == [1, 0, 0, 1, 0, 1, 0, 2, 0, 0, 1, 3, 0, 0, 0, 1], ply
    assert "shape_index" not in ply, ply
    assert list(ply) == ["type", "file", "transform", "face_normals", "flip_normals",
                         "material"], ply
    assert ser["type"] == "serialized" and ser["file"] == "meshes/m.serialized", ser
    assert ser["shape_index"] == 7 and "face_normals" not in ser and "flip_normals" not in ser
    assert list(ser) == ["type", "file", "shape_index", "transform", "material"], ser
    assert ser0["shape_index"] == 0, ser0   # Mitsuba's default
    # Mitsuba 0.6 spelling: shapeIndex, faceNormals, flipNormals, toWorld
    old = (body.replace("shape_index", "shapeIndex").replace("face_normals", "faceNormals")
           .replace("flip_normals", "flipNormals").replace("to_world", "toWorld"))
    conv = convert(scene_xml(old, version="0.5.0", sensor=SENSOR.replace("to_world", "toWorld")))
    assert conv["shapes"][1]["shape_index"] == 7, conv["shapes"]
    assert conv["shapes"][0]["face_normals"] is True and conv["shapes"][0]["flip_normals"] is True
    # refusals: no filename, missing file, negative index, mirrored and projective to_world,
    # and parameters these shapes do not take
    expect_error(scene_xml('<shape type="ply"/>'), 'ply shape needs a "filename" string')
    expect_error(scene_xml(body.replace("m.ply", "missing.ply")), "not found")
    text = scene_xml(body.replace('value="7"', 'value="-1"'))
    expect_error(text, "shape_index must be >= 0", ":%d:" % line_of(text, 'value="-1"'))
    expect_error(scene_xml(body.replace('<translate x="1" y="2" z="3"/>',
                                        '<scale x="-1"/>')), "mirrored")
    expect_error(scene_xml(body.replace('<translate x="1" y="2" z="3"/>',
                                        '<matrix value="1 0 0 0 0 1 0 0 0 0 1 0 0 0 1 1"/>')),
                 "projective")
    expect_error(scene_xml(body.replace('<boolean name="face_normals" value="true"/>',
                                        '<integer name="shape_index" value="1"/>')),
                 "shape_index")


@test
def max_smooth_angle_on_0x_serialized():
    os.makedirs(os.path.join(TMP, "assets", "meshes"), exist_ok=True)
    for name in ("m.ply", "m.serialized", "m.obj"):
        with open(os.path.join(TMP, "assets", "meshes", name), "wb") as f:
            f.write(b"placeholder")
    sensor = SENSOR.replace("to_world", "toWorld")
    shape = ('<shape type="%s"><string name="filename" value="assets/meshes/m.%s"/>'
             '<float name="maxSmoothAngle" value="%s"/>%s</shape>')
    conv = convert(scene_xml(shape % ("serialized", "serialized", "40", ""), version="0.6.0",
                             sensor=sensor))
    ser = conv["shapes"][0]
    assert ser["max_smooth_angle"] == 40.0, ser
    assert list(ser) == ["type", "file", "shape_index", "transform", "max_smooth_angle",
                         "material"], ser
    text = scene_xml(shape % ("serialized", "serialized", "200", ""), version="0.6.0",
                     sensor=sensor)
    expect_error(text, "outside [0, 180]", ":%d:" % line_of(text, "maxSmoothAngle"))
    expect_error(scene_xml(shape % ("serialized", "serialized", "40",
                                    '<boolean name="faceNormals" value="true"/>'),
                           version="0.6.0", sensor=sensor), "faceNormals together")
    expect_error(scene_xml(shape % ("ply", "ply", "40", ""), version="0.6.0", sensor=sensor),
                 "maxSmoothAngle on a ply shape is not converted")
    expect_error(scene_xml(shape % ("obj", "obj", "40", ""), version="0.6.0", sensor=sensor),
                 "maxSmoothAngle on an obj shape is not converted")
    # Mitsuba 3 has no max_smooth_angle: unknown there.
    expect_error(scene_xml(shape.replace("maxSmoothAngle", "max_smooth_angle")
                           % ("serialized", "serialized", "40", "")),
                 "unknown or unsupported parameter")


@test
def emitter_constant_spectrum_is_value_times_d65():
    # Mitsuba 3.9.1 scalar_rgb: a constant <spectrum value="5"/> as an area light's radiance
    # evaluates to (6.02397, 4.74146, 4.54458), i.e. 5 x D65 in RGB; the same for 0.6 input.
    d65 = (1.2047939, 0.948291, 0.90891606)
    for version, sensor in (("3.0.0", SENSOR), ("0.6.0", SENSOR.replace("to_world", "toWorld"))):
        text = scene_xml('<shape type="rectangle">\n<emitter type="area"><spectrum '
                         'name="radiance" value="5"/></emitter></shape>\n', version=version,
                         sensor=sensor)
        scene, notes = m2j.convert_file(write("d65.xml", text))
        rgb = scene["shapes"][0]["emitter"]["radiance"]
        assert rgb == [5 * c for c in d65], rgb
        assert close(rgb, [6.02397, 4.74146, 4.54458], 1e-5), rgb
        want = ("line %d: constant <spectrum> radiance 5 read as 5 x D65 = (%s), as Mitsuba "
                "3's RGB variants do (Mitsuba 0.6's RGB builds normalise it differently); "
                "write <rgb> to choose the colour"
                % (line_of(text, "<spectrum"), ", ".join(repr(5 * c) for c in d65)))
        assert want in notes, (want, notes)
        assert not any(n.startswith("warning") for n in notes), notes
    # the command line prints it as a note
    path = write("d65.xml", text)
    r = subprocess.run([sys.executable, TOOL, path, path + ".json"], capture_output=True,
                       text=True)
    assert r.returncode == 0 and "%s: note: %s\n" % (path, want) in r.stderr, r.stderr
    # spectral data in an emitter stays refused
    expect_error(scene_xml('<shape type="rectangle"><emitter type="area"><spectrum '
                           'name="radiance" value="400:1, 700:2"/></emitter></shape>'),
                 "spectral data")


# ------------------------------------------------------------------------------ new materials

def one_material(bsdf, version="3.0.0", name="m.xml"):
    mats = convert(scene_xml(bsdf, version=version), name=name)["materials"]
    assert len(mats) == 1, mats
    return next(iter(mats.values()))


@test
def roughconductor_mapping():
    m = one_material('<bsdf type="roughconductor" id="R"><float name="alpha" value="0.25"/>'
                     '<string name="distribution" value="ggx"/>'
                     '<rgb name="eta" value="2.8656, 2.11918, 1.94008"/>'
                     '<rgb name="k" value="3.03233, 2.05611, 1.61629"/>'
                     '<rgb name="specular_reflectance" value="0.5"/>'
                     '<boolean name="sample_visible" value="false"/></bsdf>')
    assert m == {"type": "roughconductor", "distribution": "ggx", "alpha": 0.25,
                 "eta": [2.8656, 2.11918, 1.94008], "k": [3.03233, 2.05611, 1.61629],
                 "specular_reflectance": [0.5] * 3, "twosided": False}, m
    # Mitsuba 3 defaults: beckmann, alpha 0.1, material none (no eta/k: a perfect reflector)
    m = one_material('<bsdf type="roughconductor" id="R"/>')
    assert m == {"type": "roughconductor", "distribution": "beckmann", "alpha": 0.1,
                 "specular_reflectance": [1, 1, 1], "twosided": False}, m
    # alpha_u = alpha_v is isotropic; anisotropy, other distributions, texture alpha: errors
    m = one_material('<bsdf type="roughconductor" id="R"><float name="alpha_u" value="0.3"/>'
                     '<float name="alpha_v" value="0.3"/></bsdf>')
    assert m["alpha"] == 0.3
    expect_error(scene_xml('<bsdf type="roughconductor" id="R"><float name="alpha_u" value="0.3"/>'
                           '<float name="alpha_v" value="0.2"/></bsdf>'), "anisotropic",
                 '<float name="alpha_v"')
    expect_error(scene_xml('<bsdf type="roughconductor" id="R"><string name="distribution" '
                           'value="phong"/></bsdf>'), "phong", "beckmann, ggx")
    expect_error(scene_xml('<bsdf type="roughconductor" id="R"><float name="alpha" '
                           'value="0"/></bsdf>'), "outside [1e-4, 1]")
    expect_error(scene_xml('<bsdf type="roughconductor" id="R"><texture type="bitmap" '
                           'name="alpha"/></bsdf>'), "texture")
    # twosided roughconductor
    m = one_material('<bsdf type="twosided" id="T"><bsdf type="roughconductor">'
                     '<float name="alpha" value="0.4"/></bsdf></bsdf>')
    assert m["type"] == "roughconductor" and m["twosided"] is True, m


@test
def conductor_named_materials():
    # Mitsuba 3's rgb variants: the spectral tables converted to RGB (mitsuba 3.9.1)
    m = one_material('<bsdf type="conductor" id="C"><string name="material" value="Au"/></bsdf>')
    assert m["eta"] == [0.14303598, 0.37530708, 1.4420453], m
    assert m["k"] == [3.982997, 2.3855565, 1.6033592], m
    m = one_material('<bsdf type="roughconductor" id="C"><string name="material" value="Cu"/>'
                     '<float name="alpha" value="0.2"/></bsdf>')
    assert m["eta"] == [0.20100547, 0.9237495, 1.1022154] and m["alpha"] == 0.2, m
    expect_error(scene_xml('<bsdf type="conductor" id="C"><string name="material" value="Au"/>'
                           '<rgb name="eta" value="1"/></bsdf>'), "not both")
    # 0.x presets stay errors (0.x converts spectra differently; Cu is its default)
    expect_error(scene_xml('<bsdf type="roughconductor" id="C"><float name="alpha" '
                           'value="0.2"/></bsdf>', version="0.5.0"), "Cu")
    # signs of fitted eta/k do not change the Fresnel term: eta kept, k written as |k|
    m = one_material('<bsdf type="conductor" id="C"><rgb name="eta" value="-0.05, 4.1, 4.7"/>'
                     '<rgb name="k" value="-0.036, 0.094, 1.3"/></bsdf>')
    assert m["eta"] == [-0.05, 4.1, 4.7] and m["k"] == [0.036, 0.094, 1.3], m


@test
def roughdielectric_and_thindielectric_mapping():
    m = one_material('<bsdf type="roughdielectric" id="G"><string name="distribution" '
                     'value="ggx"/><float name="alpha" value="0.05"/><float name="int_ior" '
                     'value="1.5"/><float name="ext_ior" value="1"/><rgb name="specular_'
                     'transmittance" value="0"/></bsdf>')
    assert m == {"type": "roughdielectric", "distribution": "ggx", "alpha": 0.05,
                 "int_ior": 1.5, "ext_ior": 1, "specular_reflectance": [1, 1, 1],
                 "specular_transmittance": [0, 0, 0]}, m
    m = one_material('<bsdf type="roughdielectric" id="G"/>')
    assert m["int_ior"] == 1.5046 and m["ext_ior"] == 1.000277 and m["alpha"] == 0.1
    assert m["distribution"] == "beckmann"
    m = one_material('<bsdf type="thindielectric" id="W"><string name="int_ior" value="water"/>'
                     '<rgb name="specular_reflectance" value="0.5, 0.6, 0.7"/></bsdf>')
    assert m == {"type": "thindielectric", "int_ior": 1.333, "ext_ior": 1.000277,
                 "specular_reflectance": [0.5, 0.6, 0.7],
                 "specular_transmittance": [1, 1, 1]}, m
    expect_error(scene_xml('<bsdf type="thindielectric" id="W"><float name="int_ior" '
                           'value="1"/><float name="ext_ior" value="1"/></bsdf>'),
                 "int_ior equals ext_ior")
    expect_error(scene_xml('<bsdf type="thindielectric" id="W"><float name="alpha" '
                           'value="0.1"/></bsdf>'), 'unsupported parameter "alpha"')
    expect_error(scene_xml('<bsdf type="twosided" id="T"><bsdf type="thindielectric"/></bsdf>'),
                 "twosided thindielectric")
    # the smooth dielectric's specular_reflectance / specular_transmittance (Mitsuba 3's)
    m = one_material('<bsdf type="dielectric" id="G"><rgb name="specular_transmittance" '
                     'value="0"/><rgb name="specular_reflectance" value="0.5, 0.6, 0.7"/></bsdf>')
    assert m == {"type": "dielectric", "int_ior": 1.5046, "ext_ior": 1.000277,
                 "specular_reflectance": [0.5, 0.6, 0.7],
                 "specular_transmittance": [0, 0, 0]}, m
    # 0.x names (living-room-2's CandleHolders)
    m = one_material('<bsdf type="dielectric" id="G"><rgb name="specularTransmittance" '
                     'value="0, 0, 0"/></bsdf>', version="0.5.0", name="d05.xml")
    assert m["specular_transmittance"] == [0, 0, 0] and m["specular_reflectance"] == [1, 1, 1]
    expect_error(scene_xml('<bsdf type="dielectric" id="G"><rgb name="specular_transmittance" '
                           'value="1.5"/></bsdf>'), "above 1", '<rgb name="specular_transmittance"')
    expect_error(scene_xml('<bsdf type="dielectric" id="G"><texture type="bitmap" '
                           'name="specular_reflectance"><string name="filename" value="x.png"/>'
                           '</texture></bsdf>'), 'parameter "specular_reflectance"',
                 "cannot be a texture")


@test
def plastic_and_roughplastic_mapping():
    m = one_material('<bsdf type="plastic" id="P"/>')
    assert m == {"type": "plastic", "int_ior": 1.49, "ext_ior": 1.000277,
                 "diffuse_reflectance": [0.5] * 3, "specular_reflectance": [1, 1, 1],
                 "nonlinear": False, "twosided": False}, m
    m = one_material('<bsdf type="twosided" id="P"><bsdf type="roughplastic">'
                     '<string name="distribution" value="ggx"/><float name="alpha" value="0.15"/>'
                     '<float name="int_ior" value="1.5"/><float name="ext_ior" value="1"/>'
                     '<rgb name="diffuse_reflectance" value="0.8, 0.7, 0.6"/>'
                     '<boolean name="nonlinear" value="true"/></bsdf></bsdf>')
    assert m == {"type": "roughplastic", "distribution": "ggx", "alpha": 0.15, "int_ior": 1.5,
                 "ext_ior": 1, "diffuse_reflectance": [0.8, 0.7, 0.6],
                 "specular_reflectance": [1, 1, 1], "nonlinear": True, "twosided": True}, m
    m = one_material('<bsdf type="roughplastic" id="P"/>')
    assert m["distribution"] == "beckmann" and m["alpha"] == 0.1 and m["int_ior"] == 1.49
    expect_error(scene_xml('<bsdf type="plastic" id="P"><rgb name="diffuse_reflectance" '
                           'value="1.5"/></bsdf>'), "above 1")
    expect_error(scene_xml('<bsdf type="roughplastic" id="P"><texture type="bitmap" '
                           'name="diffuse_reflectance"/></bsdf>'), "texture")


@test
def phong_mapping():
    # Mitsuba 0.6's modified Phong (sponza's vaults); not a Mitsuba 3 plugin
    m = one_material('<bsdf type="phong" id="sp_00_svod"><rgb name="diffuseReflectance" '
                     'value="0.941177 0.866667 0.737255"/><rgb name="specularReflectance" '
                     'value="0.034039 0.032314 0.029333"/><float name="exponent" '
                     'value="1.07177"/></bsdf>', version="0.6.0", name="ph.xml")
    assert m == {"type": "phong", "diffuse_reflectance": [0.941177, 0.866667, 0.737255],
                 "specular_reflectance": [0.034039, 0.032314, 0.029333],
                 "exponent": 1.07177, "twosided": False}, m
    m = one_material('<bsdf type="phong" id="P"/>', version="0.6.0", name="ph.xml")
    assert m == {"type": "phong", "diffuse_reflectance": [0.5] * 3,
                 "specular_reflectance": [0.2] * 3, "exponent": 30, "twosided": False}, m
    expect_error(scene_xml('<bsdf type="phong" id="P"/>'), "phong is a Mitsuba 0.x plugin")
    # a sum above 1: the loader rescales as 0.6 does, so it is copied
    m = one_material('<bsdf type="phong" id="P"><rgb name="diffuseReflectance" value="0.9"/>'
                     '</bsdf>', version="0.6.0", name="ph.xml")
    assert m["diffuse_reflectance"] == [0.9] * 3, m
    m = one_material('<bsdf type="twosided" id="T"><bsdf type="phong"/></bsdf>',
                     version="0.6.0", name="ph.xml")
    assert m["type"] == "phong" and m["twosided"] is True, m
    expect_error(scene_xml('<bsdf type="phong" id="P"><float name="exponent" value="-1"/>'
                           '</bsdf>', version="0.6.0"), "outside [0, 1e5]")


@test
def mitsuba05_material_names():
    text = """<scene version="0.5.0">
  <sensor type="perspective"><float name="fov" value="35"/>
    <transform name="toWorld"><lookAt origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
    <film type="hdrfilm"><rfilter type="box"/></film></sensor>
  <bsdf type="roughplastic" id="RP"><string name="distribution" value="ggx"/>
    <float name="alpha" value="0.15"/><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/>
    <rgb name="diffuseReflectance" value="0.8"/><boolean name="nonlinear" value="true"/></bsdf>
  <bsdf type="plastic" id="P"><rgb name="specularReflectance" value="0.9"/></bsdf>
  <bsdf type="roughdielectric" id="RD"><float name="alphaU" value="0.05"/><float name="alphaV" value="0.05"/>
    <rgb name="specularTransmittance" value="0"/><boolean name="sampleVisible" value="true"/></bsdf>
  <bsdf type="thindielectric" id="TD"><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf>
  <bsdf type="roughconductor" id="RC"><float name="alpha" value="0.02"/><string name="distribution" value="ggx"/>
    <rgb name="eta" value="2, 2, 2"/><rgb name="k" value="4, 4, 4"/><float name="extEta" value="2"/></bsdf>
  <bsdf type="roughdiffuse" id="RDF"><rgb name="diffuseReflectance" value="0.1"/><float name="alpha" value="1"/></bsdf>
  <bsdf type="twosided" id="TRDF"><bsdf type="roughdiffuse"/></bsdf>
</scene>
"""
    mats = convert(text, name="v05m.xml")["materials"]
    assert mats["RP"] == {"type": "roughplastic", "distribution": "ggx", "alpha": 0.15,
                          "int_ior": 1.5, "ext_ior": 1, "diffuse_reflectance": [0.8] * 3,
                          "specular_reflectance": [1, 1, 1], "nonlinear": True,
                          "twosided": False}, mats["RP"]
    assert mats["P"]["specular_reflectance"] == [0.9] * 3 and mats["P"]["int_ior"] == 1.49
    assert mats["RD"]["alpha"] == 0.05 and mats["RD"]["specular_transmittance"] == [0, 0, 0]
    assert mats["TD"] == {"type": "thindielectric", "int_ior": 1.5, "ext_ior": 1,
                          "specular_reflectance": [1, 1, 1],
                          "specular_transmittance": [1, 1, 1]}
    assert mats["RC"]["eta"] == [1, 1, 1] and mats["RC"]["k"] == [2, 2, 2]   # / extEta
    assert mats["RC"]["alpha"] == 0.02 and mats["RC"]["distribution"] == "ggx"
    assert mats["RDF"] == {"type": "roughdiffuse", "reflectance": [0.1] * 3, "alpha": 1,
                           "twosided": False}, mats["RDF"]
    assert mats["TRDF"] == {"type": "roughdiffuse", "reflectance": [0.5] * 3, "alpha": 0.2,
                            "twosided": True}, mats["TRDF"]   # 0.6 defaults
    expect_error(text.replace('<float name="alpha" value="1"/>',
                              '<boolean name="useFastApprox" value="true"/>'),
                 "fast Oren-Nayar", name="v05m.xml")
    # roughdiffuse is not a Mitsuba 3 plugin
    expect_error(scene_xml('<bsdf type="roughdiffuse" id="R"/>'), "Mitsuba 3 has none")


# ------------------------------------------------------------------------------ textures

def make_texture_files():
    # the converter checks that the files exist; the renderer reads them
    os.makedirs(os.path.join(TMP, "assets", "tex"), exist_ok=True)
    for name in ("wood.jpg", "leaf.png", "bump.exr", "old.tga"):
        with open(os.path.join(TMP, "assets", "tex", name), "wb") as f:
            f.write(b"placeholder")


def bitmap(name, filename="assets/tex/wood.jpg", extra=""):
    return ('<texture type="bitmap" name="%s"><string name="filename" value="%s"/>%s'
            '</texture>' % (name, filename, extra))


@test
def texture_mapping():
    make_texture_files()
    body = ('<bsdf type="twosided" id="Wood"><bsdf type="diffuse">%s</bsdf></bsdf>'
            '<bsdf type="roughplastic" id="P">%s</bsdf>'
            '<bsdf type="diffuse" id="Raw">%s</bsdf>'
            % (bitmap("reflectance"),
               bitmap("diffuse_reflectance", extra='<string name="filter_type" value="nearest"/>'),
               bitmap("reflectance", "assets/tex/bump.exr", '<boolean name="raw" value="true"/>'
                      '<string name="wrap_mode" value="repeat"/>')))
    xml = write("tex.xml", scene_xml(body))
    mats, _ = m2j.convert_file(xml, os.path.join(TMP, "tex.json"),
                               assets_root=os.path.join(TMP, "assets"))
    mats = mats["materials"]
    assert mats["Wood"] == {"type": "diffuse", "reflectance": {
        "type": "bitmap", "file": "tex/wood.jpg", "raw": False, "filter": "bilinear"},
        "twosided": True}, mats["Wood"]
    assert mats["P"]["diffuse_reflectance"] == {"type": "bitmap", "file": "tex/wood.jpg",
                                                "raw": False, "filter": "nearest"}, mats["P"]
    assert mats["Raw"]["reflectance"]["raw"] is True
    # without --assets-root the path is relative to the output file, as for meshes
    mats = convert(scene_xml(body))["materials"]
    assert mats["Wood"]["reflectance"]["file"] == "assets/tex/wood.jpg", mats["Wood"]
    # a top-level texture, referenced by name (twice: converted once)
    body2 = ('<texture type="bitmap" id="T"><string name="filename" value="assets/tex/wood.jpg"/>'
             '</texture><bsdf type="diffuse" id="A"><ref name="reflectance" id="T"/></bsdf>'
             '<bsdf type="plastic" id="B"><ref name="diffuse_reflectance" id="T"/></bsdf>')
    mats = convert(scene_xml(body2))["materials"]
    assert mats["A"]["reflectance"] == mats["B"]["diffuse_reflectance"], mats
    assert mats["A"]["reflectance"]["file"] == "assets/tex/wood.jpg"
    # 0.x names; nearest and (undocumented) bilinear read level 0 as Mitsuba 3 does
    for f in ("nearest", "bilinear"):
        m = one_material('<bsdf type="diffuse" id="D">%s</bsdf>'
                         % bitmap("reflectance", extra='<string name="filterType" value="%s"/>'
                                  '<string name="wrapMode" value="repeat"/>' % f),
                         version="0.5.0", name="t05.xml")
        assert m["reflectance"]["filter"] == f, m


@test
def texture_refusals():
    make_texture_files()

    def diffuse(extra="", filename="assets/tex/wood.jpg", version="3.0.0"):
        return scene_xml('<bsdf type="diffuse" id="D">%s</bsdf>'
                         % bitmap("reflectance", filename, extra), version=version)
    text = diffuse('<string name="wrap_mode" value="mirror"/>')
    expect_error(text, 'wrap mode "mirror" cannot be expressed', ":%d:" % line_of(text, "mirror"))
    expect_error(diffuse('<transform name="to_uv"><scale x="2"/></transform>'), "to_uv")
    expect_error(diffuse(filename="assets/tex/old.tga"), "PNG, JPEG and OpenEXR")
    expect_error(diffuse(filename="assets/tex/none.jpg"), "not found")
    expect_error(diffuse('<string name="filter_type" value="trilinear"/>'),
                 'texture filter "trilinear" cannot be expressed')
    expect_error(scene_xml('<bsdf type="diffuse" id="D"><texture type="checkerboard" '
                           'name="reflectance"/></bsdf>'), 'texture type "checkerboard"')
    expect_error(scene_xml('<bsdf type="conductor" id="C">%s</bsdf>'
                           % bitmap("specular_reflectance")), "cannot be a texture")
    expect_error(scene_xml('<bsdf type="diffuse" id="D"><texture type="bitmap">'
                           '<string name="filename" value="assets/tex/wood.jpg"/></texture>'
                           '</bsdf>'), 'a texture needs a "name"')
    # 0.x: trilinear and ewa (the default) are not expressible without --bilinear-textures
    text = diffuse('<string name="filterType" value="trilinear"/>', version="0.5.0")
    msg = expect_error(text, 'texture filter "trilinear"', "--bilinear-textures",
                       ":%d:" % line_of(text, "trilinear"))
    assert "given" in msg, msg
    msg = expect_error(diffuse(version="0.5.0"), 'texture filter "ewa"', "its default",
                       "--bilinear-textures")
    expect_error(diffuse('<string name="channel" value="a"/><string name="filterType" '
                         'value="nearest"/>', version="0.5.0"), "channel")
    expect_error(diffuse('<float name="uscale" value="2"/><string name="filterType" '
                         'value="nearest"/>', version="0.5.0"), "uscale")
    expect_error(diffuse('<float name="gamma" value="1"/><string name="filterType" '
                         'value="nearest"/>', version="0.5.0"), "gamma")


@test
def bilinear_textures_option():
    make_texture_files()
    text = scene_xml('<bsdf type="diffuse" id="D">%s</bsdf><bsdf type="plastic" id="P">%s</bsdf>'
                     % (bitmap("reflectance", extra='<string name="filterType" '
                               'value="trilinear"/><float name="maxAnisotropy" value="8"/>'),
                        bitmap("diffuseReflectance", "assets/tex/leaf.png")),
                     version="0.5.0")
    path = write("trilinear.xml", text)
    r = subprocess.run([sys.executable, TOOL, path, path + ".json"], capture_output=True,
                       text=True)
    assert r.returncode == 1 and "--bilinear-textures" in r.stderr, r.stderr
    assert not os.path.exists(path + ".json")
    r = subprocess.run([sys.executable, TOOL, path, path + ".json", "--bilinear-textures"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    warnings = [l for l in r.stderr.splitlines() if "warning:" in l]
    assert len(warnings) == 2, r.stderr
    assert ('line %d: texture "assets/tex/wood.jpg": filter "trilinear" SUBSTITUTED by bilinear'
            % line_of(text, "trilinear")) in warnings[0], warnings
    assert 'texture "assets/tex/leaf.png": filter "ewa" SUBSTITUTED' in warnings[1], warnings
    with open(path + ".json") as f:
        mats = json.load(f)["materials"]
    assert mats["D"]["reflectance"]["filter"] == "bilinear"
    assert mats["P"]["diffuse_reflectance"]["filter"] == "bilinear"
    # a 3.x file is not affected
    scene, notes = m2j.convert_file(write("t3.xml", scene_xml('<bsdf type="diffuse" id="D">%s'
                                                              '</bsdf>' % bitmap("reflectance"))),
                                    bilinear_textures=True)
    assert not any(n.startswith("warning") for n in notes), notes


# ------------------------------------------------------------------------------ masks

@test
def mask_mapping():
    make_texture_files()
    m = one_material('<bsdf type="mask" id="Blind"><rgb name="opacity" value="0.978132, '
                     '0.978132, 0.978132"/><bsdf type="twosided"><bsdf type="diffuse">'
                     '<rgb name="reflectance" value="1"/></bsdf></bsdf></bsdf>')
    assert m == {"type": "diffuse", "reflectance": [1, 1, 1], "twosided": True,
                 "opacity": 0.978132}, m
    m = one_material('<bsdf type="mask" id="M"><bsdf type="diffuse"/></bsdf>')
    assert m["opacity"] == 0.5 and m["twosided"] is False, m     # Mitsuba's default
    m = one_material('<bsdf type="mask" id="M"><float name="opacity" value="0.25"/>'
                     '<bsdf type="dielectric"/></bsdf>')
    assert m["type"] == "dielectric" and m["opacity"] == 0.25, m
    # twosided(mask(x)) is mask(twosided(x))
    m = one_material('<bsdf type="twosided" id="T"><bsdf type="mask"><float name="opacity" '
                     'value="0.7"/><bsdf type="roughplastic"/></bsdf></bsdf>')
    assert m["type"] == "roughplastic" and m["twosided"] is True and m["opacity"] == 0.7, m
    # a texture opacity (Mitsuba 3: a scalar, the image's luminance)
    m = one_material('<bsdf type="mask" id="Leaves">%s<bsdf type="diffuse">%s</bsdf></bsdf>'
                     % (bitmap("opacity", "assets/tex/leaf.png"),
                        bitmap("reflectance", "assets/tex/leaf.png")))
    assert m["opacity"] == {"type": "bitmap", "file": "assets/tex/leaf.png", "raw": False,
                            "filter": "bilinear"}, m
    assert m["reflectance"] == m["opacity"]


@test
def mask_refusals():
    make_texture_files()
    text = scene_xml('<bsdf type="mask" id="M"><rgb name="opacity" value="0.1, 0.5, 0.9"/>'
                     '<bsdf type="diffuse"/></bsdf>')
    expect_error(text, "a coloured opacity", ":%d:" % line_of(text, "opacity"))
    expect_error(scene_xml('<bsdf type="mask" id="M"><float name="opacity" value="1.5"/>'
                           '<bsdf type="diffuse"/></bsdf>'), "above 1")
    expect_error(scene_xml('<bsdf type="mask" id="M"/>'), "exactly one nested bsdf")
    expect_error(scene_xml('<bsdf type="mask" id="M"><bsdf type="mask"><bsdf type="diffuse"/>'
                           '</bsdf></bsdf>'), "a mask inside a mask")
    expect_error(scene_xml('<bsdf type="twosided" id="T"><bsdf type="mask"><bsdf '
                           'type="dielectric"/></bsdf></bsdf>'), "twosided dielectric")
    expect_error(scene_xml('<bsdf type="twosided" id="T"><bsdf type="mask"><bsdf type="twosided">'
                           '<bsdf type="diffuse"/></bsdf></bsdf></bsdf>'), "nested twosided")
    # Mitsuba 0.x: a texture opacity is per colour channel (the image's RGB; alpha dropped)
    text = scene_xml('<bsdf type="mask" id="Leaves">%s<bsdf type="diffuse"/></bsdf>'
                     % bitmap("opacity", "assets/tex/leaf.png",
                              '<string name="filterType" value="bilinear"/>'),
                     version="0.5.0")
    expect_error(text, "per colour channel", "--luminance-opacity",
                 ":%d:" % line_of(text, 'name="opacity"'))
    scene, notes = m2j.convert_file(write("lum.xml", text), luminance_opacity=True)
    assert scene["materials"]["Leaves"]["opacity"]["file"] == "assets/tex/leaf.png"
    assert any(n.startswith("warning: line %d: mask opacity texture" % line_of(
        text, 'name="opacity"')) and "luminance" in n for n in notes), notes
    # a grey 0.x opacity is the same in both versions
    m = one_material('<bsdf type="mask" id="M"><spectrum name="opacity" value="0.3"/>'
                     '<bsdf type="diffuse"/></bsdf>', version="0.5.0", name="m05.xml")
    assert m["opacity"] == 0.3, m


# ------------------------------------------------------------------------------ envmap

def make_exr_placeholder(name):
    # the converter checks that the file exists; the renderer reads it
    path = os.path.join(TMP, name)
    with open(path, "wb") as f:
        f.write(b"v/1\x01")
    return path


@test
def envmap_mapping():
    make_exr_placeholder("sky.exr")
    body = ('<emitter type="envmap"><string name="filename" value="sky.exr"/>'
            '<float name="scale" value="2.5"/><transform name="to_world">'
            '<rotate y="1" angle="90"/></transform></emitter>')
    scene = convert(scene_xml(body))
    (light,) = scene["lights"]
    assert light["type"] == "envmap" and light["file"] == "sky.exr" and light["scale"] == 2.5
    assert close(light["transform"], [0, 0, 1, 0, 0, 1, 0, 0, -1, 0, 0, 0, 0, 0, 0, 1], 1e-15), light
    assert list(light) == ["type", "file", "transform", "scale"]
    # defaults; sampling-only parameters accepted
    scene = convert(scene_xml('<emitter type="envmap"><string name="filename" value="sky.exr"/>'
                              '<boolean name="mis_compensation" value="true"/>'
                              '<string name="filter_type" value="bilinear"/></emitter>'))
    assert scene["lights"][0]["scale"] == 1
    assert scene["lights"][0]["transform"] == [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
    # refusals
    expect_error(scene_xml(body.replace("sky.exr", "nope.exr")), "not found")
    expect_error(scene_xml(body.replace('<rotate y="1" angle="90"/>', '<scale value="2"/>')),
                 "rotation")
    expect_error(scene_xml(body.replace('<rotate y="1" angle="90"/>', '<scale x="-1"/>')),
                 "mirrored")
    expect_error(scene_xml(body.replace("</emitter>", '<string name="filter_type" '
                                        'value="nearest"/></emitter>')), "nearest")
    write("sky.png", "x")
    expect_error(scene_xml(body.replace("sky.exr", "sky.png")), "OpenEXR", "RGBE")
    # a Radiance RGBE envmap is accepted like an OpenEXR one (any case of the extension)
    for name in ("sky.hdr", "Sky.HDR"):
        write(name, "#?RADIANCE\n")
        scene = convert(scene_xml(body.replace("sky.exr", name)))
        assert scene["lights"][0]["file"] == name and scene["lights"][0]["scale"] == 2.5, scene
    expect_error(scene_xml(body + body), "more than one envmap")
    # Mitsuba 0.x's envmap is a different lookup; --bilinear-textures substitutes Mitsuba 3's
    text = scene_xml(body.replace("to_world", "toWorld"), version="0.5.0",
                     sensor=SENSOR.replace("to_world", "toWorld"))
    expect_error(text, "0.x envmap", ":%d:" % line_of(text, "envmap"), "--bilinear-textures")
    scene, notes = m2j.convert_file(write("env05.xml", text), bilinear_textures=True)
    assert scene["lights"][0]["scale"] == 2.5 and scene["lights"][0]["file"] == "sky.exr"
    assert any(n.startswith("warning: line %d: Mitsuba 0.x envmap SUBSTITUTED"
                            % line_of(text, "envmap")) for n in notes), notes


# ------------------------------------------------------------------------------ options

@test
def tent_filter():
    tent = SENSOR.replace('<rfilter type="box"/>', '<rfilter type="tent"/>')
    cam = convert(scene_xml("", sensor=tent))["camera"]
    assert cam["filter"] == "tent" and list(cam)[-1] == "filter", cam
    cam = convert(scene_xml("", sensor=tent.replace('<rfilter type="tent"/>',
                                                    '<rfilter type="tent"><float name="radius" '
                                                    'value="1"/></rfilter>')))["camera"]
    assert cam["filter"] == "tent", cam
    assert "filter" not in convert(scene_xml(""))["camera"]      # box: the default, not written
    text = scene_xml("", sensor=tent.replace('<rfilter type="tent"/>',
                                             '<rfilter type="tent"><float name="radius" '
                                             'value="2"/></rfilter>'))
    expect_error(text, "tent filter radius 2.0 cannot be expressed", "--allow-box-filter",
                 ":%d:" % line_of(text, 'name="radius"'))


@test
def allow_box_filter_option():
    text = scene_xml("", sensor=SENSOR.replace('<rfilter type="box"/>',
                                               '<rfilter type="tent"><float name="radius" '
                                               'value="2"/></rfilter>'))
    path = write("tent.xml", text)
    r = subprocess.run([sys.executable, TOOL, path, path + ".json"], capture_output=True,
                       text=True)
    assert r.returncode == 1 and "--allow-box-filter" in r.stderr, r.stderr
    assert not os.path.exists(path + ".json")
    r = subprocess.run([sys.executable, TOOL, path, path + ".json", "--allow-box-filter"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "warning:" in r.stderr and 'filter "tent" APPROXIMATED' in r.stderr, r.stderr
    with open(path + ".json") as f:
        cam = json.load(f)["camera"]
    assert cam["width"] == 160 and "filter" not in cam, cam
    # gaussian too
    scene, notes = m2j.convert_file(write("gauss.xml", scene_xml("", sensor=SENSOR.replace(
        '"box"', '"gaussian"'))), allow_box_filter=True)
    assert any('filter "gaussian" APPROXIMATED' in n for n in notes), notes
    # without a box filter in the file nothing is said
    ok = write("box.xml", scene_xml(""))
    r = subprocess.run([sys.executable, TOOL, ok, ok + ".json", "--allow-box-filter"],
                       capture_output=True, text=True)
    assert r.returncode == 0 and "warning" not in r.stderr, r.stderr
    # a missing rfilter (Mitsuba's default gaussian) too
    scene, notes = m2j.convert_file(write("nofilter.xml", scene_xml("", sensor=SENSOR.replace(
        '<rfilter type="box"/>', ""))), allow_box_filter=True)
    assert any(n.startswith("warning: ") and "gaussian" in n for n in notes), notes


@test
def strict_normals_warning():
    text = """<scene version="0.5.0">
  <integrator type="path"><integer name="maxDepth" value="7"/>
    <boolean name="strictNormals" value="true"/></integrator>
%s</scene>
""" % SENSOR.replace("to_world", "toWorld")
    _, notes = m2j.convert_file(write("strict.xml", text))
    (w,) = [n for n in notes if n.startswith("warning: ")]
    assert w.startswith("warning: line %d: integrator strict_normals=true IGNORED"
                        % line_of(text, "strictNormals")), w
    assert "shading-normal inconsistencies" in w, w
    _, notes = m2j.convert_file(write("strict0.xml", text.replace('"true"', '"false"')))
    assert not any(n.startswith("warning") for n in notes), notes
    # Mitsuba 3 has no strict_normals
    expect_error(scene_xml('<integrator type="path"><boolean name="strict_normals" '
                           'value="true"/></integrator>'), "strict_normals")


@test
def all_errors_option():
    body = ('<bsdf type="mask" id="M"><rgb name="opacity" value="0.1, 0.2, 0.3"/>'
            '<bsdf type="diffuse"/></bsdf>\n'
            '<shape type="cylinder"/>\n'
            '<shape type="obj"><string name="filename" value="x.obj"/>'
            '<bsdf type="roughplastic"><texture type="checkerboard" name="diffuse_reflectance"/>'
            '</bsdf></shape>\n')
    text = scene_xml(body, sensor=SENSOR.replace('"box"', '"gaussian"'))
    msg = expect_error(text, all_errors=True)
    lines = msg.splitlines()
    assert len(lines) == 6 and lines[-1].endswith("5 error(s)"), msg
    for needle in ("gaussian", "coloured opacity", "unsupported shape type", "x.obj",
                   "checkerboard"):
        assert needle in msg, (needle, msg)
    # without it only the first
    assert "\n" not in expect_error(text)


@test
def all_errors_lists_every_error_of_an_element_in_document_order():
    sensor = SENSOR.replace('<float name="fov" value="45"/>', (
        '<float name="fov" value="200"/>\n'
        '    <float name="near_clip" value="-1"/>\n'
        '    <float name="aperture_radius" value="0.1"/>\n'
        '    <float name="principal_point_offset_x" value="0.2"/>\n'
        '    <string name="lens" value="fisheye"/>'))
    body = ('<emitter type="envmap"><string name="filename" value="sky.png"/>'
            '<float name="scale" value="-1"/><float name="gain" value="2"/></emitter>\n'
            '<integrator type="path"><integer name="max_depth" value="3"/>'
            '<float name="foo" value="1"/><float name="bar" value="1"/></integrator>\n')
    text = scene_xml(body, sensor=sensor)
    msg = expect_error(text, all_errors=True)
    lines = msg.splitlines()
    assert lines[-1].endswith("10 error(s)"), msg
    want = [("fov", "(0, 180)"), ("near_clip", "greater than zero"),
            ("aperture_radius", "unknown or unsupported"),
            ("principal_point_offset_x", "principal point"), ("lens", "unknown or unsupported"),
            ("filename", "sky.png"), ("scale", "negative scale"),
            ("gain", "unknown or unsupported"), ("foo", "unknown"), ("bar", "unknown")]
    assert len(lines) == len(want) + 1, msg
    positions = []
    for line, (name, needle) in zip(lines, want):
        assert 'name="%s"' % name in line and needle in line, (name, needle, line)
        row, col = line.split(":")[1:3]
        positions.append((int(row), int(col)))
    assert positions == sorted(positions), positions
    assert positions[0][0] == line_of(text, 'value="200"'), positions
    # without --all-errors: the first one only, as before
    assert "\n" not in expect_error(text) and "(0, 180)" in expect_error(text)
    # the command line prints the same list
    path = write("many.xml", text)
    r = subprocess.run([sys.executable, TOOL, path, path + ".json", "--all-errors"],
                       capture_output=True, text=True)
    assert r.returncode == 1 and r.stderr.strip() == msg.replace("/t.xml", "/many.xml"), r.stderr


# ------------------------------------------------------------------------------ the scenes

SCENES = [
    # (checked-in json, source xml under shared/scenes, flags)
    ("cornell-box.json", "cornell-box/scene_mitsuba3.xml", []),
    ("veach-bidir.json", "veach-bidir/scene_mitsuba3.xml", ["--camera-tol", "2e-5"]),
    ("living-room.json", "living-room/scene.xml", ["--bilinear-textures", "--luminance-opacity"]),
    ("living-room-2.json", "living-room-2/scene_mitsuba3.xml", []),
]


@test
def checked_in_scenes_are_fresh_conversions():
    sd = shared_dir()
    assert sd is not None, "shared/ not found (set LUMENFARM_SHARED)"
    for json_name, xml, flags in SCENES[1:]:
        out = os.path.join(TMP, json_name)
        r = subprocess.run([sys.executable, TOOL, os.path.join(sd, "scenes", xml), out,
                            "--assets-root", os.path.join(sd, "scenes")] + flags,
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        with open(out) as f:
            text = f.read()
        with open(os.path.join(REPO, "scenes", json_name)) as f:
            assert f.read() == text, "scenes/%s differs from a fresh conversion" % json_name
    # veach-bidir's camera matrix has 6 significant digits: 1.8e-5 from rigid
    r = subprocess.run([sys.executable, TOOL, os.path.join(sd, "scenes", SCENES[1][1]),
                        os.path.join(TMP, "vb.json")], capture_output=True, text=True)
    assert r.returncode == 1 and "not a rigid look-at" in r.stderr, r.stderr
    # living-room (Mitsuba 0.5) needs both approximations
    for drop in ("--bilinear-textures", "--luminance-opacity"):
        flags = [f for f in SCENES[2][2] if f != drop]
        r = subprocess.run([sys.executable, TOOL, os.path.join(sd, "scenes", SCENES[2][1]),
                            os.path.join(TMP, "lr.json"), "--assets-root",
                            os.path.join(sd, "scenes")] + flags, capture_output=True, text=True)
        assert r.returncode == 1 and drop in r.stderr, (drop, r.stderr)


if __name__ == "__main__":
    unittest.main(verbosity=2)
