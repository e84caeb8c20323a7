/* job_print.c - the resolved job as YAML text, for `repose validate` and
 * for the provenance that outputs carry.  Every key is written, defaults
 * included, in the order and layout of config/reference.yaml, with the
 * values as the job holds them: durations in seconds, rates in m/s, paths
 * resolved.  The text is made by libyaml's emitter, which does the quoting
 * and escaping, and numbers are written with the fewest digits that read
 * back to the same double, so rp_job_load of the text gives the same job.
 */
#include "job_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <yaml.h>

/* The growing buffer the emitter writes into; always NUL-terminated. */
typedef struct {
    char *buf;
    size_t len, cap;
} pr_out;

static int pr_write(void *data, unsigned char *bytes, size_t size)
{
    pr_out *o = data;
    if (o->len + size + 1 > o->cap) {
        size_t cap = o->cap ? o->cap : 2048;
        while (cap < o->len + size + 1)
            cap *= 2;
        char *grown = realloc(o->buf, cap);
        if (!grown)
            return 0;
        o->buf = grown;
        o->cap = cap;
    }
    memcpy(o->buf + o->len, bytes, size);
    o->len += size;
    o->buf[o->len] = '\0';
    return 1;
}

/* Each emitter helper returns 1 on success, 0 on failure (libyaml's
 * convention), so that a section reads as one chain of &&. */
static int pr_scalar(yaml_emitter_t *e, const char *text, yaml_scalar_style_t style)
{
    yaml_event_t ev;
    if (!yaml_scalar_event_initialize(&ev, NULL, NULL, (yaml_char_t *)text,
                                      (int)strlen(text), 1, 1, style))
        return 0;
    return yaml_emitter_emit(e, &ev); /* the emitter frees ev, even on failure */
}

static int pr_key(yaml_emitter_t *e, const char *name)
{
    return pr_scalar(e, name, YAML_PLAIN_SCALAR_STYLE);
}

/* Strings are always double-quoted: a path or driver name may look like a
 * number, a boolean or null to a YAML reader, or hold a ':'. */
static int pr_string(yaml_emitter_t *e, const char *key, const char *value)
{
    return pr_key(e, key) && pr_scalar(e, value ? value : "", YAML_DOUBLE_QUOTED_SCALAR_STYLE);
}

static int pr_name(yaml_emitter_t *e, const char *key, const char *const *names, int n,
                   int value)
{
    const char *name = value >= 0 && value < n ? names[value] : "unknown";
    return pr_key(e, key) && pr_scalar(e, name, YAML_PLAIN_SCALAR_STYLE);
}

/* The shortest of %.15g, %.16g, %.17g that reads back to v (%.17g always
 * does), so 0.075 is written 0.075 and not 0.074999999999999997. */
static int pr_number_value(yaml_emitter_t *e, double v)
{
    char buf[40];
    for (int digits = 15; digits <= 17; digits++) {
        snprintf(buf, sizeof buf, "%.*g", digits, v);
        if (strtod(buf, NULL) == v)
            break;
    }
    return pr_scalar(e, buf, YAML_PLAIN_SCALAR_STYLE);
}

static int pr_number(yaml_emitter_t *e, const char *key, double v)
{
    return pr_key(e, key) && pr_number_value(e, v);
}

static int pr_int(yaml_emitter_t *e, const char *key, int v)
{
    char buf[16];
    snprintf(buf, sizeof buf, "%d", v);
    return pr_key(e, key) && pr_scalar(e, buf, YAML_PLAIN_SCALAR_STYLE);
}

static int pr_map_start(yaml_emitter_t *e)
{
    yaml_event_t ev;
    return yaml_mapping_start_event_initialize(&ev, NULL, NULL, 1, YAML_BLOCK_MAPPING_STYLE)
        && yaml_emitter_emit(e, &ev);
}

static int pr_map_end(yaml_emitter_t *e)
{
    yaml_event_t ev;
    return yaml_mapping_end_event_initialize(&ev) && yaml_emitter_emit(e, &ev);
}

static int pr_seq_start(yaml_emitter_t *e, yaml_sequence_style_t style)
{
    yaml_event_t ev;
    return yaml_sequence_start_event_initialize(&ev, NULL, NULL, 1, style)
        && yaml_emitter_emit(e, &ev);
}

static int pr_seq_end(yaml_emitter_t *e)
{
    yaml_event_t ev;
    return yaml_sequence_end_event_initialize(&ev) && yaml_emitter_emit(e, &ev);
}

