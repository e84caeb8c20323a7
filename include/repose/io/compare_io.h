/* compare_io.h - the two sides of a comparison, read from what users hand
 * over (repose outputs, landlab's ESRI ASCII and netCDF files, GIS
 * rasters) onto one grid, measured with compare.h, and reported as JSON.
 *
 * Used by `repose compare` (cmd_compare.c) and by `repose run` for
 * output.compare_with: the run fills an rp_compare_input from its own
 * arrays (rp_compare_input_from_arrays) and reads the reference with
 * rp_compare_input_read.
 *
 * What each input holds (its kind) is told by the caller or guessed from
 * its name before anything is opened (rp_compare_guess_kind):
 *   depth         water depth in metres (repose depth.tif, landlab
 *                 depression__depth, *_depth.tif)
 *   mask          lake mask or lake labels: > 0 is lake (repose lakes.tif,
 *                 landlab *_lake.tif)
 *   surface       a filled surface; the DEM given with --dem is subtracted
 *                 (repose surface.tif, richdem/landlab *filled*.tif)
 *   flood-status  landlab's flood_status_code: 3 (flooded) is lake
 *   lake-id       landlab's *_lakeid.tif: the outlet node id, -1 = none
 * landlab netCDF (write_netcdf) carries no geotransform that GDAL sees and
 * its rows run south to north; the reader takes both from the file's x
 * and y node arrays.  A file name "f.nc" reads depression__depth (or
 * flood_status_code), plus drainage_area and surface_water__discharge when
 * present; NETCDF:"f.nc":var reads that variable.  A folder reads the
 * repose output in it (depth.tif or depth.asc).
 */
#ifndef REPOSE_COMPARE_IO_H
#define REPOSE_COMPARE_IO_H

#include <stddef.h>
#include <stdint.h>

#include "repose/solve/compare.h"
#include "repose/io/raster.h"
#include "repose/core/status.h"

typedef enum {
    RP_KIND_AUTO = 0,
    RP_KIND_DEPTH,
    RP_KIND_MASK,
    RP_KIND_SURFACE,
    RP_KIND_FLOOD_STATUS,
    RP_KIND_LAKE_ID
} rp_compare_kind;

const char *rp_compare_kind_name(rp_compare_kind k);
/* "depth", "mask", ... -> kind; RP_KIND_AUTO when unknown. */
rp_compare_kind rp_compare_kind_parse(const char *s);
/* The kind a path names, from its name only (no I/O); have_dem: a DEM was
 * given, which makes an unrecognised raster a surface. */
rp_compare_kind rp_compare_guess_kind(const char *path, int have_dem);

/* One side, on its own grid until aligned. */
typedef struct {
    char *path;             /* as given */
    char *read_as;          /* the GDAL dataset name read */
    rp_compare_kind kind;
    rp_georef ref;
    double *values;         /* depths, or 0/1 lake indicators for mask-like
                               kinds after reading (grid order); NaN = nodata */
    double *area;           /* drainage area, m^2, or NULL */
    double *discharge;      /* surface water discharge, m^3/s, or NULL */
    char note[1024];        /* how it was read, for the report */
    int georeferenced;      /* the file has a geotransform (or landlab node arrays) */
} rp_compare_input;

/* How the candidate is put on the reference grid (the `align` argument). */
enum {
    RP_COMPARE_SAME = 0,    /* the grids must coincide */
    RP_COMPARE_ALIGN = 1,   /* resample the candidate (nearest neighbour) over the overlap */
    RP_COMPARE_BY_PIXEL = 2 /* the same shape: pair cells by row and column, whatever the
                               georeferencing (references without one) */
};

/* Read path as `kind` (not AUTO).  For a surface, dem (a GDAL name) is
 * read and subtracted; it must be on the input's grid (or, with align,
 * is resampled onto it).  Errors are RP_ERR_INPUT naming the file. */
rp_status rp_compare_input_read(const char *path, rp_compare_kind kind, const char *dem,
                                int align, size_t max_cells, rp_compare_input *in,
                                rp_error *err);
/* An input from arrays in memory (copied): depth values, NaN or
 * valid[k] = 0 for nodata. */
rp_status rp_compare_input_from_arrays(const char *label, const rp_georef *ref,
                                       const double *depth, const uint8_t *valid,
                                       rp_compare_input *in, rp_error *err);
void rp_compare_input_free(rp_compare_input *in);

/* Do two grids coincide (same size and cell size, origins within half a
 * cell, same CRS when both have one)?  Returns 1 if so; otherwise 0 with
 * `why` saying exactly how they differ.  `note` (may be NULL) gets what
 * was tolerated (a sub-cell offset, a missing CRS), or "". */
int rp_compare_same_grid(const rp_georef *a, const rp_georef *b, char *why, size_t why_n,
                         char *note, size_t note_n);

/* Resample `in` onto the grid of `onto` by nearest neighbour; cells of
 * `onto` outside `in` become nodata.  *outside gets their count.  Fails
 * (RP_ERR_INPUT) when both have a CRS and they differ: this resamples, it
 * does not reproject. */
rp_status rp_compare_align(rp_compare_input *in, const rp_georef *onto, size_t *outside,
                           rp_error *err);

typedef struct {
    rp_compare_opts opts;
    rp_compare_result lakes;
    int has_area, has_discharge;
    rp_field_error area, discharge;
    int aligned;                 /* the candidate was resampled */
    size_t outside;              /* reference cells outside the candidate */
    char grid_note[2048];        /* tolerated differences, or "" */
    int nx, ny;
    double dx_m, dy_m;
} rp_compare_report;

/* Check the grids (or put cand onto ref as `align` says, RP_COMPARE_*),
 * then measure.  A mismatch without align, rasters that do not overlap,
 * shapes that differ with --by-pixel, and no cell with data in both are
 * RP_ERR_INPUT with the reason spelled out.  Free with
 * rp_compare_report_free. */
rp_status rp_compare_inputs(rp_compare_input *ref, rp_compare_input *cand, int align,
                            const rp_compare_opts *o, rp_compare_report *r, rp_error *err);
void rp_compare_report_free(rp_compare_report *r);

/* The report as a JSON object text (malloc'ed; NULL when out of memory),
 * with the two inputs described; at most max_list missed and spurious
 * lakes are listed, largest first. */
char *rp_compare_report_json(const rp_compare_report *r, const rp_compare_input *ref,
                             const rp_compare_input *cand, int max_list);

#endif
