#!/bin/sh
# Cron safety (issue 5): one run per output folder (a lock naming the
# other run, exit 8; a dead run's lock taken over), SIGTERM stops at a
# step's end with a checkpoint (exit 10) and --resume ends where an
# uninterrupted run ends, SIGKILL at any instant never costs the previous
# complete outputs nor leaves a file that looks complete, a full disk fails
# with a message naming the file; batches over globbed tiles with --jobs
# and --shard cover every tile exactly once.
BUILD=${BUILD:-build}
R="$(pwd)/$BUILD/repose"
T=$(mktemp -d /tmp/repose-cron-XXXXXX)
trap 'rm -rf "$T"' EXIT
fails=0
fail() { echo "FAIL $*"; fails=$((fails + 1)); }
"$BUILD/mkdem" demo "$T/big.tif" 300 || exit 1
"$BUILD/mkdem" bowl "$T/small.tif" 12 || exit 1
cat > "$T/slow.yaml" <<EOF2
dem: big.tif
sources:
  - shape: uniform
    rate_mm_per_h: 30
time: {end: 200h, step: 1h, output_every: 50h}
output: {dir: slow}
EOF2

# The reference: an uninterrupted run.
sed 's/dir: slow/dir: ref/' "$T/slow.yaml" > "$T/ref.yaml"
"$R" run "$T/ref.yaml" --quiet || fail "reference run"

# A second run on a busy folder exits at once, naming the first.
"$R" run "$T/slow.yaml" --quiet & pid=$!
sleep 0.5
"$R" run "$T/slow.yaml" --quiet 2>"$T/err2"; rc=$?
[ $rc -eq 8 ] && grep -q "in use by another repose run (pid $pid" "$T/err2" \
    && echo "ok   busy folder: exit 8: $(tail -n 2 "$T/err2" | head -n 1)" \
    || { fail "busy folder: exit $rc"; cat "$T/err2"; }

# SIGTERM: stop at the end of the step, checkpoint, exit 10.
kill -TERM $pid; wait $pid; rc=$?
[ $rc -eq 10 ] && echo "ok   SIGTERM: exit 10" || fail "SIGTERM: exit $rc"
[ -f "$T/slow/summary.json" ] && fail "an interrupted run left a summary.json"
[ -f "$T/slow/.repose-partial/checkpoint.h5" ] || fail "no checkpoint after SIGTERM"

# --resume continues and ends where the uninterrupted run ended.
"$R" run "$T/slow.yaml" --quiet --resume || fail "resume"
d=$("$BUILD/rasterdiff" "$T/slow/depth.tif" "$T/ref/depth.tif")
[ "$d" = "0 0" ] && echo "ok   resume: depth equals the uninterrupted run's (max, rms diff: $d)" \
    || fail "resume differs from the uninterrupted run: $d"
grep -o '"in_m3": [0-9.e+]*' "$T/slow/summary.json" > "$T/a"; grep -o '"in_m3": [0-9.e+]*' "$T/ref/summary.json" > "$T/b"
cmp -s "$T/a" "$T/b" || fail "resumed volumes differ"
[ -d "$T/slow/.repose-partial" ] && fail "staging folder left after a finished resume"

# SIGKILL at several instants: the previous complete outputs stay intact
# and nothing that looks complete appears.
before=$(cat "$T/slow/summary.json" "$T/slow/depth.tif" "$T/slow/series.h5" | cksum)
for delay in 0.05 0.3 0.8 1.5; do
    "$R" run "$T/slow.yaml" --quiet & p=$!
    sleep $delay; kill -KILL $p; wait $p 2>/dev/null
    after=$(cat "$T/slow/summary.json" "$T/slow/depth.tif" "$T/slow/series.h5" | cksum)
    [ "$before" = "$after" ] || fail "SIGKILL after ${delay}s changed the previous outputs"
done
echo "ok   SIGKILL at 4 instants: previous outputs intact"
# ... and the dead run's lock is taken over at once.
"$R" run "$T/slow.yaml" --quiet --set time.end=2h --set time.output_every=1h || fail "stale lock not taken over"

