#!/bin/sh
# test_hostile.sh - hostile and odd inputs (issue 5): every case ends in a
# correct run or a clear error with the documented exit code (README:
# 2 usage, 3 bad job, 5 input, 6 output, 1 internal), and never in a crash
# (exit >= 128 or a sanitizer report), a hang (each command runs under
# `timeout 60`; 124 means it hung) or a half-written output (a failed run
# leaves its output folder without any raster, series or summary).  A
# correct run is checked against what it must give (mass balance, the
# rain volume on non-square cells and on a resampled rain raster, the
# degree conversion said in a "note:" line).
#
# One line per case.  HOSTILE_TABLE=FILE also writes the cases and their
# outcomes as the rows of a Markdown table (tests/README.md holds it).
# POSIX sh; cwd = the repository; BUILD (default build) holds repose and
# mkdem; gdal_translate and gdal_create come from gdal-bin.  Exit 0 pass,
# 1 fail, 77 skip.
. "$(dirname "$0")/../lib.sh"
need gdal_translate gdal_create timeout
[ -x "$R" ] && [ -x "$MK" ] || skip_all "build $R and $MK first"
scratch hostile
TABLE=${HOSTILE_TABLE:-}
[ -n "$TABLE" ] && : > "$TABLE"

# ---- the harness ----

# check NAME EXPECTED PIECE WHAT OUTDIR CMD...: run CMD (under timeout),
# want exit EXPECTED and PIECE in its stderr; OUTDIR (or "-") must hold a
# complete run when EXPECTED is 0 and nothing that looks like an output
# otherwise.  WHAT describes the case for the table.  Sets $rc.
check() {
    name=$1; want=$2; piece=$3; what=$4; outdir=$5; shift 5
    timeout 60 "$@" >"$T/stdout" 2>"$T/stderr"; rc=$?
    why=""
    if [ $rc -eq 124 ]; then why="hung (killed after 60 s)"
    elif [ $rc -ge 128 ]; then why="crashed (exit $rc)"
    elif grep -q "ERROR: AddressSanitizer\|runtime error:\|ERROR: LeakSanitizer" "$T/stderr"; then
        why="sanitizer report"
    elif [ $rc -ne "$want" ]; then why="exit $rc, expected $want"
    elif [ -n "$piece" ] && ! grep -qF -- "$piece" "$T/stderr"; then why="message lacks <$piece>"
    elif [ "$outdir" != "-" ] && [ "$want" -eq 0 ] && ! grep -q '"exit_code": 0' "$outdir/summary.json" 2>/dev/null; then
        why="no complete summary.json"
    elif [ "$outdir" != "-" ] && [ "$want" -ne 0 ] && [ -d "$outdir" ] \
         && [ -n "$(find "$outdir" -name '*.tif' -o -name '*.h5' -o -name 'summary.json' | head -n 1)" ]; then
        why="a failed run left outputs: $(find "$outdir" -type f | head -n 3 | tr '\n' ' ')"
    fi
    if [ -n "$piece" ]; then
        msg=$(grep -F -- "$piece" "$T/stderr" | head -n 1 | sed 's/^[0-9TZ:-]* repose: //')
    else # a run: its totals
        msg=$(grep "done:" "$T/stderr" | head -n 1 | sed 's/.*done: [0-9]* steps, //; s/, [0-9]* iterations.*//')
    fi
    outcome=$( [ "$want" -eq 0 ] && echo "runs" || echo "refused")
    if [ -n "$why" ]; then
        fail "$name: $why"
        sed 's/^/    /' "$T/stderr" | tail -n 15
        return 1
    fi
    pass "$name: exit $rc ($outcome)${msg:+: $msg}"
    if [ -n "$TABLE" ]; then
        shown=$(printf '%s' "$msg" | sed "s|$T/||g; s|$T|TMP|g; s/|/\\\\|/g" | cut -c 1-200)
        printf '| %s | %s | %s | %s |\n' "$what" "$rc" "$outcome" "$shown" >> "$TABLE"
    fi
    return 0
}

# more NAME CONDITION-TEXT: a failed extra check of a case that ran
more_fail() { fail "$1: $2"; }

# The first number after "KEY": in a summary.json (one key per line).
jnum() { sed -n "s/^ *\"$1\": *\([-0-9.eE+]*\).*/\1/p" "$2" | head -n 1; }

