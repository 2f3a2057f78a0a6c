#!/usr/bin/env bash
# The command line as a user meets it: exit statuses, messages, and no partial output files.
# Usage: cli_test.sh PATH/TO/pyroclast
set -u
bin=$1
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
failures=0

fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

# expect STATUS DESCRIPTION -- COMMAND...: runs it, stderr to $dir/err, checks the status.
expect() {
  local want=$1 what=$2; shift 3
  "$@" >"$dir/out" 2>"$dir/err"
  local got=$?
  [ "$got" -eq "$want" ] || fail "$what: exit $got, expected $want; stderr: $(head -c 400 "$dir/err")"
}
err_has() { grep -qF -- "$1" "$dir/err" || fail "stderr lacks '$1': $(head -c 400 "$dir/err")"; }
out_has() { grep -qF -- "$1" "$dir/out" || fail "stdout lacks '$1'"; }
no_file() { [ ! -e "$1" ] || fail "$1 exists"; ! ls -a "$(dirname "$1")" | grep -q '\.tmp$' || fail "temporary file left in $(dirname "$1")"; }

forever=(--set march.step=1e-9 -q) # a render that would take hours

cat >"$dir/scene.toml" <<'TOML'
# a small lit scene
[image]
width = 48
height = 32
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]
[march]
step = 0.05
[[light]]
position = [3, 4, 3]
[[puff]]
center = [0, 0, 0]
color = [1, 0.6, 0.3]
TOML

cat >"$dir/bad.toml" <<'TOML'
[image]
width = 48
[march]
stpe = 0.05
TOML

expect 0 "--help" -- "$bin" --help
out_has "render"
expect 0 "--version" -- "$bin" --version
out_has "pyroclast 0."
expect 2 "no subcommand" -- "$bin"
expect 2 "unknown option" -- "$bin" render "$dir/scene.toml" -o "$dir/a.png" --bogus
expect 2 "negative threads" -- "$bin" render "$dir/scene.toml" -o "$dir/a.png" --threads -1
err_has "pyroclast: error: --threads: Value -1 not in range 0 to 4096"
no_file "$dir/a.png"
expect 2 "misspelt subcommand" -- "$bin" rendr "$dir/scene.toml"
err_has "unknown subcommand 'rendr'; did you mean 'render'?"
# keys: the key table, whole or one table's; a misspelt table is named.
expect 0 "keys" -- "$bin" keys march
out_has "  step: number > 0; default 0.02"
out_has "  scattering: \"single\" or \"multiple\"; default \"single\"; format 5"
expect 0 "keys --markdown" -- "$bin" keys --markdown
out_has '| `[[puff]]` | `center` | [x, y, z] | required |'
expect 2 "keys of a misspelt table" -- "$bin" keys pufff
err_has "keys: unknown table 'pufff'; did you mean 'puff'?"
# serve: a missing scene or a bad port is refused before anything listens.
expect 2 "serve a missing scene" -- "$bin" serve "$dir/none.toml"
err_has "none.toml: cannot read scene file"
expect 2 "serve on a bad port" -- "$bin" serve "$dir/scene.toml" --port 70000
expect 2 "serve with no work allowed" -- "$bin" serve "$dir/scene.toml" --max-samples 0
err_has "max-samples"
expect 2 "serve without the package" -- env PYROCLAST_PYTHON=/nonexistent/python "$bin" serve "$dir/scene.toml"
err_has "serve: cannot start /nonexistent/python"
expect 2 "missing option" -- "$bin" render "$dir/scene.toml"
err_has "pyroclast: error: --output is required"

expect 2 "missing scene" -- "$bin" render "$dir/none.toml" -o "$dir/a.png"
err_has "none.toml: cannot read scene file"
no_file "$dir/a.png"

expect 2 "invalid scene" -- "$bin" render "$dir/bad.toml" -o "$dir/a.png"
err_has "bad.toml:4:1: unknown key 'stpe' in [march]; did you mean 'step'?"
no_file "$dir/a.png"

