/* summary_json.c - summary.json (summary.h): what a run did, in one JSON
 * object that a script can read without parsing logs.
 *
 * This is the only file that includes json-c.  The object holds the
 * status, the resolved job under the keys of the job file (durations in
 * seconds and rates in m/s, as resolved, with the unit in the key), the
 * method and why it was chosen, the grid, the volume balance, the lakes,
 * the iteration counts and the warnings.  JSON has no NaN or Infinity, so
 * every non-finite number is written as null (a source's end of "never"
 * is null too).  Numbers are written with the fewest digits that read
 * back to the same double.  The file is written, flushed and fsync'ed
 * before this returns: the command layer renames it into place last, as
 * the mark of a finished run.
 */
#include "repose/io/summary.h"


#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <json-c/json.h>

/* ---- values --------------------------------------------------------- */

/* A JSON number with the shortest "%.*g" that reads back exactly, or
 * null (json-c writes a NULL member as null) when d is not finite. */
static json_object *jnum(double d)
{
    if (!isfinite(d))
        return NULL;
    char buf[40];
    for (int prec = 15; prec <= 17; prec++) {
        snprintf(buf, sizeof buf, "%.*g", prec, d);
        if (strtod(buf, NULL) == d)
            break;
    }
    return json_object_new_double_s(d, buf);
}

static json_object *jstr(const char *s)
{
    return s ? json_object_new_string(s) : NULL;
}

/* Add member key = v to o.  A NULL v is a JSON null, which is also what
 * a failed allocation would give, so allocation failures are caught by
 * counting: every constructor that should have returned an object and
 * did not sets *oom. */
static void put(json_object *o, const char *key, json_object *v, int *oom)
{
    if (!o || json_object_object_add(o, key, v) != 0) {
        json_object_put(v);
        *oom = 1;
    }
}

static json_object *need(json_object *v, int *oom)
{
    if (!v)
        *oom = 1;
    return v;
}

#define PUT_NUM(o, k, d) put((o), (k), jnum(d), &oom)
#define PUT_INT(o, k, i) put((o), (k), need(json_object_new_int64((int64_t)(i)), &oom), &oom)
#define PUT_STR(o, k, s) put((o), (k), (s) ? need(jstr(s), &oom) : NULL, &oom)
#define PUT_BOOL(o, k, b) put((o), (k), need(json_object_new_boolean(b), &oom), &oom)

/* ---- the job -------------------------------------------------------- */

static const char *material_name(rp_material m)
{
    return m == RP_MATERIAL_SAND ? "sand" : "water";
}

static const char *boundary_name(rp_boundary b)
{
    return b == RP_BOUNDARY_CLOSED ? "closed" : "open";
}

static const char *nodata_name(rp_nodata_rule r)
{
    return r == RP_NODATA_WALL ? "wall" : "outlet";
}

static json_object *source_json(const rp_source *s, int *poom)
{
    int oom = 0;
    json_object *o = need(json_object_new_object(), &oom);
    PUT_STR(o, "shape", rp_shape_name(s->shape));
    if (s->intensity == RP_INTENSITY_DISCHARGE)
        PUT_NUM(o, "discharge_m3_per_s", s->discharge_m3_per_s);
    else
        PUT_NUM(o, "rate_m_per_s", s->rate_m_per_s);
    if (s->shape == RP_SHAPE_DISK || s->shape == RP_SHAPE_RING) {
        json_object *c = need(json_object_new_array(), &oom);
        if (c && (json_object_array_add(c, jnum(s->center_x)) != 0 ||
                  json_object_array_add(c, jnum(s->center_y)) != 0))
            oom = 1;
        put(o, "center", c, &oom);
    }
    if (s->shape == RP_SHAPE_DISK)
        PUT_NUM(o, "radius_m", s->radius_m);
    if (s->shape == RP_SHAPE_RING) {
        PUT_NUM(o, "inner_m", s->inner_m);
        PUT_NUM(o, "outer_m", s->outer_m);
    }
    if (s->shape == RP_SHAPE_RASTER)
        PUT_STR(o, "path", s->path);
    PUT_NUM(o, "start_s", s->start_s);
    PUT_NUM(o, "end_s", s->end_s); /* INFINITY ("never") -> null */
    if (oom)
        *poom = 1;
    return o;
}

