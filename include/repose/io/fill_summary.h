/* fill_summary.h - summary.json of the `fill` verb: the options, the
 * grid, the domain, the totals, the list of depressions (or deposits) and
 * the files, written through the one JSON writer (json_out.h).  The
 * depression list is written by a function of its own (fill_summary.c),
 * so that it can become a streamed table without touching the rest. */
#ifndef REPOSE_IO_FILL_SUMMARY_H
#define REPOSE_IO_FILL_SUMMARY_H

#include <stddef.h>

#include "repose/core/georef.h"
#include "repose/core/grid.h"
#include "repose/core/status.h"
#include "repose/solve/fill.h"

typedef struct {
    const char *version;         /* REPOSE_VERSION */
    const char *command;         /* the command line, shell-quoted */
    const char *dem;             /* as given */
    int band;
    const rp_georef *ref;
    const rp_domain *d;
    size_t n_nodata;
    int water;                   /* 1: water; 0: sand */
    double repose_angle_deg, gamma;
    int open_edge, nodata_outlet, connectivity;
    double threshold_m;
    const char *format;          /* GDAL driver */
    const char *method;          /* one line: the algorithm and its variant */
    const char *variant;         /* water: "original", "improved", "zhou" */
    const rp_lake *lakes;        /* lakes[l-1] is label l */
    int n_lakes;
    double area_m2, volume_m3, max_depth_m;
    size_t n_undrained;
    double fill_s, compute_s, wall_s;
    const char *ext;             /* the rasters' file extension */
    const char *const *warnings;
    int n_warnings;
} rp_fill_summary;

/* Write the summary to exactly `path` (flushed, fsync'ed; no file on
 * failure).  RP_ERR_OUTPUT naming path, RP_ERR_INTERNAL out of memory. */
rp_status rp_fill_summary_write(const char *path, const rp_fill_summary *s, rp_error *err);

#endif
