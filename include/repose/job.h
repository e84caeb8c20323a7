/* job.h - a repose job, resolved: every key of config/reference.yaml with
 * its default filled in and its value checked.
 *
 * The numerics never see YAML: job_yaml.c (the only file that includes
 * yaml.h) turns a file into this struct, and job_print.c turns it back
 * into YAML text for `repose validate` and the outputs' provenance.
 * Units are SI and in the names: durations in seconds, rates in m/s.
 */
#ifndef REPOSE_JOB_H
#define REPOSE_JOB_H

#include <stddef.h>

#include "repose/status.h"

typedef enum { RP_MATERIAL_WATER = 0, RP_MATERIAL_SAND = 1 } rp_material;
typedef enum { RP_BOUNDARY_OPEN = 0, RP_BOUNDARY_CLOSED = 1 } rp_boundary;
typedef enum { RP_NODATA_OUTLET = 0, RP_NODATA_WALL = 1 } rp_nodata_rule;
typedef enum {
    RP_SHAPE_UNIFORM = 0, RP_SHAPE_DISK, RP_SHAPE_RING, RP_SHAPE_RASTER
} rp_shape;
/* Which intensity key the user gave: a depth rate over the shape
 * (rate_mm_per_h or rate_m_per_s, stored in m/s), or a discharge spread
 * over the shape's cells (discharge_m3_per_s). */
typedef enum { RP_INTENSITY_RATE = 0, RP_INTENSITY_DISCHARGE = 1 } rp_intensity;
typedef enum { RP_METHOD_AUTO = 0, RP_METHOD_DIRECT, RP_METHOD_ALG } rp_method;

enum { /* bits of rp_job.rasters */
    RP_RASTER_DEPTH = 1, RP_RASTER_SURFACE = 2, RP_RASTER_FLUX = 4, RP_RASTER_LAKES = 8,
    RP_RASTER_ALL = 15
};

typedef struct {
    rp_shape shape;
    rp_intensity intensity;
    double rate_m_per_s;        /* when intensity == RATE */
    double discharge_m3_per_s;  /* when intensity == DISCHARGE */
    double center_x, center_y;  /* disk, ring: DEM map coordinates */
    double radius_m;            /* disk */
    double inner_m, outer_m;    /* ring */
    char *path;                 /* raster: resolved against the job's folder */
    double start_s;             /* default 0 */
    double end_s;               /* default INFINITY (never stops) */
    int line, column;           /* where the source starts in the job file */
} rp_source;

typedef struct {
    rp_method method;      /* default auto */
    double r1, r2, r3, r4; /* dimensionless penalties; see alg.h for the scaling */
    double theta;          /* multiplier step factor */
    double omega;          /* over-relaxation factor of the inner solves */
    double tolerance;      /* section V criterion threshold, default 1e-3 */
    int max_iterations;    /* outer iterations per step */
    int fail_on_no_convergence; /* on_no_convergence: fail (1) or warn (0) */
} rp_solver_opts;

typedef struct {
    char *job_path;        /* as given on the command line */
    char *job_dir;         /* its folder, for relative paths */

    char *dem;             /* GDAL dataset name, resolved against job_dir
                              when it is a relative file path */
    int band;              /* default 1 */
    rp_material material;  /* default water */
    double repose_angle_deg; /* sand only; 0 for water */
    rp_boundary boundary;  /* default open */
    rp_nodata_rule nodata; /* default outlet */

    rp_source *sources;
    size_t n_sources;

    double end_s;          /* time.end, required, > 0 */
    double step_s;         /* time.step, default end/10, 0 < step <= end */
    double output_every_s; /* time.output_every, default step */

    rp_solver_opts solver;

    char *output_dir;      /* output.dir, resolved against job_dir; default "out" */
    double lake_threshold_m; /* default 1e-3 */
    unsigned rasters;      /* RP_RASTER_* bits, default all */
    char *format;          /* GDAL driver short name, default GTiff */

    /* Warnings found while reading (out-of-range but allowed values),
     * each a located message; the command layer prints them. */
    char **warnings;
    size_t n_warnings;
} rp_job;

/* Read and check a job file.  On failure the message names the file,
 * line:column and key, e.g.
 *   "job.yaml:7:3: unknown key <solvr> (did you mean <solver>?)"
 * and the status is RP_ERR_JOB (or RP_ERR_INPUT when the file cannot be
 * read).  On success *job owns all its strings; free with rp_job_free. */
rp_status rp_job_load(const char *path, rp_job *job, rp_error *err);

/* Fill every field with its default (end_s = 0 means "not given"). */
void rp_job_defaults(rp_job *job);

/* Apply the defaults that depend on other keys (step from end, ...) and
 * the cross-key checks; called by rp_job_load after parsing. */
rp_status rp_job_finish(rp_job *job, rp_error *err);

void rp_job_free(rp_job *job);

/* The resolved job as YAML text (malloc'ed, NUL-terminated): every key,
 * defaults included, in the layout of config/reference.yaml.  Parsing the
 * text again gives the same job. */
char *rp_job_to_yaml(const rp_job *job);

/* Names used in messages and outputs. */
const char *rp_method_name(rp_method m);
const char *rp_shape_name(rp_shape s);

#endif
