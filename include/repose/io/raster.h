/* raster.h - the GDAL adapter: DEMs in, result rasters out.
 *
 * raster_gdal.c is the only file that includes gdal.h.  It is also the one
 * place that deals with north-up row order and the sign of the
 * geotransform: every array crossing this interface is in the numerics'
 * order of grid.h (row j = 0 is the SOUTHERN row), and the adapter flips
 * rows when the file stores north first (geotransform[5] < 0).
 */
#ifndef REPOSE_RASTER_H
#define REPOSE_RASTER_H

#include <stddef.h>
#include <stdint.h>

#include "repose/core/georef.h"
#include "repose/core/grid.h"
#include "repose/core/status.h"


/* Default limit on cells read (--max-cells raises it): 2^28 cells, at
 * about 120 bytes of solver state per cell some 32 GB, more than the
 * machines this runs on have. */
#define RP_DEFAULT_MAX_CELLS ((size_t)1 << 28)

/* Read band `band` (1-based) of GDAL dataset `name`.  *dem gets nx*ny
 * heights in grid order, *valid 1 for data and 0 for nodata (the band's
 * nodata value, NaN, +-Inf and cells outside the mask).  Refuses, before
 * allocating, a raster of more than max_cells cells (the message names
 * the memory it would need and the limit), a rotated or broken
 * geotransform (non-finite terms, cells outside 1 um .. 10^4 km once in
 * metres, cells too small for their coordinates' precision), and heights
 * beyond +-10^6 m (an undeclared nodata value).  Cell sizes come out in
 * metres: degrees converted at the tile's central latitude, feet by the
 * CRS's unit; heights in feet or cm (the band's unit type) are converted
 * to metres; each conversion is said in ref->note.
 * Errors are RP_ERR_INPUT with a message naming <name>. */
rp_status rp_raster_read_dem(const char *name, int band, size_t max_cells,
                             double **dem, uint8_t **valid, rp_georef *ref,
                             rp_error *err);

/* Read band 1 of `name` resampled (bilinear for a different grid, none
 * when the grids coincide) onto the grid of ref; nodata becomes 0.
 * *values gets nx*ny values in grid order. */
rp_status rp_raster_read_onto(const char *name, const rp_georef *ref,
                              double **values, rp_error *err);

typedef enum { RP_BAND_FLOAT32 = 0, RP_BAND_INT32 = 1 } rp_band_type;

typedef struct {
    const char *key, *value;
} rp_meta_item;

/* Write a raster of nbands bands with the size, geotransform, CRS and
 * nodata of ref, to exactly `path`, with GDAL driver `driver` (drivers
 * without Create go through a MEM dataset and CreateCopy).  bands[b]
 * points to nx*ny float (FLOAT32) or int32_t (INT32) values in grid order;
 * band_names (may be NULL) set each band's description; meta items go in
 * the dataset's default metadata domain.  float_nodata is set as the
 * nodata value of every band when use_float_nodata, float and int bands
 * alike (lakes.tif: -1, as 0 means "no lake"; it may be NaN for floats).
 * The file is fully written and closed before this returns RP_OK; on
 * failure it returns RP_ERR_OUTPUT naming <path>. */
rp_status rp_raster_write(const char *path, const char *driver,
                          const rp_georef *ref, rp_band_type type, int nbands,
                          const void *const *bands, const char *const *band_names,
                          const rp_meta_item *meta, size_t n_meta,
                          double float_nodata, int use_float_nodata,
                          rp_error *err);

/* rp_raster_write with overviews, as gdaladdo makes them: for GTiff
 * internal overviews at 2, 4, 8, ... down to a level whose longer side is
 * at most 256 pixels (none for a raster that small), resampled with
 * `overviews` ("AVERAGE" for measured fields, "NEAREST" for labels); for
 * COG the driver's own (OVERVIEWS=AUTO with that resampling).  Other
 * drivers, and overviews == NULL, get none. */
rp_status rp_raster_write_ov(const char *path, const char *driver,
                             const rp_georef *ref, rp_band_type type, int nbands,
                             const void *const *bands, const char *const *band_names,
                             const rp_meta_item *meta, size_t n_meta,
                             double nodata, int use_nodata, const char *overviews,
                             rp_error *err);

/* Does GDAL know driver `name`, and can it write? */
int rp_raster_driver_ok(const char *name);

#endif
