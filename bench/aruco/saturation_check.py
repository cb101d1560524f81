#!/usr/bin/env python3
"""Why bench/aruco's unblurred corner error stays near 0.05 px: a controlled check.

Makes 15 frames per variant with bench/aruco/make_dataset.py's own functions (marker of 40-160 px,
5X5_1000, no blur) in /tmp/aruco_saturation_check/, runs `touchdown detect --json` on them and prints
the median corner error against the exact corners per variant:
  plain        plain light background, no gradient, no noise          (the "clean" frames)
  bg           the cluttered background of the scenes
  tilt40       tilted 40 degrees
  noise3       noise sigma 3 grey levels
  rampnoclip   a multiplicative illumination ramp that never saturates
  offpos/offneg  +-20 grey levels: the marker's white (255) or black (0) clips at the 8-bit range
  scale1.3     x1.3: the white clips
  grad         the scenes' gradient (x(1 +- 0.45) ramp, +-25 offset, then clipped to 0..255)
  all0         the scenes' background and gradient, noise sigma 0.3
Rerun:  .peers-venv/bin/python bench/aruco/saturation_check.py target/release/touchdown
Needs the peers venv (cv2, numpy). Results are in bench/RESULTS.md (ArUco targets section).
"""
import json, math, os, subprocess, sys
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy as np, cv2
import make_dataset as md
from common import DICTS, H, W
rng = np.random.default_rng(7)
d = cv2.aruco.getPredefinedDictionary(DICTS['5x5_1000'])
out = '/tmp/aruco_saturation_check'
os.makedirs(out, exist_ok=True)
variants = {'offpos': dict(bg=False, grad='off+20', noise=0, tilt=0), 'offneg': dict(bg=False, grad='off-20', noise=0, tilt=0), 'rampnoclip': dict(bg=False, grad='ramp', noise=0, tilt=0), 'scale1.3': dict(bg=False, grad='scale1.3', noise=0, tilt=0), 'plain': dict(bg=False, grad=False, noise=0, tilt=0), 'grad': dict(bg=False, grad=True, noise=0, tilt=0),
            'bg': dict(bg=True, grad=False, noise=0, tilt=0), 'tilt40': dict(bg=False, grad=False, noise=0, tilt=40),
            'noise3': dict(bg=False, grad=False, noise=3, tilt=0), 'all0': dict(bg=True, grad=True, noise=0.3, tilt=0)}
truth = {}
for name, v in variants.items():
    for i in range(15):
        img = md.background(rng) if v['bg'] else np.full((H, W), float(rng.uniform(150, 230)), np.float32)
        quad = None
        while quad is None:
            quad = md.marker_quad(rng, md.log_uniform(rng, 40, 160), math.radians(v['tilt']))
        mid = int(rng.integers(0, 1000))
        md.composite_marker(img, d, 5, mid, quad)
        g = v['grad']
        if isinstance(g, str):
            if g.startswith('off'): img = img + float(g[3:])
            elif g == 'ramp':
                yy, xx = np.mgrid[0:H, 0:W].astype(np.float32); img = img * (0.8 + 0.15 * (xx / W - 0.5))
            elif g.startswith('scale'): img = img * float(g[5:])
            g = False
        o = md.finish(rng, img, 0.0, v['noise'], gradient=g)
        fn = f'{out}/{name}_{i:02d}.png'; cv2.imwrite(fn, o); truth[fn] = (mid, quad)
exe = sys.argv[1]
res = subprocess.run([exe, 'detect', '--json', '--dict', '5x5_1000'] + list(truth), capture_output=True, text=True).stdout
errs = {}
for l in res.splitlines():
    r = json.loads(l); mid, q = truth[r['image']]
    for m in r['markers']:
        if m['id'] == mid:
            errs.setdefault(os.path.basename(r['image']).split('_')[0], []).extend(np.linalg.norm(np.array(m['corners']) - q, axis=1).tolist())
for k, e in errs.items(): print(k, len(e), 'median %.4f' % np.median(e))
