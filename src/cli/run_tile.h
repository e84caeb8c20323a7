/* run_tile.h - one DEM through the time loop (the command layer's core);
 * cmd_run.c drives it for a job or a batch of tiles.  run_log.c writes
 * the log and the progress bar. */
#ifndef REPOSE_RUN_TILE_H
#define REPOSE_RUN_TILE_H

#include <signal.h>
#include <stdio.h>

#include "repose/job/job.h"
#include "repose/core/status.h"

typedef struct {
    int quiet;          /* only warnings and errors on stderr */
    int progress;       /* a progress bar on stderr (a terminal) instead of step lines */
    int resume;         /* continue from the checkpoint in the output folder */
    FILE *log;          /* --log FILE, or NULL */
    size_t max_cells;
    const char *tile;   /* the tile's name in messages, or NULL */
    volatile sig_atomic_t *stop; /* set by SIGINT/SIGTERM: stop after the step */
} run_opts;

typedef struct {
    rp_status status;
    char message[1024];
    int lake_count;
    double lake_area_m2, lake_volume_m3, mass_error_max_abs;
    long iterations;
    long steps_not_converged;
    double wall_seconds;
} tile_result;

/* Run a single-DEM job (job->dem, outputs in job->output_dir; a batch
 * makes one per tile with rp_job_for_tile).  Prints the log; fills res.
 * Returns RP_OK, RP_DONE_NOT_CONVERGED (outputs written, some steps did
 * not converge) or the failure's status. */
rp_status run_tile(const rp_job *job, const run_opts *o, tile_result *res);

/* The progress bar after step k of n (a terminal only, not --quiet). */
void run_progress(const run_opts *o, long k, long n, double elapsed_s);


/* A log line: "TIMESTAMP repose: [tile: ]text" to the log file, and to
 * stderr when always > 0 (warnings, errors) or always == 0 and not quiet;
 * always < 0: the log file only (step lines under a progress bar). */
void run_log(const run_opts *o, int always, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

#endif