expect 2 "unknown extension" -- "$bin" render "$dir/scene.toml" -o "$dir/a.jpg"
err_has "unknown image extension '.jpg' (expected .png, .bmp, .exr)"
no_file "$dir/a.jpg"

expect 2 "missing output folder" -- "$bin" render "$dir/scene.toml" -o "$dir/nowhere/a.png"
err_has "does not exist"

expect 2 "--set unknown key" -- "$bin" render "$dir/scene.toml" -o "$dir/a.png" --set march.stp=0.01
err_has "option --set march.stp=0.01: unknown key 'stp' in [march]; did you mean 'step'?"
expect 2 "--set past the last entry" -- "$bin" check "$dir/scene.toml" --set puff.2.color=[1,0,0]
err_has "option --set puff.2.color=[1,0,0]: index 2 is past the last [[puff]] (the scene has 1)"
expect 2 "--set out of range" -- "$bin" check "$dir/scene.toml" --set march.step=-1
err_has "option --set march.step=-1: [march] step: must be > 0, got -1"
no_file "$dir/a.png"

for ext in png exr bmp; do
  expect 0 "render .$ext" -- "$bin" render "$dir/scene.toml" -o "$dir/a.$ext"
  [ -s "$dir/a.$ext" ] || fail "no $dir/a.$ext"
  err_has "48x32 in"
  err_has "camera samples"
  err_has "shadow samples"
done
err_has "render: 100%"   # stderr is no terminal here: plain lines

expect 0 "render with overrides, one thread, quiet" -- \
  "$bin" render "$dir/scene.toml" -o "$dir/one.png" --threads 1 --quiet --set puff.1.color=[0.2,0.4,1]
[ -s "$dir/err" ] && fail "--quiet printed: $(cat "$dir/err")"
expect 0 "render all threads" -- "$bin" render "$dir/scene.toml" -o "$dir/all.png" -q --set puff.1.color=[0.2,0.4,1]
cmp -s "$dir/one.png" "$dir/all.png" || fail "--threads 1 and 0 differ"
cmp -s "$dir/one.png" "$dir/a.png" && fail "--set puff.1.color had no effect"

expect 0 "--stats" -- "$bin" render "$dir/scene.toml" -o "$dir/s.exr" -q --stats "$dir/stats.json"
for key in '"camera_samples"' '"shadow_samples"' '"seconds"' '"samples_per_second"' '"width" : 48'; do
  grep -qF "$key" "$dir/stats.json" || fail "stats.json lacks $key: $(cat "$dir/stats.json")"
done

# No timestamp in any file: the same render a second later is the same bytes.
for ext in png exr; do
  sleep 1.1
  expect 0 "second render .$ext" -- "$bin" render "$dir/scene.toml" -o "$dir/b.$ext" -q
  cmp -s "$dir/a.$ext" "$dir/b.$ext" || fail "two renders of the same scene differ (.$ext)"
done

expect 0 "check" -- "$bin" check "$dir/scene.toml"
out_has "kappa = 1.0"
out_has "bounding radius"
out_has "shadow samples"
cp "$dir/out" "$dir/resolved.toml"
expect 0 "check of the resolved scene" -- "$bin" check "$dir/resolved.toml"
expect 2 "check of an invalid scene" -- "$bin" check "$dir/bad.toml"
# check is instant whatever the work it estimates (its own time, after the program's start),
# -q prints only warnings and errors, and a suspicious scene warns.
for case in "" "--set march.step=1e-9" "--set puff.1.amplitude=3 --set puff.1.octaves=16"; do
  # shellcheck disable=SC2086
  expect 0 "check $case" -- "$bin" check "$dir/scene.toml" $case
  took=$(sed -n 's/^# checked in \([0-9.]*\) s.*/\1/p' "$dir/out")
  python3 -c "import sys; sys.exit(0 if float('${took:-9}') < 0.2 else 1)" || fail "check $case took ${took:-?} s"
