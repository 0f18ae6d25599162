#!/usr/bin/env python3
"""Renders Mitsuba 3 XML scenes in wavepath and in Mitsuba 3 from the same file and reports, per
scene, the image-mean ratio (wavepath / Mitsuba, per channel), relMSE of wavepath's mean image
against Mitsuba's, and z-scores of the image mean and of every BLOCKxBLOCK block mean: the
difference of the two renderers' means over `--runs` (wavepath) and `--ref-runs` (Mitsuba)
independent renders, divided by the standard error of that difference (both renderers' run-to-run
spread; floored at 0.1% of Mitsuba's block, the precision any comparison here can claim).

Setup:  python3 -m venv venv && venv/bin/pip install mitsuba numpy; cargo build --release
Usage:  venv/bin/python profiling/compare_xml.py SCENE.xml [...] [--spp 64] [--runs 8]
            [--ref-spp 256] [--ref-runs 4] [--block 32] [--variant scalar_rgb]
            [--define resx=320 --define resy=180 ...] [--save DIR]
`--define NAME=VALUE` sets the file's `<default name="NAME">` in Mitsuba (ignored for files that
do not declare it); wavepath renders at the resolution Mitsuba's film then has (`--resolution`).
The llvm variants need LLVM 19 (Debian: `apt install libllvm19`, then
`DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so`).
Agreement as the issue's bounds: the image means within 3 standard errors and no block beyond 5;
the script prints both and says which blocks fail.
"""
import argparse, os, pathlib, subprocess, sys, tempfile, time

import mitsuba as mi
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
BIN = ROOT / "target" / "release" / "wavepath"


def read_exr(path):
    return np.array(mi.Bitmap(str(path)).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32), dtype=np.float64)


def block_means(img, b):
    h, w, _ = img.shape
    hb, wb = h // b, w // b
    return img[: hb * b, : wb * b].reshape(hb, b, wb, b, 3).mean(axis=(1, 3))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenes", nargs="+")
    p.add_argument("--spp", type=int, default=64)
    p.add_argument("--runs", type=int, default=8)
    p.add_argument("--ref-spp", type=int, default=256)
    p.add_argument("--ref-runs", type=int, default=4)
    p.add_argument("--define", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--save", metavar="DIR", help="write both mean images there (EXR)")
    p.add_argument("--block", type=int, default=32)
    p.add_argument("--variant", default="scalar_rgb")
    a = p.parse_args()
    mi.set_variant(a.variant)
    print(f"mitsuba {mi.__version__} ({a.variant}) {a.ref_runs} x {a.ref_spp} spp; wavepath {a.runs} x {a.spp} spp")
    print("scene | resolution | mean ratio r g b | mean z r g b | relMSE | blocks | max |z| | blocks |z| > 5")
    defines = dict(d.split("=", 1) for d in a.define)
    with tempfile.TemporaryDirectory() as tmp:
        for scene in a.scenes:
            # Mitsuba refuses defaults a file (with its includes) does not declare: drop those.
            params = dict(defines)
            while True:
                try:
                    mscene = mi.load_file(scene, **params)
                    break
                except RuntimeError as e:
                    unused = [k for k in params if f"${k}=" in str(e)]
                    if not unused:
                        raise
                    for k in unused:
                        del params[k]
            w, h = mscene.sensors()[0].film().size()
            t0 = time.time()
            refs = np.stack([np.array(mi.render(mscene, spp=a.ref_spp, seed=1000 + k), dtype=np.float64)[..., :3]
                             for k in range(a.ref_runs)])
            t_ref = time.time() - t0
            t0 = time.time()
            runs = []
            for k in range(a.runs):
                out = os.path.join(tmp, f"run{k}.exr")
                subprocess.run([str(BIN), "render", scene, "--spp", str(a.spp), "--seed", str(k + 1),
                                "--resolution", f"{w}x{h}", "--quiet", "-o", out], check=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                runs.append(read_exr(out)[..., :3])
            t_wp = time.time() - t0
            runs = np.stack(runs)
            if runs.shape[1:] != refs.shape[1:]:
                sys.exit(f"{scene}: wavepath {runs.shape[1:]} vs Mitsuba {refs.shape[1:]}")
            mean, ref = runs.mean(axis=0), refs.mean(axis=0)

            def mean_and_se(x, f):
                v = np.stack([f(r) for r in x])
                return v.mean(axis=0), v.std(axis=0, ddof=1) / np.sqrt(len(x))

            image_mean = lambda r: r.reshape(-1, 3).mean(axis=0)
            (m_wp, se_wp), (m_mi, se_mi) = mean_and_se(runs, image_mean), mean_and_se(refs, image_mean)
            ratio = m_wp / m_mi
            mean_z = (m_wp - m_mi) / np.maximum(np.hypot(se_wp, se_mi), 1e-3 * np.abs(m_mi) + 1e-12)
            relmse = float(np.mean((mean - ref) ** 2 / (ref ** 2 + 1e-2)))
            b = min(a.block, h, w)
            (b_wp, bse_wp), (b_mi, bse_mi) = mean_and_se(runs, lambda r: block_means(r, b)), \
                mean_and_se(refs, lambda r: block_means(r, b))
            z = (b_wp - b_mi) / np.maximum(np.hypot(bse_wp, bse_mi), 1e-3 * np.abs(b_mi) + 1e-9)
            bad = np.argwhere(np.abs(z).max(axis=2) > 5)
            name = pathlib.Path(scene).parent.name + "/" + pathlib.Path(scene).name
            print(f"{name} | {w}x{h} | {ratio[0]:.4f} {ratio[1]:.4f} {ratio[2]:.4f} | "
                  f"{mean_z[0]:+.1f} {mean_z[1]:+.1f} {mean_z[2]:+.1f} "
                  f"| {relmse:.3e} | {z.shape[0]}x{z.shape[1]} of {b}px | {np.abs(z).max():.1f} | {len(bad)}"
                  + (f" (rows, cols: {bad[:6].tolist()})" if len(bad) else "")
                  + f"   [Mitsuba {t_ref:.1f} s, wavepath {t_wp:.1f} s]", flush=True)
            if a.save:
                stem = os.path.join(a.save, pathlib.Path(scene).parent.name + "-" + pathlib.Path(scene).stem)
                mi.util.write_bitmap(stem + "-wavepath.exr", mean.astype(np.float32), write_async=False)
                mi.util.write_bitmap(stem + "-mitsuba.exr", ref.astype(np.float32), write_async=False)


if __name__ == "__main__":
    main()
