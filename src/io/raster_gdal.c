/* raster_gdal.c - the GDAL adapter: DEMs and source rasters in, result
 * rasters out (raster.h).
 *
 * This is the only file that includes GDAL headers, and the one place that
 * deals with row order: GDAL scanlines run north to south when the
 * geotransform's row term gt[5] is negative (the usual "north-up" file),
 * while the numerics (grid.h) count rows from the south.  Every array that
 * crosses raster.h is therefore flipped here when gt[5] < 0 and copied
 * as-is when gt[5] > 0 (a "south-up" file).  GDAL never prints: each entry
 * point pushes an error handler that keeps GDAL's last failure message for
 * our rp_error text, and pops it before returning.
 */
/* VSIStatBufL is struct stat64, which glibc declares only with this. */
#define _LARGEFILE64_SOURCE 1

#include "repose/io/raster.h"
#include "gdal_scope.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include <cpl_conv.h>
#include <cpl_error.h>
#include <cpl_string.h>
#include <cpl_vsi.h>
#include <gdal.h>
#include <gdal_utils.h>
#include <gdalwarper.h>
#include <ogr_srs_api.h>

/* Bytes per cell that reading a DEM takes: the heights as doubles and the
 * validity mask (what rp_raster_read_dem allocates); the run's own figure
 * per method is the command layer's (run_tile.c). */
#define RP_READ_BYTES_PER_CELL 9.0

/* Cell sizes and heights a DEM may have (metres).  Outside, the
 * geotransform or the values are broken: cells of 10^-300 m make areas
 * underflow to 0, and an undeclared nodata of -3.4e38 (float32's lowest,
 * common in DEMs without a nodata tag) would be a pit that swallows all
 * water, with volumes lost to rounding.  Earth's surface spans -11 km to
 * 9 km; 10^6 m leaves room for any planet and any datum offset. */
#define RP_MIN_CELL_M 1e-6
#define RP_MAX_CELL_M 1e7
#define RP_MAX_ABS_HEIGHT_M 1e6

/* WGS84 ellipsoid (NIMA TR8350.2), used when a geographic CRS does not
 * state its own ellipsoid. */
#define WGS84_A 6378137.0
#define WGS84_INV_F 298.257223563

/* ---- GDAL error capture (gdal_scope.h) ------------------------------ */

#define scope_begin gdal_scope_begin
#define scope_end gdal_scope_end
#define scope_why gdal_scope_why

/* ---- row order ------------------------------------------------------ */

static int north_up(const double *gt)
{
    return gt[5] < 0.0;
}

/* Reverse the order of the ny rows of nx elements of size `size` in a, so
 * that file order becomes grid order or back (the operation is its own
 * inverse). */
static void flip_rows(void *a, int nx, int ny, size_t size, void *tmp)
{
    size_t row = (size_t)nx * size;
    unsigned char *p = a;
    for (int r = 0; r < ny / 2; r++) {
        unsigned char *top = p + (size_t)r * row;
        unsigned char *bot = p + (size_t)(ny - 1 - r) * row;
        memcpy(tmp, top, row);
        memcpy(top, bot, row);
        memcpy(bot, tmp, row);
    }
}

/* Read band b (nx x ny) as doubles into out, in grid order. */
static int read_band_grid_order(GDALRasterBandH b, int nx, int ny, const double *gt,
                                double *out)
{
    if (GDALRasterIO(b, GF_Read, 0, 0, nx, ny, out, nx, ny, GDT_Float64, 0, 0) != CE_None)
        return -1;
    if (north_up(gt)) {
        double *tmp = malloc((size_t)nx * sizeof *tmp);
        if (!tmp)
            return -2;
        flip_rows(out, nx, ny, sizeof *out, tmp);
        free(tmp);
    }
    return 0;
}

/* Mark cells outside the band's mask (alpha band, per-dataset mask, ...)
 * in `valid`, which is in grid order.  Bands whose only mask is the nodata
 * value, or that have none, need no read: the caller tests the value. */
static int apply_mask(GDALRasterBandH b, int nx, int ny, const double *gt, uint8_t *valid)
{
    int flags = GDALGetMaskFlags(b);
    if ((flags & GMF_ALL_VALID) || flags == GMF_NODATA)
        return 0;
    GDALRasterBandH m = GDALGetMaskBand(b);
    if (!m)
        return -1;
    size_t n = (size_t)nx * (size_t)ny;
    uint8_t *mask = malloc(n);
    uint8_t *tmp = malloc((size_t)nx);
    int rc = 0;
    if (!mask || !tmp)
        rc = -2;
    else if (GDALRasterIO(m, GF_Read, 0, 0, nx, ny, mask, nx, ny, GDT_Byte, 0, 0) != CE_None)
        rc = -1;
    if (rc == 0) {
        if (north_up(gt))
            flip_rows(mask, nx, ny, 1, tmp);
        for (size_t k = 0; k < n; k++)
            if (mask[k] == 0)
                valid[k] = 0;
    }
    free(mask);
    free(tmp);
    return rc;
}

/* ---- geographic cell sizes ------------------------------------------ */

/* Cell size in metres of a cell dlon x dlat radians at latitude phi, on
 * the ellipsoid (a, 1/f): east-west along the parallel uses the prime
 * vertical radius N cos(phi), north-south the meridional radius M, with
 * N = a / W, M = a (1 - e^2) / W^3, W = sqrt(1 - e^2 sin^2 phi)
 * (e.g. Snyder 1987, "Map Projections - A Working Manual", eqs. 4-18, 4-20). */
static void ellipsoid_cell_m(double a, double inv_f, double phi, double dlon, double dlat,
                             double *dx_m, double *dy_m)
{
    double f = inv_f > 0.0 ? 1.0 / inv_f : 0.0; /* inv_f 0 means a sphere */
    double e2 = f * (2.0 - f);
    double s = sin(phi);
    double w = sqrt(1.0 - e2 * s * s);
    double n = a / w;
    double m = a * (1.0 - e2) / (w * w * w);
    *dx_m = dlon * n * cos(phi);
    *dy_m = dlat * m;
}

/* ---- reading the DEM ------------------------------------------------ */

/* "1.8 kB", "12.0 MB", "3.2 GB" (SI units). */
static void format_bytes(double b, char *buf, size_t size)
{
    static const char *unit[] = {"bytes", "kB", "MB", "GB", "TB", "PB"};
    int u = 0;
    while (b >= 1000.0 && u < 5) {
        b /= 1000.0;
        u++;
    }
    snprintf(buf, size, u == 0 ? "%.0f %s" : "%.1f %s", b, unit[u]);
}