static json_object *job_json(const rp_job *job, int *poom)
{
    static const struct {
        unsigned bit;
        const char *name;
    } rasters[] = {
        {RP_RASTER_DEPTH, "depth"}, {RP_RASTER_SURFACE, "surface"},
        {RP_RASTER_FLUX, "flux"},   {RP_RASTER_LAKES, "lakes"},
    };
    int oom = 0;
    json_object *o = need(json_object_new_object(), &oom);
    PUT_STR(o, "dem", job->dem);
    PUT_INT(o, "band", job->band);
    PUT_STR(o, "material", material_name(job->material));
    if (job->material == RP_MATERIAL_SAND)
        PUT_NUM(o, "repose_angle_deg", job->repose_angle_deg);
    PUT_STR(o, "boundary", boundary_name(job->boundary));
    PUT_STR(o, "nodata", nodata_name(job->nodata));

    json_object *src = need(json_object_new_array(), &oom);
    for (size_t k = 0; src && k < job->n_sources; k++) {
        json_object *one = source_json(&job->sources[k], &oom);
        if (json_object_array_add(src, one) != 0) {
            json_object_put(one);
            oom = 1;
        }
    }
    put(o, "sources", src, &oom);

    json_object *t = need(json_object_new_object(), &oom);
    PUT_NUM(t, "end_s", job->end_s);
    PUT_NUM(t, "step_s", job->step_s);
    PUT_NUM(t, "output_every_s", job->output_every_s);
    put(o, "time", t, &oom);

    const rp_solver_opts *so = &job->solver;
    json_object *sv = need(json_object_new_object(), &oom);
    PUT_STR(sv, "method", rp_method_name(so->method));
    PUT_STR(sv, "formulation", rp_formulation_name(so->formulation));
    PUT_NUM(sv, "r1", so->r1);
    PUT_NUM(sv, "r2", so->r2);
    PUT_NUM(sv, "r3", so->r3);
    PUT_NUM(sv, "r4", so->r4);
    PUT_NUM(sv, "theta", so->theta);
    PUT_NUM(sv, "omega", so->omega);
    PUT_NUM(sv, "tolerance", so->tolerance);
    PUT_INT(sv, "max_iterations", so->max_iterations);
    PUT_STR(sv, "on_no_convergence", so->fail_on_no_convergence ? "fail" : "warn");
    put(o, "solver", sv, &oom);

    json_object *out = need(json_object_new_object(), &oom);
    PUT_STR(out, "dir", job->output_dir);
    PUT_NUM(out, "lake_threshold_m", job->lake_threshold_m);
    json_object *ras = need(json_object_new_array(), &oom);
    for (size_t k = 0; ras && k < sizeof rasters / sizeof *rasters; k++)
        if (job->rasters & rasters[k].bit) {
            json_object *name = need(json_object_new_string(rasters[k].name), &oom);
            if (json_object_array_add(ras, name) != 0) {
                json_object_put(name);
                oom = 1;
            }
        }
    put(out, "rasters", ras, &oom);
    PUT_STR(out, "format", job->format);
    put(o, "output", out, &oom);
    if (oom)
        *poom = 1;
    return o;
}

/* ---- the summary ---------------------------------------------------- */

/* "files": every file the run wrote (but summary.json itself), with its
 * size and SHA-256; the hashes of the resolved job and of the DEM as read;
 * the command that resumes or reruns it.  outdir.c and --skip-done read
 * them back (rp_summary_parse). */
static void put_provenance(json_object *root, const rp_summary *s, int *poom)
{
    int oom = 0;
    if (s->job_sha256)
        PUT_STR(root, "job_sha256", s->job_sha256);
    if (s->dem_sha256)
        PUT_STR(root, "dem_sha256", s->dem_sha256);
    if (s->resume_command)
        PUT_STR(root, "command", s->resume_command);
    json_object *a = need(json_object_new_array(), &oom);
    for (size_t k = 0; a && k < s->n_files; k++) {
        json_object *f = need(json_object_new_object(), &oom);
        PUT_STR(f, "name", s->files[k].name);
        PUT_INT(f, "bytes", s->files[k].bytes);
        PUT_STR(f, "sha256", s->files[k].sha256);
        if (!f || json_object_array_add(a, f) != 0) {
            json_object_put(f);
            oom = 1;
        }
    }
    put(root, "files", a, &oom);
    if (oom)
        *poom = 1;
}