# near A B REL: |A - B| <= REL * |B|
near() { awk -v a="$1" -v b="$2" -v r="$3" 'BEGIN { d = a - b; if (d < 0) d = -d; m = b < 0 ? -b : b; exit !(d <= r * m) }'; }

# job NAME DEM [EXTRA-YAML]: $T/NAME.yaml with 5 mm/h of rain for 2 h
# into $T/out-NAME; jobsrc NAME DEM SOURCE [EXTRA-YAML] with another source.
jobsrc() {
    printf 'dem: %s\nsources:\n  - %s\ntime: {end: 2h, step: 1h}\noutput: {dir: out-%s}\n%s\n' \
        "$2" "$3" "$1" "${4:-}" > "$T/$1.yaml"
}
job() { jobsrc "$1" "$2" "{shape: uniform, rate_mm_per_h: 5}" "${3:-}"; }

"$MK" bowl "$T/bowl.tif" 10 >/dev/null || { echo "FAIL mkdem"; exit 1; }
B=$T/bowl.tif

# ---- job files ----

# a billion laughs: nine levels of ten aliases (10^9 strings if expanded)
{
    printf 'dem: bowl.tif\ntime: {end: 1h}\nl0: &l0 [a, a, a, a, a, a, a, a, a, a]\n'
    for l in 1 2 3 4 5 6 7 8 9; do
        p=$((l - 1))
        printf 'l%d: &l%d [*l%d, *l%d, *l%d, *l%d, *l%d, *l%d, *l%d, *l%d, *l%d, *l%d]\n' \
            $l $l $p $p $p $p $p $p $p $p $p $p
    done
} > "$T/laughs.yaml"
check laughs 3 "unknown key <l0>" "YAML billion laughs (9 levels of 10 aliases)" - \
    "$R" validate "$T/laughs.yaml"

# the same idea where the reader must follow the aliases: 40000 uses of one source
{
    printf 'dem: bowl.tif\ntime: {end: 1h}\nsources:\n  - &s {shape: uniform, rate_mm_per_h: 1}\n'
    awk 'BEGIN { for (k = 0; k < 40000; k++) print "  - *s" }'
} > "$T/aliases.yaml"
check aliases 3 "more than 200000 nodes to read" "40 000 aliases of one source (read, not skipped)" - \
    "$R" validate "$T/aliases.yaml"

awk 'BEGIN { s = ""; for (k = 0; k < 100000; k++) s = s "x"; print "time: {end: 1h}"; print "dem: " s }' > "$T/long.yaml"
check long-string 3 "longer than the limit of 4096" "a 100 000-byte string" - "$R" validate "$T/long.yaml"

awk 'BEGIN { printf "dem: bowl.tif\ntime: {end: 1h}\n"; for (k = 0; k < 340000; k++) print "# padding padding padding padding padding padding" }' > "$T/big.yaml"
check huge-file 3 "larger than 16 MiB" "a 17 MB job file" - "$R" validate "$T/big.yaml"

awk 'BEGIN { s = ""; for (k = 0; k < 200000; k++) s = s "["; print s }' > "$T/deep.yaml"
check deep-nesting 3 "nested deeper than 32 levels" "200 000 nested [" - "$R" validate "$T/deep.yaml"

check junk-tif 3 "YAML syntax error" "binary junk: a GeoTIFF given as the job" - "$R" run "$B"
gzip -c "$B" > "$T/junk.gz"
check junk-gz 3 "YAML syntax error" "binary junk: gzip data" - "$R" validate "$T/junk.gz"
check dev-zero 3 "job file" "the job file is /dev/zero (endless NUL bytes)" - "$R" validate /dev/zero
check job-dir 5 "cannot read job file" "the job file is a folder" - "$R" validate "$T"

printf -- '- dem: bowl.tif\n- time: {end: 1h}\n' > "$T/list.yaml"
check list-doc 3 "the job file is a list" "a document that is a list" - "$R" validate "$T/list.yaml"
printf '' > "$T/empty.yaml"
check empty-doc 3 "the job file is empty" "an empty job file" - "$R" validate "$T/empty.yaml"

{ printf 'time: {end: 1h}\ndem: "x['; awk 'BEGIN { for (k = 0; k < 3000; k++) printf "/"; }'; printf 'a*"\n'; } > "$T/slashes.yaml"
check glob-slashes 5 "matches no file" "a dem pattern of 3000 slashes (overflowed glob's stack; fuzz find)" - \
    "$R" validate "$T/slashes.yaml"
