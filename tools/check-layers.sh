#!/bin/sh
# check-layers.sh - the house's layering, checked (make check-layers).
#
# The source tree is five layers, lower never including higher:
#   core (0)   grid, domain, stencils, sparse matrices, queues, status, inner solvers
#   solve (1)  the step methods and reference algorithms (numerics only)
#   job (2)    the job model and its YAML reader, printer and overrides
#   io (3)     adapters to the outside: GDAL, HDF5, JSON, output folders, checkpoints
#   cli (4)    the verbs, the run recipe, main
# A file in src/L/ or include/repose/L/ may include "repose/M/..." only when
# M is not above L, and a private header "x.h" only from its own folder.
# Outside libraries stay in their adapter layer: libyaml in job; GDAL, HDF5,
# json-c and cairo in io.  Also: no function in src/ longer than MAX_FUNC lines
# (a function is a line "{" at column 0 to the next "}" at column 0, the
# house's brace style).
# Prints each violation as FILE:LINE: what; exits 1 when there is one.
MAX_FUNC=${MAX_FUNC:-120}
cd "$(dirname "$0")/.." || exit 2
rank() {
    case $1 in
    core) echo 0 ;; solve) echo 1 ;; job) echo 2 ;; io) echo 3 ;; cli) echo 4 ;; *) echo 9 ;;
    esac
}
bad=0
for f in $(find src include/repose -name '*.[ch]' | sort); do
    case $f in
    src/*) layer=$(echo "$f" | cut -d/ -f2) ;;
    include/repose/*) layer=$(echo "$f" | cut -d/ -f3) ;;
    esac
    r=$(rank "$layer")
    if [ "$r" = 9 ]; then
        echo "$f:1: not in a layer folder (core, solve, job, io, cli)"
        bad=1
        continue
    fi
    out=$(awk -v f="$f" -v layer="$layer" -v r="$r" -v dir="$(dirname "$f")" '
        function rank(l) {
            return l == "core" ? 0 : l == "solve" ? 1 : l == "job" ? 2 : l == "io" ? 3 : l == "cli" ? 4 : 9
        }
        /^[ \t]*#[ \t]*include/ {
            line = $0
            if (match(line, /"[^"]*"/)) {
                h = substr(line, RSTART + 1, RLENGTH - 2)
                if (h ~ /^repose\//) {
                    split(h, p, "/")
                    if (rank(p[2]) > r)
                        printf "%s:%d: %s layer includes <%s> of the higher %s layer\n", f, NR, layer, h, p[2]
                } else if (dir !~ /^src\// || system("test -f \"" dir "/" h "\"") != 0) {
                    printf "%s:%d: private header \"%s\" is not in the same folder\n", f, NR, h
                }
            } else if (match(line, /<[^>]*>/)) {
                h = substr(line, RSTART + 1, RLENGTH - 2)
                lib = ""
                if (h ~ /^(gdal|cpl_|ogr_|ogr\/)/) lib = "io"
                else if (h ~ /^(hdf5|H5)/) lib = "io"
                else if (h ~ /^json-c\// || h == "json.h") lib = "io"
                else if (h ~ /^cairo/ || h ~ /^fontconfig\//) lib = "io"
                else if (h == "yaml.h") lib = "job"
                else if (h == "cmocka.h") lib = "tests"
                if (lib != "" && lib != layer)
                    printf "%s:%d: <%s> belongs to the %s layer, not %s\n", f, NR, h, lib, layer
            }
        }
        /^\{/ { start = NR }
        /^\}/ && start {
            if (NR - start - 1 > max && f ~ /\.c$/)
                printf "%s:%d: function of %d lines (more than %d)\n", f, start, NR - start - 1, max
            start = 0
        }
    ' max="$MAX_FUNC" "$f")
    if [ -n "$out" ]; then
        echo "$out"
        bad=1
    fi
done
[ $bad -eq 0 ] && echo "check-layers: ok (includes follow core < solve < job < io < cli; no function over $MAX_FUNC lines)"
exit $bad
