/* partial.h - removing a half-written output (private to src/io/).
 *
 * A writer that fails part way must not leave a file that looks complete
 * (a summary.json would mark the run finished). Only a regular file is
 * removed, and the name is not followed: a device such as /dev/full, or a
 * link put there by someone else, stays as it is. */
#ifndef REPOSE_IO_PARTIAL_H
#define REPOSE_IO_PARTIAL_H

void io_remove_partial(const char *path);

#endif
