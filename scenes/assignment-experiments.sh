#!/usr/bin/env bash
# The original lab's experiments on scenes/assignment.toml, one render command each, written to
# scenes/images/assignment-*.png (Reinhard tone map, as the lab did), plus the comparison the lab
# could not quantify: uniform vs alias-table environment sampling on scenes/sun-sky.toml at equal
# spp and at equal time, as relMSE against a converged reference.
# Usage: scenes/assignment-experiments.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release
wp=./target/release/wavepath
out=scenes/images
mkdir -p "$out"
render() { "$wp" render scenes/assignment.toml --quiet --tonemap reinhard "$@" | cut -d'|' -f1-3; }
for setting in "2 400x225" "100 1024x576"; do
  set -- $setting
  spp=$1 res=$2 tag="${1}spp-${2%%x*}"
  echo "== $spp spp, $res"
  render --spp "$spp" --resolution "$res" --max-depth 1 --no-environment -o "$out/assignment-direct-area-$tag.png"
  render --spp "$spp" --resolution "$res" --max-depth 1 --no-area-lights -o "$out/assignment-direct-env-$tag.png"
  render --spp "$spp" --resolution "$res" --max-depth 1 -o "$out/assignment-direct-both-$tag.png"
  render --spp "$spp" --resolution "$res" -o "$out/assignment-full-$tag.png"
done

echo "== environment sampling on scenes/sun-sky.toml (320x180, direct light: max_depth 1)"
tmp=$(mktemp -d)
sun() { "$wp" render scenes/sun-sky.toml --quiet --resolution 320x180 --max-depth 1 "$@"; }
sun --spp 1024 --seed 99 -o "$tmp/ref.exr" > /dev/null
for mode in alias uniform; do
  line=$(sun --spp 16 --env-sampling "$mode" -o "$tmp/$mode-16.exr")
  echo "$mode, 16 spp: $(echo "$line" | cut -d'|' -f1) | $("$wp" diff "$tmp/$mode-16.exr" "$tmp/ref.exr")"
done
# Equal time: uniform sampling gets the spp that takes it as long as alias at 16 spp.
t_alias=$(sun --spp 16 --env-sampling alias -o "$tmp/a.exr" | sed 's/s wall.*//')
t_uni=$(sun --spp 16 --env-sampling uniform -o "$tmp/u.exr" | sed 's/s wall.*//')
spp_eq=$(python3 -c "print(max(1, round(16 * $t_alias / $t_uni)))")
line=$(sun --spp "$spp_eq" --env-sampling uniform -o "$tmp/uniform-eq.exr")
echo "uniform, equal time ($spp_eq spp): $(echo "$line" | cut -d'|' -f1) | $("$wp" diff "$tmp/uniform-eq.exr" "$tmp/ref.exr")"
"$wp" render scenes/sun-sky.toml --quiet --resolution 320x180 --max-depth 1 --spp 16 --env-sampling uniform --tonemap reinhard -o "$out/sun-uniform-16spp.png" > /dev/null
"$wp" render scenes/sun-sky.toml --quiet --resolution 320x180 --max-depth 1 --spp 16 --env-sampling alias --tonemap reinhard -o "$out/sun-alias-16spp.png" > /dev/null
rm -rf "$tmp"
