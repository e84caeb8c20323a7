/* cmd_run.c - the `run` and `validate` verbs: the recipe of a run.
 *
 * run reads like the recipe: load and check the job; check the output
 * driver before any raster is opened; read the DEM and build the domain;
 * lay the sources; choose the method; step through time, checking mass and
 * finiteness every step; write the rasters, the series and summary.json
 * into a staging folder inside output.dir; and only when everything is
 * complete and closed rename it into place, summary.json last.  A failed
 * run removes its staging folder and leaves what was there before intact.
 */
#define _GNU_SOURCE
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "repose/alg.h"
#include "repose/cmd.h"
#include "repose/direct.h"
#include "repose/fill.h"
#include "repose/job.h"
#include "repose/outdir.h"
#include "repose/raster.h"
#include "repose/series.h"
#include "repose/sources.h"
#include "repose/summary.h"

typedef struct {
    int quiet;
    FILE *log;
} run_log;

static void stamp(char *buf, size_t n)
{
    time_t t = time(NULL);
    struct tm tm;
    gmtime_r(&t, &tm);
    strftime(buf, n, "%Y-%m-%dT%H:%M:%SZ", &tm);
}

/* One log line: to stderr unless quiet, and to the log file if any.
 * Warnings and errors are printed even when quiet. */
