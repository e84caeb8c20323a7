/* job_yaml.c - reading a job file into an rp_job: file -> YAML document
 * (libyaml) -> overrides applied -> checked struct.  The file is read whole (at most 16 MiB, room for
 * the printed list of a batch of RP_JOB_MAX_DEMS tiles),
 * parsed once as an event stream to bound its nesting, node and anchor
 * counts before anything is built, then loaded with libyaml's document
 * API and walked along the job's schema, which is the only thing that
 * decides what may appear where: every key is looked up in the table of
 * its mapping, every value is read as the type of its key, and each error
 * names FILE:LINE:COL of the offending node and the full key path
 * ("sources[1].radius_m"; list indices count from 0).  Each value is checked
 * on its own here; the rules between keys are rp_job_finish's (job.c), which
 * gets a callback to find where a key sits.  Overrides (--set, job_set.c)
 * are applied to the document between loading and walking, and their
 * nodes are located by the override instead of a line.  `dem:` entries go
 * to job_dem.c, which expands patterns.  This file is the schema only:
 * the typed reading it is built from (numbers, durations, names, mappings
 * against a key table, located messages, the bounded file read and the
 * event pre-pass) is yaml_read.c's.  Hostile files: the limits there keep
 * time and memory proportional to the file's size, and the walk counts
 * every node it visits, so aliases used over and over (a "billion laughs"
 * document) run out of budget instead of out of memory.
 */
#include "yaml_read.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <yaml.h>

/* ---- the schema ---- */

static rp_status rd_rasters(rd_ctx *r, const yaml_node_t *n, const char *path, unsigned *out)
{
    char kind[RD_SHOW_MAX + 16];
    unsigned bits = 0;
    rp_status st;
    if (n->type != YAML_SEQUENCE_NODE)
        return rd_fail(r, n, path, "expected a list of depth, surface, flux, lakes "
                       "(write [] for none), got %s", rd_kind(n, kind));
    size_t k = 0;
    for (yaml_node_item_t *it = n->data.sequence.items.start;
         it < n->data.sequence.items.top; it++, k++) {
        char child[RD_PATH_MAX];
        yaml_node_t *item;
        int e;
        snprintf(child, sizeof child, "%s[%zu]", path, k);
        if ((st = rd_node(r, *it, n, child, &item)) != RP_OK)
            return st;
        if ((st = rd_enum(r, item, child, rp_job_raster_names, RP_JOB_N_RASTERS, &e)) != RP_OK)
            return st;
        bits |= 1u << e;
    }
    *out = bits;
    return RP_OK;
}

/* ---- sources ---- */

enum {
    S_SHAPE, S_RATE_MM_PER_H, S_RATE_M_PER_S, S_DISCHARGE, S_CENTER, S_RADIUS,
    S_INNER, S_OUTER, S_PATH, S_START, S_END, S_INTERPOLATE, N_SOURCE_KEYS
};
static const char *const source_keys[N_SOURCE_KEYS] = {
    "shape", "rate_mm_per_h", "rate_m_per_s", "discharge_m3_per_s", "center", "radius_m",
    "inner_m", "outer_m", "path", "start", "end", "interpolate"
};
static const char *const interp_names[2] = {"step", "linear"};
#define SBIT(k) (1u << (k))
#define S_INTENSITY (SBIT(S_RATE_MM_PER_H) | SBIT(S_RATE_M_PER_S) | SBIT(S_DISCHARGE))
#define S_COMMON (SBIT(S_SHAPE) | SBIT(S_START) | SBIT(S_END) | SBIT(S_INTERPOLATE))
/* Which keys each shape takes, and which of them it needs (the intensity
 * is checked apart: one of three keys).  A raster source's cells carry
 * their rate in m/s, so only a discharge may be given with it. */
static const unsigned shape_takes[4] = {
    [RP_SHAPE_UNIFORM] = S_COMMON | S_INTENSITY,
    [RP_SHAPE_DISK] = S_COMMON | S_INTENSITY | SBIT(S_CENTER) | SBIT(S_RADIUS),
    [RP_SHAPE_RING] = S_COMMON | S_INTENSITY | SBIT(S_CENTER) | SBIT(S_INNER) | SBIT(S_OUTER),
    [RP_SHAPE_RASTER] = S_COMMON | SBIT(S_DISCHARGE) | SBIT(S_PATH),
};
static const unsigned shape_needs[4] = {
    [RP_SHAPE_UNIFORM] = 0,
    [RP_SHAPE_DISK] = SBIT(S_CENTER) | SBIT(S_RADIUS),
    [RP_SHAPE_RING] = SBIT(S_CENTER) | SBIT(S_INNER) | SBIT(S_OUTER),
    [RP_SHAPE_RASTER] = SBIT(S_PATH),
};