done
expect 0 "check -q" -- "$bin" check -q "$dir/scene.toml"
[ ! -s "$dir/out" ] && [ ! -s "$dir/err" ] || fail "check -q of a sound scene printed something"
: >"$dir/empty.toml"
expect 0 "check of an empty file" -- "$bin" check -q "$dir/empty.toml"
err_has "warning: the scene has no puffs, volumes or points"
expect 0 "check, camera inside" -- "$bin" check -q "$dir/scene.toml" --set camera.position=[0,0,0.5]
err_has "warning: the camera at [0, 0, 0.5] is inside the bounding sphere of puff 1"
expect 0 "render warns" -- "$bin" render "$dir/scene.toml" -o "$dir/w.png" -q --set march.step=0.6
err_has "warning: march.step = 0.6 is more than half of the smallest puff's radius"
expect 0 "preview warns" -- "$bin" preview "$dir/scene.toml" -o "$dir/w.png" -q --set light.1.position=[0,0,9]
err_has "warning: light 1 at [0, 0, 9] is behind the camera"

expect 0 "preview" -- "$bin" preview "$dir/scene.toml" -o "$dir/layout.png"
[ -s "$dir/layout.png" ] || fail "no layout.png"

# bake: an OpenVDB file with density and color grids where the puff is, and errors.
expect 0 "bake" -- "$bin" bake "$dir/scene.toml" -o "$dir/puff.vdb" --voxel-size 0.05
[ -s "$dir/puff.vdb" ] || fail "no puff.vdb"
err_has "active"
expect 2 "bake to a non-vdb extension" -- "$bin" bake "$dir/scene.toml" -o "$dir/puff.exr"
err_has "expected the extension .vdb"
no_file "$dir/puff.exr"
expect 2 "bake with a bad voxel size" -- "$bin" bake "$dir/scene.toml" -o "$dir/bad.vdb" --voxel-size -1
no_file "$dir/bad.vdb"
if command -v vdb_print >/dev/null; then
  vdb_print -l "$dir/puff.vdb" >"$dir/out" 2>&1 || fail "vdb_print cannot read the bake"
  out_has "density"
  out_has "color"
  out_has "fog volume"
fi

# [[volume]]: renders the bake; a missing file, grid or format are scene errors at the key.
cat >"$dir/volume.toml" <<TOML
format = 2
[image]
width = 48
height = 32
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]
[march]
step = 0.05
[[light]]
position = [3, 4, 3]
[[volume]]
file = "puff.vdb"
color = "color"
TOML
expect 0 "render a volume" -- "$bin" render "$dir/volume.toml" -o "$dir/volume.png" -q
[ -s "$dir/volume.png" ] || fail "no volume.png"
expect 0 "check a volume" -- "$bin" check "$dir/volume.toml"
out_has "active voxels"
sed 's/puff.vdb/nope.vdb/' "$dir/volume.toml" >"$dir/nope.toml"
expect 2 "missing VDB" -- "$bin" render "$dir/nope.toml" -o "$dir/v.png"
err_has "nope.toml:13:8: cannot open VDB file"
no_file "$dir/v.png"
expect 2 "missing VDB from --set" -- "$bin" render "$dir/volume.toml" -o "$dir/v.png" --set volume.1.file=nope.vdb
err_has "option --set volume.1.file=nope.vdb: cannot open VDB file"
expect 2 "missing grid" -- "$bin" render "$dir/volume.toml" -o "$dir/v.png" --set volume.1.grid=smoke
err_has "has no grid 'smoke'"
expect 2 "volume in format 1" -- "$bin" render "$dir/volume.toml" -o "$dir/v.png" --set format=1
err_has "needs scene format 2"

