/* compare_io.c - reading the two sides of a comparison onto one grid,
 * checking that the grids coincide (or resampling one onto the other),
 * and the JSON report (compare_io.h).
 *
 * Rasters come through the GDAL adapter (raster.h), already in grid order.
 * The one special case is landlab's netCDF (landlab.io.netcdf.write_netcdf):
 * it has no geotransform, only 2-D x and y node arrays, and its rows
 * (dimension nj) run south to north.  GDAL's netCDF driver presents the
 * rows as stored with a placeholder geotransform of unit cells, and
 * whether that placeholder leads the adapter to flip the rows is GDAL's
 * business, so the reader asks the data: the y node array, read the same
 * way, must grow with the grid row; where it does not, every array of the
 * file is flipped back.  The geotransform is then rebuilt from the node
 * centres (landlab's node (0, 0) is the centre of the south-west cell, so
 * the grid's corner lies half a cell beyond it).
 */
#include "repose/io/compare_io.h"
#include "repose/io/json_out.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>


const char *rp_compare_kind_name(rp_compare_kind k)
{
    switch (k) {
    case RP_KIND_DEPTH: return "depth";
    case RP_KIND_MASK: return "mask";
    case RP_KIND_SURFACE: return "surface";
    case RP_KIND_FLOOD_STATUS: return "flood-status";
    case RP_KIND_LAKE_ID: return "lake-id";
    case RP_KIND_AUTO: break;
    }
    return "auto";
}

rp_compare_kind rp_compare_kind_parse(const char *s)
{
    static const rp_compare_kind all[] = {RP_KIND_DEPTH, RP_KIND_MASK, RP_KIND_SURFACE,
                                          RP_KIND_FLOOD_STATUS, RP_KIND_LAKE_ID};
    for (size_t q = 0; q < sizeof all / sizeof *all; q++)
        if (!strcmp(s, rp_compare_kind_name(all[q])))
            return all[q];
    return RP_KIND_AUTO;
}

static int is_dir(const char *p)
{
    struct stat sb;
    return stat(p, &sb) == 0 && S_ISDIR(sb.st_mode);
}

/* NETCDF:"file":var -> file and var (malloc'ed); 0 when not of that form. */
static int split_netcdf_name(const char *name, char **file, char **var)
{
    if (strncasecmp(name, "NETCDF:", 7) != 0)
        return 0;
    const char *p = name + 7;
    const char *colon = strrchr(p, ':');
    if (!colon || colon == p)
        return 0;
    size_t n = (size_t)(colon - p);
    if (n >= 2 && p[0] == '"' && p[n - 1] == '"') {
        p++;
        n -= 2;
    }
    *file = strndup(p, n);
    *var = strdup(colon + 1);
    if (!*file || !*var) {
        free(*file);
        free(*var);
        return -1;
    }
    return 1;
}

static int ends_with(const char *s, const char *suf)
{
    size_t a = strlen(s), b = strlen(suf);
    return a >= b && strcasecmp(s + a - b, suf) == 0;
}

rp_compare_kind rp_compare_guess_kind(const char *path, int have_dem)
{
    if (is_dir(path))
        return RP_KIND_DEPTH;
    char lower[1024];
    const char *base = strrchr(path, '/');
    base = base ? base + 1 : path;
    /* NETCDF:"dir/f.nc":var has its variable after the last colon. */
    if (strncasecmp(path, "NETCDF:", 7) == 0) {
        const char *c = strrchr(path, ':');
        base = c ? c + 1 : base;
    }
    size_t n = strlen(base);
    if (n >= sizeof lower)
        n = sizeof lower - 1;
    for (size_t k = 0; k < n; k++)
        lower[k] = (char)tolower((unsigned char)base[k]);
    lower[n] = 0;
    if (ends_with(lower, ".nc"))
        return RP_KIND_DEPTH;
    if (strstr(lower, "lakeid") || strstr(lower, "lake_id"))
        return RP_KIND_LAKE_ID;
    if (strstr(lower, "flood_status"))
        return RP_KIND_FLOOD_STATUS;
    if (strstr(lower, "depth"))
        return RP_KIND_DEPTH;
    if (strstr(lower, "lake") || strstr(lower, "mask"))
        return RP_KIND_MASK;
    if (strstr(lower, "filled") || strstr(lower, "surface") || strstr(lower, "elevation"))
        return RP_KIND_SURFACE;
    return have_dem ? RP_KIND_SURFACE : RP_KIND_DEPTH;
}