static json_object *summary_json(const rp_job *job, const rp_summary *s, int *poom)
{
    int oom = 0;
    json_object *root = need(json_object_new_object(), &oom);
    PUT_STR(root, "repose_version", s->version);

    json_object *st = need(json_object_new_object(), &oom);
    PUT_INT(st, "exit_code", s->exit_status);
    PUT_STR(st, "name", rp_status_name((rp_status)s->exit_status));
    PUT_STR(st, "message", s->status_message ? s->status_message : "");
    put(root, "status", st, &oom);

    if (job) {
        PUT_STR(root, "job_file", job->job_path);
        put(root, "job", job_json(job, &oom), &oom);
    } else {
        put(root, "job", NULL, &oom); /* the job file did not load */
    }

    json_object *m = need(json_object_new_object(), &oom);
    PUT_STR(m, "name", s->method);
    PUT_STR(m, "reason", s->method_reason);
    PUT_STR(m, "formulation", s->formulation);
    if (s->formulation_name) {
        /* sand: what the model kept, decided from the DEM before the first step */
        PUT_STR(m, "formulation_name", s->formulation_name);
        PUT_INT(m, "steep_cells", s->steep_cells);
        PUT_NUM(m, "max_support_slope", s->max_support_slope);
    }
    put(root, "method", m, &oom);
    if (s->formulation_name) {
        json_object *p = need(json_object_new_object(), &oom);
        PUT_NUM(p, "volume_m3", s->pile_volume_m3);
        PUT_NUM(p, "height_max_m", s->pile_height_max_m);
        put(root, "pile", p, &oom);
    }

    json_object *g = need(json_object_new_object(), &oom);
    PUT_INT(g, "nx", s->nx);
    PUT_INT(g, "ny", s->ny);
    PUT_NUM(g, "dx_m", s->dx);
    PUT_NUM(g, "dy_m", s->dy);
    put(root, "grid", g, &oom);

    PUT_INT(root, "steps", s->steps);
    PUT_NUM(root, "t_end_s", s->t_end_s);

    json_object *v = need(json_object_new_object(), &oom);
    PUT_NUM(v, "in_m3", s->volume_in);
    PUT_NUM(v, "stored_m3", s->volume_stored);
    PUT_NUM(v, "out_m3", s->volume_out);
    PUT_NUM(v, "mass_error_final", s->mass_error_final);
    PUT_NUM(v, "mass_error_max_abs", s->mass_error_max_abs);
    put(root, "volumes", v, &oom);

    json_object *l = need(json_object_new_object(), &oom);
    PUT_INT(l, "count", s->lake_count);
    PUT_NUM(l, "area_m2", s->lake_area_m2);
    PUT_NUM(l, "volume_m3", s->lake_volume_m3);
    put(root, "lakes", l, &oom);

    json_object *it = need(json_object_new_object(), &oom);
    PUT_INT(it, "total", s->iterations_total);
    PUT_INT(it, "max_per_step", s->iterations_max);
    PUT_INT(it, "steps_not_converged", s->steps_not_converged);
    put(root, "iterations", it, &oom);

    PUT_NUM(root, "wall_seconds", s->wall_seconds);

    json_object *w = need(json_object_new_array(), &oom);
    for (size_t k = 0; w && k < s->n_warnings; k++) {
        json_object *one = need(jstr(s->warnings[k] ? s->warnings[k] : ""), &oom);
        if (json_object_array_add(w, one) != 0) {
            json_object_put(one);
            oom = 1;
        }
    }
    put(root, "warnings", w, &oom);
    if (s->compare_json) {
        json_object *c = json_tokener_parse(s->compare_json);
        put(root, "compare", need(c, &oom), &oom);
    }
    put_provenance(root, s, &oom);
    if (oom)
        *poom = 1;
    return root;
}

