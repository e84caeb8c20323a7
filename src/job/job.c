/* job.c - the job's semantics apart from any file format: the defaults of
 * every key, the defaults that depend on other keys (time.step from
 * time.end, output.dir from the job's folder), the rules that tie keys
 * together (material and angle of repose, step and output interval within
 * the run, distinct stems for a batch's tiles), where relative paths
 * point, and the copy of a batch job for one of its tiles.  job_yaml.c
 * checks each value on its own as it reads it and then hands the struct
 * here, with a callback that tells where a key came from (a line of the
 * file or a --set override), so a job built in code and a job read from
 * YAML go through the same rules and the same messages.
 */
#include "job_internal.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

const char *const rp_job_material_names[2] = {"water", "sand"};
const char *const rp_job_boundary_names[2] = {"open", "closed"};
const char *const rp_job_nodata_names[2] = {"outlet", "wall"};
enum { DEFAULT_MAX_ITERATIONS = 300, SAND_MAX_ITERATIONS = 20000 };

const char *const rp_job_method_names[3] = {"auto", "direct", "alg"};
/* the order of rp_sand_formulation (sand.h) */
const char *const rp_job_formulation_names[5] = {"auto", "reduced", "full", "obstacle", "qvi"};
const char *const rp_job_shape_names[4] = {"uniform", "disk", "ring", "raster"};
const char *const rp_job_on_no_convergence_names[2] = {"warn", "fail"};
const char *const rp_job_routing_names[2] = {"proportional", "steepest"}; /* direct.h's order */
const char *const rp_job_window_names[2] = {"auto", "off"}; /* RP_WINDOW_* (step.h) */
const char *const rp_job_raster_names[RP_JOB_N_RASTERS] = {
    "depth", "surface", "flux", "lakes"
};

/* The documented defaults; config/reference.yaml states the same values. */
#define DEFAULT_OUTPUT_DIR "out"
#define DEFAULT_FORMAT "GTiff"
#define DEFAULT_STEPS_PER_RUN 10 /* time.step defaults to time.end / 10 */
/* output.checkpoint_every: a SIGKILL or an OOM kill of a long run loses at
 * most this much wall time; a checkpoint of a 1201 x 1201 DEM takes well
 * under a second. */
#define DEFAULT_CHECKPOINT_EVERY_S 600.0

const char *rp_method_name(rp_method m)
{
    if ((unsigned)m < sizeof rp_job_method_names / sizeof *rp_job_method_names)
        return rp_job_method_names[m];
    return "unknown";
}

const char *rp_formulation_name(int f)
{
    if ((unsigned)f < sizeof rp_job_formulation_names / sizeof *rp_job_formulation_names)
        return rp_job_formulation_names[f];
    return "unknown";
}

const char *rp_shape_name(rp_shape s)
{
    if ((unsigned)s < sizeof rp_job_shape_names / sizeof *rp_job_shape_names)
        return rp_job_shape_names[s];
    return "unknown";
}

void rp_job_defaults(rp_job *job)
{
    memset(job, 0, sizeof *job);
    job->band = 1;
    job->material = RP_MATERIAL_WATER;
    job->repose_angle_deg = 0.0;
    job->boundary = RP_BOUNDARY_OPEN;
    job->nodata = RP_NODATA_OUTLET;
    /* end_s, step_s and output_every_s stay 0, "not given": the reader
     * refuses an explicit value <= 0, so 0 cannot be a user's choice. */
    job->solver.method = RP_METHOD_AUTO;
    job->solver.r1 = 4.0;
    job->solver.r2 = 4.0;
    job->solver.r3 = 4.0;
    job->solver.r4 = 0.075;
    job->solver.theta = 1.0;
    job->solver.omega = 1.4;
    job->solver.tolerance = 1e-3;
    job->solver.flat_threshold_m = RP_FLAT_THRESHOLD_DEFAULT_M;
    job->solver.max_iterations = DEFAULT_MAX_ITERATIONS;
    job->solver.fail_on_no_convergence = 0;
    job->solver.connectivity = 4;
    job->solver.routing = 0;
    job->solver.window = 0;
    job->lake_threshold_m = RP_LAKE_THRESHOLD_DEFAULT_M;
    job->rasters = RP_RASTER_ALL;
    job->flux = 1;
    job->checkpoint_every_s = DEFAULT_CHECKPOINT_EVERY_S;
    job->quicklooks = 1;
    job->overviews = 1;
    job->time_start_unix = 0; /* 1970-01-01T00:00:00Z; the text is set by rp_job_finish */
    /* output_dir and format stay NULL until rp_job_finish: the default
     * directory depends on job_dir, and allocating here could fail with no
     * way to say so. */
}

