#!/bin/sh
# test_storms.sh - hyetographs and losses, against the exact integrals.
#   - A linear hyetograph [[0, 0], [1h, 20], [3h, 5], [6h, 0]] mm/h on the
#     closed bowl, in 25 min steps that straddle its points: every step's
#     volume in equals the exact integral of the piecewise-linear rate over
#     the step times the area (to 1e-12).
#   - The same storm as a CSV file with unit strings, read with step
#     interpolation, equals the inline list with step interpolation
#     exactly; and its step volumes equal the exact rectangles.
#   - Losses (2 mm/h from standing water): volume_lost > 0, the mass
#     balance in = stored + out + lost closes to round-off at every step
#     (direct), no cell goes below the ground; alg with the same losses
#     keeps its own mass residual (lost does not add to it).
#   - Sand with a hyetograph balances in = stored + out; sand with losses
#     and bad CSV files are refused with located messages.
set -u
. "$(dirname "$0")/../lib.sh"
PY=/usr/bin/python3
command -v gdalinfo >/dev/null 2>&1 || { echo "skip: gdal-bin not installed"; exit 77; }
[ -x "$PY" ] || { echo "skip: no /usr/bin/python3"; exit 77; }
scratch storms
ok() { pass "$*"; }
D=$(pwd)/data
job() { # job NAME INTENSITY INTERP LOSSES METHOD [MATERIAL]
    cat >"$T/$1.yaml" <<EOF
dem: $D/bowl.tif
boundary: closed
material: ${6:-water}
$( [ "${6:-water}" = sand ] && echo "repose_angle_deg: 30" )
sources:
  - shape: uniform
    rate_mm_per_h: $2
    interpolate: $3
$4
time:
  start: 2024-06-01T00:00:00Z
  end: 6h
  step: 25min
solver:
  method: $5
output:
  dir: $T/$1
  quicklooks: false
EOF
}
NOLOSS=""
LOSS="losses:
  - shape: uniform
    rate_mm_per_h: 2"

job linear '[[0, 0], [1h, 20], [3h, 5], [6h, 0]]' linear "$NOLOSS" direct
"$BUILD/repose" run "$T/linear.yaml" --quiet || bad "linear storm run failed"
$PY - "$T/linear/steps.csv" linear <<'EOF' || bad "linear hyetograph: step volumes are not the exact integrals"
import csv, sys
pts = [(0, 0), (3600, 20), (10800, 5), (21600, 0)]
linear = sys.argv[2] == "linear"
def rate(t):  # mm/h
    if t < pts[0][0]:
        return 0.0
    for (a, va), (b, vb) in zip(pts, pts[1:]):
        if a <= t < b:
            return va + (vb - va) * (t - a) / (b - a) if linear else va
    return pts[-1][1]
def piece(t, x):  # the linear piece that holds t, evaluated at x
    for (a, va), (b, vb) in zip(pts, pts[1:]):
        if a <= t < b:
            return va + (vb - va) * (x - a) / (b - a)
    return pts[-1][1] if t >= pts[-1][0] else 0.0
def integral(a, b):  # exact: split at the points, a trapezoid on each line
    cuts = sorted({a, b} | {p for p, _ in pts if a < p < b})
    s = 0.0
    for x0, x1 in zip(cuts, cuts[1:]):
        m = 0.5 * (x0 + x1)
        s += (x1 - x0) * 0.5 * (piece(m, x0) + piece(m, x1))
    return s / 3.6e6  # m
area = 40 * 40 * 100.0
rows = list(csv.DictReader(open(sys.argv[1])))
prev_t, prev_v, worst = 0.0, 0.0, 0.0
for r in rows:
    t, v = float(r["time_s"]), float(r["volume_in"])
    want = integral(prev_t, t) * area
    err = abs((v - prev_v) - want) / max(want, 1e-300)
    worst = max(worst, err if want > 0 else abs(v - prev_v))
    prev_t, prev_v = t, v
print("worst relative step-volume error %.2e over %d steps" % (worst, len(rows)))
sys.exit(0 if worst < 1e-12 else 1)
EOF
[ $fail -eq 0 ] && ok "linear hyetograph: every step's volume is the exact integral"