void rp_compare_input_free(rp_compare_input *in)
{
    free(in->path);
    free(in->read_as);
    free(in->values);
    free(in->area);
    free(in->discharge);
    rp_georef_free(&in->ref);
    memset(in, 0, sizeof *in);
}

static void flip_rows(double *a, int nx, int ny)
{
    for (int j = 0; j < ny / 2; j++) {
        double *p = a + (size_t)j * nx, *q = a + (size_t)(ny - 1 - j) * nx;
        for (int i = 0; i < nx; i++) {
            double t = p[i];
            p[i] = q[i];
            q[i] = t;
        }
    }
}

/* Read one band as values with NaN on nodata. */
static rp_status read_values(const char *name, size_t max_cells, double **v, rp_georef *ref,
                             rp_error *err)
{
    uint8_t *valid = NULL;
    rp_status st = rp_raster_read_dem(name, 1, max_cells, v, &valid, ref, err);
    if (st != RP_OK) {
        /* The adapter speaks of a DEM; here it is any raster. */
        char *p = err ? strstr(err->msg, "DEM <") : NULL;
        if (p) {
            char rest[RP_ERROR_MSG_MAX];
            snprintf(rest, sizeof rest, "raster%s", p + 3);
            snprintf(p, sizeof err->msg - (size_t)(p - err->msg), "%s", rest);
        }
        return st;
    }
    free(valid); /* the adapter already put NaN on every invalid cell */
    return RP_OK;
}

static char *nc_name(const char *file, const char *var)
{
    size_t n = strlen(file) + strlen(var) + 16;
    char *s = malloc(n);
    if (s)
        snprintf(s, n, "NETCDF:\"%s\":%s", file, var);
    return s;
}

/* landlab netCDF: rows and georeference from the x and y node arrays.
 * *flip gets whether the arrays read must be flipped back. */
static rp_status netcdf_georef(const char *file, size_t max_cells, rp_georef *ref, int *flip,
                               char *note, size_t note_n, rp_error *err)
{
    *flip = 0;
    char *nx_name = nc_name(file, "x"), *ny_name = nc_name(file, "y");
    double *x = NULL, *y = NULL;
    rp_georef gx, gy;
    memset(&gx, 0, sizeof gx);
    memset(&gy, 0, sizeof gy);
    rp_status st = RP_OK;
    if (!nx_name || !ny_name) {
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory");
        goto done;
    }
    rp_error e2;
    if (read_values(nx_name, max_cells, &x, &gx, &e2) != RP_OK ||
        read_values(ny_name, max_cells, &y, &gy, &e2) != RP_OK) {
        snprintf(note, note_n, "netCDF <%s> has no x and y node arrays: its rows are taken "
                 "as GDAL gives them, with no georeference", file);
        goto done;
    }
    int nx = ref->g.nx, ny = ref->g.ny;
    if (gx.g.nx != nx || gx.g.ny != ny || gy.g.nx != nx || gy.g.ny != ny) {
        st = rp_fail(err, RP_ERR_INPUT, "netCDF <%s>: x and y arrays are %d x %d, the variable "
                     "%d x %d", file, gx.g.nx, gx.g.ny, nx, ny);
        goto done;
    }
    double x0 = x[0], y0 = y[0], ytop = y[(size_t)(ny - 1) * nx];
    if (ny > 1 && ytop < y0) {
        *flip = 1;
        double t = y0;
        y0 = ytop;
        ytop = t;
    }
    double dx = nx > 1 ? x[1] - x[0] : 1.0;
    double dy = ny > 1 ? (ytop - y0) / (ny - 1) : dx;
    if (!(dx > 0.0) || !(dy > 0.0) || !isfinite(x0) || !isfinite(y0)) {
        st = rp_fail(err, RP_ERR_INPUT, "netCDF <%s>: x and y node arrays give no usable "
                     "grid (spacing %g x %g)", file, dx, dy);
        goto done;
    }
    double gt[6] = {x0 - 0.5 * dx, dx, 0.0, ytop + 0.5 * dy, 0.0, -dy};
    memcpy(ref->geotransform, gt, sizeof gt);
    ref->g.dx = dx;
    ref->g.dy = dy;
    snprintf(note, note_n, "landlab netCDF: rows %s, grid from the x and y node arrays "
             "(south-west node at %g, %g; cells %g x %g)",
             *flip ? "run south to north in the file" : "as GDAL gives them", x0, y0, dx, dy);
done:
    free(nx_name);
    free(ny_name);
    free(x);
    free(y);
    rp_georef_free(&gx);
    rp_georef_free(&gy);
    return st;
}

