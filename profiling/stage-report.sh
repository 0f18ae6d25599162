#!/usr/bin/env bash
# The numbers of the closing notes: every shipped scene at 512x512, 8 spp, max_depth 7, RR from 5,
# 2 threads, wave-size sweep, wavefront and megakernel; writes bench.json, bench.csv and the charts.
# Usage: profiling/stage-report.sh [output folder]
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-profiling/results}
mkdir -p "$out"
cargo build --release
./target/release/wavepath bench --threads 1,2 --wave-size 1024,4096,16384 --reps 5 \
  --json "$out/bench.json" --csv "$out/bench.csv" --charts "$out" | tee "$out/bench.txt"
