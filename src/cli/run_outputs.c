/* run_outputs.c - the result rasters, quicklooks, steps.csv and
 * timeseries.png of one run, written into the staging folder (outdir.h)
 * from the run's state (run_state.h).  Every raster keeps the DEM's size,
 * geotransform and CRS, declares nodata (the DEM's, or NaN; lakes -1),
 * holds it on every nodata cell, and has overviews (output.overviews). */
#include "run_state.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "repose/cli/cmd.h"
#include "repose/io/quicklook.h"
#include "repose/io/raster.h"

double run_now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int run_series_flux(const run_state *r)
{
    return r->job->flux; /* output.flux: false skips it entirely */
}

float run_series_fill(const run_state *r)
{
    return r->ref.has_nodata ? (float)r->ref.nodata : NAN;
}

float run_raster_nodata(const run_state *r)
{
    if (r->ref.has_nodata)
        return (float)r->ref.nodata;
    /* ESRI ASCII writes NODATA_value as text, and readers (landlab's
     * read_esri_ascii among them) expect a number there */
    return strcmp(r->job->format, "AAIGrid") ? NAN : -9999.0f;
}

/* Cell-centred flux from face fluxes: the mean of a cell's two faces on
 * each axis.  cx, cy, mag may each be NULL. */
void run_cell_flux(const rp_grid *g, const double *qx, const double *qy, float *cx, float *cy,
                   float *mag)
{
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j);
            double a = 0.5 * (qx[rp_fx(g, i, j)] + qx[rp_fx(g, i + 1, j)]);
            double b = 0.5 * (qy[rp_fy(g, i, j)] + qy[rp_fy(g, i, j + 1)]);
            if (cx)
                cx[k] = (float)a;
            if (cy)
                cy[k] = (float)b;
            if (mag)
                mag[k] = (float)hypot(a, b);
        }
}

/* The last step's face flux into r->qx, r->qy, asked of the method once
 * per step (direct derives it on demand). */
rp_status run_flux(run_state *r, rp_error *err)
{
    if (r->flux_fresh)
        return RP_OK;
    unsigned failed = 0;
    rp_status st = r->method->flux(r->self, r->qx, r->qy, &failed, err);
    if (st == RP_OK)
        r->flux_fresh = 1;
    if (st == RP_OK && (failed & RP_CHECK_FLUX_SOLVE)) {
        /* never silent: the step counts as not converged */
        r->cm.steps_not_converged++;
        run_log(r->o, 1, "warning: step %ld (t = %g s): a lake-flux solve stopped short (at "
                "its iteration cap, or cut by a stop signal); the flux carries the inflow "
                "exactly but is swirl-free only to the residual reached", r->cm.step, r->t);
    }
    return st;
}

/* One raster into the staging folder, with the provenance every output
 * carries and nodata declared (rasters like GDAL's own tools write
 * them); overviews: GDAL's resampling for them, or NULL. */
static rp_status write_raster(run_state *r, const char *name, rp_band_type type, int nb,
                              const void *const *bands, const char *const *names, double nodata,
                              const char *overviews, rp_error *err)
{
    const rp_job *job = r->job;
    char file[256], path[4400];
    const char *ext = rp_raster_format_ext(job->format); /* GDAL's DMD_EXTENSION */
    snprintf(file, sizeof file, "%s%s%s", name, ext[0] ? "." : "", ext);
    rp_outdir_path(&r->out, file, path, sizeof path);
    rp_meta_item meta[5] = {{"REPOSE_VERSION", REPOSE_VERSION},
                            {"REPOSE_COMMIT", rp_build_commit()},
                            {"REPOSE_JOB", r->job_abs},
                            {"REPOSE_DEM", r->dem},
                            {"REPOSE_METHOD", r->desc.method}};
    return rp_raster_write_ov(path, job->format, &r->ref, type, nb, bands, names, meta, 5,
                              nodata, 1, job->overviews ? overviews : NULL, err);
}

