#!/bin/sh
# test_fill_richdem.sh - `repose fill --connectivity 8` against richdem's
# Priority-Flood (Zhou 2016 variant; all DEM edges outlets) in
# ../shared/data/refs/pf, lakes = filled - dem.
#
# On every DEM without nodata cells the two must agree EXACTLY (IoU 1.0,
# every lake matched, depth error 0): the filled surface of a Priority-Flood
# is unique, and both seed the same outlets.
#
# Where the DEM has nodata cells they differ, for a documented reason:
# richdem has no nodata rule in its fill; it takes nodata cells as ordinary
# cells at the nodata value (its code assumes "a negative number less than
# any actual data value").  So nodata regions joined to the edge drain like
# outlets, but an interior nodata hole is a pit that fills, and the cells
# around it fill with it (docs/PEERS.md: richdem "fills interior nodata holes",
# richdem issue 26), while repose's --nodata outlet drains every hole.  To
# show that this is the whole difference, the test also fills a copy of the
# DEM whose nodata flag is removed (the nodata value becomes an ordinary,
# lowest height, as richdem sees it), which must again agree exactly.  On
# spDataLarge_nz_elev the nodata value is NaN: richdem then pushes NaN keys
# into its priority queue, where every comparison is false, and its output
# follows no rule that a fill could reproduce; the IoU is reported and only
# guarded against regression (measured 0.754 with --nodata outlet).
set -u
. "$(dirname "$0")/../lib.sh"
shared_data refs/pf
shared_data dem
DATA=$S
need gdal_translate gdalinfo
REPOSE=$R
scratch fill-richdem
n=0

# measure REF CAND DEM: "IoU lakes_ref lakes_cand matched depth_max_abs_error"
measure() {
    "$REPOSE" compare "$1" "$2" --dem "$3" --reference-kind surface --candidate-kind depth \
        --connectivity 8 --threshold-m 1e-9 --format csv >"$T/cmp.csv" 2>"$T/cmp.err" ||
        { echo "compare failed: $(cat "$T/cmp.err")"; return 1; }
    tail -n 1 "$T/cmp.csv" | awk -F, '{print $5, $9, $10, $11, $20}'
}

# The number of nodata cells the fill saw, from its summary.json.
nodata_cells() {
    sed -n 's/.*"nodata_cells": *\([0-9]*\).*/\1/p' "$1/summary.json" | head -n 1
}

for ref in "$DATA"/refs/pf/*.filled.tif; do
    b=$(basename "$ref" .filled.tif)
    dem="$DATA/dem/$b.tif"
    [ -f "$dem" ] || continue
    begin "$b"
    out="$T/$b"
    if ! "$REPOSE" fill "$dem" "$out" --connectivity 8 --nodata outlet >/dev/null 2>"$T/err"; then
        bad "$b: repose fill failed: $(cat "$T/err")"
        continue
    fi
    set -- $(measure "$ref" "$out/depth.tif" "$dem")
    [ $# -eq 5 ] || { bad "$b: $*"; continue; }
    n=$((n + 1))
    nd=$(nodata_cells "$out")
    echo "$b: IoU $1, lakes richdem $2 repose $3 matched $4, max depth error $5 m ($nd nodata cells)"
    if [ "$nd" = 0 ]; then
        if [ "$1" != 1 ] || [ "$2" != "$4" ] || [ "$3" != "$4" ] || [ "$5" != 0 ]; then
            bad "$b: without nodata, an 8-connected fill must reproduce richdem exactly"
        fi
        continue
    fi
    # With nodata: richdem's view of it (see the header).
    nodata=$(gdalinfo "$dem" | sed -n 's/.*NoData Value=\(.*\)/\1/p' | head -n 1)
    case "$nodata" in
    nan|NaN|-nan)
        if ! awk -v r="$1" 'BEGIN { exit !(r + 0 >= 0.75) }'; then
            bad "$b: IoU $1 fell below the measured 0.754 (NaN nodata, see the header)"
        fi
        continue
        ;;
    esac
    gdal_translate -q -a_nodata none "$dem" "$T/$b.plain.tif" ||
        { bad "$b: gdal_translate -a_nodata none failed"; continue; }
    "$REPOSE" fill "$T/$b.plain.tif" "$out.plain" --connectivity 8 >/dev/null 2>"$T/err" ||
        { bad "$b: fill of the copy: $(cat "$T/err")"; continue; }
    set -- $(measure "$ref" "$out.plain/depth.tif" "$dem")
    echo "  nodata $nodata read as an ordinary height, as richdem does: IoU $1, matched $4 of $2"
    if [ "$1" != 1 ] || [ "$2" != "$4" ] || [ "$3" != "$4" ]; then
        bad "$b: with nodata as the lowest height the fill must reproduce richdem"
    fi
done
[ $n -gt 0 ] || bad "no richdem reference was compared"
echo "$n DEMs compared with richdem"
finish
