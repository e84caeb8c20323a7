#!/bin/sh
# bench/sand.sh (part of make bench): speed against accuracy for sand.
# The cone from a point source on a flat closed table (docs/MATH.md 2: one
# implicit step is exact, so every error is the solver's): for grids of N
# cells across and each formulation, the median wall time of RUNS runs,
# the iterations, and the apex height error against H = gamma R,
# R = (3 Q t / (pi gamma))^(1/3).  The full formulation is capped at
# FULL_IT iterations (it does not converge; its error at the cap is the
# point).  Output: build/bench/sand.csv.
BUILD=${BUILD:-build}
R="$BUILD/repose"
OUT=${BENCH_OUT:-$BUILD/bench}
mkdir -p "$OUT" && OUT=$(cd "$OUT" && pwd)
CSV="$OUT/sand.csv"
RUNS=${RUNS:-3}
FULL_IT=${FULL_IT:-300}
echo "cells_across,formulation,wall_s_median,iterations,steps_not_converged,apex_height_m,exact_m,height_error_pct,peak_rss_kb" > "$CSV"
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
val() { python3 -c "import json,sys; o=json.load(open(sys.argv[1]))
for k in sys.argv[2].split('.'): o=o[k]
print(o)" "$1" "$2"; }
for N in ${SIZES:-21 41 81}; do
    "$BUILD/mkdem" flat-table "$OUT/table-$N.tif" "$N" || exit 1
    # the table is 1 m across; centre cell of an odd grid; R = 0.4 m at t = 1 s
    c=$(python3 -c "print(($N // 2 + 0.5) / $N)")
    Q=$(python3 -c "import math; print(math.pi * 0.4 ** 3 / 3)")
    for form in reduced obstacle full; do
        [ "$form" = full ] && [ "$N" -gt 41 ] && continue
        it=20000; [ "$form" = full ] && it=$FULL_IT
        dir="$OUT/sand-$N-$form"
        cat > "$OUT/sand-$N-$form.yaml" <<Y
dem: $OUT/table-$N.tif
material: sand
repose_angle_deg: 45
boundary: closed
sources:
  - {shape: disk, center: [$c, $c], radius_m: 0, discharge_m3_per_s: $Q}
time: {end: 1, step: 1}
solver: {formulation: $form, max_iterations: $it}
output: {dir: $dir, rasters: [depth]}
Y
        : > "$OUT/times"
        for r in $(seq "$RUNS"); do
            "$R" run "$OUT/sand-$N-$form.yaml" --quiet --log "$OUT/sand-$N-$form.log" 2>/dev/null || true
            [ -f "$dir/summary.json" ] && val "$dir/summary.json" wall_seconds >> "$OUT/times"
        done
        [ -s "$OUT/times" ] || { echo "$N,$form,failed" >> "$CSV"; continue; }
        wall=$(median < "$OUT/times")
        H=$(val "$dir/summary.json" pile.height_max_m)
        its=$(val "$dir/summary.json" iterations.total)
        nc=$(val "$dir/summary.json" iterations.steps_not_converged)
        rss=$(grep -o 'peak memory [0-9]*' "$OUT/sand-$N-$form.log" | tail -n 1 | awk '{print $3}')
        python3 -c "import sys; H=float(sys.argv[1]); print('%s,%s,%.3g,%s,%s,%.5f,0.4,%+.2f,%s' % (sys.argv[2], sys.argv[3], float(sys.argv[4]), sys.argv[5], sys.argv[6], H, 100 * (H / 0.4 - 1), sys.argv[7]))" \
            "$H" "$N" "$form" "$wall" "$its" "$nc" "$rss" >> "$CSV"
    done
done
column -s, -t < "$CSV" 2>/dev/null || cat "$CSV"
