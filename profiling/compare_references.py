#!/usr/bin/env python3
"""Renders the Mitsuba 3 XML benchmark scenes in a folder given by --shared (each scene in its own folder, as Bitterli's rendering resources ship them) with wavepath and
compares them (`wavepath diff`: MSE, relMSE, FLIP, 16x16 block means, whole-image mean ratio)
  1. against the reference render that ships with the scene (Bitterli's TungstenRender.exr), at
     the reference's resolution, and
  2. with --mitsuba, against Mitsuba 3 rendering the same XML file (scalar_rgb, or the variant
     given), at --resolution: this checks the importer's reading of the file, since both renderers
     then see the same scene description.
Not part of CI (it needs the published scenes and minutes of rendering). Run from the repository root:
    cargo build --release
    python3 profiling/compare_references.py --shared DIR [--spp 64] [--mitsuba] [--mitsuba-spp 256]
"""
import argparse
import os
import subprocess
import sys
import tempfile

SCENES = [
    ("cornell-box-bitterli", "scene.xml"),
    ("veach-bidir-bitterli", "scene.xml"),
    ("mitsuba3-cbox", "cbox-rgb.xml"),
    ("material-testball-bitterli", "scene_mitsuba2_modified_upstream.xml"),
]


def exr_size(path):
    """(width, height) from an OpenEXR header's dataWindow."""
    with open(path, "rb") as f:
        data = f.read(1 << 16)
    i = data.index(b"dataWindow\x00box2i\x00") + len(b"dataWindow\x00box2i\x00") + 4
    import struct

    x0, y0, x1, y1 = struct.unpack("<iiii", data[i : i + 16])
    return x1 - x0 + 1, y1 - y0 + 1


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    return p.returncode, (p.stdout + p.stderr).strip()


def wavepath_render(binary, xml, out, spp, res):
    cmd = [binary, "render", xml, "-o", out, "--spp", str(spp), "--quiet"]
    if res:
        cmd += ["--resolution", "%dx%d" % res]
    return run(cmd)


def mitsuba_render(xml, out, spp, res, variant):
    import mitsuba as mi

    mi.set_variant(variant)
    params = {"spp": spp}
    # Bitterli's files take resx/resy, Mitsuba's cbox takes res.
    text = open(xml).read()
    if 'name="resx"' in text:
        params.update(resx=res[0], resy=res[1])
    elif 'name="res"' in text:
        params.update(res=res[0])
    scene = mi.load_file(xml, **params)
    mi.Bitmap(mi.render(scene)).write(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shared", required=True, help="folder of published scene folders")
    ap.add_argument("--binary", default="target/release/wavepath")
    ap.add_argument("--spp", type=int, default=64, help="wavepath spp against the Tungsten references")
    ap.add_argument("--mitsuba", action="store_true", help="also compare with Mitsuba 3 on the same XML")
    ap.add_argument("--mitsuba-spp", type=int, default=256)
    ap.add_argument("--mitsuba-variant", default="scalar_rgb")
    ap.add_argument("--resolution", type=int, default=256, help="square resolution of the Mitsuba comparison")
    a = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="wavepath-refs-")
    rows = []
    for folder, name in SCENES:
        xml = os.path.join(a.shared, folder, name)
        if not os.path.isfile(xml):
            rows.append((folder, "absent", ""))
            continue
        ref = os.path.join(a.shared, folder, "TungstenRender.exr")
        if os.path.isfile(ref):
            out = os.path.join(tmp, folder + ".exr")
            rc, log = wavepath_render(a.binary, xml, out, a.spp, exr_size(ref))
            if rc != 0:
                rows.append((folder, "vs Tungsten", "not loaded: " + log.splitlines()[-1]))
            else:
                rows.append((folder, "vs Tungsten (%d spp)" % a.spp, run([a.binary, "diff", out, ref])[1]))
        if a.mitsuba:
            res = (a.resolution, a.resolution)
            ours = os.path.join(tmp, folder + "-small.exr")
            theirs = os.path.join(tmp, folder + "-mitsuba.exr")
            rc, log = wavepath_render(a.binary, xml, ours, a.mitsuba_spp, res)
            if rc != 0:
                rows.append((folder, "vs Mitsuba", "not loaded: " + log.splitlines()[-1]))
                continue
            try:
                mitsuba_render(xml, theirs, a.mitsuba_spp, res, a.mitsuba_variant)
            except Exception as e:  # Mitsuba refuses some files too (the Mitsuba 2 one).
                rows.append((folder, "vs Mitsuba", "Mitsuba failed: %s" % str(e).splitlines()[0]))
                continue
            rows.append((folder, "vs Mitsuba (%d spp each)" % a.mitsuba_spp, run([a.binary, "diff", ours, theirs])[1]))
    for folder, what, result in rows:
        print("%-28s %-26s %s" % (folder, what, result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