static rp_status write_flux(run_state *r, float nod, rp_error *err)
{
    rp_status st = run_flux(r, err);
    if (st != RP_OK)
        return st;
    run_cell_flux(&r->dom.g, r->qx, r->qy, r->f1, r->f2, r->f3);
    for (size_t k = 0; k < rp_ncells(&r->dom.g); k++)
        if (!r->valid[k]) /* no flux where there is no ground */
            r->f1[k] = r->f2[k] = r->f3[k] = nod;
    const void *b[3] = {r->f1, r->f2, r->f3};
    const char *nm[3] = {"flux_x (east, m2/s)", "flux_y (north, m2/s)", "flux magnitude (m2/s)"};
    if (!strcmp(r->job->format, "AAIGrid")) {
        /* ESRI ASCII holds one band: the magnitude in flux.asc, the
         * components beside it. */
        if ((st = write_raster(r, "flux", RP_BAND_FLOAT32, 1, b + 2, nm + 2, nod, "AVERAGE", err)) ||
            (st = write_raster(r, "flux_x", RP_BAND_FLOAT32, 1, b, nm, nod, "AVERAGE", err)) ||
            (st = write_raster(r, "flux_y", RP_BAND_FLOAT32, 1, b + 1, nm + 1, nod, "AVERAGE", err)))
            return st;
        return RP_OK;
    }
    return write_raster(r, "flux", RP_BAND_FLOAT32, 3, b, nm, nod, "AVERAGE", err);
}

/* The final rasters, into the staging folder.  Nodata cells hold the
 * nodata value (run_raster_nodata; lakes: -1, as 0 means "no lake"). */
static rp_status write_rasters(run_state *r, rp_error *err);

rp_status run_write_rasters(run_state *r, rp_error *err)
{
    if (!(r->f1 = malloc(rp_ncells(&r->dom.g) * sizeof *r->f1)))
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the rasters");
    rp_status st = write_rasters(r, err);
    free(r->f1);
    r->f1 = NULL;
    return st;
}

static rp_status write_rasters(run_state *r, rp_error *err)
{
    const rp_job *job = r->job;
    size_t n = rp_ncells(&r->dom.g);
    float nod = run_raster_nodata(r);
    rp_status st;
    for (int q = 0; q < 2; q++) {
        if (!(job->rasters & (q == 0 ? RP_RASTER_DEPTH : RP_RASTER_SURFACE)))
            continue;
        for (size_t k = 0; k < n; k++)
            r->f1[k] = !r->valid[k] ? nod : (float)(q == 0 ? r->h[k] - r->dom.h0[k] : r->h[k]);
        const void *b[1] = {r->f1};
        const char *nm[1] = {q == 0 ? "depth (m)" : "surface (m)"};
        if ((st = write_raster(r, q == 0 ? "depth" : "surface", RP_BAND_FLOAT32, 1, b, nm, nod,
                               "AVERAGE", err)))
            return st;
    }
    if ((job->rasters & RP_RASTER_FLUX) && (st = write_flux(r, nod, err)))
        return st;
    if ((job->rasters & RP_RASTER_LAKES) && job->material != RP_MATERIAL_SAND) {
        for (size_t k = 0; k < n; k++)
            if (!r->valid[k])
                r->labels[k] = -1;
        const void *b[1] = {r->labels};
        const char *nm[1] = {"lake label (0 = none, -1 = nodata)"};
        if ((st = write_raster(r, "lakes", RP_BAND_INT32, 1, b, nm, -1.0, "NEAREST", err)))
            return st;
    }
    return RP_OK;
}

/* "t = 3 h  (2024-06-01 15:00:00 UTC)": the snapshot's time in the unit
 * that reads best, and its date from time.start. */
static void time_text(const run_state *r, char *buf, size_t size)
{
    double t = r->t, v = t;
    const char *u = "s";
    if (t >= 2 * 86400.0) {
        v = t / 86400.0;
        u = "d";
    } else if (t >= 2 * 3600.0) {
        v = t / 3600.0;
        u = "h";
    } else if (t >= 120.0) {
        v = t / 60.0;
        u = "min";
    }
    char date[32];
    rp_job_format_time(r->job->time_start_unix + (long long)floor(t), date, sizeof date);
    date[10] = ' ';         /* "2024-06-01 15:00:00Z" */
    date[19] = 0;
    snprintf(buf, size, "t = %.4g %s   (%s UTC)", v, u, date);
}

static int float_less(const void *a, const void *b)
{
    float x = *(const float *)a, y = *(const float *)b;
    return (x > y) - (x < y);
}

/* Rivers: the dry ACTIVE cells with the top RIVER_SHARE of |q|, and only
 * where |q| is more than the run's mean input so far would carry off
 * RIVER_CELLS cells of slope (so that sheet flow on a plane, or a basin
 * with no flow, shows none).  5 % and 10 cells keep the channels of the
 * shipped scenes and drop the hillslopes between them. */