void rp_job_free(rp_job *job)
{
    if (!job)
        return;
    free(job->job_path);
    free(job->job_dir);
    int dem_in_list = 0;
    for (size_t k = 0; k < job->n_dems; k++) {
        dem_in_list |= job->dems[k] == job->dem;
        free(job->dems[k]);
    }
    free(job->dems);
    if (!dem_in_list)
        free(job->dem);
    rp_job_free_sources(job->sources, job->n_sources);
    rp_job_free_sources(job->losses, job->n_losses);
    free(job->time_start);
    free(job->output_dir);
    free(job->format);
    free(job->compare_with);
    for (size_t k = 0; k < job->n_warnings; k++)
        free(job->warnings[k]);
    free(job->warnings);
    rp_job_defaults(job);
}

void rp_job_free_sources(rp_source *s, size_t n)
{
    for (size_t k = 0; s && k < n; k++) {
        free(s[k].path);
        free(s[k].series_t_s);
        free(s[k].series_v);
        free(s[k].series_csv);
    }
    free(s);
}

rp_status rp_job_warn(rp_job *job, rp_error *err, const char *fmt, ...)
{
    char buf[RP_ERROR_MSG_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);

    char *copy = strdup(buf);
    char **grown = copy ? realloc(job->warnings, (job->n_warnings + 1) * sizeof *grown)
                        : NULL;
    if (!grown) {
        free(copy);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory while storing a warning");
    }
    grown[job->n_warnings++] = copy;
    job->warnings = grown;
    return RP_OK;
}

char *rp_job_path_in_dir(const char *dir, const char *name)
{
    if (!dir || name[0] == '/')
        return strdup(name);
    while (name[0] == '.' && name[1] == '/') {
        name += 2;
        while (name[0] == '/')
            name++;
    }
    size_t nd = strlen(dir), nn = strlen(name);
    int sep = nd > 0 && dir[nd - 1] != '/';
    char *out = malloc(nd + (size_t)sep + nn + 1);
    if (!out)
        return NULL;
    memcpy(out, dir, nd);
    if (sep)
        out[nd] = '/';
    memcpy(out + nd + (size_t)sep, name, nn + 1);
    return out;
}

char *rp_job_dataset_in_dir(const char *dir, const char *name)
{
    /* "/vsi..." names start with '/' and so are absolute anyway; a ':' marks
     * a driver prefix (NETCDF:"f.nc":z, HDF5:..., PG:...), which joining
     * would break, unless the user really named a file with a colon. */
    if (!dir || name[0] == '/' || !strchr(name, ':'))
        return rp_job_path_in_dir(dir, name);
    char *joined = rp_job_path_in_dir(dir, name);
    struct stat st;
    if (joined && stat(joined, &st) == 0)
        return joined;
    free(joined);
    return strdup(name);
}

/* ---- located messages ---- */

typedef struct {
    const rp_job *job;
    rp_job_locate_fn locate;
    void *ctx;
} where;

/* Fill err with "FILE:LINE:COL: " (the node at path) and the message. */
static rp_status fail_at(const where *w, rp_error *err, const char *path,
                         const char *fmt, ...) __attribute__((format(printf, 4, 5)));
static rp_status fail_at(const where *w, rp_error *err, const char *path,
                         const char *fmt, ...)
{
    char prefix[512] = "";
    char body[RP_ERROR_MSG_MAX];
    const char *file = w->job->job_path;
    if (w->locate && file) {
        w->locate(w->ctx, path, prefix, sizeof prefix - 2);
        strcat(prefix, ": ");
    } else if (file) {
        snprintf(prefix, sizeof prefix, "%s: ", file);
    }
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(body, sizeof body, fmt, ap);
    va_end(ap);
    return rp_fail(err, RP_ERR_JOB, "%s%s", prefix, body);
}

/* 1 when the key at path was given in the file (always 1 without a file:
 * then every field counts as given). */
static int given(const where *w, const char *path)
{
    char loc[512];
    return !w->locate || w->locate(w->ctx, path, loc, sizeof loc);
}

static rp_status warn_at(const where *w, rp_job *job, rp_error *err, const char *path,
                         const char *what)
{
    char loc[512];
    if (w->locate && job->job_path) {
        w->locate(w->ctx, path, loc, sizeof loc);
        return rp_job_warn(job, err, "%s: %s", loc, what);
    }
    return rp_job_warn(job, err, "%s", what);
}

