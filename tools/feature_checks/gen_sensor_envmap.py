import numpy as np, struct, os, re
D = os.path.join(os.environ.get('CHECK_DIR', 'feature_check'), 'scenes')
os.makedirs(D, exist_ok=True); SHARED = os.path.abspath(os.environ.get('LUMENFARM_SHARED', os.path.join(os.path.dirname(__file__), '..', '..', '..', 'shared', 'scenes')))
os.chdir(D)
base = open(os.path.join(SHARED, 'cornell-box', 'scene_mitsuba3.xml')).read()
base = base.replace('value="1920"', 'value="128"').replace('value="1080"', 'value="96"')
# s3a: focal_length + near/far clip
a = base.replace('<float name="fov" value="45" />',
    '<string name="focal_length" value="80mm" />\n\t\t<float name="near_clip" value="6.3" />\n\t\t<float name="far_clip" value="7.9" />')
assert a != base
open('s3a_clip.xml', 'w').write(a)
# s3a variant: focal_length only (no clip), to separate the two
b = base.replace('<float name="fov" value="45" />', '<string name="focal_length" value="80mm" />')
open('s3c_focal.xml', 'w').write(b)

# RGBE envmap 64x32, new-style RLE, smooth pattern + bright sun blob
W, H = 64, 32
u = (np.arange(W) + 0.5) / W; v = (np.arange(H) + 0.5) / H
U, V = np.meshgrid(u, v)
img = np.zeros((H, W, 3))
img[..., 0] = 0.2 + 0.8 * (0.5 + 0.5 * np.cos(2 * np.pi * U))
img[..., 1] = 0.2 + 0.8 * (1 - V)
img[..., 2] = 0.2 + 0.8 * (0.5 + 0.5 * np.sin(2 * np.pi * U))
sun = np.exp(-(((U - 0.3) / 0.04) ** 2 + ((V - 0.25) / 0.06) ** 2))
img += 30 * sun[..., None] * np.array([1.0, 0.9, 0.7])
def to_rgbe(c):
    m = c.max(-1)
    e = np.where(m > 1e-32, np.floor(np.log2(np.maximum(m, 1e-32))) + 1, 0)
    sc = np.where(m > 1e-32, 256.0 / 2.0 ** e, 0)
    out = np.zeros(c.shape[:-1] + (4,), np.uint8)
    out[..., :3] = np.clip(np.floor(c * sc[..., None]), 0, 255)
    out[..., 3] = np.where(m > 1e-32, e + 128, 0)
    return out
rgbe = to_rgbe(img)
def rle_channel(data):
    out = bytearray(); i = 0; n = len(data)
    while i < n:
        # run?
        j = i
        while j < n and j - i < 127 and data[j] == data[i]: j += 1
        if j - i >= 3:
            out += bytes([128 + j - i, data[i]]); i = j; continue
        k = i
        while k < n and k - i < 128:
            if k + 2 < n and data[k] == data[k + 1] == data[k + 2]: break
            k += 1
        out += bytes([k - i]) + bytes(data[i:k]); i = k
    return bytes(out)
with open('env.hdr', 'wb') as f:
    f.write(b'#?RADIANCE\nFORMAT=32-bit_rle_rgbe\nEXPOSURE=1.0\n\n-Y %d +X %d\n' % (H, W))
    for y in range(H):
        f.write(bytes([2, 2, W >> 8, W & 255]))
        for ch in range(4): f.write(rle_channel(rgbe[y, :, ch].tobytes()))
# decoded reference (for a sanity check against mitsuba's reader)
dec = np.where(rgbe[..., 3:4] > 0, rgbe[..., :3].astype(float) * 2.0 ** (rgbe[..., 3:4].astype(float) - 136), 0)
np.save('env_decoded.npy', dec)

env_scene = '''<scene version="3.0.0">
	<default name="spp" value="256"/>
	<integrator type="path"><integer name="max_depth" value="8"/></integrator>
	<sensor type="perspective">
		<float name="fov" value="60"/>
		<transform name="to_world"><lookat origin="0, 1.2, 4" target="0, 0.5, 0" up="0, 1, 0"/></transform>
		<sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
		<film type="hdrfilm"><integer name="width" value="128"/><integer name="height" value="96"/><rfilter type="box"/></film>
	</sensor>
	<emitter type="envmap"><string name="filename" value="env.hdr"/><float name="scale" value="1.5"/>
		<transform name="to_world"><rotate y="1" angle="40"/></transform></emitter>
	<bsdf type="diffuse" id="Grey"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf>
	<bsdf type="diffuse" id="Warm"><rgb name="reflectance" value="0.8, 0.6, 0.3"/></bsdf>
	<shape type="rectangle"><transform name="to_world"><rotate x="1" angle="-90"/><scale value="3"/></transform><ref id="Grey"/></shape>
	<shape type="sphere"><point name="center" value="-0.6, 0.5, 0"/><float name="radius" value="0.5"/><ref id="Warm"/></shape>
	<shape type="cube"><transform name="to_world"><scale value="0.35"/><rotate y="1" angle="30"/><translate x="0.7" y="0.35" z="0.3"/></transform><ref id="Grey"/></shape>
</scene>
'''
open('s3b_hdr.xml', 'w').write(env_scene)
print('ok')