/* An intensity under key: the constant, the inline hyetograph as a flow
 * list of [t, v] (SI), or {csv: FILE} (values in the unit of the key the
 * file was given under: printed under that key, mm/h or SI). */
static int pr_intensity(yaml_emitter_t *e, const char *key, const rp_source *s, double constant)
{
    if (s->series_csv) {
        const char *k = s->series_csv_divisor == 1.0 ? key : "rate_mm_per_h";
        return pr_key(e, k) && pr_map_start(e) && pr_string(e, "csv", s->series_csv) &&
               pr_map_end(e);
    }
    if (s->n_series == 0)
        return pr_number(e, key, constant);
    int ok = pr_key(e, key) && pr_seq_start(e, YAML_FLOW_SEQUENCE_STYLE);
    for (size_t k = 0; ok && k < s->n_series; k++)
        ok = pr_seq_start(e, YAML_FLOW_SEQUENCE_STYLE) && pr_number_value(e, s->series_t_s[k]) &&
             pr_number_value(e, s->series_v[k]) && pr_seq_end(e);
    return ok && pr_seq_end(e);
}

static int pr_source(yaml_emitter_t *e, const rp_source *s)
{
    int ok = pr_map_start(e)
        && pr_name(e, "shape", rp_job_shape_names, 4, (int)s->shape);
    if (s->intensity == RP_INTENSITY_DISCHARGE)
        ok = ok && pr_intensity(e, "discharge_m3_per_s", s, s->discharge_m3_per_s);
    else if (s->shape != RP_SHAPE_RASTER) /* a raster's cells hold its rates */
        ok = ok && pr_intensity(e, "rate_m_per_s", s, s->rate_m_per_s);
    if (s->n_series || s->series_csv)
        ok = ok && pr_key(e, "interpolate") &&
             pr_scalar(e, rp_interp_name(s->interpolate), YAML_PLAIN_SCALAR_STYLE);
    if (s->shape == RP_SHAPE_DISK || s->shape == RP_SHAPE_RING)
        ok = ok && pr_key(e, "center") && pr_seq_start(e, YAML_FLOW_SEQUENCE_STYLE)
            && pr_number_value(e, s->center_x) && pr_number_value(e, s->center_y)
            && pr_seq_end(e);
    if (s->shape == RP_SHAPE_DISK)
        ok = ok && pr_number(e, "radius_m", s->radius_m);
    if (s->shape == RP_SHAPE_RING)
        ok = ok && pr_number(e, "inner_m", s->inner_m) && pr_number(e, "outer_m", s->outer_m);
    if (s->shape == RP_SHAPE_RASTER)
        ok = ok && pr_string(e, "path", s->path);
    ok = ok && pr_number(e, "start", s->start_s);
    if (isfinite(s->end_s)) /* absent end: the source never stops */
        ok = ok && pr_number(e, "end", s->end_s);
    return ok && pr_map_end(e);
}

/* One DEM as a string; a batch (a list or a pattern in the file) as the
 * list of its tiles, patterns expanded, so that the text reloads to the
 * same tiles even when the folder has changed since. */
static int pr_dems(yaml_emitter_t *e, const rp_job *job)
{
    if (!job->dem_batch || job->n_dems == 0)
        return pr_string(e, "dem", job->dem);
    int ok = pr_key(e, "dem") && pr_seq_start(e, YAML_BLOCK_SEQUENCE_STYLE);
    for (size_t k = 0; ok && k < job->n_dems; k++)
        ok = pr_scalar(e, job->dems[k], YAML_DOUBLE_QUOTED_SCALAR_STYLE);
    return ok && pr_seq_end(e);
}

static int pr_output(yaml_emitter_t *e, const rp_job *job);

