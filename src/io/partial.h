/* partial.h - finishing a written output, or removing it half-written
 * (private to src/io/).
 *
 * A writer that fails part way must not leave a file that looks complete
 * (a summary.json would mark the run finished). Only a regular file is
 * removed, and the name is not followed: a device such as /dev/full, or a
 * link put there by someone else, stays as it is. */
#ifndef REPOSE_IO_PARTIAL_H
#define REPOSE_IO_PARTIAL_H

#include <stdio.h>

#include "repose/core/status.h"

void io_remove_partial(const char *path);

/* Flushes, syncs and closes f, written at path; ok = 0 says the writer
 * already failed (errno tells why). On any failure the file is removed
 * and RP_ERR_OUTPUT returned naming path. fsync's EINVAL (a pipe, a
 * terminal: nothing to synchronise) is not a failure. */
rp_status io_finish_file(FILE *f, const char *path, int ok, rp_error *err);

#endif