static void georef_init(rp_georef *ref)
{
    memset(ref, 0, sizeof *ref);
}

/* Append a sentence to ref->note ("; " between sentences). */
static void add_note(rp_georef *ref, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void add_note(rp_georef *ref, const char *fmt, ...)
{
    size_t used = strlen(ref->note);
    if (used > 0 && used + 2 < sizeof ref->note) {
        memcpy(ref->note + used, "; ", 3);
        used += 2;
    }
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(ref->note + used, sizeof ref->note - used, fmt, ap);
    va_end(ap);
}

/* Metres per unit of a band's height unit (GDALGetRasterUnitType), 1 for
 * metres and for no unit (the documented assumption), 0 for a unit we do
 * not know (taken as metres, with a note).  Feet: international 0.3048 m exactly, US survey 1200/3937 m
 * (NIST Handbook 44, Appendix C). */
static double height_unit_m(const char *u)
{
    static const struct { const char *name; double m; } units[] = {
        {"", 1.0}, {"m", 1.0}, {"metre", 1.0}, {"metres", 1.0}, {"meter", 1.0},
        {"meters", 1.0}, {"ft", 0.3048}, {"foot", 0.3048}, {"feet", 0.3048},
        {"international foot", 0.3048}, {"us-ft", 1200.0 / 3937.0},
        {"us survey foot", 1200.0 / 3937.0}, {"ftus", 1200.0 / 3937.0},
        {"cm", 0.01}, {"mm", 0.001}, {"dm", 0.1},
    };
    for (size_t k = 0; k < sizeof units / sizeof *units; k++)
        if (strcasecmp(u, units[k].name) == 0)
            return units[k].m;
    return 0.0;
}

/* The DEM's geotransform, checked: north-up, finite, cells that can be
 * told apart.  A raster without one is taken as 1 m cells, first row
 * north, and said so. */
static rp_status read_geotransform(GDALDatasetH ds, const char *name, int nx, int ny,
                                   rp_georef *ref, rp_error *err)
{
    double *gt = ref->geotransform;
    if (GDALGetGeoTransform(ds, gt) != CE_None) {
        double def[6] = {0.0, 1.0, 0.0, (double)ny, 0.0, -1.0};
        memcpy(gt, def, sizeof def);
        add_note(ref, "DEM <%s> has no geotransform: assuming 1 m cells, first row north", name);
    }
    for (int k = 0; k < 6; k++)
        if (!isfinite(gt[k]))
            return rp_fail(err, RP_ERR_INPUT, "DEM <%s> has a geotransform with a non-finite term "
                           "(%g, %g, %g, %g, %g, %g)", name, gt[0], gt[1], gt[2], gt[3], gt[4],
                           gt[5]);
    if (gt[2] != 0.0 || gt[4] != 0.0)
        return rp_fail(err, RP_ERR_INPUT, "DEM <%s> has a rotated geotransform (row/column terms "
                       "%g, %g); warp it to a north-up grid first (gdalwarp)", name, gt[2], gt[4]);
    if (!(gt[1] > 0.0) || gt[5] == 0.0)
        return rp_fail(err, RP_ERR_INPUT, "DEM <%s> has an unusable geotransform (cell size %g x "
                       "%g; columns must run east)", name, gt[1], gt[5]);
    /* Cell centres must be told apart in double precision, with room to
     * spare: 2^40 cells' widths from 0 to the far edge leaves 12 bits for
     * positions inside a cell (a source's centre, a resampled raster). */
    if ((fabs(gt[0]) + nx * gt[1]) / gt[1] > 0x1p40 ||
        (fabs(gt[3]) + ny * fabs(gt[5])) / fabs(gt[5]) > 0x1p40)
        return rp_fail(err, RP_ERR_INPUT, "DEM <%s> has cells of %g x %g at coordinates up to %g, "
                       "%g: too small to tell apart in double precision; its geotransform is "
                       "broken", name, gt[1], fabs(gt[5]), fabs(gt[0]) + nx * gt[1],
                       fabs(gt[3]) + ny * fabs(gt[5]));
    ref->g.nx = nx;
    ref->g.ny = ny;
    ref->g.dx = fabs(gt[1]);
    ref->g.dy = fabs(gt[5]);
    return RP_OK;
}

/* Geographic cells in metres at the tile's central latitude. */
static rp_status geographic_cells(OGRSpatialReferenceH srs, const char *name, rp_georef *ref,
                                  rp_error *err)
{
    const double *gt = ref->geotransform;
    double rad_per_unit = OSRGetAngularUnits(srs, NULL); /* 0.01745... for degrees */
    OGRErr e1 = OGRERR_NONE, e2 = OGRERR_NONE;
    double a = OSRGetSemiMajor(srs, &e1);
    double inv_f = OSRGetInvFlattening(srs, &e2);
    int own_ellipsoid = (e1 == OGRERR_NONE && e2 == OGRERR_NONE && a > 0.0);
    if (!own_ellipsoid) {
        a = WGS84_A;
        inv_f = WGS84_INV_F;
    }
    if (!(rad_per_unit > 0.0))
        rad_per_unit = M_PI / 180.0;
    double lat_top = gt[3], lat_bot = gt[3] + ref->g.ny * gt[5];
    double lat_c = 0.5 * (lat_top + lat_bot) * rad_per_unit;
    double dx_m, dy_m;
    ellipsoid_cell_m(a, inv_f, lat_c, ref->g.dx * rad_per_unit, ref->g.dy * rad_per_unit, &dx_m,
                     &dy_m);
    if (!(dx_m > 0.0) || !(dy_m > 0.0) || !isfinite(dx_m) || !isfinite(dy_m))
        return rp_fail(err, RP_ERR_INPUT, "DEM <%s> is in geographic coordinates centred at "
                       "latitude %g, where its cells have no usable size in metres; project it "
                       "first", name, lat_c / rad_per_unit);
    /* How far the constant dx_m is off at the tile's edge parallels. */
    double lat_far = fmax(fabs(lat_top), fabs(lat_bot)) * rad_per_unit;
    if (lat_far > M_PI / 2 * (1.0 + 1e-12))
        return rp_fail(err, RP_ERR_INPUT, "DEM <%s> is in geographic coordinates and reaches "
                       "latitude %g, beyond the pole; its geotransform is broken", name,
                       lat_far / rad_per_unit);
    double off = lat_far < M_PI / 2 ? fabs(1.0 - cos(lat_far) / cos(lat_c)) : 1.0;
    ref->geographic = 1;
    add_note(ref, "DEM <%s> is in geographic coordinates: cells of %g x %g (CRS units) "
             "taken as %.3f x %.3f m at the central latitude %.6f (radii of the %s "
             "ellipsoid, a = %.1f m, 1/f = %.6f); east-west distances are off by up "
             "to %.2f%% at the edges",
             name, ref->g.dx, ref->g.dy, dx_m, dy_m, lat_c / rad_per_unit,
             own_ellipsoid ? "CRS's" : "WGS84", a, inv_f, 100.0 * off);
    ref->g.dx = dx_m;
    ref->g.dy = dy_m;
    return RP_OK;
}

/* The CRS, and cell sizes in metres (degrees at the central latitude,
 * feet by the CRS's unit), checked against 1 um .. 10^4 km. */
static rp_status read_crs(GDALDatasetH ds, const char *name, rp_georef *ref, rp_error *err)
{
    const char *wkt = GDALGetProjectionRef(ds);
    ref->crs_wkt = strdup(wkt ? wkt : "");
    if (!ref->crs_wkt)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory reading DEM <%s>", name);
    OGRSpatialReferenceH srs = GDALGetSpatialRef(ds);
    rp_status st;
    if (srs && OSRIsGeographic(srs) && (st = geographic_cells(srs, name, ref, err)))
        return st;
    if (srs && OSRIsProjected(srs)) {
        /* A projected CRS in feet (US State Plane, ...): cell sizes to
         * metres; map coordinates stay as they are. */
        const char *unit = NULL;
        double m_per_unit = OSRGetLinearUnits(srs, (char **)&unit);
        if (m_per_unit > 0.0 && fabs(m_per_unit - 1.0) > 1e-12) {
            add_note(ref, "DEM <%s> has map units of %s (%.10g m): cells of %g x %g units "
                     "taken as %.6g x %.6g m", name, unit ? unit : "?", m_per_unit, ref->g.dx,
                     ref->g.dy, ref->g.dx * m_per_unit, ref->g.dy * m_per_unit);
            ref->g.dx *= m_per_unit;
            ref->g.dy *= m_per_unit;
        }
    }
    /* 1 um to 10^4 km: anything outside is a broken geotransform, and
     * would make cell areas underflow or volumes overflow. */
    if (!(ref->g.dx >= RP_MIN_CELL_M && ref->g.dy >= RP_MIN_CELL_M &&
          ref->g.dx <= RP_MAX_CELL_M && ref->g.dy <= RP_MAX_CELL_M))
        return rp_fail(err, RP_ERR_INPUT, "DEM <%s> has cells of %g x %g m; repose takes cells "
                       "from %g m to %g m (is the geotransform broken?)", name, ref->g.dx,
                       ref->g.dy, RP_MIN_CELL_M, RP_MAX_CELL_M);
    return RP_OK;
}

/* How a band's stored numbers become heights in metres: GDAL's scale and
 * offset (value = stored x scale + offset, GDALGetRasterScale/Offset),
 * then the unit type; each said in a note.  Complex bands are refused. */
typedef struct {
    double scale, offset, to_m;
} band_transform;

static rp_status height_transform(GDALRasterBandH b, const char *name, int band,
                                  rp_georef *ref, band_transform *t, rp_error *err)
{
    GDALDataType type = GDALGetRasterDataType(b);
    if (GDALDataTypeIsComplex(type))
        return rp_fail(err, RP_ERR_INPUT, "band %d of DEM <%s> holds complex numbers (%s): "
                       "heights must be real", band, name, GDALGetDataTypeName(type));
    int has_nd = 0;
    double nd = GDALGetRasterNoDataValue(b, &has_nd);
    ref->has_nodata = has_nd != 0; /* the stored value, as the outputs write it back */
    ref->nodata = has_nd ? nd : 0.0;
    int has_s = 0, has_o = 0;
    t->scale = GDALGetRasterScale(b, &has_s);
    t->offset = GDALGetRasterOffset(b, &has_o);
    if (!has_s || !isfinite(t->scale))
        t->scale = 1.0;
    if (!has_o || !isfinite(t->offset))
        t->offset = 0.0;
    if (t->scale == 0.0)
        return rp_fail(err, RP_ERR_INPUT, "band %d of DEM <%s> has a scale of 0: every height "
                       "would be its offset", band, name);
    if (t->scale != 1.0 || t->offset != 0.0)
        add_note(ref, "DEM <%s>: band %d's scale %.10g and offset %.10g applied (value = stored "
                 "x scale + offset)", name, band, t->scale, t->offset);
    const char *zunit = GDALGetRasterUnitType(b);
    t->to_m = height_unit_m(zunit ? zunit : "");
    if (t->to_m == 0.0) {
        add_note(ref, "DEM <%s>: band %d gives its heights in <%s>, a unit repose does not "
                 "know: taken as metres", name, band, zunit);
        t->to_m = 1.0;
    } else if (t->to_m != 1.0) {
        add_note(ref, "DEM <%s>: heights in %s converted to metres (x %.10g); the output "
                 "rasters are in metres", name, zunit, t->to_m);
    }
    return RP_OK;
}

/* Nodata (declared, NaN, +-Inf, masked) to valid = 0 and NaN; the rest
 * through the band's transform into metres, within +-RP_MAX_ABS_HEIGHT_M. */
static rp_status heights_in_metres(GDALRasterBandH b, const char *name, const rp_georef *ref,
                                   const band_transform *t, double *z, uint8_t *ok, rp_error *err)
{
    int nx = ref->g.nx, ny = ref->g.ny;
    size_t n = (size_t)nx * (size_t)ny;
    int has_nd = 0;
    double nd = GDALGetRasterNoDataValue(b, &has_nd);
    /* GDAL compares a Float32 band's values with its nodata value in
     * single precision (a nodata of -9999.9 is stored as the float nearest
     * it), so do the same; other types compare exactly. */
    int single = GDALGetRasterDataType(b) == GDT_Float32;
    float ndf = (float)nd;
    for (size_t k = 0; k < n; k++) {
        double v = z[k];
        int is_nd = !isfinite(v);
        if (has_nd && !is_nd)
            is_nd = single ? (float)v == ndf : v == nd;
        if (is_nd)
            ok[k] = 0;
        if (!ok[k]) {
            z[k] = NAN; /* never read: the domain looks at valid first */
            continue;
        }
        z[k] = (v * t->scale + t->offset) * t->to_m;
        if (!(fabs(z[k]) <= RP_MAX_ABS_HEIGHT_M)) {
            /* k is in grid order: report the file's column and row */
            size_t i = k % (size_t)nx, j = k / (size_t)nx;
            size_t row = north_up(ref->geotransform) ? (size_t)ny - 1 - j : j;
            return rp_fail(err, RP_ERR_INPUT,
                           "DEM <%s> has a height of %g m at column %zu, row %zu (counted from "
                           "0 in the file), beyond +-%g m; if it marks missing data, declare it "
                           "as the band's nodata value (gdal_edit.py -a_nodata %g)", name, z[k],
                           i, row, RP_MAX_ABS_HEIGHT_M, v);
        }
    }
    return RP_OK;
}

/* Open name and check band and size: what every reader of a DEM does
 * first.  *ds is NULL after a failure. */
static rp_status open_band(const char *name, int band, size_t max_cells, gdal_scope *sc,
                           GDALDatasetH *ds, GDALRasterBandH *b, rp_error *err)
{
    *ds = GDALOpenEx(name, GDAL_OF_RASTER | GDAL_OF_READONLY | GDAL_OF_VERBOSE_ERROR, NULL,
                     NULL, NULL);
    if (!*ds)
        return rp_fail(err, RP_ERR_INPUT, "cannot open DEM <%s>: %s", name,
                       scope_why(sc, "not a raster GDAL can read"));
    int nbands = GDALGetRasterCount(*ds);
    int nx = GDALGetRasterXSize(*ds), ny = GDALGetRasterYSize(*ds);
    rp_status st = RP_OK;
    if (band < 1 || band > nbands)
        st = rp_fail(err, RP_ERR_INPUT, "DEM <%s> has %d band%s; band %d does not exist", name,
                     nbands, nbands == 1 ? "" : "s", band);
    else if (nx < 1 || ny < 1)
        st = rp_fail(err, RP_ERR_INPUT, "DEM <%s> is empty (%d x %d cells)", name, nx, ny);
    else if (!(*b = GDALGetRasterBand(*ds, band)))
        st = rp_fail(err, RP_ERR_INPUT, "cannot read band %d of DEM <%s>: %s", band, name,
                     scope_why(sc, "no such band"));
    /* a limit raised past what size_t can count in bytes (n doubles, the
     * mask, the solver's arrays) is no limit: cap it */
    size_t n = (size_t)nx * (size_t)ny;
    if (max_cells > SIZE_MAX / 1024)
        max_cells = SIZE_MAX / 1024;
    if (st == RP_OK && n > max_cells) {
        char need[32];
        format_bytes((double)n * RP_READ_BYTES_PER_CELL, need, sizeof need);
        st = rp_fail(err, RP_ERR_INPUT, "DEM <%s> has %d x %d = %zu cells, more than the limit "
                     "of %zu cells (--max-cells raises it); reading it alone would take %s",
                     name, nx, ny, n, max_cells, need);
    }
    if (st != RP_OK) {
        GDALClose(*ds);
        *ds = NULL;
    }
    return st;
}

int rp_raster_has_geotransform(const char *name)
{
    gdal_scope sc;
    scope_begin(&sc);
    GDALDatasetH ds = GDALOpenEx(name, GDAL_OF_RASTER | GDAL_OF_READONLY, NULL, NULL, NULL);
    double gt[6];
    int has = ds && GDALGetGeoTransform(ds, gt) == CE_None;
    if (ds)
        GDALClose(ds);
    scope_end();
    return has;
}

rp_status rp_raster_probe(const char *name, int band, size_t max_cells, int *nx, int *ny,
                          rp_error *err)
{
    gdal_scope sc;
    GDALDatasetH ds;
    GDALRasterBandH b;
    scope_begin(&sc);
    rp_status st = open_band(name, band, max_cells, &sc, &ds, &b, err);
    if (st == RP_OK) {
        *nx = GDALGetRasterXSize(ds);
        *ny = GDALGetRasterYSize(ds);
        GDALClose(ds);
    }
    scope_end();
    return st;
}

rp_status rp_raster_read_dem(const char *name, int band, size_t max_cells,
                             double **dem, uint8_t **valid, rp_georef *ref,
                             rp_error *err)
{
    gdal_scope sc;
    GDALDatasetH ds = NULL;
    GDALRasterBandH b = NULL;
    double *z = NULL;
    uint8_t *ok = NULL;
    band_transform t = {1.0, 0.0, 1.0};
    *dem = NULL;
    *valid = NULL;
    georef_init(ref);
    scope_begin(&sc);
    rp_status st = open_band(name, band, max_cells, &sc, &ds, &b, err);
    if (st == RP_OK)
        st = read_geotransform(ds, name, GDALGetRasterXSize(ds), GDALGetRasterYSize(ds), ref, err);
    if (st == RP_OK)
        st = read_crs(ds, name, ref, err);
    if (st == RP_OK)
        st = height_transform(b, name, band, ref, &t, err);
    size_t n = rp_ncells(&ref->g);
    if (st == RP_OK && (!(z = malloc(n * sizeof *z)) || !(ok = malloc(n))))
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory for DEM <%s> (%d x %d cells)", name,
                     ref->g.nx, ref->g.ny);
    if (st == RP_OK) {
        int rc = read_band_grid_order(b, ref->g.nx, ref->g.ny, ref->geotransform, z);
        if (rc == 0) {
            memset(ok, 1, n);
            rc = apply_mask(b, ref->g.nx, ref->g.ny, ref->geotransform, ok);
        }
        if (rc == -2)
            st = rp_fail(err, RP_ERR_INTERNAL, "out of memory reading DEM <%s>", name);
        else if (rc != 0)
            st = rp_fail(err, RP_ERR_INPUT, "cannot read band %d of DEM <%s>: %s", band, name,
                         scope_why(&sc, "read failed"));
    }
    if (st == RP_OK)
        st = heights_in_metres(b, name, ref, &t, z, ok, err);
    if (st == RP_OK) {
        *dem = z;
        *valid = ok;
        z = NULL;
        ok = NULL;
    }
    free(z);
    free(ok);
    if (ds)
        GDALClose(ds);
    scope_end();
    if (st != RP_OK)
        rp_georef_free(ref);
    return st;
}

