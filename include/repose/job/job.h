/* job.h - a repose job, resolved: every key of config/reference.yaml with
 * its default filled in and its value checked.
 *
 * The numerics never see YAML: job_yaml.c turns a file into this struct
 * (with job_set.c applying command-line overrides to the document first),
 * and job_print.c turns it back into YAML text for `repose validate` and
 * the outputs' provenance; these three and yaml_read.c (the typed reading
 * job_yaml.c is built from) are the only files of the module
 * that include yaml.h.  job_dem.c expands `dem:` lists and glob patterns.
 * Units are SI and in the names: durations in seconds, rates in m/s.
 */
#ifndef REPOSE_JOB_H
#define REPOSE_JOB_H

#include <stddef.h>

#include "repose/core/status.h"
#include "repose/solve/sources.h" /* rp_shape */
#include "repose/solve/fill.h"    /* RP_LAKE_THRESHOLD_DEFAULT_M */
#include "repose/solve/step.h"    /* RP_FLAT_THRESHOLD_DEFAULT_M */

/* Limits on a run's length (job.c refuses more, RP_ERR_JOB naming the keys
 * and the counts): time.end / time.step steps, and snapshots of the series
 * at time.output_every.  A million steps of the smallest DEM take minutes;
 * 10^5 snapshots of a 1000 x 1000 DEM would be 1.2 TB before compression. */
#define RP_JOB_MAX_STEPS 10000000L
#define RP_JOB_MAX_SNAPSHOTS 100000L

typedef enum { RP_MATERIAL_WATER = 0, RP_MATERIAL_SAND = 1 } rp_material;
typedef enum { RP_BOUNDARY_OPEN = 0, RP_BOUNDARY_CLOSED = 1 } rp_boundary;
typedef enum { RP_NODATA_OUTLET = 0, RP_NODATA_WALL = 1 } rp_nodata_rule;
/* Which intensity key the user gave: a depth rate over the shape
 * (rate_mm_per_h or rate_m_per_s, stored in m/s), or a discharge spread
 * over the shape's cells (discharge_m3_per_s). */
typedef enum { RP_INTENSITY_RATE = 0, RP_INTENSITY_DISCHARGE = 1 } rp_intensity;
typedef enum { RP_METHOD_AUTO = 0, RP_METHOD_DIRECT, RP_METHOD_ALG } rp_method;

enum { /* bits of rp_job.rasters */
    RP_RASTER_DEPTH = 1, RP_RASTER_SURFACE = 2, RP_RASTER_FLUX = 4, RP_RASTER_LAKES = 8,
    RP_RASTER_ALL = 15
};

/* How a hyetograph's points are joined (a source's `interpolate:`). */
typedef enum { RP_INTERP_STEP = 0, RP_INTERP_LINEAR = 1 } rp_interp;

/* A source (or a loss, rp_job.losses, which takes the same keys but no
 * discharge).  Its intensity is a constant, or a hyetograph: points
 * (t_i, v_i) of the intensity in SI units (m/s, or m^3/s for a
 * discharge), t_i in seconds from the run's start, strictly increasing;
 * given inline (series_t_s/series_v, n_series > 0) or as a CSV file
 * (series_csv, read by the run: its values are in the key's unit, and
 * value / series_csv_divisor is SI: 3.6e6 for mm/h, 1 for SI keys). */
typedef struct {
    rp_shape shape;
    rp_intensity intensity;
    double *series_t_s, *series_v; /* inline hyetograph, n_series points */
    size_t n_series;
    char *series_csv;           /* {csv: FILE}, resolved against the job's folder */
    double series_csv_divisor;  /* CSV value / divisor = SI value */
    rp_interp interpolate;      /* default step */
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
    int formulation;       /* sand: rp_sand_formulation (sand.h), default auto */
    double r1, r2, r3, r4; /* dimensionless penalties; see alg.h for the scaling */
    double theta;          /* multiplier step factor */
    double omega;          /* over-relaxation factor of the inner solves */
    double tolerance;      /* section V criterion threshold, default 1e-3 */
    double flat_threshold_m; /* the solvers' own depth threshold (flat faces, wet
                                and sand cells, stopping tests), > 0; default
                                RP_FLAT_THRESHOLD_DEFAULT_M (step.h) */
    int max_iterations;    /* outer iterations per step */
    int fail_on_no_convergence; /* on_no_convergence: fail (1) or warn (0) */
    int connectivity;      /* direct's stencil: 4 (default) or 8; alg and sand: 4 only */
    int routing;           /* direct: 0 proportional (default), 1 steepest (direct.h) */
    int window;            /* sand: 0 auto (default: the active window), 1 off (the
                              whole DEM every step); RP_WINDOW_* (step.h) */
} rp_solver_opts;

