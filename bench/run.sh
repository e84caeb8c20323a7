#!/bin/sh
# make bench: the baseline every later speed-up is measured against.
# For each shipped scene (and SainteHelens.tif from ../shared/data when
# present) and each method, three runs; the CSV row holds the medians of
# wall time, cells x steps per second, outer and inner iterations per
# step, peak memory, and the error of the final depth against direct.
# Times are medians of several runs: these machines are shared and noisy.
BUILD=${BUILD:-build}
R="$BUILD/repose"
OUT=${BENCH_OUT:-$BUILD/bench}
mkdir -p "$OUT" && OUT=$(cd "$OUT" && pwd)   # job files take paths from their folder
CSV="$OUT/water.csv"
RUNS=${RUNS:-3}
mkdir -p "$OUT"
shared="$(cd "$(dirname "$0")/../.." && pwd)/shared/data/dem"
echo "scene,method,cells,steps,wall_s_median,cell_steps_per_s,outer_iter_per_step,inner_iter_per_step,peak_rss_kb,steps_not_converged,max_depth_error_vs_direct_m,rms_depth_error_vs_direct_m,mass_error_max_abs" > "$CSV"

median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
num() { # summary.json dotted key
    python3 - "$1" "$2" 2>/dev/null <<'PY' || sed -n "s/.*\"$(echo "$2" | sed 's/.*\.//')\": *\([-0-9.eE+]*\).*/\1/p" "$1" | head -n 1
import json, sys
o = json.load(open(sys.argv[1]))
for k in sys.argv[2].split("."):
    o = o[k]
print(o)
PY
}

scene() { # name, dem path, job body (without dem/solver/output), alg max_iterations
    name=$1; dem=$2; body=$3; alg_it=${4:-300}
    for method in ${METHODS:-direct alg}; do
        dir="$OUT/$name-$method"
        job="$OUT/$name-$method.yaml"
        printf 'dem: %s\n%s\nsolver: {method: %s, max_iterations: %s}\noutput: {dir: %s, rasters: [depth]}\n' \
            "$dem" "$body" "$method" "$alg_it" "$dir" > "$job"
        : > "$OUT/times"; : > "$OUT/$name-$method.log"
        for r in $(seq "$RUNS"); do
            "$R" run "$job" --quiet --log "$OUT/$name-$method.log" 2>/dev/null || true
            [ -f "$dir/summary.json" ] && num "$dir/summary.json" wall_seconds >> "$OUT/times"
        done
        [ -s "$OUT/times" ] || { echo "$name,$method,failed" >> "$CSV"; continue; }
        wall=$(median < "$OUT/times")
        nx=$(num "$dir/summary.json" grid.nx); ny=$(num "$dir/summary.json" grid.ny)
        steps=$(num "$dir/summary.json" steps)
        it=$(num "$dir/summary.json" iterations.total)
        nc=$(num "$dir/summary.json" iterations.steps_not_converged)
        merr=$(num "$dir/summary.json" volumes.mass_error_max_abs)
        inner=$(grep -o 'inner=[0-9]*' "$OUT/$name-$method.log" | tail -n "$steps" | awk -F= '{s+=$2} END {print s+0}')
        rss=$(grep -o 'peak memory [0-9]*' "$OUT/$name-$method.log" | tail -n 1 | awk '{print $3}')
        err="0 0"
        [ "$method" != direct ] && err=$("$BUILD/rasterdiff" "$dir/depth.tif" "$OUT/$name-direct/depth.tif" 2>/dev/null || echo "nan nan")
        cells=$((nx * ny))
        awk -v n="$name" -v m="$method" -v c="$cells" -v s="$steps" -v w="$wall" -v it="$it" -v inn="$inner" \
            -v rss="$rss" -v nc="$nc" -v e="$err" -v me="$merr" 'BEGIN {
                split(e, E, " ");
                printf "%s,%s,%d,%d,%.4g,%.4g,%.4g,%.4g,%s,%s,%s,%s,%s\n", n, m, c, s, w,
                    (w > 0 ? c * s / w : 0), it / s, inn / s, rss, nc, E[1], E[2], me }' >> "$CSV"
    done
}

rain='sources:
  - shape: uniform
    rate_mm_per_h: 20'
# Few steps each: alg spends seconds to minutes on a step (see README).
scene bowl "$(pwd)/data/bowl.tif" "boundary: closed
$rain
time: {end: 12h, step: 4h}"
scene plane "$(pwd)/data/plane.tif" "$rain
time: {end: 2h, step: 30min}"
scene two-reservoirs "$(pwd)/data/two-reservoirs.tif" "boundary: closed
sources:
  - shape: disk
    center: [405, 145]
    radius_m: 0
    discharge_m3_per_s: 10
time: {end: 48h, step: 12h}"
scene demo "$(pwd)/data/demo.tif" "$rain
time: {end: 24h, step: 6h}" 50
if [ -f "$shared/SainteHelens.tif" ]; then
    # alg on 153,036 cells: a few iterations per step only, to measure its
    # cost per iteration and how far from direct it is after them
    scene SainteHelens "$shared/SainteHelens.tif" "$rain
time: {end: 3h, step: 1h}" 20
else
    echo "bench: $shared/SainteHelens.tif absent; skipped" >&2
fi
column -s, -t < "$CSV" 2>/dev/null || cat "$CSV"
echo "bench: CSV in $CSV"
# repose fill against richdem's Priority-Flood (issue 4)
[ -n "${NO_FILL_BENCH:-}" ] || BUILD=$BUILD sh "$(dirname "$0")/fill.sh"

# ---- water at scale (issue 9): direct against repose fill and the peers ----
# Each figure is the median of RUNS alternating runs, as process CPU seconds
# (user + system, robust on a shared machine) and wall seconds; the ratios
# are of CPU seconds.  Peers cannot be built here: Fill-Spill-Merge's
# figures are PEERS.md's (compute seconds on this kind of machine), so a
# ratio against them compares our whole process with their computation.
[ -n "${NO_SCALE_BENCH:-}" ] || BUILD=$BUILD sh "$(dirname "$0")/water_scale.sh"
