#!/bin/sh
# bench/alg.sh (part of make bench): water's augmented Lagrangian (method
# alg) on the shipped bowl and plane scenes, side by side with an earlier
# build when BEFORE names its build folder (as bench/sand.sh).  Each row:
# the median wall time of RUNS runs, iterations, steps not converged, the
# mass error, and the final depth against direct (the exact step, run by
# the after build): max and RMS |depth - direct| in metres.
# Output: $BENCH_OUT/alg.csv (default build/bench/alg.csv).
BUILD=${BUILD:-build}
OUT=${BENCH_OUT:-$BUILD/bench}
mkdir -p "$OUT" && OUT=$(cd "$OUT" && pwd)
RUNS=${RUNS:-3}
ROOT=$(pwd)
CSV="$OUT/alg.csv"
echo "scene,build,wall_s_median,runs,iterations_total,iterations_max_per_step,steps_not_converged,mass_error_max_abs,max_depth_error_vs_direct_m,rms_depth_error_vs_direct_m" > "$CSV"
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
val() { python3 -c "import json,sys; o=json.load(open(sys.argv[1]))
for k in sys.argv[2].split('.'): o=o.get(k, 'nan') if isinstance(o, dict) else 'nan'
print(o)" "$1" "$2"; }
for scene in bowl plane; do
    for method in direct alg; do
        sed "s#\.\./data/#$ROOT/data/#; s#dir: out/$scene#dir: $OUT/alg-$scene-$method-BUILD#" \
            "$ROOT/config/$scene.yaml" > "$OUT/alg-$scene-$method.yaml"
        printf 'solver: {method: %s}\n' "$method" >> "$OUT/alg-$scene-$method.yaml"
    done
    sed "s#-BUILD#-after#" "$OUT/alg-$scene-direct.yaml" > "$OUT/alg-$scene-direct-run.yaml"
    "$BUILD/repose" run "$OUT/alg-$scene-direct-run.yaml" --quiet 2>/dev/null
    ref="$OUT/alg-$scene-direct-after/depth.tif"
    for b in "after:$BUILD" ${BEFORE:+"before:$BEFORE"}; do
        bn=${b%%:*}; bin=${b#*:}/repose
        job="$OUT/alg-$scene-alg-$bn.yaml"; dir="$OUT/alg-$scene-alg-$bn"
        sed "s#-BUILD#-$bn#" "$OUT/alg-$scene-alg.yaml" > "$job"
        : > "$OUT/times"
        for r in $(seq "$RUNS"); do
            rm -rf "$dir"
            "$bin" run "$job" --quiet 2>/dev/null
            [ -f "$dir/summary.json" ] && val "$dir/summary.json" wall_seconds >> "$OUT/times"
        done
        [ -s "$OUT/times" ] || { echo "$scene,$bn,failed" >> "$CSV"; continue; }
        s="$dir/summary.json"
        err=$("$BUILD/rasterdiff" "$dir/depth.tif" "$ref" 2>/dev/null || echo "nan nan")
        echo "$scene,$bn,$(median < "$OUT/times"),$RUNS,$(val "$s" iterations.total),$(val "$s" iterations.max_per_step),$(val "$s" iterations.steps_not_converged),$(val "$s" volumes.mass_error_max_abs),$(echo "$err" | awk '{print $1 "," $2}')" >> "$CSV"
    done
done
column -s, -t < "$CSV" 2>/dev/null || cat "$CSV"
echo "bench: CSV in $CSV"
