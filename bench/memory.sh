#!/bin/sh
# bench/memory.sh - the bytes per cell of each step method, as the run
# refuses DEMs by them (rp_step_method.bytes_per_cell; run_guard.c): the
# peak RSS of whole runs (/usr/bin/time, or the run's own "peak memory"
# line) on generated 200 x 200 and 400 x 400 DEMs, two steps each; the
# difference over the difference in cells leaves out what does not grow
# with the DEM (the binary, GDAL's drivers).  Writes
# build/bench/memory.csv; part of make bench.
BUILD=${BUILD:-build}
R="$(pwd)/$BUILD/repose"
OUT=${BENCH_OUT:-$BUILD/bench}
mkdir -p "$OUT" && OUT=$(cd "$OUT" && pwd)
T=$(mktemp -d /tmp/repose-mem-XXXXXX) || exit 1
trap 'rm -rf "$T"' EXIT
CSV="$OUT/memory.csv"
echo "method,peak_kb_200,peak_kb_400,bytes_per_cell" > "$CSV"
for n in 200 400; do "$BUILD/mkdem" demo "$T/d$n.tif" $n >/dev/null || exit 1; done
peak() { # JOB: the run's peak memory in kB, from its done: line
    "$R" run "$1" 2>&1 | sed -n 's/.*peak memory \([0-9]*\) kB.*/\1/p' | tail -n 1
}
for m in direct alg sand; do
    case $m in
    direct) extra="solver: {method: direct}" ;;
    alg) extra="solver: {method: alg, max_iterations: 2}" ;;
    sand) extra="material: sand
repose_angle_deg: 30
solver: {formulation: full, max_iterations: 2}" ;;
    esac
    for n in 200 400; do
        printf 'dem: d%s.tif\nsources:\n  - {shape: uniform, rate_mm_per_h: 10}\ntime: {end: 2h, step: 1h}\noutput: {dir: o-%s-%s}\n%s\n' \
            $n $m $n "$extra" > "$T/$m$n.yaml"
        eval "p$n=\$(peak \"\$T/\$m\$n.yaml\")"
    done
    echo "$m,$p200,$p400,$(awk -v a="$p200" -v b="$p400" 'BEGIN { printf "%.0f", (b - a) * 1024 / 120000 }')" >> "$CSV"
done
cat "$CSV"
