/* run_tile.c - the recipe of a run, for one DEM.
 *
 * open the inputs (output driver, DEM, domain, sources, the reference to
 * compare with), take the output folder (its lock and a staging folder),
 * choose the step method, make it, start or resume (the series, or the
 * checkpoint), step through time (one step, its checks and accounting;
 * a snapshot when one is due; a checkpoint and a clean stop on
 * SIGINT/SIGTERM), finish (the series, the rasters, the comparison), and
 * summarize (summary.json, then the staged outputs put in place, it last).
 * Each phase is a function below, in that order; run_tile() reads as the
 * list.  The methods are driven through step.h's table only.
 */
#define _GNU_SOURCE
#include "run_tile.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include "repose/cli/cmd.h"
#include "repose/io/crs.h"
#include "repose/io/digest.h"
#include "repose/io/hyetograph.h"
#include "repose/io/quicklook.h"
#include "repose/io/raster.h"
#include "repose/io/summary.h"
#include "repose/solve/fill.h"
#include "repose/solve/losses.h"
#include "repose/solve/sand.h"
#include "run_state.h"

/* ---- the log's notes ------------------------------------------------------ */

/* Keep a note: or warning: line for summary.json's log (one that cannot
 * be kept for want of memory is still in the log itself). */
static void keep_note(run_state *r, const char *line)
{
    char *copy = strdup(line);
    char **grown = copy ? realloc(r->notes, (r->n_notes + 1) * sizeof *grown) : NULL;
    if (!grown) {
        free(copy);
        return;
    }
    grown[r->n_notes++] = copy;
    r->notes = grown;
}

