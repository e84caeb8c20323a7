#!/bin/sh
# test_compare_grids.sh - `repose compare` on small hand-written rasters:
# a known IoU (a 4 x 4 lake against the same shifted one column: 12 / 20),
# the three output formats, grids that differ (named exactly, exit 5),
# --align over the overlap, a half-cell shift as landlab's deprecated ESRI
# ASCII writer makes (tolerated, and said), --fail-below-iou (exit 9),
# surfaces with --dem, and bad command lines (exit 2).
set -u
. "$(dirname "$0")/../lib.sh"
scratch compare

# grid NAME XLL YLL CELL ROWS...: an ESRI ASCII raster, north row first
grid() {
    name=$1 x=$2 y=$3 c=$4
    shift 4
    {
        printf 'ncols %d\nnrows %d\nxllcorner %s\nyllcorner %s\ncellsize %s\nNODATA_value -9999\n' \
            $(echo "$1" | wc -w) $# "$x" "$y" "$c"
        for r in "$@"; do echo "$r"; done
    } >"$T/$name"
}
grid ref_depth.asc 0 0 10 \
    "0 0 0 0 0 0 0 0" \
    "0 2 2 2 2 0 0 0" \
    "0 2 2 2 2 0 0 0" \
    "0 2 2 2 2 0 0 0" \
    "0 2 2 2 2 0 0 0" \
    "0 0 0 0 0 0 0 0"
grid cand_depth.asc 0 0 10 \
    "0 0 0 0 0 0 0 0" \
    "0 0 1 1 1 1 0 0" \
    "0 0 1 1 1 1 0 0" \
    "0 0 1 1 1 1 0 0" \
    "0 0 1 1 1 1 0 0" \
    "0 0 0 0 0 0 0 0"

begin "a square shifted one column: IoU 12/20, depth and volume errors, text json csv"
out=$(rp compare "$T/ref_depth.asc" "$T/cand_depth.asc" 2>&1)
rc=$?
[ $rc -eq 0 ] || bad "compare exited $rc: $out"
echo "$out" | grep -q '^IoU 0.600000  precision 0.750000  recall 0.750000  F1 0.750000$' ||
    bad "IoU of the shifted square: $out"
echo "$out" | grep -q 'matched 1 ' || bad "the shifted square is not matched"
# union 20 cells: 4 with error -2, 4 with +1, 12 with -1: mean -0.8
echo "$out" | grep -q 'depth error over the 20 union cells: mean -0.8 m' || bad "depth error: $out"
echo "$out" | grep -q 'error -1600 m^3' || bad "volume error (32 - 16) x 100 m^2: $out"
rp compare "$T/ref_depth.asc" "$T/cand_depth.asc" --format json >"$T/o.json" || bad "json"
grep -q '"iou": 0.6,' "$T/o.json" || bad "json: iou"
grep -q '"matched": 1,' "$T/o.json" || bad "json: matched"
rp compare "$T/ref_depth.asc" "$T/cand_depth.asc" --format csv >"$T/o.csv" || bad "csv"
[ "$(wc -l <"$T/o.csv")" -eq 2 ] || bad "csv is not a header and one row"
[ "$(tail -n 1 "$T/o.csv" | cut -d, -f5)" = 0.6 ] || bad "csv: iou"

begin "--fail-below-iou: exit 9 below, 0 at the bound"
# --fail-below-iou: 9 below, 0 at or above; a measurement exits 0 otherwise.
rp compare "$T/ref_depth.asc" "$T/cand_depth.asc" --fail-below-iou 0.7 >/dev/null 2>&1
[ $? -eq 9 ] || bad "--fail-below-iou 0.7 with IoU 0.6 did not exit 9"
rp compare "$T/ref_depth.asc" "$T/cand_depth.asc" --fail-below-iou 0.6 >/dev/null 2>&1 ||
    bad "--fail-below-iou 0.6 with IoU 0.6 did not exit 0"

begin "a threshold above every candidate depth: no candidate lake"
# A depth threshold above the candidate's depth: no candidate lake at all.
rp compare "$T/ref_depth.asc" "$T/cand_depth.asc" --threshold-m 1.5 >"$T/o.txt" 2>&1
grep -q '^IoU 0.000000' "$T/o.txt" && grep -q 'missed 1 lakes (1600 m^2)' "$T/o.txt" ||
    bad "threshold 1.5: $(cat "$T/o.txt")"

begin "grids that differ: named exactly, exit 5; --align measures the overlap"
# Grids that differ: said exactly, exit 5; --align measures the overlap.
grid moved.asc 20 10 10 \
    "0 0 0 0 0 0" \
    "2 2 2 2 0 0" \
    "2 2 2 2 0 0" \
    "2 2 2 2 0 0" \
    "2 2 2 2 0 0"
