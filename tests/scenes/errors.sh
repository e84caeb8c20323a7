#!/bin/sh
# Bad input gets a clear, located message and the documented exit code,
# and a failed run leaves no output that looks complete and loses nothing
# that was there before.  Each case: the job, the exit code, a piece of the
# message that must appear.
. "$(dirname "$0")/../lib.sh"
scratch errors
"$MK" bowl "$T/bowl.tif" 10 || exit 1

# expect NAME CODE PIECE CMD...: a case (lib.sh's begin): CMD exits CODE
# with PIECE in its stderr; the checks that follow (bad) belong to it.
expect() {
    name=$1; code=$2; piece=$3; shift 3
    begin "$name"
    "$@" >"$T/stdout" 2>"$T/err"; rc=$?
    if [ "$rc" -ne "$code" ]; then
        bad "$name: exit $rc, expected $code"; sed 's/^/  /' "$T/err"; return
    fi
    if ! grep -qF -- "$piece" "$T/err"; then
        bad "$name: message lacks <$piece>:"; sed 's/^/  /' "$T/err"; return
    fi
    echo "     exit $rc: $(grep -F -- "$piece" "$T/err" | head -n 1)"
}

job() { # name, body: writes $T/name.yaml
    printf '%s\n' "$2" > "$T/$1.yaml"
}

base="dem: bowl.tif
sources:
  - shape: uniform
    rate_mm_per_h: 5
time: {end: 2h, step: 1h}"

job typo "$base
solvr: {method: direct}"
expect "unknown key with suggestion" 3 "typo.yaml:6:1" "$R" run "$T/typo.yaml"
grep -q "did you mean <solver>" "$T/err" || bad "no suggestion"

job badunit "dem: bowl.tif
time: {end: 2 fortnights}"
expect "bad duration unit" 3 "badunit.yaml:2:" "$R" validate "$T/badunit.yaml"

job badtype "$base
output: {lake_threshold_m: deep}"
expect "wrong type" 3 "lake_threshold_m" "$R" run "$T/badtype.yaml"

job nodem "time: {end: 1h}"
expect "missing dem" 3 "dem" "$R" validate "$T/nodem.yaml"

job sanddirect "$base
material: sand
repose_angle_deg: 33
solver: {method: direct}"
expect "sand has no direct method" 3 "sanddirect.yaml:8:" "$R" run "$T/sanddirect.yaml"

job sandnoangle "$base
material: sand"
expect "sand without an angle" 3 "repose_angle_deg" "$R" validate "$T/sandnoangle.yaml"

job waterform "$base
solver: {formulation: full}"
expect "formulation is for sand" 3 "solver.formulation" "$R" validate "$T/waterform.yaml"

job badform "$base
material: sand
repose_angle_deg: 33
solver: {formulation: fast}"
expect "unknown formulation" 3 "badform.yaml:8:" "$R" validate "$T/badform.yaml"

# the bowl (slope up to 0.1 per cell of 10 m... steeper than tan 1 deg) with
# formulation: reduced is refused before any output is written
job sandreduced "$base
material: sand
repose_angle_deg: 1
solver: {formulation: reduced}
output: {dir: out-reduced}"
expect "reduced needs a gentle support" 3 "reduced formulation needs" "$R" run "$T/sandreduced.yaml"
[ -e "$T/out-reduced/summary.json" ] && bad "summary.json after a refused run"

job missing "dem: nowhere.tif
time: {end: 1h}"
expect "missing DEM" 5 "nowhere.tif" "$R" run "$T/missing.yaml"

printf 'not a raster\n' > "$T/junk.tif"
job junk "dem: junk.tif
time: {end: 1h}"
expect "unreadable DEM" 5 "junk.tif" "$R" run "$T/junk.yaml"

if command -v gdal_create >/dev/null 2>&1; then
    gdal_create -q -of GTiff -outsize 6 4 -bands 1 -ot Float32 -burn -9999 -a_nodata -9999 "$T/nd.tif"
    job allnodata "dem: nd.tif
time: {end: 1h}"
    expect "all-nodata DEM" 5 "nodata" "$R" run "$T/allnodata.yaml"
fi

job outside "dem: bowl.tif
sources:
  - shape: disk
    center: [100000, 5]
    radius_m: 30
    discharge_m3_per_s: 1
time: {end: 1h}"
expect "source outside the DEM" 5 "outside.yaml:3:5" "$R" run "$T/outside.yaml"

