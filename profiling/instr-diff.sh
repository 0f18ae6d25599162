#!/usr/bin/env bash
# Where the wavefront's instructions differ from the megakernel's, per source file: runs both
# integrators under callgrind (instruction counts do not drift with the machine's load, unlike
# wall time) and prints the files whose counts differ most, the megakernel's and the wavefront's
# per-path kernels folded into one name (KERNEL) so the same inlined code lines up.
# Usage: profiling/instr-diff.sh [SCENE] [RESOLUTION] [SPP]   (defaults: the Cornell box, 128x128, 4)
# Needs valgrind; takes about a minute per integrator.
set -euo pipefail
cd "$(dirname "$0")/.."
scene=${1:-scenes/cornell-box.toml}; res=${2:-128x128}; spp=${3:-4}
cargo build --release --quiet
out=$(mktemp -d)
for v in wavefront megakernel; do
  valgrind --tool=callgrind --callgrind-out-file="$out/$v.cg" ./target/release/wavepath render \
    "$scene" --resolution "$res" --spp "$spp" --threads 1 --integrator "$v" --quiet \
    -o "$out/$v.exr" > /dev/null 2>&1
  callgrind_annotate --auto=no --threshold=100 "$out/$v.cg" 2>/dev/null > "$out/$v.txt"
done
python3 profiling/instr_diff.py "$out/wavefront.txt" "$out/megakernel.txt"
rm -r "$out"
