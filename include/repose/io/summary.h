/* summary.h - summary.json, a run's record that a batch can be audited
 * from: what ran (version, commit, host, start and end in UTC), on what
 * (the job, the grid, its CRS and cell counts), how (the method and why),
 * what came out (volumes, the largest lakes, the files) and what the log
 * said (every note: and warning: line).  Written through the one JSON
 * writer (json_out.h).  It is the last output renamed into place and so
 * marks a finished run. */
#ifndef REPOSE_SUMMARY_H
#define REPOSE_SUMMARY_H

#include "repose/job/job.h"
#include "repose/core/status.h"

/* One lake of the summary's list of the largest (by area). */
typedef struct {
    int id;                      /* its label in lakes.tif */
    double area_m2, volume_m3, max_depth_m;
    double centroid_x, centroid_y; /* map coordinates (the CRS's units) */
} rp_summary_lake;

/* One file written (filled by the output folder's commit; may be absent). */
typedef struct {
    const char *name;            /* relative to output.dir */
    long long bytes;
    const char *sha256;          /* 64 hex digits */
} rp_summary_file;

#define RP_SUMMARY_MAX_LAKES 10

typedef struct {
    const char *version;
    const char *commit;          /* git describe of the build, or "unknown" */
    const char *job_file;        /* the job file's absolute path (NULL: job->job_path) */
    const char *host;            /* gethostname(), or NULL */
    const char *started_utc;     /* ISO 8601, "2026-01-02T03:04:05Z" */
    const char *finished_utc;
    const char *crs_wkt;         /* the DEM's CRS ("" when it has none) */
    int epsg;                    /* its EPSG code, 0 when none is known */
    long cells_active, cells_outlet, cells_wall, cells_nodata;
    double depth_max_m;          /* deepest material on an ACTIVE cell at the end */
    const rp_summary_lake *lakes; /* the largest lakes, largest first */
    size_t n_lakes;
    const char *const *log_lines; /* every note: and warning: line of the log */
    size_t n_log_lines;
    const rp_summary_file *files; /* NULL: the list is not written */
    size_t n_files;
    const char *method;          /* "direct" or "alg" */
    const char *method_reason;   /* why auto picked it, or "asked for" */
    const char *formulation;     /* what was modelled, e.g. "water: q, h, zeta; no p, nu" */
    const char *formulation_name; /* sand: "reduced", "full" or "obstacle"; NULL for water */
    long steep_cells;            /* sand: ACTIVE cells with support steeper than gamma */
    double max_support_slope;    /* sand: the steepest support slope */
    double pile_volume_m3;       /* sand: sand on the support at the end */
    double pile_height_max_m;    /* sand: thickest point of the pile */
    int exit_status;
    const char *status_message;  /* "" on success */
    int nx, ny;
    double dx, dy;
    long steps;
    double t_end_s;
    double volume_in, volume_stored, volume_out, volume_lost;
    double mass_error_final, mass_error_max_abs;
    int lake_count;
    double lake_area_m2, lake_volume_m3;
    long iterations_total;
    int iterations_max;
    long steps_not_converged;
    double wall_seconds;
    const char *const *warnings;
    size_t n_warnings;
    const char *compare_json;    /* output.compare_with: the report as JSON text, or NULL */
} rp_summary;

/* Write summary.json to exactly `path` (RP_ERR_OUTPUT on failure). */
rp_status rp_summary_write(const char *path, const rp_job *job,
                           const rp_summary *s, rp_error *err);

/* One tile of a batch: a row of batch.csv and batch.json. */
typedef struct {
    const char *tile, *dem, *output_dir;
    const char *status;          /* "ok", "failed", "not run" */
    int exit_code;
    const char *message;
    int lake_count;
    double lake_area_m2, lake_volume_m3, mass_error_max_abs;
    long iterations;
    double wall_seconds;
} rp_batch_row;

/* Write batch.json to exactly `path` (RP_ERR_OUTPUT on failure). */
rp_status rp_batch_write_json(const char *path, const char *job_file, const rp_batch_row *rows,
                              size_t n, rp_error *err);

#endif