/* ---- reading a raster onto the DEM's grid --------------------------- */

/* Do two geotransforms describe the same grid, to 1e-9 relative?  The
 * scale of each term is its own size or the cell size, whichever is larger,
 * so that an origin at 0 still compares sensibly. */
static int same_geotransform(const double *a, const double *b)
{
    double cell = fmax(fmax(fabs(a[1]), fabs(a[5])), fmax(fabs(b[1]), fabs(b[5])));
    for (int k = 0; k < 6; k++) {
        double scale = fmax(fmax(fabs(a[k]), fabs(b[k])), cell);
        if (fabs(a[k] - b[k]) > 1e-9 * scale)
            return 0;
    }
    return 1;
}

/* Warp band 1 of src onto a MEM dataset with ref's grid (bilinear).  The
 * MEM raster starts at 0, and INIT_DEST=0 keeps cells that no source cell
 * reaches (or only nodata cells reach) at 0. */
static int warp_onto(GDALDatasetH src, const char *src_wkt, const rp_georef *ref,
                     const char *dst_wkt, int nan_outside, double *out)
{
    int nx = ref->g.nx, ny = ref->g.ny;
    GDALDriverH mem = GDALGetDriverByName("MEM");
    if (!mem)
        return -1;
    GDALDatasetH dst = GDALCreate(mem, "", nx, ny, 1, GDT_Float64, NULL);
    if (!dst)
        return -1;
    int rc = 0;
    GDALWarpOptions *wo = NULL;
    double gt[6];
    memcpy(gt, ref->geotransform, sizeof gt);
    if (GDALSetGeoTransform(dst, gt) != CE_None)
        rc = -1;
    if (rc == 0 && dst_wkt[0] && GDALSetProjection(dst, dst_wkt) != CE_None)
        rc = -1;
    if (rc == 0) {
        wo = GDALCreateWarpOptions();
        if (!wo)
            rc = -1;
    }
    if (rc == 0) {
        wo->nBandCount = 1;
        wo->panSrcBands = CPLMalloc(sizeof(int));
        wo->panDstBands = CPLMalloc(sizeof(int));
        wo->panSrcBands[0] = 1;
        wo->panDstBands[0] = 1;
        /* cells no source cell reaches: 0, or NaN when the caller must
         * tell them apart (a scale and offset are applied afterwards) */
        wo->papszWarpOptions = CSLSetNameValue(wo->papszWarpOptions, "INIT_DEST",
                                               nan_outside ? "NO_DATA" : "0");
        if (nan_outside) {
            wo->padfDstNoDataReal = CPLMalloc(sizeof(double));
            wo->padfDstNoDataReal[0] = NAN;
            GDALSetRasterNoDataValue(GDALGetRasterBand(dst, 1), NAN);
        }
        if (GDALReprojectImage(src, src_wkt[0] ? src_wkt : NULL, dst,
                               dst_wkt[0] ? dst_wkt : NULL, GRA_Bilinear, 0.0, 0.0,
                               NULL, NULL, wo) != CE_None)
            rc = -1;
    }
    if (rc == 0) {
        GDALRasterBandH b = GDALGetRasterBand(dst, 1);
        if (!b || read_band_grid_order(b, nx, ny, gt, out) != 0)
            rc = -1;
    }
    if (wo)
        GDALDestroyWarpOptions(wo);
    GDALClose(dst);
    return rc;
}

