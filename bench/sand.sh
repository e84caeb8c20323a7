#!/bin/sh
# bench/sand.sh (part of make bench): speed against accuracy for sand,
# side by side with an earlier build when BEFORE names its build folder
# (e.g. BEFORE=../before/build, a git worktree of the commit to compare
# with, built with make all).  Rows of build "before" come from it, rows
# of "after" from $BUILD.  CSVs in $BENCH_OUT (default build/bench):
#
#   sand_cone.csv   the cone from a point source on a flat closed table
#                   (docs/MATH.md 2: one implicit step is exact), N cells
#                   across (SIZES, default 41 81 161), formulation auto:
#                   median wall time of RUNS runs, outer iterations (the
#                   grid-refinement figure: within 2x from 41 to 161 is
#                   the goal), apex height against H = gamma R,
#                   R = (3 Q t / (pi gamma))^(1/3).
#   sand_roof.csv   the square table, the whole DEM, open edge, uniform
#                   w = 1 to the steady roof in one step: the centre's
#                   height against gamma times its distance to the DEM's
#                   edge (0.5 m on the unit square).
#   sand_paper.csv  config/paper-fig1..5 (PAPER=0 skips them; they take
#                   minutes each before): wall time, iterations, steps not
#                   converged, mass error, the formulation used; and
#   sand_paper_regions.csv  each final pile by region of its support
#                   (bench/paper_stats.py: cells covered, volume, depth;
#                   the share of the platform's step that is buried).
#
# Columns: case,build,formulation,wall_s_median,runs,iterations_total,
# iterations_max_per_step,steps_not_converged,value,exact,error_pct
# (value/exact/error_pct: the apex or centre height for cone and roof; the
# pile volume and mass error for the paper scenes).
BUILD=${BUILD:-build}
OUT=${BENCH_OUT:-$BUILD/bench}
mkdir -p "$OUT" && OUT=$(cd "$OUT" && pwd)
RUNS=${RUNS:-3}
ROOT=$(pwd)
HEAD="case,build,formulation,wall_s_median,runs,iterations_total,iterations_max_per_step,steps_not_converged,value,exact,error_pct"
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
val() { python3 -c "import json,sys; o=json.load(open(sys.argv[1]))
for k in sys.argv[2].split('.'): o=o.get(k, 'nan') if isinstance(o, dict) else 'nan'
print(o)" "$1" "$2"; }
builds() { echo "after:$BUILD"; [ -n "${BEFORE:-}" ] && echo "before:$BEFORE"; }

# run CSV CASE BUILDNAME BIN JOB DIR RUNS VALUEKEY EXACT
run() {
    csv=$1; case_=$2; bname=$3; bin=$4; job=$5; dir=$6; runs=$7; key=$8; exact=$9
    : > "$OUT/times"
    for r in $(seq "$runs"); do
        rm -rf "$dir"
        "$bin" run "$job" --quiet --log "$dir.log" 2>/dev/null
        [ -f "$dir/summary.json" ] && val "$dir/summary.json" wall_seconds >> "$OUT/times"
    done
    [ -s "$OUT/times" ] || { echo "$case_,$bname,failed" >> "$csv"; return; }
    s="$dir/summary.json"
    python3 - "$case_" "$bname" "$(val "$s" method.formulation_name)" "$(median < "$OUT/times")" \
        "$runs" "$(val "$s" iterations.total)" "$(val "$s" iterations.max_per_step)" \
        "$(val "$s" iterations.steps_not_converged)" "$(val "$s" "$key")" "$exact" <<'P' >> "$csv"
import sys
c, b, f, w, r, it, mx, nc, v, ex = sys.argv[1:11]
try:
    err = "%+.3f" % (100.0 * (float(v) / float(ex) - 1.0)) if ex not in ("", "-") else ""
except ValueError:
    err = ""
print("%s,%s,%s,%.4g,%s,%s,%s,%s,%s,%s,%s" % (c, b, f, float(w), r, it, mx, nc, v, ex, err))
P
}

# ---- the cone ------------------------------------------------------------
echo "$HEAD" > "$OUT/sand_cone.csv"
for N in ${SIZES:-41 81 161}; do
    "$BUILD/mkdem" flat-table "$OUT/table-$N.tif" "$N" || exit 1
    c=$(python3 -c "print(($N // 2 + 0.5) / $N)")
    Q=$(python3 -c "import math; print(math.pi * 0.4 ** 3 / 3)")
    cat > "$OUT/cone-$N.yaml" <<Y
dem: $OUT/table-$N.tif
material: sand
repose_angle_deg: 45
boundary: closed
sources:
  - {shape: disk, center: [$c, $c], radius_m: 0, discharge_m3_per_s: $Q}
time: {end: 1, step: 1}
solver: {max_iterations: 50000}
output: {dir: $OUT/cone-$N, rasters: [depth]}
Y
    runs=$RUNS; [ "$N" -gt 100 ] && runs=${RUNS_LARGE:-1}
    for b in $(builds); do
        run "$OUT/sand_cone.csv" "cone-$N" "${b%%:*}" "${b#*:}/repose" "$OUT/cone-$N.yaml" \
            "$OUT/cone-$N" "$runs" pile.height_max_m 0.4
    done
done

# ---- the square table's roof to the DEM's edge ------------------------------
echo "$HEAD" > "$OUT/sand_roof.csv"
for N in ${ROOF_SIZES:-81}; do
    "$BUILD/mkdem" flat-table "$OUT/roof-$N.tif" "$N" || exit 1
    cat > "$OUT/roof-$N.yaml" <<Y
dem: $OUT/roof-$N.tif
material: sand
repose_angle_deg: 45
boundary: open
sources:
  - {shape: uniform, rate_m_per_s: 1}
time: {end: 1, step: 1}
solver: {max_iterations: 50000}
output: {dir: $OUT/roof-$N, rasters: [depth]}
Y
    for b in $(builds); do
        run "$OUT/sand_roof.csv" "roof-$N" "${b%%:*}" "${b#*:}/repose" "$OUT/roof-$N.yaml" \
            "$OUT/roof-$N" "$RUNS" pile.height_max_m 0.5
    done
done

# ---- the paper's scenes ---------------------------------------------------------
echo "$HEAD" > "$OUT/sand_paper.csv"
echo "case,build,region,cells,cells_covered_pct,volume_m3,max_depth_m" > "$OUT/sand_paper_regions.csv"
if [ "${PAPER:-1}" != 0 ]; then
    for f in 1 2 3 4 5; do
        for b in $(builds); do
            bn=${b%%:*}; bd=${b#*:}
            # each build's own job file (the after build's say formulation: auto)
            src="$ROOT/config/paper-fig$f.yaml"
            [ "$bn" = before ] && [ -f "$bd/../config/paper-fig$f.yaml" ] && src="$bd/../config/paper-fig$f.yaml"
            sed "s#\.\./data/#$ROOT/data/#; s#dir: out/paper-fig$f#dir: $OUT/paper-$f-$bn#" "$src" \
                > "$OUT/paper-$f-$bn.yaml"
            run "$OUT/sand_paper.csv" "paper-fig$f" "$bn" "$bd/repose" "$OUT/paper-$f-$bn.yaml" \
                "$OUT/paper-$f-$bn" "${RUNS_PAPER:-1}" volumes.mass_error_max_abs -
            # the final pile by region of the support (paper_stats.py)
            kind=platform; [ "$f" = 3 ] && kind=ridge
            if [ -f "$OUT/paper-$f-$bn/depth.tif" ] && gdal_translate -q -of AAIGrid \
                    "$ROOT/data/$kind.tif" "$OUT/$kind.asc" 2>/dev/null && gdal_translate -q \
                    -of AAIGrid "$OUT/paper-$f-$bn/depth.tif" "$OUT/paper-$f-$bn.asc" 2>/dev/null; then
                python3 "$ROOT/bench/paper_stats.py" "$OUT/$kind.asc" "$OUT/paper-$f-$bn.asc" \
                    "$kind" "paper-fig$f" "$bn" >> "$OUT/sand_paper_regions.csv"
            fi
        done
    done
fi
for t in cone roof paper paper_regions; do
    echo "bench: $OUT/sand_$t.csv"
    column -s, -t < "$OUT/sand_$t.csv" 2>/dev/null || cat "$OUT/sand_$t.csv"
done