typedef struct {
    rp_source *src;
    const yaml_node_t *intensity_key; /* the one given so far, or NULL */
    int loss;                         /* a losses[] entry: rates only */
} rd_source_state;

/* One point [t, v] of an inline hyetograph: a duration and a number >= 0
 * in the key's unit, divided by div to make it SI. */
static rp_status rd_series_point(rd_ctx *r, const yaml_node_t *n, const char *path,
                                 double div, double *t, double *v)
{
    char kind[RD_SHOW_MAX + 16], child[RD_PATH_MAX + 8];
    yaml_node_t *item;
    rp_status st;
    if (n->type != YAML_SEQUENCE_NODE ||
        n->data.sequence.items.top - n->data.sequence.items.start != 2)
        return rd_fail(r, n, path, "expected a point [time, intensity] (e.g. [1h, 20]), got %s",
                       rd_kind(n, kind));
    snprintf(child, sizeof child, "%s[0]", path);
    if ((st = rd_node(r, n->data.sequence.items.start[0], n, child, &item)) != RP_OK ||
        (st = rd_duration_min(r, item, child, 0, t)) != RP_OK)
        return st;
    snprintf(child, sizeof child, "%s[1]", path);
    if ((st = rd_node(r, n->data.sequence.items.start[1], n, child, &item)) != RP_OK ||
        (st = rd_number_min(r, item, child, 0.0, 0, v)) != RP_OK)
        return st;
    *v /= div;
    return RP_OK;
}

static rp_status rd_series_csv(rd_ctx *r, const yaml_node_t *n, const char *path, double div,
                               rp_source *s)
{
    char kind[RD_SHOW_MAX + 16], child[RD_PATH_MAX + 8];
    const yaml_node_t *kn = NULL, *vn = NULL;
    rp_status st;
    const char *name;
    if (n->data.mapping.pairs.top - n->data.mapping.pairs.start == 1) {
        yaml_node_t *a, *b;
        if ((st = rd_node(r, n->data.mapping.pairs.start->key, n, path, &a)) != RP_OK ||
            (st = rd_node(r, n->data.mapping.pairs.start->value, n, path, &b)) != RP_OK)
            return st;
        kn = a;
        vn = b;
    }
    if (!kn || kn->type != YAML_SCALAR_NODE || strcmp((const char *)kn->data.scalar.value, "csv"))
        return rd_fail(r, n, path, "expected {csv: FILE} (a hyetograph file with columns time, "
                       "rate), a number or a list of [time, intensity], got %s", rd_kind(n, kind));
    snprintf(child, sizeof child, "%s.csv", path);
    if ((st = rd_string(r, vn, child, &name)) != RP_OK)
        return st;
    free(s->series_csv);
    s->series_csv = rp_job_path_in_dir(r->job->job_dir, name);
    s->series_csv_divisor = div;
    return s->series_csv ? RP_OK : rd_oom(r);
}

/* An intensity: a number >= 0, a list of [time, intensity] points, or
 * {csv: FILE}; the key's unit divided by div is SI; *constant gets a
 * number's value (SI). */
static rp_status rd_intensity(rd_ctx *r, const yaml_node_t *v, const char *path, double div,
                              rp_source *s, double *constant)
{
    rp_status st;
    if (v->type == YAML_MAPPING_NODE)
        return rd_series_csv(r, v, path, div, s);
    if (v->type != YAML_SEQUENCE_NODE) {
        if ((st = rd_number_min(r, v, path, 0.0, 0, constant)) == RP_OK)
            *constant /= div;
        return st;
    }
    size_t n = (size_t)(v->data.sequence.items.top - v->data.sequence.items.start);
    if (n == 0)
        return rd_fail(r, v, path, "a hyetograph needs at least one point [time, intensity]");
    free(s->series_t_s);
    free(s->series_v);
    s->n_series = 0;
    s->series_t_s = malloc(n * sizeof *s->series_t_s);
    s->series_v = malloc(n * sizeof *s->series_v);
    if (!s->series_t_s || !s->series_v)
        return rd_oom(r);
    for (size_t k = 0; k < n; k++) {
        char child[RD_PATH_MAX];
        yaml_node_t *item;
        snprintf(child, sizeof child, "%s[%zu]", path, k);
        if ((st = rd_node(r, v->data.sequence.items.start[k], v, child, &item)) != RP_OK ||
            (st = rd_series_point(r, item, child, div, &s->series_t_s[k], &s->series_v[k])))
            return st;
        s->n_series = k + 1;
    }
    return RP_OK;
}

