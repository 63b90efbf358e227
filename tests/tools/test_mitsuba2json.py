#!/usr/bin/env python3
"""Tests for tools/mitsuba2json.py. Plain Python (no pytest): exits non-zero on any failure.

Run: python3 tests/tools/test_mitsuba2json.py
"""

import json
import math
import os
import subprocess
import sys
import tempfile
import traceback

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
RESULTS = {"passed": 0, "failed": 0}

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


def test(fn):
    try:
        fn()
    except Exception:
        RESULTS["failed"] += 1
        print("FAIL %s" % fn.__name__)
        traceback.print_exc()
    else:
        RESULTS["passed"] += 1
        print("ok   %s" % fn.__name__)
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
    expect_error(scene_xml("", sensor=SENSOR.replace(
        '<float name="fov" value="45"/>',
        '<float name="fov" value="45"/><float name="near_clip" value="1"/>')),
        "near_clip", "<float")
    expect_error(scene_xml("", sensor=SENSOR.replace('<rfilter type="box"/>',
                                                     '<rfilter type="gaussian"/>')), "gaussian")
    expect_error(scene_xml("", sensor=SENSOR.replace('<rfilter type="box"/>', "")), "rfilter")
    expect_error(scene_xml("", sensor=SENSOR.replace("perspective", "thinlens")), "thinlens")
    expect_error(scene_xml("", sensor=""), "no <sensor>")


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
                           '</texture></bsdf></shape>'), "texture")
    expect_error(scene_xml('<shape type="ply"/>'), "unsupported shape type")
    expect_error(scene_xml('<shape type="rectangle"><emitter type="area"><spectrum '
                           'name="radiance" value="5"/></emitter></shape>'), "D65")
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
    assert mats["Glass"] == {"type": "dielectric", "int_ior": 1.5046, "ext_ior": 1.000277}
    assert mats["Water"] == {"type": "dielectric", "int_ior": 1.333, "ext_ior": 1}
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
                                   "specular_reflectance", "int_ior", "ext_ior"}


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
    assert mats["Glass"] == {"type": "dielectric", "int_ior": 1.5, "ext_ior": 1}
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
    expect_error(scene_xml(body.replace("true", "false")), "face_normals")
    expect_error(scene_xml(body.replace("tri.obj", "missing.obj")), "not found")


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
    # the smooth dielectric still has no transmittance/reflectance keys
    expect_error(scene_xml('<bsdf type="dielectric" id="G"><rgb name="specular_transmittance" '
                           'value="0"/></bsdf>'), "specular_transmittance other than 1")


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


@test
def masks_are_errors():
    text = scene_xml('<bsdf type="mask" id="Leaves"><float name="opacity" value="0.5"/>'
                     '<bsdf type="diffuse"/></bsdf>')
    expect_error(text, '<bsdf type="mask" id="Leaves">', ":%d:" % line_of(text, "mask"),
                 "alpha masks")
    expect_error(scene_xml('<bsdf type="twosided" id="T"><bsdf type="mask"><bsdf '
                           'type="diffuse"/></bsdf></bsdf>'), "alpha masks")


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
    expect_error(scene_xml(body.replace("sky.exr", "sky.png")), "OpenEXR")
    expect_error(scene_xml(body + body), "more than one envmap")
    # Mitsuba 0.x's envmap is a different lookup
    text = scene_xml(body.replace("to_world", "toWorld"), version="0.5.0",
                     sensor=SENSOR.replace("to_world", "toWorld"))
    expect_error(text, "0.x envmap", ":%d:" % line_of(text, "envmap"))


# ------------------------------------------------------------------------------ options

@test
def allow_box_filter_option():
    text = scene_xml("", sensor=SENSOR.replace('<rfilter type="box"/>',
                                               '<rfilter type="tent"><float name="radius" '
                                               'value="1"/></rfilter>'))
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
        assert json.load(f)["camera"]["width"] == 160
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
def all_errors_option():
    body = ('<bsdf type="mask" id="M"><bsdf type="diffuse"/></bsdf>\n'
            '<shape type="ply"/>\n'
            '<shape type="obj"><string name="filename" value="x.obj"/>'
            '<bsdf type="roughplastic"><texture type="bitmap" name="diffuse_reflectance"/>'
            '</bsdf></shape>\n')
    text = scene_xml(body, sensor=SENSOR.replace('"box"', '"tent"'))
    msg = expect_error(text, all_errors=True)
    lines = msg.splitlines()
    assert len(lines) == 6 and lines[-1].endswith("5 error(s)"), msg
    for needle in ("tent", "alpha masks", "unsupported shape type", "face_normals", "texture"):
        assert needle in msg, (needle, msg)
    # without it only the first
    assert "\n" not in expect_error(text)


def main():
    total = RESULTS["passed"] + RESULTS["failed"]
    print("%d passed, %d failed" % (RESULTS["passed"], RESULTS["failed"]))
    return 0 if RESULTS["failed"] == 0 and total > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
