#!/usr/bin/env bash
# Cost of format 5's looks on the demo at 1280x720, Δs = Δs' = 0.01 (issue 14's targets): CPU
# seconds of the demo's two point lights against a sun and a sky (scenes/sunsky.toml: ≤ 2.5×)
# and against anisotropic phases (under 5%: one g = 0.6 for every puff, and the mixture of
# g = 0.6, 0.3 and 0), medians of REPEAT interleaved runs, and the sky cache's samples and memory.
# Usage: bench/looks.sh [REPEAT=5]   (after `make`)
set -euo pipefail
repeat=${1:-5}
bin=${PYROCLAST:-build/pyroclast}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
field() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])' "$1" "$2"; }
cpu() { # CPU seconds (user + system) of one render: scene, then --set options
  local scene=$1
  shift
  /usr/bin/time -f '%U %S' -o "$out/t" "$bin" render "$scene" -q -o "$out/i.exr" --stats "$out/s.json" \
    --set image.width=1280 --set image.height=720 --set march.step=0.01 --set march.shadow_step=0.01 "$@"
  awk '{print $1 + $2}' "$out/t"
}
# The demo in scene format 5, where puffs have phases.
sed 's/^format = .*/format = 5/' scenes/demo.toml >"$out/demo5.toml"
g6=(--set puff.1.anisotropy=0.6 --set puff.2.anisotropy=0.6 --set puff.3.anisotropy=0.6)
mix=(--set puff.1.anisotropy=0.6 --set puff.2.anisotropy=0.3)
points=() shared=() mixture=() sky=()
for ((r = 0; r < repeat; ++r)); do
  points+=("$(cpu "$out/demo5.toml")")
  shared+=("$(cpu "$out/demo5.toml" "${g6[@]}")")
  mixture+=("$(cpu "$out/demo5.toml" "${mix[@]}")")
  sky+=("$(cpu scenes/sunsky.toml)")
done
p=$(median "${points[@]}") g=$(median "${shared[@]}") x=$(median "${mixture[@]}") s=$(median "${sky[@]}")
ratio() { python3 -c "print(f'{$1 / $2:.3f}')"; }
echo "| scene | CPU s (median of $repeat) | ratio |"
echo "|---|---|---|"
echo "| demo: two point lights | $p | 1 |"
echo "| demo, every puff g = 0.6 | $g | $(ratio "$g" "$p") |"
echo "| demo, g = 0.6 / 0.3 / 0 | $x | $(ratio "$x" "$p") |"
echo "| sunsky: a sun and a sky | $s | $(ratio "$s" "$p") |"
echo "sky cache: $(field "$out/s.json" sky_cache_samples) samples, $(field "$out/s.json" sky_cache_bytes) bytes"
