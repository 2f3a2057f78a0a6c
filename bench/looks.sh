#!/usr/bin/env bash
# Cost of format 5's looks on the demo at 1280x720, Δs = Δs' = 0.01 (issue 14's targets): CPU
# seconds of the demo's two point lights against a sun and a sky (scenes/sunsky.toml: ≤ 2.5×),
# medians of REPEAT interleaved runs, and the sky cache's samples and memory.
# Usage: bench/looks.sh [REPEAT=5]   (after `make`)
set -euo pipefail
repeat=${1:-5}
bin=${PYROCLAST:-build/pyroclast}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
field() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])' "$1" "$2"; }
cpu() { # CPU seconds (user + system) of one render
  /usr/bin/time -f '%U %S' -o "$out/t" "$bin" render "$1" -q -o "$out/i.exr" --stats "$out/s.json" \
    --set image.width=1280 --set image.height=720 --set march.step=0.01 --set march.shadow_step=0.01
  awk '{print $1 + $2}' "$out/t"
}
points=() sky=()
for ((r = 0; r < repeat; ++r)); do
  points+=("$(cpu scenes/demo.toml)")
  sky+=("$(cpu scenes/sunsky.toml)")
done
p=$(median "${points[@]}") s=$(median "${sky[@]}")
echo "| scene | CPU s (median of $repeat) | ratio |"
echo "|---|---|---|"
echo "| demo: two point lights | $p | 1 |"
printf '| sunsky: a sun and a sky | %s | %.2f |\n' "$s" "$(python3 -c "print($s / $p)")"
echo "sky cache: $(field "$out/s.json" sky_cache_samples) samples, $(field "$out/s.json" sky_cache_bytes) bytes"
