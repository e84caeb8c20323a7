/* georef.h - where the grid lies on the Earth: its geotransform, CRS and
 * nodata value as read from the DEM, and the map coordinates of its cells.
 *
 * A neutral header: the raster adapter (GDAL) fills it, the series adapter
 * (HDF5), the sources and the reports read it, and none of them needs the
 * others.  georef.c is the one place that turns the geotransform's sign
 * convention into the numerics' row order (grid.h: row j = 0 is the
 * SOUTHERN row); raster_gdal.c flips the scanlines of arrays to match.
 */
#ifndef REPOSE_CORE_GEOREF_H
#define REPOSE_CORE_GEOREF_H

#include "repose/core/grid.h"

typedef struct {
    rp_grid g;               /* dx, dy in metres (converted when geographic) */
    double geotransform[6];  /* as stored in the file */
    char *crs_wkt;           /* malloc'ed, "" when the file has none */
    int has_nodata;
    double nodata;           /* the band's nodata value, when has_nodata */
    int geographic;          /* CRS in degrees: dx, dy converted to metres
                                at the tile's central latitude */
    char note[1024];         /* what the reader decided that a user should
                                be told (the degree or feet conversion, a
                                missing geotransform), or "" */
} rp_georef;

/* Does the file store its northern row first (geotransform[5] < 0)? */
int rp_georef_north_up(const rp_georef *ref);

/* Map coordinates of cell centres: x of column i, y of row j (grid order). */
double rp_georef_x(const rp_georef *ref, int i);
double rp_georef_y(const rp_georef *ref, int j);
/* Cell (i, j) holding map point (x, y); returns 0 when outside the grid. */
int rp_georef_cell(const rp_georef *ref, double x, double y, int *i, int *j);
/* Metres per map unit along x and y (1 for a metric CRS; the local scale
 * for degrees; the unit's length for feet), from the cell sizes. */
double rp_georef_mx(const rp_georef *ref);
double rp_georef_my(const rp_georef *ref);

/* Free crs_wkt (ref may be NULL; the rest is plain data). */
void rp_georef_free(rp_georef *ref);

#endif
