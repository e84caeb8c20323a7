/* direct.h - the exact minimizer of one water step (gamma = 0): new water
 * runs downhill, fills the lakes to flat levels and spills over their sills
 * into the next basin or out of the domain (docs/MATH.md sections 1-2).  Why
 * this is the minimizer of (10)-(17) at gamma = 0 is argued at the top of
 * direct.c. */
#ifndef REPOSE_DIRECT_H
#define REPOSE_DIRECT_H

#include "repose/core/grid.h"
#include "repose/core/status.h"

typedef struct rp_direct rp_direct;

/* Work space for domain d (which must outlive it). */
rp_status rp_direct_create(rp_direct **w, const rp_domain *d, rp_error *err);
void rp_direct_free(rp_direct *w);

/* One step.  h (nx*ny, grid order) is the surface at the start of the
 * step and is replaced by the surface at its end; input_m3[k] is the
 * volume landing on cell k during the step (m^3; on OUTLET cells it
 * leaves at once).  *out_m3 gets the volume that left the domain.
 * Invariants on return: h >= h0; h = h0 on OUTLET cells; every lake (a
 * 4-connected region where h > h0) is flat; sum (h - h_start) dx dy =
 * sum input - *out_m3 to round-off. */
rp_status rp_direct_step(rp_direct *w, double *h, const double *input_m3,
                         double *out_m3, rp_error *err);

/* The flux of the last step (m^2/s on faces, grid.h layout), from what
 * the step moved, so that dt div q = f - h cell by cell (mass
 * conservation, eq. 8, with f = h_prev + input/area): on slopes
 * q = -m grad h face by face with m >= 0 accumulated from upstream to
 * downstream (it never runs uphill, eqs. 12-13); over a sill the spilled
 * volume; inside each lake filled in the step the swirl-free flux of least
 * norm that carries its inflow to its rise and its outlet. */
rp_status rp_direct_flux(rp_direct *w, double dt_s, double *qx, double *qy, rp_error *err);

#endif
