#!/usr/bin/env python3
"""Peer comparison, kept outside CI: render wavepath's shipped scenes in Mitsuba 3 and in wavepath,
measured in one run on the same machine, and print samples/s side by side plus the relMSE between
the two converged images.

Setup:  pip install mitsuba numpy
        # the vectorised llvm_ad_rgb variant also needs LLVM 19:
        apt-get install libllvm19 && export DRJIT_LIBLLVM_PATH=/usr/lib/llvm-19/lib/libLLVM.so.1
Usage:  profiling/compare_mitsuba.py [--variant llvm_ad_rgb] [--threads 2] [--spp 8] [--reps 3]
            [--ref-spp 256] [--resolution 512x512] [--max-depth 7] [scenes/*.toml ...]

Timing: after a warm-up render, each of --reps reps renders once in Mitsuba (the render call,
JIT already done) and then once in wavepath (its render time from the summary line: no process
start or scene load), so the machine's drift falls on both alike; printed are both medians and
the median [min, max] of the per-rep ratios.

Scene translation (TOML -> Mitsuba dict): camera -> perspective sensor (fov_axis y, look_at),
box pixel filter; diffuse -> diffuse; mirror -> conductor 'none' with the tint; dielectric ->
dielectric(int_ior, ext_ior 1); metallic_roughness -> principled (base_color, roughness,
metallic; an approximation: Mitsuba's principled has a clearcoat-free Disney lobe, not this exact
GGX + (1-F)(1-F) diffuse); quads -> rectangle; spheres -> sphere; OBJ (plain or gzip) -> one temporary OBJ per
material group (Mitsuba's OBJ loader ignores MTL; the MTL's materials mapped as wavepath maps them);
PLY -> a plain copy with to_world (Mitsuba reads no gzip); smooth_normals -> face_normals false; emission -> area emitter (Mitsuba's are
one-sided, like wavepath's default); [background]/constant -> constant emitter; [environment] (a
map or the procedural sky) -> envmap of the EXR that `wavepath env-map` writes: wavepath's own
radiance (scale, rotation and filter applied) resampled onto Mitsuba's grid (column c at
u = (c + 0.5) / W, row r at v = r / (H - 1), pole to pole), 4x4 directions averaged per texel.
Depth: Mitsuba's max_depth = wavepath's + 1; rr_depth = wavepath's rr_start_depth.
"""
import argparse, gzip, json, os, pathlib, subprocess, sys, tempfile, time, tomllib

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent


def parse_args():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenes", nargs="*")
    p.add_argument("--variant", default="llvm_ad_rgb")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--spp", type=int, default=8)
    p.add_argument("--ref-spp", type=int, default=256)
    p.add_argument("--resolution", default="512x512")
    p.add_argument("--max-depth", type=int, default=7)
    p.add_argument("--reps", type=int, default=3)
    return p.parse_args()


def load_obj_groups(path):
    """Our OBJ reader (plain or gzip): positions and faces grouped by `usemtl`, plus the MTL's
    Kd, Ke, Ks, Ns, Ni, Pr, Pm and illum."""
    verts, groups, cur, mtllib = [], {}, "default", None
    data = path.read_bytes()
    text = (gzip.decompress(data) if data[:2] == b"\x1f\x8b" else data).decode("utf-8", "replace")
    for line in text.splitlines():
        t = line.split()
        if not t:
            continue
        if t[0] == "v":
            verts.append([float(x) for x in t[1:4]])
        elif t[0] == "usemtl":
            cur = t[1]
        elif t[0] == "mtllib":
            mtllib = path.parent / t[1]
        elif t[0] == "f":
            idx = [int(x.split("/")[0]) - 1 for x in t[1:]]
            for k in range(1, len(idx) - 1):
                groups.setdefault(cur, []).append((idx[0], idx[k], idx[k + 1]))
    mats = {}
    if mtllib and mtllib.exists():
        name = None
        for line in open(mtllib):
            t = line.split()
            if not t:
                continue
            if t[0] == "newmtl":
                name = t[1]
                mats[name] = {}
            elif name and t[0] in ("Kd", "Ke", "Ks"):
                mats[name][t[0]] = [float(x) for x in t[1:4]]
            elif name and t[0] in ("Ns", "Ni", "Pr", "Pm", "illum"):
                mats[name][t[0]] = float(t[1])
    return verts, groups, mats


