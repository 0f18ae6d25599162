#!/usr/bin/env bash
# Flamegraph of a render: perf record on the `profiling` build (release + full debug info), folded
# with inferno (cargo install inferno). Usage: profiling/flamegraph.sh [scene] [extra render flags]
set -euo pipefail
cd "$(dirname "$0")/.."
scene=${1:-scenes/cornell-box.toml}
shift || true
cargo build --profile profiling
perf record -F 999 -g -o /tmp/wavepath.perf.data ./target/profiling/wavepath render "$scene" --spp 8 --quiet -o /tmp/wavepath-flame.exr "$@"
perf script -i /tmp/wavepath.perf.data | inferno-collapse-perf | inferno-flamegraph > flamegraph.svg
echo "wrote flamegraph.svg"
