#!/usr/bin/env python3
"""How cost grows with scene size, kept outside CI: the Cornell box (same camera and lights) empty
(32 triangles), with the Stanford dragon at its four resolutions (11K, 48K, 203K, 871K
triangles), the full dragon subdivided once and twice (3.5M, 13.9M unique triangles:
`subdivide`, the same surface), and a crowd of 121 small dragons, instances of the one mesh
(105M instanced triangles), measured in one run.

Per point: the wavefront's samples/s and camera / extension / shadow rays/s (`wavepath bench`,
--threads, 512x512, --spp, median of --reps), its peak memory (the bench process's VmHWM), the
BVH build time (both levels) and bytes of BVH and triangles per triangle (placed triangles for
the crowd), and, for the single-level scenes, from one dumped pass of rays (`bench --dump-rays`,
`trace-rays --threads 1`) the traversal's closest-hit and shadow Mrays/s. Prints a table,
writes --json and, with matplotlib, a log-log SVG per quantity (--plot DIR). --skip-large leaves
out the 13.9M point (about 8 GB and a few minutes).

Usage:  profiling/scaling.py [--threads 2] [--spp 4] [--reps 3] [--json F] [--plot DIR] [--skip-large]
        profiling/scaling.py --replot F --plot DIR
"""
import argparse, json, pathlib, shutil, subprocess, sys, tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent
EXE = ROOT / "target/release/wavepath"
DRAGONS = ["dragon_vrip_res4.ply.gz", "dragon_vrip_res3.ply.gz", "dragon_vrip_res2.ply.gz", "dragon_vrip.ply.gz"]


DRAGON_SHAPE = """[[shapes]]
type = "ply"
file = "stanford/dragon_vrip.ply.gz"
material = "white"
smooth_normals = true
transform = { scale = 2200.0, translate = [291, -116, 290] }
"""

CROWD = """[meshes.dragon]
type = "ply"
file = "stanford/dragon_vrip.ply.gz"
material = "white"
smooth_normals = true

[[instances]]
mesh = "dragon"
transform = { scale = 220.0, translate = [0, -11.6, 0] }
grid = { count = [11, 1, 11], spacing = [46, 0, 46], origin = [45, 0, 45], rotate_step_degrees = 33 }
"""


def scenes(tmp, skip_large):
    """(label, scene file): the empty box, the dragon box with each resolution of the dragon, the
    subdivided dragons, the crowd of instances."""
    base = (ROOT / "scenes/dragon-box.toml").read_text()
    assert DRAGON_SHAPE in base, "scenes/dragon-box.toml's dragon changed: update DRAGON_SHAPE"
    # Absolute mesh paths: the scene files live in the temporary folder.
    base = base.replace('"cornell-box/walls.obj"', json.dumps(str(ROOT / "scenes/cornell-box/walls.obj")))
    full = json.dumps(str(ROOT / "scenes/stanford/dragon_vrip.ply.gz"))
    out = [("cornell-box", ROOT / "scenes/cornell-box.toml")]
    variants = [(name.replace(".ply.gz", ""), DRAGON_SHAPE.replace('"stanford/dragon_vrip.ply.gz"',
                json.dumps(str(ROOT / "scenes/stanford" / name)))) for name in DRAGONS]
    for levels in [1] if skip_large else [1, 2]:
        variants.append((f"dragon_vrip_subdivided{levels}",
                         DRAGON_SHAPE.replace('"stanford/dragon_vrip.ply.gz"', full) + f"subdivide = {levels}\n"))
    variants.append(("dragon_crowd_instanced", CROWD.replace('"stanford/dragon_vrip.ply.gz"', full)))
    for label, shape in variants:
        path = tmp / f"{label}.toml"
        path.write_text(base.replace(DRAGON_SHAPE, shape))
        out.append((label, path))
    return out


def run(args):
    return subprocess.run([str(EXE)] + [str(a) for a in args], check=True, capture_output=True, text=True)