def mtl_bsdf(m):
    """An MTL material as wavepath maps it (src/scene/mesh.rs, mtl_material)."""
    kd = [min(x, 1.0) for x in m.get("Kd", [0.8] * 3)]
    ks = [min(x, 1.0) for x in m.get("Ks", [0.0] * 3)]
    illum = int(m.get("illum", 2))
    if illum in (3, 5):
        return bsdf_of({"type": "mirror", "tint": ks if max(ks) > 0 else [1, 1, 1]})
    if illum in (4, 6, 7):
        return bsdf_of({"type": "dielectric", "ior": m.get("Ni", 1.5)})
    if "Pr" in m or "Pm" in m:
        return bsdf_of({"type": "metallic_roughness", "albedo": kd, "roughness": m.get("Pr", 1.0),
                        "metalness": m.get("Pm", 0.0)})
    if max(ks) > 0:
        alpha = (2.0 / (max(m.get("Ns", 10.0), 0.0) + 2.0)) ** 0.5
        return bsdf_of({"type": "metallic_roughness", "albedo": kd, "roughness": alpha ** 0.5, "metalness": 0.0})
    return {"type": "diffuse", "reflectance": rgb(kd)}


def rgb(v):
    return {"type": "rgb", "value": [float(x) for x in v]}


def bsdf_of(m):
    t = m["type"]
    if t == "diffuse":
        return {"type": "diffuse", "reflectance": rgb(m.get("albedo", [0.8] * 3))}
    if t == "mirror":
        return {"type": "conductor", "material": "none", "specular_reflectance": rgb(m.get("tint", [1, 1, 1]))}
    if t == "dielectric":
        return {"type": "dielectric", "int_ior": float(m["ior"]), "ext_ior": 1.0}
    if t == "metallic_roughness":
        return {"type": "principled", "base_color": rgb(m["albedo"]), "roughness": float(m["roughness"]), "metallic": float(m["metalness"])}
    raise ValueError(f"material type {t}")


def placement(tr):
    """A shape's world-from-object matrix: scale, then rotate (right-handed, about the unit axis),
    then translate, as wavepath does."""
    sc = np.array(tr.get("scale", 1.0), float) * np.ones(3)
    axis = np.array(tr.get("rotate_axis", [0, 1, 0]), float)
    axis /= np.linalg.norm(axis)
    ang = np.radians(float(tr.get("rotate_degrees", 0.0)))
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + np.sin(ang) * k + (1 - np.cos(ang)) * (k @ k)
    m = np.eye(4)
    m[:3, :3] = rot @ np.diag(sc)
    m[:3, 3] = np.array(tr.get("translate", [0, 0, 0]), float)
    return m


