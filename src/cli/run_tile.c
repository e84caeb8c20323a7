/* run_tile.c - the recipe of a run, for one DEM.
 *
 * Check the output driver before any raster is opened; take the output
 * folder (its lock, and a staging folder inside it); read the DEM and
 * build the domain; lay the sources; choose the method; step through
 * time, checking mass and finiteness every step and stopping cleanly at a
 * step's end on SIGINT/SIGTERM with a checkpoint; write the rasters, the
 * series and summary.json into the staging folder; and only when all of
 * it is complete, move it into place, summary.json last (outdir.h).
 */
#define _GNU_SOURCE
#include "run_tile.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include "repose/solve/alg.h"
#include "repose/io/checkpoint.h"
#include "repose/cli/cmd.h"
#include "repose/io/compare_io.h"
#include "repose/solve/direct.h"
#include "repose/solve/fill.h"
#include "repose/io/outdir.h"
#include "repose/io/raster.h"
#include "repose/solve/sand.h"
#include "repose/io/series.h"
#include "repose/solve/sources.h"
#include "repose/io/summary.h"

void run_log(const run_opts *o, int always, const char *fmt, ...)
{
    char ts[32], line[4096];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    time_t t = time(NULL);
    struct tm tm;
    gmtime_r(&t, &tm);
    strftime(ts, sizeof ts, "%Y-%m-%dT%H:%M:%SZ", &tm);
    const char *sep = o->tile ? ": " : "";
    const char *tile = o->tile ? o->tile : "";
    if (always > 0 || (always == 0 && !o->quiet)) {
        if (o->progress)
            fputs("\r\033[K", stderr); /* clear the progress bar's line */
        fprintf(stderr, "%s repose: %s%s%s\n", ts, tile, sep, line);
    }
    if (o->log) {
        fprintf(o->log, "%s repose: %s%s%s\n", ts, tile, sep, line);
        fflush(o->log);
    }
}