/* The material and its angle of repose: water is the gamma = 0 case of
 * the model, so an angle there would be silently ignored; say so instead. */
static rp_status check_material(const where *w, const rp_job *job, rp_error *err)
{
    double a = job->repose_angle_deg;
    if (job->material == RP_MATERIAL_SAND) {
        if (!given(w, "repose_angle_deg") && a == 0.0)
            return fail_at(w, err, "material",
                           "material: sand needs <repose_angle_deg> (degrees, 0 < angle < 90)");
        if (!(a > 0.0 && a < 90.0))
            return fail_at(w, err, "repose_angle_deg",
                           "repose_angle_deg: %g is not an angle of repose: it must be "
                           "between 0 and 90 degrees (exclusive)", a);
        if (job->solver.method == RP_METHOD_DIRECT)
            return fail_at(w, err, "solver.method",
                           "solver.method: direct is the exact step of water (fill and spill); "
                           "sand has none: use alg or auto");
        if (job->solver.connectivity != 4)
            return fail_at(w, err, "solver.connectivity",
                           "solver.connectivity: %d is for the direct water step; sand runs alg "
                           "on the 5-point stencil (4)", job->solver.connectivity);
        if (job->solver.routing != 0)
            return fail_at(w, err, "solver.routing",
                           "solver.routing: %s is a routing of the direct water step; sand has "
                           "none", rp_job_routing_names[job->solver.routing]);
    } else if (a != 0.0) {
        return fail_at(w, err, "repose_angle_deg",
                       "repose_angle_deg: %g is given for material water, which has no "
                       "angle of repose (gamma = 0); remove the key or set material: sand", a);
    } else if (job->solver.method == RP_METHOD_ALG && job->solver.connectivity != 4) {
        return fail_at(w, err, "solver.connectivity",
                       "solver.connectivity: %d is for the direct method; alg solves on the "
                       "5-point stencil (4)", job->solver.connectivity);
    } else if (job->solver.method == RP_METHOD_ALG && job->solver.routing != 0) {
        return fail_at(w, err, "solver.routing",
                       "solver.routing: %s is a routing of the direct method; alg has none",
                       rp_job_routing_names[job->solver.routing]);
    } else if (job->solver.window != 0) {
        return fail_at(w, err, "solver.window",
                       "solver.window: %s is for sand, which solves where the sand can be; "
                       "water's steps take the whole DEM: remove the key or set material: sand",
                       rp_job_window_names[job->solver.window]);
    } else if (job->solver.formulation != 0) {
        return fail_at(w, err, "solver.formulation",
                       "solver.formulation: %s chooses how sand is modelled; water has its own "
                       "(direct or alg): remove the key or set material: sand",
                       rp_job_formulation_names[job->solver.formulation]);
    }
    return RP_OK;
}

/* time.end is required; step and output_every default from it and must
 * fit inside the run. */
static rp_status check_time(const where *w, rp_job *job, rp_error *err)
{
    if (!(job->end_s > 0.0)) {
        if (given(w, "time.end"))
            return fail_at(w, err, "time.end", "time.end: must be a duration > 0");
        if (given(w, "time"))
            return fail_at(w, err, "time", "time: missing required key <end>");
        return fail_at(w, err, "", "missing required key <time> (a mapping with <end>)");
    }
    if (job->step_s == 0.0)
        job->step_s = job->end_s / DEFAULT_STEPS_PER_RUN;
    if (!(job->step_s > 0.0))
        return fail_at(w, err, "time.step", "time.step: must be a duration > 0");
    if (job->step_s > job->end_s)
        return fail_at(w, err, "time.step",
                       "time.step: %.17g s is longer than time.end (%.17g s)",
                       job->step_s, job->end_s);
    if (job->output_every_s == 0.0)
        job->output_every_s = job->step_s;
    if (!(job->output_every_s > 0.0))
        return fail_at(w, err, "time.output_every",
                       "time.output_every: must be a duration > 0");
    if (job->output_every_s > job->end_s)
        return fail_at(w, err, "time.output_every",
                       "time.output_every: %.17g s is longer than time.end (%.17g s)",
                       job->output_every_s, job->end_s);
    double ratio = job->output_every_s / job->step_s;
    if (fabs(ratio - nearbyint(ratio)) > 1e-9 * ratio) {
        char what[400];
        snprintf(what, sizeof what, "time.output_every (%.17g s) is not a multiple of time.step "
                 "(%.17g s): each snapshot is taken at the end of the first step that ends at or "
                 "after a multiple of time.output_every", job->output_every_s, job->step_s);
        rp_status st = warn_at(w, job, err, "time.output_every", what);
        if (st != RP_OK)
            return st;
    }
    /* The step and snapshot counts, before anything counts them in a long
     * (a step of 1e-300 s made 2^63 overflow): limits far above any real
     * run and far below what would never end or fill a disk. */
    double steps = ceil(job->end_s / job->step_s - 1e-9);
    if (!(steps <= RP_JOB_MAX_STEPS))
        return fail_at(w, err, "time.step", "time.step: %.17g s over time.end = %.17g s makes "
                       "%.3g steps, more than the limit of %.0f (a longer step, or a shorter run)",
                       job->step_s, job->end_s, steps, (double)RP_JOB_MAX_STEPS);
    double snaps = floor(job->end_s / job->output_every_s * (1.0 + 1e-12)) + 1.0;
    if (!(snaps <= RP_JOB_MAX_SNAPSHOTS))
        return fail_at(w, err, "time.output_every", "time.output_every: %.17g s over time.end = "
                       "%.17g s makes %.3g snapshots of the series, more than the limit of %.0f",
                       job->output_every_s, job->end_s, snaps, (double)RP_JOB_MAX_SNAPSHOTS);
    return RP_OK;
}