static rp_status rd_center(rd_ctx *r, const yaml_node_t *n, const char *path, rp_source *s)
{
    char kind[RD_SHOW_MAX + 16];
    double xy[2];
    rp_status st;
    if (n->type != YAML_SEQUENCE_NODE)
        return rd_fail(r, n, path, "expected [x, y] (map coordinates), got %s", rd_kind(n, kind));
    size_t count = (size_t)(n->data.sequence.items.top - n->data.sequence.items.start);
    if (count != 2)
        return rd_fail(r, n, path, "expected [x, y] (map coordinates), got a list of %zu items",
                       count);
    for (size_t k = 0; k < 2; k++) {
        char child[RD_PATH_MAX];
        yaml_node_t *item;
        snprintf(child, sizeof child, "%s[%zu]", path, k);
        if ((st = rd_node(r, n->data.sequence.items.start[k], n, child, &item)) != RP_OK)
            return st;
        if ((st = rd_number(r, item, child, &xy[k])) != RP_OK)
            return st;
    }
    s->center_x = xy[0];
    s->center_y = xy[1];
    return RP_OK;
}

static rp_status rd_source_key(rd_ctx *r, int key, const yaml_node_t *kn,
                               const yaml_node_t *v, const char *path, void *obj)
{
    rd_source_state *state = obj;
    rp_source *s = state->src;
    char list[256];
    rp_status st;

    if (!(shape_takes[s->shape] & SBIT(key))) {
        const char *names[N_SOURCE_KEYS];
        int n = 0;
        for (int k = 0; k < N_SOURCE_KEYS; k++)
            if (shape_takes[s->shape] & SBIT(k))
                names[n++] = source_keys[k];
        if (s->shape == RP_SHAPE_RASTER && (key == S_RATE_MM_PER_H || key == S_RATE_M_PER_S))
            return rd_fail(r, kn, path, "does not apply to shape <raster>: its cells give the "
                           "rate in m/s (a raster source takes only discharge_m3_per_s)");
        return rd_fail(r, kn, path, "does not apply to shape <%s> (its keys: %s)",
                       rp_shape_name(s->shape), rd_list(names, n, list, sizeof list));
    }
    if (state->loss && key == S_DISCHARGE)
        return rd_fail(r, kn, path, "a loss takes a rate (rate_mm_per_h or rate_m_per_s) "
                       "taken from standing water, not a discharge");
    if (SBIT(key) & S_INTENSITY) {
        const yaml_node_t *first = state->intensity_key;
        char where[512];
        if (first && first->start_mark.index == RP_JOB_SET_MARK)
            return rd_fail(r, kn, path, "a source has one intensity, and <%s> is already given "
                           "by %s", (const char *)first->data.scalar.value,
                           rd_where(r, first, where, sizeof where));
        if (first)
            return rd_fail(r, kn, path, "a source has one intensity, and <%s> is already given "
                           "at line %zu", (const char *)first->data.scalar.value,
                           first->start_mark.line + 1);
        state->intensity_key = kn;
    }
    switch (key) {
    case S_SHAPE:
        return RP_OK; /* read first, by rd_source */
    case S_RATE_MM_PER_H:
        s->intensity = RP_INTENSITY_RATE;
        return rd_intensity(r, v, path, 3.6e6, s, &s->rate_m_per_s); /* 1 mm/h = 1e-3 m / 3600 s */
    case S_RATE_M_PER_S:
        s->intensity = RP_INTENSITY_RATE;
        return rd_intensity(r, v, path, 1.0, s, &s->rate_m_per_s);
    case S_DISCHARGE:
        s->intensity = RP_INTENSITY_DISCHARGE;
        return rd_intensity(r, v, path, 1.0, s, &s->discharge_m3_per_s);
    case S_INTERPOLATE: {
        int e;
        if ((st = rd_enum(r, v, path, interp_names, 2, &e)) == RP_OK)
            s->interpolate = (rp_interp)e;
        return st;
    }
    case S_CENTER:
        return rd_center(r, v, path, s);
    case S_RADIUS:
        return rd_number_min(r, v, path, 0.0, 0, &s->radius_m);
    case S_INNER:
        return rd_number_min(r, v, path, 0.0, 0, &s->inner_m);
    case S_OUTER:
        return rd_number_min(r, v, path, 0.0, 0, &s->outer_m);
    case S_PATH: {
        const char *name;
        if ((st = rd_string(r, v, path, &name)) != RP_OK)
            return st;
        s->path = rp_job_dataset_in_dir(r->job->job_dir, name);
        return s->path ? RP_OK : rd_oom(r);
    }
    case S_START:
        return rd_duration_min(r, v, path, 0, &s->start_s);
    case S_END:
        return rd_duration_min(r, v, path, 1, &s->end_s);
    }
    return RP_OK;
}