/* A rain raster's stored numbers to m/s: GDAL's scale and offset, then
 * its unit type (none or m/s: as is; mm/h converted; another refused, since
 * a rate read in the wrong unit is a silent wrong answer).  Complex bands
 * are refused. */
static rp_status rate_transform(GDALRasterBandH b, const char *name, double *scale,
                                double *offset, rp_error *err)
{
    static const struct { const char *name; double f; } units[] = {
        {"", 1.0}, {"m/s", 1.0}, {"m s-1", 1.0}, {"m s^-1", 1.0}, {"m.s-1", 1.0},
        {"mm/h", 1e-3 / 3600.0}, {"mm h-1", 1e-3 / 3600.0}, {"mm/hr", 1e-3 / 3600.0},
    };
    if (!b)
        return rp_fail(err, RP_ERR_INPUT, "source raster <%s> has no band 1", name);
    GDALDataType type = GDALGetRasterDataType(b);
    if (GDALDataTypeIsComplex(type))
        return rp_fail(err, RP_ERR_INPUT, "source raster <%s> holds complex numbers (%s): "
                       "rates must be real", name, GDALGetDataTypeName(type));
    int has_s = 0, has_o = 0;
    double s = GDALGetRasterScale(b, &has_s), o = GDALGetRasterOffset(b, &has_o);
    *scale = has_s && isfinite(s) ? s : 1.0;
    *offset = has_o && isfinite(o) ? o : 0.0;
    const char *u = GDALGetRasterUnitType(b);
    for (size_t k = 0; k < sizeof units / sizeof *units; k++)
        if (strcasecmp(u ? u : "", units[k].name) == 0) {
            *scale *= units[k].f;
            *offset *= units[k].f;
            return RP_OK;
        }
    return rp_fail(err, RP_ERR_INPUT, "source raster <%s> gives its rates in <%s>; repose reads "
                   "m/s (or mm/h): convert it, or set its unit type", name, u);
}

