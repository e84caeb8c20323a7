/* graddiv.h - an exact solver for the screened grad-div systems of the
 * staggered grid,
 *
 *     (Lam + D^T C D) q = b,     lo <= q <= hi,                        (GD)
 *
 * Lam > 0 diagonal on the faces that carry flux (open or EDGE, mac.h), C > 0
 * diagonal on the ACTIVE cells, D the divergence of stencil.h restricted
 * to the ACTIVE cells (its rows) and the flux-carrying faces (its columns);
 * q = 0 on every other face.  It is the q step of the augmented
 * Lagrangian whenever no constraint couples q to h (sand's reduced, qvi and
 * obstacle formulations: Lam = A r3 times the slots of a face, C = A dt
 * (1 + 2 r1 dt), sand.c).  By Woodbury,
 *
 *     q = Lam^-1 (b - D^T z),   (C^-1 + D Lam^-1 D^T) z = D Lam^-1 b,
 *
 * and S = C^-1 + D Lam^-1 D^T is a five-point SPD matrix on the cells
 * (diagonal C_k^-1 + sum over k's faces of 1 / (delta^2 Lam_f), off-
 * diagonal -1 / (delta^2 Lam_f) between the two ACTIVE cells of a face).
 * S is factored once (banded Cholesky, the cells numbered along the
 * grid's shorter side, so the band is min(nx, ny)) and each solve is two
 * triangular sweeps: O(n min(nx, ny)) against dozens of relaxation sweeps.
 *
 * The bounds lo, hi are one-sided zeros on the faces into OUTLET cells and
 * out through EDGE faces (mac.h); the solver takes them by an active set:
 * a face whose unbounded q violates its bound is held at 0 (it leaves D's
 * columns: S is factored again), and one held whose multiplier has the
 * wrong sign is let go, until neither happens.
 */
#ifndef REPOSE_CORE_GRADDIV_H
#define REPOSE_CORE_GRADDIV_H

#include "repose/core/grid.h"
#include "repose/core/status.h"

typedef struct rp_graddiv rp_graddiv;

/* The largest band the factor may hold, in doubles (256 MiB): the band
 * grows as cells x min(nx, ny), 8.6 GB and ~1e12 flops a factorization on
 * a 1024 x 1024 grid. */
#define RP_GRADDIV_MAX_BAND ((size_t)32 << 20)

/* Whether domain d's factor holds at most max_band doubles (0 takes
 * RP_GRADDIV_MAX_BAND). */
int rp_graddiv_fits(const rp_domain *d, size_t max_band);

/* Work space for domain d (which must outlive it). */
rp_status rp_graddiv_create(rp_graddiv **s, const rp_domain *d, rp_error *err);

/* Take the operator: lam (faces; read on the faces that carry flux) and
 * c (cells; read on ACTIVE cells), both > 0.  Factors S. */
rp_status rp_graddiv_factor(rp_graddiv *s, const double *lam, const double *c, rp_error *err);

/* Solve (GD) for the operator last factored: b on the faces, lo and hi
 * the bounds (NULL: none); writes q.  *factorizations (may be NULL) gets
 * how many times S was factored again for the bounds. */
rp_status rp_graddiv_solve(rp_graddiv *s, const double *b, const double *lo, const double *hi,
                           double *q, int *factorizations, rp_error *err);

void rp_graddiv_free(rp_graddiv *s);

#endif
