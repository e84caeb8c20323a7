/* sources.h - where and how fast material arrives (or, for losses, may
 * leave): the job's sources laid on the grid once, then the mean rate of
 * any time interval.
 *
 * Each source becomes a field of rates (m/s of depth per cell) at unit
 * intensity times its intensity I(t): a constant while the source is on,
 * or a hyetograph, points (t_i, v_i) joined
 *   step:    I(t) = v_i on [t_i, t_{i+1}), v_last from the last point on;
 *   linear:  I(t) = v_i + (v_{i+1} - v_i)(t - t_i)/(t_{i+1} - t_i), v_last
 *            from the last point on;
 * and I(t) = 0 before the first point and outside [start_s, end_s).  A
 * step [t0, t1] gets each field times (1/(t1 - t0)) * integral of I over
 * the step, integrated exactly piece by piece, so step volumes are exact
 * whatever the step.  WALL cells never receive anything. */
#ifndef REPOSE_SOURCES_H
#define REPOSE_SOURCES_H

#include "repose/core/georef.h"
#include "repose/core/grid.h"
#include "repose/core/status.h"

typedef enum {
    RP_SHAPE_UNIFORM = 0, RP_SHAPE_DISK, RP_SHAPE_RING, RP_SHAPE_RASTER
} rp_shape;

/* One source as the numerics see it: plain numbers, and for a raster
 * source its values already read onto the grid by the caller (the solve
 * layer never opens a file). */
typedef struct {
    rp_shape shape;
    int is_discharge;           /* 1: discharge_m3_per_s spread over the cells;
                                   0: rate_m_per_s of depth on each */
    double rate_m_per_s;
    double discharge_m3_per_s;
    double center_x, center_y;  /* disk, ring: map coordinates */
    double radius_m;            /* disk */
    double inner_m, outer_m;    /* ring */
    const double *field;        /* raster: m/s per cell in grid order (nx*ny);
                                   non-finite and negative values count as 0 */
    const char *field_name;     /* raster: its name, for messages */
    double start_s, end_s;      /* on during [start_s, end_s) */
    const double *series_t_s;   /* a hyetograph of the intensity (rate_m_per_s,
                                   or discharge_m3_per_s), n_series points,
                                   times strictly increasing; n_series 0:
                                   the constant */
    const double *series_v;
    size_t n_series;
    int linear;                 /* 1: linear between points; 0: steps */
    const char *where;          /* names the source in messages
                                   ("job.yaml:9:5: sources[0] (disk)") */
} rp_source_spec;

typedef struct {
    double *t_s, *v;   /* owned copies; n == 0: a constant intensity of 1 */
    size_t n;
    int linear;
} rp_series_fn;

typedef struct {
    size_t n;          /* number of sources */
    double **rate;     /* rate[s][k] in m/s at unit intensity (the constant's
                          value folded in when there is no hyetograph); NULL
                          for a uniform source, whose rate is uniform[s] on
                          every cell but WALLs (8 bytes a cell less) */
    double *uniform;
    const uint8_t *type; /* the domain's cell types (for uniform sources) */
    double *start_s, *end_s;
    rp_series_fn *series; /* series[s]: the intensity over time */
    size_t n_cells;
} rp_sources;

/* Lay n sources on the domain (ref gives the map coordinates of its
 * cells).  A source that covers no cell of the domain (a disk outside the
 * DEM, say) is an RP_ERR_INPUT whose message starts with its `where`. */
rp_status rp_sources_init(rp_sources *s, const rp_source_spec *spec, size_t n,
                          const rp_domain *d, const rp_georef *ref, rp_error *err);

/* Mean rate over [t0_s, t1_s] (m/s per cell) into w (nx*ny). */
void rp_sources_rate(const rp_sources *s, double t0_s, double t1_s, double *w);

/* The integral of source a's intensity over [a_s, b_s] (a_s <= b_s),
 * its on-interval applied: exact for both joins. */
double rp_sources_integral(const rp_sources *s, size_t a, double a_s, double b_s);

void rp_sources_free(rp_sources *s);

#endif
