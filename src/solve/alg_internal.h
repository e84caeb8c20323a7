/* alg_internal.h - the state of the alg solver and the pieces of its
 * discrete augmented Lagrangian, for alg.c and its white-box unit test
 * (tests/unit/test_alg.c checks the Euler equations assembled here
 * against finite differences of rp_alg_lagrangian).  Not installed, not
 * part of the library interface: the equations are stated in alg.c. */
#ifndef REPOSE_ALG_INTERNAL_H
#define REPOSE_ALG_INTERNAL_H

#include <stdint.h>

#include "repose/solve/alg.h"
#include "repose/core/csr.h"
#include "repose/core/inner.h"

/* Face arrays have nf = nfx + nfy entries, x-faces first (stencil.h). */
struct rp_alg {
    const rp_domain *d;
    rp_alg_params p;     /* defaults resolved */
    size_t nc, nfx, nf;
    double area;         /* A = dx dy, the weight of every cell and face */
    double omega_area;   /* |Omega|: area of the ACTIVE and OUTLET cells, m^2 */
    double slope_c;      /* S_c: RMS slope of h0 over the open faces (alg.c, "Scaling") */

    /* Carried from step to step (warm start). */
    double *q;           /* faces, m^2/s; 0 on closed faces */
    double *zeta;        /* faces, slack of (D12), >= 0 */
    double *mu1;         /* faces, multiplier of (D12), >= 0 */
    double *lam;         /* cells, multiplier of (D11), m/s */
    double *mu2;         /* cells, multiplier of (D13) */
    double dt_prev;      /* 0 before the first step */

    /* The step being solved. */
    double dt;           /* s */
    double r1, r2, r4;   /* dimensional penalties (alg.c, "Scaling") */
    double depth_c;      /* characteristic depth of the step, m */
    double flux_c;       /* characteristic flux, m^2/s */
    double *f;           /* cells: h_prev + w dt (eq. 8); h0 on OUTLET cells */
    double *w;           /* cells: the input rate of the step, 0 on WALL cells */
    double *h;           /* cells: h on ACTIVE, h0 elsewhere (the h-hat of alg.c) */
    double *qbar;        /* faces: q^{n-1}, the anchor of the r4 term */
    double *hbar;        /* cells: h^{n-1}, for the criterion */

    /* Work space. */
    double *g;           /* faces: G h-hat */
    double *div;         /* cells: D q */
    uint8_t *out;        /* cells: outflow faces of (D13), bit s for face s = W, E, S, N */
    double *cqx, *cqy;   /* cells: outflow flux O of (D13) */
    double *cgx, *cgy;   /* cells: outflow gradient Gamma of (D13) */
    double *tq;          /* faces */
    double *th;          /* cells */

    /* The two subproblems of the inner loop, (A1) and (A2). */
    rp_csr Aq, Ah;
    double *bq, *bh;
    double *qlo, *qhi;   /* bounds of q: flux only INTO outlets */
    double *hlo;         /* h >= h0 (eq. 16) */
    rp_lines qlines;
    size_t *ql_start, *ql_idx;
    uint8_t *ql_member;
    rp_inner *inner;
};

/* Set the step data: dt, f, w and the scaled penalties; rescale the
 * mass multiplier when dt changed. */
rp_status rp_alg_prepare(rp_alg *a, double dt_s, const double *h_prev, const double *w_m_per_s,
                         rp_error *err);

/* The discrete augmented Lagrangian L(q, h, zeta) of alg.c at a->q,
 * a->h, a->zeta with a's multipliers and anchor qbar. */
double rp_alg_lagrangian(rp_alg *a);

/* Assemble the q subproblem (A1) at the current h, zeta: L restricted to
 * q is 1/2 q^T Aq q - bq^T q + const, so grad_q L = Aq q - bq on open
 * faces.  Likewise the h subproblem (A2) at the current q, zeta. */
rp_status rp_alg_assemble_q(rp_alg *a, rp_error *err);
rp_status rp_alg_assemble_h(rp_alg *a, rp_error *err);

/* zeta = argmin_{zeta >= 0} L at the current q, h (closed form). */
void rp_alg_update_zeta(rp_alg *a);

#endif