def measure(label, scene, a, tmp):
    bench = tmp / f"{label}.json"
    run(["bench", scene, "--threads", a.threads, "--spp", a.spp, "--reps", a.reps, "--no-megakernel",
         "--json", bench])
    b = json.loads(bench.read_text())
    r = b["results"][0]
    placed = r["placed_primitives"]
    row = {"scene": label, "triangles": placed, "unique_triangles": r["primitives"],
           "instances": r["instances"], "samples_per_second": r["samples_per_second"]["median"],
           "camera_rays_per_second": r["camera_rays_per_second"]["median"],
           "extension_rays_per_second": r["extension_rays_per_second"]["median"],
           "shadow_rays_per_second": r["shadow_rays_per_second"]["median"], "peak_rss_bytes": b["peak_rss_bytes"],
           "build_seconds": r["bvh_build_seconds"], "bytes_per_triangle": r["bvh_bytes"] / placed,
           "bytes_per_unique_triangle": r["bvh_bytes"] / r["primitives"],
           "trace_closest_mrays_1t": None, "trace_shadow_mrays_1t": None, "isa": b["machine"]["isa"]}
    if r["instances"] > 0:
        return row  # ray dumps are for single-level scenes
    run(["bench", scene, "--dump-rays", tmp / "rays", "--spp", 1, "--resolution", "512x512"])
    trace = tmp / f"{label}-trace.json"
    run(["trace-rays", tmp / "rays" / scene.stem, "--threads", 1, "--reps", 3, "--json", trace])
    shutil.rmtree(tmp / "rays" / scene.stem)
    t = json.loads(trace.read_text())

    def rate(kind):
        of = [x for x in t["results"] if x["kind"] == kind]
        return sum(x["rays"] for x in of) / sum(x["seconds"] for x in of) * 1e-6

    row.update(trace_closest_mrays_1t=rate("closest"), trace_shadow_mrays_1t=rate("shadow"))
    return row


def plot(rows, folder):
    import matplotlib
    matplotlib.use("svg")
    import matplotlib.pyplot as plt
    n = [r["triangles"] for r in rows]
    panels = [
        ("rays-per-second.svg", "rays/s (M), whole render", [("camera", "camera_rays_per_second", 1e-6),
                                                              ("extension", "extension_rays_per_second", 1e-6),
                                                              ("shadow", "shadow_rays_per_second", 1e-6)]),
        ("bvh-build.svg", "BVH build (s)", [("build", "build_seconds", 1)]),
        ("bytes-per-triangle.svg", "BVH + triangles, bytes per triangle", [("per triangle in the image", "bytes_per_triangle", 1),
                                                                          ("per unique triangle", "bytes_per_unique_triangle", 1)]),
        ("peak-memory.svg", "peak memory (MB)", [("peak RSS", "peak_rss_bytes", 1e-6)]),
    ]
    folder.mkdir(parents=True, exist_ok=True)
    for file, ylabel, series in panels:
        fig, ax = plt.subplots(figsize=(5, 3.5))
        for name, key, scale in series:
            ax.plot(n, [r[key] * scale for r in rows], marker="o", label=name)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("triangles")
        ax.set_ylabel(ylabel)
        if len(series) > 1:
            ax.legend()
        ax.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        fig.savefig(folder / file)
        plt.close(fig)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--threads", default="2")
    p.add_argument("--spp", type=int, default=4)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--json", type=pathlib.Path)
    p.add_argument("--plot", type=pathlib.Path)
    p.add_argument("--skip-large", action="store_true")
    p.add_argument("--replot", type=pathlib.Path, help="only redraw the plots of a --json file")
    a = p.parse_args()
    if a.replot:
        plot(json.loads(a.replot.read_text()), a.plot or pathlib.Path("."))
        return
    subprocess.run(["cargo", "build", "--release"], cwd=ROOT, check=True, capture_output=True)
    rows = []
    with tempfile.TemporaryDirectory() as d:
        tmp = pathlib.Path(d)
        for label, scene in scenes(tmp, a.skip_large):
            rows.append(measure(label, scene, a, tmp))
            r = rows[-1]
            trace = ("instanced: no ray dump" if r["trace_closest_mrays_1t"] is None else
                     f"traversal 1 thread closest {r['trace_closest_mrays_1t']:.2f}, shadow "
                     f"{r['trace_shadow_mrays_1t']:.2f} Mrays/s")
            print(f"{label:>24} {r['triangles']:>10} tris ({r['unique_triangles']} unique): "
                  f"{r['samples_per_second'] * 1e-6:.3f} M samples/s, rays/s camera "
                  f"{r['camera_rays_per_second'] * 1e-6:.2f} M, extension {r['extension_rays_per_second'] * 1e-6:.2f} M, "
                  f"shadow {r['shadow_rays_per_second'] * 1e-6:.2f} M; peak {r['peak_rss_bytes'] / 2**20:.0f} MB; "
                  f"build {r['build_seconds']:.3f} s, {r['bytes_per_triangle']:.1f} B/tri "
                  f"({r['bytes_per_unique_triangle']:.1f} per unique); {trace}", flush=True)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(rows, indent=1))
    if a.plot:
        plot(rows, a.plot)


if __name__ == "__main__":
    sys.exit(main())