/* Optional netCDF field, flipped like the main variable; NULL if absent. */
static double *netcdf_field(const char *file, const char *var, const rp_georef *ref, int flip,
                            size_t max_cells)
{
    char *name = nc_name(file, var);
    double *v = NULL;
    rp_georef g;
    memset(&g, 0, sizeof g);
    rp_error e;
    if (name && read_values(name, max_cells, &v, &g, &e) == RP_OK) {
        if (g.g.nx != ref->g.nx || g.g.ny != ref->g.ny) {
            free(v);
            v = NULL;
        } else if (flip) {
            flip_rows(v, g.g.nx, g.g.ny);
        }
    }
    rp_georef_free(&g);
    free(name);
    return v;
}

static rp_status georef_copy(rp_georef *dst, const rp_georef *src, rp_error *err)
{
    *dst = *src;
    dst->crs_wkt = strdup(src->crs_wkt ? src->crs_wkt : "");
    if (!dst->crs_wkt)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory");
    return RP_OK;
}

/* Nearest-neighbour values of src (on sref) at the cell centres of onto;
 * NaN outside.  Returns a malloc'ed array or NULL. */
static double *resample(const double *src, const rp_georef *sref, const rp_georef *onto,
                        size_t *outside)
{
    size_t n = rp_ncells(&onto->g);
    double *v = malloc(n * sizeof *v);
    if (!v)
        return NULL;
    size_t out = 0;
    for (int j = 0; j < onto->g.ny; j++)
        for (int i = 0; i < onto->g.nx; i++) {
            int a, b;
            size_t k = rp_idx(&onto->g, i, j);
            if (rp_georef_cell(sref, rp_georef_x(onto, i), rp_georef_y(onto, j), &a, &b)) {
                v[k] = src[rp_idx(&sref->g, a, b)];
            } else {
                v[k] = NAN;
                out++;
            }
        }
    if (outside)
        *outside = out;
    return v;
}

