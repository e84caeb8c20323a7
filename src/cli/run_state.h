/* run_state.h - what the phases of one run share (private to src/cli/).
 *
 * run_tile.c is the recipe and owns this struct; run_outputs.c writes the
 * rasters and quicklooks from it.  Invariants once make_stepper() has
 * succeeded: dom, src and ref describe the DEM; method/self is the step
 * method in use; the work arrays hold nx*ny cells (qx, qy the faces). */
#ifndef REPOSE_CLI_RUN_STATE_H
#define REPOSE_CLI_RUN_STATE_H

#include <stddef.h>
#include <stdint.h>

#include "repose/core/georef.h"
#include "repose/core/grid.h"
#include "repose/io/checkpoint.h"
#include "repose/io/compare_io.h"
#include "repose/io/outdir.h"
#include "repose/io/series.h"
#include "repose/job/job.h"
#include "repose/solve/sources.h"
#include "repose/solve/step.h"
#include "run_tile.h"

typedef struct {
    int count;
    double area, volume;
} lake_stats;

typedef struct {
    const rp_job *job;
    const run_opts *o;
    const char *dem;
    double t_start;          /* monotonic seconds when the run began */
    double wall_before;      /* wall seconds of the run before a resume */
    /* inputs */
    rp_georef ref;
    rp_domain dom;
    rp_sources src;
    double *dem_v;
    uint8_t *valid;
    rp_compare_input cmp_ref; /* output.compare_with */
    int have_cmp;
    /* the method */
    const rp_step_method *method;
    void *self;
    rp_step_description desc;
    char reason[512];        /* why this method */
    double *state;           /* its warm start, for checkpoints */
    size_t n_state;
    /* outputs */
    rp_outdir out;
    rp_series *series;
    char *yaml;              /* the resolved job, the outputs' provenance */
    char series_path[4400], ckpt_path[4400];
    int keep_stage;          /* a resumable stop keeps the staging folder */
    /* the time loop */
    rp_checkpoint_meta cm;
    long nsteps;
    double t, stored, mass_err;
    lake_stats ls;
    int snapshot;            /* the step just done writes a snapshot */
    /* work arrays */
    double *h, *h_prev, *w, *qx, *qy, *depth;
    float *f1, *f2, *f3;
    int32_t *labels;
    int flux_fresh;          /* qx, qy hold the last step's flux */
} run_state;

/* run_outputs.c */
rp_status run_flux(run_state *r, rp_error *err);
rp_status run_write_rasters(run_state *r, rp_error *err);
rp_status run_write_quicklook(run_state *r, long index, rp_error *err);
void run_cell_flux(const rp_grid *g, const double *qx, const double *qy, float *cx, float *cy,
                   float *mag);

double run_now_s(void);

#endif
