#!/bin/sh
# bench/water_scale.sh - the direct water method at scale (issue 9), part of
# make bench (bench/run.sh calls it).  Prints, for each task, the median of
# RUNS alternating runs: process CPU seconds (user + system: robust on a
# shared machine), wall seconds and peak memory, and the ratio the goal is
# stated in:
#   lake      one step with a snapshot (flux on) on `mkbench lake 1200`, which
#             floods into one lake of 1.13 million cells, against one
#             `repose fill` of the same DEM (goal: at most 5x);
#   steps     24 one-hour steps against one step of the same 50 mm of rain,
#             one snapshot at the end (goal: at most 4x);
#   fsm       one step of 0.5 m to rest (output.flux: false, depth only)
#             against Fill-Spill-Merge's compute seconds in docs/PEERS.md (it cannot
#             be built here: the ratio compares our whole process with its
#             computation; goal: at most 0.5x);
#   N57E011   24 h of 10 mm/h in 1 h steps, a snapshot each hour (goal: under
#             a minute), when ../shared/data is there;
#   memory    peak resident bytes per cell of the 24-step runs (goal: at most
#             100), whole and above what the process takes on its own (a run
#             on 8^2 cells with the same outputs, no quicklooks: the libraries
#             GDAL loads, ~55 MiB, i.e. 53 bytes per cell of a 1024^2 grid;
#             a quicklook adds fontconfig's ~19 MiB, which these rows do not
#             take).
# No quicklooks except in the row that says so (their PNG drawing is the
# outputs' cost, not the step's).
# PARTS (default "lake steps n57") picks the parts to run; SIZES (default
# 1024) the sizes of the steps part: with two sizes (SIZES="1024 2048") it
# also prints the memory of the 24 steps per added cell between them, which
# the process's own memory does not enter.
# Synthetic DEMs are generated (cached in $BUILD/bench).  Not a test: it prints.
set -u
BUILD=${BUILD:-build}
R=$BUILD/repose
MK=$BUILD/mkbench
RUNS=${RUNS:-3}
SIZES=${SIZES:-1024}
PARTS=${PARTS:-lake steps n57}
part() { case " $PARTS " in *" $1 "*) return 0 ;; esac; return 1; }
mkdir -p "$BUILD/bench"
CACHE=$(cd "$BUILD/bench" && pwd) # job files take paths from their own folder
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
shared="$(cd "$(dirname "$0")/../.." && pwd)/shared/data/dem"
for b in "$R" "$MK"; do
    [ -x "$b" ] || { echo "bench/water_scale.sh: <$b> not built (make all)"; exit 1; }
done

dem() { # kind n: the cached DEM's path
    f=$CACHE/$1-$2.tif
    [ -f "$f" ] || { "$MK" "$1" "$2" "$f.part" && mv "$f.part" "$f"; } || exit 1
    echo "$f"
}
job() { # file dem rate_mm_per_h end step every flux rasters [quicklooks]
    printf 'dem: %s\nsources:\n  - shape: uniform\n    rate_mm_per_h: %s\ntime: {end: %s, step: %s, output_every: %s}\nsolver: {method: direct}\noutput: {dir: %s, flux: %s, rasters: %s, quicklooks: %s}\n' \
        "$2" "$3" "$4" "$5" "$6" "$1.out" "$7" "$8" "${9:-false}" > "$1"
}
timed() { # label command...: one run, "cpu wall rss_kb" appended to $T/label
    l=$1
    shift
    rm -rf "$T/o"
    /usr/bin/time -f "%U %S %e %M" -o "$T/$l.one" "$@" >/dev/null 2>"$T/$l.err" || { echo "bench: <$*> failed:" >&2; tail -n 3 "$T/$l.err" >&2; }
    awk '{ printf "%.3f %.3f %d\n", $1 + $2, $3, $4 }' "$T/$l.one" >> "$T/$l"
}
median() { # label column
    awk -v c="$2" '{ print $c }' "$T/$1" | sort -g | awk '{ a[NR] = $1 } END { print a[int((NR + 1) / 2)] }'
}
row() { # task label ratio-against goal note
    printf '%-34s %8s %8s %8s %9s  %s\n' "$1" "$(median "$2" 1)" "$(median "$2" 2)" \
        "$(( $(median "$2" 3) / 1024 ))" "$3" "$4"
}
printf '%-34s %8s %8s %8s %9s  %s\n' task "cpu (s)" "wall (s)" "MiB" ratio goal

# the process's own memory (the libraries): a run on an 8 x 8 DEM with the
# outputs of the rows below (no quicklooks, whose fontconfig would add
# ~19 MiB they do not take), subtracted from their peaks for the bytes per cell
job "$T/tiny.yaml" "$(dem lake 8)" 10 1h 1h 1h true "[depth]"
timed tiny "$R" run "$T/tiny.yaml" --quiet
rm -rf "$T/tiny.yaml.out"
BASE_KB=$(median tiny 3)
echo "    the process alone (a run on 8^2 cells): $((BASE_KB / 1024)) MiB"
bpc() { # kb cells: bytes per cell above the process alone
    awk -v k="$1" -v b="$BASE_KB" -v n="$2" 'BEGIN { printf "%.0f", (k - b) * 1024 / n }'
}