rp_status rp_compare_input_read(const char *path, rp_compare_kind kind, const char *dem,
                                int align, size_t max_cells, rp_compare_input *in,
                                rp_error *err)
{
    memset(in, 0, sizeof *in);
    rp_status st = RP_OK;
    char *nc_file = NULL, *nc_var = NULL;
    double *z = NULL;
    rp_georef zref;
    memset(&zref, 0, sizeof zref);
    in->path = strdup(path);
    in->kind = kind;
    if (!in->path) {
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory");
        goto done;
    }
    /* Which dataset to read. */
    int is_nc = 0;
    if (is_dir(path)) {
        static const char *const names[] = {"depth.tif", "depth.asc", "depth.img"};
        for (size_t q = 0; q < 3 && !in->read_as; q++) {
            size_t n = strlen(path) + strlen(names[q]) + 2;
            char *p = malloc(n);
            if (!p) {
                st = rp_fail(err, RP_ERR_INTERNAL, "out of memory");
                goto done;
            }
            snprintf(p, n, "%s/%s", path, names[q]);
            struct stat sb;
            if (stat(p, &sb) == 0)
                in->read_as = p;
            else
                free(p);
        }
        if (!in->read_as) {
            st = rp_fail(err, RP_ERR_INPUT, "folder <%s> holds no repose depth raster "
                         "(depth.tif or depth.asc)", path);
            goto done;
        }
        in->kind = RP_KIND_DEPTH;
        snprintf(in->note, sizeof in->note, "repose output folder: %s", in->read_as);
    } else {
        int r = split_netcdf_name(path, &nc_file, &nc_var);
        if (r < 0) {
            st = rp_fail(err, RP_ERR_INTERNAL, "out of memory");
            goto done;
        }
        if (r == 0 && ends_with(path, ".nc")) {
            nc_file = strdup(path);
            if (!nc_file) {
                st = rp_fail(err, RP_ERR_INTERNAL, "out of memory");
                goto done;
            }
        }
        is_nc = nc_file != NULL;
        if (is_nc && !nc_var) {
            /* A plain landlab file: its lake depth, else its flood status. */
            const char *want = kind == RP_KIND_FLOOD_STATUS ? "flood_status_code"
                                                            : "depression__depth";
            in->read_as = nc_name(nc_file, want);
            if (!in->read_as) {
                st = rp_fail(err, RP_ERR_INTERNAL, "out of memory");
                goto done;
            }
        } else {
            in->read_as = strdup(path);
            if (!in->read_as) {
                st = rp_fail(err, RP_ERR_INTERNAL, "out of memory");
                goto done;
            }
        }
    }

    st = read_values(in->read_as, max_cells, &in->values, &in->ref, err);
    if (st != RP_OK && is_nc && !nc_var && kind != RP_KIND_FLOOD_STATUS) {
        free(in->read_as);
        in->read_as = nc_name(nc_file, "flood_status_code");
        if (!in->read_as) {
            st = rp_fail(err, RP_ERR_INTERNAL, "out of memory");
            goto done;
        }
        rp_error e2;
        if (read_values(in->read_as, max_cells, &in->values, &in->ref, &e2) == RP_OK) {
            st = RP_OK;
            in->kind = RP_KIND_FLOOD_STATUS;
        }
    }
    if (st != RP_OK) {
        if (is_nc && !nc_var)
            st = rp_fail(err, RP_ERR_INPUT, "netCDF <%s> has neither depression__depth nor "
                         "flood_status_code that GDAL can read", nc_file);
        goto done;
    }
    if (is_nc) {
        int flip = 0;
        char nn[512] = "";
        if ((st = netcdf_georef(nc_file, max_cells, &in->ref, &flip, nn, sizeof nn, err)))
            goto done;
        in->ref.note[0] = 0; /* the adapter's "no geotransform" guess is replaced */
        if (flip)
            flip_rows(in->values, in->ref.g.nx, in->ref.g.ny);
        in->area = netcdf_field(nc_file, "drainage_area", &in->ref, flip, max_cells);
        in->discharge = netcdf_field(nc_file, "surface_water__discharge", &in->ref, flip,
                                     max_cells);
        snprintf(in->note, sizeof in->note, "%s%s%s%s", nn,
                 in->area ? "; has drainage_area" : "",
                 in->discharge ? "; has surface_water__discharge" : "", "");
    } else if (in->ref.note[0] && !in->note[0]) {
        snprintf(in->note, sizeof in->note, "%s", in->ref.note);
    }

    size_t n = rp_ncells(&in->ref.g);
    double *v = in->values;
    switch (in->kind) {
    case RP_KIND_MASK:
        for (size_t k = 0; k < n; k++)
            if (!isnan(v[k]))
                v[k] = v[k] > 0.0;
        break;
    case RP_KIND_FLOOD_STATUS:
        for (size_t k = 0; k < n; k++)
            if (!isnan(v[k]))
                v[k] = v[k] == 3.0; /* landlab's _FLOODED */
        break;
    case RP_KIND_LAKE_ID:
        for (size_t k = 0; k < n; k++)
            if (!isnan(v[k]))
                v[k] = v[k] >= 0.0;
        break;
    case RP_KIND_SURFACE: {
        if (!dem) {
            st = rp_fail(err, RP_ERR_INPUT, "<%s> is a filled surface: give the DEM to "
                         "subtract with --dem", path);
            goto done;
        }
        if ((st = read_values(dem, max_cells, &z, &zref, err)))
            goto done;
        char why[1024];
        if (!rp_compare_same_grid(&in->ref, &zref, why, sizeof why, NULL, 0)) {
            if (!align) {
                st = rp_fail(err, RP_ERR_INPUT, "DEM <%s> is not on the grid of <%s>: %s; "
                             "pass --align to resample it", dem, path, why);
                goto done;
            }
            double *zz = resample(z, &zref, &in->ref, NULL);
            if (!zz) {
                st = rp_fail(err, RP_ERR_INTERNAL, "out of memory");
                goto done;
            }
            free(z);
            z = zz;
        }
        for (size_t k = 0; k < n; k++)
            v[k] = v[k] - z[k]; /* NaN where either is nodata */
        size_t len = strlen(in->note);
        snprintf(in->note + len, sizeof in->note - len, "%sfilled surface minus DEM <%s>",
                 len ? "; " : "", dem);
        break;
    }
    case RP_KIND_DEPTH:
    case RP_KIND_AUTO:
        in->kind = RP_KIND_DEPTH;
        break;
    }

done:
    free(nc_file);
    free(nc_var);
    free(z);
    rp_georef_free(&zref);
    if (st != RP_OK)
        rp_compare_input_free(in);
    return st;
}

