/* sand.h - the seed paper's augmented Lagrangian method for granular
 * material (gamma = tan(repose angle) > 0), eqs. (10)-(21) and the
 * Appendix: variables q, p, h, zeta with multipliers lambda, mu1, mu2, nu,
 * the friction split p = q (14), and the reduced formulation (q and p
 * alone, h from eq. 8) of section IV when |grad h0| <= gamma everywhere.
 *
 * Interface only; the discrete problem, its Euler equations, the closed
 * form of the one-point problem (21), the scaling and the stopping rules
 * are stated at the top of sand.c.
 */
#ifndef REPOSE_SAND_H
#define REPOSE_SAND_H

#include <signal.h>
#include <stddef.h>

#include "repose/core/grid.h"
#include "repose/core/status.h"
#include "repose/solve/step.h"

typedef enum {
    RP_SAND_AUTO = 0, /* reduced when the support allows it, else full */
    RP_SAND_REDUCED,  /* q, p, nu: section IV's "solve for q alone" */
    RP_SAND_FULL,     /* q, p, h, zeta, lambda, mu1, mu2, nu: (10)-(21) */
    RP_SAND_OBSTACLE, /* q, p, h, lambda, nu: (10), (11), (14), (16) without the
                         downhill constraints (12)-(13): convex (sand.c section 1) */
    RP_SAND_QVI       /* Prigozhin's quasi-variational inequality: the reduced
                         problem with the bare steep faces' own bounds, a fixed
                         point of convex projections (sand.c section 1) */
} rp_sand_formulation;

/* What the support says of itself (sand.c, section 1): the ACTIVE cells
 * steeper than gamma, the steepest slope S_k, and the slope scale S_c =
 * max(gamma, RMS face slope of h0) of the penalties (section 3). */
typedef struct {
    size_t n_steep;
    double max_slope;
    double slope_c;
} rp_sand_survey;

typedef struct {
    double gamma;          /* tan(repose angle), > 0 */
    double r1, r2, r3;     /* dimensionless penalties of (11), (12)-(13), (14) */
    double theta;          /* multiplier step factor, (0, 2] */
    double omega;          /* over-relaxation of the inner solves, (0, 2) */
    double tolerance;      /* threshold of the section IV criterion */
    int max_iterations;    /* outer iterations per step */
    rp_sand_formulation formulation;
    double flat_threshold_m; /* >= 0, m: h - h0 above this is sand (repose
                                residual, the bare cells of qvi); the caller
                                passes it (RP_FLAT_THRESHOLD_DEFAULT_M, step.h) */
    volatile sig_atomic_t *cancel; /* as rp_alg_params.cancel (alg.h); may be NULL */
    size_t exact_q_max_band; /* the formulations without (12)-(13) solve the q
                                step exactly (core/graddiv.h) while its banded
                                factor holds at most this many doubles, else by
                                SOR; 0 takes RP_GRADDIV_MAX_BAND (256 MiB) */
    /* A solver on a window of a larger DEM (step_sand.c) models the DEM,
     * not the window: support (when not NULL) is the DEM's survey, from
     * which the formulation is chosen (AUTO) and S_c taken; omega_cells
     * (when not 0) is the DEM's number of ACTIVE and OUTLET cells, which
     * sets |Omega| in d_c, q_c, r3 and the means of the criterion and
     * the split residual (sections 3, 5).  NULL and 0: d's own. */
    const rp_sand_survey *support;
    size_t omega_cells;
} rp_sand_params;

typedef struct rp_sand rp_sand;

/* The domain must outlive the solver.  With formulation AUTO the choice
 * is made here from the support: reduced iff the steepest one-sided
 * slope of h0 (sand.c, section 1) is <= gamma on every ACTIVE cell.
 * REDUCED on a steeper support is refused (RP_ERR_INPUT): it would dig
 * into the support.  A parameter out of range is RP_ERR_INPUT naming it. */
rp_status rp_sand_create(rp_sand **s, const rp_domain *d, const rp_sand_params *p,
                         rp_error *err);

/* The survey of the support of d for gamma (section 1 of sand.c). */
rp_status rp_sand_survey_support(const rp_domain *d, double gamma, rp_sand_survey *out,
                                 rp_error *err);

/* The formulation in use (never AUTO), the number of ACTIVE cells whose
 * support is steeper than gamma, and the steepest support slope. */
