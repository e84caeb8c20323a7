#!/bin/sh
# Cron safety (issues 5 and 13): one run per output folder (a lock naming
# the other run, exit 8; a dead run's lock taken over), SIGTERM stops with
# a checkpoint (exit 10) and --resume ends where an uninterrupted run ends;
# SIGTERM and --timeout stop a deliberately slow step within 2 s, and a
# run cut inside a step resumes to the uninterrupted run's answer; the
# resume hint is the full command with its --set's shell-quoted, and the
# checkpoint records it; periodic checkpoints (output.checkpoint_every) let
# a SIGKILLed run resume; SIGKILL at any instant never costs the previous
# complete outputs nor leaves a file that looks complete; a DEM that needs
# more memory than allowed is refused before anything is allocated; a
# full disk fails with a message naming the file; batches over globbed
# tiles with --jobs and --shard cover every tile exactly once.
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

# wait_for SECONDS CONDITION...: poll (every 0.05 s) until it holds
wait_for() {
    n=$(awk -v s="$1" 'BEGIN { print int(s * 20) }'); shift
    while [ "$n" -gt 0 ]; do "$@" && return 0; sleep 0.05; n=$((n - 1)); done
    return 1
}
now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", b - a }'; }

# A second run on a busy folder exits at once, naming the first.
"$R" run "$T/slow.yaml" --quiet & pid=$!
wait_for 20 grep -q "pid $pid" "$T/slow/.repose.lock" 2>/dev/null
wait_for 20 test -f "$T/slow/.repose-partial/series.h5"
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

# A deliberately slow step (alg, a million outer iterations of a 150 x 150
# DEM): SIGTERM and --timeout 2s both stop it within 2 s, with exit 10 and
# a checkpoint, and say why.
"$BUILD/mkdem" demo "$T/mid.tif" 150 || exit 1
cat > "$T/crawl.yaml" <<EOF2
dem: mid.tif
sources:
  - shape: uniform
    rate_mm_per_h: 30
time: {end: 4h, step: 1h}
solver: {method: alg, max_iterations: 1000000, tolerance: 1e-12}
output: {dir: crawl}
EOF2
"$R" run "$T/crawl.yaml" --quiet 2>"$T/errc" & p=$!
wait_for 60 test -f "$T/crawl/.repose-partial/series.h5" # the time loop is about to start
sleep 1 # inside the first step's outer iterations
t0=$(now); kill -TERM $p; wait $p; rc=$?; t1=$(now)
took=$(elapsed "$t0" "$t1")
[ $rc -eq 10 ] && awk -v t="$took" 'BEGIN { exit !(t < 2) }' && grep -q "stopped by SIGTERM" "$T/errc" \
    && grep -q "the step in progress abandoned" "$T/errc" && [ -f "$T/crawl/.repose-partial/checkpoint.h5" ] \
    && echo "ok   SIGTERM inside a slow step: exit 10 after ${took} s, checkpoint written" \
    || { fail "SIGTERM inside a slow step: exit $rc after ${took} s"; cat "$T/errc"; }
# the timer starts before the lock is taken: from the lock to the exit is
# at most the 2 s of the timeout and the 2 s a stop may take
rm -f "$T/crawl/.repose.lock"
"$R" run "$T/crawl.yaml" --quiet --timeout 2s 2>"$T/errt" & p=$!
wait_for 60 grep -q "pid $p" "$T/crawl/.repose.lock" 2>/dev/null; t0=$(now)
wait $p; rc=$?; t1=$(now)
took=$(elapsed "$t0" "$t1")
[ $rc -eq 10 ] && awk -v t="$took" 'BEGIN { exit !(t < 4) }' && grep -q "timeout 2s reached" "$T/errt" \
    && [ -f "$T/crawl/.repose-partial/checkpoint.h5" ] \
    && echo "ok   --timeout 2s on a slow step: exit 10 ${took} s after the lock (2 s + the stop), the reason said" \
    || { fail "--timeout 2s: exit $rc after ${took} s"; cat "$T/errt"; }

# A run cut inside a step resumes to the uninterrupted run's answer: the
# checkpoint keeps the warm start of before the abandoned step.
"$BUILD/mkdem" demo "$T/small16.tif" 16 || exit 1 # alg: 0.3-1 s a step, 16 steps
cat > "$T/cut.yaml" <<EOF2
dem: small16.tif
sources:
  - shape: uniform
    rate_mm_per_h: 30