rp_status rp_raster_read_onto(const char *name, const rp_georef *ref,
                              double **values, rp_error *err)
{
    rp_status st = RP_OK;
    gdal_scope sc;
    GDALDatasetH ds = NULL;
    double *v = NULL;
    uint8_t *ok = NULL;
    int nx = ref->g.nx, ny = ref->g.ny;
    size_t n = rp_ncells(&ref->g);

    *values = NULL;
    scope_begin(&sc);
    ds = GDALOpenEx(name, GDAL_OF_RASTER | GDAL_OF_READONLY | GDAL_OF_VERBOSE_ERROR, NULL,
                    NULL, NULL);
    if (!ds) {
        st = rp_fail(err, RP_ERR_INPUT, "cannot open source raster <%s>: %s", name,
                     scope_why(&sc, "not a raster GDAL can read"));
        goto done;
    }
    if (GDALGetRasterCount(ds) < 1) {
        st = rp_fail(err, RP_ERR_INPUT, "source raster <%s> has no band", name);
        goto done;
    }
    double sgt[6];
    int has_gt = GDALGetGeoTransform(ds, sgt) == CE_None;
    const char *swkt = GDALGetProjectionRef(ds);
    const char *dwkt = ref->crs_wkt ? ref->crs_wkt : "";
    if (!swkt)
        swkt = "";
    /* One side without a CRS: assume both share the other's. */
    if (!swkt[0])
        swkt = dwkt;
    if (!dwkt[0])
        dwkt = swkt;

    v = malloc(n * sizeof *v);
    ok = malloc(n);
    if (!v || !ok) {
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory for source raster <%s>", name);
        goto done;
    }
    memset(ok, 1, n);
    /* A raster without georeferencing but of the DEM's size is taken to
     * be on the DEM's grid, as the DEM reader takes such a file's first
     * row as north. */
    if (!has_gt && GDALGetRasterXSize(ds) == nx && GDALGetRasterYSize(ds) == ny) {
        memcpy(sgt, ref->geotransform, sizeof sgt);
        has_gt = 1;
    }
    GDALRasterBandH b = GDALGetRasterBand(ds, 1);
    double scale = 1.0, offset = 0.0;
    if ((st = rate_transform(b, name, &scale, &offset, err)))
        goto done;
    int plain = scale == 1.0 && offset == 0.0;
    int same = has_gt && GDALGetRasterXSize(ds) == nx && GDALGetRasterYSize(ds) == ny &&
               same_geotransform(sgt, ref->geotransform);
    if (same) {
        int rc = b ? read_band_grid_order(b, nx, ny, sgt, v) : -1;
        if (rc == 0)
            rc = apply_mask(b, nx, ny, sgt, ok);
        if (rc != 0) {
            st = rp_fail(err, rc == -2 ? RP_ERR_INTERNAL : RP_ERR_INPUT,
                         "cannot read source raster <%s>: %s", name,
                         scope_why(&sc, "read failed"));
            goto done;
        }
        int has_nd = 0;
        double nd = GDALGetRasterNoDataValue(b, &has_nd);
        int single = GDALGetRasterDataType(b) == GDT_Float32;
        for (size_t k = 0; k < n; k++) {
            int is_nd = !isfinite(v[k]);
            if (has_nd && !is_nd)
                is_nd = single ? (float)v[k] == (float)nd : v[k] == nd;
            v[k] = is_nd || !ok[k] ? 0.0 : v[k] * scale + offset;
        }
    } else {
        if (!has_gt) {
            st = rp_fail(err, RP_ERR_INPUT,
                         "source raster <%s> has no geotransform and is not the size of "
                         "the DEM (%d x %d), so it cannot be placed on it", name, nx, ny);
            goto done;
        }
        if (warp_onto(ds, swkt, ref, dwkt, !plain, v) != 0) {
            st = rp_fail(err, RP_ERR_INPUT,
                         "cannot resample source raster <%s> onto the DEM grid: %s", name,
                         scope_why(&sc, "warp failed"));
            goto done;
        }
        /* bilinear weights sum to 1, so value = stored x scale + offset
         * commutes with the resampling */
        for (size_t k = 0; k < n; k++)
            v[k] = isfinite(v[k]) ? v[k] * scale + offset : 0.0;
    }
    *values = v;
    v = NULL;

done:
    free(v);
    free(ok);
    if (ds)
        GDALClose(ds);
    scope_end();
    return st;
}