# a source on outlet cells alone (the corner cell of the open edge) runs,
# and is warned of: all it brings leaves at once (bowl.tif here: 10 x 10
# cells of 40 m from (0, 400))
job onoutlet "dem: bowl.tif
sources:
  - shape: disk
    center: [5, 395]
    radius_m: 3
    discharge_m3_per_s: 1
time: {end: 1h}
output: {dir: out-onoutlet}"
expect "source on outlet cells only is warned of" 0 "onoutlet.yaml:3:5: sources[0] (disk) falls on outlet cells only (1:" \
    "$R" run "$T/onoutlet.yaml" --quiet
job inside "dem: bowl.tif
sources:
  - shape: disk
    center: [60, 340]
    radius_m: 3
    discharge_m3_per_s: 1
time: {end: 1h}
output: {dir: out-inside}"
begin "a source on an active cell beside the edge is not warned of"
"$R" run "$T/inside.yaml" --quiet 2>"$T/err" || bad "run: exit $?"
grep -q "outlet cells only" "$T/err" && bad "warned: $(cat "$T/err")"

job badarg "$base"
expect "usage error" 2 "usage" "$R" run "$T/badarg.yaml" --bogus

# An unwritable output folder (a file stands where the folder should be).
printf 'x' > "$T/blocker"
job unwritable "$base
output: {dir: blocker/out}"
expect "unwritable output folder" 6 "blocker" "$R" run "$T/unwritable.yaml"

# A failed run keeps the previous complete outputs: run once, then fail
# (no convergence with on_no_convergence: fail) into the same folder.
begin "a good run before the failing one"
job good "$base
output: {dir: keep}"
"$R" run "$T/good.yaml" --quiet || bad "good run"
before=$(cat "$T/keep/summary.json" "$T/keep/depth.tif" | cksum)
job nonconv "$base
solver: {method: alg, max_iterations: 1, on_no_convergence: fail}
output: {dir: keep}"
expect "no convergence fails with exit 4" 4 "did not converge" "$R" run "$T/nonconv.yaml"
after=$(cat "$T/keep/summary.json" "$T/keep/depth.tif" | cksum)
[ "$before" = "$after" ] || bad "the failed run changed the previous outputs"
ls -a "$T/keep" | grep -q partial && bad "staging folder left behind"

# validate prints the resolved job, which loads again
begin "validate prints a resolved job that loads again"
"$R" validate "$T/good.yaml" > "$T/resolved.yaml" 2>"$T/err" || bad "validate"
"$R" validate "$T/resolved.yaml" >/dev/null 2>&1 || bad "resolved job does not validate"

# A rate whose step volume overflows a double, on a DEM whose water all
# leaves at once (no lake, h stays finite): the volumes in and out were Inf
# and the mass error NaN, and the run exited 0 (12 on a DEM with interior
# cells) with null volumes in summary.json; it is a numerical failure, exit
# 7, naming the step.
printf 'ncols 4\nnrows 4\nxllcorner 0\nyllcorner 0\ncellsize 10\nNODATA_value -9999\n-9999 -9999 -9999 -9999\n-9999 -9999 -9999 -9999\n5 5 5 5\n5 5 5 5\n' > "$T/edge.asc"
job overflow "dem: edge.asc
sources:
  - shape: uniform
    rate_mm_per_h: 1e308
time: {end: 2h, step: 1h}
output: {dir: overflow, quicklooks: false}"
expect "a rate whose volume overflows: exit 7 naming the step" 7 "not finite (" "$R" run "$T/overflow.yaml"
grep -q "error: step [12] (t = [0-9]* s)" "$T/err" || bad "the overflow's message names no step"
[ -f "$T/overflow/summary.json" ] && bad "the overflowing run left a summary.json"

# validate's output is the resolved job: one that cannot be written (a full
# disk: /dev/full) is an output error, not a success with nothing printed
if [ -w /dev/full ]; then
    expect "validate into a full disk exits 6" 6 "cannot write the job to standard output" \
        sh -c '"$1" validate "$2" >/dev/full' sh "$R" "$T/good.yaml"
    # a log that cannot be written is said; the run's own exit code stands
    expect "run with its log on a full disk says so, exits 0" 0 \
        "the log file </dev/full> could not be written in full" \
        "$R" run "$T/good.yaml" --quiet --log /dev/full
fi

finish