static void logf_(run_log *lg, int always, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void logf_(run_log *lg, int always, const char *fmt, ...)
{
    char ts[32], line[4096];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    stamp(ts, sizeof ts);
    if (always || !lg->quiet)
        fprintf(stderr, "%s repose: %s\n", ts, line);
    if (lg->log) {
        fprintf(lg->log, "%s repose: %s\n", ts, line);
        fflush(lg->log);
    }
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

static void usage_run(FILE *f)
{
    fprintf(f, "usage: repose run JOB.yaml [--quiet] [--log FILE] [--max-cells N]\n");
}

typedef struct {
    rp_job job;
    rp_georef ref;
    rp_domain dom;
    rp_sources src;
    rp_direct *direct;
    rp_alg *alg;
    rp_series *series;
    double *dem, *h, *h_prev, *w, *input, *qx, *qy, *depth;
    uint8_t *valid;
    float *f1, *f2, *f3;
    int32_t *labels;
    rp_outdir out;
} run_state;

static void run_state_free(run_state *r)
{
    if (r->series) {
        rp_error e;
        rp_series_close(r->series, &e);
    }
    rp_direct_free(r->direct);
    rp_alg_free(r->alg);
    rp_sources_free(&r->src);
    rp_domain_free(&r->dom);
    rp_georef_free(&r->ref);
    free(r->dem);
    free(r->valid);
    free(r->h);
    free(r->h_prev);
    free(r->w);
    free(r->input);
    free(r->qx);
    free(r->qy);
    free(r->depth);
    free(r->f1);
    free(r->f2);
    free(r->f3);
    free(r->labels);
    rp_outdir_discard(&r->out);
    rp_job_free(&r->job);
}

/* Write the final rasters into the staging folder. */
static rp_status write_rasters(run_state *r, const char *method, rp_error *err)
{
    const rp_job *job = &r->job;
    const rp_grid *g = &r->dom.g;
    size_t n = rp_ncells(g);
    const char *ext = rp_format_ext(job->format);
    float nod = (float)(r->ref.has_nodata ? r->ref.nodata : -9999.0);
    rp_meta_item meta[3] = {{"REPOSE_VERSION", REPOSE_VERSION},
                            {"REPOSE_JOB", job->job_path},
                            {"REPOSE_METHOD", method}};
    char path[4200];
    rp_status st;
    if (job->rasters & RP_RASTER_DEPTH) {
        for (size_t k = 0; k < n; k++)
            r->f1[k] = r->valid[k] ? (float)(r->h[k] - r->dom.h0[k]) : nod;
        const void *b[1] = {r->f1};
        const char *nm[1] = {"depth"};
        snprintf(path, sizeof path, "%s/depth.%s", r->out.stage, ext);
        if ((st = rp_raster_write(path, job->format, &r->ref, RP_BAND_FLOAT32, 1, b, nm, meta, 3,
                                  nod, r->ref.has_nodata, err)))
            return st;
    }
    if (job->rasters & RP_RASTER_SURFACE) {
        for (size_t k = 0; k < n; k++)
            r->f1[k] = r->valid[k] ? (float)r->h[k] : nod;
        const void *b[1] = {r->f1};
        const char *nm[1] = {"surface"};
        snprintf(path, sizeof path, "%s/surface.%s", r->out.stage, ext);
        if ((st = rp_raster_write(path, job->format, &r->ref, RP_BAND_FLOAT32, 1, b, nm, meta, 3,
                                  nod, r->ref.has_nodata, err)))
            return st;
    }
    if (job->rasters & RP_RASTER_FLUX) {
        cell_flux(g, r->qx, r->qy, r->f1, r->f2, r->f3);
        const void *b[3] = {r->f1, r->f2, r->f3};
        const char *nm[3] = {"flux_x (east, m2/s)", "flux_y (north, m2/s)", "flux magnitude (m2/s)"};
        snprintf(path, sizeof path, "%s/flux.%s", r->out.stage, ext);
        int nb = strcmp(job->format, "AAIGrid") == 0 ? 1 : 3;
        if (nb == 1) {
            /* ESRI ASCII holds one band: write the magnitude there and the
             * components beside it. */
            const void *m[1] = {r->f3};
            if ((st = rp_raster_write(path, job->format, &r->ref, RP_BAND_FLOAT32, 1, m, nm + 2,
                                      meta, 3, 0, 0, err)))
                return st;
            snprintf(path, sizeof path, "%s/flux_x.%s", r->out.stage, ext);
            if ((st = rp_raster_write(path, job->format, &r->ref, RP_BAND_FLOAT32, 1, b, nm, meta, 3,
                                      0, 0, err)))
                return st;
            snprintf(path, sizeof path, "%s/flux_y.%s", r->out.stage, ext);
            if ((st = rp_raster_write(path, job->format, &r->ref, RP_BAND_FLOAT32, 1, b + 1, nm + 1,
                                      meta, 3, 0, 0, err)))
                return st;
        } else if ((st = rp_raster_write(path, job->format, &r->ref, RP_BAND_FLOAT32, 3, b, nm, meta,
                                         3, 0, 0, err)))
            return st;
    }
    if (job->rasters & RP_RASTER_LAKES) {
        const void *b[1] = {r->labels};
        const char *nm[1] = {"lake label (0 = none)"};
        snprintf(path, sizeof path, "%s/lakes.%s", r->out.stage, ext);
        if ((st = rp_raster_write(path, job->format, &r->ref, RP_BAND_INT32, 1, b, nm, meta, 3, 0, 0,
                                  err)))
            return st;
    }
    return RP_OK;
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

int rp_cmd_run(int argc, char **argv)
{
    run_log lg = {0, NULL};
    const char *job_path = NULL, *log_path = NULL;
    size_t max_cells = RP_DEFAULT_MAX_CELLS;
    for (int a = 1; a < argc; a++) {
        if (!strcmp(argv[a], "--quiet"))
            lg.quiet = 1;
        else if (!strcmp(argv[a], "--log") && a + 1 < argc)
            log_path = argv[++a];
        else if (!strcmp(argv[a], "--max-cells") && a + 1 < argc) {
            char *end;
            double v = strtod(argv[++a], &end);
            if (*end || !(v >= 1)) {
                fprintf(stderr, "repose run: --max-cells wants a positive number, not <%s>\n", argv[a]);
                return RP_ERR_USAGE;
            }
            max_cells = (size_t)v;
        } else if (!strcmp(argv[a], "-h") || !strcmp(argv[a], "--help")) {
            usage_run(stdout);
            return RP_OK;
        } else if (argv[a][0] == '-' || job_path) {
            fprintf(stderr, "repose run: unexpected argument <%s>\n", argv[a]);
            usage_run(stderr);
            return RP_ERR_USAGE;
        } else
            job_path = argv[a];
    }
    if (!job_path) {
        usage_run(stderr);
        return RP_ERR_USAGE;
    }
    if (log_path && !(lg.log = fopen(log_path, "a"))) {
        fprintf(stderr, "repose run: cannot open log file <%s>: %s\n", log_path, strerror(errno));
        return RP_ERR_OUTPUT;
    }

    run_state r;
    memset(&r, 0, sizeof r);
    rp_error err = {RP_OK, ""};
    rp_status st = RP_OK;
    double t_start = now_s();
    rp_summary sm;
    memset(&sm, 0, sizeof sm);
    char reason[512] = "asked for in the job";
    const char *method = "direct";

    if ((st = rp_job_load(job_path, &r.job, &err)) != RP_OK)
        goto fail;
    rp_job *job = &r.job;
    for (size_t k = 0; k < job->n_warnings; k++)
        logf_(&lg, 1, "warning: %s", job->warnings[k]);
    if (job->material == RP_MATERIAL_SAND) {
        st = rp_fail(&err, RP_ERR_JOB,
                     "%s: material: sand is not supported yet (the sand solver is a separate issue); "
                     "only water jobs run", job_path);
        goto fail;
    }
    if (!rp_raster_driver_ok(job->format)) {
        st = rp_fail(&err, RP_ERR_JOB, "%s: output.format: GDAL has no writable driver <%s>",
                     job_path, job->format);
        goto fail;
    }

    /* The DEM and the domain. */
    if ((st = rp_raster_read_dem(job->dem, job->band, max_cells, &r.dem, &r.valid, &r.ref, &err)))
        goto fail;
    if (r.ref.note[0])
        logf_(&lg, 1, "note: %s", r.ref.note);
    if ((st = rp_domain_init(&r.dom, &r.ref.g, r.dem, r.valid, job->boundary == RP_BOUNDARY_OPEN,
                             job->nodata == RP_NODATA_OUTLET, &err))) {
        rp_error_prefix(&err, "DEM <%s>", job->dem);
        goto fail;
    }
    const rp_grid *g = &r.dom.g;
    size_t n = rp_ncells(g);
    if ((st = rp_sources_init(&r.src, job, &r.dom, &r.ref, &err)))
        goto fail;

    /* The method.  auto: direct for water, because alg does not yet
     * match the exact step on the spill scenes (README, "Limits"). */
    if (job->solver.method == RP_METHOD_ALG)
        method = "alg";
    else if (job->solver.method == RP_METHOD_AUTO)
        snprintf(reason, sizeof reason,
                 "auto: water (gamma = 0) has an exact step, fill and spill; alg does not yet match "
                 "it at spill steps, so auto takes direct");
    logf_(&lg, 0, "job <%s>: DEM <%s> %d x %d cells of %g x %g m (%zu active, %zu outlet, %zu wall)",
          job_path, job->dem, g->nx, g->ny, g->dx, g->dy, r.dom.n_active, r.dom.n_outlet,
          r.dom.n_wall);
    logf_(&lg, 0, "method %s (%s); formulation: %s", method, reason,
          !strcmp(method, "direct") ? "water: fill and spill, no friction variables, no iteration"
                                    : "water: q, h, zeta with lambda, mu1, mu2; no p, no nu, no (14)");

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
    if (!strcmp(method, "direct")) {
        if ((st = rp_direct_create(&r.direct, &r.dom, &err)))
            goto fail;
    } else {
        rp_alg_params p = {.r1 = job->solver.r1, .r2 = job->solver.r2, .r3 = job->solver.r3,
                           .r4 = job->solver.r4, .theta = job->solver.theta,
                           .omega = job->solver.omega, .tolerance = job->solver.tolerance,
                           .max_iterations = job->solver.max_iterations,
                           .lake_threshold_m = job->lake_threshold_m};
        if ((st = rp_alg_create(&r.alg, &r.dom, &p, &err)))
            goto fail;
    }

    /* Staging folder for outputs inside output.dir. */
    if ((st = rp_outdir_open(&r.out, job->output_dir, &err)))
        goto fail;
    char *yaml = rp_job_to_yaml(job);
    char spath[4200];
    rp_outdir_path(&r.out, "series.h5", spath, sizeof spath);
    st = rp_series_create(&r.series, spath, &r.ref, yaml ? yaml : "", method, REPOSE_VERSION, &err);
    free(yaml);
    if (st)
        goto fail;

    /* The time loop. */
    const double area = g->dx * g->dy;
    long nsteps = (long)ceil(job->end_s / job->step_s - 1e-9);
    double t = 0.0, next_out = job->output_every_s;
    double vin = 0.0, vout = 0.0, stored = 0.0, max_err = 0.0, mass_err = 0.0;
    long it_total = 0, not_conv = 0;
    int it_max = 0;
    lake_stats ls = {0, 0, 0};
    int have_flux = 0;
    for (long k = 1; k <= nsteps; k++) {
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
        int snapshot = t1 >= next_out * (1.0 - 1e-12) || k == nsteps;
        if (r.direct) {
            if ((st = rp_direct_step(r.direct, r.h, r.input, &rep.volume_out_m3, &err)))
                goto fail;
            rep.converged = 1;
            have_flux = 0;
            if (snapshot || (k == nsteps && (job->rasters & RP_RASTER_FLUX))) {
                if ((st = rp_direct_flux(r.direct, dt, r.qx, r.qy, &err)))
                    goto fail;
                have_flux = 1;
            }
        } else {
            st = rp_alg_step(r.alg, dt, r.h_prev, r.w, r.h, r.qx, r.qy, &rep, &err);
            if (st == RP_ERR_NUMERIC || rep.nonfinite) {
                st = rp_fail(&err, RP_ERR_NUMERIC,
                             "step %ld (t = %g s): NaN or Inf at iteration %d; no output written "
                             "(%s)", k, t1, rep.nonfinite_iteration, err.msg);
                goto fail;
            }
            if (st)
                goto fail;
            have_flux = 1;
        }
        size_t bad;
        if (has_nonfinite(r.h, n, &bad)) {
            st = rp_fail(&err, RP_ERR_NUMERIC, "step %ld (t = %g s): NaN or Inf in h at cell (%zu, %zu)",
                         k, t1, bad % (size_t)g->nx, bad / (size_t)g->nx);
            goto fail;
        }
        vin += vin_step;
        vout += rep.volume_out_m3;
        stored = 0.0;
        for (size_t c = 0; c < n; c++)
            if (r.dom.type[c] == RP_CELL_ACTIVE)
                stored += (r.h[c] - r.dom.h0[c]) * area;
        mass_err = vin > 0.0 ? (vin - stored - vout) / vin : 0.0;
        if (fabs(mass_err) > max_err)
            max_err = fabs(mass_err);
        if ((st = lakes_of(&r.dom, r.h, job->lake_threshold_m, r.labels, r.depth, &ls, &err)))
            goto fail;
        it_total += rep.iterations;
        if (rep.iterations > it_max)
            it_max = rep.iterations;
        double wall = now_s() - t0s;
        logf_(&lg, 0,
              "step %ld/%ld t=%gs iterations=%d inner=%ld criterion=%.3g mass_residual=%.3gm "
              "uphill=%.3g in=%.6gm3 stored=%.6gm3 out=%.6gm3 mass_error=%.2e lakes=%d (%.3fs)",
              k, nsteps, t1, rep.iterations, rep.inner_iterations, rep.criterion,
              rep.mass_residual_m, rep.uphill_residual,
              vin, stored, vout, mass_err, ls.count, wall);
        if (!rep.converged) {
            not_conv++;
            if (job->solver.fail_on_no_convergence) {
                st = rp_fail(&err, RP_ERR_NOCONV,
                             "step %ld (t = %g s) did not converge in %d iterations (criterion %.3g, "
                             "mass residual %.3g m, uphill %.3g); on_no_convergence: fail",
                             k, t1, rep.iterations, rep.criterion, rep.mass_residual_m,
                             rep.uphill_residual);
                goto fail;
            }
            logf_(&lg, 1,
                  "warning: step %ld (t = %g s) did not converge in %d iterations (criterion %.3g, "
                  "mass residual %.3g m, uphill %.3g)",
                  k, t1, rep.iterations, rep.criterion, rep.mass_residual_m, rep.uphill_residual);
        }
        rp_step_record rec = {t1, vin, stored, vout, mass_err, ls.area, ls.count, rep.iterations,
                              rep.criterion, wall};
        if ((st = rp_series_append_step(r.series, &rec, &err)))
            goto fail;
        if (snapshot) {
            for (size_t c = 0; c < n; c++)
                r.f1[c] = (float)r.depth[c];
            cell_flux(g, r.qx, r.qy, r.f2, r.f3, NULL);
            if ((st = rp_series_append_fields(r.series, t1, r.f1, r.f2, r.f3, &err)))
                goto fail;
            while (next_out <= t1 * (1.0 + 1e-12))
                next_out += job->output_every_s;
        }
        t = t1;
    }
    (void)have_flux;
    st = rp_series_close(r.series, &err);
    r.series = NULL;
    if (st)
        goto fail;
    if ((st = write_rasters(&r, method, &err)))
        goto fail;

    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    sm.version = REPOSE_VERSION;
    sm.method = method;
    sm.method_reason = reason;
    sm.formulation = !strcmp(method, "direct")
                         ? "water: fill and spill (exact step), no friction variables, no iteration"
                         : "water: q, h, zeta with lambda, mu1, mu2, r4 anti-swirl; no p, no nu, no (14)";
    sm.exit_status = 0;
    sm.status_message = "";
    sm.nx = g->nx;
    sm.ny = g->ny;
    sm.dx = g->dx;
    sm.dy = g->dy;
    sm.steps = nsteps;
    sm.t_end_s = t;
    sm.volume_in = vin;
    sm.volume_stored = stored;
    sm.volume_out = vout;
    sm.mass_error_final = mass_err;
    sm.mass_error_max_abs = max_err;
    sm.lake_count = ls.count;
    sm.lake_area_m2 = ls.area;
    sm.lake_volume_m3 = ls.volume;
    sm.iterations_total = it_total;
    sm.iterations_max = it_max;
    sm.steps_not_converged = not_conv;
    sm.wall_seconds = now_s() - t_start;
    sm.warnings = (const char *const *)job->warnings;
    sm.n_warnings = job->n_warnings;
    rp_outdir_path(&r.out, "summary.json", spath, sizeof spath);
    if ((st = rp_summary_write(spath, job, &sm, &err)))
        goto fail;
    if ((st = rp_outdir_commit(&r.out, &err)))
        goto fail;
    logf_(&lg, 0,
          "done: %ld steps, in %.6g m3, stored %.6g m3, out %.6g m3, max |mass error| %.2e, "
          "%d lakes (%.6g m2, %.6g m3), %ld iterations, %ld steps not converged, %.3f s, peak "
          "memory %ld kB; outputs in <%s>",
          nsteps, vin, stored, vout, max_err, ls.count, ls.area, ls.volume, it_total, not_conv,
          sm.wall_seconds, ru.ru_maxrss, job->output_dir);
    run_state_free(&r);
    if (lg.log)
        fclose(lg.log);
    return RP_OK;

fail:
    logf_(&lg, 1, "error: %s", err.msg);
    logf_(&lg, 1, "run failed (exit %d, %s); no output of this run was put in place", st,
          rp_status_name(st));
    run_state_free(&r);
    if (lg.log)
        fclose(lg.log);
    return st;
}

int rp_cmd_validate(int argc, char **argv)
{
    if (argc != 2 || argv[1][0] == '-') {
        fprintf(argc == 2 && !strcmp(argv[1], "--help") ? stdout : stderr,
                "usage: repose validate JOB.yaml\n"
                "Parse and check the job, print it resolved with defaults; touches no raster.\n");
        return argc == 2 && !strcmp(argv[1], "--help") ? RP_OK : RP_ERR_USAGE;
    }
    rp_job job;
    rp_error err = {RP_OK, ""};
    rp_status st = rp_job_load(argv[1], &job, &err);
    if (st != RP_OK) {
        fprintf(stderr, "repose validate: %s\n", err.msg);
        return st;
    }
    for (size_t k = 0; k < job.n_warnings; k++)
        fprintf(stderr, "repose validate: warning: %s\n", job.warnings[k]);
    if (job.material == RP_MATERIAL_SAND)
        fprintf(stderr, "repose validate: note: material: sand is valid here, but `repose run` "
                        "does not support it yet\n");
    char *y = rp_job_to_yaml(&job);
    if (!y) {
        rp_job_free(&job);
        fprintf(stderr, "repose validate: out of memory\n");
        return RP_ERR_INTERNAL;
    }
    fputs(y, stdout);
    free(y);
    rp_job_free(&job);
    return RP_OK;
}