/* ---- writing -------------------------------------------------------- */

/* Write one band from grid order, row by row into file order.  With
 * flush, each row of blocks leaves GDAL's block cache once written (the
 * cache would otherwise hold the whole band until the file is closed: 4
 * bytes a cell beside the run's arrays); not for a band of several that
 * share their blocks (pixel interleaving), whose blocks would be written
 * before the other bands are in them. */
static CPLErr write_band(GDALRasterBandH b, rp_band_type type, const void *data, int nx,
                         int ny, int flip, int flush)
{
    size_t esize = type == RP_BAND_FLOAT32 ? sizeof(float) : sizeof(int32_t);
    GDALDataType gtype = type == RP_BAND_FLOAT32 ? GDT_Float32 : GDT_Int32;
    const unsigned char *p = data;
    int bx = 0, by = 0;
    GDALGetBlockSize(b, &bx, &by);
    if (by < 1)
        flush = 0;
    for (int j = 0; j < ny; j++) {
        int r = flip ? ny - 1 - j : j;
        void *row = (void *)(p + (size_t)j * (size_t)nx * esize);
        if (GDALRasterIO(b, GF_Write, 0, r, nx, 1, row, nx, 1, gtype, 0, 0) != CE_None)
            return CE_Failure;
        int next = flip ? r - 1 : r + 1;
        if (flush && (j == ny - 1 || next / by != r / by) && GDALFlushRasterCache(b) != CE_None)
            return CE_Failure;
    }
    return CE_None;
}

/* Remove a partial output and the sidecars its driver knows of; when the
 * driver cannot open its own half-written file, unlink the path.  Only a
 * regular file is removed: a failed write to /dev/full must not delete
 * the device. */
static void remove_partial(GDALDriverH drv, const char *path)
{
    VSIStatBufL sb;
    if (VSIStatL(path, &sb) != 0 || !VSI_ISREG(sb.st_mode))
        return;
    if (GDALDeleteDataset(drv, path) != CE_None)
        VSIUnlink(path);
}

static int driver_has(GDALDriverH drv, const char *cap)
{
    const char *v = GDALGetMetadataItem(drv, cap, NULL);
    return v && CPLTestBool(v);
}

/* Fill an open dataset: georeferencing, metadata, bands.  Returns the
 * first failing step's description, or NULL. */
static const char *fill_dataset(GDALDatasetH ds, const rp_georef *ref, rp_band_type type,
                                int nbands, const void *const *bands,
                                const char *const *band_names, const rp_meta_item *meta,
                                size_t n_meta, double float_nodata, int use_float_nodata)
{
    double gt[6];
    memcpy(gt, ref->geotransform, sizeof gt);
    if (GDALSetGeoTransform(ds, gt) != CE_None)
        return "setting the geotransform";
    if (ref->crs_wkt && ref->crs_wkt[0] && GDALSetProjection(ds, ref->crs_wkt) != CE_None)
        return "setting the CRS";
    if (n_meta > 0) {
        /* One GDALSetMetadata with the whole list, not an item at a time:
         * GDAL 3.6's netCDF driver writes each item yet reports failure
         * from SetMetadataItem. */
        char **md = CSLDuplicate(GDALGetMetadata(ds, NULL));
        for (size_t m = 0; m < n_meta; m++)
            md = CSLSetNameValue(md, meta[m].key, meta[m].value);
        CPLErr e = GDALSetMetadata(ds, md, NULL);
        CSLDestroy(md);
        if (e != CE_None)
            return "setting metadata";
    }
    for (int k = 0; k < nbands; k++) {
        GDALRasterBandH b = GDALGetRasterBand(ds, k + 1);
        if (!b)
            return "getting a band";
        if (band_names && band_names[k])
            GDALSetDescription(b, band_names[k]);
        /* Int bands (lake labels, 0 = no lake) take an integer nodata
         * (-1) like float bands take theirs. */
        if (use_float_nodata && GDALSetRasterNoDataValue(b, float_nodata) != CE_None)
            return "setting the nodata value";
        if (write_band(b, type, bands[k], ref->g.nx, ref->g.ny, north_up(gt), nbands == 1) !=
            CE_None)
            return "writing pixels";
    }
    return NULL;
}

