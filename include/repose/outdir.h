/* outdir.h - an output folder that never shows a half-written run.
 *
 * Every output is written into a staging folder inside the output folder
 * (".repose-partial-<pid>"), and moved into place only when all of it is
 * complete and closed: an old summary.json is removed first, then every
 * staged file is renamed into place, summary.json last, so that
 * summary.json marks a finished run.  A failed run discards its staging
 * folder and leaves the previous outputs as they were. */
#ifndef REPOSE_OUTDIR_H
#define REPOSE_OUTDIR_H

#include <stddef.h>

#include "repose/status.h"

typedef struct {
    char dir[4096];
    char stage[4160];
    int active;       /* the staging folder exists */
} rp_outdir;

/* Create dir (and its parents) and a fresh staging folder in it. */
rp_status rp_outdir_open(rp_outdir *o, const char *dir, rp_error *err);
/* The staged path of output `name` (into buf, which it returns). */
const char *rp_outdir_path(const rp_outdir *o, const char *name, char *buf, size_t n);
/* Move everything staged into place, summary.json last. */
rp_status rp_outdir_commit(rp_outdir *o, rp_error *err);
/* Remove the staging folder and what is in it (after a failure). */
void rp_outdir_discard(rp_outdir *o);

/* The usual file extension of a GDAL driver's files ("tif" for GTiff). */
const char *rp_format_ext(const char *driver);

#endif
