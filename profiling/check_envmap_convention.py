#!/usr/bin/env python3
"""Which grid Mitsuba 3's envmap uses: evaluates `envmap.eval` of a random 16x9 map at a few
directions and compares it with bilinear lookups under each candidate placement (columns at c / W
or (c + 0.5) / W; rows at r / (H - 1) or (r + 0.5) / H) and direction convention. Prints the worst
relative difference per candidate; `wavepath env-map` uses the one that is 0.

Setup as for compare_mitsuba.py (scalar_rgb needs no LLVM). Usage: profiling/check_envmap_convention.py
"""
import numpy as np
import drjit as dr
import mitsuba as mi

mi.set_variant("scalar_rgb")
W, H = 16, 9
img = np.random.default_rng(1).uniform(0.5, 2.0, (H, W, 3)).astype(np.float32)
em = mi.load_dict({"type": "envmap", "bitmap": mi.Bitmap(img)})


def lookup(u, v, cu, rows):
    x = u * W - cu
    y = v * (H - 1) if rows == "poles" else v * H - 0.5
    y = min(max(y, 0), H - 1 - 1e-6)
    c0, r0 = int(np.floor(x)), min(int(np.floor(y)), H - 2)
    fx, fy = x - c0, y - r0
    c1, c0 = (c0 + 1) % W, c0 % W
    return ((1 - fx) * (1 - fy) * img[r0, c0] + fx * (1 - fy) * img[r0, c1]
            + (1 - fx) * fy * img[r0 + 1, c0] + fx * fy * img[r0 + 1, c1])


DIRS = {
    "(s sin phi, cos, -s cos phi)": lambda s, c, p: (s * np.sin(p), c, -s * np.cos(p)),
    "(s sin phi, cos, s cos phi)": lambda s, c, p: (s * np.sin(p), c, s * np.cos(p)),
}
points = [(0.1, 0.3), (0.53, 0.5), (0.97, 0.8), (0.26, 0.07), (0.0, 0.5), (0.5, 0.9), (0.77, 0.41)]
for dname, dfun in DIRS.items():
    for cu, cname in [(0.0, "c / W"), (0.5, "(c + 0.5) / W")]:
        for rows, rname in [("poles", "r / (H - 1)"), ("centres", "(r + 0.5) / H")]:
            worst = 0.0
            for u, v in points:
                th, ph = np.pi * v, 2 * np.pi * u
                si = dr.zeros(mi.SurfaceInteraction3f)
                si.wi = -mi.Vector3f(*dfun(np.sin(th), np.cos(th), ph))
                got = np.array(em.eval(si))
                worst = max(worst, float(np.abs(got / lookup(u, v, cu, rows) - 1).max()))
            print(f"direction {dname}, column at u = {cname}, row at v = {rname}: worst relative difference {worst:.5f}")