/* Internal overviews of an open GTiff, as gdaladdo makes them (raster.h). */
static CPLErr build_overviews(GDALDatasetH ds, int nx, int ny, const char *resampling)
{
    int levels[32], n = 0;
    for (int f = 2; n < 32 && (nx > ny ? nx : ny) / (f / 2) > 256; f *= 2)
        levels[n++] = f;
    if (n == 0)
        return CE_None;
    return GDALBuildOverviews(ds, resampling, n, levels, 0, NULL, NULL, NULL);
}

rp_status rp_raster_write(const char *path, const char *driver,
                          const rp_georef *ref, rp_band_type type, int nbands,
                          const void *const *bands, const char *const *band_names,
                          const rp_meta_item *meta, size_t n_meta,
                          double float_nodata, int use_float_nodata,
                          rp_error *err)
{
    return rp_raster_write_ov(path, driver, ref, type, nbands, bands, band_names, meta, n_meta,
                              float_nodata, use_float_nodata, NULL, err);
}

rp_status rp_raster_write_ov(const char *path, const char *driver,
                             const rp_georef *ref, rp_band_type type, int nbands,
                             const void *const *bands, const char *const *band_names,
                             const rp_meta_item *meta, size_t n_meta,
                             double float_nodata, int use_float_nodata, const char *overviews,
                             rp_error *err)
{
    rp_status st = RP_OK;
    gdal_scope sc;
    GDALDatasetH ds = NULL, mem = NULL, out = NULL;
    char **opts = NULL;
    int created = 0; /* path now holds (part of) our file */
    const char *step = NULL;
    int nx = ref->g.nx, ny = ref->g.ny;
    GDALDataType gtype = type == RP_BAND_FLOAT32 ? GDT_Float32 : GDT_Int32;

    scope_begin(&sc);
    GDALDriverH drv = GDALGetDriverByName(driver);
    if (!drv) {
        st = rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: GDAL has no driver <%s>", path,
                     driver);
        goto done;
    }
    int can_create = driver_has(drv, GDAL_DCAP_CREATE);
    int can_copy = driver_has(drv, GDAL_DCAP_CREATECOPY);
    if (!can_create && !can_copy) {
        st = rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: GDAL driver <%s> cannot write "
                     "rasters", path, driver);
        goto done;
    }
    if (nbands < 1 || nx < 1 || ny < 1) {
        st = rp_fail(err, RP_ERR_INTERNAL, "cannot write <%s>: %d bands of %d x %d cells",
                     path, nbands, nx, ny);
        goto done;
    }
    if (strcmp(driver, "COG") == 0) { /* tiled always; overviews by the driver */
        opts = CSLSetNameValue(opts, "COMPRESS", "DEFLATE");
        opts = CSLSetNameValue(opts, "BIGTIFF", "IF_SAFER");
    } else if (strcmp(driver, "GTiff") == 0) {
        opts = CSLSetNameValue(opts, "COMPRESS", "DEFLATE");
        /* Deflate at level 1, not GDAL's 6: on `mkbench lake 1200` (one
         * step, a snapshot, four rasters) libdeflate took 3.85 G of the
         * run's 16.8 G instructions at 6, 2.19 G at 1, for rasters of the
         * same size (27.19 MB against 27.21 MB).  A predictor on the float
         * bands made them smaller for more instructions in libtiff
         * (PREDICTOR=3: 19 % smaller, 0.8 G more; PREDICTOR=2: 10 %,
         * 0.09 G): not taken, the files stay as they were (callgrind). */
        opts = CSLSetNameValue(opts, "ZLEVEL", "1");
        /* Compression can push a file past 4 GB where the raw size did
         * not; IF_SAFER switches to BigTIFF early enough. */
        opts = CSLSetNameValue(opts, "BIGTIFF", "IF_SAFER");
        if (nx >= 256 && ny >= 256)
            opts = CSLSetNameValue(opts, "TILED", "YES");
    }
    if (strcmp(driver, "COG") == 0) {
        opts = CSLSetNameValue(opts, "OVERVIEWS", overviews ? "AUTO" : "NONE");
        if (overviews)
            opts = CSLSetNameValue(opts, "OVERVIEW_RESAMPLING", overviews);
    }

    if (can_create) {
        ds = GDALCreate(drv, path, nx, ny, nbands, gtype, opts);
        if (!ds) {
            st = rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s", path,
                         scope_why(&sc, "create failed"));
            goto done;
        }
        created = 1;
        step = fill_dataset(ds, ref, type, nbands, bands, band_names, meta, n_meta,
                            float_nodata, use_float_nodata);
        if (!step && overviews && strcmp(driver, "GTiff") == 0 &&
            build_overviews(ds, nx, ny, overviews) != CE_None)
            step = "building overviews";
    } else {
        GDALDriverH memdrv = GDALGetDriverByName("MEM");
        mem = memdrv ? GDALCreate(memdrv, "", nx, ny, nbands, gtype, NULL) : NULL;
        if (!mem) {
            st = rp_fail(err, RP_ERR_INTERNAL, "cannot write <%s>: no memory dataset: %s",
                         path, scope_why(&sc, "MEM driver failed"));
            goto done;
        }
        step = fill_dataset(mem, ref, type, nbands, bands, band_names, meta, n_meta,
                            float_nodata, use_float_nodata);
        if (!step) {
            out = GDALCreateCopy(drv, path, mem, FALSE, opts, NULL, NULL);
            created = 1; /* CreateCopy may leave a partial file behind */
            if (!out)
                step = "writing the file";
        }
    }
    if (step || sc.failed) {
        st = rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s%s%s", path,
                     step ? step : "", step ? ": " : "", scope_why(&sc, "the driver gave no reason"));
        goto done;
    }
    /* Flush and close here, not in the cleanup, so that a late write
     * error (full disk) is caught.  GDALClose returns nothing in GDAL
     * 3.6; its failures arrive through the error handler. */
    GDALDatasetH fin = ds ? ds : out;
    GDALFlushCache(fin);
    GDALClose(fin);
    ds = out = NULL;
    if (sc.failed) {
        st = rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s", path,
                     scope_why(&sc, "closing failed"));
        goto done;
    }