rp_status rp_compare_input_from_arrays(const char *label, const rp_georef *ref,
                                       const double *depth, const uint8_t *valid,
                                       rp_compare_input *in, rp_error *err)
{
    memset(in, 0, sizeof *in);
    size_t n = rp_ncells(&ref->g);
    in->path = strdup(label);
    in->read_as = strdup(label);
    in->values = malloc(n * sizeof *in->values);
    if (!in->path || !in->read_as || !in->values || georef_copy(&in->ref, ref, err) != RP_OK) {
        rp_compare_input_free(in);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory");
    }
    in->kind = RP_KIND_DEPTH;
    for (size_t k = 0; k < n; k++)
        in->values[k] = (valid && !valid[k]) ? NAN : depth[k];
    return RP_OK;
}

/* ---- grids ---------------------------------------------------------- */

/* The identity of a CRS for comparison: the authority code of its
 * outermost object (AUTHORITY["EPSG","4269"] of WKT1 or ID["EPSG",4269] of
 * WKT2 directly inside it, not those of its datum or ellipsoid) in auth,
 * and that object's name in name; "" when absent.  The same CRS written by
 * two drivers often differs in text but not in these. */
static void crs_id(const char *wkt, char *auth, size_t na, char *name, size_t nn)
{
    auth[0] = name[0] = 0;
    if (!wkt)
        return;
    int depth = 0;
    for (const char *p = wkt; *p; p++) {
        if (*p == '"') {
            const char *e = strchr(p + 1, '"');
            if (!e)
                break;
            if (depth == 1 && !name[0])
                snprintf(name, nn, "%.*s", (int)(e - p - 1), p + 1);
            p = e;
            continue;
        }
        if (*p == '[' || *p == '(') {
            if (depth == 1 && !auth[0]) {
                /* the keyword just before this bracket */
                const char *k = p;
                while (k > wkt && isalpha((unsigned char)k[-1]))
                    k--;
                size_t kl = (size_t)(p - k);
                if ((kl == 9 && !strncmp(k, "AUTHORITY", 9)) || (kl == 2 && !strncmp(k, "ID", 2))) {
                    const char *a = strchr(p, '"');
                    const char *ae = a ? strchr(a + 1, '"') : NULL;
                    const char *c = ae ? ae + 1 : NULL;
                    if (c && *c == ',') {
                        c++;
                        while (*c == ' ' || *c == '"')
                            c++;
                        size_t cl = strcspn(c, "\"],)");
                        snprintf(auth, na, "%.*s:%.*s", (int)(ae - a - 1), a + 1, (int)cl, c);
                    }
                }
            }
            depth++;
        } else if (*p == ']' || *p == ')') {
            depth--;
        }
    }
}

/* "" for no CRS, else a short description; *same says whether two match. */
static void crs_compare(const char *wa, const char *wb, char *da, char *db, size_t n, int *same)
{
    char aa[128], an[256], ba[128], bn[256];
    crs_id(wa, aa, sizeof aa, an, sizeof an);
    crs_id(wb, ba, sizeof ba, bn, sizeof bn);
    snprintf(da, n, "%s%s%s", an, aa[0] ? ", " : "", aa);
    snprintf(db, n, "%s%s%s", bn, ba[0] ? ", " : "", ba);
    if (!wa || !wa[0] || !wb || !wb[0])
        *same = 1; /* one side has none: told apart by the caller */
    else if (aa[0] && ba[0])
        *same = strcmp(aa, ba) == 0;
    else
        *same = strcmp(an, bn) == 0;
}

