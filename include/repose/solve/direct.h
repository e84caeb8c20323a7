/* direct.h - the exact minimizer of one water step (gamma = 0): new water
 * runs downhill, fills the lakes to flat levels and spills over their sills
 * into the next basin or out of the domain (docs/MATH.md sections 1-2).  Why
 * this is the minimizer of (10)-(17) at gamma = 0 is argued at the top of
 * direct.c.
 *
 * Stencils.  connectivity 4 (the paper's five-point stencil): water moves
 * between face neighbours only.  connectivity 8 (the D8 convention of
 * richdem, Fill-Spill-Merge, TauDEM): also between corner neighbours,
 * unless both cells beside the corner are WALL; lakes are then 8-connected
 * regions.  The flux output stays on the faces of grid.h: a corner
 * transfer of volume V from (i, j) to (i + di, j + dj) is split onto its
 * two L-shaped paths through the cells beside the corner, V/2 each (all of
 * it on one path when the other cell is a WALL), so that dt div q = f - h
 * still holds cell by cell on the five-point divergence; a leg of such a
 * path may run uphill into a higher cell beside the corner (and straight
 * back out of it): "never uphill" holds for the 8-neighbour transfers
 * themselves.
 */
#ifndef REPOSE_DIRECT_H
#define REPOSE_DIRECT_H

#include <signal.h>
#include <stddef.h>

#include "repose/core/grid.h"
#include "repose/core/status.h"

typedef struct rp_direct rp_direct;

typedef enum {
    RP_ROUTE_PROPORTIONAL = 0, /* to every lower neighbour, in proportion to
                                  slope (drop / centre distance) times face
                                  width: q = -m grad h face by face */
    RP_ROUTE_STEEPEST = 1      /* all to the steepest lower neighbour (the
                                  first in E, W, N, S, NE, NW, SE, SW order
                                  among equals), as D4/D8 tools route */
} rp_direct_routing;

typedef struct {
    int connectivity;              /* 4 (default) or 8 */
    rp_direct_routing routing;     /* default proportional */
    int flux;                      /* 1 (default): steps record what they move, for
                                      rp_direct_flux; 0: they do not (rp_direct_flux
                                      then fails), saving 24 bytes per cell and time */
    volatile sig_atomic_t *cancel; /* non-NULL: read in every long loop; non-zero
                                      stops the step or flux with RP_ERR_INTERRUPTED */
    double *face_x, *face_y;       /* with the flux: the caller's flux arrays (rp_nfx,
                                      rp_nfy doubles), which then hold what each step
                                      moved (by cell, not the face layout) until
                                      rp_direct_flux is given these same arrays and
                                      lays the flux out on them in place; saves direct
                                      16 bytes a cell.  NULL: direct's own */
    double *excess;                /* the caller's array of nx*ny doubles for the water
                                      waiting to move on each cell, which may be the
                                      input array of rp_direct_step_scaled itself (a step
                                      reads input[k] before it writes excess[k], and no
                                      more after): each step and each rp_direct_flux
                                      overwrite it, and nothing in it is kept between
                                      calls; saves direct 8 bytes a cell.  NULL: direct's
                                      own */
} rp_direct_opts;

/* 4, proportional, flux on, no cancel flag, direct's own face and excess arrays. */
void rp_direct_opts_default(rp_direct_opts *o);

/* Work space for domain d (which must outlive it); o NULL = the defaults.
 * Fails with RP_ERR_INPUT for a grid of 2^32 - 1 cells or more, or an
 * option out of range.  Sorts the ACTIVE cells by height once (the order
 * in which every later step routes dry land). */
rp_status rp_direct_create(rp_direct **w, const rp_domain *d, const rp_direct_opts *o,
                           rp_error *err);
void rp_direct_free(rp_direct *w);

/* One step.  h (nx*ny, grid order) is the surface at the start of the
 * step and is replaced by the surface at its end; input_m3[k] is the
 * volume landing on cell k during the step (m^3; on OUTLET cells it
 * leaves at once).  *out_m3 gets the volume that left the domain.
 * Invariants on return: h >= h0; h = h0 on OUTLET cells; every lake (a
 * connected region, under the stencil, where h > h0) is flat; sum (h -
 * h_start) dx dy = sum input - *out_m3 to round-off.  RP_ERR_INTERRUPTED
 * when the cancel flag was set: h is then as it was (the step writes it
 * only once complete), so a caller needs no copy to go back. */