/* A note: or warning: line, to the log and kept. */
static void tell(run_state *r, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void tell(run_state *r, const char *fmt, ...)
{
    char line[4096];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    run_log(r->o, 1, "%s", line);
    keep_note(r, line);
}

/* ---- inputs ------------------------------------------------------------ */

static void source_where(const rp_job *job, const rp_source *src, const char *list, size_t s,
                         char *buf, size_t len)
{
    const char *file = job->job_path ? job->job_path : "job";
    if (src->line > 0)
        snprintf(buf, len, "%s:%d:%d: %s[%zu] (%s)", file, src->line, src->column, list, s,
                 rp_shape_name(src->shape));
    else /* given by a --set override, which has no line */
        snprintf(buf, len, "%s: %s[%zu] (%s, from --set)", file, list, s,
                 rp_shape_name(src->shape));
}

/* What the numerics need of one source that the job does not hold: a
 * raster source's values on the DEM's grid, a hyetograph's CSV rows. */
typedef struct {
    char where[512];
    double *field, *t, *v;
} laid_input;

static rp_status read_source_inputs(run_state *r, const rp_source *src, laid_input *in,
                                    rp_source_spec *spec, rp_error *err)
{
    rp_status st = RP_OK;
    if (src->shape == RP_SHAPE_RASTER) {
        if ((st = rp_raster_read_onto(src->path, &r->ref, &in->field, err)))
            rp_error_prefix(err, "%s", in->where);
        spec->field = in->field;
    }
    if (st == RP_OK && src->series_csv) {
        size_t n = 0;
        if ((st = rp_hyetograph_read_csv(src->series_csv, src->series_csv_divisor, &in->t, &in->v,
                                         &n, err)))
            rp_error_prefix(err, "%s", in->where);
        spec->series_t_s = in->t;
        spec->series_v = in->v;
        spec->n_series = n;
    }
    return st;
}

/* The job's sources (or losses) as the numerics see them, laid into out;
 * raster sources and hyetograph files are read here, so the solve layer
 * never opens a file. */
static rp_status lay_list(run_state *r, const rp_source *list, size_t n, const char *name,
                          rp_sources *out, rp_error *err)
{
    rp_source_spec *spec = calloc(n ? n : 1, sizeof *spec);
    laid_input *in = calloc(n ? n : 1, sizeof *in);
    rp_status st = spec && in ? RP_OK
                              : rp_fail(err, RP_ERR_INTERNAL, "out of memory for the %s", name);
    for (size_t s = 0; s < n && st == RP_OK; s++) {
        const rp_source *src = &list[s];
        source_where(r->job, src, name, s, in[s].where, sizeof in[s].where);
        spec[s] = (rp_source_spec){.shape = src->shape,
                                   .is_discharge = src->intensity == RP_INTENSITY_DISCHARGE,
                                   .rate_m_per_s = src->rate_m_per_s,
                                   .discharge_m3_per_s = src->discharge_m3_per_s,
                                   .center_x = src->center_x, .center_y = src->center_y,
                                   .radius_m = src->radius_m, .inner_m = src->inner_m,
                                   .outer_m = src->outer_m, .field_name = src->path,
                                   .start_s = src->start_s, .end_s = src->end_s,
                                   .series_t_s = src->series_t_s, .series_v = src->series_v,
                                   .n_series = src->n_series,
                                   .linear = src->interpolate == RP_INTERP_LINEAR,
                                   .where = in[s].where};
        st = read_source_inputs(r, src, &in[s], &spec[s], err);
    }
    if (st == RP_OK)
        st = rp_sources_init(out, spec, n, &r->dom, &r->ref, err);
    /* A source laid on OUTLET cells alone (nodata outlets, an open edge)
     * passes all it brings straight out: allowed, but said. */
    for (size_t s = 0; st == RP_OK && !strcmp(name, "sources") && s < n; s++) {
        const double *q = out->rate[s];
        size_t k = 0, nc = rp_ncells(&r->dom.g), on = 0;
        for (; q && k < nc; k++)
            if (q[k] > 0.0 && !(on++, r->dom.type[k] == RP_CELL_OUTLET))
                break;
        if (q && k == nc && on > 0)
            run_log(r->o, 1, "warning: %s falls on outlet cells only (%zu: nodata outlets or the "
                    "open edge): all it brings leaves the domain as it arrives", in[s].where, on);
    }
    for (size_t s = 0; in && s < n; s++) {
        free(in[s].field);
        free(in[s].t);
        free(in[s].v);
    }
    free(in);
    free(spec);
    return st;
}

static rp_status lay_sources(run_state *r, rp_error *err)
{
    const rp_job *job = r->job;
    rp_status st = lay_list(r, job->sources, job->n_sources, "sources", &r->src, err);
    if (st == RP_OK)
        st = lay_list(r, job->losses, job->n_losses, "losses", &r->loss, err);
    return st;
}

/* The reference of output.compare_with, read and checked before the run
 * so that a bad one fails before any step, not after all of them. */
static rp_status open_reference(run_state *r, rp_error *err)
{
    const rp_job *job = r->job;
    if (!job->compare_with)
        return RP_OK;
    rp_compare_kind kind = rp_compare_guess_kind(job->compare_with, 0);
    if (kind == RP_KIND_AUTO)
        kind = RP_KIND_DEPTH;
    rp_status st = rp_compare_input_read(job->compare_with, kind, NULL, 0, r->o->max_cells,
                                         &r->cmp_ref, err);
    if (st != RP_OK) {
        rp_error_prefix(err, "%s: output.compare_with", job->job_path);
        return st;
    }
    r->have_cmp = 1;
    char why[1024];
    if (!rp_compare_same_grid(&r->cmp_ref.ref, &r->ref, why, sizeof why, NULL, 0))
        return rp_fail(err, RP_ERR_INPUT, "%s: output.compare_with <%s> is not on the DEM's grid: %s",
                       job->job_path, job->compare_with, why);
    return RP_OK;
}

static rp_status open_inputs(run_state *r, rp_error *err)
{
    const rp_job *job = r->job;
    rp_status st;
    if ((st = run_check_format(r, 0, err)) || (st = run_check_memory(r, err)))
        return st;
    if ((st = rp_raster_read_dem(r->dem, job->band, r->o->max_cells, &r->dem_v, &r->valid,
                                 &r->ref, err)))
        return st;
    run_dem_digest(r);
    if (r->ref.note[0])
        tell(r, "note: %s", r->ref.note);
    /* an open edge: sand's boundary is where the DEM ends (h = h0 on the
     * outer faces); water's edge cells drain completely (grid.h) */
    int edge = job->boundary != RP_BOUNDARY_OPEN       ? RP_EDGE_CLOSED
               : job->material == RP_MATERIAL_SAND ? RP_EDGE_FACES
                                                   : RP_EDGE_OUTLET_CELLS;
    if ((st = rp_domain_init(&r->dom, &r->ref.g, r->dem_v, r->valid, edge,
                             job->nodata == RP_NODATA_OUTLET, err))) {
        rp_error_prefix(err, "DEM <%s>", r->dem);
        return st;
    }
    free(r->dem_v); /* the domain holds its own copy (h0) */
    r->dem_v = NULL;
    if (job->solver.connectivity == 8)
        rp_domain_outlets_8(&r->dom, r->valid); /* corner cells drain into nodata too */
    if ((st = lay_sources(r, err)) || (st = open_reference(r, err)))
        return st;
    const rp_grid *g = &r->dom.g;
    run_log(r->o, 0, "DEM <%s> %d x %d cells of %g x %g m (%zu active, %zu outlet, %zu wall)",
            r->dem, g->nx, g->ny, g->dx, g->dy, r->dom.n_active, r->dom.n_outlet, r->dom.n_wall);
    return RP_OK;
}

/* The output folder: its lock and staging folder; then the output format
 * tried there, the folder's complete outputs looked at (--resume,
 * --skip-done), the series' size against the free disk. */
static rp_status open_outputs(run_state *r, rp_error *err)
{
    const run_opts *o = r->o;
    int flags = (o->resume ? RP_OUTDIR_KEEP : 0) | (o->tile_folder ? RP_OUTDIR_OURS : 0);
    rp_status st = rp_outdir_open(&r->out, r->job->output_dir, flags, err);
    if (st != RP_OK)
        return st;
    if (r->out.rolled_forward)
        tell(r, "note: a run killed while putting its outputs in place left them half moved in "
             "<%s>; its move was finished first", r->job->output_dir);
    if (!(r->yaml = rp_job_to_yaml(r->job)))
        return rp_fail(err, RP_ERR_INTERNAL, "cannot print the resolved job");
    if (rp_sha256_buffer(r->yaml, strlen(r->yaml), r->job_sha256) != 0)
        r->job_sha256[0] = 0;
    if ((st = run_check_format(r, 1, err)) || (st = run_already_done(r, err)))
        return st;
    if (!r->skipped)
        run_warn_series_disk(r);
    return RP_OK;
}

/* ---- the method ----------------------------------------------------------- */

/* auto: direct for water, because alg does not match the exact step on
 * the spill scenes (README, "Limits"); sand has no exact step and runs
 * the augmented Lagrangian, in the formulation its support allows
 * (decided when the method is made, and described by it). */
static rp_status choose_method(run_state *r, rp_error *err)
{
    const rp_job *job = r->job;
    const int sand = job->material == RP_MATERIAL_SAND;
    const char *name = job->solver.method == RP_METHOD_ALG || sand ? "alg" : "direct";
    snprintf(r->reason, sizeof r->reason, "asked for in the job");
    if (sand && job->solver.method == RP_METHOD_AUTO)
        snprintf(r->reason, sizeof r->reason,
                 "auto: sand (gamma = %g) has no exact step; alg is the seed's augmented "
                 "Lagrangian", tan(job->repose_angle_deg * M_PI / 180.0));
    else if (job->solver.method == RP_METHOD_AUTO)
        snprintf(r->reason, sizeof r->reason,
                 "auto: water (gamma = 0) has an exact step, fill and spill; alg does not yet "
                 "match it at spill steps, so auto takes direct");
    r->method = rp_step_method_find(name, sand);
    if (!r->method)
        return rp_fail(err, RP_ERR_INTERNAL, "no step method <%s> for %s", name,
                       sand ? "sand" : "water");
    return RP_OK;
}

/* The work arrays, only those the run needs, made before the method (which
 * may keep what a step moves in the flux arrays, direct.h face_x): the
 * loss rates only with losses; the flux and its float buffers only with
 * the flux (output.flux).  The copy of h a step starts from is made after
 * the method, only for one that cannot leave h as it was when interrupted
 * (make_stepper).  Depth is never kept: it is h - h0. */
static rp_status alloc_work(run_state *r, rp_error *err)
{
    const rp_grid *g = &r->dom.g;
    size_t n = rp_ncells(g);
    const int flux = run_series_flux(r);
    r->h = malloc(n * sizeof *r->h);
    r->w = malloc(n * sizeof *r->w);
    /* f1 (4 bytes a cell) is made only while outputs are written, and the
     * lake labels (4) only between a step's end and the next step (the
     * last ones stay for the outputs): neither takes room during a step */
    int ok = r->h && r->w;
    if (ok && r->loss.n)
        ok = (r->e = malloc(n * sizeof *r->e)) != NULL;
    if (ok && flux) {
        r->qx = calloc(rp_nfx(g), sizeof *r->qx);
        r->qy = calloc(rp_nfy(g), sizeof *r->qy);
        /* the flux's two float fields live in the rates' array: the rates
         * are laid at the start of each step and read only by it, the
         * fields written and read only between steps (8 bytes a cell) */
        r->f2 = (float *)r->w;
        r->f3 = (float *)r->w + n;
        ok = r->qx && r->qy;
    }
    if (!ok)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for a %d x %d grid", g->nx, g->ny);
    memcpy(r->h, r->dom.h0, n * sizeof *r->h);
    return RP_OK;
}

static rp_status make_stepper(run_state *r, rp_error *err)
{
    const rp_job *job = r->job;
    const rp_solver_opts *so = &job->solver;
    rp_status st = alloc_work(r, err);
    if (st != RP_OK)
        return st;
    rp_step_params p = {.gamma = job->material == RP_MATERIAL_SAND
                                     ? tan(job->repose_angle_deg * M_PI / 180.0)
                                     : 0.0,
                        .r1 = so->r1, .r2 = so->r2, .r3 = so->r3, .r4 = so->r4,
                        .theta = so->theta, .omega = so->omega, .tolerance = so->tolerance,
                        .max_iterations = so->max_iterations, .formulation = so->formulation,
                        .flat_threshold_m = so->flat_threshold_m, .cancel = r->o->stop,
                        .connectivity = so->connectivity, .routing = so->routing,
                        .no_flux = !job->flux, .window = so->window,
                        .flux_x = r->qx, .flux_y = r->qy, .w_scratch = r->w};
    if ((st = r->method->create(&r->self, &r->dom, &p, err))) {
        /* a method's invalid argument is a solver value of the job (or one
         * this DEM cannot take, as formulation: reduced on a steep support) */
        if (st == RP_ERR_INPUT)
            st = err->code = RP_ERR_JOB;
        rp_error_prefix(err, "%s: solver", job->job_path);
        return st;
    }
    r->method->describe(r->self, &r->desc);
    if (!r->desc.in_place && !(r->h_prev = malloc(rp_ncells(&r->dom.g) * sizeof *r->h_prev)))
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the solver's copy of h");
    if (r->desc.note[0])
        tell(r, "note: %s", r->desc.note);
    r->n_state = r->method->state_size(r->self);
    if (r->n_state && !(r->state = malloc(r->n_state * sizeof *r->state)))
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the solver state");
    run_log(r->o, 0, "method %s (%s); formulation: %s", r->desc.method, r->reason,
            r->desc.formulation);
    return RP_OK;
}

/* ---- start, or resume ---------------------------------------------------- */

static rp_status start_or_resume(run_state *r, rp_error *err)
{
    const rp_job *job = r->job;
    size_t n = rp_ncells(&r->dom.g);
    rp_status st;
    rp_outdir_path(&r->out, "series.h5", r->series_path, sizeof r->series_path);
    rp_outdir_path(&r->out, "checkpoint.h5", r->ckpt_path, sizeof r->ckpt_path);
    rp_outdir_shown(&r->out, "checkpoint.h5", r->ckpt_shown, sizeof r->ckpt_shown);
    memset(&r->cm, 0, sizeof r->cm);
    r->cm.next_out_s = job->output_every_s;
    r->nsteps = (long)ceil(job->end_s / job->step_s - 1e-9);
    r->ckpt_wall = run_now_s();
    int resume = r->o->resume && rp_outdir_has(&r->out, "checkpoint.h5", 1);
    if (r->o->resume && !resume) {
        run_log(r->o, 0, "no checkpoint in <%s>: starting from the beginning", r->out.stage);
        rp_outdir_clear(&r->out);
    }
    if (!resume) {
        char start[32];
        rp_job_format_time(job->time_start_unix, start, sizeof start);
        rp_series_opts so = {.ref = &r->ref, .job_yaml = r->yaml, .method = r->desc.method,
                             .version = REPOSE_VERSION, .commit = rp_build_commit(),
                             .start_utc = start, .with_flux = run_series_flux(r),
                             .water = job->material == RP_MATERIAL_WATER,
                             .fill = run_series_fill(r)};
        if ((st = rp_series_create(&r->series, r->series_path, &so, err)))
            return st;
        /* the start (the dry DEM, the bare support) is snapshot 0 */
        return run_write_quicklook(r, 0, err);
    }
    if ((st = rp_checkpoint_read(r->ckpt_path, r->yaml, r->desc.method, &r->cm, r->h, n,
                                 r->state, r->n_state, err)) ||
        (r->n_state && (st = r->method->state_set(r->self, r->state, err))) ||
        (st = run_series_as_checkpointed(r, err)) ||
        (st = rp_series_reopen(&r->series, r->series_path, &r->ref, run_series_flux(r),
                               r->cm.step, r->cm.snapshots, err)))
        return st;
    r->wall_before = r->cm.wall_seconds;
    r->t = r->cm.t_s;
    run_log(r->o, 0, "resuming at step %ld (t = %g s) from <%s>", r->cm.step, r->cm.t_s,
            r->ckpt_shown);
    return RP_OK;
}

/* ---- one step ------------------------------------------------------------- */

static rp_status lakes_of(run_state *r, rp_error *err)
{
    const rp_domain *d = &r->dom;
    size_t n = rp_ncells(&d->g);
    if (r->job->material == RP_MATERIAL_SAND) /* a pile has no lakes */
        return RP_OK;
    int nl = 0;
    if (!r->labels && !(r->labels = malloc(n * sizeof *r->labels)))
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the lake labels");
    rp_status st = rp_label_lakes_surface(d, r->h, r->job->lake_threshold_m,
                                          r->job->solver.connectivity, r->labels, &nl, err);
    if (st != RP_OK)
        return st;
    r->ls.count = nl;
    r->ls.area = r->ls.volume = 0.0;
    double a = d->g.dx * d->g.dy;
    for (size_t k = 0; k < n; k++)
        if (r->labels[k] > 0) {
            r->ls.area += a;
            r->ls.volume += (r->h[k] - d->h0[k]) * a;
        }
    return RP_OK;
}

static int first_nonfinite(const double *v, size_t n, size_t *where)
{
    for (size_t k = 0; k < n; k++)
        if (!isfinite(v[k])) {
            *where = k;
            return 1;
        }
    return 0;
}

/* The volumes after a step: stored on ACTIVE cells, and the run's mass
 * balance error (in - stored - out - lost) / in. */
static void account(run_state *r, double vin_step, double lost_step, const rp_step_report *rep)
{
    const rp_domain *d = &r->dom;
    size_t n = rp_ncells(&d->g);
    double area = d->g.dx * d->g.dy;
    r->cm.volume_in += vin_step;
    r->cm.volume_out += rep->volume_out_m3;
    r->cm.volume_lost += lost_step;
    r->stored = 0.0;
    for (size_t c = 0; c < n; c++)
        if (d->type[c] == RP_CELL_ACTIVE)
            r->stored += (r->h[c] - d->h0[c]) * area;
    r->mass_err = r->cm.volume_in > 0.0 ? (r->cm.volume_in - r->stored - r->cm.volume_out -
                                           r->cm.volume_lost) / r->cm.volume_in
                                        : 0.0;
    if (fabs(r->mass_err) > r->cm.mass_error_max_abs)
        r->cm.mass_error_max_abs = fabs(r->mass_err);
    r->cm.iterations_total += rep->iterations;
    if (rep->iterations > r->cm.iterations_max)
        r->cm.iterations_max = rep->iterations;
}

/* A step that did not converge: a warning naming the failed checks, or
 * the end of the run with on_no_convergence: fail. */
static rp_status not_converged(run_state *r, long k, double t1, const rp_step_report *rep,
                               rp_error *err)
{
    char figures[512], checks[256];
    r->method->report_text(rep, figures, sizeof figures);
    rp_step_checks_text(rep->failed_checks, checks, sizeof checks);
    r->cm.steps_not_converged++;
    const char *failed = checks[0] ? checks : "not said";
    if (r->job->solver.fail_on_no_convergence)
        return rp_fail(err, RP_ERR_NOCONV, "step %ld (t = %g s) did not converge in %d iterations "
                       "(failed: %s; %s); on_no_convergence: fail", k, t1, rep->iterations, failed,
                       figures);
    tell(r, "warning: step %ld (t = %g s) did not converge in %d iterations (failed: %s; "
            "%s)", k, t1, rep->iterations, failed, figures);
    return RP_OK;
}

/* Does step k, ending at t1, end at an output time (or the end)? */
static int is_snapshot(const run_state *r, long k, double t1)
{
    return t1 >= r->cm.next_out_s * (1.0 - 1e-12) || k == r->nsteps;
}

static rp_status step_once(run_state *r, long k, rp_error *err)
{
    const rp_job *job = r->job;
    const rp_domain *d = &r->dom;
    size_t n = rp_ncells(&d->g);
    double t0s = run_now_s();
    double t1 = k == r->nsteps ? job->end_s : fmin(job->end_s, k * job->step_s);
    double dt = t1 - r->t, area = d->g.dx * d->g.dy, vin = 0.0;
    rp_sources_rate(&r->src, r->t, t1, r->w);
    for (size_t c = 0; c < n; c++)
        if (d->type[c] != RP_CELL_WALL)
            vin += r->w[c] * dt * area;
    if (!isfinite(vin)) /* a rate whose volume overflows: the balance would be Inf - Inf */
        return rp_fail(err, RP_ERR_NUMERIC,
                       "step %ld (t = %g s): the step's input volume is not finite (the sources' "
                       "rates times the step and the cells' area overflow a double); no output "
                       "written", k, t1);
    if (r->h_prev)
        memcpy(r->h_prev, r->h, n * sizeof *r->h);
    free(r->labels); /* the last step's: lakes_of makes them again after this one */
    r->labels = NULL;
    rp_step_report rep;
    memset(&rep, 0, sizeof rep);
    r->flux_fresh = 0;
    if (r->method->flux_next) /* only a snapshot step's flux is asked (write_snapshot) */
        r->method->flux_next(r->self, run_series_flux(r) && is_snapshot(r, k, t1));
    if (r->n_state) /* the warm start before the step: what a stop inside it keeps */
        r->method->state_get(r->self, r->state);
    rp_status st = r->method->step(r->self, dt, r->h_prev ? r->h_prev : r->h, r->w, r->h, &rep,
                                   err);
    if (st == RP_ERR_NUMERIC || rep.nonfinite)
        return rp_fail(err, RP_ERR_NUMERIC,
                       "step %ld (t = %g s): NaN or Inf at iteration %d; no output written (%s)", k,
                       t1, rep.nonfinite_iteration, err->msg);
    if (st == RP_ERR_INTERRUPTED) { /* the step in progress is abandoned */
        if (r->h_prev)
            memcpy(r->h, r->h_prev, n * sizeof *r->h);
        r->mid_step = 1;
        return st;
    }
    if (st != RP_OK)
        return st;
    size_t bad;
    if (first_nonfinite(r->h, n, &bad))
        return rp_fail(err, RP_ERR_NUMERIC,
                       "step %ld (t = %g s): NaN or Inf in h at cell (column %zu, row %zu from the "
                       "south); no output written",
                       k, t1, bad % (size_t)d->g.nx, bad / (size_t)d->g.nx);
    double lost = 0.0; /* losses act on the water the step left standing (losses.h) */
    if (r->loss.n) {
        rp_sources_rate(&r->loss, r->t, t1, r->e);
        lost = rp_losses_apply(d, r->e, dt, r->h);
    }
    account(r, vin, lost, &rep);
    if (!isfinite(r->stored) || !isfinite(r->cm.volume_out) || !isfinite(r->mass_err))
        return rp_fail(err, RP_ERR_NUMERIC,
                       "step %ld (t = %g s): the volumes are not finite (stored %g, out %g m^3, "
                       "mass error %g); no output written", k, t1, r->stored, r->cm.volume_out,
                       r->mass_err);
    if ((st = lakes_of(r, err)))
        return st;
    double wall = run_now_s() - t0s;
    char figures[512], lakes[48] = "";
    r->method->report_text(&rep, figures, sizeof figures);
    if (job->material != RP_MATERIAL_SAND)
        snprintf(lakes, sizeof lakes, " lakes=%d", r->ls.count);
    run_log(r->o, r->o->progress ? -1 : 0,
            "step %ld/%ld t=%gs %s%sin=%.6gm3 stored=%.6gm3 out=%.6gm3 mass_error=%.2e%s (%.3fs)",
            k, r->nsteps, t1, figures, figures[0] ? " " : "", r->cm.volume_in, r->stored,
            r->cm.volume_out, r->mass_err, lakes, wall);
    if (!rep.converged && (st = not_converged(r, k, t1, &rep, err)))
        return st;
    rp_step_record rec = {.t_s = t1, .volume_in = r->cm.volume_in, .volume_stored = r->stored,
                          .volume_out = r->cm.volume_out, .volume_lost = r->cm.volume_lost,
                          .mass_error = r->mass_err, .lake_area = r->ls.area,
                          .lake_count = r->ls.count, .iterations = rep.iterations,
                          .residual = rep.criterion, .wall_seconds = wall};
    if ((st = rp_series_append_step(r->series, &rec, err)))
        return st;
    r->snapshot = is_snapshot(r, k, t1);
    r->t = t1;
    r->cm.step = k;
    r->cm.t_s = t1;
    return RP_OK;
}

static rp_status write_snapshot(run_state *r, rp_error *err)
{
    const rp_grid *g = &r->dom.g;
    size_t n = rp_ncells(g);
    const int flux = run_series_flux(r);
    const float fill = run_series_fill(r);
    rp_status st = flux ? run_flux(r, err) : RP_OK;
    if (st != RP_OK)
        return st;
    const rp_domain *d = &r->dom;
    if (!(r->f1 = malloc(n * sizeof *r->f1)))
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for a snapshot");
    for (size_t c = 0; c < n; c++)
        r->f1[c] = !r->valid[c] ? fill
                   : d->type[c] == RP_CELL_ACTIVE ? (float)(r->h[c] - d->h0[c]) : 0.0f;
    if (flux) {
        run_cell_flux(g, r->qx, r->qy, r->f2, r->f3, NULL);
        for (size_t c = 0; c < n; c++)
            if (!r->valid[c])
                r->f2[c] = r->f3[c] = fill;
    }
    st = rp_series_append_fields(r->series, r->t, r->f1, r->f2, r->f3, err);
    free(r->f1);
    r->f1 = NULL;
    if (st != RP_OK)
        return st;
    r->cm.snapshots++;
    if ((st = run_write_quicklook(r, r->cm.snapshots, err)))
        return st;
    while (r->cm.next_out_s <= r->t * (1.0 + 1e-12))
        r->cm.next_out_s += r->job->output_every_s;
    return RP_OK;
}

/* Stop here, after the last whole step: the checkpoint holds all a resumed
 * run needs to continue as if never stopped; the message says why it
 * stopped and the full command that resumes it. */
static rp_status stop_with_checkpoint(run_state *r, rp_error *err)
{
    rp_status st = run_checkpoint(r, 0, err);
    if (st != RP_OK)
        return st;
    r->keep_stage = 1;
    char why[128];
    run_stop_reason(r->o, why, sizeof why);
    return rp_fail(err, RP_ERR_INTERRUPTED, "%s after step %ld of %ld (t = %g s)%s; checkpoint "
                   "written; `%s` continues", why, r->cm.step, r->nsteps, r->t,
                   r->mid_step ? ", the step in progress abandoned" : "",
                   r->o->command ? r->o->command : "repose run JOB --resume");
}

static rp_status time_loop(run_state *r, rp_error *err)
{
    rp_status st = RP_OK;
    double every = r->job->checkpoint_every_s;
    for (long k = r->cm.step + 1; k <= r->nsteps && st == RP_OK; k++) {
        if (*r->o->stop)
            return stop_with_checkpoint(r, err);
        st = step_once(r, k, err);
        if (st == RP_ERR_INTERRUPTED) /* abandoned mid-step: the last whole step is kept */
            return stop_with_checkpoint(r, err);
        if (st == RP_OK && r->snapshot)
            st = write_snapshot(r, err);
        run_progress(r->o, k, r->nsteps, run_now_s() - r->t_start);
        if (st == RP_OK && *r->o->stop && k < r->nsteps)
            return stop_with_checkpoint(r, err);
        /* output.checkpoint_every: a SIGKILL or an OOM kill loses at most that much */
        if (st == RP_OK && k < r->nsteps && every > 0.0 && run_now_s() - r->ckpt_wall >= every)
            st = run_checkpoint(r, 1, err);
    }
    return st;
}

/* ---- finish, summarize ------------------------------------------------------ */

/* output.compare_with: this run's final depth against the reference. */
static rp_status compare_final(run_state *r, char **json, rp_error *err)
{
    *json = NULL;
    if (!r->have_cmp)
        return RP_OK;
    size_t n = rp_ncells(&r->dom.g);
    rp_compare_input cand;
    rp_compare_report rep;
    rp_compare_opts co = {.threshold_m = r->job->lake_threshold_m,
                          .connectivity = r->job->solver.connectivity};
    double *depth = malloc(n * sizeof *depth); /* at the end: the run's scratch is gone */
    if (!depth)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory comparing the depth");
    for (size_t c = 0; c < n; c++)
        depth[c] = r->valid[c] ? r->h[c] - r->dom.h0[c] : NAN;
    rp_status st = rp_compare_input_from_arrays("this run's depth", &r->ref, depth, r->valid,
                                                &cand, err);
    free(depth);
    if (st != RP_OK)
        return st;
    st = rp_compare_inputs(&r->cmp_ref, &cand, 0, &co, &rep, err);
    if (st == RP_OK) {
        *json = rp_compare_report_json(&rep, &r->cmp_ref, &cand, 20);
        run_log(r->o, 0, "compared with <%s>: IoU %.6f, precision %.6f, recall %.6f",
                r->job->compare_with, rep.lakes.iou, rep.lakes.precision, rep.lakes.recall);
        rp_compare_report_free(&rep);
    }
    rp_compare_input_free(&cand);
    return st;
}

static rp_status finish(run_state *r, rp_error *err)
{
    rp_status st = rp_series_close(r->series, err);
    r->series = NULL;
    if (st == RP_OK && !r->labels) /* no step ran here: the labels of the final surface */
        st = lakes_of(r, err);
    if (st == RP_OK)
        st = run_write_rasters(r, err);
    if (st == RP_OK)
        st = run_write_story(r, err);
    if (st == RP_OK)
        st = compare_final(r, &r->cmp_json, err);
    return st;
}

static void fill_summary(const run_state *r, rp_summary *sm)
{
    const rp_grid *g = &r->dom.g;
    memset(sm, 0, sizeof *sm);
    sm->version = REPOSE_VERSION;
    sm->commit = rp_build_commit();
    sm->job_file = r->job_abs;
    sm->method = r->desc.method;
    sm->method_reason = r->reason;
    sm->formulation = r->desc.formulation;
    sm->formulation_name = r->desc.formulation_name;
    sm->steep_cells = r->desc.steep_cells;
    sm->max_support_slope = r->desc.max_support_slope;
    if (r->job->material == RP_MATERIAL_SAND) {
        sm->pile_volume_m3 = r->stored; /* the last step's stored volume is the pile */
        for (size_t c = 0; c < rp_ncells(g); c++)
            if (r->dom.type[c] == RP_CELL_ACTIVE)
                sm->pile_height_max_m = fmax(sm->pile_height_max_m, r->h[c] - r->dom.h0[c]);
    }
    sm->exit_status = r->cm.steps_not_converged ? RP_DONE_NOT_CONVERGED : RP_OK;
    sm->status_message = r->cm.steps_not_converged ? "finished; some steps did not converge" : "";
    sm->nx = g->nx;
    sm->ny = g->ny;
    sm->dx = g->dx;
    sm->dy = g->dy;
    sm->steps = r->nsteps;
    sm->t_end_s = r->t;
    sm->volume_in = r->cm.volume_in;
    sm->volume_stored = r->stored;
    sm->volume_out = r->cm.volume_out;
    sm->volume_lost = r->cm.volume_lost;
    sm->mass_error_final = r->mass_err;
    sm->mass_error_max_abs = r->cm.mass_error_max_abs;
    sm->lake_count = r->ls.count;
    sm->lake_area_m2 = r->ls.area;
    sm->lake_volume_m3 = r->ls.volume;
    sm->iterations_total = r->cm.iterations_total;
    sm->iterations_max = r->cm.iterations_max;
    sm->steps_not_converged = r->cm.steps_not_converged;
    sm->wall_seconds = r->wall_before + run_now_s() - r->t_start;
    sm->warnings = (const char *const *)r->job->warnings;
    sm->n_warnings = r->job->n_warnings;
}

/* What summary.json needs beyond the totals, with its storage. */
typedef struct {
    char started[32], finished[32], host[256];
    rp_crs_info crs;
    rp_summary_lake *lakes;
} summary_audit;

static int lake_larger(const void *a, const void *b)
{
    const rp_summary_lake *x = a, *y = b;
    if (x->area_m2 != y->area_m2)
        return x->area_m2 > y->area_m2 ? -1 : 1;
    return x->id - y->id; /* ties: the lower label first */
}

/* The largest lakes by area (at most RP_SUMMARY_MAX_LAKES), each with its
 * volume, deepest point and centroid (the mean of its cell centres in map
 * coordinates), from the final labels. */
static rp_status largest_lakes(const run_state *r, summary_audit *a, size_t *n_out, rp_error *err)
{
    const rp_grid *g = &r->dom.g;
    int nl = r->ls.count;
    *n_out = 0;
    if (nl <= 0)
        return RP_OK;
    rp_summary_lake *all = calloc((size_t)nl, sizeof *all);
    double *cells = calloc((size_t)nl, sizeof *cells);
    if (!all || !cells) {
        free(all);
        free(cells);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for %d lakes", nl);
    }
    double area = g->dx * g->dy;
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j);
            int l = r->labels[k];
            if (l <= 0 || l > nl)
                continue;
            rp_summary_lake *L = &all[l - 1];
            double dep = r->h[k] - r->dom.h0[k];
            L->id = l;
            L->area_m2 += area;
            L->volume_m3 += dep * area;
            L->max_depth_m = fmax(L->max_depth_m, dep);
            L->centroid_x += rp_georef_x(&r->ref, i);
            L->centroid_y += rp_georef_y(&r->ref, j);
            cells[l - 1] += 1.0;
        }
    for (int l = 0; l < nl; l++)
        if (cells[l] > 0) {
            all[l].centroid_x /= cells[l];
            all[l].centroid_y /= cells[l];
        }
    free(cells);
    qsort(all, (size_t)nl, sizeof *all, lake_larger);
    *n_out = (size_t)nl < RP_SUMMARY_MAX_LAKES ? (size_t)nl : RP_SUMMARY_MAX_LAKES;
    a->lakes = all;
    return RP_OK;
}

