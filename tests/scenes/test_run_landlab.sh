#!/bin/sh
# A water run long enough to fill every depression ends on the
# priority-flood surface, and so on landlab's lakes: LakeMapperBarnes
# ("Steepest", 4 neighbours, nodata nodes closed) is what `nodata: wall`
# and the open edge model.  One step of the direct method is exact for any
# dt, so one long step of a heavy storm fills everything.  Needs the real
# DEMs of ../shared/data; skips (77) without them.
. "$(dirname "$0")/../lib.sh"
shared_data landlab
shared_data dem
need python3
scratch landlab
for dem in SainteHelens lidar_pothole_dem ecohyd_DEM_10m; do
    begin "$dem: a long heavy storm ends on landlab's lakes (IoU 1)"
    cat > "$T/$dem.yaml" <<EOF2
dem: $S/dem/$dem.tif
nodata: wall
sources:
  - shape: uniform
    rate_mm_per_h: 500000
time: {end: 48h, step: 48h}
output: {dir: out-$dem, rasters: [depth, lakes]}
EOF2
    "$R" run "$T/$dem.yaml" --quiet || { bad "$dem: run failed"; continue; }
    ref="$S/landlab/${dem}_lmb_depth.tif"
    "$R" compare "$ref" "$T/out-$dem/depth.tif" --threshold-m 1e-9 > "$T/$dem.txt" 2>&1 &&
        "$R" compare "$ref" "$T/out-$dem/depth.tif" --threshold-m 1e-9 --format json > "$T/$dem.json" 2>&1 ||
        { bad "$dem: compare failed"; cat "$T/$dem.txt"; continue; }
    echo "$dem: $(grep -E '^IoU|^lakes' "$T/$dem.txt" | tr '\n' ' ')"
    # exactly: IoU 1 and every lake matched (the fill of the same problem is unique)
    json "$T/$dem.json" 's["extent"]["iou"] == 1.0' || bad "$dem: lake extents differ from landlab's"
    json "$T/$dem.json" 's["lakes"]["matched"] == s["lakes"]["reference"] == s["lakes"]["candidate"]' ||
        bad "$dem: not every lake matched"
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
begin "output.compare_with: the same measurement in summary.json (IoU 1, no cell missed or extra)"
"$R" run "$T/cw.yaml" --quiet || bad "compare_with run"
# the number itself, parsed: a grep for "iou": 1 also matched 1e-05
json "$T/out-cw/summary.json" 's["compare"]["extent"]["iou"] == 1.0' ||
    bad "compare_with: IoU in summary.json is not 1"
json "$T/out-cw/summary.json" \
    's["compare"]["extent"]["false_positive_cells"] == 0 and s["compare"]["extent"]["false_negative_cells"] == 0' ||
    bad "compare_with: cells missed or extra"
begin "output.format: AAIGrid writes ESRI ASCII that matches landlab's own .asc"
head -n 1 "$T/out-cw/depth.asc" | grep -qi '^ncols' || bad "AAIGrid output: depth.asc is not ESRI ASCII"
"$R" compare "$S/landlab/R_volcano.depression__depth.asc" "$T/out-cw/depth.asc" --threshold-m 1e-9 \
    --format json >"$T/asc.json" 2>&1 && json "$T/asc.json" 's["extent"]["iou"] == 1.0' ||
    { bad "AAIGrid output against landlab's .asc"; cat "$T/asc.json"; }
finish