/* Write root to path, flushed and fsync'ed; a failed write leaves no file. */
static rp_status write_json(const char *path, json_object *root, int oom, rp_error *err)
{
    FILE *f;
    if (oom || !root)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory writing <%s>", path);
    size_t len = 0;
    const char *text = json_object_to_json_string_length(
        root, JSON_C_TO_STRING_PRETTY | JSON_C_TO_STRING_SPACED | JSON_C_TO_STRING_NOSLASHESCAPE,
        &len);
    if (!text)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory writing <%s>", path);
    f = fopen(path, "w");
    if (!f)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s", path, strerror(errno));
    /* fsync fails with EINVAL on files that cannot be synchronised (a
     * pipe, a terminal); what was written still stands. */
    int ok = fwrite(text, 1, len, f) == len && fputc('\n', f) != EOF && fflush(f) == 0 &&
             (fsync(fileno(f)) == 0 || errno == EINVAL);
    int why = errno;
    if (fclose(f) != 0 && ok) {
        ok = 0;
        why = errno;
    }
    if (!ok) {
        /* Never leave half a summary: it would mark the run finished.
         * Only a regular file is removed (not a device like /dev/full). */
        struct stat sb;
        if (stat(path, &sb) == 0 && S_ISREG(sb.st_mode))
            unlink(path);
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s", path, strerror(why));
    }
    return RP_OK;
}

rp_status rp_summary_write(const char *path, const rp_job *job,
                           const rp_summary *s, rp_error *err)
{
    int oom = 0;
    json_object *root = summary_json(job, s, &oom);
    rp_status st = write_json(path, root, oom, err);
    json_object_put(root);
    return st;
}

/* ---- reading a summary back ------------------------------------------ */

static void copy_member(json_object *o, const char *key, char *dst, size_t size)
{
    json_object *v;
    if (json_object_object_get_ex(o, key, &v) && json_object_is_type(v, json_type_string))
        snprintf(dst, size, "%s", json_object_get_string(v));
}

static rp_status parse_files(json_object *arr, rp_summary_info *info, rp_error *err)
{
    size_t n = json_object_array_length(arr);
    info->files = calloc(n ? n : 1, sizeof *info->files);
    if (!info->files)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory reading a summary");
    for (size_t k = 0; k < n; k++) {
        json_object *f = json_object_array_get_idx(arr, k), *b;
        rp_output_file *o = &info->files[info->n_files];
        if (!json_object_is_type(f, json_type_object))
            continue;
        copy_member(f, "name", o->name, sizeof o->name);
        copy_member(f, "sha256", o->sha256, sizeof o->sha256);
        o->bytes = json_object_object_get_ex(f, "bytes", &b) && json_object_is_type(b, json_type_int)
                       ? json_object_get_int64(b) : -1;
        if (o->name[0] && strlen(o->sha256) == RP_SHA256_HEX - 1 && o->bytes >= 0)
            info->n_files++;
    }
    return RP_OK;
}

rp_status rp_summary_parse(const char *text, rp_summary_info *info, rp_error *err)
{
    memset(info, 0, sizeof *info);
    info->exit_code = -1;
    json_object *root = json_tokener_parse(text), *v, *c;
    if (!root || !json_object_is_type(root, json_type_object)) {
        json_object_put(root);
        return rp_fail(err, RP_ERR_INPUT, "not a summary.json (no JSON object)");
    }
    if (json_object_object_get_ex(root, "status", &v) &&
        json_object_object_get_ex(v, "exit_code", &c) && json_object_is_type(c, json_type_int))
        info->exit_code = json_object_get_int(c);
    copy_member(root, "job_sha256", info->job_sha256, sizeof info->job_sha256);
    copy_member(root, "dem_sha256", info->dem_sha256, sizeof info->dem_sha256);
    rp_status st = RP_OK;
    if (json_object_object_get_ex(root, "files", &v) && json_object_is_type(v, json_type_array))
        st = parse_files(v, info, err);
    json_object_put(root);
    return st;
}

void rp_summary_info_free(rp_summary_info *info)
{
    free(info->files);
    info->files = NULL;
    info->n_files = 0;
}

