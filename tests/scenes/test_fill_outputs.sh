#!/bin/sh
# test_fill_outputs.sh - `repose fill` on small hand-written DEMs (ESRI ASCII,
# north row first): the filled values, what the output files carry
# (georeference, nodata, provenance metadata, summary.json), ESRI ASCII
# output, the sand pyramid, the no-outlet rule, that a failed run leaves the
# previous complete output intact, and the exit codes of bad command lines.
set -u
. "$(dirname "$0")/../lib.sh"
need gdalinfo gdallocationinfo python3
scratch fill-outputs

# value FILE COL ROW (row 0 = north, as gdallocationinfo counts)
value() { gdallocationinfo -valonly "$1" "$2" "$3"; }

begin "a pit filled to its spill level; georeference, nodata, metadata and summary kept"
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
S_=$T/out/summary.json
json "$S_" 's["lakes"]["count"] == 1' || bad "summary: lake count"
json "$S_" 's["lakes"]["volume_m3"] == 24.0' || bad "summary: volume 6 m x 4 m^2"
# the depression list, a streamed table: one row per lake, its columns named
json "$S_" 's["depressions"]["columns"] == ["id", "cells", "area_m2", "volume_m3", "max_depth_m", "spill_elevation_m", "deepest_i", "deepest_j", "deepest_x", "deepest_y"]' \
    || bad "summary: the depressions' columns"
json "$S_" 's["depressions"]["rows"] == [[1, 3, 12, 24, 3, 4, 2, 2, 1005, 2005]]' \
    || bad "summary: the row of the lake (3 cells, 12 m^2, 24 m^3, 3 m deep, spill 4 m, deepest (2, 2))"
json "$S_" 's["command"].startswith("repose fill ")' || bad "summary: command line"
json "$S_" 's["fill_seconds"] >= 0' || bad "summary: fill_seconds"
info=$(gdalinfo "$T/out/surface.tif")
echo "$info" | grep -q 'Origin = (1000.0*,2010.0*)' || bad "geotransform origin not kept"
echo "$info" | grep -q 'Pixel Size = (2.0*,-2.0*)' || bad "cell size not kept"
echo "$info" | grep -q 'NoData Value=-9999' || bad "nodata not kept"
echo "$info" | grep -q 'REPOSE_VERSION=' || bad "no REPOSE_VERSION metadata"
echo "$info" | grep -q 'REPOSE_COMMAND=repose fill ' || bad "no REPOSE_COMMAND metadata"
ls -a "$T/out" | grep -q '^\.repose-partial' && bad "staging folder left behind"

begin "a write failure (EFBIG) exits 6 and leaves the previous output as it was"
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

begin "ESRI ASCII output into a new nested folder"
# ESRI ASCII, as landlab's read_esri_ascii loads it, into a new nested folder.
rp fill "$T/pit.asc" "$T/a/b" --format AAIGrid >/dev/null 2>"$T/stderr" ||
    bad "AAIGrid output: $(cat "$T/stderr")"
[ -f "$T/a/b/depth.asc" ] || bad "no depth.asc"
grep -q '"depth": "depth.asc"' "$T/a/b/summary.json" || bad "summary does not name depth.asc"
head -n 6 "$T/a/b/depth.asc" | grep -qi '^xllcorner *1000' || bad "depth.asc lost its georeference"
[ "$(value "$T/a/b/depth.asc" 2 2)" = 3 ] || bad "depth.asc holds the wrong depth"

begin "a nodata hole: an outlet drains its pit, a wall lets it fill"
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

begin "8 neighbours: a pit touching a nodata outlet only at a corner drains into it, as in a run"
# The pit of 1 touches the nodata cell only at its north-west corner; that
# cell's face neighbours are 5.  On 8 neighbours water leaves the pit
# through the corner at the pit's own height (README, Stencil: a nodata
# outlet stands no higher than any of its 8 valid neighbours), so the pit
# stays dry, as a run with solver.connectivity: 8 leaves it; on 4 it fills
# to 5.  `repose fill` once took the outlet at its 4-neighbour height (5).
cat >"$T/corner.asc" <<'EOF'
ncols 5
nrows 5
xllcorner 0
yllcorner 0
cellsize 1
NODATA_value -9999
9 9 9 9 9
9 5 5 9 9
9 5 -9999 5 9
9 9 5 1 9
9 9 9 9 9
EOF
rp fill "$T/corner.asc" "$T/c8" --connectivity 8 >/dev/null 2>&1 || bad "corner, 8 neighbours"
rp fill "$T/corner.asc" "$T/c4" --connectivity 4 >/dev/null 2>&1 || bad "corner, 4 neighbours"
[ "$(value "$T/c8/surface.tif" 3 3)" = 1 ] ||
    bad "8 neighbours: the pit beside a nodata corner is filled to $(value "$T/c8/surface.tif" 3 3), not left at 1"
[ "$(value "$T/c4/surface.tif" 3 3)" = 5 ] ||
    bad "4 neighbours: the pit beside a nodata corner is at $(value "$T/c4/surface.tif" 3 3), not filled to 5"

begin "no outlet: the DEM comes back unfilled, with a warning"
# No outlet at all: no steady state; the DEM comes back unfilled, with a warning.
rp fill "$T/pit.asc" "$T/closed" --boundary closed --nodata wall >/dev/null 2>"$T/stderr" ||
    bad "closed domain exited $?"
grep -q 'reach no outlet' "$T/stderr" || bad "no warning for a domain without outlet"
json "$T/closed/summary.json" 's["domain"]["undrained_cells"] == 35' || bad "summary: undrained_cells"
[ "$(value "$T/closed/depth.tif" 2 2)" = 0 ] || bad "closed domain was filled"

begin "sand on a flat table: a pyramid of slope tan 30"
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

begin "bad command lines: exit 2 before any raster is read, 5 naming the file"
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
finish