static rp_status fill_audit(const run_state *r, rp_summary *sm, summary_audit *a, rp_error *err)
{
    const rp_domain *d = &r->dom;
    size_t n = rp_ncells(&d->g);
    memset(a, 0, sizeof *a);
    rp_job_format_time(r->started_unix, a->started, sizeof a->started);
    rp_job_format_time((long long)time(NULL), a->finished, sizeof a->finished);
    if (gethostname(a->host, sizeof a->host - 1) != 0)
        snprintf(a->host, sizeof a->host, "unknown");
    rp_crs_describe(r->ref.crs_wkt, &a->crs);
    sm->started_utc = a->started;
    sm->finished_utc = a->finished;
    sm->host = a->host;
    sm->crs_wkt = r->ref.crs_wkt;
    sm->epsg = a->crs.epsg;
    sm->cells_active = (long)d->n_active;
    sm->cells_outlet = (long)d->n_outlet;
    sm->cells_wall = (long)d->n_wall;
    for (size_t k = 0; k < n; k++) {
        sm->cells_nodata += !r->valid[k];
        if (d->type[k] == RP_CELL_ACTIVE)
            sm->depth_max_m = fmax(sm->depth_max_m, r->h[k] - d->h0[k]);
    }
    sm->log_lines = (const char *const *)r->notes;
    sm->n_log_lines = r->n_notes;
    if (r->job->material == RP_MATERIAL_SAND)
        return RP_OK;
    rp_status st = largest_lakes(r, a, &sm->n_lakes, err);
    sm->lakes = a->lakes;
    return st;
}