int rp_compare_same_grid(const rp_georef *a, const rp_georef *b, char *why, size_t why_n,
                         char *note, size_t note_n)
{
    char buf[1024] = "";
    size_t len = 0;
#define ADD(...) (len += (size_t)snprintf(buf + len, len < sizeof buf ? sizeof buf - len : 0, __VA_ARGS__))
    if (note && note_n)
        note[0] = 0;
    if (a->g.nx != b->g.nx || a->g.ny != b->g.ny)
        ADD("%ssize %d x %d cells (reference) vs %d x %d (candidate)", len ? "; " : "",
            a->g.nx, a->g.ny, b->g.nx, b->g.ny);
    double ax = a->geotransform[1], ay = fabs(a->geotransform[5]);
    double bx = b->geotransform[1], by = fabs(b->geotransform[5]);
    int same_cell = fabs(ax - bx) <= 1e-6 * ax && fabs(ay - by) <= 1e-6 * ay;
    if (!same_cell)
        ADD("%scells %.10g x %.10g vs %.10g x %.10g (CRS units)", len ? "; " : "", ax, ay, bx,
            by);
    /* Offset of the south-west cell centres, in reference cells. */
    double ox = (rp_georef_x(b, 0) - rp_georef_x(a, 0)) / ax;
    double oy = (rp_georef_y(b, 0) - rp_georef_y(a, 0)) / ay;
    if (fabs(ox) > 0.5 + 1e-9 || fabs(oy) > 0.5 + 1e-9)
        ADD("%sorigin: the candidate's south-west cell centre (%.10g, %.10g) lies %.4g, %.4g "
            "cells from the reference's (%.10g, %.10g)", len ? "; " : "", rp_georef_x(b, 0),
            rp_georef_y(b, 0), ox, oy, rp_georef_x(a, 0), rp_georef_y(a, 0));
    else if (note && (fabs(ox) > 1e-6 || fabs(oy) > 1e-6))
        snprintf(note, note_n, "the candidate's grid is offset by %.4g, %.4g cells from the "
                 "reference's, within half a cell: taken as the same grid (landlab's "
                 "deprecated write_esri_ascii writes node centres as corners, a half-cell "
                 "shift: landlab issue 2203)", ox, oy);
    char ka[400], kb[400];
    int same_crs;
    int ha = a->crs_wkt && a->crs_wkt[0], hb = b->crs_wkt && b->crs_wkt[0];
    crs_compare(a->crs_wkt, b->crs_wkt, ka, kb, sizeof ka, &same_crs);
    if (!same_crs)
        ADD("%sCRS <%s> vs <%s>", len ? "; " : "", ka, kb);
    else if (note && ha != hb) {
        size_t nl = strlen(note);
        snprintf(note + nl, note_n - nl, "%sthe %s has no CRS: taken to be the %s's (%s)",
                 nl ? "; " : "", ha ? "candidate" : "reference",
                 ha ? "reference" : "candidate", ha ? ka : kb);
    }
#undef ADD
    if (why && why_n)
        snprintf(why, why_n, "%s", buf);
    return buf[0] == 0;
}

rp_status rp_compare_align(rp_compare_input *in, const rp_georef *onto, size_t *outside,
                           rp_error *err)
{
    char ka[400], kb[400];
    int same_crs;
    crs_compare(in->ref.crs_wkt, onto->crs_wkt, ka, kb, sizeof ka, &same_crs);
    if (!same_crs)
        return rp_fail(err, RP_ERR_INPUT, "cannot align <%s> (CRS <%s>) onto the reference "
                       "grid (CRS <%s>): --align resamples but does not reproject; warp it "
                       "first (gdalwarp -t_srs)", in->path, ka, kb);
    double *v = resample(in->values, &in->ref, onto, outside);
    double *a = in->area ? resample(in->area, &in->ref, onto, NULL) : NULL;
    double *q = in->discharge ? resample(in->discharge, &in->ref, onto, NULL) : NULL;
    rp_georef g;
    memset(&g, 0, sizeof g);
    if (!v || (in->area && !a) || (in->discharge && !q) || georef_copy(&g, onto, err) != RP_OK) {
        free(v);
        free(a);
        free(q);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory aligning <%s>", in->path);
    }
    free(in->values);
    free(in->area);
    free(in->discharge);
    in->values = v;
    in->area = a;
    in->discharge = q;
    rp_georef_free(&in->ref);
    in->ref = g;
    return RP_OK;
}

/* ---- measuring ------------------------------------------------------ */

static int is_depth_kind(rp_compare_kind k)
{
    return k == RP_KIND_DEPTH || k == RP_KIND_SURFACE;
}