def translate(scene_path, res, tmp):
    import mitsuba as mi
    T = mi.ScalarTransform4f
    s = tomllib.loads(scene_path.read_text())
    cam, render = s["camera"], s.get("render", {})
    d = {
        "type": "scene",
        "sensor": {
            "type": "perspective", "fov": float(cam["fov"]), "fov_axis": "y",
            "to_world": T().look_at(origin=cam["position"], target=cam["look_at"], up=cam.get("up", [0, 1, 0])),
            "film": {"type": "hdrfilm", "width": res[0], "height": res[1], "rfilter": {"type": "box"}, "pixel_format": "rgb"},
            "sampler": {"type": "independent"},
        },
    }
    if "background" in s:
        d["background"] = {"type": "constant", "radiance": rgb(s["background"]["radiance"])}
    if "environment" in s:
        env = tmp / f"{scene_path.stem}-env.exr"
        if not env.exists():  # equal_time.py translates a scene once per sampler and spp
            subprocess.run([str(ROOT / "target/release/wavepath"), "env-map", str(scene_path), "-o", str(env),
                            "--width", "2048"], check=True, capture_output=True)
        d["environment"] = {"type": "envmap", "filename": str(env)}
    mats = s.get("materials", {})
    black = {"type": "diffuse", "reflectance": rgb([0, 0, 0])}
    for i, sh in enumerate(s.get("shapes", [])):
        em = sh.get("emission")
        bsdf = bsdf_of(mats[sh["material"]]) if "material" in sh else black
        emitter = {"type": "area", "radiance": rgb(em)} if em else None
        if sh["type"] == "quad":
            c, e1, e2 = (np.array(sh[k], float) for k in ("corner", "edge1", "edge2"))
            n = np.cross(e1, e2)
            n /= np.linalg.norm(n)
            m = np.eye(4)
            m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = e1 / 2, e2 / 2, n, c + (e1 + e2) / 2
            shape = {"type": "rectangle", "to_world": T(m.tolist()), "bsdf": bsdf}
            if emitter:
                shape["emitter"] = emitter
            d[f"shape{i}"] = shape
        elif sh["type"] == "sphere":
            shape = {"type": "sphere", "center": sh["center"], "radius": float(sh["radius"]), "bsdf": bsdf}
            if emitter:
                shape["emitter"] = emitter
            d[f"shape{i}"] = shape
        elif sh["type"] in ("obj", "ply"):
            if "transform" in sh and set(sh["transform"]) - {"scale", "translate", "rotate_axis", "rotate_degrees"}:
                return None, "mesh matrix transforms are not translated"
            world = placement(sh.get("transform", {}))
            if sh["type"] == "ply":
                # Mitsuba reads PLY but not gzip: a plain copy, placed by to_world.
                src = scene_path.parent / sh["file"]
                f = tmp / f"s{i}.ply"
                if not f.exists():
                    data = src.read_bytes()
                    f.write_bytes(gzip.decompress(data) if data[:2] == b"\x1f\x8b" else data)
                shape = {"type": "ply", "filename": str(f), "to_world": T(world.tolist()),
                         "face_normals": not sh.get("smooth_normals", False), "bsdf": bsdf}
                if emitter:
                    shape["emitter"] = emitter
                d[f"shape{i}"] = shape
                continue
            verts, groups, mtl = load_obj_groups(scene_path.parent / sh["file"])
            for g, faces in groups.items():
                f = tmp / f"s{i}_{g.replace('/', '_')}.obj"
                with open(f, "w") as out:
                    for v in verts:
                        p = world[:3, :3] @ np.array(v) + world[:3, 3]
                        out.write(f"v {p[0]} {p[1]} {p[2]}\n")
                    for a, b, c in faces:
                        out.write(f"f {a+1} {b+1} {c+1}\n")
                ke = sh.get("emission") or mtl.get(g, {}).get("Ke")
                shape = {"type": "obj", "filename": str(f), "face_normals": not sh.get("smooth_normals", False),
                         "bsdf": bsdf if "material" in sh else mtl_bsdf(mtl.get(g, {}))}
                if ke and max(ke) > 0:
                    shape["emitter"] = {"type": "area", "radiance": rgb(ke)}
                d[f"shape{i}_{g}".replace(".", "_")] = shape  # '.' is Mitsuba's path delimiter
    return d, None


def wavepath_render(scene, res, spp, threads, max_depth, out):
    exe = ROOT / "target" / "release" / "wavepath"
    cmd = [str(exe), "render", str(scene), "--quiet", "--resolution", f"{res[0]}x{res[1]}", "--spp", str(spp),
           "--threads", str(threads), "--max-depth", str(max_depth), "-o", str(out)]
    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t


