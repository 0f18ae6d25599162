#!/usr/bin/env python3
"""Whether the environment reaches Mitsuba unchanged: renders a scene with every metallic_roughness
material made diffuse (same albedo; Mitsuba's principled BSDF only approximates it) in Mitsuba,
through compare_mitsuba.py's translation (`wavepath env-map` for the sky), and twice in wavepath
(seeds 1 and 2), and prints the image means, relMSE wavepath-Mitsuba and relMSE between the two
wavepath seeds (the noise floor). Run from the repository root after `cargo build --release`.

Usage: profiling/check_env_translation.py [scenes/sun-sky.toml] [--spp 2048] [--resolution 128]
"""
import argparse, pathlib, subprocess, sys, tempfile

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import compare_mitsuba as cm  # noqa: E402

p = argparse.ArgumentParser()
p.add_argument("scene", nargs="?", default="scenes/sun-sky.toml")
p.add_argument("--spp", type=int, default=2048)
p.add_argument("--resolution", type=int, default=128)
a = p.parse_args()
import drjit as dr  # noqa: E402
import mitsuba as mi  # noqa: E402

mi.set_variant("llvm_ad_rgb")
dr.set_thread_count(2)
src = pathlib.Path(a.scene)
lines, in_mr = [], False
for line in src.read_text().split("\n"):
    if line.strip() == 'type = "metallic_roughness"':
        line, in_mr = 'type = "diffuse"', True
    elif line.startswith("[") or not line.strip():
        in_mr = False
    elif in_mr and line.split("=")[0].strip() in ("roughness", "metalness"):
        continue
    lines.append(line)
text = "\n".join(lines)
diffuse = src.parent / f".{src.stem}-diffuse.toml"  # beside the original: its files are relative
try:
    diffuse.write_text(text)
    with tempfile.TemporaryDirectory() as t:
        t = pathlib.Path(t)
        res = [a.resolution, a.resolution]
        d, why = cm.translate(diffuse, res, t)
        if d is None:
            sys.exit(f"{src}: {why}")
        d["integrator"] = {"type": "path", "max_depth": 8, "rr_depth": 5}
        m = np.array(mi.render(mi.load_dict(d), spp=a.spp, seed=3))
        w = []
        for seed in (1, 2):
            subprocess.run([str(cm.ROOT / "target/release/wavepath"), "render", str(diffuse), "--quiet", "--resolution",
                            f"{a.resolution}x{a.resolution}", "--spp", str(a.spp), "--max-depth", "7", "--seed",
                            str(seed), "-o", str(t / f"w{seed}.exr")], check=True, capture_output=True)
            w.append(cm.read_exr(t / f"w{seed}.exr"))
        print(f"{src} (diffuse): mean wavepath {w[0].mean(axis=(0, 1))}, Mitsuba {m.mean(axis=(0, 1))}; "
              f"relMSE wavepath-Mitsuba {cm.rel_mse(w[0], m):.2e}, wavepath seed 1-2 {cm.rel_mse(w[0], w[1]):.2e}")
finally:
    diffuse.unlink(missing_ok=True)
