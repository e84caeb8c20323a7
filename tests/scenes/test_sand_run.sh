#!/bin/sh
# test_sand_run.sh - `repose run` with material: sand, end to end: the
# formulation chosen from the DEM (reduced on a flat table, qvi on a
# support steeper than gamma) and reported in the log and summary.json; the
# outputs (depth = pile thickness, no lakes.tif, a PNG quicklook per
# snapshot plus the bare support); mass balance; non-convergence reported
# (a warning, or exit 4 with on_no_convergence: fail), including the
# obstacle formulation's flux over bare gentle ground; SIGTERM and
# --resume give the uninterrupted run's pile exactly.
set -u
. "$(dirname "$0")/../lib.sh"
scratch sand-run
"$BUILD/mkdem" flat-table "$T/table.tif" 16 || exit 1
"$BUILD/mkdem" platform "$T/platform.tif" 24 || exit 1
begin "table, platform and obstacle runs: formulation, outputs, mass, non-convergence reported"

# A disk source on a flat table with open edges: reduced.
cat >"$T/table.yaml" <<'Y'
dem: table.tif
material: sand
repose_angle_deg: 30
sources:
  - {shape: disk, center: [0.2, 0.2], radius_m: 0.1, rate_m_per_s: 0.05}
time: {end: 2, step: 1}
output: {dir: out-table}
Y
rp run "$T/table.yaml" 2>"$T/table.log" || bad "table run exit $?"
grep -q "reduced formulation (auto: the support is nowhere steeper than gamma)" "$T/table.log" \
    || bad "the log does not say reduced"
O="$T/out-table"
json() { # FILE PYTHON-EXPRESSION-ON-s: true or fail
    python3 -c "import json,sys; s=json.load(open(sys.argv[1])); sys.exit(0 if ($2) else 1)" "$1"
}
json "$O/summary.json" 's["method"]["formulation_name"] == "reduced"' || bad "summary.json formulation_name"
json "$O/summary.json" 's["steps_not_converged"] == 0 if "steps_not_converged" in s else s["iterations"]["steps_not_converged"] == 0' \
    || bad "table steps did not converge"
for f in depth.tif surface.tif flux.tif series.h5 quicklook_000.png quicklook_001.png quicklook_002.png; do
    [ -s "$O/$f" ] || bad "missing $f"
done
[ -e "$O/lakes.tif" ] && bad "lakes.tif written for sand"
# PNG signature
head -c 4 "$O/quicklook_002.png" | od -An -c | grep -q "P   N   G" || bad "quicklook is not a PNG"
# mass: |mass_error_max_abs| tiny; a pile exists
python3 - "$O/summary.json" <<'P' || bad "summary figures"
import json, sys
s = json.load(open(sys.argv[1]))
v = s["volumes"]; p = s["pile"]
assert abs(v["mass_error_max_abs"]) < 1e-9, v
assert p["volume_m3"] > 0 and p["height_max_m"] > 0, p
assert s["method"]["steep_cells"] == 0, s["method"]
P

# The platform: its flank is steeper than gamma = 1, so auto runs the qvi
# formulation and says so; a step that does not converge is reported.
cat >"$T/plat.yaml" <<'Y'
dem: platform.tif
material: sand
repose_angle_deg: 45
sources:
  - {shape: uniform, rate_m_per_s: 1}
time: {end: 0.2, step: 0.1}
solver: {max_iterations: 30}
output: {dir: out-plat}
Y
rp run "$T/plat.yaml" 2>"$T/plat.log"; rc=$?
# a run with a step that did not converge finishes with exit 12, never 0
if grep -q "did not converge" "$T/plat.log"; then
    [ $rc -eq 12 ] || bad "platform run with non-converged steps exit $rc, not 12"
    json "$T/out-plat/summary.json" 's["status"]["name"] == "not_converged" and s["status"]["exit_code"] == 12' \
        || bad "summary.json of a non-converged run does not say not_converged"
else
    [ $rc -eq 0 ] || bad "platform run exit $rc"
fi
grep -q "qvi formulation (auto: part of the support is steeper than gamma)" "$T/plat.log" \
    || bad "the log does not say qvi"
json "$T/out-plat/summary.json" 's["method"]["formulation_name"] == "qvi" and s["method"]["steep_cells"] > 0' \
    || bad "platform formulation_name"
grep -q "did not converge" "$T/plat.log" && echo "qvi at 30 iterations: non-convergence reported as a warning"
# on_no_convergence: fail turns it into exit 4 with nothing put in place
sed 's/solver: {max_iterations: 30}/solver: {max_iterations: 2, on_no_convergence: fail}/; s/out-plat/out-plat2/' \
    "$T/plat.yaml" >"$T/plat2.yaml"
rp run "$T/plat2.yaml" 2>"$T/plat2.log"; rc=$?
[ $rc -eq 4 ] || bad "on_no_convergence: fail gave exit $rc"
[ -e "$T/out-plat2/summary.json" ] && bad "summary.json after exit 4"

