#!/usr/bin/env bash
# The side-by-side with OpenVDB's vdb_render on the same work: a scene's density baked to a
# dense VDB grid, both rendered at the same resolution with the same camera and step, one light
# (the scene's first, as a direction from look_at: vdb_render's lights are directional),
# shadowed single scattering. Both times are of the whole command (start, read, render, write).
# Installs libopenvdb-tools and python3-openvdb if missing.
# Usage: bench/vdb_compare.sh [STEP=0.01] [SCENE=scenes/demo.toml] [VOXEL=0.02] [WIDTH=1280] [HEIGHT=720]
#   (after `make`; the cloud bank of issue 12: python3 bench/cloud_bank.py 3000 DIR, then
#   bench/vdb_compare.sh 0.01 DIR/bank_3000.toml 0.01 320 180)
set -euo pipefail
step=${1:-0.01}
scene=${2:-scenes/demo.toml}
voxel=${3:-0.02}
width=${4:-1280}
height=${5:-720}
cd "$(dirname "$0")/.."
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for p in libopenvdb-tools python3-openvdb python3-numpy; do
  dpkg-query -W -f='${Status}' $p 2>/dev/null | grep -q "install ok installed" || missing="${missing:-} $p"
done
if [ -n "${missing:-}" ]; then
  sudo=$([ "$(id -u)" -eq 0 ] || echo sudo)
  $sudo apt-get install -y -qq $missing >/dev/null
fi

# The grid: our density at voxel centres, then a FloatGrid through Debian's pyopenvdb.
read -r nx ny nz ox oy oz < <(build/pyroclast_dense_density "$scene" $voxel "$out/d.raw")
/usr/bin/python3 bench/vdb_from_dense.py "$out/d.raw" "$nx" "$ny" "$nz" "$ox" "$oy" "$oz" $voxel "$out/grid.vdb" >/dev/null
rm "$out/d.raw"

# The scene's camera: vdb_render's -fov is horizontal, 2·atan(tan(fov/2)·width/height) (65.8°
# for the demo). The first light's direction from look_at and its colour. Extinction 1 per
# unit density (our κ = 1, which the scenes keep), -gain 0, the same 1e-4 cutoff.
read -r cam look up hfov light < <(python3 - "$scene" "$width" "$height" <<'PY'
import math, sys, tomllib
s = tomllib.load(open(sys.argv[1], "rb"))
w, h = int(sys.argv[2]), int(sys.argv[3])
c = s.get("camera", {})
pos, look = c.get("position", [0, 0, 0]), c.get("look_at", [0, 0, -1])
up, fov = c.get("up", [0, 1, 0]), c.get("fov", 60)
l = s["light"][0]
d = [l["position"][i] - look[i] for i in range(3)]
n = math.sqrt(sum(x * x for x in d))
col = l.get("color", [1, 1, 1])
j = lambda v: ",".join(f"{x:.6g}" for x in v)
hfov = 2 * math.degrees(math.atan(math.tan(math.radians(fov / 2)) * w / h))
print(j(pos), j(look), j(up), f"{hfov:.4f}", j([x / n for x in d] + col))
PY
)
# The other lights black: the light vdb_render has alone.
others=$(python3 -c "import sys, tomllib; n = len(tomllib.load(open(sys.argv[1], 'rb'))['light']); print(' '.join(f'--set light.{i}.color=[0,0,0]' for i in range(2, n + 1)))" "$scene")
vstep=$(python3 -c "print($step / $voxel)")
# vdb_render applies its coefficients per voxel of path (RayTracer.h: exp(-sigma·rho·step) with
# the step in voxels), so κ = 1 per world unit is sigma = κ·voxel per voxel.
sigma=$(python3 -c "print(1.0 * $voxel)")
start=$(date +%s.%N)
vdb_render "$out/grid.vdb" "$out/vdb.exr" -res "${width}x${height}" -translate "$cam" -lookat "$look" -up "$up" \
  -fov "$hfov" -step "$vstep" -shadowstep "$vstep" -absorb 0,0,0 -scatter "$sigma","$sigma","$sigma" \
  -light "$light" -gain 0 -cutoff 0.0001 -cpus 0
tv=$(python3 -c "import time; print($(date +%s.%N) - $start)")
start=$(date +%s.%N)
build/pyroclast render "$scene" -o "$out/pyroclast.exr" -q --set image.width="$width" --set image.height="$height" \
  --set march.step="$step" $others
tp=$(python3 -c "import time; print($(date +%s.%N) - $start)")
printf '%s, %sx%s, step %s (%s voxels): vdb_render %.2f s, pyroclast %.2f s: pyroclast %.1fx faster\n' \
  "$scene" "$width" "$height" "$step" "$vstep" "$tv" "$tp" "$(python3 -c "print($tv/$tp)")"
if [ -n "${KEEP:-}" ]; then cp "$out/vdb.exr" "$out/pyroclast.exr" "$KEEP"/; fi
