#!/usr/bin/env bash
# Scale: the cloud banks of bench/cloud_bank.py (N puffs holding the volume of three unit puffs,
# the demo's camera at z = 9 and its two lights), rendered with the default light cache and with
# shadows = "exact": time, peak memory, the cache's layout per light, and the largest pixel
# difference as a percentage of the exact image's brightest value.
# Usage: bench/scale.sh [WIDTH=160] [HEIGHT=90] [STEP=0.01] [N...=3 300 3000]
#   (from the repository root, after `make`; EXACT=0 skips the exact renders)
set -euo pipefail
width=${1:-160}
height=${2:-90}
step=${3:-0.01}
shift $(( $# < 3 ? $# : 3 ))
counts=("$@")
[ ${#counts[@]} -gt 0 ] || counts=(3 300 3000)
bin=${PYROCLAST:-build/pyroclast}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

render() { # scene output stats extra...
  local scene=$1 image=$2 stats=$3
  shift 3
  /usr/bin/time -f %M -o "$stats.mem" "$bin" render "$scene" -o "$image" -q --stats "$stats" \
    --set image.width="$width" --set image.height="$height" --set march.step="$step" "$@"
}
field() { python3 -c 'import json,sys; v=json.load(open(sys.argv[1]))[sys.argv[2]]; print("/".join(v) if isinstance(v, list) else v)' "$1" "$2"; }

echo "| puffs | size | step | cached s | peak MB | layout | exact s | exact peak MB | exact/cached | largest difference |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for n in "${counts[@]}"; do
  python3 bench/cloud_bank.py "$n" "$out"
  scene="$out/bank_$n.toml"
  render "$scene" "$out/c.exr" "$out/c.json"
  tc=$(field "$out/c.json" seconds)
  mc=$(( $(cat "$out/c.json.mem") / 1024 ))
  layout=$(field "$out/c.json" light_cache_layout)
  if [ "${EXACT:-1}" = 1 ]; then
    render "$scene" "$out/e.exr" "$out/e.json" --set march.shadows=exact
    te=$(field "$out/e.json" seconds)
    me=$(( $(cat "$out/e.json.mem") / 1024 ))
    diff=$( (oiiotool "$out/e.exr" "$out/c.exr" --diff 2>&1 || true) | awk '/Max error/ {print $4}')
    bright=$(oiiotool --stats "$out/e.exr" | awk '/Stats Max:/ {m=$3; for (i=4;i<=5;i++) if ($i>m) m=$i; print m}')
    pct=$(python3 -c "print(f'{100 * ${diff:-0} / $bright:.2f}%')")
    ratio=$(python3 -c "print(f'{$te / $tc:.2f}')")
  else
    te=-; me=-; ratio=-; pct=-
  fi
  printf '| %s | %sx%s | %s | %.2f | %s | %s | %.5s | %s | %s | %s |\n' "$n" "$width" "$height" "$step" "$tc" "$mc" \
    "$layout" "$te" "$me" "$ratio" "$pct"
done