# Obstacle formulation asked for on the paper's Fig. 2 scene: it carries
# sand over the bare level terrace (an optimal-transport shortcut), and
# says so: its steps are reported as not converged.
cat >"$T/obs.yaml" <<'Y'
dem: platform.tif
material: sand
repose_angle_deg: 45
sources:
  - {shape: disk, center: [0.3, 0.5], radius_m: 0.15, rate_m_per_s: 1}
time: {end: 0.3, step: 0.1}
solver: {formulation: obstacle, max_iterations: 3000}
output: {dir: out-obs}
Y
rp run "$T/obs.yaml" 2>"$T/obs.log"; rc=$?
[ $rc -eq 12 ] || bad "obstacle run exit $rc, not 12 (finished; steps did not converge)"
grep -q "obstacle formulation (asked for in the job)" "$T/obs.log" || bad "obstacle not reported"
json "$T/out-obs/summary.json" 'abs(s["volumes"]["mass_error_max_abs"]) < 1e-4' || bad "obstacle mass"
json "$T/out-obs/summary.json" 's["iterations"]["steps_not_converged"] > 0' \
    || bad "obstacle: the flux over bare ground was not reported"
echo "obstacle run: $(grep -c 'did not converge' "$T/obs.log") of 3 steps reported"

# The same scene with auto (qvi): converged, mass kept.
sed 's/solver: {formulation: obstacle, max_iterations: 3000}/solver: {max_iterations: 20000}/; s/out-obs/out-qvi/' \
    "$T/obs.yaml" >"$T/qvi.yaml"
rp run "$T/qvi.yaml" 2>"$T/qvi.log" || bad "qvi run exit $?"
json "$T/out-qvi/summary.json" 'abs(s["volumes"]["mass_error_max_abs"]) < 1e-4' || bad "qvi mass"
json "$T/out-qvi/summary.json" 's["iterations"]["steps_not_converged"] == 0' || bad "qvi steps did not converge"

# qvi whose classification does not settle (the same source on a 30-cell
# platform: the bare steep faces at the pile's foot change every round):
# each such step ends once its rounds are spent, not at max_iterations, and
# says which check failed (active-set), never converged.
"$BUILD/mkdem" platform "$T/p30.tif" 30 || exit 1
sed 's/platform.tif/p30.tif/; s/out-qvi/out-q30/' "$T/qvi.yaml" >"$T/q30.yaml"
rp run "$T/q30.yaml" 2>"$T/q30.log"; rc=$?
[ $rc -eq 12 ] || bad "unsettled qvi: exit $rc, not 12"
grep -q "failed: .*active-set" "$T/q30.log" || bad "unsettled qvi: active-set not named"
grep "did not converge" "$T/q30.log" | grep -q "failed: [a-z, -]*iterations" \
    && bad "unsettled qvi: a step ran to max_iterations"
json "$T/out-q30/summary.json" 's["iterations"]["steps_not_converged"] > 0' || bad "unsettled qvi: no step reported"

# SIGTERM stops a sand run at a step's end with a checkpoint (exit 10);
# --resume carries the warm start (q, p, nu, multipliers) and ends on the
# uninterrupted run's pile exactly.
# A long case (about 30 s: the reference run and the interrupted and
# resumed one): make check-long runs it.  The signal goes once the log
# shows step 2 of 8, so the run is inside its time loop whatever the speed.
if long_case "SIGTERM and --resume end on the uninterrupted run's pile"; then
    sed 's/end: 0.3, step: 0.1/end: 0.8, step: 0.1, output_every: 0.4/; s/out-qvi/out-ref/' "$T/qvi.yaml" >"$T/ref.yaml"
    sed 's/out-ref/out-int/' "$T/ref.yaml" >"$T/int.yaml"
    # (0, or 12 when a step did not converge: the pile is compared either way)
    ok012() { [ "$1" -eq 0 ] || [ "$1" -eq 12 ]; }
    rp run "$T/ref.yaml" --quiet; ok012 $? || bad "reference sand run"
    "$BUILD/repose" run "$T/int.yaml" --quiet --log "$T/int.log" & pid=$!
    wait_for 120 grep -q "step 2/" "$T/int.log" || bad "no step 2 logged in 120 s"
    grep -q "step 8/" "$T/int.log" && bad "the run ended before SIGTERM (make the job longer)"
    kill -TERM $pid; wait $pid; rc=$?
    if [ $rc -eq 10 ]; then
        [ -f "$T/out-int/.repose-partial/checkpoint.h5" ] || bad "no checkpoint after SIGTERM"
        rp run "$T/int.yaml" --quiet --resume; ok012 $? || bad "sand resume"
        d=$("$BUILD/rasterdiff" "$T/out-int/depth.tif" "$T/out-ref/depth.tif")
        [ "$d" = "0 0" ] && echo "resume: the pile equals the uninterrupted run's (max, rms diff: $d)" \
            || bad "resumed sand run differs: $d"
        for q in 000 001 002; do [ -s "$T/out-int/quicklook_$q.png" ] || bad "resumed run lacks quicklook_$q"; done
    else
        bad "SIGTERM on a sand run: exit $rc"
    fi
fi
finish
