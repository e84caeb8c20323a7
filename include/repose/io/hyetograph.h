/* hyetograph.h - a storm's intensity over time, read from a CSV file with
 * a header line naming the columns `time` and `rate` (other columns are
 * ignored), one point a row:
 *     time,rate
 *     0,0
 *     1h,20
 *     3h,5
 *     6h,0
 * Times are durations from the run's start, written as in a job file
 * (3600, 90s, 10min, 1.5h, 2d); rates are plain numbers in the unit of the
 * job key that names the file (mm/h for rate_mm_per_h).  The file is read
 * with GDAL's CSV driver (hyetograph_csv.c), not by hand. */
#ifndef REPOSE_IO_HYETOGRAPH_H
#define REPOSE_IO_HYETOGRAPH_H

#include <stddef.h>

#include "repose/core/status.h"

/* Read `path`: *t_s gets the times (s) and *v the rates divided by
 * divisor (3.6e6 turns mm/h into m/s), *n the number of rows, >= 1.
 * Times must be >= 0 and strictly increasing and rates finite and >= 0.
 * RP_ERR_INPUT with a message "FILE:LINE: ..." naming the row and column
 * that is wrong (or that the file cannot be opened, or lacks a column);
 * the arrays are malloc'ed, NULL on failure. */
rp_status rp_hyetograph_read_csv(const char *path, double divisor, double **t_s, double **v,
                                 size_t *n, rp_error *err);

#endif
