#!/usr/bin/env python3
"""Per-file instruction counts of two callgrind_annotate listings (wavefront, megakernel), the
files with the largest differences first. See profiling/instr-diff.sh."""
import pathlib
import re
import sys
from collections import defaultdict

ROOT = pathlib.Path(__file__).resolve().parent.parent

KERNELS = re.compile(
    r"wavepath::megakernel::render_chunk|wavepath::wavefront::shade::shade_hits"
    r"|wavepath::wavefront::shade::shade_group<[^>]*>")


def per_file(path):
    total, counts = None, defaultdict(int)
    for line in open(path):
        m = re.match(r"^\s*([\d,]+) \([ \d.]+%\)\s+(\S.*)$", line)
        if not m or "=>" in line:
            continue
        n, what = int(m.group(1).replace(",", "")), m.group(2).strip()
        if what.startswith("PROGRAM TOTALS"):
            total = n
        elif ":" in what:
            what = re.sub(r" \[.*\]$", "", what)
            counts[KERNELS.sub("KERNEL", what)] += n
    return total, counts


def short(name):
    name = re.sub(r"^.*/registry/src/[^/]+/", "", name)
    name = re.sub(r"^/rustc/[0-9a-f]+/library/", "std/", name)
    return name.replace(str(ROOT) + "/", "")


def main():
    (tw, w), (tm, m) = per_file(sys.argv[1]), per_file(sys.argv[2])
    print(f"instructions: wavefront {tw:,}  megakernel {tm:,}  difference {tw - tm:+,} "
          f"({(tw - tm) / tm:+.1%})")
    print(f"{'difference':>12} {'wavefront':>12} {'megakernel':>12}  file:function")
    keys = sorted(set(w) | set(m), key=lambda k: -abs(w[k] - m[k]))
    for k in keys[:int(sys.argv[3]) if len(sys.argv) > 3 else 25]:
        print(f"{w[k] - m[k]:>+12,} {w[k]:>12,} {m[k]:>12,}  {short(k)[:120]}")


if __name__ == "__main__":
    main()