# lake: a step with a snapshot (series.h5 fields and the four rasters;
# no quicklooks, whose PNG drawing is timed in its own row) against repose fill
if part lake; then
L=$(dem lake 1200)
job "$T/lake.yaml" "$L" 2000 1h 1h 1h true "[depth, surface, flux, lakes]"
job "$T/lakeq.yaml" "$L" 2000 1h 1h 1h true "[depth, surface, flux, lakes]" true
for r in $(seq "$RUNS"); do
    timed fill "$R" fill "$L" "$T/fo"
    rm -rf "$T/fo" "$T/lake.yaml.out"
    timed lake "$R" run "$T/lake.yaml" --quiet
    rm -rf "$T/lake.yaml.out"
    timed lakeq "$R" run "$T/lakeq.yaml" --quiet
    rm -rf "$T/lakeq.yaml.out"
done
ratio=$(awk -v a="$(median lake 1)" -v b="$(median fill 1)" 'BEGIN { printf "%.2f", a / b }')
ratioq=$(awk -v a="$(median lakeq 1)" -v b="$(median fill 1)" 'BEGIN { printf "%.2f", a / b }')
row "repose fill, lake 1200^2" fill "" ""
row "one step + snapshot, lake 1200^2" lake "${ratio}x" "at most 5x fill"
row "  the same with quicklooks" lakeq "${ratioq}x" "(two PNG pictures more)"
fi

# steps: 24 steps against one, the same water; and fsm: one step to rest
prev_n=""
for n in $SIZES; do
    part steps || break
    for kind in nested fractal; do
        D=$(dem "$kind" "$n")
        job "$T/one.yaml" "$D" 2.0833333333 24h 24h 24h true "[depth]"
        job "$T/day.yaml" "$D" 2.0833333333 24h 1h 24h true "[depth]"
        job "$T/rest.yaml" "$D" 500 1h 1h 1h false "[depth]"
        : > "$T/one"; : > "$T/day"; : > "$T/rest"
        for r in $(seq "$RUNS"); do
            timed one "$R" run "$T/one.yaml" --quiet; rm -rf "$T/one.yaml.out"
            timed day "$R" run "$T/day.yaml" --quiet; rm -rf "$T/day.yaml.out"
            timed rest "$R" run "$T/rest.yaml" --quiet; rm -rf "$T/rest.yaml.out"
        done
        ratio=$(awk -v a="$(median day 1)" -v b="$(median one 1)" 'BEGIN { printf "%.2f", a / b }')
        row "1 step of 50 mm, $kind ${n}^2" one "" ""
        row "24 steps of it, $kind ${n}^2" day "${ratio}x" "at most 4x one step"
        whole=$(awk -v k="$(median day 3)" -v n="$n" 'BEGIN { printf "%.0f", k * 1024 / (n * n) }')
        echo "    peak memory of the 24 steps: $(bpc "$(median day 3)" $((n * n))) bytes per cell above the process alone, $whole with it (goal: at most 100)"
        echo "    one step of 0.5 m without the flux: $(bpc "$(median rest 3)" $((n * n))) bytes per cell above the process alone"
        if [ -n "$prev_n" ]; then
            pk=$(cat "$T/peak-$kind-$prev_n")
            echo "    peak memory of the 24 steps per cell added from ${prev_n}^2 to ${n}^2: $(awk -v a="$(median day 3)" -v b="$pk" -v n="$n" -v m="$prev_n" 'BEGIN { printf "%.0f", (a - b) * 1024 / (n * n - m * m) }') bytes (goal: at most 100)"
        fi
        median day 3 > "$T/peak-$kind-$n"
        # docs/PEERS.md, Fill-Spill-Merge compute seconds at 1024^2 and 4096^2
        case "$kind:$n" in
        nested:1024) fsm=0.61 ;; fractal:1024) fsm=1.21 ;;
        nested:4096) fsm=12.3 ;; fractal:4096) fsm=207 ;; *) fsm="" ;;
        esac
        if [ -n "$fsm" ]; then
            ratio=$(awk -v a="$(median rest 1)" -v b="$fsm" 'BEGIN { printf "%.2f", a / b }')
            row "0.5 m to rest, $kind ${n}^2" rest "${ratio}x" "at most 0.5x FSM ($fsm s, docs/PEERS.md)"
        else
            row "0.5 m to rest, $kind ${n}^2" rest "" "no FSM figure"
        fi
    done
    prev_n=$n
done

# N57E011: 24 h in 1 h steps
if ! part n57; then
    :
elif [ -f "$shared/N57E011.tif" ]; then
    job "$T/n57.yaml" "$shared/N57E011.tif" 10 24h 1h 1h true "[depth, surface, flux, lakes]"
    : > "$T/n57"
    timed n57 "$R" run "$T/n57.yaml" --quiet
    row "N57E011, 24 h in 1 h steps" n57 "" "under 60 s (one run)"
else
    echo "bench: $shared/N57E011.tif absent; skipped" >&2
fi
echo "cpu = user + system seconds; medians of $RUNS alternating runs; MiB = peak resident set"