job noglob 'tiles/*.tif'
check glob-nomatch 5 "matches no file" "a dem pattern that matches nothing" - "$R" validate "$T/noglob.yaml"

job setjob "$B"
check set-unknown 3 "--set solver.r9=8: solver: unknown key <r9> (did you mean <r1>?)" \
    "--set of an unknown key" - "$R" validate "$T/setjob.yaml" --set solver.r9=8
check set-long 3 "longer than the limit" "--set with a 100 000-byte value" - \
    "$R" validate "$T/setjob.yaml" --set "dem=$(awk 'BEGIN { for (k = 0; k < 100000; k++) printf "x" }')"
check set-malformed 2 "expected KEY=VALUE" "--set without =" - "$R" validate "$T/setjob.yaml" --set solver.r2

# ---- rasters ----

cat > "$T/huge.vrt" <<'EOF'
<VRTDataset rasterXSize="1000000" rasterYSize="1000000">
  <GeoTransform>0, 1, 0, 1000000, 0, -1</GeoTransform>
  <VRTRasterBand dataType="Float32" band="1"><NoDataValue>-9999</NoDataValue></VRTRasterBand>
</VRTDataset>
EOF
job huge huge.vrt
check huge-vrt 5 "--max-cells raises it" "10^6 x 10^6 cells (a VRT pointing at nothing)" "$T/out-huge" \
    "$R" run "$T/huge.yaml"
grep -q "120.0 TB" "$T/stderr" && grep -q "the limit is" "$T/stderr" || more_fail huge-vrt "message lacks the memory or the limit"
if gdal_create -q -of GTiff -outsize 1000000 1000000 -ot Byte -co SPARSE_OK=YES \
       -co BLOCKYSIZE=1000000 "$T/huge.tif" 2>/dev/null; then
    job hugetif huge.tif
    check huge-tif 5 "--max-cells raises it" "10^6 x 10^6 cells (a sparse GeoTIFF of 252 bytes)" \
        "$T/out-hugetif" "$R" run "$T/hugetif.yaml"
fi
check huge-raised 1 "out of memory for DEM" "the same with --max-cells 1e13 (8 TB to allocate)" \
    "$T/out-huge" env ASAN_OPTIONS="${ASAN_OPTIONS:+$ASAN_OPTIONS:}allocator_may_return_null=1" \
    "$R" run "$T/huge.yaml" --max-cells 1e13

# NaN and Inf heights: a raw float32 grid (little-endian) behind a VRT,
# 4 x 4 of 5 m with a pit of 1 m, NaN, +Inf and -Inf inside.
f5='\000\000\240\100'; f1='\000\000\200\077'; nan='\000\000\300\177'; pinf='\000\000\200\177'; minf='\000\000\200\377'
printf "$f5$f5$f5$f5$f5$nan$f1$f5$f5$pinf$minf$f5$f5$f5$f5$f5" > "$T/nan.raw"
cat > "$T/nan.vrt" <<'EOF'
<VRTDataset rasterXSize="4" rasterYSize="4">
  <GeoTransform>0, 10, 0, 40, 0, -10</GeoTransform>
  <VRTRasterBand dataType="Float32" band="1" subClass="VRTRawRasterBand">
    <SourceFilename relativetoVRT="1">nan.raw</SourceFilename>
    <ByteOrder>LSB</ByteOrder>
  </VRTRasterBand>
</VRTDataset>
EOF
gdal_translate -q "$T/nan.vrt" "$T/nan.tif"
job nan nan.tif "boundary: closed
nodata: wall"
if check nan-inf 0 "" "NaN, +Inf and -Inf heights (no nodata declared; walls, closed edge: 13 m3 stay)" \
       "$T/out-nan" "$R" run "$T/nan.yaml"; then
    s=$(jnum stored_m3 "$T/out-nan/summary.json")
    near "$s" 13 1e-9 || more_fail nan-inf "stored $s m3, expected 13 (the 13 finite cells)"
fi

gdal_create -q -of GTiff -outsize 6 4 -bands 1 -ot Float32 -burn -9999 -a_nodata -9999 "$T/nd.tif"
job nodata nd.tif
check all-nodata 5 "nodata" "every cell nodata" "$T/out-nodata" "$R" run "$T/nodata.yaml"