typedef struct {
    char *job_path;        /* as given on the command line */
    char *job_dir;         /* its folder, for relative paths */

    /* The DEMs, resolved: `dem:` is one name, a glob pattern or a list of
     * both.  Invariants after a successful load or rp_job_finish:
     * n_dems >= 1; relative names joined to job_dir; patterns expanded
     * with glob(3); the list sorted (strcmp) with duplicates removed; the
     * stems (rp_job_dem_stem) pairwise distinct when there are several
     * or dem_batch; at most 50000 DEMs.  dem == dems[0], the same
     * pointer, not a copy (rp_job_free frees dems[] and never a dem that
     * points into it): do not free dem on its own; to run one tile, use
     * rp_job_for_tile. */
    char *dem;             /* = dems[0], for single-DEM code */
    char **dems;
    size_t n_dems;
    int dem_batch;         /* 1 when `dem:` was a list or held a pattern
                              (outputs go to output_dir/<stem>/), 0 for
                              one plain name (outputs in output_dir) */
    int band;              /* default 1 */
    rp_material material;  /* default water */
    double repose_angle_deg; /* sand only; 0 for water */
    rp_boundary boundary;  /* default open */
    rp_nodata_rule nodata; /* default outlet */

    rp_source *sources;
    size_t n_sources;
    rp_source *losses;     /* infiltration, evaporation: taken from standing
                              water only (never below h0); rates only */
    size_t n_losses;

    double end_s;          /* time.end, required, > 0 */
    double step_s;         /* time.step, default end/10, 0 < step <= end */
    double output_every_s; /* time.output_every, default step */
    char *time_start;      /* time.start as given, ISO 8601; default
                              "1970-01-01T00:00:00Z" */
    long long time_start_unix; /* the same in seconds since 1970-01-01 UTC */

    rp_solver_opts solver;

    char *output_dir;      /* output.dir, resolved against job_dir; default "out" */
    double lake_threshold_m; /* outputs and compare only: a lake cell has depth >
                                this; default RP_LAKE_THRESHOLD_DEFAULT_M */
    unsigned rasters;      /* RP_RASTER_* bits, default all */
    int flux;              /* output.flux: 1 (default) computes the flux; 0 skips it
                              entirely (no flux raster, no flux_x/flux_y in series.h5) */
    double checkpoint_every_s; /* output.checkpoint_every: wall seconds between
                                  periodic checkpoints, default 600 */
    char *format;          /* GDAL driver short name, default GTiff */
    int quicklooks;        /* output.quicklooks: PNG per snapshot, default 1 */
    int overviews;         /* output.overviews: raster overviews, default 1
                              (GeoTIFF and COG only; ignored elsewhere) */
    char *compare_with;    /* output.compare_with: a reference lake raster
                              (resolved against job_dir) whose comparison
                              with the final depth goes into summary.json;
                              NULL when not given */

    /* Warnings found while reading (out-of-range but allowed values),
     * each a located message; the command layer prints them. */
    char **warnings;
    size_t n_warnings;
} rp_job;

/* Read and check a job file.  On failure the message names the file,
 * line:column and key, e.g.
 *   "job.yaml:7:3: unknown key <solvr> (did you mean <solver>?)"
 * and the status is RP_ERR_JOB (or RP_ERR_INPUT when the file cannot be
 * read, or a `dem:` pattern matches no file: "job.yaml:1:6: dem[1]: the
 * pattern <b/x*.tif> matches no file (looked in </jobs>)").  On success
 * *job owns all its strings; free with rp_job_free.
 * On failure *job is left as rp_job_defaults makes it (nothing to free,
 * freeing is harmless).  rp_job_load(p, j, e) = rp_job_load_ex(p, NULL, 0, j, e). */
rp_status rp_job_load(const char *path, rp_job *job, rp_error *err);

