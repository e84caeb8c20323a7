#!/bin/sh
# bench/direct_same.sh REF [NEW] - do two repose binaries give the same
# water runs?  For changes to the direct step that must not change its
# answer (speed, memory): REF is a binary built from the commit before
# (e.g. a copy of build/repose made there), NEW defaults to build/repose.
# Runs the same jobs with both - generated DEMs (mkbench nested, fractal,
# lake) and, when ../shared/data/dem is there, real ones - on 4 and 8
# neighbours and both routings, several steps with snapshots every other
# step (depth, flux and lakes rasters, series.h5 with the flux), and
# compares: steps.csv (volumes to all 17 digits, wall time left out),
# series.h5 (every field of every snapshot, h5diff, exact) and the final
# rasters (rasterdiff: max difference 0).  Prints one line a case and
# "N same, N differ"; exits 1 when any differs.  Not a test: it needs a
# second binary.
set -u
REF=${1:?usage: bench/direct_same.sh REF_BINARY [NEW_BINARY]}
NEW=${2:-${BUILD:-build}/repose}
BUILD=${BUILD:-build}
MK=$BUILD/mkbench
RD=$BUILD/rasterdiff
for b in "$REF" "$NEW" "$MK" "$RD"; do
    [ -x "$b" ] || { echo "bench/direct_same.sh: <$b> not built"; exit 2; }
done
command -v h5diff >/dev/null || { echo "bench/direct_same.sh: h5diff (hdf5-tools) missing"; exit 2; }
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
# copies, so that a rebuild meanwhile changes neither
cp "$REF" "$T/ref.bin" && cp "$NEW" "$T/new.bin" && cp "$MK" "$T/mk.bin" && cp "$RD" "$T/rd.bin" ||
    exit 2
REF=$T/ref.bin
NEW=$T/new.bin
MK=$T/mk.bin
RD=$T/rd.bin
shared="$(cd "$(dirname "$0")/../.." && pwd)/shared/data/dem"
SIZE=${SIZE:-400}
dems=""
for k in nested fractal lake; do
    "$MK" "$k" "$SIZE" "$T/$k.tif" >/dev/null || exit 2
    dems="$dems $T/$k.tif"
done
for f in taudem_MED_01_01 gmt_Kilauea lidar_pothole_dem spDataLarge_nz_elev ${REAL_MORE:-}; do
    [ -f "$shared/$f.tif" ] && dems="$dems $shared/$f.tif"
done
same=0
differ=0
for dem in $dems; do
    for sv in "4 proportional" "8 proportional" "8 steepest"; do
        set -- $sv
        name=$(basename "$dem" .tif)-$1-$2
        for which in ref new; do
            printf 'dem: %s\nsources:\n  - shape: uniform\n    rate_mm_per_h: 10\ntime: {end: 6h, step: 1h, output_every: 2h}\nsolver: {method: direct, connectivity: %s, routing: %s}\noutput: {dir: %s, flux: true, rasters: [depth, flux, lakes], quicklooks: false}\n' \
                "$dem" "$1" "$2" "$T/$which" > "$T/job.yaml"
            rm -rf "$T/$which"
            bin=$REF
            [ $which = new ] && bin=$NEW
            "$bin" run "$T/job.yaml" --quiet > "$T/$which.log" 2>&1
            echo "exit $?" >> "$T/$which.log"
            # steps.csv without wall_seconds (the last column)
            sed 's/,[^,]*$//' "$T/$which/steps.csv" > "$T/$which.csv" 2>/dev/null
        done
        why=""
        cmp -s "$T/ref.csv" "$T/new.csv" || why="$why steps.csv"
        [ "$(tail -n 1 "$T/ref.log")" = "$(tail -n 1 "$T/new.log")" ] || why="$why exit"
        [ -s "$T/ref.csv" ] || why="$why no-steps.csv"
        for v in depth flux_x flux_y; do
            h5diff -q "$T/ref/series.h5" "$T/new/series.h5" "/$v" "/$v" >/dev/null 2>&1 ||
                why="$why series:$v"
        done
        for r in depth flux lakes; do
            d=$("$RD" "$T/ref/$r.tif" "$T/new/$r.tif" 2>&1)
            [ "${d%% *}" = 0 ] || why="$why $r.tif($d)"
        done
        if [ -z "$why" ]; then
            same=$((same + 1))
            echo "same    $name"
        else
            differ=$((differ + 1))
            echo "DIFFERS $name:$why"
        fi
    done
done
echo "$same same, $differ differ"
[ "$differ" = 0 ]