# A full disk: a 1 MiB tmpfs, when we may mount one.
if mkdir -p "$T/tiny" && mount -t tmpfs -o size=1m tmpfs "$T/tiny" 2>/dev/null; then
    sed 's|dir: slow|dir: '"$T"'/tiny/out|' "$T/slow.yaml" > "$T/full.yaml"
    "$R" run "$T/full.yaml" --quiet --set time.end=20h --set time.output_every=1h 2>"$T/errf"; rc=$?
    [ $rc -eq 6 ] && grep -q "tiny/out" "$T/errf" && echo "ok   full disk: exit 6: $(grep error "$T/errf" | head -n 1)" \
        || { fail "full disk: exit $rc"; cat "$T/errf"; }
    ls "$T/tiny/out" 2>/dev/null | grep -q summary && fail "full disk left a summary.json"
    umount "$T/tiny"
else
    echo "note: cannot mount a tmpfs here; full-disk case not run"
fi

# Batches: tiles by glob, one folder each, a table, --jobs 2.
mkdir -p "$T/tiles"
for k in 1 2 3 4 5; do "$BUILD/mkdem" bowl "$T/tiles/t$k.tif" $((8 + k)) || exit 1; done
printf 'not a raster\n' > "$T/tiles/t6.tif"
cat > "$T/batch.yaml" <<EOF2
dem: tiles/*.tif
sources:
  - shape: uniform
    rate_mm_per_h: 10
time: {end: 4h, step: 1h}
output: {dir: batch}
EOF2
"$R" run "$T/batch.yaml" --quiet --jobs 2 2>/dev/null; rc=$?
[ $rc -eq 11 ] && echo "ok   batch with a bad tile: exit 11 after doing the rest" || fail "batch: exit $rc"
ok=$(grep -c '^"t[0-9]",.*,ok,0,' "$T/batch/batch.csv")
bad=$(grep -c '^"t6",.*,failed,5,' "$T/batch/batch.csv")
[ "$ok" -eq 5 ] && [ "$bad" -eq 1 ] && echo "ok   batch.csv: 5 ok, 1 failed" || { fail "batch.csv"; cat "$T/batch/batch.csv"; }
for k in 1 2 3 4 5; do [ -f "$T/batch/t$k/summary.json" ] || fail "tile t$k has no summary"; done
[ -f "$T/batch/batch.json" ] || fail "no batch.json"

# Shards: every tile exactly once over 3 shards.
for i in 1 2 3; do "$R" run "$T/batch.yaml" --quiet --shard $i/3 --set output.dir=shards 2>/dev/null; done
cat "$T"/shards/batch.shard-*-of-3.csv | grep -v '^tile,' | cut -d, -f1 | sort > "$T/covered"
printf '"t1"\n"t2"\n"t3"\n"t4"\n"t5"\n"t6"\n' > "$T/all"
cmp -s "$T/covered" "$T/all" && echo "ok   3 shards cover the 6 tiles exactly once" || { fail "shards"; cat "$T/covered"; }

# --set is recorded in the resolved job of the outputs.
"$R" run "$T/ref.yaml" --quiet --set time.end=3h --set time.output_every=1h --set output.dir=setrun || fail "--set run"
grep -q '"end_s": 10800' "$T/setrun/summary.json" && echo "ok   --set recorded in summary.json" || fail "--set not recorded"

# The progress bar only on a terminal: step lines otherwise.
"$R" run "$T/ref.yaml" --set time.end=3h --set time.output_every=1h --set output.dir=bar 2>"$T/plain"
grep -q 'step 1/3' "$T/plain" && ! grep -q 'ETA' "$T/plain" && echo "ok   no terminal: step lines, no bar" \
    || fail "without a terminal"
if command -v script >/dev/null 2>&1; then
    script -qc "'$R' run '$T/ref.yaml' --set time.end=3h --set time.output_every=1h --set output.dir=bar" \
        /dev/null > "$T/tty" 2>&1
    grep -q 'step 3/3 100% ETA' "$T/tty" && ! grep -q 'in=.*stored=' "$T/tty" \
        && echo "ok   terminal: a progress bar instead of step lines" || { fail "progress bar"; cat "$T/tty"; }
fi

[ $fails -eq 0 ]