cat >"$T/storm.csv" <<'EOF'
time,rate,comment
0,0,dry
1h,20,burst
3h,5,
6h,0,over
EOF
job csv '{csv: storm.csv}' step "$NOLOSS" direct
job inline '[[0, 0], [1h, 20], [3h, 5], [6h, 0]]' step "$NOLOSS" direct
"$BUILD/repose" run "$T/csv.yaml" --quiet || bad "CSV storm run failed"
"$BUILD/repose" run "$T/inline.yaml" --quiet || bad "inline step storm run failed"
cmp -s "$T/csv/steps.csv" "$T/inline/steps.csv" 2>/dev/null ||
    cut -d, -f1-8 "$T/csv/steps.csv" | cmp -s - "$(cut -d, -f1-8 "$T/inline/steps.csv" >"$T/i8"; echo "$T/i8")" ||
    bad "the CSV storm and the inline storm differ"
$PY - "$T/csv/steps.csv" step <<'EOF' || bad "step hyetograph from CSV: step volumes are not exact"
import csv, sys
pts = [(0, 0), (3600, 20), (10800, 5), (21600, 0)]
def integral(a, b):
    s = 0.0
    for k, (t, v) in enumerate(pts):
        hi = pts[k + 1][0] if k + 1 < len(pts) else float("inf")
        lo_, hi_ = max(a, t), min(b, hi)
        if hi_ > lo_:
            s += v * (hi_ - lo_)
    return s / 3.6e6
area = 40 * 40 * 100.0
prev_t = prev_v = 0.0
for r in csv.DictReader(open(sys.argv[1])):
    t, v = float(r["time_s"]), float(r["volume_in"])
    want = integral(prev_t, t) * area
    if abs((v - prev_v) - want) > 1e-9 * max(want, 1e-9):
        sys.exit("step to %g s: %r vs %r" % (t, v - prev_v, want))
    prev_t, prev_v = t, v
EOF
[ $fail -eq 0 ] && ok "CSV hyetograph (unit strings, step) = inline list, step volumes exact"

job loss '[[0, 0], [1h, 20], [3h, 5], [6h, 0]]' linear "$LOSS" direct
"$BUILD/repose" run "$T/loss.yaml" --quiet || bad "storm with losses failed"
$PY - "$T/loss/steps.csv" "$T/loss/summary.json" <<'EOF' || bad "losses: the mass balance does not close"
import csv, json, sys
rows = list(csv.DictReader(open(sys.argv[1])))
worst = 0.0
for r in rows:
    vin, st, out, lost = (float(r[k]) for k in ("volume_in", "volume_stored", "volume_out", "volume_lost"))
    if vin > 0:
        worst = max(worst, abs(vin - st - out - lost) / vin)
lost = float(rows[-1]["volume_lost"])
s = json.load(open(sys.argv[2]))
print("losses: %.6g m3 lost of %.6g m3 in; worst |in - stored - out - lost| / in = %.2e"
      % (lost, float(rows[-1]["volume_in"]), worst))
ok = worst < 1e-12 and lost > 0 and s["volumes"]["lost_m3"] == lost
# 2 mm/h can take at most 2 mm/h x 6 h over the whole bowl
ok = ok and lost <= 2e-3 * 6 * 40 * 40 * 100.0 * (1 + 1e-12)
sys.exit(0 if ok else 1)
EOF
min=$(gdalinfo -stats "$T/loss/depth.tif" | sed -n 's/.*STATISTICS_MINIMUM=//p')
$PY -c "import sys; sys.exit(0 if float('$min') >= 0 else 1)" || bad "a cell went below the ground: min depth $min"
[ $fail -eq 0 ] && ok "losses: lost > 0, in = stored + out + lost to 1e-12 at every step, never below h0"

# alg: its own mass residual (the solver's tolerance); the losses must
# not add to it.  A 10 x 10 bowl and 40 outer iterations keep it short.
gdal_translate -q -outsize 10 10 -r average "$D/bowl.tif" "$T/bowl10.tif" || exit 1
sed 's/end: 6h/end: 50min/; s/method: direct/method: alg\n  max_iterations: 40/' "$T/loss.yaml" |
    sed "s#$D/bowl.tif#$T/bowl10.tif#" >"$T/alg-loss.yaml"
sed 's#dir: .*#dir: '"$T"'/alg-noloss#; /^losses:/,/rate_mm_per_h: 2$/d' "$T/alg-loss.yaml" >"$T/alg-noloss.yaml"
sed -i 's#dir: .*loss$#dir: '"$T"'/alg-loss#' "$T/alg-loss.yaml"
"$BUILD/repose" run "$T/alg-loss.yaml" --quiet 2>/dev/null; rc1=$?
"$BUILD/repose" run "$T/alg-noloss.yaml" --quiet 2>/dev/null; rc2=$?
[ $rc1 -eq 0 ] || [ $rc1 -eq 12 ] || bad "alg with losses exited $rc1"
[ $rc2 -eq 0 ] || [ $rc2 -eq 12 ] || bad "alg without losses exited $rc2"
$PY - "$T/alg-loss/steps.csv" "$T/alg-noloss/steps.csv" <<'EOF' || bad "alg: losses add to the mass error"
import csv, sys
def worst(p):
    w, lost = 0.0, 0.0
    for r in csv.DictReader(open(p)):
        vin = float(r["volume_in"])
        if vin > 0:
            w = max(w, abs(vin - float(r["volume_stored"]) - float(r["volume_out"]) - float(r["volume_lost"])) / vin)
        lost = float(r["volume_lost"])
    return w, lost
