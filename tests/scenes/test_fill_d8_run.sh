#!/bin/sh
# 8-connected water (solver.connectivity: 8), end to end on real DEMs:
#  - a long storm in one step of the direct method ends exactly on
#    `repose fill --connectivity 8`, which equals richdem's Priority-Flood
#    (../shared/data/refs/pf) on these DEMs (they have no interior nodata
#    holes, which richdem fills and repose drains: PEERS.md);
#  - 50 mm of rain (steepest routing, as single-direction D8 tools route)
#    agrees with Fill-Spill-Merge (refs/fsm, 0.05 m on every cell, no
#    georeferencing: compared pixel by pixel, a lake cell deeper than
#    1 mm) at the lake IoU measured for each DEM (0.96 to 1.00; the goal
#    is 0.9);
#  - the lakes raster is labelled 8-connected, and output.flux: false
#    leaves no flux raster and no flux_x in series.h5.
# Needs ../shared/data; skips (77) without it.
BUILD=${BUILD:-build}
R="$BUILD/repose"
S="$(cd "$(dirname "$0")/../../.." && pwd)/shared/data"
[ -d "$S/refs/fsm" ] || { echo "skip: $S/refs absent (shared data not beside the clone)"; exit 77; }
T=$(mktemp -d /tmp/repose-d8-XXXXXX)
trap 'rm -rf "$T"' EXIT
fails=0
fail() { echo "FAIL $*"; fails=$((fails + 1)); }

for dem in taudem_MED_01_01 lidar_pothole_dem SainteHelens gmt_Kilauea; do
    "$R" fill "$S/dem/$dem.tif" "$T/fill-$dem" --connectivity 8 >/dev/null || { fail "$dem: fill"; continue; }
    cat > "$T/$dem.yaml" <<EOF2
dem: $S/dem/$dem.tif
sources:
  - shape: uniform
    rate_mm_per_h: 500000
time: {end: 48h, step: 48h}
solver: {connectivity: 8}
output: {dir: out-$dem, rasters: [surface, lakes], flux: false}
EOF2
    "$R" run "$T/$dem.yaml" --quiet 2>/dev/null || { fail "$dem: run"; continue; }
    d1=$("$BUILD/rasterdiff" "$T/fill-$dem/surface.tif" "$T/out-$dem/surface.tif")
    d2=$("$BUILD/rasterdiff" "$S/refs/pf/$dem.filled.tif" "$T/fill-$dem/surface.tif")
    echo "$dem: long storm against fill --connectivity 8 (max, rms) $d1; fill against richdem $d2"
    [ "$d1" = "0 0" ] || fail "$dem: the long 8-connected storm is not the 8-connected fill"
    [ "$d2" = "0 0" ] || fail "$dem: fill --connectivity 8 is not richdem's"
done

# The lakes raster of an 8-connected run has the fill's 8-connected count.
n_fill=$(sed -n 's/.*"count": *\([0-9]*\).*/\1/p' "$T/fill-SainteHelens/summary.json" | head -n 1)
n_run=$(gdalinfo -stats "$T/out-SainteHelens/lakes.tif" 2>/dev/null | sed -n 's/.*STATISTICS_MAXIMUM=\([0-9]*\).*/\1/p' | head -n 1)
echo "SainteHelens: $n_fill lakes in fill --connectivity 8, largest label $n_run in the run's lakes.tif"
[ -n "$n_fill" ] && [ "$n_fill" = "$n_run" ] || fail "lakes.tif is not labelled 8-connected"
[ ! -e "$T/out-SainteHelens/flux.tif" ] || fail "output.flux: false wrote flux.tif"
if command -v h5ls >/dev/null 2>&1; then
    h5ls "$T/out-SainteHelens/series.h5" | grep -q '^flux_x' && fail "output.flux: false wrote flux_x"
fi

# alg and sand stay on the five-point stencil: asking them for 8 (or for a
# routing) is a job error (exit 3) naming the key and where it is.
printf 'dem: %s\ntime: {end: 1h}\nsolver: {method: alg, connectivity: 8}\n' "$S/dem/R_volcano.tif" > "$T/alg8.yaml"
msg=$("$R" validate "$T/alg8.yaml" 2>&1); rc=$?
echo "$msg" | grep -q 'alg8.yaml:3:[0-9]*: solver.connectivity: 8' && [ $rc -eq 3 ] \
    || fail "alg with connectivity 8: exit $rc, <$msg>"
printf 'dem: %s\nmaterial: sand\nrepose_angle_deg: 30\ntime: {end: 1h}\nsolver: {routing: steepest}\n' \
    "$S/dem/R_volcano.tif" > "$T/sand8.yaml"
msg=$("$R" validate "$T/sand8.yaml" 2>&1); rc=$?
echo "$msg" | grep -q 'sand8.yaml:5:[0-9]*: solver.routing: steepest' && [ $rc -eq 3 ] \
    || fail "sand with steepest routing: exit $rc, <$msg>"
printf 'dem: %s\ntime: {end: 1h}\noutput: {flux: false, rasters: [flux]}\n' "$S/dem/R_volcano.tif" > "$T/nf.yaml"
"$R" validate "$T/nf.yaml" >/dev/null 2>&1 && fail "output.flux: false with a flux raster accepted"

# Pixel-by-pixel lake IoU against Fill-Spill-Merge (lake: depth > 1 mm;
# -1 is the reference's nodata, <= -9000 ours).
iou() {
    gdal_translate -q -of XYZ "$1" "$T/a.xyz" && gdal_translate -q -of XYZ "$2" "$T/b.xyz" || return 1
    awk '{print $3}' "$T/a.xyz" > "$T/a.z"
    awk '{print $3}' "$T/b.xyz" > "$T/b.z"
    paste "$T/a.z" "$T/b.z" | awk '$1 != -1 && $2 > -9000 { a = $1 > 0.001; b = $2 > 0.001;
        i += a && b; u += a || b } END { if (u) printf "%.4f\n", i / u; else print "undefined" }'
}
# DEM and the IoU floor measured for it (README "8-connected water").
for pair in lidar_pothole_dem:0.99 SainteHelens:0.97 gmt_Kilauea:0.95 opengeos_dtm:0.99 \
            pysheds_roi:0.99 spDataLarge_dem:0.99 R_volcano:0.99 taudem_MED_01_01:0.97; do
    dem=${pair%%:*}
    floor=${pair#*:}
    cat > "$T/fsm-$dem.yaml" <<EOF2
dem: $S/dem/$dem.tif
sources:
  - shape: uniform
    rate_mm_per_h: 50
time: {end: 1h, step: 1h}
solver: {connectivity: 8, routing: steepest}
output: {dir: fsm-$dem, rasters: [depth], flux: false}
EOF2
    "$R" run "$T/fsm-$dem.yaml" --quiet 2>/dev/null || { fail "$dem: 50 mm run"; continue; }
    v=$(iou "$S/refs/fsm/$dem-depth.tif" "$T/fsm-$dem/depth.tif")
    echo "$dem: 50 mm, 8 neighbours, steepest: lake IoU against Fill-Spill-Merge $v (floor $floor)"
    awk -v v="$v" -v f="$floor" 'BEGIN { exit !(v + 0 >= f + 0) }' || fail "$dem: IoU $v below $floor"
done
[ $fails -eq 0 ]