static rp_status rd_source(rd_ctx *r, const yaml_node_t *m, const char *list_name, size_t index,
                           rp_source *s)
{
    char path[48], kind[RD_SHOW_MAX + 16], list[128]; /* "sources[N]" */
    const yaml_node_t *shape_node = NULL;
    unsigned seen;
    rp_status st;
    int shape;

    snprintf(path, sizeof path, "%s[%zu]", list_name, index);
    s->shape = RP_SHAPE_UNIFORM;
    s->intensity = RP_INTENSITY_RATE;
    s->start_s = 0.0;
    s->end_s = INFINITY;
    /* an override's source has no line (0) */
    s->line = m->start_mark.index == RP_JOB_SET_MARK ? 0 : (int)m->start_mark.line + 1;
    s->column = m->start_mark.index == RP_JOB_SET_MARK ? 0 : (int)m->start_mark.column + 1;
    if (m->type != YAML_MAPPING_NODE)
        return rd_fail(r, m, path, "expected a mapping with <shape> and its keys, got %s",
                       rd_kind(m, kind));

    /* The shape decides which other keys belong, so it is read first. */
    for (yaml_node_pair_t *p = m->data.mapping.pairs.start;
         !shape_node && p < m->data.mapping.pairs.top; p++) {
        yaml_node_t *kn, *vn;
        if ((st = rd_node(r, p->key, m, path, &kn)) != RP_OK)
            return st;
        if (kn->type == YAML_SCALAR_NODE && strcmp((const char *)kn->data.scalar.value, "shape") == 0) {
            char child[RD_PATH_MAX];
            snprintf(child, sizeof child, "%s.shape", path);
            if ((st = rd_node(r, p->value, kn, child, &vn)) != RP_OK)
                return st;
            if ((st = rd_enum(r, vn, child, rp_job_shape_names, 4, &shape)) != RP_OK)
                return st;
            s->shape = (rp_shape)shape;
            shape_node = vn;
        }
    }
    if (!shape_node)
        return rd_fail(r, m, path, "missing required key <shape> (one of %s)",
                       rd_list(rp_job_shape_names, 4, list, sizeof list));

    rd_source_state state = {s, NULL, list_name[0] == 'l'};
    if ((st = rd_map(r, m, path, source_keys, N_SOURCE_KEYS, rd_source_key, &state, &seen)) != RP_OK)
        return st;
    unsigned missing = shape_needs[s->shape] & ~seen;
    for (int k = 0; k < N_SOURCE_KEYS; k++)
        if (missing & SBIT(k))
            return rd_fail(r, m, path, "missing required key <%s> for shape <%s>",
                           source_keys[k], rp_shape_name(s->shape));
    if (s->shape != RP_SHAPE_RASTER && !(seen & S_INTENSITY))
        return rd_fail(r, m, path, state.loss ? "missing the intensity: one of <rate_mm_per_h>, "
                       "<rate_m_per_s>" : "missing the intensity: one of <rate_mm_per_h>, "
                       "<rate_m_per_s>, <discharge_m3_per_s>");
    if ((seen & SBIT(S_INTERPOLATE)) && !s->n_series && !s->series_csv)
        return rd_fail(r, m, path, "<interpolate> applies to a hyetograph (an intensity "
                       "given as a list of [time, intensity] or {csv: FILE}), not a constant");
    return RP_OK;
}

/* sources: or losses: (path names which), a list of mappings. */
static rp_status rd_sources(rd_ctx *r, const yaml_node_t *n, const char *path)
{
    char kind[RD_SHOW_MAX + 16];
    rp_job *job = r->job;
    rp_status st;
    int loss = path[0] == 'l';
    rp_source **list = loss ? &job->losses : &job->sources;
    size_t *n_list = loss ? &job->n_losses : &job->n_sources;
    if (rd_is_null(n))
        return RP_OK;
    if (n->type != YAML_SEQUENCE_NODE)
        return rd_fail(r, n, path, "expected a list of %s, got %s", loss ? "losses" : "sources",
                       rd_kind(n, kind));
    size_t count = (size_t)(n->data.sequence.items.top - n->data.sequence.items.start);
    if (count == 0)
        return RP_OK;
    *list = calloc(count, sizeof **list);
    if (!*list)
        return rd_oom(r);
    *n_list = count; /* calloc'ed: rp_job_free may free every path */
    for (size_t k = 0; k < count; k++) {
        char child[RD_PATH_MAX];
        yaml_node_t *item;
        snprintf(child, sizeof child, "%s[%zu]", path, k);
        if ((st = rd_node(r, n->data.sequence.items.start[k], n, child, &item)) != RP_OK)
            return st;
        if ((st = rd_source(r, item, path, k, &(*list)[k])) != RP_OK)
            return st;
    }
    return RP_OK;
}

