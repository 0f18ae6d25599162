#!/usr/bin/env python3
"""Intersection against Embree on the same rays, kept outside CI.

Traces the rays `wavepath bench --dump-rays` wrote (every bounce's closest-hit rays and shadow
rays, in the scene's normalised frame, with its triangles) with Embree 4 through the embreex
package, and with wavepath's own traversal (`wavepath trace-rays`, a BVH built over the same
triangles), and prints Mrays/s side by side for closest hit and occlusion at each thread count,
the build times, and the fraction of rays that hit (or are blocked) in each, which must agree:
it shows both traced the same rays.

Setup:  pip install embreex numpy
Usage:  wavepath bench scenes/dragon-box.toml --dump-rays /tmp/rays --spp 1 --resolution 512x512
        profiling/embree_rays.py /tmp/rays/dragon-box [--threads 1,2] [--reps 3] [--json out.json] [--mitsuba]

--mitsuba adds a third column: the same rays through Mitsuba 3's llvm_ad_rgb variant
(`pip install mitsuba`; DRJIT_LIBLLVM_PATH where libLLVM is not found), which hands Embree
packets of the CPU's vector width rather than one ray at a time. That is the traversal
Mitsuba's renders use; on the shipped meshes' dumps it ran 1.3-2.1x faster than embreex's
single rays (docs/performance.md).

Timing: per batch the fastest of --reps runs. Embree traces one ray at a time (embreex calls
rtcIntersect1 / rtcOccluded1 in a compiled loop over the batch); at N threads the batch is split
into N contiguous parts traced at once by N processes, each with its own copy of the scene
built beforehand, and the batch's time is the slowest part's tracing time (no build, no file
reading, no dispatch). wavepath's side runs in its own process (`trace-rays`), rayon over 4096-ray streams.
Embree's build time is its scene commit (embreex's default: static scene, medium quality).
"""
import argparse, json, multiprocessing as mp, os, pathlib, subprocess, sys, time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent

_scene = None


def load_triangles(folder):
    return np.fromfile(folder / "triangles.f32", dtype="<f4").reshape(-1, 3, 3)


def load_rays(path):
    r = np.fromfile(path, dtype="<f4").reshape(-1, 7)
    o, d = np.ascontiguousarray(r[:, :3]), np.ascontiguousarray(r[:, 3:6])
    # Embree's tfar, in units of the (not normalised) direction, as wavepath's tmax.
    t = np.ascontiguousarray(np.where(np.isinf(r[:, 6]), 1e37, r[:, 6]).astype(np.float32))
    return o, d, t


def build(tris):
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh
    scene = rtcs.EmbreeScene()
    TriangleMesh(scene, tris)
    # The scene commits on its first query.
    scene.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32))
    return scene


def worker_init(folder):
    global _scene
    _scene = build(load_triangles(pathlib.Path(folder)))


def trace_part(args):
    path, lo, hi, shadow = args
    o, d, t = load_rays(path)
    o, d, t = o[lo:hi], d[lo:hi], t[lo:hi]
    start = time.perf_counter()
    res = _scene.run(o, d, dists=t, query="OCCLUDED" if shadow else "INTERSECT")
    seconds = time.perf_counter() - start
    # INTERSECT: the hit primitive or -1; OCCLUDED: 0 when blocked, -1 when not.
    hits = int((res == 0).sum()) if shadow else int((res >= 0).sum())
    return seconds, hits


