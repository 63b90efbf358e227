import numpy as np, struct, zlib, os, re
D = os.path.join(os.environ.get('CHECK_DIR', 'feature_check'), 'scenes')
os.makedirs(D, exist_ok=True)
SHARED = os.path.abspath(os.environ.get('LUMENFARM_SHARED', os.path.join(os.path.dirname(__file__), '..', '..', '..', 'shared', 'scenes')))
os.chdir(D)
base = open(os.path.join(SHARED, 'cornell-box', 'scene_mitsuba3.xml')).read()
base = base.replace('name="fov" value="45"', 'name="fov" value="28"').replace('value="1920"', 'value="128"').replace('value="1080"', 'value="96"')

def strip_shape(xml, sid):
    return re.sub(r'\s*<shape type="[a-z]+" id="%s">.*?</shape>' % sid, '', xml, flags=re.S)

tris = lambda F: [[f[0], f[i], f[i + 1]] for f in F for i in range(1, len(f) - 1)]
# ---------- geometry ----------
def uv_sphere(nu=12, nv=8):
    verts = [(0, 1, 0)]
    for j in range(1, nv):
        th = np.pi * j / nv
        for i in range(nu):
            ph = 2 * np.pi * i / nu
            verts.append((np.sin(th) * np.cos(ph), np.cos(th), -np.sin(th) * np.sin(ph)))
    verts.append((0, -1, 0))
    V = np.array(verts)
    faces = []
    ring = lambda j, i: 1 + (j - 1) * nu + (i % nu)
    for i in range(nu):  # top cap (CCW seen from outside)
        faces.append([0, ring(1, i), ring(1, i + 1)])
    for j in range(1, nv - 1):
        for i in range(nu):
            faces.append([ring(j, i), ring(j + 1, i), ring(j + 1, i + 1), ring(j, i + 1)])
    last = len(verts) - 1
    for i in range(nu):
        faces.append([ring(nv - 1, i), last, ring(nv - 1, i + 1)])
    return V, faces

def check_ccw(V, faces):
    for f in faces:
        a, b, c = V[f[0]], V[f[1]], V[f[2]]
        n = np.cross(b - a, c - a)
        assert np.dot(n, (a + b + c) / 3) > 0, f

def box24():
    # 6 faces, 4 verts each with normal and uv; quads CCW from outside
    P, N, UV, F = [], [], [], []
    for axis in range(3):
        for s in (-1, 1):
            n = np.zeros(3); n[axis] = s
            u = np.zeros(3); u[(axis + 1) % 3] = 1
            v = np.cross(n, u)
            base_i = len(P)
            for (a, b), uv in zip([(-1, -1), (1, -1), (1, 1), (-1, 1)], [(0, 0), (1, 0), (1, 1), (0, 1)]):
                P.append(n + a * u + b * v); N.append(n); UV.append(uv)
            F.append([base_i, base_i + 1, base_i + 2, base_i + 3])
    return np.array(P), np.array(N), np.array(UV), F

SPH_C, SPH_R = np.array([-0.33, 0.5, -0.29]), 0.5
V, Fs = uv_sphere()
check_ccw(V, Fs)
Vw = V * SPH_R + SPH_C   # world space, no transform

# ascii ply sphere, no normals, extra property + extra element, mixed tri/quad
with open('sphere_ascii.ply', 'w') as f:
    f.write('ply\nformat ascii 1.0\ncomment test\nelement vertex %d\nproperty float x\nproperty float y\nproperty float z\nproperty float quality\n' % len(Vw))
    f.write('element face %d\nproperty list uchar int vertex_indices\nend_header\n' % len(tris(Fs)))
    for p in Vw: f.write('%.7g %.7g %.7g 0.5\n' % tuple(p))
    for fc in tris(Fs): f.write('%d %s\n' % (len(fc), ' '.join(map(str, fc))))
    pass

P, N, UV, Fb = box24()
check_ccw(P, [[f[0], f[1], f[2]] for f in Fb])
# binary little-endian ply box (object space [-1,1]^3; ShortBox to_world applied in XML)
with open('box_le.ply', 'wb') as f:
    f.write(('ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\nproperty float y\nproperty float z\n'
             'property float nx\nproperty float ny\nproperty float nz\nproperty float u\nproperty float v\n'
             'element face %d\nproperty list uchar uint vertex_indices\nend_header\n' % (len(P), len(tris(Fb)))).encode())
    for p, n, t in zip(P, N, UV): f.write(struct.pack('<8f', *p, *n, *t))
    for fc in tris(Fb): f.write(struct.pack('<B3I', 3, *fc))

# light quad, big-endian, CCW from above (normal +y) -> flip_normals makes it emit down
LQ = np.array([[-0.24, 1.98, -0.22], [-0.24, 1.98, 0.16], [0.23, 1.98, 0.16], [0.23, 1.98, -0.22]])
n = np.cross(LQ[1] - LQ[0], LQ[2] - LQ[0]); assert n[1] > 0
with open('light_be.ply', 'wb') as f:
    f.write(b'ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n'
            b'element face 2\nproperty list uchar int vertex_indices\nend_header\n')
    for p in LQ: f.write(struct.pack('>3f', *p))
    f.write(struct.pack('>B3i', 3, 0, 1, 2)); f.write(struct.pack('>B3i', 3, 0, 2, 3))

