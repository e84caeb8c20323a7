/* cmd_batch.h - a batch of tiles (cmd_batch.c), for cmd_run.c. */
#ifndef REPOSE_CMD_BATCH_H
#define REPOSE_CMD_BATCH_H

#include "repose/job/job.h"
#include "run_tile.h"

typedef struct {
    int jobs;               /* tiles at once, >= 1 */
    int shard_i, shard_n;   /* this machine's share: tiles I, I+N, ... */
    int only_failed;        /* run only what the last table lists as failed */
} batch_opts;

/* Run the batch job's share of tiles and write its table; returns the
 * exit status (README, "Batches and cron"). */
int run_batch(const rp_job *job, run_opts o, const batch_opts *b);

#endif
