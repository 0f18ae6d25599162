#!/usr/bin/env python3
"""Writes profiling/accuracy/README.md from the CSVs that profiling/accuracy-report.sh leaves in
profiling/accuracy/ (one per scene and swept setting, from `wavepath converge --sweep`), with the
conclusions the numbers support, stated by rule:
- equal time: the setting with the highest efficiency = 1 / (relMSE x seconds) at the largest spp;
- equal spp: the setting with the lowest relMSE at the largest spp;
- bias: a setting whose relMSE stops falling (log-log slope of relMSE against spp over its last
  three steps above -0.5, where unbiased noise of finite variance gives -1) is reported: bias, or
  noise too heavy-tailed to average out within these spp (the long runs tell them apart);
- efficiency ratios within 40% (the timing noise of the development VM) are not called wins;
- time-only settings (wave_size, threads): relMSE must be identical (same seed: the same image).
Usage: profiling/accuracy_summary.py HEADER_FILE > profiling/accuracy/README.md
"""
import csv
import glob
import math
import os
import sys

DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "accuracy")
DEFAULTS = {
    "sampler": "sampler=independent",
    "light_strategy": "light_strategy=mis",
    "env_sampling": "env_sampling=alias",
    "max_depth": "max_depth=7",
    "rr_start_depth": "rr_start_depth=5",
    "rr_survival": "rr_survival=throughput",
    "clamp": "clamp=none",
    "wave_size": "wave_size=4096",
    "threads": "threads=2",
}
WHAT = {
    "sampler": "random numbers (independent vs padded (0,2)-sequences vs Owen-scrambled Sobol)",
    "light_strategy": "next-event estimation and MIS (mis; light-only = MIS off; bsdf-only = NEE off)",
    "env_sampling": "environment importance sampling (alias table vs uniform directions)",
    "max_depth": "path length limit (bias: the missing bounces)",
    "rr_start_depth": "Russian roulette start depth",
    "rr_survival": "Russian roulette survival rule",
    "clamp": "radiance clamping (bias traded for variance)",
    "wave_size": "wave size (time only)",
    "threads": "threads (time only)",
}
ORDER = list(DEFAULTS)
# Run-to-run spread of wall times on the development VM (consecutive identical renders differ by
# up to 30-40%, measured by the bench's interleaved pairs): efficiency ratios closer to 1 than this
# are not called wins.
NOISE = 0.4


def slope(points):
    xs = [math.log(p[0]) for p in points]
    ys = [math.log(p[1]) for p in points]
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx if sxx > 0 else float("nan")


def load(path):
    curves = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            curves.setdefault(row["setting"], []).append(
                {k: float(row[k]) for k in ("spp", "seconds", "relmse", "efficiency", "flip")}
            )
    return curves


def section(scene, key, curves, out, tag=None):
    tag = tag or key
    default = DEFAULTS.get(key)
    last = {s: c[-1] for s, c in curves.items()}
    base = last.get(default)
    out.append("### %s: %s\n" % (tag, WHAT.get(key, key)))
    out.append("| setting | spp | seconds | relMSE | FLIP | efficiency | vs %s | relMSE slope (last 3 steps) |" % (default or "first"))
    out.append("|---|---|---|---|---|---|---|---|")
    base = base or next(iter(last.values()))
    for s, c in curves.items():
        l = c[-1]
        tail = [(p["spp"], p["relmse"]) for p in c[-3:] if p["relmse"] > 0]
        sl = slope(tail) if len(tail) >= 2 else float("nan")
        out.append(
            "| %s | %d | %.3f | %.3e | %.4f | %.0f | %.2fx | %.2f |"
            % (s, l["spp"], l["seconds"], l["relmse"], l["flip"], l["efficiency"], l["efficiency"] / base["efficiency"], sl)
        )
    out.append("")
    out.append("![%s %s](%s-%s.svg)\n" % (scene, tag, scene, tag))
    # Conclusions.
    if key in ("wave_size", "threads"):
        errs = [l["relmse"] for l in last.values()]
        same = max(errs) == min(errs)
        secs = ", ".join("%s %.3f s" % (s, l["seconds"]) for s, l in last.items())
        out.append(
            "- %s: relMSE %s across the settings (%s); only the time changes: %s.\n"
            % (key, "identical" if same else "NOT identical (a bug: the image must not depend on it)", "%.3e" % errs[0], secs)
        )
        return
    best_time = max(last.items(), key=lambda kv: kv[1]["efficiency"])
    best_spp = min(last.items(), key=lambda kv: kv[1]["relmse"])
    notes = []
    if best_time[0] != default and best_time[1]["efficiency"] < (1.0 + NOISE) * base["efficiency"]:
        notes.append(
            "at equal time no setting beats the default (%s) by more than the timing noise (%d%%)"
            % (default, NOISE * 100)
        )
    elif best_time[0] == default:
        others = [kv for kv in last.items() if kv[0] != default]
        if others:
            runner = max(others, key=lambda kv: kv[1]["efficiency"])
            notes.append(
                "at equal time the default (%s) wins, %.2fx the efficiency of the next best (%s)"
                % (default, base["efficiency"] / runner[1]["efficiency"], runner[0])
            )
    else:
        notes.append(
            "at equal time %s wins: %.2fx the default's efficiency"
            % (best_time[0], best_time[1]["efficiency"] / base["efficiency"])
        )
    notes.append(
        "at equal spp (%d) %s has the lowest relMSE (%.3e; default %.3e)"
        % (best_spp[1]["spp"], best_spp[0], best_spp[1]["relmse"], base["relmse"])
    )
    floors = []
    for s, c in curves.items():
        tail = [(p["spp"], p["relmse"]) for p in c[-3:] if p["relmse"] > 0]
        if len(tail) >= 3 and slope(tail) > -0.5:
            floors.append("%s (slope %.2f)" % (s, slope(tail)))
    if floors:
        notes.append(
            "relMSE stops falling within these spp for " + ", ".join(floors)
            + " (bias, or heavy-tailed noise from rare paths: the long runs separate the two for clamp and max_depth)"
        )
    else:
        notes.append("no setting shows an error floor within these spp")
    out.append("- " + "; ".join(notes) + ".\n")


def main():
    header = open(sys.argv[1]).read() if len(sys.argv) > 1 else ""
    out = [header.rstrip(), ""]
    files = sorted(glob.glob(os.path.join(DIR, "*.csv")))
    scenes = []
    for f in files:
        name = os.path.basename(f)[:-4]
        for key in sorted(DEFAULTS, key=len, reverse=True):
            if name.endswith("-" + key):
                scene = name[: -len(key) - 1]
                if scene not in scenes:
                    scenes.append(scene)
                break
    for scene in scenes:
        out.append("## %s\n" % scene)
        for key in ORDER:
            for suffix in ("", "-long"):
                path = os.path.join(DIR, "%s-%s%s.csv" % (scene, key, suffix))
                if os.path.isfile(path):
                    if suffix:
                        out.append("Longer run (fewer pixels, more samples, a 16384-spp reference), where a bias floor shows:\n")
                        section(scene, key, load(path), out, key + suffix)
                    else:
                        section(scene, key, load(path), out)
    print("\n".join(out))


if __name__ == "__main__":
    main()
