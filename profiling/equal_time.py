#!/usr/bin/env python3
"""Error at equal time, per sampler, wavepath against Mitsuba 3, in one run on one machine.

For each scene, each renderer renders its own converged reference (independent numbers,
--ref-spp), then every (renderer, sampler, spp) over --seeds seeds (per spp, both renderers'
samplers interleaved within each seed, so the machine's drift hits both alike). Per point: the render time, the fastest of the seeds' (wavepath:
its summary's wall time of the render, without process start and scene load; Mitsuba: the warm
`mi.render` call, after a warm-up render that compiles the kernels), relMSE (mean over
pixels and channels of (x - ref)^2 / (ref^2 + 0.01)), FLIP (`wavepath diff`) and MSE against
the renderer's own reference, each the mean over seeds. (relMSE weighs dark pixels most: where
rare bright paths (a sun) dominate the noise, its mean over few seeds jumps with single fireflies;
FLIP and MSE are steadier there.) Efficiency = relMSE x seconds: lower is
better; equal efficiency means equal error at equal time. The summary gives each sampler's best
efficiency, wavepath's best over Mitsuba's best, and splits that ratio into time per sample and
relMSE per sample at the spp where wavepath is most efficient. Own references measure variance
only; the relMSE between the two references is printed to show whether the scene descriptions
agree (the TOML translation approximates metallic_roughness by Mitsuba's principled BSDF).

Setup:  python3 -m venv venv && venv/bin/pip install mitsuba numpy matplotlib; cargo build --release
        # the llvm variants also need LLVM 19 (Debian: apt install libllvm19, then
        # export DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so)
Usage:  venv/bin/python profiling/equal_time.py [scenes/*.toml ...] [--resolution 256x256]
            [--spp 4,8,16,32,64] [--seeds 3] [--ref-spp 4096] [--threads 2] [--max-depth 7]
            [--variant llvm_ad_rgb] [--wavepath-samplers independent,padded-sobol,sobol]
            [--mitsuba-samplers independent,multijitter] [--plot DIR] [--json FILE]
Scenes go through compare_mitsuba.py's translation (an [environment] through `wavepath env-map`).
"""
import argparse, json, pathlib, re, subprocess, sys, tempfile, time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from compare_mitsuba import read_exr, rel_mse, translate  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
BIN = ROOT / "target" / "release" / "wavepath"


def wavepath_render(scene, a, spp, seed, sampler, out):
    cmd = [str(BIN), "render", str(scene), "--quiet", "--spp", str(spp), "--seed", str(seed),
           "--sampler", sampler, "--threads", str(a.threads), "-o", str(out)]
    cmd += ["--resolution", a.resolution, "--max-depth", str(a.max_depth)]
    text = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return float(re.search(r"([0-9.]+)s wall", text).group(1))


def flip(image, reference):
    text = subprocess.run([str(BIN), "diff", str(image), str(reference)], check=True, capture_output=True,
                          text=True).stdout
    return float(re.search(r"flip ([0-9.]+)", text).group(1))


def mitsuba_scene(path, a, res, tmp, sampler, spp):
    import mitsuba as mi
    d, _ = translate(path, res, tmp)
    if d is None:
        return None
    d["sensor"]["sampler"] = {"type": sampler, "sample_count": spp}
    d["integrator"] = {"type": "path", "max_depth": a.max_depth + 1, "rr_depth": 5}
    return mi.load_dict(d)


def mitsuba_render(scene, seed):
    import drjit as dr
    import mitsuba as mi
    t = time.perf_counter()
    img = mi.render(scene, seed=seed)
    dr.eval(img)
    dr.sync_thread()
    return time.perf_counter() - t, np.array(img, dtype=np.float32)