def read_exr(path):
    import mitsuba as mi
    return np.array(mi.Bitmap(str(path)).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32))


def rel_mse(a, ref):
    return float(np.mean((a - ref) ** 2 / (ref ** 2 + 1e-2)))


def main():
    a = parse_args()
    import drjit as dr
    import mitsuba as mi
    mi.set_variant(a.variant)
    if a.variant.startswith("llvm"):
        dr.set_thread_count(a.threads)
    res = [int(x) for x in a.resolution.lower().split("x")]
    scenes = [pathlib.Path(s) for s in a.scenes] or sorted((ROOT / "scenes").glob("*.toml"))
    subprocess.run(["cargo", "build", "--release"], cwd=ROOT, check=True, capture_output=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = pathlib.Path(tmpd)
        for path in scenes:
            d, why = translate(path, res, tmp)
            if d is None:
                print(f"{path.name}: skipped ({why})")
                continue
            d["integrator"] = {"type": "path", "max_depth": a.max_depth + 1, "rr_depth": 5}
            scene = mi.load_dict(d)
            n = res[0] * res[1] * a.spp
            img = mi.render(scene, spp=a.spp)  # warm-up (JIT compilation for llvm)
            dr.eval(img)
            # Interleaved: each rep renders in Mitsuba (its warm render call) and then in
            # wavepath (its own render time, from the summary line: no process start or scene
            # load), so the VM's drift falls on both alike; the ratio is the median of the
            # per-rep ratios.
            times, wp_rates, level = [], [], "?"
            for _ in range(a.reps):
                t = time.perf_counter()
                img = mi.render(scene, spp=a.spp, seed=len(times) + 1)
                dr.eval(img)
                dr.sync_thread()
                times.append(time.perf_counter() - t)
                out = subprocess.run([str(ROOT / "target/release/wavepath"), "render", str(path), "--quiet",
                                      "--resolution", f"{res[0]}x{res[1]}", "--spp", str(a.spp), "--threads",
                                      str(a.threads), "--max-depth", str(a.max_depth), "-o", str(tmp / "wp.exr")],
                                     check=True, capture_output=True, text=True).stdout
                wp_rates.append(float(out.split("M samples/s")[0].split()[-1]) * 1e6)
                level = out.split(" vectors")[0].split(", ")[-1]  # e.g. "avx2 (8 lanes)"
            mitsuba_sps = n / sorted(times)[len(times) // 2]
            wp_sps = sorted(wp_rates)[len(wp_rates) // 2]
            paired = sorted(w / (n / t) for w, t in zip(wp_rates, times))
            ref_m = np.array(mi.render(scene, spp=a.ref_spp))
            wavepath_render(path, res, a.ref_spp, a.threads, a.max_depth, tmp / "wp_ref.exr")
            ref_w = read_exr(tmp / "wp_ref.exr")
            err = rel_mse(ref_w, ref_m)
            ratio = paired[len(paired) // 2]
            rows.append((path.name, wp_sps, mitsuba_sps, err, level, ratio, paired[0], paired[-1]))
            print(f"{path.name}: wavepath {wp_sps/1e6:.3f} M samples/s at {level}, Mitsuba {a.variant} {mitsuba_sps/1e6:.3f} M samples/s "
                  f"(medians of {a.reps}), ratio {ratio:.2f} [{paired[0]:.2f}, {paired[-1]:.2f}] (median [min, max] of the "
                  f"per-rep ratios); relMSE of the {a.ref_spp}-spp images {err:.4f}")
    print(json.dumps([{"scene": r[0], "wavepath_samples_per_s": r[1], "mitsuba_samples_per_s": r[2], "relmse": r[3],
                       "wavepath_vector_level": r[4], "paired_ratio_median": r[5], "paired_ratio_min": r[6],
                       "paired_ratio_max": r[7]} for r in rows], indent=1))


if __name__ == "__main__":
    sys.exit(main())
