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
"$R" run "$T/slow.yaml" --quiet --resume; rc=$?
# exit 12 is right only when the SIGTERM landed inside a snapshot's
# lake-flux solve: the stop cuts that solve short, the first run warns of it
# and counts the step as not converged (run_outputs.c)
if [ $rc -eq 12 ] && grep -q "a lake-flux solve stopped short" "$T/slow.log"; then
    echo "     exit 12: the SIGTERM cut step $(grep -o 'after step [0-9]*' "$T/slow.log" | head -n 1 | cut -d' ' -f3)'s snapshot flux, as the first run warned"
elif [ $rc -ne 0 ]; then
    bad "resume: exit $rc"
fi
d=$("$BUILD/rasterdiff" "$T/slow/depth.tif" "$T/ref/depth.tif")
[ "$d" = "0 0" ] && echo "     depth equals the uninterrupted run's (max, rms diff: $d)" \
    || bad "resume differs from the uninterrupted run: $d"
json "$T/slow/summary.json" 's["volumes"] == json.load(open(sys.argv[1].replace("/slow/", "/ref/")))["volumes"]' \
    || bad "resumed volumes differ"
[ -d "$T/slow/.repose-partial" ] && bad "staging folder left after a finished resume"

now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", b - a }'; }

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
    && pass "SIGTERM inside a slow step: exit 10 after ${took} s, checkpoint written" \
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
    && pass "--timeout 2s on a slow step: exit 10 ${took} s after the lock (2 s + the stop), the reason said" \
    || { fail "--timeout 2s: exit $rc after ${took} s"; cat "$T/errt"; }

# A stop while the run is being set up (reading a DEM of a million cells,
# ordering its cells, the first quicklook), before its first step: exit 10
# at the end of the set-up phase in progress, the reason said, no
# checkpoint (there is no step to keep).  It used to wait for the whole
# set-up and checkpoint step 0: 4 to 6 s after SIGTERM on 3000 x 3000.
"$BUILD/mkbench" fractal 1000 "$T/fr.tif" >/dev/null || exit 1
cat > "$T/early.yaml" <<EOF2
dem: fr.tif
sources:
  - shape: uniform
    rate_mm_per_h: 30
time: {end: 10h, step: 1h}
output: {dir: early}
EOF2
t0=$(now); "$R" run "$T/early.yaml" --quiet --timeout 0.1s 2>"$T/erre"; rc=$?; t1=$(now)
took=$(elapsed "$t0" "$t1")
[ $rc -eq 10 ] && grep -q "timeout 0.1s reached while the run was being set up, before its first step" "$T/erre" \
    && [ ! -f "$T/early/.repose-partial/checkpoint.h5" ] && [ ! -f "$T/early/summary.json" ] \
    && awk -v t="$took" 'BEGIN { exit !(t < 2.1) }' \
    && pass "--timeout 0.1s during the set-up: exit 10 after ${took} s, no checkpoint, the reason said" \
    || { fail "--timeout 0.1s during the set-up: exit $rc after ${took} s"; cat "$T/erre"; }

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
    && pass "cut by --timeout 1.5s ($(grep -o 'after step [0-9]*' "$T/errcut")$(grep -q abandoned "$T/errcut" && echo ', inside a step')), resumed: depth equals the uninterrupted run's" \
    || { fail "cut and resumed: exit $rc, diff $d"; cat "$T/errcut"; }

# The resume hint is the whole command, --set's shell-quoted, and the
# checkpoint records it; running it finishes the run.
mkdir -p "$T/h"; cp "$T/big.tif" "$T/h/"; sed 's/dir: slow/dir: x/' "$T/slow.yaml" > "$T/h/hint.yaml"
(cd "$T/h" && exec "$R" run hint.yaml --quiet --set "output.dir=with space" --set time.end=60h) 2>"$T/errh" & p=$!
wait_for 30 test -f "$T/h/with space/.repose-partial/series.h5"
kill -TERM $p; wait $p; rc=$?
cmd=$(sed -n 's/.*checkpoint written; `\(.*\)` continues.*/\1/p' "$T/errh" | head -n 1)
want="repose run hint.yaml --quiet --set 'output.dir=with space' --set time.end=60h --resume"
[ $rc -eq 10 ] && [ "$cmd" = "$want" ] && pass "resume hint: $cmd" || { fail "resume hint: exit $rc, <$cmd>"; cat "$T/errh"; }
if command -v h5dump >/dev/null 2>&1; then
    h5dump -a command "$T/h/with space/.repose-partial/checkpoint.h5" 2>/dev/null | grep -qF "$want" \
        && pass "the checkpoint records the resume command" || fail "the checkpoint lacks the command"
fi
(cd "$T/h" && eval "$(echo "$cmd" | sed "s|^repose|'$R'|")") 2>/dev/null \
    && grep -q '"exit_code": 0' "$T/h/with space/summary.json" \
    && pass "the printed command resumes and finishes the run" || fail "the printed resume command"

# Periodic checkpoints: checkpoint_every 0.2s; a SIGKILL after a few of them
# loses at most that much, and --resume ends where the reference ended.
"$R" run "$T/slow.yaml" --quiet --set output.dir=per --set output.checkpoint_every=0.2s & p=$!
# Killed as soon as the first periodic checkpoint is there: the whole run
# takes about a second on an idle machine (1 s between checkpoints raced
# its end), so no extra delay.
wait_for 30 test -f "$T/per/.repose-partial/checkpoint.h5"
kill -KILL $p 2>/dev/null || fail "periodic checkpoint: the run ended before the SIGKILL"
wait $p 2>/dev/null
"$R" run "$T/slow.yaml" --set output.dir=per --set output.checkpoint_every=0.2s --resume \
    2>"$T/errp"; rc=$?
d=$("$BUILD/rasterdiff" "$T/per/depth.tif" "$T/ref/depth.tif")
[ $rc -eq 0 ] && [ "$d" = "0 0" ] && grep -q "resuming at step" "$T/errp" \
    && pass "output.checkpoint_every 0.2s: SIGKILLed, resumed, depth equals the uninterrupted run's" \
    || { fail "periodic checkpoint: exit $rc, diff $d"; cat "$T/errp"; }

# Memory: a DEM that needs more than --max-memory is refused before
# anything is allocated, naming both figures.
"$R" run "$T/slow.yaml" --quiet --set output.dir=mem --max-memory 2M 2>"$T/errm"; rc=$?
[ $rc -eq 5 ] && grep -q "(300 x 200 cells) needs about 11.7 MB with method direct (195 bytes a cell, measured), more than the 2.0 MB available" "$T/errm" \
    && [ ! -e "$T/mem/summary.json" ] \
    && pass "--max-memory 2M: exit 5: $(sed 's/^[0-9TZ:-]* repose: //' "$T/errm" | head -n 1)" \
    || { fail "--max-memory: exit $rc"; cat "$T/errm"; }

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