def write_exr(path, img):
    import mitsuba as mi
    mi.Bitmap(img, mi.Bitmap.PixelFormat.RGB).write(str(path))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenes", nargs="*")
    p.add_argument("--resolution", default="256x256")
    p.add_argument("--spp", default="4,8,16,32,64")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--ref-spp", type=int, default=4096)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--max-depth", type=int, default=7)
    p.add_argument("--variant", default="llvm_ad_rgb")
    p.add_argument("--wavepath-samplers", default="independent,padded-sobol,sobol")
    p.add_argument("--mitsuba-samplers", default="independent,multijitter")
    p.add_argument("--plot", metavar="DIR", help="one relMSE-against-time plot per scene (SVG)")
    p.add_argument("--json", metavar="FILE")
    a = p.parse_args()
    import drjit as dr
    import mitsuba as mi
    mi.set_variant(a.variant)
    if a.variant.startswith("llvm"):
        dr.set_thread_count(a.threads)
    res = [int(x) for x in a.resolution.lower().split("x")]
    spps = [int(s) for s in a.spp.split(",")]
    scenes = [pathlib.Path(s) for s in a.scenes] or sorted((ROOT / "scenes").glob("*.toml"))
    subprocess.run(["cargo", "build", "--release"], cwd=ROOT, check=True, capture_output=True)
    print(f"mitsuba {mi.__version__} ({a.variant}), {a.threads} threads; {a.resolution}, depth {a.max_depth} "
          f"(Mitsuba {a.max_depth + 1}); references {a.ref_spp} spp; {a.seeds} seeds per point")
    results = []
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = pathlib.Path(tmpd)
        for path in scenes:
            rows = []
            wp_ref = tmp / "wp_ref.exr"
            wavepath_render(path, a, a.ref_spp, 1000, "independent", wp_ref)
            ref_w = read_exr(wp_ref)
            samplers = a.wavepath_samplers.split(",")
            ref_gap = None
            # Mitsuba traces a pass's samples as one wavefront: the reference is the mean of passes.
            per_pass = min(a.ref_spp, 256)
            base = mitsuba_scene(path, a, res, tmp, "independent", per_pass)
            m_samplers = a.mitsuba_samplers.split(",") if base is not None else []
            if base is None:
                print(f"{path.name}: Mitsuba skipped (not translated)")
            else:
                passes = max(1, a.ref_spp // per_pass)
                ref_m = sum(mitsuba_render(base, 1000 + k)[1] for k in range(passes)) / passes
                m_ref = tmp / "m_ref.exr"
                write_exr(m_ref, ref_m)
                ref_gap = rel_mse(ref_w, ref_m)
                del base
            for spp in spps:
                # Both renderers and every sampler interleaved within each seed, so that drift of
                # the machine hits all alike.
                m_scenes = {}
                for sampler in m_samplers:
                    m_scenes[sampler] = mitsuba_scene(path, a, res, tmp, sampler, spp)
                    mitsuba_render(m_scenes[sampler], 999)  # warm-up: kernel compilation
                keys = [("wavepath", k) for k in samplers] + [("mitsuba", k) for k in m_samplers]
                t, e, f, m = ({k: [] for k in keys} for _ in range(4))
                for seed in range(a.seeds):
                    for sampler in samplers:
                        k = ("wavepath", sampler)
                        out = tmp / "wp.exr"
                        t[k].append(wavepath_render(path, a, spp, seed + 1, sampler, out))
                        img = read_exr(out)
                        e[k].append(rel_mse(img, ref_w))
                        m[k].append(float(np.mean((img - ref_w) ** 2)))
                        f[k].append(flip(out, wp_ref))
                    for sampler in m_samplers:
                        k = ("mitsuba", sampler)
                        seconds, img = mitsuba_render(m_scenes[sampler], seed + 1)
                        t[k].append(seconds)
                        e[k].append(rel_mse(img, ref_m))
                        m[k].append(float(np.mean((img - ref_m) ** 2)))
                        out = tmp / "m.exr"
                        write_exr(out, img)
                        f[k].append(flip(out, m_ref))
                for k in keys:
                    actual = spp
                    if k[0] == "mitsuba":
                        actual = m_scenes[k[1]].sensors()[0].sampler().sample_count()
                    rows.append((k[0], k[1], actual, min(t[k]), float(np.mean(e[k])), float(np.mean(f[k])),
                                 float(np.mean(m[k]))))
                del m_scenes
            order = [("wavepath", k) for k in samplers] + [("mitsuba", k) for k in m_samplers]
            rows.sort(key=lambda r: (order.index((r[0], r[1])), r[2]))
            report(path.name, rows, ref_gap)
            results.append({"scene": path.name, "reference_relmse_between_renderers": ref_gap,
                            "points": [dict(zip(("renderer", "sampler", "spp", "seconds", "relmse", "flip", "mse"), r))
                                       for r in rows]})
            if a.plot:
                plot(pathlib.Path(a.plot), path.stem, rows)
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(results, indent=1))


def report(name, rows, ref_gap):
    print(f"\n{name}" + (f" (relMSE between the renderers' references {ref_gap:.2e})" if ref_gap is not None else ""))
    print("renderer | sampler | spp | seconds | relMSE | FLIP | MSE | efficiency (relMSE x s)")
    for r in rows:
        print(f"{r[0]} | {r[1]} | {r[2]} | {r[3]:.3f} | {r[4]:.3e} | {r[5]:.4f} | {r[6]:.3e} | {r[4] * r[3]:.3e}")
    best = {}
    for r in rows:
        k = (r[0], r[1])
        if k not in best or r[4] * r[3] < best[k][4] * best[k][3]:
            best[k] = r
    for k, r in best.items():
        print(f"best {k[0]} {k[1]}: {r[4] * r[3]:.3e} at {r[2]} spp")
    wp = [r for k, r in best.items() if k[0] == "wavepath"]
    mt = [r for k, r in best.items() if k[0] == "mitsuba"]
    if wp and mt:
        w = min(wp, key=lambda r: r[4] * r[3])
        m = min(mt, key=lambda r: r[4] * r[3])
        ratio = (w[4] * w[3]) / (m[4] * m[3])
        # The same sampler and spp as wavepath's best, where Mitsuba ran it; else Mitsuba's best.
        same = [r for r in rows if r[0] == "mitsuba" and r[1] == m[1] and r[2] == w[2]] or [m]
        s = same[0]
        print(f"wavepath best ({w[1]}, {w[2]} spp) / Mitsuba best ({m[1]}, {m[2]} spp) efficiency: {ratio:.2f}; "
              f"against Mitsuba {s[1]} at {s[2]} spp: time per sample x{(w[3] / w[2]) / (s[3] / s[2]):.2f}, "
              f"relMSE at equal spp x{w[4] / s[4]:.2f}")


def plot(folder, stem, rows):
    import matplotlib
    matplotlib.use("svg")
    import matplotlib.pyplot as plt
    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for key in dict.fromkeys((r[0], r[1]) for r in rows):
        pts = sorted((r[3], r[4]) for r in rows if (r[0], r[1]) == key)
        ax.plot(*zip(*pts), marker="o", label=f"{key[0]} {key[1]}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("render time (s)")
    ax.set_ylabel("relMSE")
    ax.set_title(f"{stem}: error against time")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(folder / f"{stem}.svg")
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
