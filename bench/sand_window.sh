#!/bin/sh
# bench/sand_window.sh (make bench-sand-window; not part of make bench, it
# takes about 16 minutes, 15 of them the off run's timeout): sand's active window on a real DEM.  A point
# source of 1e4 m3/s in a valley bottom of a 1024 x 1024 crop of the SRTM
# tile N44W072 (../shared/data/dem, 3 arc-seconds, about 66 x 93 m cells),
# 24 steps of 1 h: a pile of about 15 cells' radius (the crop's window
# and the source's centre are fixed below).  Runs the job RUNS
# times (default 3) with solver.window: auto and reports the median wall
# and CPU time, the steps not converged and the outer iterations (which are not
# noisy), then once with solver.window: off under --timeout TIMEOUT_OFF
# (default 900 s) and reports how many steps it finished.  TOLERANCE sets
# solver.tolerance (default: the job's default, 1e-3); REFERENCE names a
# depth.tif of the same job solved more tightly, and the windowed run's
# largest difference from it is reported.  Skips (exit 77)
# without the shared data.  Output in $BENCH_OUT (default build/bench).
BUILD=${BUILD:-build}
OUT=${BENCH_OUT:-$BUILD/bench}
RUNS=${RUNS:-3}
TIMEOUT_OFF=${TIMEOUT_OFF:-900}
DEM=${DEM:-../shared/data/dem/N44W072.tif}
[ -f "$DEM" ] || { echo "bench/sand_window.sh: no $DEM (the shared data beside the clone)"; exit 77; }
mkdir -p "$OUT" && OUT=$(cd "$OUT" && pwd)
W="$OUT/sand-window"
mkdir -p "$W"
gdal_translate -q -srcwin 88 88 1024 1024 "$DEM" "$W/crop.tif" || exit 1
val() { python3 -c "import json,sys; o=json.load(open(sys.argv[1]))
for k in sys.argv[2].split('.'): o=o[k]
print(o)" "$1" "$2"; }
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
# the lowest cell of the crop's central 200 x 200 block (a river's bed at 250 m)
job() { # job NAME WINDOW
    cat > "$W/$1.yaml" <<Y
dem: $W/crop.tif
material: sand
repose_angle_deg: 30
sources:
  - {shape: disk, center: [-71.58, 44.50417], radius_m: 50, discharge_m3_per_s: 1e4}
time: {end: 24h, step: 1h}
solver: {window: $2${TOLERANCE:+, tolerance: $TOLERANCE}}
output: {dir: $W/out-$1, rasters: [depth]}
Y
}
job auto auto
job off off
: > "$W/times"
: > "$W/cpus"
for r in $(seq "$RUNS"); do
    rm -rf "$W/out-auto"
    /usr/bin/time -f "%U %S" -o "$W/cpu-$r" "$BUILD/repose" run "$W/auto.yaml" --quiet --log "$W/auto-$r.log"
    val "$W/out-auto/summary.json" wall_seconds >> "$W/times"
    awk '{ print $1 + $2 }' "$W/cpu-$r" | tail -n 1 >> "$W/cpus"
done
s="$W/out-auto/summary.json"
echo "window auto: median wall $(median < "$W/times") s of $RUNS runs ($(tr '\n' ' ' < "$W/times")s);" \
    "median CPU (user + system) $(median < "$W/cpus") s;" \
    "$(val "$s" iterations.steps_not_converged) of 24 steps not converged;" \
    "$(val "$s" iterations.total) outer iterations (at most $(val "$s" iterations.max_per_step) a step);" \
    "pile $(val "$s" pile.height_max_m) m high, mass error $(val "$s" volumes.mass_error_max_abs)"
[ -n "${REFERENCE:-}" ] && echo "window auto: depth against <$REFERENCE>, largest and RMS difference (m):" \
    "$("$BUILD/rasterdiff" "$W/out-auto/depth.tif" "$REFERENCE")"
rm -rf "$W/out-off"
t0=$(date +%s)
"$BUILD/repose" run "$W/off.yaml" --quiet --log "$W/off.log" --timeout "$TIMEOUT_OFF"
rc=$?
t1=$(date +%s)
echo "window off: exit $rc after $((t1 - t0)) s; $(grep -c ' step [0-9]*/24 ' "$W/off.log") of 24 steps done"
