"""compare.py A.exr B.exr [GX GY]: per-region (A-B)/B per channel, SE from the per-pixel
difference image (std(A-B)/sqrt(n)), z; plus the whole image."""
import sys, numpy as np, mitsuba as mi
mi.set_variant('scalar_rgb')
A = np.array(mi.Bitmap(sys.argv[1]))[..., :3].astype(np.float64)
B = np.array(mi.Bitmap(sys.argv[2]))[..., :3].astype(np.float64)
gx, gy = (int(sys.argv[3]), int(sys.argv[4])) if len(sys.argv) > 4 else (4, 4)
H, W, _ = A.shape
rows = []
worst = (0, None); zmax = (0, None); skipped = 0
for j in range(gy):
    for i in range(gx):
        a = A[j*H//gy:(j+1)*H//gy, i*W//gx:(i+1)*W//gx].reshape(-1, 3)
        b = B[j*H//gy:(j+1)*H//gy, i*W//gx:(i+1)*W//gx].reshape(-1, 3)
        d = a - b; n = len(d)
        mb = b.mean(0); md = d.mean(0); se = d.std(0, ddof=1) / np.sqrt(n)
        for c in range(3):
            if mb[c] < 1e-4 * B.mean():   # black cell (clipped/empty): compare absolute
                if abs(md[c]) > 3 * se[c] + 1e-6: print('  nonzero in black cell r%dc%d ch%d: A %.3g B %.3g' % (j, i, c, a.mean(0)[c], mb[c]))
                skipped += 1; continue
            rel, rse = md[c] / mb[c], se[c] / mb[c]; z = rel / rse if rse > 0 else 0
            tag = 'r%dc%d %s' % (j, i, 'rgb'[c])
            if abs(rel) > abs(worst[0]): worst = (rel, tag, rse)
            if abs(z) > abs(zmax[0]): zmax = (z, tag, rel)
            fail = abs(rel) > 0.02 and abs(z) > 3
            if fail or (gx <= 4 and abs(z) > 3): print('  %s rel %+.4f se %.4f z %+.1f%s' % (tag, rel, rse, z, '  FAIL' if fail else ''))
d = (A - B).reshape(-1, 3); mb = B.reshape(-1, 3).mean(0)
g = d.mean(0) / mb; gse = d.std(0, ddof=1) / np.sqrt(len(d)) / mb
print('%s grid %dx%d: worst rel %+.4f (%s, se %.4f); max|z| %.1f (%s, rel %+.4f); black channel-cells %d' % (sys.argv[1], gx, gy, worst[0], worst[1], worst[2], abs(zmax[0]), zmax[1], zmax[2], skipped))
print('  image (A-B)/B r g b: %s  se %s' % (' '.join('%+.4f' % x for x in g), ' '.join('%.4f' % x for x in gse)))
