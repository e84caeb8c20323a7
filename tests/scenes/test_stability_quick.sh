#!/bin/sh
# test_stability_quick.sh - the dozen quick cells of the failure map
# (bench/stability.py --quick; `make stability` runs them all): each cell is
# one short run of build/repose judged against its exact answer, and the
# test fails when a cell is silent-wrong (converged, exit 0, no warning,
# outside its tolerance) or failed (a crash).  The judge reads the outputs
# through GDAL (python3-gdal, python3-numpy: make deps); without them the
# test skips.  Under make asan the one alg cell is left out (scene_sand.c
# halves its grids there for the same reason).
BUILD=${BUILD:-build}
PY=/usr/bin/python3
[ -x "$PY" ] || PY=python3
if ! "$PY" -c 'import numpy; from osgeo import gdal' 2>/dev/null; then
    echo "skip: python3-numpy or python3-gdal is not installed (make deps)"
    exit 77
fi
for b in repose mkdem peakrss; do
    [ -x "$BUILD/$b" ] || { echo "$BUILD/$b is not built (make all)"; exit 1; }
done
out=$(mktemp -d /tmp/repose-stability-XXXXXX) || exit 1
trap 'rm -rf "$out"' EXIT INT TERM
BUILD=$BUILD BENCH_OUT=$out "$PY" bench/stability.py --quick
rc=$?
cat "$out/stability.md" 2>/dev/null | sed -n '/^| case/,/^$/p'
exit $rc
