#!/bin/sh
# test_fill_outputs.sh - `repose fill` on small hand-written DEMs (ESRI ASCII,
# north row first): the filled values, what the output files carry
# (georeference, nodata, provenance metadata, summary.json), ESRI ASCII
# output, the sand pyramid, the no-outlet rule, that a failed run leaves the
# previous complete output intact, and the exit codes of bad command lines.
set -u
BUILD=${BUILD:-build}
# VALGRIND=1 (make valgrind) runs every repose under valgrind; a memory
# error or a definite leak makes it exit 99, which fails the check.
VG=
if [ "${VALGRIND:-0}" = 1 ] && command -v valgrind >/dev/null 2>&1; then
    VG="valgrind -q --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite"
fi
rp() { $VG "$BUILD/repose" "$@"; }
for t in gdalinfo gdallocationinfo; do
    command -v $t >/dev/null 2>&1 || { echo "skip: $t (gdal-bin) not installed"; exit 77; }
done
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
fail=0
bad() { echo "FAIL: $*"; fail=1; }

# value FILE COL ROW (row 0 = north, as gdallocationinfo counts)
value() { gdallocationinfo -valonly "$1" "$2" "$3"; }

# A pit whose rim is lowest (4) at the east edge; 2 m cells.
cat >"$T/pit.asc" <<'EOF'
ncols 7
nrows 5
xllcorner 1000
yllcorner 2000
cellsize 2
NODATA_value -9999
9 9 9 9 9 9 9
9 6 6 6 6 6 9
9 6 1 2 3 4 4
9 6 6 6 6 6 9
9 9 9 9 9 9 9
EOF
rp fill "$T/pit.asc" "$T/out" >"$T/stdout" 2>"$T/stderr" || bad "fill of pit.asc exited $?: $(cat "$T/stderr")"
for f in surface.tif depth.tif lakes.tif summary.json; do
    [ -f "$T/out/$f" ] || bad "missing $f"
done
[ "$(value "$T/out/surface.tif" 2 2)" = 4 ] || bad "pit not filled to its spill level 4"
[ "$(value "$T/out/depth.tif" 2 2)" = 3 ] || bad "depth at the pit bottom is not 3"
[ "$(value "$T/out/depth.tif" 1 1)" = 0 ] || bad "depth off the lake is not 0"
[ "$(value "$T/out/lakes.tif" 3 2)" = 1 ] || bad "lake label is not 1"
[ "$(value "$T/out/lakes.tif" 5 2)" = 0 ] || bad "the spill cell (depth 0) is labelled"
grep -q '"count": 1,' "$T/out/summary.json" || bad "summary: lake count"
grep -q '"volume_m3": 24.0' "$T/out/summary.json" || bad "summary: volume 6 m x 4 m^2"
# the depression list, a streamed table: one row per lake, its columns named
grep -q '"columns": \["id", "cells", "area_m2", "volume_m3", "max_depth_m", "spill_elevation_m", "deepest_i", "deepest_j", "deepest_x", "deepest_y"\]' \
    "$T/out/summary.json" || bad "summary: the depressions' columns"
grep -q '\[1, 3, 12, 24, 3, 4, 2, 2, 1005, 2005\]' "$T/out/summary.json" \
    || bad "summary: the row of the lake (3 cells, 12 m^2, 24 m^3, 3 m deep, spill 4 m, deepest (2, 2))"
grep -q '"command": "repose fill ' "$T/out/summary.json" || bad "summary: command line"
grep -q '"fill_seconds":' "$T/out/summary.json" || bad "summary: fill_seconds"
info=$(gdalinfo "$T/out/surface.tif")
echo "$info" | grep -q 'Origin = (1000.0*,2010.0*)' || bad "geotransform origin not kept"
echo "$info" | grep -q 'Pixel Size = (2.0*,-2.0*)' || bad "cell size not kept"
echo "$info" | grep -q 'NoData Value=-9999' || bad "nodata not kept"
echo "$info" | grep -q 'REPOSE_VERSION=' || bad "no REPOSE_VERSION metadata"
echo "$info" | grep -q 'REPOSE_COMMAND=repose fill ' || bad "no REPOSE_COMMAND metadata"
ls -a "$T/out" | grep -q '^\.repose-partial' && bad "staging folder left behind"

# A failed run leaves the previous complete output as it was: a 200 x 200
# noisy DEM is filled once, then again under a file size limit (with
# SIGXFSZ ignored, so that write() fails with EFBIG), which must exit 6.
awk 'BEGIN { print "ncols 200\nnrows 200\nxllcorner 0\nyllcorner 0\ncellsize 1"; s = 1
    for (r = 0; r < 200; r++) { l = ""
        for (c = 0; c < 200; c++) { s = (s * 1103515245 + 12345) % 2147483648
            l = l sprintf("%.3f ", s / 2147483648 * 10) }
        print l } }' >"$T/noise.asc"
rp fill "$T/noise.asc" "$T/big" >/dev/null 2>"$T/stderr" || bad "noise fill: $(cat "$T/stderr")"
cp "$T/big/summary.json" "$T/summary.before"
cp "$T/big/surface.tif" "$T/surface.before"
# (Never under valgrind: libtiff itself writes uninitialised bytes on this
# failing path inside GDAL.)
(ulimit -f 40; trap '' XFSZ; "$BUILD/repose" fill "$T/noise.asc" "$T/big" --threshold-m 0.5) \
    >/dev/null 2>"$T/stderr"