rp_status rp_direct_step(rp_direct *w, double *h, const double *input_m3,
                         double *out_m3, rp_error *err);

/* The same with the volume on cell k given as input[k] * scale (a rate
 * times dt dx dy), so that a caller needs no array of volumes. */
rp_status rp_direct_step_scaled(rp_direct *w, double *h, const double *input, double scale,
                                double *out_m3, rp_error *err);

/* Whether the steps from now on record what they move (on by default when
 * made with the flux): a caller that knows no flux will be asked after a
 * step turns it off for that step, which then costs a third less (no face
 * volumes kept); its depths are the same bit for bit.  rp_direct_flux after
 * a step that did not record fails (RP_ERR_INTERNAL).  No effect without
 * the flux. */
void rp_direct_record_next(rp_direct *w, int on);

/* How the lake flux of the last rp_direct_flux was solved. */
typedef struct {
    size_t regions;        /* flooded regions (one level, connected) of 2 cells or more */
    size_t cells;          /* their cells */
    size_t largest;        /* cells of the largest */
    long iterations;       /* PCG iterations, summed over the regions */
    int iterations_max;    /* of the hardest region */
    double residual_max;   /* worst relative residual ||b - L phi|| / ||b|| */
    double error_max;      /* worst estimated relative flux error (region_mg.h) */
    size_t regions_short;  /* regions whose solve reached the iteration cap above
                              RP_DIRECT_FLUX_TOL: their flux still carries the
                              inflow exactly, but is the least-norm (swirl-free)
                              one only to error_max, not to the tolerance */
    int complete;          /* regions_short == 0 */
    int interrupted;       /* the cancel flag cut the lake solves short */
} rp_direct_flux_report;

/* The lake-flux tolerance: float32's unit round-off 2^-24, below which the
 * flux outputs (float32) cannot show a difference, on the relative error of
 * the lake's flows in the norm they minimize; and the iteration cap (10 to
 * 30 are needed on lakes of 10^5 to 1.4 x 10^6 cells, test_region_mg.c). */
#define RP_DIRECT_FLUX_TOL 5.9604644775390625e-8
#define RP_DIRECT_FLUX_MAX_ITERATIONS 200

/* The flux of the last step (m^2/s on faces, grid.h layout), from what
 * the step moved, so that dt div q = f - h cell by cell (mass
 * conservation, eq. 8, with f = h_prev + input/area): on slopes
 * q = -m grad h face by face with m >= 0 accumulated from upstream to
 * downstream (it never runs uphill, eqs. 12-13); over a sill the spilled
 * volume; inside each lake (cells flooded in the step, connected under
 * the stencil, at one level) the swirl-free flux of least norm that
 * carries its inflow to its rise and its outlet (region_mg.h), to
 * RP_DIRECT_FLUX_TOL.  Call it after rp_direct_step, before h changes.
 * rep (may be NULL) says how the lake solves went; a solve that stopped at
 * the cap is reported there (rep->complete = 0), with RP_OK.  A set cancel
 * flag does not fail it: the lake solves stop at once (the rest of each
 * lake's balance carried exactly on its spanning tree, so dt div q = f - h
 * still holds cell by cell, but the flux is not the least-norm one), with
 * rep->interrupted and rep->complete = 0, so that a snapshot whose step is
 * complete is written in time (a lake solve on N57E011's sea takes seconds)
 * and the stop then checkpoints that step; failing here left a run with
 * neither the snapshot nor a checkpoint (test_batch, SIGTERM during a
 * tile's first snapshot).  The flux can only be computed right after its
 * step, from what the step moved.  The largest lake's potential (of 4096
 * cells or more) is kept until the next call, whose solve of a lake that
 * shares more than half its cells starts from it (rp_rmg_solve_from; the
 * tolerance met is the same): 8 bytes a cell of that lake between calls. */
rp_status rp_direct_flux(rp_direct *w, double dt_s, double *qx, double *qy,
                         rp_direct_flux_report *rep, rp_error *err);

#endif