/* A hyetograph's points: times from 0 on, strictly increasing; values
 * >= 0 (the reader has checked each number). */
static rp_status check_series(const where *w, const rp_source *s, const char *list, size_t k,
                              rp_error *err)
{
    char path[80];
    for (size_t p = 0; p < s->n_series; p++) {
        snprintf(path, sizeof path, "%s[%zu]", list, k);
        if (s->series_t_s[p] < 0.0 || !(s->series_v[p] >= 0.0))
            return fail_at(w, err, path, "%s: hyetograph point %zu: the time must be >= 0 and "
                           "the intensity >= 0 (got %.17g s, %.17g)", path, p, s->series_t_s[p],
                           s->series_v[p]);
        if (p > 0 && !(s->series_t_s[p] > s->series_t_s[p - 1]))
            return fail_at(w, err, path, "%s: hyetograph point %zu: times must increase "
                           "(%.17g s after %.17g s)", path, p, s->series_t_s[p],
                           s->series_t_s[p - 1]);
    }
    return RP_OK;
}

/* The rules between the keys of one source (or loss), and between a
 * source and the run.  A source that starts after the run ends is allowed
 * (one job file can be run for several lengths) but probably not meant: a
 * warning. */
static rp_status check_source_list(const where *w, rp_job *job, rp_source *list, size_t n,
                                   const char *name, rp_error *err)
{
    for (size_t k = 0; k < n; k++) {
        const rp_source *s = &list[k];
        char path[80], what[256];
        rp_status st;
        if (s->shape == RP_SHAPE_RING && !(s->inner_m < s->outer_m)) {
            snprintf(path, sizeof path, "%s[%zu].inner_m", name, k);
            return fail_at(w, err, path, "%s: %.17g m must be less than outer_m (%.17g m)",
                           path, s->inner_m, s->outer_m);
        }
        if (s->shape == RP_SHAPE_RASTER && !s->path) {
            snprintf(path, sizeof path, "%s[%zu]", name, k);
            return fail_at(w, err, path, "%s: missing required key <path>", path);
        }
        if ((st = check_series(w, s, name, k, err)) != RP_OK)
            return st;
        snprintf(path, sizeof path, "%s[%zu].start", name, k);
        if (!(s->start_s < s->end_s))
            return fail_at(w, err, path, "%s: %.17g s must be before %s[%zu].end (%.17g s)",
                           path, s->start_s, name, k, s->end_s);
        if (s->start_s >= job->end_s) {
            snprintf(what, sizeof what,
                     "%s = %.17g s is not before time.end = %.17g s: the %s never %s",
                     path, s->start_s, job->end_s, name[0] == 'l' ? "loss" : "source",
                     name[0] == 'l' ? "acts" : "pours");
            if ((st = warn_at(w, job, err, path, what)) != RP_OK)
                return st;
        }
    }
    return RP_OK;
}

/* Sources, then losses: losses are of water (infiltration, evaporation),
 * so a sand job cannot have them. */
