/* sand_internal.h - the state of the sand solver and the pieces of its
 * discrete augmented Lagrangian, for sand.c and its white-box unit test
 * (tests/unit/test_sand.c checks the Euler equations assembled here
 * against finite differences of rp_sand_lagrangian).  Not installed; the
 * loop that drives them is the skeleton's (al_internal.h). */
#ifndef REPOSE_SAND_INTERNAL_H
#define REPOSE_SAND_INTERNAL_H

#include <stdint.h>

#include "al_internal.h"
#include "repose/solve/sand.h"

/* Iterations over which the contraction rate of the criterion is
 * measured (sand.c, section 5). */
enum { RP_SAND_RATE_WINDOW = 10 };

/* Slots: every ACTIVE cell k owns the four face values of p and nu at
 * 4 k + s, s = W, E, S, N (0 where the face is closed).  The skeleton's
 * arrays (q, h, f, w, lam, g, div, the subproblems) are in al; the rest
 * are allocated from sand.c's table. */
struct rp_sand {
    rp_al al;            /* first: the shared skeleton */
    rp_sand_params p;    /* as given, formulation resolved (never AUTO) */
    int full;            /* h is a variable: FULL or OBSTACLE */
    int downhill;        /* (12), (13), zeta, mu1, mu2 present: FULL */
    int qvi;             /* the bare steep faces have their own bounds: QVI */
    double slope_c;      /* S_c = max(gamma, RMS support slope) */
    size_t n_steep;      /* ACTIVE cells steeper than gamma */
    double max_slope;

    /* Carried from step to step (warm start), after q and lam. */
    double *pp;          /* slots, m^2/s: p of (14) */
    double *nu;          /* slots: multiplier of (14) */
    double *zeta;        /* cells: slack of (12), >= 0 (full); of (S16'') (qvi) */
    double *mu1;         /* cells: multiplier of (12), >= 0 (full); of (S16'') (qvi) */
    double *mu2;         /* cells: multiplier of (13) (full); of (S16') (qvi) */

    /* qvi (sand.c, section 1): the bare steep faces and their bounds. */
    double *mf;          /* faces: M_f on a bare steep face, 0 elsewhere */
    double *mf_new;      /* faces: the bounds of the h being tested */
    uint8_t *bare;       /* cells: bit s when face s of the cell is bare steep */
    uint8_t *cap, *cap_new; /* cells: upper cells of bare steep faces, kept bare (S16') */
    size_t *cf;          /* slots: the index of face s of cell k, at 4 k + s */
    uint8_t *steep;      /* cells: the support is steeper than gamma (S_k, section 1) */
    uint8_t *cfo;        /* cells: bit s when face s carries flux (open or EDGE) */
    int rounds;          /* convex projections solved in this step */
    int started;         /* the step's first outer iteration has begun */
    double alpha;        /* over-relaxation of the split (sand.c, section 4) */
    struct rp_graddiv *gd; /* the exact q step without (12)-(13) (sand.c, section 4) */
    double *gd_lam, *gd_c; /* its operator: faces, cells */
    int mat_ok;          /* Aq is current (without (12)-(13) it depends on the
                            step, r3 and the capped cells only) */

    /* The step being solved. */
    double depth_s;      /* d_s: the step's depth scale over its region (sand.c, section 5) */
    double area_s;       /* |Omega_s|, m^2: the region the step's sand can reach */
    uint8_t *reach;      /* cells: work bits of that region's dilation */
    double r2, r3;       /* dimensional penalties (sand.c, section 3) */
    double *r2k;         /* cells: r2 scaled by the local slope (sand.c, section 3) */
    double *r3w;         /* cells: the split's penalty at the cell over r3: 1, or
                            OUT_WEIGHT where there is no sand (sand.c, section 3) */
    double *pprev;       /* slots: p of the previous outer iteration */
    double hist[RP_SAND_RATE_WINDOW + 1]; /* the criterion's last values */
    int hist_start;      /* the iteration they start after (qvi restarts them) */
};

/* The discrete augmented Lagrangian (S18) at q, h, p, zeta. */
double rp_sand_lagrangian(rp_sand *s);

/* L restricted to q is 1/2 q^T Aq q - bq^T q + const (open faces); to h
 * (full and obstacle formulations) 1/2 h^T Ah h - bh^T h + const (ACTIVE
 * cells). */
rp_status rp_sand_assemble_q(rp_sand *s, rp_error *err);
rp_status rp_sand_assemble_h(rp_sand *s, rp_error *err);

/* (p, zeta) = argmin L at the current q, h: (21) cell by cell. */
void rp_sand_update_pz(rp_sand *s);

/* The constraints' checks of section 5 (support, mass, repose, bare flux,
 * downhill) at the current q (and h, full) of the step last solved: the
 * RP_CHECK_* bits they fail, as rp_sand_step would report them. */
unsigned rp_sand_check(rp_sand *s);

#endif