/* The staged files (not the checkpoint's), each fsync'ed, with size and
 * SHA-256, as summary.json lists them. */
static rp_status list_files(run_state *r, rp_output_file **files, rp_summary_file **list,
                            size_t *n, rp_error *err)
{
    *list = NULL;
    rp_status st = run_drop_checkpoint(r, err);
    if (st == RP_OK)
        st = rp_outdir_list(&r->out, NULL, 0, files, n, err);
    if (st == RP_OK && !(*list = calloc(*n ? *n : 1, sizeof **list)))
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory listing the outputs");
    for (size_t k = 0; st == RP_OK && k < *n; k++)
        (*list)[k] = (rp_summary_file){(*files)[k].name, (*files)[k].bytes, (*files)[k].sha256};
    return st;
}

/* summary.json (with every other file, its size and SHA-256), then the
 * whole set put in place. */
static rp_status summarize(run_state *r, rp_error *err)
{
    rp_summary sm;
    summary_audit audit;
    rp_output_file *files = NULL;
    rp_summary_file *list = NULL;
    fill_summary(r, &sm);
    rp_status st = fill_audit(r, &sm, &audit, err);
    if (st != RP_OK)
        return st;
    if ((st = list_files(r, &files, &list, &sm.n_files, err)) == RP_OK) {
        sm.files = list;
        sm.compare_json = r->cmp_json;
        sm.job_sha256 = r->job_sha256;
        sm.dem_sha256 = r->dem_sha256;
        sm.resume_command = r->o->command;
        char path[4400];
        rp_outdir_path(&r->out, "summary.json", path, sizeof path);
        st = rp_summary_write(path, r->job, &sm, err);
    }
    free(audit.lakes);
    free(files);
    free(list);
    if (st != RP_OK || (st = rp_outdir_commit(&r->out, err)))
        return st;
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    run_log(r->o, 0,
            "done: %ld steps, in %.6g m3, stored %.6g m3, out %.6g m3, max |mass error| %.2e, "
            "%d lakes (%.6g m2, %.6g m3), %ld iterations, %ld steps not converged, %.3f s, peak "
            "memory %ld kB; outputs in <%s>",
            r->nsteps, r->cm.volume_in, r->stored, r->cm.volume_out, r->cm.mass_error_max_abs,
            r->ls.count, r->ls.area, r->ls.volume, r->cm.iterations_total,
            r->cm.steps_not_converged, sm.wall_seconds, ru.ru_maxrss, r->job->output_dir);
    if (r->cm.steps_not_converged) {
        run_log(r->o, 1, "finished; %ld steps did not converge (exit %d; the warnings above name "
                "them)", r->cm.steps_not_converged, RP_DONE_NOT_CONVERGED);
        return RP_DONE_NOT_CONVERGED;
    }
    return RP_OK;
}