static int pr_job(yaml_emitter_t *e, const rp_job *job)
{
    const rp_solver_opts *o = &job->solver;
    yaml_event_t ev;
    int ok = yaml_stream_start_event_initialize(&ev, YAML_UTF8_ENCODING)
        && yaml_emitter_emit(e, &ev)
        && yaml_document_start_event_initialize(&ev, NULL, NULL, NULL, 1)
        && yaml_emitter_emit(e, &ev)
        && pr_map_start(e)
        && pr_dems(e, job)
        && pr_int(e, "band", job->band)
        && pr_name(e, "material", rp_job_material_names, 2, (int)job->material)
        && pr_number(e, "repose_angle_deg", job->repose_angle_deg)
        && pr_name(e, "boundary", rp_job_boundary_names, 2, (int)job->boundary)
        && pr_name(e, "nodata", rp_job_nodata_names, 2, (int)job->nodata);

    ok = ok && pr_key(e, "sources") && pr_seq_start(e, YAML_BLOCK_SEQUENCE_STYLE);
    for (size_t k = 0; ok && k < job->n_sources; k++)
        ok = pr_source(e, &job->sources[k]);
    ok = ok && pr_seq_end(e);

    ok = ok && pr_key(e, "losses") && pr_seq_start(e, YAML_BLOCK_SEQUENCE_STYLE);
    for (size_t k = 0; ok && k < job->n_losses; k++)
        ok = pr_source(e, &job->losses[k]);
    ok = ok && pr_seq_end(e);

    ok = ok && pr_key(e, "time") && pr_map_start(e)
        && pr_string(e, "start", job->time_start)
        && pr_number(e, "end", job->end_s)
        && pr_number(e, "step", job->step_s)
        && pr_number(e, "output_every", job->output_every_s)
        && pr_map_end(e);

    ok = ok && pr_key(e, "solver") && pr_map_start(e)
        && pr_name(e, "method", rp_job_method_names, 3, (int)o->method)
        && pr_name(e, "formulation", rp_job_formulation_names, 5, o->formulation)
        && pr_number(e, "r1", o->r1)
        && pr_number(e, "r2", o->r2)
        && pr_number(e, "r3", o->r3)
        && pr_number(e, "r4", o->r4)
        && pr_number(e, "theta", o->theta)
        && pr_number(e, "omega", o->omega)
        && pr_number(e, "tolerance", o->tolerance)
        && pr_number(e, "flat_threshold_m", o->flat_threshold_m)
        && pr_int(e, "max_iterations", o->max_iterations)
        && pr_name(e, "on_no_convergence", rp_job_on_no_convergence_names, 2,
                   o->fail_on_no_convergence ? 1 : 0)
        && pr_int(e, "connectivity", o->connectivity)
        && pr_name(e, "routing", rp_job_routing_names, 2, o->routing)
        && pr_name(e, "window", rp_job_window_names, 2, o->window)
        && pr_map_end(e);

    return ok && pr_output(e, job) && pr_map_end(e)
        && yaml_document_end_event_initialize(&ev, 1) && yaml_emitter_emit(e, &ev)
        && yaml_stream_end_event_initialize(&ev) && yaml_emitter_emit(e, &ev);
}

static int pr_output(yaml_emitter_t *e, const rp_job *job)
{
    static const char *const bools[2] = {"false", "true"};
    int ok = pr_key(e, "output") && pr_map_start(e)
        && pr_string(e, "dir", job->output_dir)
        && pr_number(e, "lake_threshold_m", job->lake_threshold_m)
        && pr_key(e, "rasters") && pr_seq_start(e, YAML_FLOW_SEQUENCE_STYLE);
    for (int k = 0; ok && k < RP_JOB_N_RASTERS; k++)
        if (job->rasters & (1u << k))
            ok = pr_scalar(e, rp_job_raster_names[k], YAML_PLAIN_SCALAR_STYLE);
    ok = ok && pr_seq_end(e)
        && pr_string(e, "format", job->format)
        && pr_name(e, "quicklooks", bools, 2, job->quicklooks != 0)
        && pr_name(e, "overviews", bools, 2, job->overviews != 0)
        && pr_name(e, "flux", bools, 2, job->flux != 0)
        && (!job->compare_with || pr_string(e, "compare_with", job->compare_with))
        && pr_number(e, "checkpoint_every", job->checkpoint_every_s);
    return ok && pr_map_end(e);
}

char *rp_job_to_yaml(const rp_job *job)
{
    yaml_emitter_t e;
    pr_out out = {NULL, 0, 0};
    if (!yaml_emitter_initialize(&e))
        return NULL;
    yaml_emitter_set_output(&e, pr_write, &out);
    yaml_emitter_set_unicode(&e, 1); /* keep UTF-8 in paths as it is */
    yaml_emitter_set_width(&e, -1);  /* never fold a long path */
    yaml_emitter_set_indent(&e, 2);
    int ok = pr_job(&e, job) && yaml_emitter_flush(&e);
    yaml_emitter_delete(&e);
    if (!ok) {
        free(out.buf);
        return NULL;
    }
    return out.buf;
}
