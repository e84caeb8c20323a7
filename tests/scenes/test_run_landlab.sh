#!/bin/sh
# A water run long enough to fill every depression ends on the
# priority-flood surface, and so on landlab's lakes: LakeMapperBarnes
# ("Steepest", 4 neighbours, nodata nodes closed) is what `nodata: wall`
# and the open edge model.  One step of the direct method is exact for any
# dt, so one long step of a heavy storm fills everything.  Needs the real
# DEMs of ../shared/data; skips (77) without them.
BUILD=${BUILD:-build}
R="$BUILD/repose"
S="$(cd "$(dirname "$0")/../../.." && pwd)/shared/data"
[ -d "$S/landlab" ] || { echo "skip: $S/landlab absent (shared data not beside the clone)"; exit 77; }
T=$(mktemp -d /tmp/repose-landlab-XXXXXX)
trap 'rm -rf "$T"' EXIT
fails=0
for dem in SainteHelens lidar_pothole_dem ecohyd_DEM_10m; do
    cat > "$T/$dem.yaml" <<EOF2
dem: $S/dem/$dem.tif
nodata: wall
sources:
  - shape: uniform
    rate_mm_per_h: 500000
time: {end: 48h, step: 48h}
output: {dir: out-$dem, rasters: [depth, lakes]}
EOF2
    "$R" run "$T/$dem.yaml" --quiet || { echo "FAIL $dem: run failed"; fails=$((fails + 1)); continue; }
    "$R" compare "$S/landlab/${dem}_lmb_depth.tif" "$T/out-$dem/depth.tif" --threshold-m 1e-9 \
        --fail-below-iou 0.999999 > "$T/$dem.txt" 2>&1
    rc=$?
    cat "$T/$dem.txt" | grep -q '^IoU' || { echo "FAIL $dem: compare failed"; cat "$T/$dem.txt"; fails=$((fails + 1)); continue; }
    echo "$dem: $(grep -E '^IoU|^lakes' "$T/$dem.txt" | tr '\n' ' ')"
    [ $rc -eq 0 ] || { echo "FAIL $dem: lake extents differ from landlab's"; fails=$((fails + 1)); }
done
# output.compare_with puts the same measurement into summary.json, and
# output.format: AAIGrid writes ESRI ASCII (what landlab's read_esri_ascii loads).
cat > "$T/cw.yaml" <<EOF2
dem: $S/dem/R_volcano.tif
nodata: wall
sources:
  - shape: uniform
    rate_mm_per_h: 500000
time: {end: 48h, step: 48h}
output: {dir: out-cw, format: AAIGrid, lake_threshold_m: 1e-9,
         compare_with: $S/landlab/R_volcano_lmb_depth.tif}
EOF2
"$R" run "$T/cw.yaml" --quiet || { echo "FAIL compare_with run"; fails=$((fails + 1)); }
grep -A3 '"extent"' "$T/out-cw/summary.json" | grep -q '"iou": 1' \
    && echo "output.compare_with: IoU 1 in summary.json" || { echo "FAIL compare_with"; fails=$((fails + 1)); }
head -n 1 "$T/out-cw/depth.asc" | grep -qi '^ncols' && echo "AAIGrid: depth.asc is ESRI ASCII" \
    || { echo "FAIL AAIGrid output"; fails=$((fails + 1)); }
"$R" compare "$S/landlab/R_volcano.depression__depth.asc" "$T/out-cw/depth.asc" --threshold-m 1e-9 \
    --fail-below-iou 0.999999 >/dev/null 2>&1 && echo "AAIGrid output matches landlab's own .asc" \
    || { echo "FAIL AAIGrid output against landlab's .asc"; fails=$((fails + 1)); }
[ $fails -eq 0 ]
