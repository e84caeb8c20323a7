#!/bin/sh
# Runs every test of the suite and closes with the line "N passed, N failed".
#   unit tests:   build/tests/test_*   (cmocka, one binary per module)
#   scene tests:  build/tests/scene_*  (drive build/repose on generated DEMs)
#   script tests: tests/scenes/*.sh    (errors, verbs; exit 0 pass, 77 skip)
# Arguments: the unit test binaries; --scenes-only skips them.
# VALGRIND=1 runs the scene binaries' children under valgrind (see scene_util.h).
BUILD=${BUILD:-build}
export BUILD
pass=0; fail=0; skip=0; failed=""
run() {
    name=$1; shift
    out=$("$@" 2>&1); rc=$?
    if [ $rc -eq 0 ]; then pass=$((pass + 1)); echo "PASS $name"
    elif [ $rc -eq 77 ]; then skip=$((skip + 1)); echo "SKIP $name: $(echo "$out" | tail -n 1)"
    else fail=$((fail + 1)); failed="$failed $name"; echo "FAIL $name"; echo "$out" | tail -n 40 | sed 's/^/    /'
    fi
}
units=""
scenes_only=0
for a in "$@"; do
    case $a in --scenes-only) scenes_only=1 ;; *) units="$units $a" ;; esac
done
if [ $scenes_only -eq 0 ]; then
    for t in $units; do run "$(basename "$t")" "$t"; done
fi
for t in "$BUILD"/tests/scene_*; do
    [ -x "$t" ] && run "$(basename "$t")" "$t"
done
for t in tests/scenes/*.sh; do
    [ -f "$t" ] && run "$(basename "$t" .sh)" sh "$t"
done
[ -n "$failed" ] && echo "failed:$failed"
echo "$pass passed, $fail failed, $skip skipped"
[ $fail -eq 0 ]
