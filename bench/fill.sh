#!/bin/sh
# bench/fill.sh - `repose fill` against richdem's fastest Priority-Flood.
#
# Generates (once, cached in $BUILD/bench) fractal and nested DEMs of
# 1000^2 and 4000^2 cells with tools/mkbench.c, fills each three times
# 8-connected (richdem's D8 convention) and prints the median of the
# compute-only time that the verb reports (summary.json "fill_seconds":
# the Priority-Flood alone, no I/O), and its ratio to the time richdem's
# Zhou 2016 variant would take at the rate that docs/PEERS.md measured on this
# kind of machine (fractal 1024^2 0.123 s, 4096^2 2.67 s; nested 1024^2
# 0.037 s, 4096^2 0.72 s), scaled by cell count; the goal (issue 9) is at
# most 1.0.  It also prints the whole process (median CPU seconds, user +
# system, and peak memory per cell): docs/PEERS.md has richdem's
# whole-process figures at 4096^2 only (nested 4.6 s, fractal 9.5 s,
# 378 MiB = 23.6 bytes per cell; goals 1.0x and 1.2x, 28.3 bytes per
# cell).  Caveat: the DEMs are ours, not the ones docs/PEERS.md timed, and
# Priority-Flood cost depends on the terrain (how many cells go through
# the priority queue), so the ratio is indicative; re-measure side by side
# before quoting it.  Not a test: it only prints.
set -u
BUILD=${BUILD:-build}
REPOSE=$BUILD/repose
MKBENCH=$BUILD/mkbench
RUNS=${RUNS:-3}
SIZES=${SIZES:-"1000 4000"}
for b in "$REPOSE" "$MKBENCH"; do
    [ -x "$b" ] || { echo "bench/fill.sh: <$b> not built (make all)"; exit 1; }
done
CACHE=$BUILD/bench
mkdir -p "$CACHE"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT

# docs/PEERS.md, Zhou 2016 column: seconds at 1024^2 and 4096^2
peers() {
    case "$1:$2" in
    fractal:1000) echo "0.123 1048576" ;;
    fractal:*)    echo "2.67 16777216" ;;
    nested:1000)  echo "0.037 1048576" ;;
    nested:*)     echo "0.72 16777216" ;;
    esac
}

printf '%-8s %6s %10s %12s %12s %7s %10s %8s\n' DEM cells lakes "repose (s)" "richdem (s)" ratio \
    "whole cpu" "B/cell"
for kind in fractal nested; do
    for n in $SIZES; do
        dem=$CACHE/$kind-$n.tif
        if [ ! -f "$dem" ]; then
            "$MKBENCH" "$kind" "$n" "$dem.part" && mv "$dem.part" "$dem" || exit 1
        fi
        times=""
        cpus=""
        rss=""
        r=0
        while [ $r -lt "$RUNS" ]; do
            rm -rf "$T/out"
            /usr/bin/time -f "%U %S %M" -o "$T/time" "$REPOSE" fill "$dem" "$T/out" --connectivity 8 >/dev/null || exit 1
            t=$(sed -n 's/.*"fill_seconds": *\([0-9.eE+-]*\).*/\1/p' "$T/out/summary.json")
            times="$times $t"
            cpus="$cpus $(awk '{print $1 + $2}' "$T/time")"
            rss="$rss $(awk '{print $3}' "$T/time")"
            r=$((r + 1))
        done
        cpu=$(printf '%s\n' $cpus | sort -g | awk '{a[NR] = $1} END {print a[int((NR + 1) / 2)]}')
        kb=$(printf '%s\n' $rss | sort -g | awk '{a[NR] = $1} END {print a[int((NR + 1) / 2)]}')
        lakes=$(sed -n 's/.*"count": *\([0-9]*\).*/\1/p' "$T/out/summary.json" | head -n 1)
        med=$(printf '%s\n' $times | sort -g | awk '{a[NR] = $1} END {print a[int((NR + 1) / 2)]}')
        set -- $(peers "$kind" "$n")
        awk -v k="$kind" -v n="$n" -v l="$lakes" -v m="$med" -v ps="$1" -v pc="$2" \
            -v c="$cpu" -v kb="$kb" 'BEGIN {
            ref = ps * n * n / pc
            printf "%-8s %5d^2 %10d %12.3f %12.3f %7.2f %10.2f %8.1f\n", k, n, l, m, ref, m / ref,
                c, kb * 1024 / (n * n)
        }'
    done
done
echo "repose: median of $RUNS runs of fill_seconds; richdem: docs/PEERS.md's Zhou 2016 rate scaled to the cell count"
echo "whole cpu: median user + system seconds of the process; B/cell: its peak resident set per cell"
