# tests/lib.sh - the prologue every shell test shares (tests/scenes/*.sh).
# A test sources it first, from the repository root (run_all.sh runs each
# test there):
#
#     . "$(dirname "$0")/../lib.sh"
#
# What it gives:
#   BUILD, R, MK     the build folder (default build), repose and mkdem in it
#   ROOT             the repository's root, absolute
#   rp ARGS...       repose ARGS, under valgrind when VALGRIND=1 (make
#                    valgrind): a memory error or a definite leak exits 99
#   scratch NAME     T = a new folder /tmp/repose-NAME-XXXXXX, removed when
#                    the test exits or is interrupted (KEEP=1 keeps it)
#   need TOOL...     skip the test (exit 77) when a tool is not installed
#   shared_data SUB  S = the shared data folder beside the clone
#                    (../shared/data); skip (77) when S/SUB is absent
#   skip_all WHY     skip the whole test: print why, exit 77
#   wait_for SECONDS CMD...   run CMD every 0.05 s until it succeeds (0) or
#                    SECONDS pass (1); for conditions, never a fixed sleep
#   json FILE EXPR   true when the Python expression EXPR holds for the JSON
#                    file parsed as `s` (python3; a missing key is false):
#                    json out/summary.json 's["lakes"]["count"] == 1'
#
# Cases, counted so that run_all.sh reports cases and not scripts:
#   begin NAME       open a case; it passes unless `bad` is called before
#                    the next `begin` (or `finish`), which closes it
#   bad MSG          print "FAIL: MSG"; the open case fails (outside a case,
#                    MSG is a failed case of its own); $fail is 1 from then
#                    on (tests that check "[ $fail -eq 0 ] && pass ...")
#   pass NAME        a one-line case that passed ("ok   NAME")
#   fail NAME        a one-line case that failed ("FAIL NAME")
#   skip_case WHY    the open case (or a new one) is skipped, not passed:
#                    it could not run here (say why); one that already
#                    failed stays failed
#   long_case NAME   open case NAME when long cases run (REPOSE_LONG=1, make
#                    check-long) and return 0; otherwise count it skipped
#                    and return 1:  if long_case "x"; then ...; fi
#   finish           close the open case (a test that opened none and
#                    called no bad is one passed case), print
#                    "cases: N passed, N failed, N skipped" (the line
#                    run_all.sh reads) and exit 0, or 1 when a case failed
# A test that exits without `finish` (exit 1 on a broken setup) is counted
# by run_all.sh as one failed case.

BUILD=${BUILD:-build}
export BUILD
R="$BUILD/repose"
MK="$BUILD/mkdem"
ROOT=$(cd "$(dirname "$0")/../.." && pwd)

VG=
if [ "${VALGRIND:-0}" = 1 ] && command -v valgrind >/dev/null 2>&1; then
    VG="valgrind -q --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite"
fi
rp() { $VG "$R" "$@"; }

skip_all() { echo "skip: $*"; exit 77; }

need() {
    for _lib_t in "$@"; do
        command -v "$_lib_t" >/dev/null 2>&1 || skip_all "$_lib_t not installed (.ci/install-deps installs it)"
    done
}

shared_data() {
    S="$(cd "$ROOT/.." && pwd)/shared/data"
    [ -d "$S/$1" ] || skip_all "$S/$1 absent (the shared test data lives beside the clone)"
}

_lib_cleanup() {
    if [ -n "${T:-}" ] && [ -d "$T" ]; then
        if [ -n "${KEEP:-}" ]; then echo "kept $T"; else rm -rf "$T"; fi
    fi
}
scratch() {
    T=$(mktemp -d "/tmp/repose-$1-XXXXXX") || { echo "FAIL: mktemp"; exit 1; }
    trap _lib_cleanup EXIT
    trap 'exit 130' INT
    trap 'exit 143' TERM
}

wait_for() {
    _lib_left=$(awk -v s="$1" 'BEGIN { printf "%d", s * 20 }')
    shift
    while [ "$_lib_left" -gt 0 ]; do
        "$@" && return 0
        sleep 0.05
        _lib_left=$((_lib_left - 1))
    done
    "$@"
}

json() {
    python3 -c 'import json, sys
s = json.load(open(sys.argv[1]))
sys.exit(0 if eval(sys.argv[2]) else 1)' "$1" "$2"
}

fail=0
_lib_pass=0
_lib_fail=0
_lib_skip=0
_lib_case=
_lib_case_bad=0
_lib_close() {
    [ -n "$_lib_case" ] || return 0
    if [ "$_lib_case_bad" -eq 0 ]; then
        _lib_pass=$((_lib_pass + 1)); echo "ok   $_lib_case"
    else
        _lib_fail=$((_lib_fail + 1)); echo "FAIL $_lib_case"
    fi
    _lib_case=
}
begin() { _lib_close; _lib_case=$*; _lib_case_bad=0; }
bad() {
    echo "FAIL: $*"
    fail=1
    if [ -n "$_lib_case" ]; then _lib_case_bad=1; else _lib_fail=$((_lib_fail + 1)); fi
}
pass() { _lib_pass=$((_lib_pass + 1)); echo "ok   $*"; }
fail() { _lib_fail=$((_lib_fail + 1)); echo "FAIL $*"; }
skip_case() {
    if [ -n "$_lib_case" ] && [ "$_lib_case_bad" -ne 0 ]; then
        _lib_close; return # it failed before it found it could not go on
    fi
    _lib_case=
    _lib_skip=$((_lib_skip + 1))
    echo "skip $*"
}
long_case() {
    _lib_close
    if [ "${REPOSE_LONG:-0}" = 1 ]; then
        begin "$@"
        return 0
    fi
    _lib_skip=$((_lib_skip + 1))
    echo "skip $* (a long case: make check-long runs it)"
    return 1
}
finish() {
    _lib_close
    if [ $((_lib_pass + _lib_fail + _lib_skip)) -eq 0 ]; then
        _lib_pass=1; echo "ok   $(basename "$0" .sh) (one case: the test opens none)"
    fi
    echo "cases: $_lib_pass passed, $_lib_fail failed, $_lib_skip skipped"
    [ "$_lib_fail" -eq 0 ] && exit 0
    exit 1
}
