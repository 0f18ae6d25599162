#!/usr/bin/env python3
"""Renders a Mitsuba 3 XML scene in Mitsuba 3 and writes the linear EXR: the reference images the
tests compare wavepath against (tests/xml/*-mitsuba.exr).

Setup:  python3 -m venv venv && venv/bin/pip install mitsuba numpy
Usage:  venv/bin/python profiling/mitsuba_reference.py SCENE.xml OUT.exr [--spp N] [--variant V]
The default variant, scalar_rgb, needs no LLVM; the film, sampler and integrator are the file's.
"""
import argparse, time

import mitsuba as mi

p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
p.add_argument("scene")
p.add_argument("out")
p.add_argument("--spp", type=int, default=4096)
p.add_argument("--variant", default="scalar_rgb")
a = p.parse_args()
mi.set_variant(a.variant)
scene = mi.load_file(a.scene, spp=a.spp)
start = time.time()
image = mi.render(scene, spp=a.spp)
mi.util.write_bitmap(a.out, image)
print(f"{a.scene}: {a.spp} spp in {time.time() - start:.1f} s ({mi.__version__}, {a.variant}) -> {a.out}")