rp_status rp_compare_inputs(rp_compare_input *ref, rp_compare_input *cand, int align,
                            const rp_compare_opts *o, rp_compare_report *r, rp_error *err)
{
    memset(r, 0, sizeof *r);
    r->opts = *o;
    r->opts.ref_is_depth = is_depth_kind(ref->kind);
    r->opts.cand_is_depth = is_depth_kind(cand->kind);
    char why[1024];
    if (!rp_compare_same_grid(&ref->ref, &cand->ref, why, sizeof why, r->grid_note,
                              sizeof r->grid_note)) {
        if (!align)
            return rp_fail(err, RP_ERR_INPUT, "the grids of <%s> and <%s> differ: %s; pass "
                           "--align to resample the candidate onto the reference grid "
                           "(nearest neighbour)", ref->path, cand->path, why);
        rp_status st = rp_compare_align(cand, &ref->ref, &r->outside, err);
        if (st != RP_OK)
            return st;
        r->aligned = 1;
        snprintf(r->grid_note, sizeof r->grid_note, "--align: the candidate was resampled "
                 "onto the reference grid by nearest neighbour (%s); %zu reference cells lie "
                 "outside it and are left out", why, r->outside);
    }
    const rp_grid *g = &ref->ref.g;
    r->nx = g->nx;
    r->ny = g->ny;
    r->dx_m = g->dx;
    r->dy_m = g->dy;
    rp_status st = rp_compare_lakes(g, ref->values, cand->values, NULL, &r->opts, &r->lakes, err);
    if (st != RP_OK)
        return st;
    size_t n = rp_ncells(g);
    if (ref->area && cand->area) {
        r->has_area = 1;
        rp_compare_field(n, ref->area, cand->area, NULL, &r->area);
    }
    if (ref->discharge && cand->discharge) {
        r->has_discharge = 1;
        rp_compare_field(n, ref->discharge, cand->discharge, NULL, &r->discharge);
    }
    return RP_OK;
}

void rp_compare_report_free(rp_compare_report *r)
{
    rp_compare_free(&r->lakes);
}

/* ---- JSON ----------------------------------------------------------- */

static void jinput(rp_json_doc *d, rp_json *root, const char *key, const rp_compare_input *in)
{
    rp_json *o = rp_json_object(d, root, key);
    rp_json_str(d, o, "path", in->path);
    rp_json_str(d, o, "read_as", in->read_as);
    rp_json_str(d, o, "kind", rp_compare_kind_name(in->kind));
    rp_json_str(d, o, "note", in->note);
}

static void jfield(rp_json_doc *d, rp_json *root, const char *key, int have,
                   const rp_field_error *f)
{
    if (!have) {
        rp_json_null(d, root, key);
        return;
    }
    rp_json *o = rp_json_object(d, root, key);
    rp_json_int(d, o, "cells", (int64_t)f->cells);
    rp_json_num(d, o, "mean_error", f->mean_error);
    rp_json_num(d, o, "rmse", f->rmse);
    rp_json_num(d, o, "max_abs_error", f->max_abs_error);
    rp_json_num(d, o, "mean_reference", f->mean_ref);
    rp_json_num(d, o, "relative_rmse", f->rel_rmse);
}

static void jlakes(rp_json_doc *d, rp_json *parent, const char *key, const rp_compare_lake *l,
                   int n, int max, const rp_georef *g)
{
    rp_json *a = rp_json_array(d, parent, key);
    for (int q = 0; q < n && q < max; q++) {
        rp_json *o = rp_json_object(d, a, NULL);
        int i = (int)(l[q].first % (size_t)g->g.nx), j = (int)(l[q].first / (size_t)g->g.nx);
        rp_json_int(d, o, "cells", (int64_t)l[q].cells);
        rp_json_num(d, o, "area_m2", l[q].area_m2);
        rp_json_int(d, o, "i", i);
        rp_json_int(d, o, "j", j);
        rp_json_num(d, o, "x", rp_georef_x(g, i));
        rp_json_num(d, o, "y", rp_georef_y(g, j));
    }
}

