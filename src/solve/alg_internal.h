/* alg_internal.h - the state of the alg solver and the pieces of its
 * discrete augmented Lagrangian, for alg.c and its white-box unit test
 * (tests/unit/test_alg.c checks the Euler equations assembled here
 * against finite differences of rp_alg_lagrangian).  Not installed, not
 * part of the library interface: the equations are stated in alg.c, the
 * loop that drives them in al_internal.h. */
#ifndef REPOSE_ALG_INTERNAL_H
#define REPOSE_ALG_INTERNAL_H

#include <stdint.h>

#include "al_internal.h"
#include "repose/solve/alg.h"

/* Face arrays have nf = nfx + nfy entries, x-faces first (stencil.h).
 * The skeleton's arrays (q, h, f, w, lam, g, div, the subproblems) are in
 * al; the rest are allocated from alg.c's table. */
struct rp_alg {
    rp_al al;            /* first: the shared skeleton */
    double rho2, rho4;   /* the job's dimensionless r2, r4 */
    double slope_c;      /* S_c: RMS slope of h0 over the open faces (alg.c, "Scaling") */
    double r2, r4;       /* dimensional penalties of the step (alg.c, "Scaling") */

    /* Carried from step to step (warm start), after q and lam. */
    double *zeta;        /* faces, slack of (D12), >= 0 */
    double *mu1;         /* faces, multiplier of (D12), >= 0 */
    double *mu2;         /* cells, multiplier of (D13) */

    double *hbar;        /* cells: h^{n-1}, for the criterion */
    uint8_t *out;        /* cells: outflow faces of (D13), bit s for face s = W, E, S, N */
    uint8_t *level;      /* faces: 1 on the LEVEL faces of (D13'), q = 0 there */
    double *cqx, *cqy;   /* cells: outflow flux O of (D13) */
    double *cgx, *cgy;   /* cells: outflow gradient Gamma of (D13) */
};

/* The discrete augmented Lagrangian L(q, h, zeta) of alg.c at q, h, zeta
 * with a's multipliers and anchor qbar. */
double rp_alg_lagrangian(rp_alg *a);

/* Assemble the q subproblem (A1) at the current h, zeta: L restricted to
 * q is 1/2 q^T Aq q - bq^T q + const, so grad_q L = Aq q - bq on open
 * faces.  Likewise the h subproblem (A2) at the current q, zeta. */
rp_status rp_alg_assemble_q(rp_alg *a, rp_error *err);
rp_status rp_alg_assemble_h(rp_alg *a, rp_error *err);

/* zeta = argmin_{zeta >= 0} L at the current q, h (closed form). */
void rp_alg_update_zeta(rp_alg *a);

#endif
