/* summary.h - summary.json, written with json-c (summary_json.c is the
 * only file that includes json-c besides cmd_fill.c and compare_io.c,
 * which write their own reports).  It is the last output renamed into
 * place and so marks a finished run. */
#ifndef REPOSE_SUMMARY_H
#define REPOSE_SUMMARY_H

#include "repose/job/job.h"
#include "repose/core/status.h"
#include "repose/io/outdir.h" /* rp_output_file */

typedef struct {
    const char *version;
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
    double volume_in, volume_stored, volume_out;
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
    /* provenance, for checks by readers and by later runs (outdir.h, --skip-done) */
    const char *job_sha256;      /* SHA-256 of the resolved job's YAML text, or NULL */
    const char *dem_sha256;      /* SHA-256 of the DEM as read (grid, georeference, heights) */
    const char *resume_command;  /* the command line that resumes or reruns this run, or NULL */
    const rp_output_file *files; /* every other file the run wrote, with size and SHA-256 */
    size_t n_files;
} rp_summary;

/* Write summary.json to exactly `path` (RP_ERR_OUTPUT on failure). */
rp_status rp_summary_write(const char *path, const rp_job *job,
                           const rp_summary *s, rp_error *err);

/* What a later run needs of an earlier summary.json. */
typedef struct {
    int exit_code;               /* status.exit_code; -1 when absent */
    char job_sha256[RP_SHA256_HEX], dem_sha256[RP_SHA256_HEX]; /* "" when absent */
    rp_output_file *files;       /* the "files" list (malloc'ed), n_files entries */
    size_t n_files;
} rp_summary_info;

/* Parse summary.json text.  RP_ERR_INPUT when it is not JSON or not an
 * object; absent members stay at their "absent" values.  Free with
 * rp_summary_info_free (also after a failure). */
rp_status rp_summary_parse(const char *text, rp_summary_info *info, rp_error *err);
void rp_summary_info_free(rp_summary_info *info);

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

/* Read a batch.json text back: *rows gets n rows whose strings are
 * malloc'ed copies (free with rp_batch_rows_free).  RP_ERR_INPUT when it
 * is not a batch table. */
rp_status rp_batch_read_json(const char *text, rp_batch_row **rows, size_t *n, rp_error *err);
void rp_batch_rows_free(rp_batch_row *rows, size_t n);

/* Write batch.json to exactly `path` (RP_ERR_OUTPUT on failure). */
rp_status rp_batch_write_json(const char *path, const char *job_file, const rp_batch_row *rows,
                              size_t n, rp_error *err);

#endif