/* ---- the end --------------------------------------------------------------- */

static void run_state_free(run_state *r, int keep_stage)
{
    rp_pictures_release(); /* no picture is being drawn now */
    if (r->series) {
        rp_error e;
        rp_series_close(r->series, &e);
    }
    if (r->method)
        r->method->free(r->self);
    rp_sources_free(&r->src);
    rp_sources_free(&r->loss);
    rp_domain_free(&r->dom);
    rp_georef_free(&r->ref);
    for (size_t k = 0; k < r->n_notes; k++)
        free(r->notes[k]);
    free(r->notes);
    void *arrays[] = {r->dem_v, r->valid, r->h, r->h_prev, r->w, r->e, r->qx, r->qy,
                      r->state, r->f1, r->labels, r->yaml, r->cmp_json};
    for (size_t a = 0; a < sizeof arrays / sizeof *arrays; a++)
        free(arrays[a]);
    if (r->have_cmp)
        rp_compare_input_free(&r->cmp_ref);
    if (!keep_stage)
        rp_outdir_discard(&r->out);
    rp_outdir_close(&r->out);
}

static rp_status run_end(run_state *r, rp_status st, rp_error *err, tile_result *res)
{
    const run_opts *o = r->o;
    run_timer(o, 0);
    rp_outdir_unmask(&r->out, err->msg, sizeof err->msg);
    res->status = st;
    res->wall_seconds = r->wall_before + run_now_s() - r->t_start;
    if (st == RP_OK && r->skipped) {
        res->skipped = 1;
        snprintf(res->message, sizeof res->message, "skipped: the outputs were complete");
        run_state_free(r, 0);
        return st;
    }
    if (st == RP_OK || st == RP_DONE_NOT_CONVERGED) {
        res->lake_count = r->ls.count;
        res->lake_area_m2 = r->ls.area;
        res->lake_volume_m3 = r->ls.volume;
        res->mass_error_max_abs = r->cm.mass_error_max_abs;
        res->iterations = r->cm.iterations_total;
        res->steps_not_converged = r->cm.steps_not_converged;
        if (st == RP_DONE_NOT_CONVERGED)
            snprintf(res->message, sizeof res->message, "%ld steps did not converge",
                     r->cm.steps_not_converged);
        run_state_free(r, 0);
        return st;
    }
    run_log(o, 1, "error: %s", err->msg);
    if (st == RP_ERR_INTERRUPTED)
        run_log(o, 1, "interrupted (exit %d); the previous outputs are untouched; resume with: %s",
                st, o->command ? o->command : "repose run JOB --resume");
    else
        run_log(o, 1, "run failed (exit %d, %s); no output of this run was put in place", st,
                rp_status_name(st));
    snprintf(res->message, sizeof res->message, "%s", err->msg);
    /* a resumable stop keeps the staging folder; so does a failed resume */
    run_state_free(r, r->keep_stage || (o->resume && st != RP_ERR_LOCKED));
    return st;
}

