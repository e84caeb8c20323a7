#!/bin/sh
# test_symlinks.sh - a root cron job writing into a folder that others can
# write must never be made to touch a file outside it (issue 13, items 1
# and 2).  For every name repose writes or removes in an output folder
# (the lock, the staging folder, each output, summary.json, the
# checkpoint and series, the batch tables and a batch's tile folders), a
# symbolic link to a victim outside is planted before a run (`repose run`,
# a batch, `repose fill`); each case must end in a correct run or a clear
# error (exit 6), and the victims (a file and a folder with a file in it)
# must stay byte for byte as they were.  Also: a rerun with another format
# removes the earlier run's rasters, and only those; summary.json lists
# every file with its size and SHA-256, which sha256sum confirms.
# POSIX sh; BUILD holds repose and mkdem.  Exit 0 pass, 1 fail, 77 skip.
. "$(dirname "$0")/../lib.sh"
R="$ROOT/$BUILD/repose"
case $BUILD in /*) R="$BUILD/repose" ;; esac
[ -x "$R" ] && [ -x "$MK" ] || skip_all "build $R and $MK first"
need sha256sum
scratch links

mkdir -p "$T/victims/dir"
printf 'victim file\n' > "$T/victims/file.txt"
printf 'keep me\n' > "$T/victims/dir/keep.txt"
victims() { (cd "$T/victims" && find . -print | sort && find . -type f -exec sha256sum {} + | sort) | cksum; }
before=$(victims)
intact() { [ "$(victims)" = "$before" ] || fail "$1: a victim outside the output folder changed"; }

"$MK" bowl "$T/bowl.tif" 12 >/dev/null || exit 1
cat > "$T/job.yaml" <<EOF
dem: bowl.tif
sources:
  - {shape: uniform, rate_mm_per_h: 10}
time: {end: 2h, step: 1h}
output: {dir: out}
EOF

# plant NAME TARGET: a fresh output folder with one link in it
plant() { rm -rf "$T/out"; mkdir -p "$T/out"; ln -s "$2" "$T/out/$1"; }
# run_case NAME WANT: run the job; WANT is 0 (a correct run) or 6
run_case() {
    "$R" run "$T/job.yaml" --quiet 2>"$T/err"; rc=$?
    intact "$1"
    if [ "$2" -eq 0 ]; then
        [ $rc -eq 0 ] && grep -q '"exit_code": 0' "$T/out/summary.json" && [ ! -L "$T/out/$1" ] \
            && pass "link at $1: a correct run, the link replaced, the victim intact" \
            || { fail "link at $1: exit $rc"; cat "$T/err"; }
    else
        [ $rc -eq 6 ] && pass "link at $1: exit 6, victim intact: $(sed 's/^[0-9TZ:-]* repose: //' "$T/err" | head -n 1)" \
            || { fail "link at $1: exit $rc, expected 6"; cat "$T/err"; }
    fi
}

# the two plants of the issue
plant .repose-partial "$T/victims/dir"
run_case .repose-partial 6
plant .repose.lock "$T/victims/file.txt"
run_case .repose.lock 6
# every output and summary.json: the rename replaces the link (the
# checkpoint and its series copy live only inside the staging folder: the
# case after this one)
for name in depth.tif surface.tif flux.tif lakes.tif series.h5 summary.json; do
    plant "$name" "$T/victims/file.txt"
    run_case "$name" 0
done
# a staging folder of ours (0700) with links inside, as a killed run of
# another user of the same uid could leave it: removed, never followed
rm -rf "$T/out"; mkdir -p "$T/out/.repose-partial"; chmod 700 "$T/out/.repose-partial"
for name in checkpoint.h5 series.checkpoint.h5 series.h5 depth.tif summary.json; do
    ln -s "$T/victims/file.txt" "$T/out/.repose-partial/$name"
done
ln -s "$T/victims/dir" "$T/out/.repose-partial/sub"
"$R" run "$T/job.yaml" --quiet --resume 2>"$T/err"; rc=$?
intact "links inside the staging folder, --resume"
[ $rc -eq 0 ] && pass "links inside the staging folder (--resume): a run from the start, victims intact" \
    || { fail "links inside the staging folder: exit $rc"; cat "$T/err"; }
# a folder where an output goes: refused before anything moves
rm -rf "$T/out"; "$R" run "$T/job.yaml" --quiet || fail "plain run"
old=$(cksum < "$T/out/depth.tif")
rm -f "$T/out/lakes.tif" && mkdir "$T/out/lakes.tif"
"$R" run "$T/job.yaml" --quiet --set time.end=3h 2>"$T/err"; rc=$?
[ $rc -eq 6 ] && grep -q "nothing was moved" "$T/err" && [ "$(cksum < "$T/out/depth.tif")" = "$old" ] \
    && pass "a folder at an output name: exit 6 before any output moved" \
    || { fail "a folder at lakes.tif: exit $rc"; cat "$T/err"; }

# summary.json lists every file with its size and SHA-256
rm -rf "$T/out"; "$R" run "$T/job.yaml" --quiet || fail "plain run"
n=0
for f in "$T"/out/*; do
    name=$(basename "$f"); [ "$name" = summary.json ] && continue
    sum=$(sha256sum < "$f" | cut -d' ' -f1); size=$(wc -c < "$f" | tr -d ' ')
    tr -d '\n ' < "$T/out/summary.json" | grep -q "{\"name\":\"$name\",\"bytes\":$size,\"sha256\":\"$sum\"}" \
        || fail "summary.json does not list $name with size $size and its SHA-256"
    n=$((n + 1))
done
listed=$(tr -d '\n ' < "$T/out/summary.json" | grep -o '"sha256":"[0-9a-f]\{64\}"' | wc -l)
[ $n -ge 5 ] && [ "$listed" -eq $n ] \
    && pass "summary.json lists the $n files of the folder with size and SHA-256 (sha256sum agrees)" \
    || fail "the folder holds $n files, summary.json lists $listed"

# a rerun in another format removes the earlier rasters it can prove it
# wrote; a file the user put there, or edited since, stays
printf 'mine\n' > "$T/out/notes.txt"
printf 'edited\n' >> "$T/out/flux.tif"
"$R" run "$T/job.yaml" --quiet --set output.format=AAIGrid || fail "AAIGrid rerun"
[ ! -e "$T/out/depth.tif" ] && [ ! -e "$T/out/lakes.tif" ] && [ -f "$T/out/depth.asc" ] \
    && [ -f "$T/out/notes.txt" ] && [ -f "$T/out/flux.tif" ] \
    && pass "rerun as AAIGrid: the earlier .tif set removed, the user's file and an edited one kept" \
    || { fail "rerun in another format"; ls "$T/out"; }

# a batch: links at its tables, its lock, and a tile folder
mkdir -p "$T/tiles"
for k in 1 2; do "$MK" bowl "$T/tiles/t$k.tif" 10 >/dev/null || exit 1; done
cat > "$T/batch.yaml" <<EOF
dem: tiles/*.tif
sources:
  - {shape: uniform, rate_mm_per_h: 10}
time: {end: 2h, step: 1h}
output: {dir: bout}
EOF
mkdir -p "$T/bout"
ln -s "$T/victims/file.txt" "$T/bout/batch.csv"
ln -s "$T/victims/file.txt" "$T/bout/batch.json"
ln -s "$T/victims/dir" "$T/bout/t2"
"$R" run "$T/batch.yaml" --quiet 2>"$T/err"; rc=$?
intact "batch"
[ $rc -eq 11 ] && [ ! -L "$T/bout/batch.csv" ] && grep -q '^"t1",.*,ok,0,' "$T/bout/batch.csv" \
    && grep -q '^"t2",.*,failed,6,.*symbolic link' "$T/bout/batch.csv" \
    && pass "batch: links at its tables replaced, a linked tile folder refused (failed,6), victims intact" \
    || { fail "batch with planted links: exit $rc"; cat "$T/err" "$T/bout/batch.csv"; }
rm -f "$T/bout/.repose.lock"; ln -s "$T/victims/file.txt" "$T/bout/.repose.lock"
"$R" run "$T/batch.yaml" --quiet 2>"$T/err"; rc=$?
intact "batch lock"
[ $rc -eq 6 ] && pass "batch: a link at its lock: exit 6, victim intact" || { fail "batch lock link: exit $rc"; cat "$T/err"; }

# repose fill: the same folder rules
for name in .repose-partial .repose.lock surface.tif summary.json; do
    rm -rf "$T/fout"; mkdir -p "$T/fout"
    case $name in .repose-partial) ln -s "$T/victims/dir" "$T/fout/$name"; want=6 ;;
                  .repose.lock) ln -s "$T/victims/file.txt" "$T/fout/$name"; want=6 ;;
                  *) ln -s "$T/victims/file.txt" "$T/fout/$name"; want=0 ;; esac
    "$R" fill "$T/bowl.tif" "$T/fout" >/dev/null 2>"$T/err"; rc=$?
    intact "fill, link at $name"
    [ $rc -eq $want ] && pass "fill, link at $name: exit $rc, victims intact" \
        || { fail "fill, link at $name: exit $rc, expected $want"; cat "$T/err"; }
done

finish
