#!/usr/bin/env bash
# The side-by-side with OpenVDB's vdb_render on the same work: the demo's density baked to a
# VDB grid (voxel 0.02), both rendered at 1280x720 with the same camera and step, one light,
# shadowed single scattering. Both times are of the whole command (start, read, render, write).
# Installs libopenvdb-tools and python3-openvdb if missing.
# Usage: bench/vdb_compare.sh [STEP=0.01]   (after `make`)
set -euo pipefail
step=${1:-0.01}
voxel=0.02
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
read -r nx ny nz ox oy oz < <(build/pyroclast_dense_density scenes/demo.toml $voxel "$out/d.raw")
/usr/bin/python3 bench/vdb_from_dense.py "$out/d.raw" "$nx" "$ny" "$nz" "$ox" "$oy" "$oz" $voxel "$out/demo.vdb" >/dev/null

# The demo's camera: vdb_render's -fov is horizontal: 2·atan(tan(40°/2)·1280/720) = 65.8°.
# One light, the key light's direction from the scene's middle; vdb_render's light is
# directional. Extinction 1 per unit density (our κ = 1), -gain 0, the same 1e-4 cutoff.
vstep=$(python3 -c "print($step / $voxel)")
# vdb_render applies its coefficients per voxel of path (RayTracer.h: exp(-sigma·rho·step) with
# the step in voxels), so κ = 1 per world unit is sigma = κ·voxel per voxel.
sigma=$(python3 -c "print(1.0 * $voxel)")
start=$(date +%s.%N)
vdb_render "$out/demo.vdb" "$out/vdb.exr" -res 1280x720 -translate 0,0.6,8 -lookat 0,0.3,0 -up 0,1,0 \
  -fov 65.8 -step "$vstep" -shadowstep "$vstep" -absorb 0,0,0 -scatter "$sigma","$sigma","$sigma" \
  -light 0.59,0.66,0.46,1,0.85,0.65 -gain 0 -cutoff 0.0001 -cpus 0
tv=$(python3 -c "import time; print($(date +%s.%N) - $start)")
start=$(date +%s.%N)
build/pyroclast render scenes/demo.toml -o "$out/pyroclast.exr" -q --set image.width=1280 --set image.height=720 \
  --set march.step="$step" --set 'light.2.color=[0,0,0]'
tp=$(python3 -c "import time; print($(date +%s.%N) - $start)")
printf 'step %s (%s voxels): vdb_render %.2f s, pyroclast %.2f s: pyroclast %.1fx faster\n' \
  "$step" "$vstep" "$tv" "$tp" "$(python3 -c "print($tv/$tp)")"
if [ -n "${KEEP:-}" ]; then cp "$out/vdb.exr" "$out/pyroclast.exr" "$KEEP"/; fi
