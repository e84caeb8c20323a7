/* sand_internal.h - the state of the sand solver and the pieces of its
 * discrete augmented Lagrangian, for sand.c and its white-box unit test
 * (tests/unit/test_sand.c checks the Euler equations assembled here
 * against finite differences of rp_sand_lagrangian).  Not installed. */
#ifndef REPOSE_SAND_INTERNAL_H
#define REPOSE_SAND_INTERNAL_H

#include <stdint.h>

#include "repose/core/csr.h"
#include "repose/core/inner.h"
#include "repose/solve/sand.h"

/* Slots: every ACTIVE cell k owns the four face values of p and nu at
 * 4 k + s, s = W, E, S, N (0 where the face is closed). */
struct rp_sand {
    const rp_domain *d;
    rp_sand_params p;    /* defaults resolved; formulation never AUTO */
    int full;            /* h is a variable: FULL or OBSTACLE */
    int downhill;        /* (12), (13), zeta, mu1, mu2 present: FULL */
    size_t nc, nfx, nf;
    double area;         /* A = dx dy */
    double omega_area;   /* |Omega|: ACTIVE and OUTLET cells, m^2 */
    double slope_c;      /* S_c = max(gamma, RMS support slope) */
    size_t n_steep;      /* ACTIVE cells steeper than gamma */
    double max_slope;

    /* Carried from step to step (warm start). */
    double *q;           /* faces, m^2/s */
    double *pp;          /* slots, m^2/s: p of (14) */
    double *pprev;       /* slots: p of the previous outer iteration */
    double *nu;          /* slots: multiplier of (14) */
    double *zeta;        /* cells: slack of (12), >= 0 (full) */
    double *lam;         /* cells: multiplier of (11), m/s (full) */
    double *mu1;         /* cells: multiplier of (12), >= 0 (full) */
    double *mu2;         /* cells: multiplier of (13) (full) */
    double dt_prev;

    /* The step being solved. */
    double dt, r1, r2, r3;
    double *r2k;         /* cells: r2 scaled by the local slope (sand.c, section 3) */
    double depth_c, flux_c;
    double *f, *w;       /* cells: h_prev + w dt on ACTIVE, h0 on OUTLET; the rate */
    double *h;           /* cells: h on ACTIVE, h0 elsewhere */
    double *qbar;        /* faces: q^{n-1} (criterion) */

    /* Work space. */
    double *g;           /* faces: G h */
    double *div;         /* cells: D q */
    double *tq, *th;     /* copies for the inner loop test */
    rp_csr Aq, Ah;
    double *bq, *bh, *qlo, *qhi, *hlo;
    rp_lines qlines;
    size_t *ql_start, *ql_idx;
    uint8_t *ql_member;
    rp_inner *inner;
};

rp_status rp_sand_prepare(rp_sand *s, double dt_s, const double *h_prev, const double *w,
                          rp_error *err);

/* The discrete augmented Lagrangian (S18) at s->q, s->h, s->pp, s->zeta. */
double rp_sand_lagrangian(rp_sand *s);

/* L restricted to q is 1/2 q^T Aq q - bq^T q + const (open faces); to h
 * (full formulation) 1/2 h^T Ah h - bh^T h + const (ACTIVE cells). */
rp_status rp_sand_assemble_q(rp_sand *s, rp_error *err);
rp_status rp_sand_assemble_h(rp_sand *s, rp_error *err);

/* (p, zeta) = argmin L at the current q, h: (21) cell by cell. */
void rp_sand_update_pz(rp_sand *s);

#endif
