/* alg.h - the seed paper's augmented Lagrangian method (eqs. 10-21 and
 * the Appendix) in its water limit (gamma = 0, section V): variables q,
 * h, zeta; multipliers lambda, mu1, mu2; penalties r1, r2 and the r4
 * anti-swirl term; no p, no nu, no constraint (14).
 *
 * Interface only; the derivation, discretization and scaling are stated
 * at the top of alg.c.
 */
#ifndef REPOSE_ALG_H
#define REPOSE_ALG_H

#include <signal.h>
#include <stddef.h>

#include "repose/core/grid.h"
#include "repose/core/status.h"
#include "repose/solve/step.h"

typedef struct {
    double r1, r2, r3, r4; /* dimensionless, as in the job (see alg.c for scaling) */
    double theta;          /* multiplier step factor, paper [0.8, 1.2] */
    double omega;          /* over-relaxation of the inner solves, [1.2, 1.6] */
    double tolerance;      /* threshold of the section V criterion */
    int max_iterations;    /* outer iterations per step */
    double flat_threshold_m; /* >= 0, m: a face is flat when h changes across it
                                by no more than this, and a cell is under
                                standing water (Omega_1 of the criterion) when
                                h - h0 exceeds it; the caller passes it
                                (RP_FLAT_THRESHOLD_DEFAULT_M, step.h) */
    volatile sig_atomic_t *cancel; /* non-zero: abandon the step in progress
                                      (RP_ERR_INTERRUPTED, the warm start as it
                                      was before the step); may be NULL */
} rp_alg_params;

typedef struct rp_alg rp_alg;

/* The domain must outlive the solver.  A parameter out of range is
 * RP_ERR_INPUT with a message naming it (the job layer checks the job's
 * keys before; this guards other callers). */
rp_status rp_alg_create(rp_alg **a, const rp_domain *d, const rp_alg_params *p,
                        rp_error *err);

/* One time step of length dt_s: from h_prev (nx*ny, grid order) under the
 * input rate w_m_per_s (nx*ny, m/s, averaged over the step) to h (nx*ny)
 * and the face fluxes qx (rp_nfx), qy (rp_nfy) in m^2/s.  Multipliers are
 * carried over from the previous step (warm start).  Returns RP_OK even
 * when the step did not converge: rep says so, and the caller decides.
 * Returns RP_ERR_NUMERIC (with rep->nonfinite set) when NaN/Inf appears;
 * h is then left as h_prev, qx = qy = 0, and the warm start is dropped.
 * RP_ERR_INPUT: h_prev or w not finite, or w < 0, on a non-WALL cell.
 *
 * rep->converged = 1 iff, at one outer iteration, all of
 *   criterion (section V, dimensionless, alg.c section 5) <= tolerance,
 *   mass_residual_m = max over ACTIVE cells |h - h_prev - (w - div q) dt|
 *                     <= 1e-4 d_c, d_c = max(mean input depth of the step, 1e-6 m),
 *   uphill_residual = max over ACTIVE cells of the MAC quadrature of
 *                     max(0, q.grad h)/(|q||grad h|) over faces that are not
 *                     flat (height step > lake threshold) and carry more than
 *                     1e-3 d_c dx/dt: <= 1e-2,
 *   repose residual (not in rep) = largest height step across a face between
 *                     two lake cells (|grad h| = gamma = 0 on water, section III)
 *                     <= 1e-2 d_c;
 * else the step stops at max_iterations with converged = 0.
 * rep->volume_out_m3: flux from ACTIVE into OUTLET cells times face length
 * times dt, plus the input that falls on OUTLET cells. */
rp_status rp_alg_step(rp_alg *a, double dt_s, const double *h_prev,
                      const double *w_m_per_s, double *h, double *qx,
                      double *qy, rp_step_report *rep, rp_error *err);

void rp_alg_free(rp_alg *a);

/* The warm start carried between steps (q, zeta, multipliers, the last dt)
 * as a flat array of rp_alg_state_size(a) doubles, for checkpoints: get
 * copies it out; set restores it (RP_ERR_INPUT when a value is not
 * finite, or dt <= 0, or a slack/mu1 is negative). */
size_t rp_alg_state_size(const rp_alg *a);
void rp_alg_state_get(const rp_alg *a, double *state);
rp_status rp_alg_state_set(rp_alg *a, const double *state, rp_error *err);

#endif