static void progress(const run_opts *o, long k, long n, double elapsed)
{
    if (!o->progress || o->quiet)
        return;
    int width = 30, fill = (int)(width * k / (n ? n : 1));
    double eta = k > 0 ? elapsed * (double)(n - k) / (double)k : 0.0;
    char bar[64];
    for (int a = 0; a < width; a++)
        bar[a] = a < fill ? '=' : ' ';
    bar[width] = 0;
    fprintf(stderr, "\r[%s] step %ld/%ld %3.0f%% ETA %.0fs ", bar, k, n, 100.0 * k / (n ? n : 1),
            eta);
    if (k == n)
        fputs("\n", stderr);
    fflush(stderr);
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* Cell-centred flux from face fluxes: the mean of a cell's two faces on
 * each axis. */
static void cell_flux(const rp_grid *g, const double *qx, const double *qy, float *cx,
                      float *cy, float *mag)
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

typedef struct {
    int count;
    double area, volume;
} lake_stats;

static rp_status lakes_of(const rp_domain *d, const double *h, double thr, int32_t *labels,
                          double *depth, lake_stats *ls, rp_error *err)
{
    size_t n = rp_ncells(&d->g);
    for (size_t k = 0; k < n; k++)
        depth[k] = d->type[k] == RP_CELL_ACTIVE ? h[k] - d->h0[k] : 0.0;
    int nl = 0;
    rp_status st = rp_label_lakes(d, depth, thr, 4, labels, &nl, err);
    if (st != RP_OK)
        return st;
    ls->count = nl;
    ls->area = ls->volume = 0.0;
    double a = d->g.dx * d->g.dy;
    for (size_t k = 0; k < n; k++)
        if (labels[k] > 0) {
            ls->area += a;
            ls->volume += depth[k] * a;
        }
    return RP_OK;
}

typedef struct {
    const rp_job *job;
    const char *dem;
    rp_georef ref;
    rp_domain dom;
    rp_sources src;
    rp_direct *direct;
    rp_alg *alg;
    rp_sand *sand;
    rp_series *series;
    double *dem_v, *h, *h_prev, *w, *input, *qx, *qy, *depth, *state;
    size_t n_state;
    uint8_t *valid;
    float *f1, *f2, *f3;
    int32_t *labels;
    rp_outdir out;
    rp_compare_input cmp_ref; /* output.compare_with */
    int have_cmp;
} run_state;

static void run_state_free(run_state *r, int keep_stage)
{
    if (r->series) {
        rp_error e;
        rp_series_close(r->series, &e);
    }
    rp_direct_free(r->direct);
    rp_alg_free(r->alg);
    rp_sand_free(r->sand);
    rp_sources_free(&r->src);
    rp_domain_free(&r->dom);
    rp_georef_free(&r->ref);
    free(r->dem_v);
    free(r->valid);
    free(r->h);
    free(r->h_prev);
    free(r->w);
    free(r->input);
    free(r->qx);
    free(r->qy);
    free(r->depth);
    free(r->state);
    free(r->f1);
    free(r->f2);
    free(r->f3);
    free(r->labels);
    if (r->have_cmp)
        rp_compare_input_free(&r->cmp_ref);
    if (!keep_stage)
        rp_outdir_discard(&r->out);
    rp_outdir_close(&r->out);
}

static rp_status write_raster(run_state *r, const char *name, rp_band_type type, int nb,
                              const void *const *bands, const char *const *names, int nodata,
                              const char *method, rp_error *err)
{
    const rp_job *job = r->job;
    char file[256], path[4400];
    snprintf(file, sizeof file, "%s.%s", name, rp_format_ext(job->format));
    rp_outdir_path(&r->out, file, path, sizeof path);
    rp_meta_item meta[4] = {{"REPOSE_VERSION", REPOSE_VERSION},
                            {"REPOSE_JOB", job->job_path},
                            {"REPOSE_DEM", r->dem},
                            {"REPOSE_METHOD", method}};
    /* A DEM without a declared nodata value can still have invalid cells
     * (NaN heights): they are written as -9999, declared as nodata. */
    size_t n = rp_ncells(&r->dom.g), invalid = 0;
    for (size_t k = 0; k < n && !invalid; k++)
        invalid += !r->valid[k];
    float nod = (float)(r->ref.has_nodata ? r->ref.nodata : -9999.0);
    return rp_raster_write(path, job->format, &r->ref, type, nb, bands, names, meta, 4, nod,
                           nodata && (r->ref.has_nodata || invalid), err);
}

/* The final rasters, into the staging folder. */
static rp_status write_rasters(run_state *r, const char *method, rp_error *err)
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
        if ((st = write_raster(r, "depth", RP_BAND_FLOAT32, 1, b, nm, 1, method, err)))
            return st;
    }
    if (job->rasters & RP_RASTER_SURFACE) {
        for (size_t k = 0; k < n; k++)
            r->f1[k] = r->valid[k] ? (float)r->h[k] : nod;
        const void *b[1] = {r->f1};
        const char *nm[1] = {"surface (m)"};
        if ((st = write_raster(r, "surface", RP_BAND_FLOAT32, 1, b, nm, 1, method, err)))
            return st;
    }
    if (job->rasters & RP_RASTER_FLUX) {
        cell_flux(&r->dom.g, r->qx, r->qy, r->f1, r->f2, r->f3);
        const void *b[3] = {r->f1, r->f2, r->f3};
        const char *nm[3] = {"flux_x (east, m2/s)", "flux_y (north, m2/s)",
                             "flux magnitude (m2/s)"};
        if (!strcmp(job->format, "AAIGrid")) {
            /* ESRI ASCII holds one band: the magnitude in flux.asc, the
             * components beside it. */
            if ((st = write_raster(r, "flux", RP_BAND_FLOAT32, 1, b + 2, nm + 2, 0, method, err)) ||
                (st = write_raster(r, "flux_x", RP_BAND_FLOAT32, 1, b, nm, 0, method, err)) ||
                (st = write_raster(r, "flux_y", RP_BAND_FLOAT32, 1, b + 1, nm + 1, 0, method, err)))
                return st;
        } else if ((st = write_raster(r, "flux", RP_BAND_FLOAT32, 3, b, nm, 0, method, err)))
            return st;
    }
    if ((job->rasters & RP_RASTER_LAKES) && job->material != RP_MATERIAL_SAND) {
        const void *b[1] = {r->labels};
        const char *nm[1] = {"lake label (0 = none)"};
        if ((st = write_raster(r, "lakes", RP_BAND_INT32, 1, b, nm, 0, method, err)))
            return st;
    }
    return RP_OK;
}

