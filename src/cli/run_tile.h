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
    int resume;         /* continue from the checkpoint in the output folder; without
                           one, skip a run whose outputs are complete for the same
                           resolved job, else start afresh */
    int skip_done;      /* skip a run whose complete outputs were made by the same
                           resolved job from the same DEM content */
    FILE *log;          /* --log FILE, or NULL */
    size_t max_cells;
    double max_memory;  /* bytes a run may take; 0: MemAvailable / jobs */
    int jobs;           /* runs at once (to share MemAvailable), >= 1 */
    double timeout_s;   /* --timeout: stop a run (each tile) after this long; 0: never */
    const char *timeout_text; /* as given, for messages */
    int tile_folder;    /* the output folder's name is repose's (a tile): never a link */
    const char *tile;   /* the tile's name in messages, or NULL */
    const char *command; /* the command line that resumes the run (with --resume) */
    volatile sig_atomic_t *stop; /* set by SIGINT/SIGTERM (the signal) or the --timeout
                                    timer (SIGALRM): stop, with a checkpoint */
} run_opts;

typedef struct {
    rp_status status;
    int skipped;        /* RP_OK without running: the outputs were already complete */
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
