#!/usr/bin/env bash
# Whole-render benchmark: the demo and the assignment scenes at 300×300 and 1280×720.
# Prints a Markdown table (median of REPEAT runs each) for bench/RESULTS.md.
# Usage: bench/render.sh [REPEAT=1] [THREADS=0]   (run from the repository root, after `make`)
set -euo pipefail
repeat=${1:-1}
threads=${2:-0}
bin=${PYROCLAST:-build/pyroclast}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

echo "| scene | size | lighting | median s | camera samples | shadow samples | Msamples/s |"
echo "|---|---|---|---|---|---|---|"
for scene in demo assignment_rgb assignment_three_red assignment_three_red_fine; do
  for size in 300x300 1280x720; do
    w=${size%x*}
    h=${size#*x}
    for i in $(seq "$repeat"); do
      "$bin" render "scenes/$scene.toml" -o "$out/img.exr" -q --threads "$threads" \
        --set image.width="$w" --set image.height="$h" --stats "$out/$i.json"
    done
    python3 - "$scene" "$size" "$out" "$repeat" <<'PY'
import json, statistics, sys
scene, size, out, repeat = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
runs = [json.load(open(f"{out}/{i}.json")) for i in range(1, repeat + 1)]
t = statistics.median(r["seconds"] for r in runs)
r = runs[0]
lighting = "lit" if r["shadow_samples"] else "emissive"
rate = (r["camera_samples"] + r["shadow_samples"]) / t / 1e6
print(f"| {scene} | {size} | {lighting} | {t:.2f} | {r['camera_samples']:.3g} | {r['shadow_samples']:.3g} | {rate:.1f} |")
PY
  done
done