time: {end: 16h, step: 1h}
solver: {method: alg, max_iterations: 10}
output: {dir: cut}
EOF2
sed 's/dir: cut/dir: cutref/' "$T/cut.yaml" > "$T/cutref.yaml"
"$R" run "$T/cutref.yaml" --quiet 2>/dev/null; [ $? -le 12 ] || fail "cut reference run"
"$R" run "$T/cut.yaml" --quiet --timeout 1.5s 2>"$T/errcut"; rc=$?
"$R" run "$T/cut.yaml" --quiet --resume 2>/dev/null
d=$("$BUILD/rasterdiff" "$T/cut/depth.tif" "$T/cutref/depth.tif")
[ $rc -eq 10 ] && [ "$d" = "0 0" ] \
    && echo "ok   cut by --timeout 1.5s ($(grep -o 'after step [0-9]*' "$T/errcut")$(grep -q abandoned "$T/errcut" && echo ', inside a step')), resumed: depth equals the uninterrupted run's" \
    || { fail "cut and resumed: exit $rc, diff $d"; cat "$T/errcut"; }

# The resume hint is the whole command, --set's shell-quoted, and the
# checkpoint records it; running it finishes the run.
mkdir -p "$T/h"; cp "$T/big.tif" "$T/h/"; sed 's/dir: slow/dir: x/' "$T/slow.yaml" > "$T/h/hint.yaml"
(cd "$T/h" && exec "$R" run hint.yaml --quiet --set "output.dir=with space" --set time.end=60h) 2>"$T/errh" & p=$!
wait_for 30 test -f "$T/h/with space/.repose-partial/series.h5"
kill -TERM $p; wait $p; rc=$?
cmd=$(sed -n 's/.*checkpoint written; `\(.*\)` continues.*/\1/p' "$T/errh" | head -n 1)
want="repose run hint.yaml --quiet --set 'output.dir=with space' --set time.end=60h --resume"
[ $rc -eq 10 ] && [ "$cmd" = "$want" ] && echo "ok   resume hint: $cmd" || { fail "resume hint: exit $rc, <$cmd>"; cat "$T/errh"; }
if command -v h5dump >/dev/null 2>&1; then
    h5dump -a command "$T/h/with space/.repose-partial/checkpoint.h5" 2>/dev/null | grep -qF "$want" \
        && echo "ok   the checkpoint records the resume command" || fail "the checkpoint lacks the command"
fi
(cd "$T/h" && eval "$(echo "$cmd" | sed "s|^repose|'$R'|")") 2>/dev/null \
    && grep -q '"exit_code": 0' "$T/h/with space/summary.json" \
    && echo "ok   the printed command resumes and finishes the run" || fail "the printed resume command"

# Periodic checkpoints: checkpoint_every 1s; a SIGKILL after a few of them
# loses at most that much, and --resume ends where the reference ended.
"$R" run "$T/slow.yaml" --quiet --set output.dir=per --set output.checkpoint_every=1s & p=$!
wait_for 30 test -f "$T/per/.repose-partial/checkpoint.h5"
sleep 1.2; kill -KILL $p; wait $p 2>/dev/null
"$R" run "$T/slow.yaml" --set output.dir=per --set output.checkpoint_every=1s --resume \
    2>"$T/errp"; rc=$?
d=$("$BUILD/rasterdiff" "$T/per/depth.tif" "$T/ref/depth.tif")
[ $rc -eq 0 ] && [ "$d" = "0 0" ] && grep -q "resuming at step" "$T/errp" \
    && echo "ok   output.checkpoint_every 1s: SIGKILLed, resumed, depth equals the uninterrupted run's" \
    || { fail "periodic checkpoint: exit $rc, diff $d"; cat "$T/errp"; }

# Memory: a DEM that needs more than --max-memory is refused before
# anything is allocated, naming both figures.
"$R" run "$T/slow.yaml" --quiet --set output.dir=mem --max-memory 2M 2>"$T/errm"; rc=$?
[ $rc -eq 5 ] && grep -q "(300 x 200 cells) needs about 11.7 MB with method direct (195 bytes a cell, measured), more than the 2.0 MB available" "$T/errm" \
    && [ ! -e "$T/mem/summary.json" ] \
    && echo "ok   --max-memory 2M: exit 5: $(sed 's/^[0-9TZ:-]* repose: //' "$T/errm" | head -n 1)" \
    || { fail "--max-memory: exit $rc"; cat "$T/errm"; }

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