#define RIVER_SHARE 0.05
#define RIVER_CELLS 10.0
static double river_threshold(const run_state *r, const float *mag)
{
    const rp_domain *d = &r->dom;
    size_t n = rp_ncells(&d->g), m = 0;
    double area = (double)d->n_active * d->g.dx * d->g.dy;
    double w_mean = r->t > 0.0 && area > 0.0 ? r->cm.volume_in / (area * r->t) : 0.0;
    double floor_q = w_mean * RIVER_CELLS * fmax(d->g.dx, d->g.dy);
    float *dry = malloc(n * sizeof *dry);
    if (!dry || !(w_mean > 0.0)) {
        free(dry);
        return INFINITY;
    }
    for (size_t k = 0; k < n; k++)
        if (d->type[k] == RP_CELL_ACTIVE && r->h[k] - d->h0[k] <= r->job->lake_threshold_m &&
            mag[k] > 0.0f)
            dry[m++] = mag[k];
    double q = INFINITY;
    if (m > 0) {
        qsort(dry, m, sizeof *dry, float_less);
        q = dry[(size_t)((double)(m - 1) * (1.0 - RIVER_SHARE))];
    }
    free(dry);
    return fmax(q, floor_q);
}

/* quicklook_NNN.png of snapshot NNN (000: the start, t = 0): the ground
 * shaded, water depth (or sand thickness) in its ramp, the rivers; the
 * ramp's top is the largest depth so far, rounded up to a nice number,
 * so that the pictures of one run compare. */
rp_status run_write_quicklook(run_state *r, long index, rp_error *err)
{
    if (!r->job->quicklooks)
        return RP_OK;
    const rp_domain *d = &r->dom;
    size_t n = rp_ncells(&d->g);
    const int sand = r->job->material == RP_MATERIAL_SAND;
    double top = 0.0;
    for (size_t k = 0; k < n; k++)
        if (d->type[k] == RP_CELL_ACTIVE)
            top = fmax(top, r->h[k] - d->h0[k]);
    /* one significant digit up: 5.3 m -> 6 m, 0.27 m -> 0.3 m */
    top = fmax(top, 0.01);
    double p = pow(10.0, floor(log10(top)));
    r->ql_top = fmax(r->ql_top, ceil(top / p * (1.0 - 1e-12)) * p);
    rp_status st = RP_OK;
    float *mag = NULL;
    double q_river = INFINITY;
    if (!sand && r->t > 0.0 && run_series_flux(r)) { /* rivers need the flux */
        if ((st = run_flux(r, err)))
            return st;
        if (!(mag = malloc(n * sizeof *mag)))
            return rp_fail(err, RP_ERR_INTERNAL, "out of memory for a quicklook");
        run_cell_flux(&d->g, r->qx, r->qy, NULL, NULL, mag);
        q_river = river_threshold(r, mag);
    }
    char name[64], path[4400], when[96], title[256];
    snprintf(name, sizeof name, "quicklook_%03ld.png", index);
    rp_outdir_path(&r->out, name, path, sizeof path);
    time_text(r, when, sizeof when);
    if (r->o->tile)
        snprintf(title, sizeof title, "%s", r->o->tile);
    else
        rp_job_dem_stem(r->dem, title, sizeof title);
    rp_quicklook q = {.ref = &r->ref, .h0 = d->h0, .h = r->h, .valid = r->valid, .q_mag = mag,
                      .river_q_m2_s = q_river, .min_depth_m = r->job->lake_threshold_m,
                      .sand = sand, .ramp_top_m = r->ql_top, .title = title, .time_text = when};
    st = rp_quicklook_write(path, &q, err);
    free(mag);
    return st;
}

/* steps.csv and timeseries.png, from the closed series (whole after a
 * resume too). */
rp_status run_write_story(run_state *r, rp_error *err)
{
    rp_step_table t;
    rp_status st = rp_series_read_steps(r->series_path, &t, err);
    if (st != RP_OK)
        return st;
    char path[4400], title[300], stem[256];
    rp_outdir_path(&r->out, "steps.csv", path, sizeof path);
    st = rp_steps_csv_write(path, &t, err);
    if (st == RP_OK && r->job->quicklooks && t.n > 0) {
        rp_outdir_path(&r->out, "timeseries.png", path, sizeof path);
        if (r->o->tile)
            snprintf(stem, sizeof stem, "%s", r->o->tile);
        else
            rp_job_dem_stem(r->dem, stem, sizeof stem);
        snprintf(title, sizeof title, "%s: volumes and lakes from %s", stem, r->job->time_start);
        st = rp_timeseries_write(path, &t, title, r->job->material != RP_MATERIAL_SAND, err);
    }
    rp_step_table_free(&t);
    return st;
}