# Compositing: straight-alpha PNG, EXR layers, and their misuse.
expect 0 "--alpha" -- "$bin" render "$dir/scene.toml" -o "$dir/sprite.png" -q --alpha
[ -s "$dir/sprite.png" ] || fail "no sprite.png"
expect 0 "--aov" -- "$bin" render "$dir/scene.toml" -o "$dir/layers.exr" -q --aov depth,transmittance
if command -v oiiotool >/dev/null; then
  oiiotool --info -v "$dir/sprite.png" >"$dir/out" 2>&1
  out_has "4 channel"
  oiiotool --info -v "$dir/layers.exr" >"$dir/out" 2>&1
  out_has "depth.Z"
  out_has "transmittance.Y"
fi
expect 2 "--aov with a png" -- "$bin" render "$dir/scene.toml" -o "$dir/l.png" --aov depth
err_has "need an .exr output"
expect 2 "unknown --aov" -- "$bin" render "$dir/scene.toml" -o "$dir/l.exr" --aov normals
err_has "expected depth, transmittance"
expect 2 "--alpha with exr" -- "$bin" render "$dir/scene.toml" -o "$dir/l.exr" --alpha
no_file "$dir/l.exr"
no_file "$dir/l.png"

# Sequences: frame lists, # patterns, frames outside the range, --skip-existing, bad lists.
cat >"$dir/anim.toml" <<'TOML'
format = 3
[animation]
start = 1
end = 4
[image]
width = 24
height = 16
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]
[march]
step = 0.1
[[puff]]
center = { keys = [[1, [-0.5, 0, 0]], [4, [0.5, 0, 0]]] }
evolve = 1
loop = 4
TOML
mkdir -p "$dir/seq"
expect 0 "sequence" -- "$bin" render "$dir/anim.toml" -o "$dir/seq/f.####.exr" --frames 1-6
err_has "skipping 2 frame(s) outside the scene's range 1-4: 5, 6"
for f in 0001 0002 0003 0004; do [ -s "$dir/seq/f.$f.exr" ] || fail "no frame $f"; done
[ ! -e "$dir/seq/f.0005.exr" ] || fail "frame 5 is outside the range"
cmp -s "$dir/seq/f.0001.exr" "$dir/seq/f.0002.exr" && fail "frames 1 and 2 are the same"
# Two machines share the folder (a farm's): temporaries are .NAME.HOST.PID.tmp, and
# --skip-existing removes only those it can prove dead: this host's with no such process, and
# anyone's older than an hour. Another host's fresh temporary may be a frame being written.
host=$(hostname | tr -c 'A-Za-z0-9\n-' '_')
touch "$dir/seq/.f.0003.exr.$host.999999.tmp" "$dir/seq/.f.0003.exr.otherhost.999999.tmp" \
  "$dir/seq/.f.0004.exr.otherhost.424242.tmp"
touch -d '2 hours ago' "$dir/seq/.f.0004.exr.otherhost.424242.tmp"
rm "$dir/seq/f.0002.exr"
expect 0 "skip existing" -- "$bin" render "$dir/anim.toml" -o "$dir/seq/f.####.exr" --frames 1-4 --skip-existing
err_has "f.0001.exr exists, skipped"
[ -s "$dir/seq/f.0002.exr" ] || fail "the missing frame was not rendered"
[ ! -e "$dir/seq/.f.0003.exr.$host.999999.tmp" ] || fail "this host's dead render's temporary was left"
[ -e "$dir/seq/.f.0003.exr.otherhost.999999.tmp" ] || fail "another host's recent temporary was removed"
[ ! -e "$dir/seq/.f.0004.exr.otherhost.424242.tmp" ] || fail "an hour-old temporary was left"
rm -f "$dir/seq/.f.0003.exr.otherhost.999999.tmp"
expect 2 "bad frame list" -- "$bin" render "$dir/anim.toml" -o "$dir/seq/f.####.exr" --frames 4-1
err_has "--frames: '4-1'"
expect 2 "sequence without #" -- "$bin" render "$dir/anim.toml" -o "$dir/seq/f.exr" --frames 1-2
err_has "need a # run"
expect 2 "# without --frames" -- "$bin" render "$dir/anim.toml" -o "$dir/seq/g.####.exr"
err_has "needs --frames"
no_file "$dir/seq/g.####.exr"
expect 2 "empty --frames" -- "$bin" render "$dir/anim.toml" -o "$dir/seq/g.####.exr" --frames ''
err_has "--frames: empty frame list"
no_file "$dir/seq/g.####.exr"
expect 2 "over a million frames in all" -- "$bin" render "$dir/anim.toml" -o "$dir/seq/g.####.exr" \
  --frames 1-600000,600001-1200000
