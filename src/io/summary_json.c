/* summary_json.c - summary.json and batch.json (summary.h): what a run
 * did, in one JSON object that a script can read without parsing logs.
 *
 * Built with the one JSON writer (json_out.h).  The object holds the
 * status; the provenance (version, the commit it was built from, host,
 * start and end in UTC); the resolved job under the keys of the job file
 * (durations in seconds and rates in m/s, as resolved, with the unit in
 * the key); the method and why it was chosen; the grid with its CRS and
 * cell counts; the volume balance; the lakes and the largest of them; the
 * iteration counts; the warnings and every note:/warning: line of the log.
 * Non-finite numbers are null (a source's end of "never" is null too).
 * The file is written, flushed and fsync'ed before this returns: the
 * command layer renames it into place last, as the mark of a finished run.
 */
#include "repose/io/summary.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "repose/io/json_out.h"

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

/* The intensity: a constant under its SI key, or a hyetograph (inline
 * points in SI, or the CSV file it comes from) with its interpolation. */
static void intensity_json(rp_json_doc *d, rp_json *o, const rp_source *s)
{
    const char *key = s->intensity == RP_INTENSITY_DISCHARGE ? "discharge_m3_per_s"
                                                              : "rate_m_per_s";
    if (s->series_csv) {
        rp_json *h = rp_json_object(d, o, key);
        rp_json_str(d, h, "csv", s->series_csv);
    } else if (s->n_series > 0) {
        rp_json *pts = rp_json_array(d, o, key);
        for (size_t k = 0; k < s->n_series; k++) {
            rp_json *pt = rp_json_array(d, pts, NULL);
            rp_json_num(d, pt, NULL, s->series_t_s[k]);
            rp_json_num(d, pt, NULL, s->series_v[k]);
        }
    } else {
        rp_json_num(d, o, key, s->intensity == RP_INTENSITY_DISCHARGE ? s->discharge_m3_per_s
                                                                     : s->rate_m_per_s);
    }
    if (s->series_csv || s->n_series > 0)
        rp_json_str(d, o, "interpolate", rp_interp_name(s->interpolate));
}

static void source_json(rp_json_doc *d, rp_json *list, const rp_source *s)
{
    rp_json *o = rp_json_object(d, list, NULL);
    rp_json_str(d, o, "shape", rp_shape_name(s->shape));
    if (s->shape != RP_SHAPE_RASTER || s->intensity == RP_INTENSITY_DISCHARGE)
        intensity_json(d, o, s);
    if (s->shape == RP_SHAPE_DISK || s->shape == RP_SHAPE_RING) {
        rp_json *c = rp_json_array(d, o, "center");
        rp_json_num(d, c, NULL, s->center_x);
        rp_json_num(d, c, NULL, s->center_y);
    }
    if (s->shape == RP_SHAPE_DISK)
        rp_json_num(d, o, "radius_m", s->radius_m);
    if (s->shape == RP_SHAPE_RING) {
        rp_json_num(d, o, "inner_m", s->inner_m);
        rp_json_num(d, o, "outer_m", s->outer_m);
    }
    if (s->shape == RP_SHAPE_RASTER)
        rp_json_str(d, o, "path", s->path);
    rp_json_num(d, o, "start_s", s->start_s);
    rp_json_num(d, o, "end_s", s->end_s); /* INFINITY ("never") -> null */
}

static void solver_json(rp_json_doc *d, rp_json *o, const rp_solver_opts *so)
{
    rp_json *sv = rp_json_object(d, o, "solver");
    rp_json_str(d, sv, "method", rp_method_name(so->method));
    rp_json_str(d, sv, "formulation", rp_formulation_name(so->formulation));
    rp_json_num(d, sv, "r1", so->r1);
    rp_json_num(d, sv, "r2", so->r2);
    rp_json_num(d, sv, "r3", so->r3);
    rp_json_num(d, sv, "r4", so->r4);
    rp_json_num(d, sv, "theta", so->theta);
    rp_json_num(d, sv, "omega", so->omega);
    rp_json_num(d, sv, "tolerance", so->tolerance);
    rp_json_int(d, sv, "max_iterations", so->max_iterations);
    rp_json_str(d, sv, "on_no_convergence", so->fail_on_no_convergence ? "fail" : "warn");
}

static void output_json(rp_json_doc *d, rp_json *o, const rp_job *job)
{
    static const struct {
        unsigned bit;
        const char *name;
    } rasters[] = {
        {RP_RASTER_DEPTH, "depth"}, {RP_RASTER_SURFACE, "surface"},
        {RP_RASTER_FLUX, "flux"},   {RP_RASTER_LAKES, "lakes"},
    };
    rp_json *out = rp_json_object(d, o, "output");
    rp_json_str(d, out, "dir", job->output_dir);
    rp_json_num(d, out, "lake_threshold_m", job->lake_threshold_m);
    rp_json *ras = rp_json_array(d, out, "rasters");
    for (size_t k = 0; k < sizeof rasters / sizeof *rasters; k++)
        if (job->rasters & rasters[k].bit)
            rp_json_str(d, ras, NULL, rasters[k].name);
    rp_json_str(d, out, "format", job->format);
    rp_json_bool(d, out, "quicklooks", job->quicklooks);
    rp_json_bool(d, out, "overviews", job->overviews);
}