a, lost = worst(sys.argv[1])
b, _ = worst(sys.argv[2])
print("alg (10 x 10 bowl, 40 iterations): worst |mass error| %.2e with losses (%.4g m3 lost), %.2e without" % (a, lost, b))
sys.exit(0 if lost > 0 and a <= max(2 * b, 1e-12) else 1)
EOF
[ $fail -eq 0 ] && ok "alg with losses keeps its own mass residual"

# sand: a hyetograph over a disk; in = stored + out (no losses for sand)
cat >"$T/sand.yaml" <<EOF
dem: $D/flat-table.tif
material: sand
repose_angle_deg: 30
sources:
  - shape: uniform
    rate_m_per_s: [[0, 0.001], [0.5, 0.002]]
time:
  end: 1
  step: 0.5
solver:
  formulation: obstacle
  max_iterations: 400
output:
  dir: $T/sand
  quicklooks: false
EOF
"$BUILD/repose" run "$T/sand.yaml" --quiet; rc=$?
[ $rc -eq 0 ] || [ $rc -eq 12 ] || bad "sand with a hyetograph exited $rc"
$PY - "$T/sand/steps.csv" <<'EOF' || bad "sand with a hyetograph: volume in or balance wrong"
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
last = rows[-1]
vin = float(last["volume_in"])
# 0.001 m/s for 0.5 s then 0.002 m/s for 0.5 s over the table
area_cells = vin / (0.001 * 0.5 + 0.002 * 0.5)
bal = abs(vin - float(last["volume_stored"]) - float(last["volume_out"])) / vin
print("sand: in %.6g m3 over %.6g m2; lost %s; |in - stored - out| / in = %.2e"
      % (vin, area_cells, last["volume_lost"], bal))
sys.exit(0 if float(last["volume_lost"]) == 0.0 and abs(float(rows[0]["volume_in"]) * 3 - vin) < 1e-9 * vin
         and bal < 1e-3 else 1)
EOF
[ $fail -eq 0 ] && ok "sand with a hyetograph: step volumes follow it, nothing lost"

# refusals
printf 'dem: %s\nmaterial: sand\nrepose_angle_deg: 30\nlosses:\n  - shape: uniform\n    rate_mm_per_h: 1\ntime:\n  end: 1\n' "$D/bowl.tif" >"$T/sandloss.yaml"
"$BUILD/repose" validate "$T/sandloss.yaml" >/dev/null 2>"$T/e"; rc=$?
[ $rc -eq 3 ] && grep -q 'sandloss.yaml:[0-9]*:[0-9]*: losses: infiltration and evaporation take water' "$T/e" ||
    bad "sand with losses: exit $rc, $(cat "$T/e")"
printf 'when,rate\n0,1\n' >"$T/nocol.csv"
printf 'time,rate\n0,1\n2h,3\n1h,2\n' >"$T/back.csv"
printf 'time,rate\n0,1\n1h,-2\n' >"$T/neg.csv"
for c in nocol:1:.*time back:4:.*must.increase neg:3:.*rate; do
    f=${c%%:*}; want=${c#*:}
    job "bad-$f" "{csv: $f.csv}" step "$NOLOSS" direct
    "$BUILD/repose" run "$T/bad-$f.yaml" --quiet 2>"$T/e"; rc=$?
    [ $rc -eq 5 ] && grep -q "$f.csv:$want" "$T/e" || bad "bad CSV $f: exit $rc, $(cat "$T/e")"
done
job badpt '[[0, 1], [1h]]' step "$NOLOSS" direct
"$BUILD/repose" validate "$T/badpt.yaml" >/dev/null 2>"$T/e"; rc=$?
[ $rc -eq 3 ] && grep -q 'sources\[0\].rate_mm_per_h\[1\]: expected a point' "$T/e" || bad "bad point: exit $rc, $(cat "$T/e")"
[ $fail -eq 0 ] && ok "refused: losses on sand, CSV without <time>, times going back, negative rates, a bad point"

[ $fail -eq 0 ] && echo "test_storms: all passed"
finish
