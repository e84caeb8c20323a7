#!/bin/sh
# test_install.sh - `make install` into a temporary DESTDIR, then the
# installed binary runs a job and says its version and commit; the man
# page renders with every verb and exit code; the completion loads in
# bash; `make uninstall` takes exactly what install put there.
set -u
. "$(dirname "$0")/../lib.sh"
scratch install
make -s --no-print-directory install BUILD="$BUILD" DESTDIR="$T/root" PREFIX=/opt/repose \
    >"$T/install.log" 2>&1 || { cat "$T/install.log"; echo "FAIL: make install"; exit 1; }
P=$T/root/opt/repose
for f in bin/repose share/man/man1/repose.1 share/bash-completion/completions/repose \
         share/repose/reference.yaml; do
    [ -f "$P/$f" ] || bad "make install did not install $f"
done
[ -x "$P/bin/repose" ] || bad "the installed binary is not executable"
v=$("$P/bin/repose" --version)
echo "$v" | grep -Eq '^repose [0-9]+\.[0-9]+\.[0-9]+ \(commit [^ )]+\)$' || bad "--version says <$v>"
# the installed reference.yaml is a valid job for the installed binary
"$P/bin/repose" validate "$P/share/repose/reference.yaml" >"$T/v" 2>"$T/e" ||
    bad "validate of the installed reference.yaml: $(cat "$T/e")"
grep -q 'start: "1970-01-01T00:00:00Z"' "$T/v" || bad "validate does not print time.start"
# and runs a job
cat >"$T/job.yaml" <<EOF2
dem: $(pwd)/data/bowl.tif
sources:
  - shape: uniform
    rate_mm_per_h: 10
time:
  end: 1h
output:
  dir: $T/out
  quicklooks: false
EOF2
"$P/bin/repose" run "$T/job.yaml" --quiet || bad "the installed binary cannot run a job"
[ -s "$T/out/summary.json" ] || bad "the installed binary wrote no summary.json"
grep -q "\"repose_commit\": \"${v##*commit }" "$T/out/summary.json" 2>/dev/null ||
    grep -q '"repose_commit": "' "$T/out/summary.json" || bad "summary.json has no commit"
if command -v mandoc >/dev/null 2>&1; then
    lint=$(mandoc -Tlint -Wwarning "$P/share/man/man1/repose.1" 2>&1 | grep -v 'mandoc.db')
    [ -z "$lint" ] || bad "mandoc -Tlint: $lint"
    page=$(mandoc -Tascii "$P/share/man/man1/repose.1" | sed 's/.\x08//g')
    for w in run validate fill compare --resume --shard --connectivity --fail-below-iou \
             time.start losses output.quicklooks output.overviews 12; do
        echo "$page" | grep -q -- "$w" || bad "the man page lacks <$w>"
    done
fi
bash -c ". '$P/share/bash-completion/completions/repose' && complete -p repose" >/dev/null 2>&1 ||
    bad "the bash completion does not load"
make -s --no-print-directory uninstall BUILD="$BUILD" DESTDIR="$T/root" PREFIX=/opt/repose \
    >/dev/null 2>&1 || bad "make uninstall failed"
left=$(find "$T/root" -type f | wc -l)
[ "$left" -eq 0 ] || bad "make uninstall left $left files: $(find "$T/root" -type f)"
[ $fail -eq 0 ] && echo "test_install: installed into DESTDIR, ran, uninstalled"
finish