err_has "more than 1000000 frames"

# The output is checked before any work (a render that would take hours fails at once): a
# folder, a folder that takes no new file (with the system's reason), a missing folder. The
# limit is far below the hours of work and far above a start-up under ASan on a slow machine
# (CI measured 1.0-1.1 s there, so a 1 s limit failed on a correct binary).
before_work() {
  local what=$1 message=$2; shift 3
  local t0 t1
  t0=$(date +%s%N)
  expect 2 "$what" -- "$@"
  t1=$(date +%s%N)
  err_has "$message"
  [ $(((t1 - t0) / 1000000)) -lt 20000 ] || fail "$what: failed after $(((t1 - t0) / 1000000)) ms, not before the work"
}
mkdir -p "$dir/out.exr" "$dir/out.vdb" "$dir/locked"
before_work "output is a folder" "out.exr: is a folder" -- "$bin" render "$dir/scene.toml" -o "$dir/out.exr" "${forever[@]}"
if [ "$(id -u)" -eq 0 ]; then locked=/sys; else chmod 555 "$dir/locked"; locked=$dir/locked; fi
before_work "unwritable folder" "cannot write in folder '$locked': Permission denied" -- \
  "$bin" render "$dir/scene.toml" -o "$locked/x.exr" "${forever[@]}"
# A bake of this scene takes well under a second, so only its message and status are checked.
expect 2 "bake into a folder" -- "$bin" bake "$dir/scene.toml" -o "$dir/out.vdb"
err_has "is a folder"
before_work "missing folder" "folder '$dir/none' does not exist" -- \
  "$bin" render "$dir/scene.toml" -o "$dir/none/x.exr" "${forever[@]}"
chmod 755 "$dir/locked"

# Flipbook: a sheet with alpha and its JSON layout.
expect 0 "flipbook" -- "$bin" flipbook "$dir/anim.toml" -o "$dir/sheet.png" --frames 1-3 --tile 16
[ -s "$dir/sheet.png" ] || fail "no sheet.png"
grep -q '"columns" : 2' "$dir/sheet.json" || fail "sheet.json: $(cat "$dir/sheet.json")"
grep -q '"rows" : 2' "$dir/sheet.json" || fail "sheet.json rows"
grep -q '"tile_width" : 16' "$dir/sheet.json" || fail "sheet.json tile"
# Every other frame at the scene's 24 fps plays at 12.
expect 0 "flipbook of a stride" -- "$bin" flipbook "$dir/anim.toml" -o "$dir/stride.png" --frames 1-4:2 --tile 8
grep -q '"fps" : 12' "$dir/stride.json" || fail "a stride of 2 at 24 fps: $(grep fps "$dir/stride.json")"
expect 0 "bake outside the range" -- "$bin" bake "$dir/anim.toml" -o "$dir/late.vdb" --frame 99 --voxel-size 0.1 -q
err_has "warning: --frame 99 is outside the scene's range 1-4"
expect 2 "flipbook grid too small" -- "$bin" flipbook "$dir/anim.toml" -o "$dir/s2.png" --frames 1-4 --grid 1x3
err_has "has 3 cells for 4 frames"
no_file "$dir/s2.png"

