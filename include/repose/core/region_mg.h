/* region_mg.h - the Neumann graph Laplacian of a connected set of grid
 * cells (a lake), solved in work proportional to its cells.
 *
 * The problem.  R is a set of m cells of an nx x ny grid, connected under
 * its stencil: edges join cells of R that are face neighbours (weight wx
 * across an x-face, wy across a y-face) and, with connectivity 8, corner
 * neighbours (weight wd) whose corner is not shut by two WALL cells.  For
 * a source b on R with sum b = 0 find phi with
 *     (L phi)_a = sum over edges ab of w_ab (phi_a - phi_b) = b_a,      (1)
 * a Poisson problem with no flux across the edge of R (Neumann).  The
 * edge flows F_ab = w_ab (phi_a - phi_b) are then the flow of least norm
 * sum F^2 / w that carries b (its optimality conditions are (1)), and a
 * gradient, so without swirl: the lake flux of direct.c.
 *
 * The method.  Conjugate gradients preconditioned by one V-cycle of
 * aggregation multigrid: level l + 1 joins the cells of level l that share
 * (i >> 1, j >> 1) (2 x 2 blocks of the grid) and are connected inside
 * the block (a block cut by land gives one coarse cell per part), its
 * operator is the
 * Galerkin product P^T L P with P piecewise constant (again a graph
 * Laplacian, whose edge weights are the sums of the fine edges between two
 * blocks), levels go on until one block is left; smoothing is one forward
 * Gauss-Seidel sweep before the coarse correction and one backward sweep
 * after it, so that the preconditioner is symmetric.  Each level has at
 * most a quarter of the cells of the one below plus its border, so a cycle
 * costs O(m); the iterations to a fixed tolerance grow only slowly with m
 * (measured in test_region_mg.c).  The stopping test is on the error of
 * the flows in the norm they minimize, sum (F - F*)^2 / w, estimated from
 * the CG coefficients: ||phi - phi*||_L <= tol ||phi*||_L (or a residual
 * ||b - L phi||_2 <= tol ||b||_2); a solve that meets the iteration cap
 * or is cancelled says so in the report, never silently.
 *
 * Exact divergence whatever the tolerance: rp_rmg_tree_flow carries any
 * residual r (sum r = 0) on a spanning tree of R exactly, so that adding
 * its flows to those of phi gives div F = b to round-off; only the absence
 * of swirl is then approximate, to the solve's tolerance.
 */
#ifndef REPOSE_REGION_MG_H
#define REPOSE_REGION_MG_H

#include <signal.h>
#include <stddef.h>
#include <stdint.h>

#include "repose/core/status.h"

typedef struct {
    int nx, ny;             /* the grid, cells in grid.h order (k = j nx + i) */
    int connectivity;       /* 4 or 8 */
    double wx, wy, wd;      /* edge weights (> 0; wd unused for 4) */
    const uint8_t *type;    /* cell types (grid.h); a corner edge is present
                               unless both cells beside it are WALL; may be
                               NULL (no WALL) */
} rp_rmg_graph;

typedef struct {
    int iterations;         /* PCG iterations */
    int levels;             /* multigrid levels, the region's own included */
    double residual;        /* ||b - L phi||_2 / ||b||_2 at the end (b with its mean removed) */
    double energy_error;    /* the estimate of ||phi - phi*||_L / ||phi*||_L at the end */
    int converged;          /* energy_error <= tol (or residual <= tol) */
} rp_rmg_report;

/* The region's edges from cell k to its neighbours, in the order used by
 * every function here: E, W, N, S, then NE, NW, SE, SW (8 only).  DI, DJ
 * are the offsets; rp_rmg_edge_weight the weight of direction s. */
extern const int RP_RMG_DI[8], RP_RMG_DJ[8];
extern const int RP_RMG_OPP[8]; /* the opposite direction */

/* Is grid cell (i + di, j + dj) a neighbour of (i, j) under g's stencil
 * (inside the grid and, for a corner, not shut by two WALLs)?  It says
 * nothing of membership in a region. */
int rp_rmg_edge_open(const rp_rmg_graph *g, int i, int j, int s);
double rp_rmg_edge_weight(const rp_rmg_graph *g, int s);

/* Solve (1).  cells[0..m): the region's grid indices, ascending; pos[k]:
 * the position of grid cell k in cells, or -1 when k is not in R (the
 * caller's map, read only).  b[0..m): the source (its mean is removed
 * first; on return b holds the residual b - L phi, for rp_rmg_tree_flow).
 * phi[0..m) gets the potential (mean zero).  tol > 0 relative; at most
 * max_iterations PCG iterations.  *cancel (may be NULL) is read before
 * every iteration: when it is non-zero the solve stops with
 * RP_ERR_INTERRUPTED (phi then holds the last iterate).  Working memory:
 * about 3 m doubles, 9 bytes per cell and the coarse levels (about m/3
 * cells of about 90 bytes),
 * allocated and freed here.  Returns RP_OK also when the cap stopped it
 * (rep->converged = 0). */
rp_status rp_rmg_solve(const rp_rmg_graph *g, const uint32_t *cells, size_t m,
                       const int32_t *pos, double *b, double *phi, double tol,
                       int max_iterations, volatile sig_atomic_t *cancel,
                       rp_rmg_report *rep, rp_error *err);

/* rp_rmg_solve from a guess: when warm, phi[0..m) holds on entry a
 * potential to start from (e.g. the same region's at the last snapshot);
 * it is scaled first by the factor that brings it closest to the solution
 * in the norm of (1), and the stopping test is the same as from zero
 * (the error relative to ||phi*||_L), so a guess changes the iterations,
 * not the tolerance met.  A guess that is not finite is ignored.  warm = 0
 * is rp_rmg_solve. */
rp_status rp_rmg_solve_from(const rp_rmg_graph *g, const uint32_t *cells, size_t m,
                            const int32_t *pos, double *b, double *phi, int warm, double tol,
                            int max_iterations, volatile sig_atomic_t *cancel,
                            rp_rmg_report *rep, rp_error *err);

/* Flows on a spanning tree of R (breadth first from cells[0]) that carry r
 * exactly: on return r[a] is the flow from cell a to its parent and
 * parent_dir[a] the direction (RP_RMG_DI/DJ index) of that parent, 255
 * for the root.  sum r must be zero: its round-off is taken off every cell
 * evenly first (a compensated sum), so none of it piles up at the root. */
rp_status rp_rmg_tree_flow(const rp_rmg_graph *g, const uint32_t *cells, size_t m,
                           const int32_t *pos, double *r, uint8_t *parent_dir,
                           rp_error *err);

#endif
