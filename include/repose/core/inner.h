/* inner.h - the one interface through which the augmented Lagrangian
 * (alg.c) calls its inner linear solves.
 *
 * Each partial minimization of the seed's Appendix is a quadratic
 * program
 *
 *     minimize  1/2 x^T A x - b^T x   subject to  lo <= x <= hi,       (QP)
 *
 * A symmetric positive definite and sparse (csr.h): the q step (A1) is a
 * screened grad-div problem on the faces, the h step (A2) a screened
 * elliptic problem on the cells with the obstacle h >= h0 (eq. 16).  The
 * outer loop assembles A and b and calls rp_inner_solve; it never knows
 * which method answers.  The problem carries its geometry (which grid,
 * cells or faces), so that a geometric multigrid solver can coarsen it,
 * and optional line blocks for line relaxation.  An implementation
 * embeds rp_inner as its first member and fills the two callbacks.
 *
 * Implementations: inner_sor.c (point and line over-relaxation, projected
 * onto the bounds, as the seed paper does).
 */
#ifndef REPOSE_INNER_H
#define REPOSE_INNER_H

#include <signal.h>
#include <stddef.h>
#include <stdint.h>

#include "repose/core/csr.h"
#include "repose/core/grid.h"
#include "repose/core/status.h"

enum { RP_INNER_CELLS = 0, RP_INNER_FACES = 1 }; /* unknown k is cell k / face k
                                                   (x-faces first, stencil.h) */

/* Line blocks: line l is the unknowns idx[start[l]] .. idx[start[l+1]-1],
 * in order; A must couple a member only to its neighbours in the line
 * (tridiagonal block; any other in-line coupling is treated explicitly).
 * Members of lines must be unbounded; every unknown in no line is
 * relaxed point by point. */
typedef struct {
    size_t n_lines;
    const size_t *start;    /* n_lines + 1 */
    const size_t *idx;
    const uint8_t *member;  /* one per unknown: 1 when it lies in a line */
} rp_lines;

typedef struct {
    const rp_csr *a;
    const double *b;
    const double *lo, *hi;  /* NULL: no bound on that side */
    const rp_lines *lines;  /* NULL: point relaxation only */
    const rp_grid *g;       /* geometry, for solvers that need it */
    int layout;             /* RP_INNER_CELLS or RP_INNER_FACES */
} rp_inner_problem;

typedef struct {
    int max_sweeps;  /* work limit */
    double atol;     /* stop when one sweep changes no unknown by more than atol */
    double omega;    /* relaxation factor, (0, 2); the paper takes [1.2, 1.6] */
    volatile sig_atomic_t *cancel; /* non-zero: stop within CANCEL_SWEEPS sweeps with
                                      RP_ERR_INTERRUPTED (SIGINT, SIGTERM, --timeout);
                                      may be NULL */
} rp_inner_control;

typedef struct {
    int sweeps;      /* sweeps (or cycles) done */
    double change;   /* largest change of an unknown in the last sweep */
} rp_inner_result;

typedef struct rp_inner rp_inner;
struct rp_inner {
    const char *name;
    /* x holds the initial guess (warm start) and receives the result.
     * Not reaching atol within max_sweeps is not an error (r says so). */
    rp_status (*solve)(rp_inner *s, const rp_inner_problem *p, const rp_inner_control *c,
                       double *x, rp_inner_result *r, rp_error *err);
    void (*destroy)(rp_inner *s);
};

static inline rp_status rp_inner_solve(rp_inner *s, const rp_inner_problem *p,
                                       const rp_inner_control *c, double *x,
                                       rp_inner_result *r, rp_error *err)
{
    return s->solve(s, p, c, x, r, err);
}

static inline void rp_inner_destroy(rp_inner *s)
{
    if (s)
        s->destroy(s);
}

/* Projected point / line SOR.  max_line: the longest line it will be
 * given (work space is allocated here, never during a solve). */
rp_status rp_inner_sor_create(rp_inner **s, size_t max_line, rp_error *err);

#endif