/* rp_job_load with command-line overrides, sets[k] = "key.path=value"
 * (`repose run --set`), applied in order (a later one wins) to the parsed
 * document before any check, so that every check applies to them:
 *   key.path  names joined by '.', list items as [N] counting from 0:
 *             dem, solver.r2, time.step, sources[0].rate_mm_per_h.  A
 *             missing key or section is added ("solver.r2" on a job
 *             without solver:), an existing one replaced; sources[N]
 *             with N = the number of sources appends one.
 *   value     parsed as YAML, so 8, 30min, direct, [a.tif, b.tif] and
 *             {shape: uniform, rate_mm_per_h: 5} all work (quote a value
 *             that starts with '*': 'dem="*.tif"').
 * Errors in an override are located by the override instead of
 * FILE:LINE:COL, e.g.
 *   "--set solver.r9=8: solver: unknown key <r9> (did you mean <r1>?)"
 * (RP_ERR_JOB); a malformed override (no '=', a bad key path) is
 * RP_ERR_USAGE.  The resolved job (rp_job_to_yaml) includes the
 * overrides. */
rp_status rp_job_load_ex(const char *path, const char *const *sets, size_t n_sets,
                         rp_job *job, rp_error *err); /* sets may be NULL when n_sets is 0 */

/* The same from memory: text[0..n) is the job file's content (at most
 * 16 MiB; need not be NUL-terminated), path names it in messages and gives
 * the folder relative paths are taken from (the file need not exist). */
rp_status rp_job_load_buffer(const char *text, size_t n, const char *path,
                             const char *const *sets, size_t n_sets, rp_job *job,
                             rp_error *err);

/* Tile k of a batch job as a job of its own: a deep copy of *batch with
 * dems = {batch->dems[k]}, dem_batch = 0, and, when batch->dem_batch,
 * output_dir = batch->output_dir/<stem of dems[k]>.  Its rp_job_to_yaml
 * names only that tile.  Free with rp_job_free. */
rp_status rp_job_for_tile(const rp_job *batch, size_t k, rp_job *tile, rp_error *err);

/* The stem of a DEM name, used for output.dir/<stem>/: the last path
 * component without its extension ("tiles/n45e006.tif" -> "n45e006",
 * "a.b.tif" -> "a.b", ".hidden" -> ".hidden"), with GDAL's
 * 'DRIVER:"file":sub' syntax reduced to the file's stem.  Writes at most
 * size bytes, NUL-terminated (size >= 1), and returns the stem's full
 * length (like snprintf). */
size_t rp_job_dem_stem(const char *dem, char *buf, size_t size);

/* Fill every field with its default (end_s = 0 means "not given"). */
void rp_job_defaults(rp_job *job);

/* Apply the defaults that depend on other keys (step from end, ...) and
 * the cross-key checks; called by rp_job_load after parsing.  A job built
 * in code may set only dem (strdup'ed): it becomes dems = {dem}.  The
 * list is sorted, deduplicated and its stems checked here. */
rp_status rp_job_finish(rp_job *job, rp_error *err);

void rp_job_free(rp_job *job);

/* The resolved job as YAML text (malloc'ed, NUL-terminated): every key,
 * defaults included, in the layout of config/reference.yaml.  Parsing the
 * text again gives the same job. */
char *rp_job_to_yaml(const rp_job *job);

/* ISO 8601 date and time, e.g. "2024-06-01T12:00:00Z", "2024-06-01
 * 12:00:00+02:00", "2024-06-01" (midnight UTC); no zone means UTC.  0 and
 * *unix_s (seconds since 1970-01-01T00:00:00Z) when it reads, -1 when not.
 * Parsed with strptime(3) and timegm(3). */
int rp_job_parse_time(const char *s, long long *unix_s);
/* unix_s as "YYYY-MM-DDTHH:MM:SSZ" into buf (at least 21 bytes). */
void rp_job_format_time(long long unix_s, char *buf, size_t size);
/* A duration as the job file writes it: "3600", "90s", "10min", "1.5h",
 * "30 s", "2d".  0 and *out_s when it reads, -1 when not. */
int rp_job_parse_duration(const char *s, double *out_s);

/* Names used in messages and outputs. */
const char *rp_method_name(rp_method m);
const char *rp_shape_name(rp_shape s);
const char *rp_formulation_name(int formulation); /* solver.formulation */
const char *rp_interp_name(rp_interp i);          /* "step", "linear" */

#endif