static rp_status check_sources(const where *w, rp_job *job, rp_error *err)
{
    rp_status st = check_source_list(w, job, job->sources, job->n_sources, "sources", err);
    if (st != RP_OK)
        return st;
    if (job->n_losses && job->material == RP_MATERIAL_SAND)
        return fail_at(w, err, "losses", "losses: infiltration and evaporation take water; a "
                       "sand job (material: sand) has none");
    return check_source_list(w, job, job->losses, job->n_losses, "losses", err);
}

/* time.start: as given (ISO 8601, checked by the reader), or the epoch. */
static rp_status default_start(rp_job *job, rp_error *err)
{
    if (job->time_start)
        return RP_OK;
    char buf[32];
    rp_job_format_time(job->time_start_unix, buf, sizeof buf);
    job->time_start = strdup(buf);
    return job->time_start ? RP_OK : rp_fail(err, RP_ERR_INTERNAL, "out of memory");
}

/* The list of DEMs: a job built in code may give only dem, which the
 * list then adopts.  Sorted and without duplicates; in a batch each stem
 * names an output folder, so two tiles must not share one. */
static rp_status check_dems(const where *w, rp_job *job, rp_error *err)
{
    if (!job->dems && job->dem) {
        job->dems = malloc(sizeof *job->dems);
        if (!job->dems)
            return rp_fail(err, RP_ERR_INTERNAL, "out of memory");
        job->dems[0] = job->dem;
        job->n_dems = 1;
    }
    if (job->n_dems == 0 || !job->dems[0] || !job->dems[0][0])
        return fail_at(w, err, "", "missing required key <dem> (the DEM, a GDAL dataset name, "
                       "a glob pattern or a list of them)");
    int dem_in_list = 0;
    for (size_t k = 0; k < job->n_dems; k++)
        dem_in_list |= job->dems[k] == job->dem;
    if (job->dem && !dem_in_list)
        free(job->dem);
    rp_status st = rp_job_dems_sort_unique(job, err);
    if (st != RP_OK)
        return st;
    if (job->n_dems < 2 && !job->dem_batch)
        return RP_OK; /* one DEM, outputs in output.dir: its stem is never used */
    size_t a, b;
    st = rp_job_dems_stem_clash(job, &a, &b, err);
    if (st != RP_OK)
        return st;
    if (a == (size_t)-1)
        return RP_OK;
    char stem[256];
    rp_job_dem_stem(job->dems[a], stem, sizeof stem);
    if (a == b)
        return fail_at(w, err, "dem", "dem: <%s> has no file name to name its output folder "
                       "(output.dir/<stem>/) with", job->dems[a]);
    return fail_at(w, err, "dem", "dem: the tiles <%s> and <%s> have the same stem <%s>; each "
                   "tile's outputs go to output.dir/<stem>/, so stems must differ (rename one)",
                   job->dems[a], job->dems[b], stem);
}

rp_status rp_job_finish_located(rp_job *job, rp_job_locate_fn locate, void *ctx,
                                rp_error *err)
{
    where w = {job, locate, ctx};
    rp_status st;

    if ((st = check_dems(&w, job, err)) != RP_OK)
        return st;
    /* Sand's augmented Lagrangian (ADMM, sand.c) contracts slowly: water's
     * default of 300 outer iterations stops a small disk source far short
     * of its pile, so sand defaults to SAND_MAX_ITERATIONS. */
    if (job->material == RP_MATERIAL_SAND && !given(&w, "solver.max_iterations") &&
        job->solver.max_iterations == DEFAULT_MAX_ITERATIONS)
        job->solver.max_iterations = SAND_MAX_ITERATIONS;
    if ((st = check_material(&w, job, err)) != RP_OK)
        return st;
    if ((st = check_time(&w, job, err)) != RP_OK)
        return st;
    if ((st = check_sources(&w, job, err)) != RP_OK)
        return st;
    /* output.flux: false skips the flux: a flux raster asked for by name
     * contradicts it; the default list just loses it. */
    if (!job->flux && (job->rasters & RP_RASTER_FLUX)) {
        if (given(&w, "output.rasters"))
            return fail_at(&w, err, "output.flux", "output.flux: false skips the flux, but "
                           "output.rasters lists flux: remove one of them");
        job->rasters &= ~(unsigned)RP_RASTER_FLUX;
    }
    if ((st = default_start(job, err)) != RP_OK)
        return st;

    if (!job->output_dir) {
        job->output_dir = rp_job_path_in_dir(job->job_dir, DEFAULT_OUTPUT_DIR);
        if (!job->output_dir)
            return rp_fail(err, RP_ERR_INTERNAL, "out of memory");
    }
    if (!job->format) {
        job->format = strdup(DEFAULT_FORMAT);
        if (!job->format)
            return rp_fail(err, RP_ERR_INTERNAL, "out of memory");
    }
    return RP_OK;
}