/* ---- sections ---- */

enum { T_END, T_STEP, T_OUTPUT_EVERY, T_START, N_TIME_KEYS };
static const char *const time_keys[N_TIME_KEYS] = {"end", "step", "output_every", "start"};

/* time.start: an ISO 8601 date and time (job_time.c reads it). */
static rp_status rd_start(rd_ctx *r, const yaml_node_t *v, const char *path, rp_job *job)
{
    char shown[RD_SHOW_MAX + 8];
    const char *s;
    rp_status st = rd_string(r, v, path, &s);
    if (st != RP_OK)
        return st;
    if (rp_job_parse_time(s, &job->time_start_unix) != 0)
        return rd_fail(r, v, path, "<%s> is not an ISO 8601 date and time (e.g. "
                       "2024-06-01T12:00:00Z, 2024-06-01 14:00:00+02:00, 2024-06-01)",
                       rd_show(v, shown));
    free(job->time_start);
    job->time_start = strdup(s);
    return job->time_start ? RP_OK : rd_oom(r);
}

static rp_status rd_time_key(rd_ctx *r, int key, const yaml_node_t *kn,
                             const yaml_node_t *v, const char *path, void *obj)
{
    (void)kn;
    rp_job *job = obj;
    if (key == T_START)
        return rd_start(r, v, path, job);
    double *field[N_TIME_KEYS - 1] = {&job->end_s, &job->step_s, &job->output_every_s};
    return rd_duration_min(r, v, path, 1, field[key]);
}

enum {
    V_METHOD, V_R1, V_R2, V_R3, V_R4, V_THETA, V_OMEGA, V_TOLERANCE, V_MAX_ITERATIONS,
    V_ON_NO_CONVERGENCE, V_FORMULATION, V_FLAT_THRESHOLD, V_CONNECTIVITY, V_ROUTING, V_WINDOW,
    N_SOLVER_KEYS
};
static const char *const solver_keys[N_SOLVER_KEYS] = {
    "method", "r1", "r2", "r3", "r4", "theta", "omega", "tolerance", "max_iterations",
    "on_no_convergence", "formulation", "flat_threshold_m", "connectivity", "routing", "window"
};

/* Penalties must be positive, theta in (0, 2] and omega in (0, 2), where
 * the multiplier step and over-relaxation can converge at all; the ranges
 * the paper (section V) ran with only warn.  These are the only checks of
 * the solver parameters: the numerics take them as given. */