def embree_side(folder, index, threads, reps):
    tris = load_triangles(folder)
    start = time.perf_counter()
    build(tris)
    build_s = time.perf_counter() - start
    rows = []
    for t in threads:
        with mp.get_context("fork").Pool(t, initializer=worker_init, initargs=(str(folder),)) as pool:
            for b in index["batches"]:
                n, shadow = b["rays"], b["kind"] == "shadow"
                cuts = [n * k // t for k in range(t + 1)]
                parts = [(str(folder / b["file"]), cuts[k], cuts[k + 1], shadow) for k in range(t)]
                best, hits = float("inf"), 0
                for _ in range(reps):
                    out = pool.map(trace_part, parts)
                    # The parts run at once: the batch takes as long as the slowest part.
                    best = min(best, max(s for s, _ in out))
                    hits = sum(h for _, h in out)
                rows.append({"file": b["file"], "kind": b["kind"], "depth": b["depth"], "rays": n, "threads": t,
                             "seconds": best, "mrays_per_second": n / best * 1e-6, "hits": hits})
    return build_s, rows


def mitsuba_side(folder, index, threads, reps):
    """Embree as Mitsuba 3 calls it: the llvm_ad_rgb variant's `ray_intersect_preliminary` and
    `ray_test` over each whole batch, which Dr.Jit compiles into one kernel calling Embree's
    packet queries (libmitsuba imports rtcIntersect4/8/16/32 and rtcOccluded4/8/16/32; its
    kernels are 16 wide on AVX-512). Per batch the
    fastest of reps + 1 runs (the first compiles the kernel); Dr.Jit's own thread pool."""
    import drjit as dr
    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    tris = load_triangles(folder)
    n = len(tris)
    mesh = mi.Mesh("rays", 3 * n, n)
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(tris.reshape(-1))
    params["faces"] = mi.UInt32(np.arange(3 * n, dtype=np.uint32))
    params.update()
    start = time.perf_counter()
    scene = mi.load_dict({"type": "scene", "mesh": mesh})
    build_s = time.perf_counter() - start
    rows = []
    for t in threads:
        dr.set_thread_count(t)
        for b in index["batches"]:
            o, d, tmax = load_rays(folder / b["file"])
            ray = mi.Ray3f(mi.Point3f(*(mi.Float(np.ascontiguousarray(o[:, k])) for k in range(3))),
                           mi.Vector3f(*(mi.Float(np.ascontiguousarray(d[:, k])) for k in range(3))))
            ray.maxt = mi.Float(tmax)
            dr.eval(ray)
            shadow = b["kind"] == "shadow"
            best = float("inf")
            for _ in range(reps + 1):
                dr.sync_thread()
                start = time.perf_counter()
                res = scene.ray_test(ray) if shadow else scene.ray_intersect_preliminary(ray).is_valid()
                dr.eval(res)
                dr.sync_thread()
                best = min(best, time.perf_counter() - start)
            hits = int(np.count_nonzero(np.array(res)))
            rows.append({"file": b["file"], "kind": b["kind"], "depth": b["depth"], "rays": b["rays"], "threads": t,
                         "seconds": best, "mrays_per_second": b["rays"] / best * 1e-6, "hits": hits})
    return build_s, rows


def wavepath_side(folder, threads, reps):
    exe = ROOT / "target/release/wavepath"
    out = folder / "wavepath-trace.json"
    subprocess.run([str(exe), "trace-rays", str(folder), "--threads", ",".join(map(str, threads)),
                    "--reps", str(reps), "--json", str(out)], check=True, capture_output=True)
    return json.loads(out.read_text())


def totals(rows, kind, t):
    of = [r for r in rows if r["kind"] == kind and r["threads"] == t]
    n, s = sum(r["rays"] for r in of), sum(r["seconds"] for r in of)
    return n, (n / s * 1e-6 if s else 0.0), sum(r["hits"] for r in of)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("folders", nargs="+", type=pathlib.Path)
    p.add_argument("--threads", default="1,2")
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--json", type=pathlib.Path)
    p.add_argument("--mitsuba", action="store_true",
                   help="also time Embree as Mitsuba 3's llvm_ad_rgb variant calls it (packets)")
    a = p.parse_args()
    threads = [int(x) for x in a.threads.split(",")]
    subprocess.run(["cargo", "build", "--release"], cwd=ROOT, check=True, capture_output=True)
    report = []
    for folder in a.folders:
        index = json.loads((folder / "rays.json").read_text())
        wp = wavepath_side(folder, threads, a.reps)
        build_s, em = embree_side(folder, index, threads, a.reps)
        mi_build_s, mi = mitsuba_side(folder, index, threads, a.reps) if a.mitsuba else (None, [])
        print(f"{folder.name}: {index['triangles']} triangles; build wavepath {wp['build_seconds']:.3f} s "
              f"({wp['bytes_per_triangle']:.1f} bytes/triangle, {wp['isa']}), Embree {build_s:.3f} s"
              + (f", Embree in Mitsuba {mi_build_s:.3f} s" if a.mitsuba else ""))
        print("  rays      kind      threads  wavepath Mrays/s  Embree Mrays/s  ratio  hit/blocked wavepath, Embree"
              + ("  | Mitsuba's Embree Mrays/s  ratio  hit/blocked" if a.mitsuba else ""))
        rows = []
        for kind in ("closest", "shadow"):
            for t in threads:
                n, w, wh = totals(wp["results"], kind, t)
                _, e, eh = totals(em, kind, t)
                ratio = w / e if e else float("nan")
                line = f"  {n:>8}  {kind:<8}  {t:>7}  {w:>16.2f}  {e:>14.2f}  {ratio:>5.2f}  {wh / max(n, 1):.4f}, {eh / max(n, 1):.4f}"
                row = {"kind": kind, "threads": t, "rays": n, "wavepath_mrays_per_second": w,
                       "embree_mrays_per_second": e, "ratio": ratio, "wavepath_hits": wh, "embree_hits": eh}
                if a.mitsuba:
                    _, m, mh = totals(mi, kind, t)
                    row.update({"mitsuba_mrays_per_second": m, "mitsuba_ratio": w / m if m else float("nan"),
                                "mitsuba_hits": mh})
                    line += f"  | {m:>24.2f}  {row['mitsuba_ratio']:>5.2f}  {mh / max(n, 1):.4f}"
                print(line)
                rows.append(row)
        report.append({"scene": folder.name, "triangles": index["triangles"], "wavepath_build_seconds": wp["build_seconds"],
                       "embree_build_seconds": build_s, "bytes_per_triangle": wp["bytes_per_triangle"],
                       "isa": wp["isa"], "totals": rows, "wavepath": wp["results"], "embree": em,
                       "mitsuba_build_seconds": mi_build_s, "mitsuba": mi})
    if a.json:
        a.json.write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    sys.exit(main())
