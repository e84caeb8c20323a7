#!/bin/sh
# test_batch.sh - batches from cron (issue 13, items 7-12 and 18): SIGTERM
# to a batch's parent reaches the running tiles (exit 10 within 2 s, the
# queued tiles `not run`); --resume then skips complete tiles, resumes the
# checkpointed ones and runs the rest, ending where an uninterrupted batch
# ends; --skip-done skips tiles made by the same job from the same DEM
# content and reruns a changed one; --only-failed reruns only the failed
# tiles and keeps the other rows; a second batch on the same folder exits 8
# naming the first, and a tile that another run holds is `busy`, not
# failed; `repose batch-report` merges the shard tables; every verb takes
# --name=VALUE and `--`.
# POSIX sh; BUILD holds repose, mkdem and rasterdiff.  Exit 0 pass, 1 fail.
. "$(dirname "$0")/../lib.sh"
R="$ROOT/$BUILD/repose"
case $BUILD in /*) R="$BUILD/repose" ;; esac
[ -x "$R" ] && [ -x "$MK" ] || skip_all "build $R and $MK first"
scratch batch
now() { date +%s.%N; }
col() { grep "^\"$2\"," "$1" | cut -d, -f4; } # TABLE TILE: its status

mkdir -p "$T/tiles"
for k in 1 2 3 4; do "$MK" demo "$T/tiles/t$k.tif" $((90 + 10 * k)) >/dev/null || exit 1; done
cat > "$T/b.yaml" <<EOF
dem: tiles/*.tif
sources:
  - {shape: uniform, rate_mm_per_h: 30}
time: {end: 80h, step: 1h, output_every: 20h}
output: {dir: out}
EOF
"$R" run "$T/b.yaml" --quiet --set output.dir=ref || fail "reference batch"

# SIGTERM to the parent of a --jobs 2 batch: both running tiles stop with
# a checkpoint, the queued ones are not run; exit 10 within 2 s.
"$R" run "$T/b.yaml" --quiet --jobs=2 --log "$T/b.log" 2>"$T/err" & p=$!
# both tiles inside their time loops (each has logged a step)
wait_for 60 grep -q "t1: step 1/" "$T/b.log"
wait_for 60 grep -q "t2: step 1/" "$T/b.log"
t0=$(now); kill -TERM $p; wait $p; rc=$?; t1=$(now)
took=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", b - a }')
[ $rc -eq 10 ] && awk -v t="$took" 'BEGIN { exit !(t < 2) }' \
    && [ "$(col "$T/out/batch.csv" t1)" = interrupted ] && [ "$(col "$T/out/batch.csv" t2)" = interrupted ] \
    && [ "$(col "$T/out/batch.csv" t4)" = "not run" ] \
    && [ -f "$T/out/t1/.repose-partial/checkpoint.h5" ] \
    && pass "SIGTERM to the batch: passed on, exit 10 after $took s; running tiles interrupted, queued not run" \
    || { fail "SIGTERM to the batch: exit $rc after $took s"; cat "$T/err" "$T/out/batch.csv"; }

# Finish one tile by hand, so that the resume meets every kind of tile.
"$R" run "$T/b.yaml" --quiet --set 'dem=tiles/t4.tif' --set output.dir=out/t4 || fail "t4 alone"
"$R" run "$T/b.yaml" --quiet --resume --jobs 2 2>"$T/err"; rc=$?
ok=1
for k in 1 2 3 4; do
    d=$("$BUILD/rasterdiff" "$T/out/t$k/depth.tif" "$T/ref/t$k/depth.tif")
    [ "$d" = "0 0" ] || { ok=0; fail "resumed t$k differs from the reference: $d"; }
done
[ $rc -eq 0 ] && [ $ok -eq 1 ] && [ "$(col "$T/out/batch.csv" t4)" = skipped ] \
    && [ "$(col "$T/out/batch.csv" t1)" = ok ] \
    && pass "--resume: t1, t2 resumed, t3 run, t4 (complete) skipped; all equal the uninterrupted batch" \
    || { fail "--resume: exit $rc"; cat "$T/err" "$T/out/batch.csv"; }

# --skip-done: nothing to do; then a tile whose DEM content changed runs.
"$R" run "$T/b.yaml" --quiet --skip-done 2>"$T/err"; rc=$?
n=$(grep -c ',skipped,0,' "$T/out/batch.csv")
[ $rc -eq 0 ] && [ "$n" -eq 4 ] && pass "--skip-done: 4 tiles skipped" || { fail "--skip-done: exit $rc, $n skipped"; cat "$T/out/batch.csv"; }
"$MK" bowl "$T/tiles/t3.tif" 30 >/dev/null
"$R" run "$T/b.yaml" --quiet --skip-done 2>"$T/err"; rc=$?
[ $rc -eq 0 ] && [ "$(col "$T/out/batch.csv" t3)" = ok ] && [ "$(col "$T/out/batch.csv" t1)" = skipped ] \
    && pass "--skip-done: the tile with a new DEM runs, the others are skipped" \
    || { fail "--skip-done after a change: exit $rc"; cat "$T/out/batch.csv"; }

# --only-failed: a broken tile fails; fixed, only it runs again and the
# other rows stay as they were.
printf 'not a raster\n' > "$T/tiles/t5.tif"
"$R" run "$T/b.yaml" --quiet --skip-done 2>/dev/null; rc=$?
[ $rc -eq 11 ] && [ "$(col "$T/out/batch.csv" t5)" = failed ] || fail "broken t5: exit $rc"
"$MK" bowl "$T/tiles/t5.tif" 12 >/dev/null
before=$(grep '^"t1",' "$T/out/batch.csv")
"$R" run "$T/b.yaml" --quiet --only-failed 2>"$T/err"; rc=$?
[ $rc -eq 0 ] && [ "$(col "$T/out/batch.csv" t5)" = ok ] && [ "$(grep '^"t1",' "$T/out/batch.csv")" = "$before" ] \
    && pass "--only-failed: t5 rerun and ok, the other rows kept as they were" \
    || { fail "--only-failed: exit $rc"; cat "$T/err" "$T/out/batch.csv"; }

# Two batches on one folder: the second exits 8 naming the first.  A tile
# that another run holds is busy, not failed.
"$R" run "$T/b.yaml" --quiet --set output.dir=two --set time.end=400h 2>/dev/null & p=$!
wait_for 30 grep -q "pid $p" "$T/two/.repose.lock" 2>/dev/null
"$R" run "$T/b.yaml" --quiet --set output.dir=two 2>"$T/err"; rc=$?
kill -TERM $p; wait $p 2>/dev/null
[ $rc -eq 8 ] && grep -q "in use by another repose run (pid $p" "$T/err" \
    && pass "a second batch on the same folder: exit 8 naming pid $p" || { fail "second batch: exit $rc"; cat "$T/err"; }
"$R" run "$T/b.yaml" --quiet --set 'dem=tiles/t1.tif' --set output.dir=three/t1 --set time.end=400h 2>/dev/null & p=$!
wait_for 30 grep -q "pid $p" "$T/three/t1/.repose.lock" 2>/dev/null
"$R" run "$T/b.yaml" --quiet --set output.dir=three 2>"$T/err"; rc=$?
kill -TERM $p; wait $p 2>/dev/null
[ $rc -eq 0 ] && [ "$(col "$T/three/batch.csv" t1)" = busy ] && [ "$(col "$T/three/batch.csv" t2)" = ok ] \
    && pass "a tile another run holds is busy (exit 8 in its row), the batch goes on and exits 0" \
    || { fail "busy tile: exit $rc"; cat "$T/err" "$T/three/batch.csv"; }

# batch-report: three shards, one table.
for i in 1 2 3; do "$R" run "$T/b.yaml" --quiet --shard=$i/3 --set=output.dir=shards \
    --set time.end=2h --set time.output_every=1h 2>/dev/null; done
"$R" batch-report -- "$T/shards" 2>"$T/err"; rc=$?
n=$(grep -c '^"t' "$T/shards/batch.csv")
[ $rc -eq 0 ] && [ "$n" -eq 5 ] && grep -q '"tiles_total": 5' "$T/shards/batch.json" \
    && pass "batch-report: 3 shard tables merged into one batch.csv of 5 tiles (--shard=I/N, --set=K=V, --)" \
    || { fail "batch-report: exit $rc, $n rows"; cat "$T/err" "$T/shards/batch.csv"; }
"$R" batch-report "$T/tiles" 2>"$T/err"; rc=$?
[ $rc -eq 5 ] && grep -q "no shard table" "$T/err" && pass "batch-report of a folder without tables: exit 5" \
    || { fail "batch-report without tables: exit $rc"; cat "$T/err"; }

finish