# texture 8x8 quadrants, sRGB PNG RGB8
tex = np.zeros((8, 8, 3), np.uint8)
tex[:4, :4] = (230, 40, 40); tex[:4, 4:] = (40, 200, 60); tex[4:, :4] = (50, 70, 230); tex[4:, 4:] = (240, 240, 240)
def png(path, img):
    h, w, _ = img.shape
    raw = b''.join(b'\x00' + img[y].tobytes() for y in range(h))
    chunk = lambda t, d: struct.pack('>I', len(d)) + t + d + struct.pack('>I', zlib.crc32(t + d) & 0xffffffff)
    open(path, 'wb').write(b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', w, h, 8, 2, 0, 0, 0)) +
                           chunk(b'IDAT', zlib.compress(raw)) + chunk(b'IEND', b''))
png('quad.png', tex)

tex_bsdf = '''<bsdf type="twosided" id="TexBSDF"><bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="quad.png"/></texture></bsdf></bsdf>'''
SB_M = re.search(r'id="ShortBox">\s*<transform name="to_world">\s*<matrix value="([^"]+)"', base).group(1)

x = base
for s in ('TallBox', 'ShortBox', 'Light'): x = strip_shape(x, s)
x = x.replace('</scene>', tex_bsdf + '''
	<shape type="ply" id="Sphere"><string name="filename" value="sphere_ascii.ply"/><ref id="TallBoxBSDF"/></shape>
	<shape type="ply" id="PBox"><string name="filename" value="box_le.ply"/>
		<transform name="to_world"><matrix value="%s"/></transform><ref id="TexBSDF"/></shape>
	<shape type="ply" id="PLight"><string name="filename" value="light_be.ply"/><boolean name="flip_normals" value="true"/>
		<ref id="LightBSDF"/><emitter type="area"><rgb name="radiance" value="17, 12, 4"/></emitter></shape>
</scene>''' % SB_M)
open('s1_ply.xml', 'w').write(x)

# ---------- serialized ----------
def ser_shape(flags, name, P, N=None, UV=None, F=None, dbl=False):
    ft = 'd' if dbl else 'f'
    flags |= 0x2000 if dbl else 0x1000
    if N is not None: flags |= 1
    if UV is not None: flags |= 2
    d = struct.pack('<I', flags) + name.encode() + b'\0' + struct.pack('<QQ', len(P), len(F))
    d += struct.pack('<%d%s' % (P.size, ft), *P.ravel())
    if N is not None: d += struct.pack('<%d%s' % (N.size, ft), *N.ravel())
    if UV is not None: d += struct.pack('<%d%s' % (UV.size, ft), *UV.ravel())
    d += struct.pack('<%dI' % (3 * len(F)), *np.array(F).ravel())
    return struct.pack('<HH', 0x041C, 4) + zlib.compress(d)

# shape 0: decoy big triangle across the view
dec = np.array([[-1, 0.2, 0.9], [1, 0.2, 0.9], [0, 1.8, 0.9]], float)
shapes = [ser_shape(0, 'decoy', dec, F=[[0, 1, 2]])]
# shape 1: sphere, double precision, smooth analytic normals
Vs = uv_sphere(16, 10)[0]; Fs2 = uv_sphere(16, 10)[1]
shapes.append(ser_shape(0, 'sphere', Vs * SPH_R + SPH_C, N=Vs, F=tris(Fs2), dbl=True))
# shape 2: box with uvs, no normals, face-normals flag (0x0010), single precision, object space
shapes.append(ser_shape(0x0010, 'box', P, UV=UV, F=tris(Fb)))
# shape 3: light quad (normal down: CW from above)
LQd = LQ[[0, 3, 2, 1]]
shapes.append(ser_shape(0, 'light', LQd, F=[[0, 1, 2], [0, 2, 3]]))
blob, offs = b'', []
for s in shapes: offs.append(len(blob)); blob += s
blob += struct.pack('<%dQ' % len(offs), *offs) + struct.pack('<I', len(offs))
open('test.serialized', 'wb').write(blob)

x = base
for s in ('TallBox', 'ShortBox', 'Light'): x = strip_shape(x, s)
x = x.replace('</scene>', tex_bsdf + '''
	<shape type="serialized" id="SSphere"><string name="filename" value="test.serialized"/><integer name="shape_index" value="1"/><ref id="TallBoxBSDF"/></shape>
	<shape type="serialized" id="SBox"><string name="filename" value="test.serialized"/><integer name="shape_index" value="2"/>
		<transform name="to_world"><matrix value="%s"/></transform><ref id="TexBSDF"/></shape>
	<shape type="serialized" id="SLight"><string name="filename" value="test.serialized"/><integer name="shape_index" value="3"/>
		<ref id="LightBSDF"/><emitter type="area"><rgb name="radiance" value="17, 12, 4"/></emitter></shape>
</scene>''' % SB_M)
open('s2_serialized.xml', 'w').write(x)
print('ok')