rp_status rp_job_finish(rp_job *job, rp_error *err)
{
    return rp_job_finish_located(job, NULL, NULL, err);
}

/* ---- tiles ---- */

static int dup_str(char **dst, const char *src)
{
    *dst = NULL;
    if (!src)
        return 1;
    *dst = strdup(src);
    return *dst != NULL;
}

static int dup_doubles(double **dst, const double *src, size_t n)
{
    *dst = NULL;
    if (!src || n == 0)
        return 1;
    *dst = malloc(n * sizeof **dst);
    if (*dst)
        memcpy(*dst, src, n * sizeof **dst);
    return *dst != NULL;
}

/* A deep copy of n sources (or losses); 0 when out of memory, with what
 * was copied owned by *dst for rp_job_free. */
static int copy_sources(rp_source **dst, size_t *n_dst, const rp_source *src, size_t n)
{
    if (n == 0)
        return 1;
    *dst = calloc(n, sizeof **dst);
    if (!*dst)
        return 0;
    for (size_t s = 0; s < n; s++) {
        (*dst)[s] = src[s];
        (*dst)[s].path = (*dst)[s].series_csv = NULL;
        (*dst)[s].series_t_s = (*dst)[s].series_v = NULL;
        *n_dst = s + 1;
        if (!dup_str(&(*dst)[s].path, src[s].path) ||
            !dup_str(&(*dst)[s].series_csv, src[s].series_csv) ||
            !dup_doubles(&(*dst)[s].series_t_s, src[s].series_t_s, src[s].n_series) ||
            !dup_doubles(&(*dst)[s].series_v, src[s].series_v, src[s].n_series))
            return 0;
    }
    return 1;
}

rp_status rp_job_for_tile(const rp_job *batch, size_t k, rp_job *tile, rp_error *err)
{
    rp_job_defaults(tile);
    if (k >= batch->n_dems)
        return rp_fail(err, RP_ERR_INTERNAL, "tile %zu of a job with %zu DEMs", k, batch->n_dems);
    /* the scalars at once, then every pointer replaced by a copy */
    *tile = *batch;
    tile->job_path = tile->job_dir = tile->dem = tile->output_dir = tile->format = NULL;
    tile->compare_with = NULL;
    tile->dems = NULL;
    tile->n_dems = 0;
    tile->sources = tile->losses = NULL;
    tile->n_sources = tile->n_losses = 0;
    tile->time_start = NULL;
    tile->warnings = NULL;
    tile->n_warnings = 0;
    tile->dem_batch = 0;

    int ok = dup_str(&tile->job_path, batch->job_path) && dup_str(&tile->job_dir, batch->job_dir)
          && dup_str(&tile->format, batch->format)
          && dup_str(&tile->time_start, batch->time_start)
          && (!batch->compare_with || dup_str(&tile->compare_with, batch->compare_with));
    if (ok && (tile->dems = malloc(sizeof *tile->dems)) != NULL) {
        ok = dup_str(&tile->dems[0], batch->dems[k]);
        tile->n_dems = ok ? 1 : 0;
        tile->dem = tile->dems[0];
    } else {
        ok = 0;
    }
    if (ok && batch->dem_batch && batch->output_dir) {
        size_t n = rp_job_dem_stem(batch->dems[k], NULL, 0);
        char *stem = malloc(n + 1);
        if (stem) {
            rp_job_dem_stem(batch->dems[k], stem, n + 1);
            tile->output_dir = rp_job_path_in_dir(batch->output_dir, stem);
            free(stem);
        }
        ok = tile->output_dir != NULL;
    } else if (ok) {
        ok = dup_str(&tile->output_dir, batch->output_dir);
    }
    ok = ok && copy_sources(&tile->sources, &tile->n_sources, batch->sources, batch->n_sources)
            && copy_sources(&tile->losses, &tile->n_losses, batch->losses, batch->n_losses);
    for (size_t m = 0; ok && m < batch->n_warnings; m++)
        ok = rp_job_warn(tile, err, "%s", batch->warnings[m]) == RP_OK;
    if (!ok) {
        rp_job_free(tile);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory copying the job for tile %zu", k);
    }
    return RP_OK;
}
