#!/bin/sh
# Cron safety (issue 5): one run per output folder (a lock naming the
# other run, exit 8; a dead run's lock taken over), SIGTERM stops at a
# step's end with a checkpoint (exit 10) and --resume ends where an
# uninterrupted run ends, SIGKILL at any instant never costs the previous
# complete outputs nor leaves a file that looks complete, a full disk fails
# with a message naming the file; batches over globbed tiles with --jobs
# and --shard cover every tile exactly once.
. "$(dirname "$0")/../lib.sh"
R="$ROOT/$BUILD/repose"   # absolute: the lock names this process's pid
case $BUILD in /*) R="$BUILD/repose" ;; esac
need python3
scratch cron
"$MK" demo "$T/big.tif" 300 || exit 1
"$MK" bowl "$T/small.tif" 12 || exit 1
# logged LOG N: the run logging to LOG has finished step N (it holds the
# lock and is inside its time loop)
logged() { grep -q "step $2/" "$1" 2>/dev/null; }
cat > "$T/slow.yaml" <<EOF2
dem: big.tif
sources:
  - shape: uniform
    rate_mm_per_h: 30
time: {end: 200h, step: 1h, output_every: 50h}
output: {dir: slow}
EOF2

# The reference: an uninterrupted run.
begin "reference run"
sed 's/dir: slow/dir: ref/' "$T/slow.yaml" > "$T/ref.yaml"
"$R" run "$T/ref.yaml" --quiet || bad "reference run"

# A second run on a busy folder exits at once, naming the first (waited
# for until the first has logged its first step, so it holds the lock).
begin "a busy folder: exit 8, naming the other run"
"$R" run "$T/slow.yaml" --quiet --log "$T/slow.log" & pid=$!
wait_for 60 logged "$T/slow.log" 1 || bad "the first run logged no step in 60 s"
"$R" run "$T/slow.yaml" --quiet 2>"$T/err2"; rc=$?
[ $rc -eq 8 ] && grep -q "in use by another repose run (pid $pid" "$T/err2" \
    && echo "     exit 8: $(tail -n 2 "$T/err2" | head -n 1)" \
    || { bad "busy folder: exit $rc"; cat "$T/err2"; }

# SIGTERM: stop at the end of the step, checkpoint, exit 10.
begin "SIGTERM: exit 10 with a checkpoint, no summary"
logged "$T/slow.log" 200 && bad "the run ended before SIGTERM (make the job longer)"
kill -TERM $pid; wait $pid; rc=$?
[ $rc -eq 10 ] || bad "SIGTERM: exit $rc"
[ -f "$T/slow/summary.json" ] && bad "an interrupted run left a summary.json"
[ -f "$T/slow/.repose-partial/checkpoint.h5" ] || bad "no checkpoint after SIGTERM"

# --resume continues and ends where the uninterrupted run ended.
begin "--resume ends on the uninterrupted run's depth and volumes"
"$R" run "$T/slow.yaml" --quiet --resume || bad "resume"
d=$("$BUILD/rasterdiff" "$T/slow/depth.tif" "$T/ref/depth.tif")
[ "$d" = "0 0" ] && echo "     depth equals the uninterrupted run's (max, rms diff: $d)" \
    || bad "resume differs from the uninterrupted run: $d"
json "$T/slow/summary.json" 's["volumes"] == json.load(open(sys.argv[1].replace("/slow/", "/ref/")))["volumes"]' \
    || bad "resumed volumes differ"
[ -d "$T/slow/.repose-partial" ] && bad "staging folder left after a finished resume"

# SIGKILL at several instants: the previous complete outputs stay intact
# and nothing that looks complete appears.  The instants are states of the
# run, not delays: at once (while it opens the DEM), after its first step,
# after its first snapshot (step 50 writes one), and ten steps later.
begin "SIGKILL at 4 instants: the previous outputs intact"
before=$(cat "$T/slow/summary.json" "$T/slow/depth.tif" "$T/slow/series.h5" | cksum)
for at in 0 1 50 60; do
    rm -f "$T/kill.log"
    "$R" run "$T/slow.yaml" --quiet --log "$T/kill.log" & p=$!
    [ $at -gt 0 ] && { wait_for 60 logged "$T/kill.log" $at || bad "no step $at logged in 60 s"; }
    logged "$T/kill.log" 200 && bad "the run ended before SIGKILL"
    kill -KILL $p; wait $p 2>/dev/null
    after=$(cat "$T/slow/summary.json" "$T/slow/depth.tif" "$T/slow/series.h5" | cksum)
    [ "$before" = "$after" ] || bad "SIGKILL after step $at changed the previous outputs"
    [ -f "$T/slow/.repose-partial/summary.json" ] && bad "SIGKILL after step $at: a summary.json in staging"
done
# ... and the dead run's lock is taken over at once.
begin "a killed run's lock is taken over"
"$R" run "$T/slow.yaml" --quiet --set time.end=2h --set time.output_every=1h || bad "stale lock not taken over"

# A full disk: a 1 MiB tmpfs, when we may mount one.
begin "a full disk: exit 6 naming the file, no summary"
if mkdir -p "$T/tiny" && mount -t tmpfs -o size=1m tmpfs "$T/tiny" 2>/dev/null; then
    sed 's|dir: slow|dir: '"$T"'/tiny/out|' "$T/slow.yaml" > "$T/full.yaml"
    "$R" run "$T/full.yaml" --quiet --set time.end=20h --set time.output_every=1h 2>"$T/errf"; rc=$?
    [ $rc -eq 6 ] && grep -q "tiny/out" "$T/errf" && echo "     exit 6: $(grep error "$T/errf" | head -n 1)" \
        || { bad "full disk: exit $rc"; cat "$T/errf"; }
    ls "$T/tiny/out" 2>/dev/null | grep -q summary && bad "full disk left a summary.json"
    umount "$T/tiny"
else
    skip_case "cannot mount a tmpfs here"
fi

# Batches: tiles by glob, one folder each, a table, --jobs 2.
begin "a batch with a bad tile: exit 11 after doing the rest; batch.csv and batch.json"
mkdir -p "$T/tiles"
for k in 1 2 3 4 5; do "$MK" bowl "$T/tiles/t$k.tif" $((8 + k)) || exit 1; done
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
[ $rc -eq 11 ] || bad "batch: exit $rc"
nok=$(grep -c '^"t[0-9]",.*,ok,0,' "$T/batch/batch.csv")
nbad=$(grep -c '^"t6",.*,failed,5,' "$T/batch/batch.csv")
[ "$nok" -eq 5 ] && [ "$nbad" -eq 1 ] || { bad "batch.csv: $nok ok, $nbad failed"; cat "$T/batch/batch.csv"; }
for k in 1 2 3 4 5; do [ -f "$T/batch/t$k/summary.json" ] || bad "tile t$k has no summary"; done
[ -f "$T/batch/batch.json" ] || bad "no batch.json"

# Shards: every tile exactly once over 3 shards.
begin "3 shards cover the 6 tiles exactly once"
for i in 1 2 3; do "$R" run "$T/batch.yaml" --quiet --shard $i/3 --set output.dir=shards 2>/dev/null; done
cat "$T"/shards/batch.shard-*-of-3.csv | grep -v '^tile,' | cut -d, -f1 | sort > "$T/covered"
printf '"t1"\n"t2"\n"t3"\n"t4"\n"t5"\n"t6"\n' > "$T/all"
cmp -s "$T/covered" "$T/all" || { bad "shards"; cat "$T/covered"; }

# --set is recorded in the resolved job of the outputs.
begin "--set recorded in summary.json"
"$R" run "$T/ref.yaml" --quiet --set time.end=3h --set time.output_every=1h --set output.dir=setrun || bad "--set run"
json "$T/setrun/summary.json" 's["job"]["time"]["end_s"] == 10800' || bad "--set not recorded"

# The progress bar only on a terminal: step lines otherwise.
begin "no terminal: step lines, no bar"
"$R" run "$T/ref.yaml" --set time.end=3h --set time.output_every=1h --set output.dir=bar 2>"$T/plain"
grep -q 'step 1/3' "$T/plain" && ! grep -q 'ETA' "$T/plain" || bad "without a terminal"
if command -v script >/dev/null 2>&1; then
    begin "terminal: a progress bar instead of step lines"
    script -qc "'$R' run '$T/ref.yaml' --set time.end=3h --set time.output_every=1h --set output.dir=bar" \
        /dev/null > "$T/tty" 2>&1
    grep -q 'step 3/3 100% ETA' "$T/tty" && ! grep -q 'in=.*stored=' "$T/tty" || { bad "progress bar"; cat "$T/tty"; }
else
    skip_case "terminal: a progress bar (script(1) not installed)"
fi
finish