/* quicklook_NNN.png of snapshot NNN (000 is the bare support at t = 0):
 * shaded relief of h, sand tinted by its thickness against the job's
 * scale (the largest pile so far, at least 1 mm). */
static rp_status quicklook(run_state *r, long index, rp_error *err)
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

static int has_nonfinite(const double *v, size_t n, size_t *where)
{
    for (size_t k = 0; k < n; k++)
        if (!isfinite(v[k])) {
            *where = k;
            return 1;
        }
    return 0;
}

rp_status run_tile(const rp_job *job, const run_opts *o, tile_result *res)
{
    const char *dem = job->dem, *out_dir = job->output_dir;
    run_state r;
    memset(&r, 0, sizeof r);
    r.out.lock_fd = -1;
    r.job = job;
    r.dem = dem;
    memset(res, 0, sizeof *res);
    rp_error err = {RP_OK, ""};
    rp_status st = RP_OK;
    double t_start = now_s(), wall_before = 0.0;
    int keep_stage = 0;
    char reason[512] = "asked for in the job";
    const char *method = "direct";
    char *yaml = NULL;

    if (!rp_raster_driver_ok(job->format)) {
        st = rp_fail(&err, RP_ERR_JOB, "%s: output.format: GDAL has no writable driver <%s>",
                     job->job_path, job->format);
        goto fail;
    }
    /* The DEM and the domain. */
    if ((st = rp_raster_read_dem(dem, job->band, o->max_cells, &r.dem_v, &r.valid, &r.ref, &err)))
        goto fail;
    if (r.ref.note[0])
        run_log(o, 1, "note: %s", r.ref.note);
    /* an open edge: sand's boundary is where the DEM ends (h = h0 on the
     * outer faces); water's edge cells drain completely (grid.h) */
    int edge = job->boundary != RP_BOUNDARY_OPEN       ? RP_EDGE_CLOSED
               : job->material == RP_MATERIAL_SAND ? RP_EDGE_FACES
                                                   : RP_EDGE_OUTLET_CELLS;
    if ((st = rp_domain_init(&r.dom, &r.ref.g, r.dem_v, r.valid, edge,
                             job->nodata == RP_NODATA_OUTLET, &err))) {
        rp_error_prefix(&err, "DEM <%s>", dem);
        goto fail;
    }
    const rp_grid *g = &r.dom.g;
    size_t n = rp_ncells(g);
    if ((st = rp_sources_init(&r.src, job, &r.dom, &r.ref, &err)))
        goto fail;
    /* The reference of output.compare_with, read and checked now so that
     * a bad one fails before the run, not after it. */
    if (job->compare_with) {
        rp_compare_kind kind = rp_compare_guess_kind(job->compare_with, 0);
        if (kind == RP_KIND_AUTO)
            kind = RP_KIND_DEPTH;
        if ((st = rp_compare_input_read(job->compare_with, kind, NULL, 0, o->max_cells,
                                        &r.cmp_ref, &err))) {
            rp_error_prefix(&err, "%s: output.compare_with", job->job_path);
            goto fail;
        }
        r.have_cmp = 1;
        char why[1024];
        if (!rp_compare_same_grid(&r.cmp_ref.ref, &r.ref, why, sizeof why, NULL, 0)) {
            st = rp_fail(&err, RP_ERR_INPUT, "%s: output.compare_with <%s> is not on the DEM's grid: %s",
                         job->job_path, job->compare_with, why);
            goto fail;
        }
    }
    /* The output folder, once the inputs are known to be good. */
    if ((st = rp_outdir_open(&r.out, out_dir, o->resume, &err)))
        goto fail;

    /* The method.  auto: direct for water, because alg does not yet match
     * the exact step on the spill scenes (README, "Limits"); sand has no
     * exact step and always runs alg (sand.c), in the formulation the
     * support allows (decided by rp_sand_create, reported below). */
    const int sand = job->material == RP_MATERIAL_SAND;
    const double gamma = sand ? tan(job->repose_angle_deg * M_PI / 180.0) : 0.0;
    if (job->solver.method == RP_METHOD_ALG || sand)
        method = "alg";
    if (sand && job->solver.method == RP_METHOD_AUTO)
        snprintf(reason, sizeof reason,
                 "auto: sand (gamma = %g) has no exact step; alg is the seed's augmented "
                 "Lagrangian", gamma);
    else if (job->solver.method == RP_METHOD_AUTO)
        snprintf(reason, sizeof reason,
                 "auto: water (gamma = 0) has an exact step, fill and spill; alg does not yet "
                 "match it at spill steps, so auto takes direct");
    char formulation[1024];
    snprintf(formulation, sizeof formulation, "%s",
             !strcmp(method, "direct")
                 ? "water: fill and spill (the exact step), no friction variables, no iteration"
                 : "water: q, h, zeta with multipliers lambda, mu1, mu2 and the r4 anti-swirl "
                   "term; no p, no nu, no constraint (14)");
    run_log(o, 0, "DEM <%s> %d x %d cells of %g x %g m (%zu active, %zu outlet, %zu wall)", dem,
            g->nx, g->ny, g->dx, g->dy, r.dom.n_active, r.dom.n_outlet, r.dom.n_wall);

    size_t nfx = rp_nfx(g), nfy = rp_nfy(g);
    r.h = malloc(n * sizeof *r.h);
    r.h_prev = malloc(n * sizeof *r.h_prev);
    r.w = malloc(n * sizeof *r.w);
    r.input = malloc(n * sizeof *r.input);
    r.depth = malloc(n * sizeof *r.depth);
    r.qx = calloc(nfx, sizeof *r.qx);
    r.qy = calloc(nfy, sizeof *r.qy);
    r.f1 = malloc(n * sizeof *r.f1);
    r.f2 = malloc(n * sizeof *r.f2);
    r.f3 = malloc(n * sizeof *r.f3);
    r.labels = calloc(n, sizeof *r.labels);
    if (!r.h || !r.h_prev || !r.w || !r.input || !r.depth || !r.qx || !r.qy || !r.f1 || !r.f2 ||
        !r.f3 || !r.labels) {
        st = rp_fail(&err, RP_ERR_INTERNAL, "out of memory for a %d x %d grid", g->nx, g->ny);
        goto fail;
    }
    memcpy(r.h, r.dom.h0, n * sizeof *r.h);
    const char *form_name = NULL;
    size_t n_steep = 0;
    double max_slope = 0.0;
    if (sand) {
        rp_sand_params p = {.gamma = gamma, .r1 = job->solver.r1, .r2 = job->solver.r2,
                            .r3 = job->solver.r3, .theta = job->solver.theta,
                            .omega = job->solver.omega, .tolerance = job->solver.tolerance,
                            .max_iterations = job->solver.max_iterations,
                            .formulation = (rp_sand_formulation)job->solver.formulation,
                            .flat_threshold_m = job->lake_threshold_m};
        if ((st = rp_sand_create(&r.sand, &r.dom, &p, &err))) {
            /* the solver's invalid arguments are the job's solver values */
            if (st == RP_ERR_INPUT) {
                st = err.code = RP_ERR_JOB;
                rp_error_prefix(&err, "%s: solver", job->job_path);
            }
            goto fail;
        }
        rp_sand_support(r.sand, &n_steep, &max_slope);
        rp_sand_formulation fu = rp_sand_formulation_used(r.sand);
        form_name = rp_formulation_name((int)fu);
        const char *what =
            fu == RP_SAND_REDUCED
                ? "q and p with multiplier nu; h from mass conservation (eq. 8); no zeta, no "
                  "constraints (11)-(13), (16)"
            : fu == RP_SAND_FULL
                ? "q, p, h, zeta with multipliers lambda, mu1, mu2, nu: eqs. (10)-(21)"
            : fu == RP_SAND_QVI
                ? "q and p with multiplier nu, h from mass conservation; bare steep faces "
                  "bounded by their own slope, a fixed point of convex projections (Prigozhin)"
                : "q, p, h with multipliers lambda, nu and h >= h0; without the downhill "
                  "constraints (12)-(13) and zeta";
        const char *why =
            job->solver.formulation != RP_SAND_AUTO ? "asked for in the job"
            : n_steep ? "auto: part of the support is steeper than gamma"
                      : "auto: the support is nowhere steeper than gamma";
        snprintf(formulation, sizeof formulation,
                 "sand, gamma = %g: %s formulation (%s): %s; support steeper than gamma on %zu "
                 "of %zu active cells (steepest %.3g)",
                 gamma, form_name, why, what, n_steep, r.dom.n_active, max_slope);
        if (fu == RP_SAND_FULL)
            run_log(o, 1, "note: the full formulation (12)-(13) often stops short of "
                    "convergence (README, \"Sand\"); formulation: qvi converges on steep "
                    "supports");
        r.n_state = rp_sand_state_size(r.sand);
        if (!(r.state = malloc(r.n_state * sizeof *r.state))) {
            st = rp_fail(&err, RP_ERR_INTERNAL, "out of memory for the solver state");
            goto fail;
        }
    } else if (!strcmp(method, "direct")) {
        if ((st = rp_direct_create(&r.direct, &r.dom, &err)))
            goto fail;
    } else {
        rp_alg_params p = {.r1 = job->solver.r1, .r2 = job->solver.r2, .r3 = job->solver.r3,
                           .r4 = job->solver.r4, .theta = job->solver.theta,
                           .omega = job->solver.omega, .tolerance = job->solver.tolerance,
                           .max_iterations = job->solver.max_iterations,
                           .flat_threshold_m = job->lake_threshold_m};
        if ((st = rp_alg_create(&r.alg, &r.dom, &p, &err)))
            goto fail;
        r.n_state = rp_alg_state_size(r.alg);
        if (r.n_state && !(r.state = malloc(r.n_state * sizeof *r.state))) {
            st = rp_fail(&err, RP_ERR_INTERNAL, "out of memory for the solver state");
            goto fail;
        }
    }

    run_log(o, 0, "method %s (%s); formulation: %s", method, reason, formulation);

    /* The provenance text: the resolved job. */
    yaml = rp_job_to_yaml(job);
    if (!yaml) {
        st = rp_fail(&err, RP_ERR_INTERNAL, "cannot print the resolved job");
        goto fail;
    }

    /* Where the loop starts: at 0, or where the checkpoint left off. */
    char path[4400], ckpt[4400];
    rp_outdir_path(&r.out, "series.h5", path, sizeof path);
    rp_outdir_path(&r.out, "checkpoint.h5", ckpt, sizeof ckpt);
    rp_checkpoint_meta cm;
    memset(&cm, 0, sizeof cm);
    cm.next_out_s = job->output_every_s;
    if (o->resume) {
        if ((st = rp_checkpoint_read(ckpt, yaml, method, &cm, r.h, n, r.state, r.n_state, &err)))
            goto fail;
        if (r.alg && (st = rp_alg_state_set(r.alg, r.state, &err)))
            goto fail;
        if (r.sand && (st = rp_sand_state_set(r.sand, r.state, &err)))
            goto fail;
        if ((st = rp_series_reopen(&r.series, path, &r.ref, cm.step, cm.snapshots, &err)))
            goto fail;
        wall_before = cm.wall_seconds;
        run_log(o, 0, "resuming at step %ld (t = %g s) from <%s>", cm.step, cm.t_s, ckpt);
    } else if ((st = rp_series_create(&r.series, path, &r.ref, yaml, method, REPOSE_VERSION,
                                      &err)))
        goto fail;

    /* The time loop; for sand, the support's quicklook first (t = 0). */
    if (sand && !o->resume && (st = quicklook(&r, 0, &err)))
        goto fail;
    const double area = g->dx * g->dy;
    long nsteps = (long)ceil(job->end_s / job->step_s - 1e-9);
    double t = cm.t_s, stored = 0.0, mass_err = 0.0;
    lake_stats ls = {0, 0, 0};
    for (long k = cm.step + 1; k <= nsteps; k++) {
        double t0s = now_s();
        double t1 = k == nsteps ? job->end_s : fmin(job->end_s, k * job->step_s);
        double dt = t1 - t;
        rp_sources_rate(&r.src, t, t1, r.w);
        double vin_step = 0.0;
        for (size_t c = 0; c < n; c++) {
            r.input[c] = r.dom.type[c] == RP_CELL_WALL ? 0.0 : r.w[c] * dt * area;
            vin_step += r.input[c];
        }
        memcpy(r.h_prev, r.h, n * sizeof *r.h);
        rp_step_report rep;
        memset(&rep, 0, sizeof rep);
        int snapshot = t1 >= cm.next_out_s * (1.0 - 1e-12) || k == nsteps;
        if (r.direct) {
            if ((st = rp_direct_step(r.direct, r.h, r.input, &rep.volume_out_m3, &err)))
                goto fail;
            rep.converged = 1;
            if (snapshot && (st = rp_direct_flux(r.direct, dt, r.qx, r.qy, &err)))
                goto fail;
        } else {
            st = r.sand ? rp_sand_step(r.sand, dt, r.h_prev, r.w, r.h, r.qx, r.qy, &rep, &err)
                        : rp_alg_step(r.alg, dt, r.h_prev, r.w, r.h, r.qx, r.qy, &rep, &err);
            if (st == RP_ERR_NUMERIC || rep.nonfinite) {
                st = rp_fail(&err, RP_ERR_NUMERIC,
                             "step %ld (t = %g s): NaN or Inf at iteration %d; no output written (%s)",
                             k, t1, rep.nonfinite_iteration, err.msg);
                goto fail;
            }
            if (st)
                goto fail;
        }
        size_t bad;
        if (has_nonfinite(r.h, n, &bad)) {
            st = rp_fail(&err, RP_ERR_NUMERIC,
                         "step %ld (t = %g s): NaN or Inf in h at cell (column %zu, row %zu from "
                         "the south); no output written",
                         k, t1, bad % (size_t)g->nx, bad / (size_t)g->nx);
            goto fail;
        }
        cm.volume_in += vin_step;
        cm.volume_out += rep.volume_out_m3;
        stored = 0.0;
        for (size_t c = 0; c < n; c++)
            if (r.dom.type[c] == RP_CELL_ACTIVE)
                stored += (r.h[c] - r.dom.h0[c]) * area;
        mass_err = cm.volume_in > 0.0 ? (cm.volume_in - stored - cm.volume_out) / cm.volume_in : 0.0;
        if (fabs(mass_err) > cm.mass_error_max_abs)
            cm.mass_error_max_abs = fabs(mass_err);
        if (sand) { /* a pile has no lakes: depth is its thickness */
            for (size_t c = 0; c < n; c++)
                r.depth[c] = r.dom.type[c] == RP_CELL_ACTIVE ? r.h[c] - r.dom.h0[c] : 0.0;
        } else if ((st = lakes_of(&r.dom, r.h, job->lake_threshold_m, r.labels, r.depth, &ls,
                                  &err)))
            goto fail;
        cm.iterations_total += rep.iterations;
        if (rep.iterations > cm.iterations_max)
            cm.iterations_max = rep.iterations;
        double wall = now_s() - t0s;
        if (r.direct)
            run_log(o, o->progress ? -1 : 0, "step %ld/%ld t=%gs in=%.6gm3 stored=%.6gm3 out=%.6gm3 "
                    "mass_error=%.2e lakes=%d (%.3fs)", k, nsteps, t1, cm.volume_in, stored,
                    cm.volume_out, mass_err, ls.count, wall);
        else if (sand)
            run_log(o, o->progress ? -1 : 0,
                    "step %ld/%ld t=%gs iterations=%d inner=%ld criterion=%.3g split=%.3g "
                    "repose=%.3g mass_residual=%.3gm downhill=%.3g in=%.6gm3 stored=%.6gm3 "
                    "out=%.6gm3 mass_error=%.2e (%.3fs)",
                    k, nsteps, t1, rep.iterations, rep.inner_iterations, rep.criterion,
                    rep.split_residual, rep.repose_residual, rep.mass_residual_m,
                    rep.downhill_residual, cm.volume_in, stored, cm.volume_out, mass_err, wall);
        else
            run_log(o, o->progress ? -1 : 0,
                    "step %ld/%ld t=%gs iterations=%d inner=%ld criterion=%.3g mass_residual=%.3gm "
                    "uphill=%.3g in=%.6gm3 stored=%.6gm3 out=%.6gm3 mass_error=%.2e lakes=%d (%.3fs)",
                    k, nsteps, t1, rep.iterations, rep.inner_iterations, rep.criterion,
                    rep.mass_residual_m, rep.uphill_residual, cm.volume_in, stored, cm.volume_out,
                    mass_err, ls.count, wall);
        if (!rep.converged) {
            cm.steps_not_converged++;
            char why[256];
            if (sand)
                snprintf(why, sizeof why,
                         "criterion %.3g, split %.3g, repose %.3g, mass residual %.3g m, "
                         "downhill %.3g", rep.criterion, rep.split_residual, rep.repose_residual,
                         rep.mass_residual_m, rep.downhill_residual);
            else
                snprintf(why, sizeof why, "criterion %.3g, mass residual %.3g m, uphill %.3g",
                         rep.criterion, rep.mass_residual_m, rep.uphill_residual);
            if (job->solver.fail_on_no_convergence) {
                st = rp_fail(&err, RP_ERR_NOCONV,
                             "step %ld (t = %g s) did not converge in %d iterations (%s); "
                             "on_no_convergence: fail", k, t1, rep.iterations, why);
                goto fail;
            }
            run_log(o, 1, "warning: step %ld (t = %g s) did not converge in %d iterations (%s)",
                    k, t1, rep.iterations, why);
        }
        rp_step_record rec = {t1, cm.volume_in, stored, cm.volume_out, mass_err, ls.area,
                              ls.count, rep.iterations, rep.criterion, wall};
        if ((st = rp_series_append_step(r.series, &rec, &err)))
            goto fail;
        if (snapshot) {
            for (size_t c = 0; c < n; c++)
                r.f1[c] = (float)r.depth[c];
            cell_flux(g, r.qx, r.qy, r.f2, r.f3, NULL);
            if ((st = rp_series_append_fields(r.series, t1, r.f1, r.f2, r.f3, &err)))
                goto fail;
            cm.snapshots++;
            if (sand && (st = quicklook(&r, cm.snapshots, &err)))
                goto fail;
            while (cm.next_out_s <= t1 * (1.0 + 1e-12))
                cm.next_out_s += job->output_every_s;
        }
        t = t1;
        cm.step = k;
        cm.t_s = t1;
        progress(o, k, nsteps, now_s() - t_start);
        if (*o->stop && k < nsteps) {
            /* Stop here, at the end of a step: the checkpoint holds all a
             * resumed run needs to continue as if never stopped. */
            cm.wall_seconds = wall_before + now_s() - t_start;
            if (r.alg)
                rp_alg_state_get(r.alg, r.state);
            if (r.sand)
                rp_sand_state_get(r.sand, r.state);
            rp_status s2 = rp_series_close(r.series, &err);
            r.series = NULL;
            if (s2 == RP_OK)
                s2 = rp_checkpoint_write(ckpt, &cm, yaml, method, r.h, n, r.state, r.n_state, &err);
            if (s2 != RP_OK) {
                st = s2;
                goto fail;
            }
            keep_stage = 1;
            st = rp_fail(&err, RP_ERR_INTERRUPTED,
                         "stopped by signal %d after step %ld of %ld (t = %g s); checkpoint "
                         "written; `repose run %s --resume` continues", (int)*o->stop, k, nsteps,
                         t1, job->job_path);
            goto fail;
        }
    }
    st = rp_series_close(r.series, &err);
    r.series = NULL;
    if (st)
        goto fail;
    if ((st = write_rasters(&r, method, &err)))
        goto fail;

    char *cmp_json = NULL;
    if (r.have_cmp) {
        rp_compare_input cand;
        rp_compare_report rep;
        rp_compare_opts co = {.threshold_m = job->lake_threshold_m, .connectivity = 4};
        for (size_t c = 0; c < n; c++)
            r.depth[c] = r.valid[c] ? r.h[c] - r.dom.h0[c] : NAN;
        if ((st = rp_compare_input_from_arrays("this run's depth", &r.ref, r.depth, r.valid, &cand,
                                               &err)))
            goto fail;
        st = rp_compare_inputs(&r.cmp_ref, &cand, 0, &co, &rep, &err);
        if (st == RP_OK) {
            cmp_json = rp_compare_report_json(&rep, &r.cmp_ref, &cand, 20);
            run_log(o, 0, "compared with <%s>: IoU %.6f, precision %.6f, recall %.6f",
                    job->compare_with, rep.lakes.iou, rep.lakes.precision, rep.lakes.recall);
            rp_compare_report_free(&rep);
        }
        rp_compare_input_free(&cand);
        if (st)
            goto fail;
    }
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    rp_summary sm;
    memset(&sm, 0, sizeof sm);
    sm.compare_json = cmp_json;
    sm.version = REPOSE_VERSION;
    sm.method = method;
    sm.method_reason = reason;
    sm.formulation = formulation;
    sm.formulation_name = form_name;
    sm.steep_cells = (long)n_steep;
    sm.max_support_slope = max_slope;
    if (sand) {
        sm.pile_volume_m3 = stored; /* the last step's stored volume is the pile */
        for (size_t c = 0; c < n; c++)
            if (r.dom.type[c] == RP_CELL_ACTIVE)
                sm.pile_height_max_m = fmax(sm.pile_height_max_m, r.h[c] - r.dom.h0[c]);
    }
    sm.exit_status = 0;
    sm.status_message = "";
    sm.nx = g->nx;
    sm.ny = g->ny;
    sm.dx = g->dx;
    sm.dy = g->dy;
    sm.steps = nsteps;
    sm.t_end_s = t;
    sm.volume_in = cm.volume_in;
    sm.volume_stored = stored;
    sm.volume_out = cm.volume_out;
    sm.mass_error_final = mass_err;
    sm.mass_error_max_abs = cm.mass_error_max_abs;
    sm.lake_count = ls.count;
    sm.lake_area_m2 = ls.area;
    sm.lake_volume_m3 = ls.volume;
    sm.iterations_total = cm.iterations_total;
    sm.iterations_max = cm.iterations_max;
    sm.steps_not_converged = cm.steps_not_converged;
    sm.wall_seconds = wall_before + now_s() - t_start;
    sm.warnings = (const char *const *)job->warnings;
    sm.n_warnings = job->n_warnings;
    rp_outdir_path(&r.out, "summary.json", path, sizeof path);
    st = rp_summary_write(path, job, &sm, &err);
    free(cmp_json);
    if (st)
        goto fail;
    if (o->resume)
        unlink(ckpt);
    if ((st = rp_outdir_commit(&r.out, &err)))
        goto fail;
    run_log(o, 0,
            "done: %ld steps, in %.6g m3, stored %.6g m3, out %.6g m3, max |mass error| %.2e, "
            "%d lakes (%.6g m2, %.6g m3), %ld iterations, %ld steps not converged, %.3f s, peak "
            "memory %ld kB; outputs in <%s>",
            nsteps, cm.volume_in, stored, cm.volume_out, cm.mass_error_max_abs, ls.count, ls.area,
            ls.volume, cm.iterations_total, cm.steps_not_converged, sm.wall_seconds, ru.ru_maxrss,
            out_dir);
    res->status = RP_OK;
    res->lake_count = ls.count;
    res->lake_area_m2 = ls.area;
    res->lake_volume_m3 = ls.volume;
    res->mass_error_max_abs = cm.mass_error_max_abs;
    res->iterations = cm.iterations_total;
    res->wall_seconds = sm.wall_seconds;
    free(yaml);
    run_state_free(&r, 0);
    return RP_OK;

fail:
    run_log(o, 1, "error: %s", err.msg);
    if (st == RP_ERR_INTERRUPTED)
        run_log(o, 1, "interrupted (exit %d); the previous outputs are untouched", st);
    else
        run_log(o, 1, "run failed (exit %d, %s); no output of this run was put in place", st,
                rp_status_name(st));
    res->status = st;
    snprintf(res->message, sizeof res->message, "%s", err.msg);
    res->wall_seconds = now_s() - t_start;
    free(yaml);
    /* a resumable stop keeps the staging folder; so does a failed resume */
    run_state_free(&r, keep_stage || (o->resume && st != RP_ERR_LOCKED && st != RP_OK));
    return st;
}
