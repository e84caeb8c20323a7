/* outdir.h - an output folder that never shows a half-written run.
 *
 * Every output is written into a staging folder inside the output folder
 * (".repose-partial-<pid>"), and moved into place only when all of it is
 * complete and closed: an old summary.json is removed first, then every
 * staged file is renamed into place, summary.json last, so that
 * summary.json marks a finished run.  A failed run discards its staging
 * folder and leaves the previous outputs as they were; an interrupted one
 * keeps it (with its checkpoint) for `run --resume`.
 *
 * One run at a time per folder: rp_outdir_open takes an exclusive flock(2)
 * on ".repose.lock" in the folder, which holds the owner's pid and start
 * time for the message a second run gets (RP_ERR_LOCKED).  The kernel
 * drops the lock when its process dies, so a stale lock file of a killed
 * run is simply taken over.  Holding the lock is what makes the fixed
 * staging name ".repose-partial" safe. */
#ifndef REPOSE_OUTDIR_H
#define REPOSE_OUTDIR_H

#include <stddef.h>

#include "repose/core/status.h"

typedef struct {
    char dir[4096];
    char stage[4160];
    int active;       /* the staging folder exists */
    int lock_fd;      /* >= 0 while the lock is held */
} rp_outdir;

/* Create dir (and its parents), take its lock, and make the staging
 * folder: fresh, or (keep = 1, for --resume) as the interrupted run left
 * it. */
rp_status rp_outdir_open(rp_outdir *o, const char *dir, int keep, rp_error *err);
/* Release the lock (the staging folder stays if not committed or discarded). */
void rp_outdir_close(rp_outdir *o);
/* The staged path of output `name` (into buf, which it returns). */
const char *rp_outdir_path(const rp_outdir *o, const char *name, char *buf, size_t n);
/* Move everything staged into place, summary.json last. */
rp_status rp_outdir_commit(rp_outdir *o, rp_error *err);
/* Remove the staging folder and what is in it (after a failure). */
void rp_outdir_discard(rp_outdir *o);

/* The usual file extension of a GDAL driver's files ("tif" for GTiff). */
const char *rp_format_ext(const char *driver);

#endif
