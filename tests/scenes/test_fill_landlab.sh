#!/bin/sh
# test_fill_landlab.sh - `repose fill` against landlab 2.11's LakeMapperBarnes
# ("Steepest", i.e. D4) on the real DEMs of ../shared/data: a 4-connected
# Priority-Flood with nodata as walls and every perimeter cell an outlet is
# what landlab computed, so the lake extents must agree EXACTLY (IoU 1.0,
# every lake matched) and the depths to rounding.
#
# Why --threshold-m 1e-9 and not 0: landlab's flats come out with depths of
# order 1e-13 m (its fill adds and subtracts in double precision), which are
# not lakes; 1e-9 m is far above that noise and far below any real lake.
# landlab's own *_lmb_lake.tif marks more nodes than have depth > 0 (the
# nodes its flood reached at the spill level, flats included), so the
# comparison is made on depths, as the data README measured it.
#
# Also reads landlab's files as landlab writes them: ESRI ASCII from
# esri_ascii.dump and netCDF from write_netcdf (rows south to north, grid
# from the x and y node arrays), which must give the same answer with no
# --align.
set -u
. "$(dirname "$0")/../lib.sh"
shared_data landlab
shared_data dem
DATA=$S
REPOSE=$R
scratch fill-landlab
n=0

# compare REF CAND [args]: print "IoU lakes_ref lakes_cand matched rmse" from the CSV row
measure() {
    "$REPOSE" compare "$@" --threshold-m 1e-9 --format csv >"$T/cmp.csv" 2>"$T/cmp.err"
    rc=$?
    if [ $rc -ne 0 ]; then
        echo "compare exited $rc: $(cat "$T/cmp.err")"
        return 1
    fi
    tail -n 1 "$T/cmp.csv" | awk -F, '{print $5, $9, $10, $11, $19}'
}

for ref in "$DATA"/landlab/*_lmb_depth.tif; do
    b=$(basename "$ref" _lmb_depth.tif)
    dem="$DATA/dem/$b.tif"
    [ -f "$dem" ] || continue
    begin "$b"
    out="$T/$b"
    if ! "$REPOSE" fill "$dem" "$out" --connectivity 4 --nodata wall --boundary open \
            >"$T/fill.out" 2>"$T/fill.err"; then
        bad "$b: repose fill failed: $(cat "$T/fill.err")"
        continue
    fi
    set -- $(measure "$ref" "$out/depth.tif")
    if [ $# -ne 5 ]; then
        bad "$b: $*"
        continue
    fi
    n=$((n + 1))
    echo "$b: IoU $1, lakes landlab $2 repose $3 matched $4, depth RMSE $5 m"
    if [ "$1" != 1 ] || [ "$2" != "$3" ] || [ "$2" != "$4" ]; then
        bad "$b: a 4-connected fill with nodata walls must reproduce LakeMapperBarnes exactly"
    fi
    # depths agree to rounding: landlab works in double, the DEM is at most float32
    if ! awk -v r="$5" 'BEGIN { exit !(r + 0 < 1e-6) }'; then
        bad "$b: depth RMSE $5 m against landlab"
    fi
    # landlab's own file formats of the same run
    for f in "$DATA/landlab/$b.depression__depth.asc" "$DATA/landlab/$b.nc"; do
        [ -f "$f" ] || continue
        set -- $(measure "$f" "$out/depth.tif")
        echo "  $(basename "$f"): IoU ${1:-?}, lakes ${2:-?} / ${3:-?}, matched ${4:-?}"
        if [ "${1:-}" != 1 ] || [ "${4:-}" != "${2:-x}" ]; then
            bad "$b: landlab's $(basename "$f") read differently from its GeoTIFF"
        fi
    done
done

# netCDF: drainage area and discharge are compared when both sides have them.
nc="$DATA/landlab/R_volcano.nc"
if [ -f "$nc" ]; then
    begin "netCDF: drainage area and discharge compared; a variable named as GDAL names it"
    "$REPOSE" compare "$nc" "$nc" >"$T/nc.txt" 2>&1
    if ! grep -q "^drainage area (m^2) over 5307 cells: mean error 0," "$T/nc.txt" ||
       ! grep -q "^discharge (m^3/s) over 5307 cells: mean error 0," "$T/nc.txt"; then
        bad "netCDF fields: drainage_area and surface_water__discharge not compared"
        cat "$T/nc.txt"
    fi
    # The netCDF variable named explicitly, as GDAL names subdatasets.
    set -- $(measure "NETCDF:\"$nc\":depression__depth" "$DATA/landlab/R_volcano_lmb_depth.tif")
    if [ "${1:-}" != 1 ]; then
        bad "NETCDF:\"...\":depression__depth against the GeoTIFF: IoU ${1:-?}"
    fi
fi

[ $n -gt 0 ] || bad "no landlab reference was compared"
echo "$n DEMs compared with landlab"
finish