rp compare "$T/ref_depth.asc" "$T/moved.asc" >/dev/null 2>"$T/err"
[ $? -eq 5 ] || bad "different grids did not exit 5"
grep -q 'size 8 x 6 cells (reference) vs 6 x 5 (candidate)' "$T/err" || bad "size not named: $(cat "$T/err")"
grep -q 'lies 2, 1 cells from the reference' "$T/err" || bad "offset not named: $(cat "$T/err")"
grep -q -- '--align' "$T/err" || bad "no hint at --align"
out=$(rp compare "$T/ref_depth.asc" "$T/moved.asc" --align 2>&1) || bad "--align exited $?"
echo "$out" | grep -q 'resampled onto the reference grid by nearest neighbour' || bad "--align not said"
echo "$out" | grep -q '30 compared, 18 left out' || bad "--align overlap: $out"
# over the overlap (i >= 2) the reference lake keeps 12 cells, all inside
# the candidate's 16: IoU 0.75, recall 1
echo "$out" | grep -q '^IoU 0.750000  precision 0.750000  recall 1.000000' || bad "--align overlap IoU: $out"
grid fine.asc 0 0 5 "0 0" "0 0"
rp compare "$T/ref_depth.asc" "$T/fine.asc" 2>"$T/err" >/dev/null
[ $? -eq 5 ] || bad "different cell sizes did not exit 5"
grep -q 'cells 10 x 10 vs 5 x 5' "$T/err" || bad "cell size not named: $(cat "$T/err")"

begin "half a cell off (landlab's ESRI ASCII writer): same grid, noted"
# Half a cell off (landlab's deprecated write_esri_ascii): the same grid, with a note.
sed 's/^xllcorner 0/xllcorner 5/; s/^yllcorner 0/yllcorner 5/' "$T/cand_depth.asc" >"$T/half.asc"
out=$(rp compare "$T/ref_depth.asc" "$T/half.asc" 2>&1) || bad "half-cell shift exited $?"
echo "$out" | grep -q 'offset by 0.5, 0.5 cells' || bad "half-cell shift not noted: $out"

begin "a lake mask against depths; a surface with --dem"
# Masks and surfaces: a lake mask (labels) against depths; a surface with --dem.
grid lakes.asc 0 0 10 \
    "0 0 0 0 0 0 0 0" \
    "0 0 3 3 3 3 0 0" \
    "0 0 3 3 3 3 0 0" \
    "0 0 3 3 3 3 0 0" \
    "0 0 3 3 3 3 0 0" \
    "0 0 0 0 0 0 0 0"
out=$(rp compare "$T/ref_depth.asc" "$T/lakes.asc" 2>&1) || bad "mask exited $?"
echo "$out" | grep -q '^IoU 0.600000' || bad "mask IoU: $out"
echo "$out" | grep -q 'depth: not compared' || bad "depths compared against a mask"
grid dem.asc 0 0 10 \
    "5 5 5 5 5 5 5 5" "5 5 5 5 5 5 5 5" "5 5 5 5 5 5 5 5" \
    "5 5 5 5 5 5 5 5" "5 5 5 5 5 5 5 5" "5 5 5 5 5 5 5 5"
grid filled.asc 0 0 10 \
    "5 5 5 5 5 5 5 5" \
    "5 7 7 7 7 5 5 5" \
    "5 7 7 7 7 5 5 5" \
    "5 7 7 7 7 5 5 5" \
    "5 7 7 7 7 5 5 5" \
    "5 5 5 5 5 5 5 5"
out=$(rp compare "$T/filled.asc" "$T/ref_depth.asc" --dem "$T/dem.asc" 2>&1) ||
    bad "surface with --dem exited $?"
echo "$out" | grep -q '^IoU 1.000000' && echo "$out" | grep -q 'RMSE 0 m' || bad "surface - dem: $out"

begin "bad command lines: exit 2 before any raster is read, 5 for a missing one"
# Bad command lines: 2, before any raster is opened.
check_rc() {
    want=$1
    shift
    rp compare "$@" >/dev/null 2>"$T/err"
    rc=$?
    [ $rc -eq "$want" ] || bad "repose compare $* exited $rc, not $want"
    grep -q '^repose compare: ' "$T/err" || bad "repose compare $*: message not prefixed"
}
check_rc 2 "$T/ref_depth.asc"
check_rc 2 "$T/filled.asc" "$T/ref_depth.asc"
check_rc 2 "$T/ref_depth.asc" "$T/cand_depth.asc" --format xml
check_rc 2 "$T/ref_depth.asc" "$T/cand_depth.asc" --threshold-m -1
check_rc 2 "$T/ref_depth.asc" "$T/cand_depth.asc" --fail-below-iou 2
check_rc 2 "$T/ref_depth.asc" "$T/cand_depth.asc" --reference-kind lake
check_rc 2 "$T/no-such.tif" "$T/cand_depth.asc" --bogus
check_rc 5 "$T/no-such.tif" "$T/cand_depth.asc"
grep -q '<.*no-such.tif>' "$T/err" || bad "the missing raster is not named in angle brackets"
finish
