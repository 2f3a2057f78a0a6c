#!/usr/bin/env bash
# Speed of lit rendering (the speed issue's figures), on the demo scene:
#  1. cached shadows at 1280x720 as the step halves (should roughly double, not quadruple);
#  2. shadows "exact" vs "cached" at 1280x720, Δs = 0.01: time ratio (one exact render of 40 s
#     against the median of REPEAT cached ones) and largest pixel difference;
#  3. 1 vs 2 threads, emissive and lit, 1280x720, Δs = 0.01: medians of REPEAT interleaved runs
#     (a 640x360 emissive render takes 0.2 s, short enough for this shared machine to scatter it).
# Usage: bench/speed.sh [REPEAT=5]   (after `make`; needs oiiotool, from openimageio-tools)
set -euo pipefail
repeat=${1:-5}
bin=${PYROCLAST:-build/pyroclast}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

seconds() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["seconds"])' "$1"; }
field() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])' "$1" "$2"; }
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
render() { "$bin" render scenes/demo.toml -q "$@"; }
big=(--set image.width=1280 --set image.height=720)

echo "## 1. Cached lit demo, 1280x720, as the step halves"
echo "| step | s | camera samples | shadow samples | cache samples | cache MB |"
echo "|---|---|---|---|---|---|"
for step in 0.02 0.01 0.005; do
  render -o "$out/s.exr" "${big[@]}" --set march.step=$step --stats "$out/s.json"
  printf '| %s | %.2f | %.3g | %.3g | %.3g | %.1f |\n' "$step" "$(seconds "$out/s.json")" \
    "$(field "$out/s.json" camera_samples)" "$(field "$out/s.json" shadow_samples)" \
    "$(field "$out/s.json" light_cache_samples)" \
    "$(python3 -c "print($(field "$out/s.json" light_cache_bytes) / 1e6)")"
done

echo
echo "## 2. Exact vs cached shadows, 1280x720, step 0.01 (cached: median of $repeat runs)"
render -o "$out/exact.exr" "${big[@]}" --set march.step=0.01 --set march.shadows=exact --stats "$out/e.json"
cached=()
for i in $(seq "$repeat"); do
  render -o "$out/cached.exr" "${big[@]}" --set march.step=0.01 --stats "$out/c.json"
  cached+=("$(seconds "$out/c.json")")
done
te=$(seconds "$out/e.json"); tc=$(median "${cached[@]}")
maxdiff=$( (oiiotool "$out/exact.exr" "$out/cached.exr" --diff 2>&1 || true) | awk "/Max error/ {print \$4}")
brightest=$(oiiotool --stats "$out/exact.exr" | awk '/Stats Max:/ {m=$3; for (i=4;i<=5;i++) if ($i>m) m=$i; print m}')
printf 'exact %.1f s, cached %.2f s: %.1fx faster; largest difference %s = %.2f%% of the brightest value %s\n' \
  "$te" "$tc" "$(python3 -c "print($te/$tc)")" "$maxdiff" "$(python3 -c "print(100*$maxdiff/$brightest)")" "$brightest"

echo
echo "## 3. Threads, 1280x720, step 0.01 (median of $repeat interleaved runs)"
for lighting in emissive lit; do
  one=(); two=()
  for i in $(seq "$repeat"); do
    render -o "$out/t.exr" "${big[@]}" --set march.step=0.01 --set march.lighting=$lighting --threads 1 --stats "$out/1.json"
    one+=("$(seconds "$out/1.json")")
    render -o "$out/t.exr" "${big[@]}" --set march.step=0.01 --set march.lighting=$lighting --threads 2 --stats "$out/2.json"
    two+=("$(seconds "$out/2.json")")
  done
  m1=$(median "${one[@]}"); m2=$(median "${two[@]}")
  printf '%s: 1 thread %.2f s, 2 threads %.2f s: %.2fx\n' "$lighting" "$m1" "$m2" "$(python3 -c "print($m1/$m2)")"
done
