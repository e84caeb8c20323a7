/* sources.h - where and how fast material arrives: the job's sources laid
 * on the grid once, then the input of any time interval.
 *
 * Each source becomes a field of rates (m/s of depth per cell) at full
 * strength; a step [t0, t1] gets each field times the fraction of the
 * interval during which the source is on, so volumes are exact whatever
 * the step.  WALL cells never receive anything. */
#ifndef REPOSE_SOURCES_H
#define REPOSE_SOURCES_H

#include "repose/core/grid.h"
#include "repose/job/job.h"
#include "repose/io/raster.h"
#include "repose/core/status.h"

typedef struct {
    size_t n;          /* number of sources */
    double **rate;     /* rate[s][k] in m/s */
    double *start_s, *end_s;
    size_t n_cells;
} rp_sources;

/* Lay the job's sources on the domain.  A source that covers no cell of
 * the domain (a disk outside the DEM, say) is an RP_ERR_INPUT naming the
 * source and where the job defines it. */
rp_status rp_sources_init(rp_sources *s, const rp_job *job, const rp_domain *d,
                          const rp_georef *ref, rp_error *err);

/* Mean rate over [t0_s, t1_s] (m/s per cell) into w (nx*ny). */
void rp_sources_rate(const rp_sources *s, double t0_s, double t1_s, double *w);

void rp_sources_free(rp_sources *s);

#endif
