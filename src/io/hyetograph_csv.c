/* hyetograph_csv.c - a storm's intensity over time from a CSV file
 * (hyetograph.h), read with GDAL's CSV driver (OGR): the driver does the
 * quoting, separators and line ends; this file checks what the rows mean.
 * Every field is read as text (AUTODETECT_TYPE=NO), so that a time "1h"
 * and a rate "2,5" are seen as written and refused or read by our rules,
 * never guessed at by the driver. */
#include "repose/io/hyetograph.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include <gdal.h>
#include <ogr_api.h>

#include "gdal_scope.h"
#include "repose/job/job.h"

/* The CSV driver opens files named *.csv; any other name is forced with
 * its "CSV:" prefix. */
static GDALDatasetH open_csv(const char *path)
{
    static const char *const drivers[] = {"CSV", NULL};
    static const char *const opts[] = {"AUTODETECT_TYPE=NO", "HEADERS=YES", NULL};
    size_t len = strlen(path);
    if (len >= 4 && strcasecmp(path + len - 4, ".csv") == 0)
        return GDALOpenEx(path, GDAL_OF_VECTOR | GDAL_OF_READONLY | GDAL_OF_VERBOSE_ERROR,
                          drivers, opts, NULL);
    char *forced = malloc(len + 5);
    if (!forced)
        return NULL;
    snprintf(forced, len + 5, "CSV:%s", path);
    GDALDatasetH ds = GDALOpenEx(forced, GDAL_OF_VECTOR | GDAL_OF_READONLY |
                                 GDAL_OF_VERBOSE_ERROR, drivers, opts, NULL);
    free(forced);
    return ds;
}

/* A rate: a plain finite number >= 0, all of the field. */
static int read_rate(const char *s, double *out)
{
    char *end;
    double v = strtod(s, &end);
    while (*end == ' ')
        end++;
    if (end == s || *end || !isfinite(v) || v < 0.0)
        return -1;
    *out = v;
    return 0;
}

/* Grow *t, *v to hold at least need points. */
static int grow(double **t, double **v, size_t *cap, size_t need)
{
    if (need <= *cap)
        return 0;
    size_t c = *cap ? 2 * *cap : 64;
    double *nt = realloc(*t, c * sizeof *nt);
    if (nt)
        *t = nt;
    double *nv = nt ? realloc(*v, c * sizeof *nv) : NULL;
    if (!nt || !nv)
        return -1;
    *v = nv;
    *cap = c;
    return 0;
}

/* The rows, in order; line = row + 2 (the header is line 1). */
static rp_status read_rows(OGRLayerH layer, int it, int ir, const char *path, double divisor,
                           double **t, double **v, size_t *n, rp_error *err)
{
    size_t cap = 0;
    OGRFeatureH f;
    OGR_L_ResetReading(layer);
    while ((f = OGR_L_GetNextFeature(layer)) != NULL) {
        size_t line = *n + 2;
        const char *ts = OGR_F_GetFieldAsString(f, it), *rs = OGR_F_GetFieldAsString(f, ir);
        double tv = 0.0, rv = 0.0;
        rp_status st = RP_OK;
        if (rp_job_parse_duration(ts, &tv) != 0 || tv < 0.0)
            st = rp_fail(err, RP_ERR_INPUT, "%s:%zu: time <%s> is not a duration >= 0 (3600, "
                         "90s, 10min, 1.5h, 2d)", path, line, ts);
        else if (read_rate(rs, &rv) != 0)
            st = rp_fail(err, RP_ERR_INPUT, "%s:%zu: rate <%s> is not a number >= 0", path, line,
                         rs);
        else if (*n > 0 && !(tv > (*t)[*n - 1]))
            st = rp_fail(err, RP_ERR_INPUT, "%s:%zu: time %.17g s is not after the row above "
                         "(%.17g s); times must increase", path, line, tv, (*t)[*n - 1]);
        else if (grow(t, v, &cap, *n + 1) != 0)
            st = rp_fail(err, RP_ERR_INTERNAL, "out of memory reading <%s>", path);
        OGR_F_Destroy(f);
        if (st != RP_OK)
            return st;
        (*t)[*n] = tv;
        (*v)[*n] = rv / divisor;
        (*n)++;
    }
    if (*n == 0)
        return rp_fail(err, RP_ERR_INPUT, "%s: no rows under the header: a hyetograph needs at "
                       "least one point", path);
    return RP_OK;
}

rp_status rp_hyetograph_read_csv(const char *path, double divisor, double **t_s, double **v,
                                 size_t *n, rp_error *err)
{
    gdal_scope sc;
    rp_status st = RP_OK;
    *t_s = *v = NULL;
    *n = 0;
    gdal_scope_begin(&sc);
    GDALDatasetH ds = open_csv(path);
    OGRLayerH layer = ds && GDALDatasetGetLayerCount(ds) > 0 ? GDALDatasetGetLayer(ds, 0) : NULL;
    if (!layer) {
        st = rp_fail(err, RP_ERR_INPUT, "cannot read the hyetograph <%s>: %s", path,
                     gdal_scope_why(&sc, "not a CSV file GDAL can read"));
        goto done;
    }
    OGRFeatureDefnH defn = OGR_L_GetLayerDefn(layer);
    int it = OGR_FD_GetFieldIndex(defn, "time"), ir = OGR_FD_GetFieldIndex(defn, "rate");
    if (it < 0 || ir < 0) {
        st = rp_fail(err, RP_ERR_INPUT, "%s:1: the header must name the columns <time> and "
                     "<rate> (e.g. \"time,rate\"); missing <%s>", path, it < 0 ? "time" : "rate");
        goto done;
    }
    st = read_rows(layer, it, ir, path, divisor, t_s, v, n, err);
done:
    if (ds)
        GDALClose(ds);
    gdal_scope_end();
    if (st != RP_OK) {
        free(*t_s);
        free(*v);
        *t_s = *v = NULL;
        *n = 0;
    }
    return st;
}
