#!/usr/bin/env python3
"""Wall time of both integrators under several stack layouts (profiling/layout/README.md).

Usage: profiling/layout/pad_runs.py SCENE PADS REPS BINARY [render flags...]
  PADS: comma-separated WP_PAD values (what each selects: the patch built into BINARY)
  REPS: rounds; every round runs each pad with the wavefront, then with the megakernel
Renders at 16 spp on one thread and prints, per pad, the minimum of the render's own wall time
(the summary line's "s wall": loading and output excluded) for each integrator and their ratio.
"""
import os
import re
import subprocess
import sys


def render_seconds(binary, scene, pad, flags):
    out = subprocess.run(
        [binary, "render", scene, "--spp", "16", "--threads", "1", "--quiet", "-o", "/tmp/pad-run.exr"] + flags,
        env=dict(os.environ, WP_PAD=pad), capture_output=True, text=True, check=True)
    return float(re.search(r"([0-9.]+)s wall", out.stdout + out.stderr).group(1))


def main():
    scene, pads, reps, binary = sys.argv[1], sys.argv[2].split(","), int(sys.argv[3]), sys.argv[4]
    extra = sys.argv[5:]
    times = {}
    for _ in range(reps):
        for pad in pads:
            for name, flags in [("wavefront", []), ("megakernel", ["--integrator", "megakernel"])]:
                times.setdefault((pad, name), []).append(render_seconds(binary, scene, pad, flags + extra))
    for pad in pads:
        w, m = min(times[(pad, "wavefront")]), min(times[(pad, "megakernel")])
        print(f"pad {pad}: wavefront {w:.3f} s  megakernel {m:.3f} s  megakernel/wavefront {m / w:.3f}")


if __name__ == "__main__":
    main()