static rp_status rd_solver_key(rd_ctx *r, int key, const yaml_node_t *kn,
                               const yaml_node_t *v, const char *path, void *obj)
{
    (void)kn;
    rp_solver_opts *o = obj;
    rp_status st;
    int e;
    double *penalty[4] = {&o->r1, &o->r2, &o->r3, &o->r4};
    switch (key) {
    case V_METHOD:
        if ((st = rd_enum(r, v, path, rp_job_method_names, 3, &e)) == RP_OK)
            o->method = (rp_method)e;
        return st;
    case V_R1: case V_R2: case V_R3: case V_R4: {
        double *x = penalty[key - V_R1];
        if ((st = rd_number_min(r, v, path, 0.0, 1, x)) != RP_OK)
            return st;
        return key == V_R4 ? rd_paper_range(r, v, path, *x, 0.05, 0.1)
                           : rd_paper_range(r, v, path, *x, 1.0, 10.0);
    }
    case V_THETA: case V_OMEGA: {
        double *x = key == V_THETA ? &o->theta : &o->omega;
        if ((st = rd_number(r, v, path, x)) != RP_OK)
            return st;
        /* the multiplier step converges for 0 < theta <= 2 (the paper's
         * range, section IV), over-relaxation for 0 < omega < 2 */
        if ((st = rd_require(r, v, path, *x > 0.0 && (key == V_THETA ? *x <= 2.0 : *x < 2.0),
                             key == V_THETA ? "must be in (0, 2]" : "must be in (0, 2)")) != RP_OK)
            return st;
        return key == V_THETA ? rd_paper_range(r, v, path, *x, 0.8, 1.2)
                              : rd_paper_range(r, v, path, *x, 1.2, 1.6);
    }
    case V_TOLERANCE:
        return rd_number_min(r, v, path, 0.0, 1, &o->tolerance);
    case V_FLAT_THRESHOLD:
        return rd_number_min(r, v, path, 0.0, 1, &o->flat_threshold_m);
    case V_MAX_ITERATIONS:
        if ((st = rd_int(r, v, path, &o->max_iterations)) != RP_OK)
            return st;
        return rd_require(r, v, path, o->max_iterations >= 1, "must be >= 1");
    case V_FORMULATION:
        if ((st = rd_enum(r, v, path, rp_job_formulation_names, 5, &e)) == RP_OK)
            o->formulation = e;
        return st;
    case V_ON_NO_CONVERGENCE:
        if ((st = rd_enum(r, v, path, rp_job_on_no_convergence_names, 2, &e)) == RP_OK)
            o->fail_on_no_convergence = e;
        return st;
    case V_CONNECTIVITY:
        if ((st = rd_int(r, v, path, &o->connectivity)) != RP_OK)
            return st;
        return rd_require(r, v, path, o->connectivity == 4 || o->connectivity == 8,
                          "must be 4 or 8");
    case V_ROUTING:
        if ((st = rd_enum(r, v, path, rp_job_routing_names, 2, &e)) == RP_OK)
            o->routing = e;
        return st;
    case V_WINDOW:
        if ((st = rd_enum(r, v, path, rp_job_window_names, 2, &e)) == RP_OK)
            o->window = e;
        return st;
    }
    return RP_OK;
}

enum {
    O_DIR, O_LAKE_THRESHOLD, O_RASTERS, O_FORMAT, O_COMPARE_WITH, O_QUICKLOOKS, O_OVERVIEWS,
    O_FLUX, O_CHECKPOINT_EVERY, N_OUTPUT_KEYS
};
static const char *const output_keys[N_OUTPUT_KEYS] = {
    "dir", "lake_threshold_m", "rasters", "format", "compare_with", "quicklooks", "overviews",
    "flux", "checkpoint_every"
};
static const char *const bool_names[2] = {"false", "true"};

static rp_status rd_output_key(rd_ctx *r, int key, const yaml_node_t *kn,
                               const yaml_node_t *v, const char *path, void *obj)
{
    (void)kn;
    rp_job *job = obj;
    const char *s;
    rp_status st;
    switch (key) {
    case O_DIR:
        if ((st = rd_string(r, v, path, &s)) != RP_OK)
            return st;
        job->output_dir = rp_job_path_in_dir(job->job_dir, s);
        return job->output_dir ? RP_OK : rd_oom(r);
    case O_LAKE_THRESHOLD:
        return rd_number_min(r, v, path, 0.0, 0, &job->lake_threshold_m);
    case O_RASTERS:
        return rd_rasters(r, v, path, &job->rasters);
    case O_FORMAT:
        if ((st = rd_string(r, v, path, &s)) != RP_OK)
            return st;
        job->format = strdup(s);
        return job->format ? RP_OK : rd_oom(r);
    case O_FLUX:
        return rd_enum(r, v, path, bool_names, 2, &job->flux);
    case O_CHECKPOINT_EVERY:
        return rd_duration_min(r, v, path, 1, &job->checkpoint_every_s);
    case O_QUICKLOOKS:
        return rd_enum(r, v, path, bool_names, 2, &job->quicklooks);
    case O_OVERVIEWS:
        return rd_enum(r, v, path, bool_names, 2, &job->overviews);
    case O_COMPARE_WITH:
        if ((st = rd_string(r, v, path, &s)) != RP_OK)
            return st;
        free(job->compare_with);
        job->compare_with = rp_job_path_in_dir(job->job_dir, s);
        return job->compare_with ? RP_OK : rd_oom(r);
    }
    return RP_OK;
}