static void jgrid(rp_json_doc *d, rp_json *root, const rp_compare_report *r)
{
    const rp_compare_result *L = &r->lakes;
    rp_json *g = rp_json_object(d, root, "grid");
    rp_json_int(d, g, "nx", r->nx);
    rp_json_int(d, g, "ny", r->ny);
    rp_json_num(d, g, "dx_m", r->dx_m);
    rp_json_num(d, g, "dy_m", r->dy_m);
    rp_json_bool(d, g, "aligned", r->aligned);
    rp_json_str(d, g, "note", r->grid_note);
    rp_json_int(d, g, "cells_compared", (int64_t)L->cells_compared);
    rp_json_int(d, g, "cells_excluded", (int64_t)L->cells_excluded);
    rp_json_num(d, root, "threshold_m", r->opts.threshold_m);
    rp_json_int(d, root, "connectivity", r->opts.connectivity);

    rp_json *e = rp_json_object(d, root, "extent");
    rp_json_num(d, e, "iou", L->iou);
    rp_json_num(d, e, "precision", L->precision);
    rp_json_num(d, e, "recall", L->recall);
    rp_json_num(d, e, "f1", L->f1);
    rp_json_int(d, e, "true_positive_cells", (int64_t)L->tp);
    rp_json_int(d, e, "false_positive_cells", (int64_t)L->fp);
    rp_json_int(d, e, "false_negative_cells", (int64_t)L->fn);
    rp_json_num(d, e, "area_reference_m2", L->area_ref_m2);
    rp_json_num(d, e, "area_candidate_m2", L->area_cand_m2);
}

static void jlake_counts(rp_json_doc *d, rp_json *root, const rp_compare_result *L,
                         int max_list, const rp_georef *g)
{
    rp_json *l = rp_json_object(d, root, "lakes");
    rp_json_int(d, l, "reference", L->lakes_ref);
    rp_json_int(d, l, "candidate", L->lakes_cand);
    rp_json_int(d, l, "matched", L->matched);
    rp_json_num(d, l, "matched_iou_mean", L->matched_iou_mean);
    rp_json_int(d, l, "split", L->split);
    rp_json_int(d, l, "split_parts", L->split_parts);
    rp_json_int(d, l, "merged", L->merged);
    rp_json_int(d, l, "merged_parts", L->merged_parts);
    rp_json_int(d, l, "partial_reference", L->partial_ref);
    rp_json_int(d, l, "partial_candidate", L->partial_cand);
    rp_json_int(d, l, "missed", L->missed);
    rp_json_num(d, l, "missed_area_m2", L->missed_area_m2);
    rp_json_int(d, l, "spurious", L->spurious);
    rp_json_num(d, l, "spurious_area_m2", L->spurious_area_m2);
    jlakes(d, l, "largest_missed", L->missed_list, L->missed, max_list, g);
    jlakes(d, l, "largest_spurious", L->spurious_list, L->spurious, max_list, g);
}

char *rp_compare_report_json(const rp_compare_report *r, const rp_compare_input *ref,
                             const rp_compare_input *cand, int max_list)
{
    const rp_compare_result *L = &r->lakes;
    rp_json_doc d = {0};
    rp_json *root = rp_json_root(&d, 0);
    jinput(&d, root, "reference", ref);
    jinput(&d, root, "candidate", cand);
    jgrid(&d, root, r);
    jlake_counts(&d, root, L, max_list, &ref->ref);
    if (L->has_depth) {
        rp_json *o = rp_json_object(&d, root, "depth");
        rp_json_int(&d, o, "union_cells", (int64_t)L->union_cells);
        rp_json_num(&d, o, "mean_error_m", L->depth_mean_error_m);
        rp_json_num(&d, o, "rmse_m", L->depth_rmse_m);
        rp_json_num(&d, o, "max_abs_error_m", L->depth_max_abs_error_m);
        rp_json_num(&d, o, "volume_reference_m3", L->volume_ref_m3);
        rp_json_num(&d, o, "volume_candidate_m3", L->volume_cand_m3);
        rp_json_num(&d, o, "volume_error_m3", L->volume_error_m3);
        rp_json_num(&d, o, "volume_relative_error", L->volume_rel_error);
    } else {
        rp_json_null(&d, root, "depth");
    }
    jfield(&d, root, "drainage_area", r->has_area, &r->area);
    jfield(&d, root, "discharge", r->has_discharge, &r->discharge);
    char *out = rp_json_text(&d, root);
    rp_json_free(root);
    return out;
}