done:
    if (ds)
        GDALClose(ds);
    if (out)
        GDALClose(out);
    if (mem)
        GDALClose(mem);
    if (st != RP_OK && created)
        remove_partial(drv, path);
    CSLDestroy(opts);
    scope_end();
    return st;
}

/* ---- drivers ---------------------------------------------------------- */

static GDALDriverH find_driver(const char *name)
{
    if (!name)
        return NULL;
    if (GDALGetDriverCount() == 0)
        GDALAllRegister();
    return GDALGetDriverByName(name);
}

/* Is `type` among the driver's DMD_CREATIONDATATYPES (a blank-separated
 * list)?  A driver that does not say is given the benefit of the doubt:
 * the trial write tells. */
static int takes_type(GDALDriverH drv, const char *type)
{
    const char *list = GDALGetMetadataItem(drv, GDAL_DMD_CREATIONDATATYPES, NULL);
    if (!list)
        return 1;
    char **items = CSLTokenizeString2(list, " ", 0);
    int found = CSLFindString(items, type) >= 0;
    CSLDestroy(items);
    return found;
}

int rp_raster_format_check(const char *name, char *why, size_t n)
{
    GDALDriverH drv = find_driver(name);
    if (!drv || !driver_has(drv, GDAL_DCAP_RASTER)) {
        snprintf(why, n, "GDAL has no raster driver <%s>", name ? name : "");
        return -1;
    }
    if (!driver_has(drv, GDAL_DCAP_CREATE) && !driver_has(drv, GDAL_DCAP_CREATECOPY)) {
        snprintf(why, n, "GDAL's driver <%s> cannot write files", name);
        return -1;
    }
    for (int k = 0; k < 2; k++) {
        const char *type = k ? "Int32" : "Float32";
        if (!takes_type(drv, type)) {
            snprintf(why, n, "GDAL's driver <%s> cannot write %s bands (it takes: %s), and repose "
                     "writes Float32 depths and Int32 lake labels", name, type,
                     GDALGetMetadataItem(drv, GDAL_DMD_CREATIONDATATYPES, NULL));
            return -1;
        }
    }
    return 0;
}

int rp_raster_driver_ok(const char *name)
{
    char why[512];
    return rp_raster_format_check(name, why, sizeof why) == 0;
}

const char *rp_raster_format_ext(const char *name)
{
    static char first[32];
    GDALDriverH drv = find_driver(name);
    const char *e = drv ? GDALGetMetadataItem(drv, GDAL_DMD_EXTENSION, NULL) : NULL;
    if (e && e[0])
        return e;
    /* COG names only DMD_EXTENSIONS ("tif tiff"): the first of them */
    const char *list = drv ? GDALGetMetadataItem(drv, GDAL_DMD_EXTENSIONS, NULL) : NULL;
    if (!list)
        return "";
    size_t n = strcspn(list, " ");
    snprintf(first, sizeof first, "%.*s", (int)(n < sizeof first ? n : sizeof first - 1), list);
    return first;
}

/* Read back a trial file: do the first band's values equal `want`? */
static int trial_reads_back(const char *path, rp_band_type type, const void *want, int nx, int ny,
                            int flip)
{
    GDALDatasetH ds = GDALOpenEx(path, GDAL_OF_RASTER | GDAL_OF_READONLY, NULL, NULL, NULL);
    if (!ds)
        return 0;
    int same = GDALGetRasterXSize(ds) == nx && GDALGetRasterYSize(ds) == ny;
    double got[6], exp[6];
    GDALRasterBandH b = same ? GDALGetRasterBand(ds, 1) : NULL;
    same = b && GDALRasterIO(b, GF_Read, 0, 0, nx, ny, got, nx, ny, GDT_Float64, 0, 0) == CE_None;
    for (int k = 0; same && k < nx * ny; k++) {
        exp[k] = type == RP_BAND_FLOAT32 ? ((const float *)want)[k] : ((const int32_t *)want)[k];
        /* written in file order: north first when the grid is north-up */
        int r = k / nx, c = k % nx;
        double g = got[(flip ? ny - 1 - r : r) * nx + c];
        same = g == exp[k];
    }
    GDALClose(ds);
    return same;
}

int rp_raster_format_trial(const char *name, const char *dir, const rp_georef *ref, char *why,
                           size_t n)
{
    rp_georef t = *ref;
    t.g.nx = 3;
    t.g.ny = 2;
    t.has_nodata = 0;
    const float fv[6] = {1.5f, -2.25f, 3.125f, 0.0f, 1e-3f, 1234.5f};
    const int32_t iv[6] = {0, 1, 2, 70000, 5, 3};
    const void *fb[3] = {fv, fv, fv}, *ib[1] = {iv};
    char path[4400];
    const char *ext = rp_raster_format_ext(name);
    GDALDriverH drv = find_driver(name);
    for (int k = 0; k < 2; k++) {
        rp_error e;
        rp_band_type type = k ? RP_BAND_INT32 : RP_BAND_FLOAT32;
        snprintf(path, sizeof path, "%s/format-trial-%d%s%s", dir, k, ext[0] ? "." : "", ext);
        int bands = k ? 1 : (strcmp(name, "AAIGrid") ? 3 : 1);
        rp_status st = rp_raster_write(path, name, &t, type, bands, k ? ib : fb, NULL, NULL, 0,
                                       0.0, 0, &e);
        VSIStatBufL sb;
        int exists = st == RP_OK && VSIStatL(path, &sb) == 0;
        gdal_scope sc;
        scope_begin(&sc);
        int ok = exists && trial_reads_back(path, type, k ? (const void *)iv : (const void *)fv,
                                            3, 2, north_up(t.geotransform));
        if (exists && drv)
            remove_partial(drv, path);
        scope_end();
        if (st != RP_OK) {
            snprintf(why, n, "a trial write with GDAL's driver <%s> failed: %s", name, e.msg);
            return -1;
        }
        if (!ok) {
            snprintf(why, n, "GDAL's driver <%s> %s", name,
                     exists ? (k ? "does not read back the Int32 lake labels written with it"
                                 : "does not read back the Float32 values written with it")
                            : "writes no file");
            return -1;
        }
    }
    return 0;
}