/* dem: one name or pattern, or a list of them (job_dem.c expands each). */
static rp_status rd_dems(rd_ctx *r, const yaml_node_t *n, const char *path)
{
    char where[512], kind[RD_SHOW_MAX + 16];
    const char *s;
    rp_status st;
    if (n->type == YAML_SCALAR_NODE) {
        if ((st = rd_string(r, n, path, &s)) != RP_OK)
            return st;
        return rp_job_expand_dem(r->job, s, rd_where(r, n, where, sizeof where), path, r->err);
    }
    if (n->type != YAML_SEQUENCE_NODE)
        return rd_fail(r, n, path, "expected a DEM name, a glob pattern or a list of them, got %s",
                       rd_kind(n, kind));
    if (n->data.sequence.items.top == n->data.sequence.items.start)
        return rd_fail(r, n, path, "the list is empty: name at least one DEM");
    r->job->dem_batch = 1;
    size_t k = 0;
    for (yaml_node_item_t *it = n->data.sequence.items.start;
         it < n->data.sequence.items.top; it++, k++) {
        char child[RD_PATH_MAX];
        yaml_node_t *item;
        snprintf(child, sizeof child, "%s[%zu]", path, k);
        if ((st = rd_node(r, *it, n, child, &item)) != RP_OK)
            return st;
        if ((st = rd_string(r, item, child, &s)) != RP_OK)
            return st;
        if ((st = rp_job_expand_dem(r->job, s, rd_where(r, item, where, sizeof where), child,
                                    r->err)) != RP_OK)
            return st;
    }
    return RP_OK;
}

enum {
    K_DEM, K_BAND, K_MATERIAL, K_REPOSE_ANGLE, K_BOUNDARY, K_NODATA, K_SOURCES, K_TIME,
    K_SOLVER, K_OUTPUT, K_LOSSES, N_ROOT_KEYS
};
static const char *const root_keys[N_ROOT_KEYS] = {
    "dem", "band", "material", "repose_angle_deg", "boundary", "nodata", "sources", "time",
    "solver", "output", "losses"
};

static rp_status rd_root_key(rd_ctx *r, int key, const yaml_node_t *kn,
                             const yaml_node_t *v, const char *path, void *obj)
{
    (void)kn;
    rp_job *job = obj;
    rp_status st;
    int e;
    switch (key) {
    case K_DEM:
        return rd_dems(r, v, path);
    case K_BAND:
        if ((st = rd_int(r, v, path, &job->band)) != RP_OK)
            return st;
        return rd_require(r, v, path, job->band >= 1, "must be >= 1 (bands count from 1)");
    case K_MATERIAL:
        if ((st = rd_enum(r, v, path, rp_job_material_names, 2, &e)) == RP_OK)
            job->material = (rp_material)e;
        return st;
    case K_REPOSE_ANGLE:
        return rd_number(r, v, path, &job->repose_angle_deg); /* ranges: job.c */
    case K_BOUNDARY:
        if ((st = rd_enum(r, v, path, rp_job_boundary_names, 2, &e)) == RP_OK)
            job->boundary = (rp_boundary)e;
        return st;
    case K_NODATA:
        if ((st = rd_enum(r, v, path, rp_job_nodata_names, 2, &e)) == RP_OK)
            job->nodata = (rp_nodata_rule)e;
        return st;
    case K_SOURCES:
    case K_LOSSES:
        return rd_sources(r, v, path);
    case K_TIME:
        return rd_map(r, v, path, time_keys, N_TIME_KEYS, rd_time_key, job, NULL);
    case K_SOLVER:
        return rd_map(r, v, path, solver_keys, N_SOLVER_KEYS, rd_solver_key, &job->solver, NULL);
    case K_OUTPUT:
        return rd_map(r, v, path, output_keys, N_OUTPUT_KEYS, rd_output_key, job, NULL);
    }
    return RP_OK;
}

/* ---- locating keys for rp_job_finish ---- */

/* Follow key_path ("a.b[3].c") from the root; see rp_job_locate_fn. */
static int rd_locate(void *ctx, const char *key_path, char *where, size_t size)
{
    rd_ctx *r = ctx;
    yaml_node_t *n = yaml_document_get_root_node(r->doc);
    const char *p = key_path;
    if (!n) {
        snprintf(where, size, "%s:1:1", r->file);
        return 0;
    }
    for (;;) {
        rd_where(r, n, where, size);
        if (!*p)
            return 1;
        yaml_node_t *next = NULL;
        if (*p == '[') {
            char *end;
            unsigned long k = strtoul(p + 1, &end, 10);
            p = *end == ']' ? end + 1 : end;
            if (n->type == YAML_SEQUENCE_NODE
                && k < (unsigned long)(n->data.sequence.items.top - n->data.sequence.items.start))
                next = yaml_document_get_node(r->doc, n->data.sequence.items.start[k]);
        } else {
            size_t len = strcspn(p, ".[");
            for (yaml_node_pair_t *q = n->type == YAML_MAPPING_NODE ? n->data.mapping.pairs.start : NULL;
                 q && q < n->data.mapping.pairs.top && !next; q++) {
                yaml_node_t *kn = yaml_document_get_node(r->doc, q->key);
                if (kn && kn->type == YAML_SCALAR_NODE && kn->data.scalar.length == len
                    && memcmp(kn->data.scalar.value, p, len) == 0)
                    next = yaml_document_get_node(r->doc, q->value);
            }
            p += len;
        }
        if (*p == '.')
            p++;
        if (!next)
            return 0;
        n = next;
    }
}