/* path made absolute against the working folder (the file itself need
 * not resolve: a relative name is only joined, never followed). */
static void absolute_path(const char *path, char *buf, size_t size)
{
    char cwd[2048]; /* job_abs holds 4096: room for the name after it */
    if (!path || path[0] == '/' || !getcwd(cwd, sizeof cwd))
        snprintf(buf, size, "%s", path ? path : "");
    else
        snprintf(buf, size, "%s/%s", cwd, path[0] == '.' && path[1] == '/' ? path + 2 : path);
}

typedef rp_status (*run_phase)(run_state *r, rp_error *err);

/* A stop (SIGINT, SIGTERM, --timeout) while the run is being set up,
 * before its first step: there is no step to keep, so no checkpoint; the
 * staging folder goes (a resumed run's is kept, with its checkpoint, by
 * run_end), and the command that was run starts it again.  Without this
 * the stop waited for the whole set-up (on 3000 x 3000 cells the DEM, the
 * height order and the first quicklook: 4 to 6 s) and a checkpoint of
 * step 0. */
static rp_status stopped_in_setup(run_state *r, rp_error *err)
{
    char why[128];
    run_stop_reason(r->o, why, sizeof why);
    return rp_fail(err, RP_ERR_INTERRUPTED, "%s while the run was being set up, before its first "
                   "step: nothing to keep; `%s` starts it again", why,
                   r->o->command ? r->o->command : "repose run JOB --resume");
}

