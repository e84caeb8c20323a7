/* series.h - the HDF5 time series (series.h5), a netCDF-4 file that
 * follows the CF-1.8 conventions, so that xarray, QGIS, GDAL, rasterio and
 * ncdump read it without a hint.
 *
 * series_h5.c is the only file that includes hdf5.h.  Layout:
 *   dimensions (HDF5 dimension scales, so netCDF readers see them):
 *     time  (unlimited) a CF time coordinate, one per snapshot:
 *           units "seconds since <time.start>" (UTC), calendar standard
 *     y, x  cell-centre map coordinates (y north first, as on the map),
 *           with bounds y_bnds, x_bnds (y, nv), (x, nv)
 *     step  (unlimited) end time of every step, a CF time coordinate too
 *     nv    2, the bounds' dimension (a dimension without a variable)
 *   crs     the grid mapping: grid_mapping_name and the projection's CF
 *           parameters where CF names them (crs.h), crs_wkt, spatial_ref
 *           (GDAL's), epsg_code when there is one
 *   depth, flux_x, flux_y   (time, y, x) float32, chunked per time slice,
 *           deflate-compressed; _FillValue (also the cells never written)
 *           on nodata cells, never 0; units, long_name, grid_mapping; depth
 *           of water has standard_name flood_water_thickness (CF names
 *           neither a pile's thickness nor a flux per unit width).  flux_x
 *           and flux_y are absent in a series made without flux.
 *   volume_in, volume_stored, volume_out, volume_lost, mass_error,
 *   lake_area, lake_count, iterations, residual, wall_seconds   (step)
 *   global attributes: Conventions = CF-1.8, title, source, crs_wkt,
 *   geotransform, job (the resolved job as YAML), repose_version, method.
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
    double volume_lost;    /* cumulative m^3 taken by losses (infiltration, ...) */
    double mass_error;     /* (in - stored - out - lost) / in, signed (0 when in is 0) */
    double lake_area;      /* m^2 */
    int lake_count;
    int iterations;        /* outer iterations of the step (0 for direct) */
    double residual;       /* final criterion of the step (0 for direct) */
    double wall_seconds;   /* of the step */
} rp_step_record;

typedef struct {
    const rp_georef *ref;      /* the grid and its CRS */
    const char *job_yaml;      /* provenance: the resolved job (may be NULL) */
    const char *method, *version, *commit; /* may be NULL */
    const char *start_utc;     /* "YYYY-MM-DDTHH:MM:SSZ", the origin of time and
                                  step; NULL: 1970-01-01T00:00:00Z */
    int with_flux;             /* 0: no flux_x, flux_y (output.flux: false) */
    int water;                 /* 1: depth is water (its CF standard_name) */
    float fill;                /* _FillValue of the fields: the DEM's nodata,
                                  or NaN (run_outputs.c decides) */
} rp_series_opts;

/* The per-step variables, in file (and rp_step_record) order. */
#define RP_SERIES_N_STEP_VARS 10
const char *rp_series_step_var(int k, const char **units);

rp_status rp_series_create(rp_series **s, const char *path, const rp_series_opts *o,
                           rp_error *err);
rp_status rp_series_append_step(rp_series *s, const rp_step_record *rec, rp_error *err);
/* One snapshot at time t_s; arrays of nx*ny floats in grid order, nodata
 * cells holding the fill value; flux_x, flux_y are ignored (may be NULL)
 * in a series without flux. */
rp_status rp_series_append_fields(rp_series *s, double t_s, const float *depth,
                                  const float *flux_x, const float *flux_y,
                                  rp_error *err);
/* Reopen a series written by an interrupted run to append after its
 * first n_step step records and n_time snapshots (`run --resume`). */
rp_status rp_series_reopen(rp_series **s, const char *path, const rp_georef *ref,
                           int with_flux, long n_step, long n_time, rp_error *err);
/* Flush and close; frees s even on failure. */
rp_status rp_series_close(rp_series *s, rp_error *err);

/* The per-step records of a closed series, read back (for steps.csv and
 * timeseries.png): n rows, t_s[r] the step's end time, v[k][r] variable k
 * of rp_series_step_var order (integers as doubles). */
typedef struct {
    size_t n;
    double *t_s;
    double *v[RP_SERIES_N_STEP_VARS];
} rp_step_table;

rp_status rp_series_read_steps(const char *path, rp_step_table *t, rp_error *err);
void rp_step_table_free(rp_step_table *t);

#endif