printf 'ncols 1\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 10\n5\n' > "$T/one.asc"
job one one.asc
check 1x1-open 0 "" "1 x 1 DEM, open edge (the cell drains)" "$T/out-one" "$R" run "$T/one.yaml"
job onec one.asc "boundary: closed"
if check 1x1-closed 0 "" "1 x 1 DEM, closed edge (all rain stays: 1 m3)" "$T/out-onec" "$R" run "$T/onec.yaml"; then
    s=$(jnum stored_m3 "$T/out-onec/summary.json")
    near "$s" 1 1e-9 || more_fail 1x1-closed "stored $s m3, expected 1"
fi
printf 'ncols 7\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 10\n5 4 3 1 3 4 5\n' > "$T/row.asc"
job row row.asc "boundary: closed"
if check 1xN 0 "" "7 x 1 DEM (one row), closed: 7 m3 stored" "$T/out-row" "$R" run "$T/row.yaml"; then
    s=$(jnum stored_m3 "$T/out-row/summary.json")
    near "$s" 7 1e-9 || more_fail 1xN "stored $s m3, expected 7"
fi
printf 'ncols 1\nnrows 7\nxllcorner 0\nyllcorner 0\ncellsize 10\n5\n4\n3\n1\n3\n4\n5\n' > "$T/col.asc"
job col col.asc
check Nx1 0 "" "1 x 7 DEM (one column), open" "$T/out-col" "$R" run "$T/col.yaml"

# non-square cells: the 10 x 10 bowl stretched to 40 m x 20 m cells; a
# closed edge keeps all rain: in = stored = 5 mm/h * 2 h * 400 m * 200 m
gdal_translate -q -a_ullr 0 200 400 0 "$B" "$T/rect.tif"
job rect rect.tif "boundary: closed"
if check non-square 0 "" "non-square cells (40 m x 20 m), closed: rain volume exact" "$T/out-rect" \
       "$R" run "$T/rect.yaml"; then
    i=$(jnum in_m3 "$T/out-rect/summary.json"); s=$(jnum stored_m3 "$T/out-rect/summary.json")
    near "$i" 800 1e-12 && near "$s" 800 1e-9 || more_fail non-square "in $i, stored $s m3, expected 800"
fi

cat > "$T/rot.vrt" <<EOF
<VRTDataset rasterXSize="10" rasterYSize="10">
  <GeoTransform>0, 40, 5, 400, 5, -40</GeoTransform>
  <VRTRasterBand dataType="Float32" band="1">
    <SimpleSource><SourceFilename>$B</SourceFilename><SourceBand>1</SourceBand></SimpleSource>
  </VRTRasterBand>
</VRTDataset>
EOF
job rot rot.vrt
check rotated 5 "rotated geotransform" "a rotated geotransform" "$T/out-rot" "$R" run "$T/rot.yaml"

# geographic degrees: 10 x 10 cells of 0.0005 deg near 45 N (about 39 x 56 m);
# a disk of 100 m radius must take a few cells, not the tile (degrees vs m)
gdal_translate -q -a_srs EPSG:4326 -a_ullr 6 45.005 6.005 45 "$B" "$T/geo.tif"
jobsrc geo geo.tif "{shape: disk, rate_mm_per_h: 5, center: [6.0025, 45.0025], radius_m: 100}" \
    "boundary: closed"
if check geographic 0 "note: DEM" "geographic CRS in degrees (cells converted to metres, said in a note)" \
       "$T/out-geo" "$R" run "$T/geo.yaml"; then
    grep -q "geographic coordinates" "$T/stderr" || more_fail geographic "no note on the conversion"
    i=$(jnum in_m3 "$T/out-geo/summary.json")
    # the tile is ~393 m x 556 m: the whole would get 2186 m3; a 100 m disk ~ 314 m3
    awk -v i="$i" 'BEGIN { exit !(i > 100 && i < 600) }' || more_fail geographic "in $i m3: the disk is not 100 m"
fi

# a projected CRS in US survey feet: cells converted, said in a note
gdal_translate -q -a_srs EPSG:2229 -a_ullr 6000000 2000400 6000400 2000000 "$B" "$T/feet.tif"
job feet feet.tif
check feet 0 "US survey foot" "a projected CRS in US survey feet (cells converted, said in a note)" \
    "$T/out-feet" "$R" run "$T/feet.yaml"

