#!/bin/sh
# Runs the suite and closes with the line "N passed, N failed, N skipped",
# counting cases, not programs:
#   unit tests:   the binaries given as arguments (cmocka, one per module)
#   scene tests:  $BUILD/tests/scene_*   (cmocka; drive $BUILD/repose)
#   script tests: tests/scenes/*.sh      (their cases counted by tests/lib.sh)
# cmocka binaries run with CMOCKA_MESSAGE_OUTPUT=TAP: a line "ok N - name",
# "not ok N - name" or "not ok N # SKIP name" per case.  A script ends with
# "cases: N passed, N failed, N skipped" (lib.sh's finish).  A program that
# exits non-zero without a failed case, or dies before its TAP plan is
# done, counts one failed case more; a binary that reports no case fails;
# a script that passes without lib.sh's line is one case (said so).
#
# Every program's output, passing or not, is kept in $BUILD/test-logs/NAME.log
# (the figures the README quotes are there); one line per program gives its
# cases and wall time; a failing program also shows the tail of its log.
#
# Options:
#   --scenes-only  no unit tests (make valgrind)
#   --long         make check-long: REPOSE_LONG=1, and only the scene
#                  binaries and scripts that hold long cases (their sources
#                  name scene_long_test, SCENE_LONG_CASE or long_case);
#                  their quick cases run again with them.  Logs in
#                  $BUILD/test-logs/long/.  Running no program fails.
# VALGRIND=1 runs repose under valgrind in the scene binaries and scripts.
BUILD=${BUILD:-build}
export BUILD
CMOCKA_MESSAGE_OUTPUT=TAP
export CMOCKA_MESSAGE_OUTPUT
units=""
scenes_only=0
long=0
for a in "$@"; do
    case $a in
    --scenes-only) scenes_only=1 ;;
    --long) long=1 ;;
    *) units="$units $a" ;;
    esac
done
LOGS="$BUILD/test-logs"
if [ $long -eq 1 ]; then
    LOGS="$LOGS/long"
    REPOSE_LONG=1
    export REPOSE_LONG
    scenes_only=1
fi
mkdir -p "$LOGS" || exit 1
rm -f "$LOGS"/*.log

# A program that hangs is killed after REPOSE_TEST_TIMEOUT seconds (default
# 30 min; the longest, test_sand_run under ASan, took 6 min) and fails.
LIMIT=${REPOSE_TEST_TIMEOUT:-1800}
TIMEOUT=
command -v timeout >/dev/null 2>&1 && TIMEOUT="timeout $LIMIT"

pass=0; fail=0; skip=0; failed=""
now() { date +%s.%N; }

# counts LOG KIND: sets p f s (cases passed, failed, skipped) and planned
counts() {
    if [ "$2" = cmocka ]; then
        set -- $(awk '
            /^1\.\.[0-9]+$/ { plan += substr($0, 4) }
            /^ok [0-9]+ - / { p++ }
            /^not ok [0-9]+ # SKIP/ { s++; next }
            /^ok [0-9]+ # SKIP/ { s++; next }
            /^not ok [0-9]+ - / { f++ }
            END { printf "%d %d %d %d\n", p, f, s, plan }' "$1")
    else
        set -- $(awk '
            /^cases: [0-9]+ passed, [0-9]+ failed, [0-9]+ skipped$/ { p = $2; f = $4; s = $6; n = 1 }
            END { printf "%d %d %d %d\n", p, f, s, n ? p + f + s : 0 }' "$1")
    fi
    p=$1; f=$2; s=$3; planned=$4
}

# run NAME KIND CMD...: run CMD with its output in $LOGS/NAME.log
run() {
    name=$1; kind=$2; shift 2
    log="$LOGS/$name.log"
    t0=$(now)
    $TIMEOUT "$@" >"$log" 2>&1 </dev/null
    rc=$?
    [ -n "$TIMEOUT" ] && [ $rc -eq 124 ] && echo "run_all.sh: killed after $LIMIT s" >>"$log"
    secs=$(awk -v a="$t0" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }')
    counts "$log" "$kind"
    note=""
    if [ $rc -eq 77 ] && [ $((p + f)) -eq 0 ]; then
        skip=$((skip + 1))
        printf 'SKIP %-28s %s\n' "$name" "$(tail -n 1 "$log")"
        return
    fi
    missing=$((planned - p - f - s))
    if [ $missing -gt 0 ]; then
        f=$((f + missing)); note="; $missing planned cases never reported"
    fi
    if [ $rc -ne 0 ] && [ $f -eq 0 ]; then
        f=1; note="$note; exit $rc"
    elif [ $rc -ne 0 ]; then
        note="$note; exit $rc"
    fi
    if [ $((p + f + s)) -eq 0 ] && [ "$kind" = script ] && [ $rc -eq 0 ]; then
        p=1; note="; one case: the script does not count its cases (tests/lib.sh)"
    elif [ $((p + f + s)) -eq 0 ]; then
        f=1; note="$note; reported no case"
    fi
    pass=$((pass + p)); fail=$((fail + f)); skip=$((skip + s))
    word=PASS
    [ $f -gt 0 ] && { word=FAIL; failed="$failed $name"; }
    printf '%s %-28s %3d cases: %d passed, %d failed, %d skipped%s  (%s s)\n' \
        "$word" "$name" $((p + f + s)) "$p" "$f" "$s" "$note" "$secs"
    [ $f -gt 0 ] && tail -n 40 "$log" | sed 's/^/    /'
}

# has_long FILE: the source holds long cases (make check-long runs it)
has_long() { grep -q 'scene_long\|SCENE_LONG_CASE\|long_case ' "$1" 2>/dev/null; }

if [ $scenes_only -eq 0 ]; then
    for t in $units; do run "$(basename "$t")" cmocka "$t"; done
fi
for t in "$BUILD"/tests/scene_*; do
    [ -x "$t" ] || continue
    n=$(basename "$t")
    [ $long -eq 1 ] && ! has_long "tests/scenes/$n.c" && continue
    run "$n" cmocka "$t"
done
for t in tests/scenes/*.sh; do
    [ -f "$t" ] || continue
    [ $long -eq 1 ] && ! has_long "$t" && continue
    run "$(basename "$t" .sh)" script sh "$t"
done
if [ $long -eq 1 ] && [ $((pass + fail + skip)) -eq 0 ]; then
    echo "FAIL no program holds a long case (scene_long / SCENE_LONG_CASE / long_case)"
    fail=1
fi
[ -n "$failed" ] && echo "failed:$failed"
echo "logs: $LOGS/"
echo "$pass passed, $fail failed, $skip skipped"
[ $fail -eq 0 ]
