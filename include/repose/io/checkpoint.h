/* checkpoint.h - the state of an interrupted run, so that `repose run
 * --resume` continues it and ends where an uninterrupted run would, to
 * round-off.  Written with HDF5 (checkpoint_h5.c) next to the staged
 * outputs; only the command layer uses it. */
#ifndef REPOSE_CHECKPOINT_H
#define REPOSE_CHECKPOINT_H

#include <stddef.h>

#include "repose/core/status.h"

typedef struct {
    long step;               /* steps done */
    double t_s;              /* time reached */
    double next_out_s;       /* next snapshot time */
    double volume_in, volume_out, mass_error_max_abs;
    double volume_lost;      /* cumulative losses (losses.h), m^3 */
    long iterations_total, steps_not_converged;
    int iterations_max;
    double wall_seconds;     /* spent so far */
    long snapshots;          /* field snapshots written to series.h5 */
} rp_checkpoint_meta;

/* Write meta, the surface h (n values) and the solver state (m values,
 * may be 0) and the resolved job text to `path` (whole or not at all:
 * written beside it and renamed). */
rp_status rp_checkpoint_write(const char *path, const rp_checkpoint_meta *meta,
                              const char *job_yaml, const char *method, const double *h,
                              size_t n, const double *state, size_t m, rp_error *err);

/* Read a checkpoint written for a job whose resolved text is job_yaml and
 * method `method` (a mismatch is RP_ERR_INPUT naming what differs); h
 * gets n values and state m values (sizes must match). */
rp_status rp_checkpoint_read(const char *path, const char *job_yaml, const char *method,
                             rp_checkpoint_meta *meta, double *h, size_t n, double *state,
                             size_t m, rp_error *err);

#endif