rp_status run_tile(const rp_job *job, const run_opts *o, tile_result *res)
{
    static const run_phase recipe[] = {
        choose_method, open_inputs, open_outputs, make_stepper, start_or_resume, time_loop,
        finish, summarize,
    };
    run_state r;
    memset(&r, 0, sizeof r);
    memset(res, 0, sizeof *res);
    rp_outdir_init(&r.out);
    r.job = job;
    r.o = o;
    r.dem = job->dem;
    r.t_start = run_now_s();
    r.started_unix = (long long)time(NULL);
    absolute_path(job->job_path, r.job_abs, sizeof r.job_abs);
    for (size_t k = 0; k < job->n_warnings; k++) { /* cmd_run.c logged them */
        char line[RP_ERROR_MSG_MAX + 16];
        snprintf(line, sizeof line, "warning: %s", job->warnings[k]);
        keep_note(&r, line);
    }
    run_timer(o, 1);
    rp_error err = {RP_OK, ""};
    rp_status st = RP_OK;
    int setup = 1;
    for (size_t k = 0; k < sizeof recipe / sizeof *recipe && st == RP_OK && !r.skipped; k++) {
        if (recipe[k] == time_loop) /* from here on a stop keeps the last whole step */
            setup = 0;
        if (setup && *o->stop) {
            st = stopped_in_setup(&r, &err);
            break;
        }
        st = recipe[k](&r, &err);
    }
    return run_end(&r, st, &err, res);
}