static void job_json(rp_json_doc *d, rp_json *root, const rp_job *job)
{
    rp_json *o = rp_json_object(d, root, "job");
    rp_json_str(d, o, "dem", job->dem);
    rp_json_int(d, o, "band", job->band);
    rp_json_str(d, o, "material", material_name(job->material));
    if (job->material == RP_MATERIAL_SAND)
        rp_json_num(d, o, "repose_angle_deg", job->repose_angle_deg);
    rp_json_str(d, o, "boundary", boundary_name(job->boundary));
    rp_json_str(d, o, "nodata", nodata_name(job->nodata));
    rp_json *src = rp_json_array(d, o, "sources");
    for (size_t k = 0; k < job->n_sources; k++)
        source_json(d, src, &job->sources[k]);
    rp_json *loss = rp_json_array(d, o, "losses");
    for (size_t k = 0; k < job->n_losses; k++)
        source_json(d, loss, &job->losses[k]);
    rp_json *t = rp_json_object(d, o, "time");
    rp_json_str(d, t, "start", job->time_start);
    rp_json_num(d, t, "end_s", job->end_s);
    rp_json_num(d, t, "step_s", job->step_s);
    rp_json_num(d, t, "output_every_s", job->output_every_s);
    solver_json(d, o, &job->solver);
    output_json(d, o, job);
}

/* ---- the summary ---------------------------------------------------- */

static void method_json(rp_json_doc *d, rp_json *root, const rp_summary *s)
{
    rp_json *m = rp_json_object(d, root, "method");
    rp_json_str(d, m, "name", s->method);
    rp_json_str(d, m, "reason", s->method_reason);
    rp_json_str(d, m, "formulation", s->formulation);
    if (s->formulation_name) {
        /* sand: what the model kept, decided from the DEM before the first step */
        rp_json_str(d, m, "formulation_name", s->formulation_name);
        rp_json_int(d, m, "steep_cells", s->steep_cells);
        rp_json_num(d, m, "max_support_slope", s->max_support_slope);
        rp_json *p = rp_json_object(d, root, "pile");
        rp_json_num(d, p, "volume_m3", s->pile_volume_m3);
        rp_json_num(d, p, "height_max_m", s->pile_height_max_m);
    }
}

static void grid_json(rp_json_doc *d, rp_json *root, const rp_summary *s)
{
    rp_json *g = rp_json_object(d, root, "grid");
    rp_json_int(d, g, "nx", s->nx);
    rp_json_int(d, g, "ny", s->ny);
    rp_json_num(d, g, "dx_m", s->dx);
    rp_json_num(d, g, "dy_m", s->dy);
    rp_json *crs = rp_json_object(d, g, "crs");
    rp_json_str(d, crs, "wkt", s->crs_wkt ? s->crs_wkt : "");
    if (s->epsg > 0)
        rp_json_int(d, crs, "epsg", s->epsg);
    else
        rp_json_null(d, crs, "epsg");
    rp_json *c = rp_json_object(d, g, "cells");
    rp_json_int(d, c, "active", s->cells_active);
    rp_json_int(d, c, "outlet", s->cells_outlet);
    rp_json_int(d, c, "wall", s->cells_wall);
    rp_json_int(d, c, "nodata", s->cells_nodata);
}

static void lakes_json(rp_json_doc *d, rp_json *root, const rp_summary *s)
{
    rp_json *v = rp_json_object(d, root, "volumes");
    rp_json_num(d, v, "in_m3", s->volume_in);
    rp_json_num(d, v, "stored_m3", s->volume_stored);
    rp_json_num(d, v, "out_m3", s->volume_out);
    rp_json_num(d, v, "lost_m3", s->volume_lost);
    rp_json_num(d, v, "mass_error_final", s->mass_error_final);
    rp_json_num(d, v, "mass_error_max_abs", s->mass_error_max_abs);
    rp_json_num(d, root, "depth_max_m", s->depth_max_m);

    rp_json *l = rp_json_object(d, root, "lakes");
    rp_json_int(d, l, "count", s->lake_count);
    rp_json_num(d, l, "area_m2", s->lake_area_m2);
    rp_json_num(d, l, "volume_m3", s->lake_volume_m3);
    rp_json *big = rp_json_array(d, l, "largest");
    for (size_t k = 0; k < s->n_lakes; k++) {
        const rp_summary_lake *L = &s->lakes[k];
        rp_json *x = rp_json_object(d, big, NULL);
        rp_json_int(d, x, "id", L->id);
        rp_json_num(d, x, "area_m2", L->area_m2);
        rp_json_num(d, x, "volume_m3", L->volume_m3);
        rp_json_num(d, x, "max_depth_m", L->max_depth_m);
        rp_json *c = rp_json_array(d, x, "centroid");
        rp_json_num(d, c, NULL, L->centroid_x);
        rp_json_num(d, c, NULL, L->centroid_y);
    }
}

