/* run_outputs.c - the result rasters and quicklooks of one run, written
 * into the staging folder (outdir.h) from the run's state (run_state.h).
 * Every raster keeps the DEM's size, geotransform, CRS and nodata. */
#include "run_state.h"

#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "repose/cli/cmd.h"
#include "repose/io/raster.h"

double run_now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* Cell-centred flux from face fluxes: the mean of a cell's two faces on
 * each axis. */
void run_cell_flux(const rp_grid *g, const double *qx, const double *qy, float *cx, float *cy,
                   float *mag)
{
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j);
            double a = 0.5 * (qx[rp_fx(g, i, j)] + qx[rp_fx(g, i + 1, j)]);
            double b = 0.5 * (qy[rp_fy(g, i, j)] + qy[rp_fy(g, i, j + 1)]);
            cx[k] = (float)a;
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
    return st;
}

static rp_status write_raster(run_state *r, const char *name, rp_band_type type, int nb,
                              const void *const *bands, const char *const *names, int nodata,
                              rp_error *err)
{
    const rp_job *job = r->job;
    char file[256], path[4400];
    snprintf(file, sizeof file, "%s.%s", name, rp_format_ext(job->format));
    rp_outdir_path(&r->out, file, path, sizeof path);
    rp_meta_item meta[4] = {{"REPOSE_VERSION", REPOSE_VERSION},
                            {"REPOSE_JOB", job->job_path},
                            {"REPOSE_DEM", r->dem},
                            {"REPOSE_METHOD", r->desc.method}};
    /* A DEM without a declared nodata value can still have invalid cells
     * (NaN heights): they are written as -9999, declared as nodata. */
    size_t n = rp_ncells(&r->dom.g), invalid = 0;
    for (size_t k = 0; k < n && !invalid; k++)
        invalid += !r->valid[k];
    float nod = (float)(r->ref.has_nodata ? r->ref.nodata : -9999.0);
    return rp_raster_write(path, job->format, &r->ref, type, nb, bands, names, meta, 4, nod,
                           nodata && (r->ref.has_nodata || invalid), err);
}

static rp_status write_flux(run_state *r, rp_error *err)
{
    rp_status st = run_flux(r, err);
    if (st != RP_OK)
        return st;
    run_cell_flux(&r->dom.g, r->qx, r->qy, r->f1, r->f2, r->f3);
    const void *b[3] = {r->f1, r->f2, r->f3};
    const char *nm[3] = {"flux_x (east, m2/s)", "flux_y (north, m2/s)", "flux magnitude (m2/s)"};
    if (!strcmp(r->job->format, "AAIGrid")) {
        /* ESRI ASCII holds one band: the magnitude in flux.asc, the
         * components beside it. */
        if ((st = write_raster(r, "flux", RP_BAND_FLOAT32, 1, b + 2, nm + 2, 0, err)) ||
            (st = write_raster(r, "flux_x", RP_BAND_FLOAT32, 1, b, nm, 0, err)) ||
            (st = write_raster(r, "flux_y", RP_BAND_FLOAT32, 1, b + 1, nm + 1, 0, err)))
            return st;
        return RP_OK;
    }
    return write_raster(r, "flux", RP_BAND_FLOAT32, 3, b, nm, 0, err);
}

/* The final rasters, into the staging folder. */
rp_status run_write_rasters(run_state *r, rp_error *err)
{
    const rp_job *job = r->job;
    size_t n = rp_ncells(&r->dom.g);
    float nod = (float)(r->ref.has_nodata ? r->ref.nodata : -9999.0);
    rp_status st;
    if (job->rasters & RP_RASTER_DEPTH) {
        for (size_t k = 0; k < n; k++)
            r->f1[k] = r->valid[k] ? (float)(r->h[k] - r->dom.h0[k]) : nod;
        const void *b[1] = {r->f1};
        const char *nm[1] = {"depth (m)"};
        if ((st = write_raster(r, "depth", RP_BAND_FLOAT32, 1, b, nm, 1, err)))
            return st;
    }
    if (job->rasters & RP_RASTER_SURFACE) {
        for (size_t k = 0; k < n; k++)
            r->f1[k] = r->valid[k] ? (float)r->h[k] : nod;
        const void *b[1] = {r->f1};
        const char *nm[1] = {"surface (m)"};
        if ((st = write_raster(r, "surface", RP_BAND_FLOAT32, 1, b, nm, 1, err)))
            return st;
    }
    if ((job->rasters & RP_RASTER_FLUX) && (st = write_flux(r, err)))
        return st;
    if ((job->rasters & RP_RASTER_LAKES) && job->material != RP_MATERIAL_SAND) {
        const void *b[1] = {r->labels};
        const char *nm[1] = {"lake label (0 = none)"};
        if ((st = write_raster(r, "lakes", RP_BAND_INT32, 1, b, nm, 0, err)))
            return st;
    }
    return RP_OK;
}

/* quicklook_NNN.png of snapshot NNN (000 is the bare support at t = 0):
 * shaded relief of h, sand tinted by its thickness against the job's
 * scale (the largest pile so far, at least 1 mm). */
rp_status run_write_quicklook(run_state *r, long index, rp_error *err)
{
    char name[64], path[4400];
    snprintf(name, sizeof name, "quicklook_%03ld.png", index);
    rp_outdir_path(&r->out, name, path, sizeof path);
    double thick = 1e-3;
    for (size_t k = 0; k < rp_ncells(&r->dom.g); k++)
        if (r->dom.type[k] == RP_CELL_ACTIVE)
            thick = fmax(thick, r->h[k] - r->dom.h0[k]);
    return rp_raster_write_quicklook(path, &r->ref, r->h, r->dom.h0, r->valid, thick, err);
}
