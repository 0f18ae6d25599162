#!/usr/bin/env python3
"""Renders Mitsuba 3 XML scenes in wavepath and in Mitsuba 3 from the same file and reports, per
scene, the image-mean ratio (wavepath / Mitsuba, per channel), relMSE of wavepath's mean image
against Mitsuba's, and block-mean z-scores: each BLOCKxBLOCK block's mean over `--runs`
independent wavepath renders against Mitsuba's, divided by its standard error across the runs
(Mitsuba's reference, at `--ref-spp`, is taken as exact: give it many more samples; standard
errors are floored at 0.1% of the reference block).

Setup:  python3 -m venv venv && venv/bin/pip install mitsuba numpy; cargo build --release
Usage:  venv/bin/python profiling/compare_xml.py SCENE.xml [...] [--spp 64] [--runs 8]
            [--ref-spp 1024] [--block 32] [--variant scalar_rgb]
Agreement as issue-style bounds: |z| <= 5 on every block and the image means within 3 standard
errors; the script prints both and says which blocks fail.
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
    p.add_argument("--ref-spp", type=int, default=1024)
    p.add_argument("--block", type=int, default=32)
    p.add_argument("--variant", default="scalar_rgb")
    a = p.parse_args()
    mi.set_variant(a.variant)
    print(f"mitsuba {mi.__version__} ({a.variant}), reference {a.ref_spp} spp; wavepath {a.runs} x {a.spp} spp")
    print("scene | mean ratio r g b | mean z r g b | relMSE | blocks | max |z| | blocks |z| > 5")
    with tempfile.TemporaryDirectory() as tmp:
        for scene in a.scenes:
            t0 = time.time()
            ref = np.array(mi.render(mi.load_file(scene), spp=a.ref_spp), dtype=np.float64)[..., :3]
            t_ref = time.time() - t0
            runs = []
            for k in range(a.runs):
                out = os.path.join(tmp, f"run{k}.exr")
                subprocess.run([str(BIN), "render", scene, "--spp", str(a.spp), "--seed", str(k + 1),
                                "--quiet", "-o", out], check=True, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
                runs.append(read_exr(out)[..., :3])
            runs = np.stack(runs)
            if runs.shape[1:] != ref.shape:
                sys.exit(f"{scene}: wavepath {runs.shape[1:]} vs Mitsuba {ref.shape}")
            mean = runs.mean(axis=0)
            means = runs.reshape(a.runs, -1, 3).mean(axis=1)
            ratio = means.mean(axis=0) / ref.reshape(-1, 3).mean(axis=0)
            mean_se = means.std(axis=0, ddof=1) / np.sqrt(a.runs)
            mean_z = (means.mean(axis=0) - ref.reshape(-1, 3).mean(axis=0)) / np.maximum(mean_se, 1e-12)
            relmse = float(np.mean((mean - ref) ** 2 / (ref ** 2 + 1e-2)))
            b = min(a.block, ref.shape[0], ref.shape[1])
            bm = np.stack([block_means(r, b) for r in runs])
            se = bm.std(axis=0, ddof=1) / np.sqrt(a.runs)
            # Blocks whose pixels barely vary across runs (only a constant background) would
            # turn float-level differences into huge z: the standard error is floored at 0.1% of
            # the reference block (the precision any comparison here can claim).
            refb = block_means(ref, b)
            z = (bm.mean(axis=0) - refb) / np.maximum(se, 1e-3 * np.abs(refb) + 1e-9)
            bad = np.argwhere(np.abs(z).max(axis=2) > 5)
            name = pathlib.Path(scene).name
            print(f"{name} | {ratio[0]:.4f} {ratio[1]:.4f} {ratio[2]:.4f} | {mean_z[0]:+.1f} {mean_z[1]:+.1f} {mean_z[2]:+.1f} "
                  f"| {relmse:.3e} | {z.shape[0]}x{z.shape[1]} of {b}px | {np.abs(z).max():.1f} | {len(bad)}"
                  + (f" (rows, cols: {bad[:6].tolist()})" if len(bad) else "")
                  + f"   [Mitsuba {t_ref:.1f} s]")


if __name__ == "__main__":
    main()