# heights in feet (the band's unit type): converted, said in a note
cat > "$T/ft.vrt" <<EOF
<VRTDataset rasterXSize="10" rasterYSize="10">
  <GeoTransform>0, 40, 0, 400, 0, -40</GeoTransform>
  <VRTRasterBand dataType="Float32" band="1"><UnitType>ft</UnitType>
    <SimpleSource><SourceFilename>$B</SourceFilename><SourceBand>1</SourceBand></SimpleSource>
  </VRTRasterBand>
</VRTDataset>
EOF
job ft ft.vrt
check heights-feet 0 "heights in ft converted to metres" "heights in feet (band unit type ft; converted, said in a note)" \
    "$T/out-ft" "$R" run "$T/ft.yaml"

# float32's lowest as an undeclared nodata
gdal_create -q -of GTiff -outsize 4 3 -bands 1 -ot Float32 -burn -3.4028234663852886e38 "$T/lowest.tif"
job lowest lowest.tif
check undeclared-nodata 5 "declare it as the band's nodata value" \
    "heights of -3.4e38 (float32's lowest, an undeclared nodata)" "$T/out-lowest" "$R" run "$T/lowest.yaml"

cp tests/fuzz/corpus/dem/found-denormal-cells.tif "$T/denormal.tif" 2>/dev/null && {
    job denormal denormal.tif
    check denormal-cells 5 "too small to tell apart" "cells of 2e-314 (a broken geotransform; fuzz find)" \
        "$T/out-denormal" "$R" run "$T/denormal.yaml"
}

printf '' > "$T/zero.tif"
job zero zero.tif
check empty-dem 5 "cannot open DEM" "a 0-byte DEM" "$T/out-zero" "$R" run "$T/zero.yaml"
head -c 300 "$B" > "$T/cut.tif"
job cut cut.tif
check truncated-dem 5 "DEM" "a truncated GeoTIFF" "$T/out-cut" "$R" run "$T/cut.yaml"
job band2 bowl.tif "band: 2"
check missing-band 5 "band 2 does not exist" "band 2 of a one-band DEM" "$T/out-band2" "$R" run "$T/band2.yaml"

jobsrc outside bowl.tif "{shape: disk, discharge_m3_per_s: 1, center: [100000, 5], radius_m: 30}"
check source-outside 5 "the source covers no cell of the DEM" "a source outside the DEM" "$T/out-outside" \
    "$R" run "$T/outside.yaml"

# a rain raster of 5 mm/h (1.3889e-6 m/s) on a coarser grid offset by a
# third of a cell and wider than the DEM: resampled, the volume is exact
gdal_create -q -of GTiff -outsize 7 7 -bands 1 -ot Float64 -burn 1.3888888888888889e-06 \
    -a_ullr -100 500 600 -200 "$T/rain.tif"
jobsrc rain bowl.tif "{shape: raster, path: rain.tif}" "boundary: closed"
if check rain-grid 0 "" "a rain raster on another grid (resampled; volume exact)" "$T/out-rain" \
       "$R" run "$T/rain.yaml"; then
    i=$(jnum in_m3 "$T/out-rain/summary.json")
    near "$i" 1600 1e-9 || more_fail rain-grid "in $i m3, expected 1600"
fi
# the same rain in degrees while the DEM is in UTM: reprojected
gdal_translate -q -a_srs EPSG:32632 -a_ullr 500000 5000400 500400 5000000 "$B" "$T/utm.tif"
gdal_create -q -of GTiff -outsize 5 5 -bands 1 -ot Float64 -burn 1.3888888888888889e-06 -a_srs EPSG:4326 \
    -a_ullr 8.99 45.17 9.02 45.14 "$T/rain4326.tif"
jobsrc rainutm utm.tif "{shape: raster, path: rain4326.tif}" "boundary: closed"
if check rain-crs 0 "" "a rain raster in another CRS (degrees onto UTM; reprojected)" "$T/out-rainutm" \
       "$R" run "$T/rainutm.yaml"; then
    i=$(jnum in_m3 "$T/out-rainutm/summary.json")
    near "$i" 1600 1e-9 || more_fail rain-crs "in $i m3, expected 1600"
fi
gdal_create -q -of GTiff -outsize 3 3 -bands 1 -ot Float64 -burn 1e-6 -a_ullr 5000 5000 5300 4700 "$T/far.tif"
jobsrc rainfar bowl.tif "{shape: raster, path: far.tif}"
check rain-disjoint 5 "gives no positive rate" "a rain raster that misses the DEM" "$T/out-rainfar" \
    "$R" run "$T/rainfar.yaml"

finish
