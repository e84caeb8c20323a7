/* series.h - the HDF5 time series (series.h5), readable as NetCDF-4.
 *
 * series_h5.c is the only file that includes hdf5.h.  Layout (all
 * variables carry `units` and `long_name`):
 *   dimensions (HDF5 dimension scales, so ncdump and xarray see them):
 *     time  (unlimited) seconds since the start, one per snapshot
 *     y, x  cell-centre map coordinates (y north first, as on the map)
 *     step  (unlimited) end time of every step, seconds
 *   depth, flux_x, flux_y   (time, y, x) float32, chunked per time slice,
 *                           deflate-compressed
 *   volume_in, volume_stored, volume_out, mass_error, lake_area,
 *   lake_count, iterations, residual, wall_seconds   (step)
 *   global attributes: crs_wkt, geotransform, job (the resolved job as
 *   YAML), repose_version, method.
 * Fields cross this interface in grid order (grid.h); the writer stores
 * them north-up to match y.
 */
#ifndef REPOSE_SERIES_H
#define REPOSE_SERIES_H

#include "repose/core/georef.h"
#include "repose/core/status.h"

typedef struct rp_series rp_series;

typedef struct {
    double t_s;            /* end time of the step */
    double volume_in;      /* cumulative m^3 */
    double volume_stored;  /* m^3 on the domain at t_s */
    double volume_out;     /* cumulative m^3 through open edges and outlets */
    double mass_error;     /* (in - stored - out) / max(in, tiny), signed */
    double lake_area;      /* m^2 */
    int lake_count;
    int iterations;        /* outer iterations of the step (0 for direct) */
    double residual;       /* final criterion of the step (0 for direct) */
    double wall_seconds;   /* of the step */
} rp_step_record;

rp_status rp_series_create(rp_series **s, const char *path, const rp_georef *ref,
                           const char *job_yaml, const char *method,
                           const char *version, rp_error *err);
rp_status rp_series_append_step(rp_series *s, const rp_step_record *rec, rp_error *err);
/* One snapshot at time t_s; arrays of nx*ny floats in grid order. */
rp_status rp_series_append_fields(rp_series *s, double t_s, const float *depth,
                                  const float *flux_x, const float *flux_y,
                                  rp_error *err);
/* Reopen a series written by an interrupted run to append after its
 * first n_step step records and n_time snapshots (`run --resume`). */
rp_status rp_series_reopen(rp_series **s, const char *path, const rp_georef *ref,
                           long n_step, long n_time, rp_error *err);
/* Flush and close; frees s even on failure. */
rp_status rp_series_close(rp_series *s, rp_error *err);

#endif