/* job_path as given; job_dir its folder, made absolute so that resolved
 * paths stay right from any working directory (and rp_job_to_yaml's text
 * reads back the same wherever it is saved). */
static rp_status rd_job_paths(rp_job *job, const char *path, rp_error *err)
{
    const char *slash = strrchr(path, '/');
    char *dir = !slash ? strdup(".")
              : strndup(path, slash == path ? 1 : (size_t)(slash - path));
    job->job_path = strdup(path);
    if (!dir || !job->job_path) {
        free(dir);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory reading <%s>", path);
    }
    char *abs = realpath(dir, NULL);
    if (abs) { /* else keep the relative folder: still right from here */
        free(dir);
        dir = abs;
    }
    job->job_dir = dir;
    return RP_OK;
}

static rp_status rd_document(rd_ctx *r)
{
    char shown[RD_SHOW_MAX + 8];
    yaml_node_t *root = yaml_document_get_root_node(r->doc);
    if (!root || rd_is_null(root))
        return rp_fail(r->err, RP_ERR_JOB, "%s:1:1: the job file is empty: expected a mapping "
                       "with at least <dem> and <time>", r->file);
    if (root->type == YAML_SEQUENCE_NODE)
        return rd_fail(r, root, "", "the job file is a list; expected a mapping of keys "
                       "(dem: ..., time: ...)");
    if (root->type == YAML_SCALAR_NODE)
        return rd_fail(r, root, "", "the job file is the single value <%s>; expected a mapping "
                       "of keys (dem: ..., time: ...)", rd_show(root, shown));
    return rd_map(r, root, "", root_keys, N_ROOT_KEYS, rd_root_key, r->job, NULL);
}

rp_status rp_job_load_buffer(const char *text, size_t n, const char *path,
                             const char *const *sets, size_t n_sets, rp_job *job,
                             rp_error *err)
{
    yaml_parser_t parser;
    yaml_document_t doc;
    int parser_live = 0, doc_live = 0;
    rd_ctx r = {path, &doc, job, err, 0, sets, n_sets, NULL, 0};
    const unsigned char *bytes = (const unsigned char *)text;
    rp_status st;

    rp_job_defaults(job);
    if (n > (size_t)RD_MAX_FILE_BYTES) {
        st = rp_fail(err, RP_ERR_JOB, "%s: the job file is larger than 16 MiB; refusing it", path);
        goto done;
    }
    if ((st = rd_job_paths(job, path, err)) != RP_OK)
        goto done;
    if ((st = rp_job_yaml_prescan(path, 0, bytes, n, err)) != RP_OK ||
        (st = rd_str_tags(&r, bytes, n)) != RP_OK)
        goto done;
    if (!yaml_parser_initialize(&parser)) {
        st = rp_fail(err, RP_ERR_INTERNAL, "cannot start the YAML parser for <%s>", path);
        goto done;
    }
    parser_live = 1;
    yaml_parser_set_input_string(&parser, bytes, n);
    if (!yaml_parser_load(&parser, &doc)) { /* libyaml frees a partial document */
        st = rp_job_yaml_syntax_error(path, 0, &parser, bytes, n, err);
        goto done;
    }
    doc_live = 1;
    if ((st = rp_job_set_apply(&doc, sets, n_sets, err)) != RP_OK)
        goto done;
    if ((st = rd_document(&r)) != RP_OK)
        goto done;
    st = rp_job_finish_located(job, rd_locate, &r, err);
done:
    free(r.str_tags);
    if (doc_live)
        yaml_document_delete(&doc);
    if (parser_live)
        yaml_parser_delete(&parser);
    if (st != RP_OK)
        rp_job_free(job);
    return st;
}

rp_status rp_job_load_ex(const char *path, const char *const *sets, size_t n_sets,
                         rp_job *job, rp_error *err)
{
    unsigned char *text = NULL;
    size_t n = 0;
    rp_job_defaults(job);
    rp_status st = rd_read_file(path, &text, &n, err);
    if (st == RP_OK)
        st = rp_job_load_buffer((const char *)text, n, path, sets, n_sets, job, err);
    free(text);
    return st;
}

rp_status rp_job_load(const char *path, rp_job *job, rp_error *err)
{
    return rp_job_load_ex(path, NULL, 0, job, err);
}