rc=$?
[ $rc -eq 6 ] || bad "a write failure exited $rc, not 6 ($(cat "$T/stderr"))"
cmp -s "$T/big/summary.json" "$T/summary.before" || bad "a failed run touched summary.json"
cmp -s "$T/big/surface.tif" "$T/surface.before" || bad "a failed run touched surface.tif"
ls -a "$T/big" | grep -q '^\.repose-partial' && bad "a failed run left its staging folder"

# ESRI ASCII, as landlab's read_esri_ascii loads it, into a new nested folder.
rp fill "$T/pit.asc" "$T/a/b" --format AAIGrid >/dev/null 2>"$T/stderr" ||
    bad "AAIGrid output: $(cat "$T/stderr")"
[ -f "$T/a/b/depth.asc" ] || bad "no depth.asc"
grep -q '"depth": "depth.asc"' "$T/a/b/summary.json" || bad "summary does not name depth.asc"
head -n 6 "$T/a/b/depth.asc" | grep -qi '^xllcorner *1000' || bad "depth.asc lost its georeference"
[ "$(value "$T/a/b/depth.asc" 2 2)" = 3 ] || bad "depth.asc holds the wrong depth"

# A nodata hole in a pit: an outlet drains it, a wall lets it fill.
cat >"$T/hole.asc" <<'EOF'
ncols 5
nrows 5
xllcorner 0
yllcorner 0
cellsize 1
NODATA_value -9999
9 9 9 9 9
9 2 2 2 9
9 2 -9999 2 9
9 2 2 2 9
9 9 9 9 9
EOF
rp fill "$T/hole.asc" "$T/ho" --nodata outlet >/dev/null 2>&1 || bad "hole, outlet"
rp fill "$T/hole.asc" "$T/hw" --nodata wall >/dev/null 2>&1 || bad "hole, wall"
[ "$(value "$T/ho/depth.tif" 1 1)" = 0 ] || bad "a nodata outlet does not drain its pit"
[ "$(value "$T/hw/depth.tif" 1 1)" = 7 ] || bad "a pit round a nodata wall is not filled to 9"
[ "$(value "$T/hw/depth.tif" 2 2)" = -9999 ] || bad "nodata cell not written as nodata"

# No outlet at all: no steady state; the DEM comes back unfilled, with a warning.
rp fill "$T/pit.asc" "$T/closed" --boundary closed --nodata wall >/dev/null 2>"$T/stderr" ||
    bad "closed domain exited $?"
grep -q 'reach no outlet' "$T/stderr" || bad "no warning for a domain without outlet"
grep -q '"undrained_cells": 35' "$T/closed/summary.json" || bad "summary: undrained_cells"
[ "$(value "$T/closed/depth.tif" 2 2)" = 0 ] || bad "closed domain was filled"

# Sand on a flat 21 x 21 table with open edges, 30 degrees: a pyramid of
# slope tan 30; its apex, 10 cells from every edge, at 10 tan 30 less at
# most a cell's slope (the ridge error of first-order fast marching).
{
    printf 'ncols 21\nnrows 21\nxllcorner 0\nyllcorner 0\ncellsize 1\n'
    r=0
    while [ $r -lt 21 ]; do
        printf '0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0\n'
        r=$((r + 1))
    done
} >"$T/table.asc"
rp fill "$T/table.asc" "$T/sand" --repose-angle-deg 30 >/dev/null 2>"$T/stderr" ||
    bad "sand fill: $(cat "$T/stderr")"
apex=$(value "$T/sand/surface.tif" 10 10)
side=$(value "$T/sand/surface.tif" 3 10)
awk -v a="$apex" -v s="$side" 'BEGIN {
    g = sin(30 * atan2(1, 1) / 45) / cos(30 * atan2(1, 1) / 45)
    exit !(a <= 10 * g + 1e-5 && a >= 9 * g && s > 3 * g - 1e-5 && s < 3 * g + 1e-5)
}' || bad "sand pyramid: apex $apex, 3 cells in $side (want 10 and 3 times tan 30)"
grep -q '"material": "sand"' "$T/sand/summary.json" || bad "summary: material sand"

# Bad command lines: usage errors (2) before any raster is opened, input
# errors (5) naming the file in angle brackets.
check_rc() {
    want=$1
    shift
    rp fill "$@" >/dev/null 2>"$T/stderr"
    rc=$?
    [ $rc -eq "$want" ] || bad "repose fill $* exited $rc, not $want"
    grep -q '^repose fill: ' "$T/stderr" || bad "repose fill $*: message not prefixed"
}
check_rc 2 "$T/pit.asc"
check_rc 2 "$T/pit.asc" "$T/x" --connectivity 6
check_rc 2 "$T/pit.asc" "$T/x" --repose-angle-deg 95
check_rc 2 "$T/pit.asc" "$T/x" --boundary shut
check_rc 2 "$T/pit.asc" "$T/x" --no-such-option 1
check_rc 2 "$T/pit.asc" "$T/x" --format NoSuchDriver
check_rc 2 "$T/no-such.tif" "$T/x" --nodata river
check_rc 5 "$T/no-such.tif" "$T/x"
grep -q '<.*no-such.tif>' "$T/stderr" || bad "the missing DEM is not named in angle brackets"
[ -e "$T/x" ] && bad "a failed run created its output folder"
check_rc 5 "$T/pit.asc" "$T/x" --max-cells 10
rp fill --help >/dev/null 2>&1 || bad "--help exited $?"
exit $fail