static void strings_json(rp_json_doc *d, rp_json *o, const char *key, const char *const *v,
                         size_t n)
{
    rp_json *a = rp_json_array(d, o, key);
    for (size_t k = 0; k < n; k++)
        rp_json_str(d, a, NULL, v[k] ? v[k] : "");
}

/* The files written: a place kept for the output folder's list. */
static void files_json(rp_json_doc *d, rp_json *root, const rp_summary *s)
{
    if (!s->files)
        return;
    rp_json *a = rp_json_array(d, root, "files");
    for (size_t k = 0; k < s->n_files; k++) {
        rp_json *f = rp_json_object(d, a, NULL);
        rp_json_str(d, f, "name", s->files[k].name);
        rp_json_int(d, f, "bytes", s->files[k].bytes);
        rp_json_str(d, f, "sha256", s->files[k].sha256);
    }
}

static rp_json *summary_json(rp_json_doc *d, const rp_job *job, const rp_summary *s)
{
    rp_json *root = rp_json_root(d, 0);
    rp_json_str(d, root, "repose_version", s->version);
    rp_json_str(d, root, "repose_commit", s->commit);
    rp_json_str(d, root, "host", s->host);
    rp_json_str(d, root, "started_utc", s->started_utc);
    rp_json_str(d, root, "finished_utc", s->finished_utc);

    rp_json *st = rp_json_object(d, root, "status");
    rp_json_int(d, st, "exit_code", s->exit_status);
    rp_json_str(d, st, "name", rp_status_name((rp_status)s->exit_status));
    rp_json_str(d, st, "message", s->status_message ? s->status_message : "");

    if (job) {
        rp_json_str(d, root, "job_file", s->job_file ? s->job_file : job->job_path);
        job_json(d, root, job);
    } else {
        rp_json_null(d, root, "job"); /* the job file did not load */
    }
    method_json(d, root, s);
    grid_json(d, root, s);
    rp_json_int(d, root, "steps", s->steps);
    rp_json_num(d, root, "t_end_s", s->t_end_s);
    lakes_json(d, root, s);

    rp_json *it = rp_json_object(d, root, "iterations");
    rp_json_int(d, it, "total", s->iterations_total);
    rp_json_int(d, it, "max_per_step", s->iterations_max);
    rp_json_int(d, it, "steps_not_converged", s->steps_not_converged);
    rp_json_num(d, root, "wall_seconds", s->wall_seconds);
    strings_json(d, root, "warnings", s->warnings, s->n_warnings);
    strings_json(d, root, "log", s->log_lines, s->n_log_lines);
    files_json(d, root, s);
    if (s->compare_json)
        rp_json_text_member(d, root, "compare", s->compare_json);
    return root;
}

rp_status rp_summary_write(const char *path, const rp_job *job,
                           const rp_summary *s, rp_error *err)
{
    rp_json_doc d = {0};
    rp_json *root = summary_json(&d, job, s);
    rp_status st = rp_json_write(path, &d, root, err);
    rp_json_free(root);
    return st;
}

rp_status rp_batch_write_json(const char *path, const char *job_file, const rp_batch_row *rows,
                              size_t n, rp_error *err)
{
    rp_json_doc d = {0};
    rp_json *root = rp_json_root(&d, 0);
    rp_json_str(&d, root, "job_file", job_file);
    rp_json *arr = rp_json_array(&d, root, "tiles");
    size_t failed = 0;
    for (size_t k = 0; k < n; k++) {
        const rp_batch_row *r = &rows[k];
        rp_json *o = rp_json_object(&d, arr, NULL);
        rp_json_str(&d, o, "tile", r->tile);
        rp_json_str(&d, o, "dem", r->dem);
        rp_json_str(&d, o, "output_dir", r->output_dir);
        rp_json_str(&d, o, "status", r->status);
        rp_json_int(&d, o, "exit_code", r->exit_code);
        rp_json_str(&d, o, "message", r->message);
        rp_json_int(&d, o, "lake_count", r->lake_count);
        rp_json_num(&d, o, "lake_area_m2", r->lake_area_m2);
        rp_json_num(&d, o, "lake_volume_m3", r->lake_volume_m3);
        rp_json_num(&d, o, "mass_error_max_abs", r->mass_error_max_abs);
        rp_json_int(&d, o, "iterations", r->iterations);
        rp_json_num(&d, o, "wall_seconds", r->wall_seconds);
        failed += r->exit_code != 0;
    }
    rp_json_int(&d, root, "tiles_total", (int64_t)n);
    rp_json_int(&d, root, "tiles_failed", (int64_t)failed);
    rp_status st = rp_json_write(path, &d, root, err);
    rp_json_free(root);
    return st;
}