rp_status rp_batch_write_json(const char *path, const char *job_file, const rp_batch_row *rows,
                              size_t n, rp_error *err)
{
    int oom = 0;
    json_object *root = need(json_object_new_object(), &oom);
    PUT_STR(root, "job_file", job_file);
    json_object *arr = need(json_object_new_array(), &oom);
    size_t failed = 0;
    for (size_t k = 0; k < n; k++) {
        const rp_batch_row *r = &rows[k];
        json_object *o = need(json_object_new_object(), &oom);
        PUT_STR(o, "tile", r->tile);
        PUT_STR(o, "dem", r->dem);
        PUT_STR(o, "output_dir", r->output_dir);
        PUT_STR(o, "status", r->status);
        PUT_INT(o, "exit_code", r->exit_code);
        PUT_STR(o, "message", r->message);
        PUT_INT(o, "lake_count", r->lake_count);
        PUT_NUM(o, "lake_area_m2", r->lake_area_m2);
        PUT_NUM(o, "lake_volume_m3", r->lake_volume_m3);
        PUT_NUM(o, "mass_error_max_abs", r->mass_error_max_abs);
        PUT_INT(o, "iterations", r->iterations);
        PUT_NUM(o, "wall_seconds", r->wall_seconds);
        failed += r->exit_code != 0;
        if (!o || json_object_array_add(arr, o) != 0) {
            json_object_put(o);
            oom = 1;
        }
    }
    put(root, "tiles", arr, &oom);
    PUT_INT(root, "tiles_total", n);
    PUT_INT(root, "tiles_failed", failed);
    rp_status st = write_json(path, root, oom, err);
    json_object_put(root);
    return st;
}

/* ---- reading a batch table back ---------------------------------------- */

static char *dup_member(json_object *o, const char *key)
{
    json_object *v;
    const char *s = json_object_object_get_ex(o, key, &v) ? json_object_get_string(v) : NULL;
    return strdup(s ? s : "");
}

static double num_member(json_object *o, const char *key)
{
    json_object *v;
    return json_object_object_get_ex(o, key, &v) && v ? json_object_get_double(v) : NAN;
}

static int row_from_json(json_object *o, rp_batch_row *r)
{
    json_object *v;
    char *s[5] = {dup_member(o, "tile"), dup_member(o, "dem"), dup_member(o, "output_dir"),
                  dup_member(o, "status"), dup_member(o, "message")};
    r->tile = s[0];
    r->dem = s[1];
    r->output_dir = s[2];
    r->status = s[3];
    r->message = s[4];
    r->exit_code = json_object_object_get_ex(o, "exit_code", &v) ? json_object_get_int(v) : 1;
    r->lake_count = json_object_object_get_ex(o, "lake_count", &v) ? json_object_get_int(v) : 0;
    r->lake_area_m2 = num_member(o, "lake_area_m2");
    r->lake_volume_m3 = num_member(o, "lake_volume_m3");
    r->mass_error_max_abs = num_member(o, "mass_error_max_abs");
    r->iterations = json_object_object_get_ex(o, "iterations", &v) ? (long)json_object_get_int64(v)
                                                                   : 0;
    r->wall_seconds = num_member(o, "wall_seconds");
    return s[0] && s[1] && s[2] && s[3] && s[4] ? 0 : -1;
}

rp_status rp_batch_read_json(const char *text, rp_batch_row **rows, size_t *n, rp_error *err)
{
    *rows = NULL;
    *n = 0;
    json_object *root = json_tokener_parse(text), *arr;
    if (!root || !json_object_object_get_ex(root, "tiles", &arr) ||
        !json_object_is_type(arr, json_type_array)) {
        json_object_put(root);
        return rp_fail(err, RP_ERR_INPUT, "not a batch table (no \"tiles\" list)");
    }
    size_t len = json_object_array_length(arr);
    rp_batch_row *r = calloc(len ? len : 1, sizeof *r);
    rp_status st = r ? RP_OK : rp_fail(err, RP_ERR_INTERNAL, "out of memory reading a batch table");
    for (size_t k = 0; st == RP_OK && k < len; k++) {
        json_object *o = json_object_array_get_idx(arr, k);
        if (!json_object_is_type(o, json_type_object))
            continue;
        if (row_from_json(o, &r[*n]) != 0)
            st = rp_fail(err, RP_ERR_INTERNAL, "out of memory reading a batch table");
        (*n)++;
    }
    json_object_put(root);
    if (st != RP_OK) {
        rp_batch_rows_free(r, *n);
        *n = 0;
        return st;
    }
    *rows = r;
    return RP_OK;
}

void rp_batch_rows_free(rp_batch_row *rows, size_t n)
{
    for (size_t k = 0; rows && k < n; k++) {
        free((char *)rows[k].tile);
        free((char *)rows[k].dem);
        free((char *)rows[k].output_dir);
        free((char *)rows[k].status);
        free((char *)rows[k].message);
    }
    free(rows);
}