rp_sand_formulation rp_sand_formulation_used(const rp_sand *s);
void rp_sand_support(const rp_sand *s, size_t *n_steep, double *max_slope);

/* One time step, as rp_alg_step (alg.h): from h_prev under the input
 * rate w (m/s) over dt_s seconds to h and the face fluxes qx, qy (m^2/s).
 * Returns RP_OK also when the step did not converge (rep says so);
 * RP_ERR_NUMERIC with rep->nonfinite when NaN/Inf appears (h = h_prev,
 * q = 0, warm start dropped); RP_ERR_INPUT for bad h_prev or w.
 * rep->converged = 1 iff, at one outer iteration, all of
 *   criterion (section IV with the square root, sand.c section 5) <= tolerance,
 *   split residual RMS |q - p| / q_c <= tolerance,
 *   mass residual max |h - h_prev - (w - div q) dt| <= 1e-4 d_s (full),
 *   downhill residual of (12) <= 1e-2 (full),
 *   repose residual (|grad h| - gamma)/gamma on sand cells <= 0.25,
 *   support residual max (min(h0, h_prev) - h)^+ <= 1e-4 d_s, what the
 *     step digs (reduced: h >= h0 is not imposed there, it must come out);
 * d_s = max(Qin dt / |Omega_s|, 1e-6 m) is the depth of the step's input
 * spread over the region its sand can reach, Omega_s: the ACTIVE and
 * OUTLET cells within rp_sand_reach_cells of a cell with sand in h_prev
 * (h - h0 above flat_threshold_m) or with input (sand.c, section 5), so
 * that the same pile is accepted on any DEM that holds it;
 * else the step stops at max_iterations with converged = 0. */
rp_status rp_sand_step(rp_sand *s, double dt_s, const double *h_prev, const double *w_m_per_s,
                       double *h, double *qx, double *qy, rp_step_report *rep, rp_error *err);

void rp_sand_free(rp_sand *s);

/* How far the sand of a step can reach on flat ground, in cells: the
 * radius of a cone at gamma holding the step's input volume V (m^3),
 * (3 V / (pi gamma))^(1/3) over the shorter cell side, rounded up, plus
 * 2 cells (its staircase on the grid), at least 4 (sand.c, section 5).
 * The active window's margin (step_sand.c) and the region of d_s. */
int rp_sand_reach_cells(double volume_m3, double gamma, double dx, double dy);

/* d_s (rp_sand_step above) and |Omega_s| (m^2) of the step last
 * prepared; 0 before the first step. */
void rp_sand_depth_scale(const rp_sand *s, double *depth_m, double *area_m2);

/* The warm start (q, p, nu, zeta, lambda, mu1, mu2, the last dt) as a
 * flat array of rp_sand_state_size doubles, for checkpoints. */
size_t rp_sand_state_size(const rp_sand *s);
void rp_sand_state_get(const rp_sand *s, double *state);
rp_status rp_sand_state_set(rp_sand *s, const double *state, rp_error *err);

/* rp_sand_state_size of a solver on a grid g (without making one). */
size_t rp_sand_state_size_on(const rp_grid *g);

/* The warm start of `to` from that of `from`, a solver on a sub-rectangle
 * of to's grid whose cell (0, 0) is to's cell (di, dj) (a window grown,
 * step_sand.c): every carried value moves with its cell or face, zeros
 * where to's grid is new; dt_prev is kept.  When from's start is warm,
 * the slots that could not carry flux in from but can in to get the
 * cold start's nu = -G h0 (sand.c, begin), the value they hold on bare
 * support in a solver that had them all along. */
void rp_sand_warm_from(rp_sand *to, const rp_sand *from, int di, int dj);

/* The one-point problem (21) of one cell, in closed form (sand.c,
 * section 2): minimize over m >= 0, z >= 0
 *   F(m, z) = (gamma - P) m + r3 m^2 + mu1 (c + gamma m + z) + r2 (c + gamma m + z)^2,
 * P = |2 r3 q + nu| >= 0, c = q . grad h, r2, r3 > 0.  Writes the
 * minimizer and returns its branch: 0 interior (m > 0, z > 0), 1 on the
 * m axis (z = 0), 2 on the z axis (m = 0), 3 the corner (0, 0). */
int rp_sand_point(double gamma, double P, double c, double mu1, double r2, double r3, double *m,
                  double *z);

#endif
