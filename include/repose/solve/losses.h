/* losses.h - infiltration and evaporation: water taken from where it
 * stands, never from below the ground.
 *
 * The job's losses are laid like sources (sources.h: a shape, a rate in
 * m/s of depth, a constant or a hyetograph, on during [start, end)), and
 * rp_sources_rate gives their mean potential rate e_k over a step.  After
 * the step has moved the water, each ACTIVE cell loses
 *     l_k = min(e_k dt, h_k - h0_k)    (and nothing where h_k <= h0_k),
 * so h >= h0 holds and the loss is never more than the water there; the
 * volume taken, sum_k l_k dx dy, is what the mass balance counts as lost:
 *     volume_in = volume_stored + volume_out + volume_lost.
 * OUTLET and WALL cells hold no water and lose nothing.
 */
#ifndef REPOSE_SOLVE_LOSSES_H
#define REPOSE_SOLVE_LOSSES_H

#include "repose/core/grid.h"

/* Take min(e dt, h - h0) from each ACTIVE cell of h (e: nx*ny potential
 * rates, m/s; dt > 0, seconds).  Returns the volume taken, m^3. */
double rp_losses_apply(const rp_domain *d, const double *e_m_per_s, double dt_s, double *h);

#endif