# Signals: SIGINT and SIGTERM stop any work at once (the loops poll every batch of samples, not
# every tile), exit 128 + the signal (130, 143) and leave no file, not even a temporary.
# stopped SIGNAL STATUS OUTPUT -- COMMAND...: starts the command (work for hours), signals it
# a second after it catches SIGINT and SIGTERM (/proc's SigCgt: a sanitizer build on a loaded
# machine can take seconds to reach main, and a background job of this shell inherits SIGINT
# ignored until then), and checks that it stopped within 10 s (a batch takes milliseconds), its
# status and the file.
stopped() {
  local sig=$1 want=$2 out=$3; shift 4
  "$@" >/dev/null 2>"$dir/err" &
  local pid=$!
  for _ in $(seq 200); do
    local caught
    caught=$(awk '/^SigCgt:/ { print $2 }' "/proc/$pid/status" 2>/dev/null)
    # SIGINT is bit 1 (0x2), SIGTERM bit 14 (0x4000).
    [ -n "$caught" ] && (( (16#$caught & 0x4002) == 0x4002 )) && break
    sleep 0.1
  done
  sleep 1
  kill -"$sig" $pid
  for _ in $(seq 100); do kill -0 $pid 2>/dev/null || break; sleep 0.1; done
  if kill -0 $pid 2>/dev/null; then
    fail "$* still ran 10 s after SIG$sig"
    kill -KILL $pid
  fi
  wait $pid
  local got=$?
  [ "$got" -eq "$want" ] || fail "$* after SIG$sig: exit $got, expected $want; stderr: $(head -c 300 "$dir/err")"
  err_has "interrupted"
  [ -z "$out" ] || no_file "$out"
}
stopped INT 130 "$dir/big.exr" -- "$bin" render "$dir/scene.toml" -o "$dir/big.exr" "${forever[@]}"
stopped TERM 143 "$dir/big.exr" -- "$bin" render "$dir/scene.toml" -o "$dir/big.exr" "${forever[@]}"
stopped TERM 143 "$dir/big.exr" -- "$bin" render "$dir/scene.toml" -o "$dir/big.exr" -q \
  --set image.samples=1024 --set march.shadows=exact --set image.width=400 --set image.height=400
# The light cache's set-up: a 16-octave puff's maps and a window of fine rays over it.
stopped TERM 143 "$dir/big.exr" -- "$bin" render "$dir/scene.toml" -o "$dir/big.exr" -q --set puff.1.octaves=16 \
  --set puff.1.amplitude=3 --set puff.1.frequency=40 --set image.width=1600 --set image.height=1600
stopped INT 130 "$dir/big.vdb" -- "$bin" bake "$dir/scene.toml" -o "$dir/big.vdb" --voxel-size 0.002
stopped TERM 143 "$dir/book.png" -- "$bin" flipbook "$dir/scene.toml" -o "$dir/book.png" --frames 1-4 "${forever[@]}"
stopped TERM 143 "$dir/pre.png" -- "$bin" preview "$dir/scene.toml" -o "$dir/pre.png" --set image.width=4000 \
  --set image.height=4000
# A damaged points file (found by fuzz_points_vdb) on which OpenVDB's reader loops for minutes,
# where nothing can poll: the process ends kStopGrace after the signal all the same.
cp "$(dirname "$0")/../../fuzz/upstream/points_vdb-read-loops.vdb" "$dir/loops.vdb"
printf 'format = 4\n[[points]]\nfile = "loops.vdb"\n' >"$dir/loops.toml"
stopped TERM 143 "$dir/loops.png" -- "$bin" render "$dir/loops.toml" -o "$dir/loops.png"

# Points (format 4): a particle file per frame, check's report, bad files, memory.
mkdir -p "$dir/pts"
printf 'x,y,z,radius,vx\n-0.6,0,0,0.5,1\n0.6,0.1,0,0.4,2\n' >"$dir/pts/p.0001.csv"
printf 'x,y,z\n0,0,0\n' >"$dir/pts/p.0002.csv"
cat >"$dir/pts/points.toml" <<'TOML'
format = 4
[animation]
start = 1
end = 3
[image]
width = 32
height = 24
[camera]
position = [0, 0, 5]
[march]
step = 0.05
[[light]]
position = [3, 4, 3]
[[points]]
file = "p.####.csv"
TOML
expect 0 "check a points scene" -- "$bin" check "$dir/pts/points.toml"
out_has "2 points (puffs 1-2)"
out_has "ignored columns: vx"
out_has "memory:"
out_has "p.####.csv"
expect 0 "render a points sequence" -- "$bin" render "$dir/pts/points.toml" -o "$dir/pts/o.####.png" --frames 1-2 -q
[ -f "$dir/pts/o.0001.png" ] && [ -f "$dir/pts/o.0002.png" ] || fail "points sequence: frames missing"
expect 0 "bake a points frame" -- "$bin" bake "$dir/pts/points.toml" -o "$dir/pts/p.vdb" --frame 2 -q
expect 0 "preview a points scene" -- "$bin" preview "$dir/pts/points.toml" -o "$dir/pts/layout.png" -q
expect 2 "points frame without a file" -- "$bin" render "$dir/pts/points.toml" -o "$dir/pts/o3.png" --frames 3
no_file "$dir/pts/o3.png"
printf 'x,y,z\n0,0,0\n1,2\n' >"$dir/pts/p.0001.csv"
expect 2 "short row" -- "$bin" render "$dir/pts/points.toml" -o "$dir/pts/bad.png"
err_has "p.0001.csv:3:4: expected 3 fields as in the header, got 2"
no_file "$dir/pts/bad.png"
sed -i 's/^format = 4/format = 3/' "$dir/pts/points.toml"
expect 2 "points in format 3" -- "$bin" check "$dir/pts/points.toml"
err_has "write format = 4"
sed -i 's/^format = 3/format = 4/' "$dir/pts/points.toml"
# ASan reserves terabytes of shadow memory: a sanitizer build cannot start under ulimit -v, so
# there the address-space cases are skipped, and say so.
if (bash -c "ulimit -v 2000000; exec \"\$0\" --version" "$bin") >/dev/null 2>&1; then
  limits=1
else
  limits=0
  echo "cli_test: skipping the ulimit -v cases: $bin cannot start under an address-space limit"
fi

if [ $limits = 1 ]; then
# A million rows would need about 5 GB rendered: under a 2 GB address-space limit the count is
# refused with its estimate before any row is read.
python3 -c "print('x,y,z'); print('0,0,0\n' * 1000000, end='')" >"$dir/pts/p.0001.csv"
expect 2 "points that cannot fit" -- bash -c "ulimit -v 2000000; exec \"\$0\" render \"\$1\" -o \"\$2\"" \
  "$bin" "$dir/pts/points.toml" "$dir/pts/big.png"
err_has "points would need"
no_file "$dir/pts/big.png"

# Memory: every command checks its estimate against what this process may really use (here an
# address-space limit, as a farm's job slot sets one) before any work, and says both.
for cmd in render preview flipbook; do
  expect 2 "$cmd too large for ulimit -v" -- bash -c "ulimit -v 1500000; exec \"\$0\" $cmd \"\$1\" -o \"\$2\" \
    --set image.width=8000 --set image.height=8000" "$bin" "$dir/scene.toml" "$dir/huge.png"
  err_has "needs"
  err_has "the address-space limit (ulimit -v) leaves"
  no_file "$dir/huge.png"
done
# A lit render whose light cache would not fit what is left plans around it and renders.
expect 0 "light cache within ulimit -v" -- bash -c "ulimit -v 700000; exec \"\$0\" render \"\$1\" -o \"\$2\" -q \
  --stats \"\$3\"" "$bin" "$dir/scene.toml" "$dir/small.png" "$dir/small.json"
[ -s "$dir/small.png" ] || fail "no image under ulimit -v 700000"
fi

if [ $failures -gt 0 ]; then
  echo "$failures failures"
  exit 1
fi
echo "all command-line checks passed"
