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
    char job_abs[4096];      /* the job file's absolute path (REPOSE_JOB, job_file) */
    double t_start;          /* monotonic seconds when the run began */
    long long started_unix;  /* wall clock when the run began (UTC seconds) */
    double wall_before;      /* wall seconds of the run before a resume */
    /* inputs */
    rp_georef ref;
    rp_domain dom;
    rp_sources src;
    rp_sources loss;         /* losses: potential rates, laid like sources */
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
    char ckpt_shown[4400];   /* the checkpoint as messages name it */
    int keep_stage;          /* a resumable stop keeps the staging folder */
    int skipped;             /* the outputs were complete already: nothing to do */
    char *cmp_json;          /* output.compare_with's report, for summary.json */
    char job_sha256[RP_SHA256_HEX]; /* of yaml */
    char dem_sha256[RP_SHA256_HEX]; /* of the DEM as read */
    /* the time loop */
    rp_checkpoint_meta cm;
    long nsteps;
    double t, stored, mass_err;
    lake_stats ls;
    int snapshot;            /* the step just done writes a snapshot */
    int mid_step;            /* stopped inside a step: r->state is the one before it */
    double ckpt_wall;        /* monotonic seconds of the last checkpoint (or start) */
    /* work arrays */
    double *h, *w;
    double *h_prev;          /* NULL for a method that steps in place (desc.in_place) */
    double *e;               /* potential loss rate; NULL without losses */
    double *qx, *qy;         /* the faces' flux; NULL without it (output.flux: false) */
    float *f1, *f2, *f3;     /* f1 only while outputs are written; f2, f3 only with
                                the flux, in w's storage (direct also lends w as its
                                water in motion: rp_step_params.w_scratch) */
    int32_t *labels;         /* of the last step, from its end to the next step */
    int flux_fresh;          /* qx, qy hold the last step's flux */
    double ql_top;           /* the quicklooks' colour ramp top so far, m */
    char **notes;            /* every note: and warning: line of the log */
    size_t n_notes;
} run_state;

/* run_outputs.c */
/* Does series.h5 carry flux_x, flux_y?  (1 until output.flux lands.) */
int run_series_flux(const run_state *r);
/* The fill value of series.h5 and the nodata of the float rasters: the
 * DEM's nodata value when it has one, else NaN (-9999 for formats that
 * cannot hold NaN, ESRI ASCII). */
float run_series_fill(const run_state *r);
float run_raster_nodata(const run_state *r);
rp_status run_flux(run_state *r, rp_error *err);
rp_status run_write_rasters(run_state *r, rp_error *err);
rp_status run_write_quicklook(run_state *r, long index, rp_error *err);
rp_status run_write_story(run_state *r, rp_error *err);
void run_cell_flux(const rp_grid *g, const double *qx, const double *qy, float *cx, float *cy,
                   float *mag);

double run_now_s(void);

/* run_guard.c */
rp_status run_check_memory(run_state *r, rp_error *err);
rp_status run_check_format(run_state *r, int trial, rp_error *err);
void run_dem_digest(run_state *r);
rp_status run_already_done(run_state *r, rp_error *err);
void run_timer(const run_opts *o, int on);
void run_stop_reason(const run_opts *o, char *buf, size_t size);
rp_status run_checkpoint(run_state *r, int go_on, rp_error *err);
rp_status run_series_as_checkpointed(run_state *r, rp_error *err);
rp_status run_drop_checkpoint(run_state *r, rp_error *err);
void run_warn_series_disk(run_state *r);

#endif
