#!/usr/bin/env bash
# Steady wall-time comparison on a noisy machine: N rounds, each running every variant once as a
# whole process (load + render + EXR write), and the minimum per variant (noise from other tenants
# only ever slows a run down, so the fastest run is the least disturbed one).
# Usage: [SPP=4] profiling/ab-runs.sh SCENE THREADS N VARIANT...   where a VARIANT is NAME=BINARY[:FLAG...]
# and a flag is written --name=value (":" separates flags).
# Example (the numbers in profiling/README.md):
#   profiling/ab-runs.sh scenes/cornell-box.toml 1 8 \
#     wavefront=target/release/wavepath megakernel=target/release/wavepath:--integrator=megakernel
set -euo pipefail
scene=$1; threads=$2; n=$3; shift 3
out=$(mktemp -d)
for _ in $(seq "$n"); do
  for v in "$@"; do
    name=${v%%=*}; rest=${v#*=}; bin=${rest%%:*}; flags=""
    [[ "$rest" == *:* ]] && flags=${rest#*:} && flags=${flags//=/ } && flags=${flags//:/ }
    # shellcheck disable=SC2086
    /usr/bin/time -f "%e" -o "$out/t" "$bin" render "$scene" --spp "${SPP:-4}" --threads "$threads" $flags \
      -o "$out/image.exr" --quiet > /dev/null 2>&1
    echo "$name $(cat "$out/t")" >> "$out/all"
  done
done
sort -k1,1 -k2,2n "$out/all" | awk '!($1 in m) { m[$1] = $2; print $1, "min", $2, "s" }'
rm -r "$out"
