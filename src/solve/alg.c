/* alg.c - the seed paper's augmented Lagrangian method, eqs. (10)-(21)
 * and its Appendix, in the water limit gamma = 0 (section V).
 *
 * This file is the document of the method: the discrete Lagrangian, its
 * Euler equations, the scaling, the iteration and the stopping rules are
 * stated here, then the code follows them in the same order.  Operators
 * D and G and the weight A = dx dy are those of stencil.h; cells are
 * ACTIVE (set Act), OUTLET (Out) or WALL, faces open (set F) or closed
 * (grid.h).  A face is FLAT when h changes across it by no more than the
 * lake threshold (default 1e-3 m): below that no direction is resolved.
 *
 * 1. The discrete problem of one step
 * -----------------------------------
 * Given h_prev, the input rate w and dt, let f = h_prev + w dt on Act (the
 * surface after the new water lands, eq. 8) and f = h0 on Out.  Unknowns:
 * the face fluxes q (q = 0 on closed faces, eq. 15), the heights h on Act
 * (on Out h = h0, Dirichlet: write h^ for h on Act and h0 on Out), and a
 * slack zeta_f >= 0 per open face (eq. 17).  With gamma = 0 there is no
 * p, no nu and no constraint (14) (section V).
 *
 *   (D10) Phi(q) = sum_{Act} A [dt/2 (Dq)^2] - sum_{Act+Out} A f (Dq)
 *   (D11) phi1_k = h_k - f_k + dt (Dq)_k                       k in Act  [m]
 *   (D12) phi2_f = q_f (G h^)_f + zeta_f                       f in F    [m^2/s]
 *   (D13) phi3_k = O^y_k Gam^x_k - O^x_k Gam^y_k                k in Act
 *         O^x_k, O^y_k = sum of q, Gam^x_k, Gam^y_k = sum of G h^, over the
 *         OUTFLOW x-faces and y-faces of k: open, not flat, h falling away
 *   (D13') q_f = 0 on every LEVEL face f: open, flat, and not between two
 *          cells under standing water (both ACTIVE with h - h0 > the flat
 *          threshold)
 *   (D16) h >= h0 on Act,   (D17) zeta >= 0,
 *   (D15') on a face between an ACTIVE and an OUTLET cell, q points into
 *          the outlet (outlets take water, grid.h; they are no source).
 *
 * (D10) is (10) at gamma = 0 on the grid: by SBP, -sum A f Dq =
 * sum A q.Gf, the continuum -int f div q after integration by parts.  Its
 * OUTLET term -A h0 Dq is the potential energy, per unit time, of the
 * water delivered to an outlet at the outlet's level: the boundary
 * integral -int_Gamma h0 q.n that (9) carries on an open edge.  It makes
 * Phi independent of the height datum (adding c to f adds
 * -c sum_{Act+Out} A Dq = 0 by SBP), so a DEM below sea level drains as
 * one above it does.
 * (D12) is imposed face by face: q_f (Gh)_f is the flux of face f times
 * the slope across it, so the downhill condition (7) (at gamma = 0,
 * q.grad h <= 0) holds on every face, not only on a cell average where
 * an uphill face could hide behind a downhill one or a checkerboard flux
 * average to zero.  It is what keeps water from running under a sill
 * (docs/MATH.md 3.1).
 * (D13) is the parallelism (6), q.e.grad h = 0 (e12 = -e21 = -1), with q
 * and grad h brought to the cell from its OUTFLOW faces (upwind): the water
 * leaving a cell splits among its downhill faces in proportion to their
 * slopes, q_f = -m_k (Gh)_f (multiple-flow-direction routing with
 * exponent 1, Quinn et al., Hydrol. Process. 5 (1991)).  The centred
 * average of the two opposite faces, tried first, is infeasible on dry
 * land: with h = h0 fixed, mass (D11) and (D13) give 2 nx ny equations
 * for 2 nx ny - nx - ny face fluxes on a closed grid (the edge row of a
 * bowl is over-determined and ends in an uphill flux), and in a valley
 * cell the average mixes the inflows from both sides, which are not
 * parallel to the local gradient.  Measured on the bowl of test_alg.c:
 * the angle error stayed O(1) while mu2 grew linearly and the step never
 * converged.  The outflow form is exactly determined (one equation per
 * extra outflow face) and feasible with every sign; it is 0 in a lake
 * (all faces flat) and where a cell drains through one face.
 * (D13') is what (13) says on a flat face of dry land: grad h = 0 there, so
 * q.e.grad h = 0 and q.grad h <= 0 hold for any q, and neither (D12) nor
 * the outflow form of (D13) sees the face; yet steepest descent carries
 * nothing across a level face.  Without it a converged step routed the
 * water of a 1 % plane sideways over its level cross-slope faces around a
 * pit to the outlet: a 1 m one-cell pit held 4 m^3 where the exact step
 * holds 90 m^3, a 3 x 3 pit 36 of 210 (test_alg.c, issue 11).  Inside a
 * lake the faces are level too but water must cross them, hence the
 * exception; at a lake's shore the dry cell must first be wet by more
 * than the threshold, so a lake stands at most that much above its sill.
 * The level faces are fixed from h at the start of each q step, like the
 * outflow faces.
 *
 * The augmented Lagrangian (18) with penalties r phi^2 and the r4 term
 * of section V, qbar = q^{n-1} the previous outer iterate:
 *
 *   L = Phi + sum_{Act} A [lam phi1 + r1 phi1^2 + mu2 phi3 + r2 phi3^2]
 *           + sum_{F}   A [mu1 phi2 + r2 phi2^2 + r4 (q - qbar)^2].     (D18)
 *
 * The paper's (18) has dt (1/2 + r1)(div q)^2 and 2 r1 h - (1 + 2 r1) f;
 * expanding r1 phi1^2 gives dt (1/2 + r1 dt)(div q)^2 and
 * 2 r1 dt h - (1 + 2 r1 dt) f, so the paper's form is (D18) with its r1
 * standing for our r1 dt (docs/MATH.md 5), and it drops the h-only terms
 * r1 (h - f)^2 + lam (h - f) that the h step needs; (D18) keeps them.
 * The outflow faces of (D13) are fixed from h at the start of each
 * sub-step that uses them, so L is a smooth function of (q, h, zeta)
 * between changes of that set.
 *
 * 2. Euler equations (what the code assembles; test_alg.c checks them
 *    against finite differences of L, relative error 3e-10)
 * ---------------------------------------------------------------------
 * q step (19), eq. (A1): for fixed h, zeta, multipliers, L is quadratic
 * in q, L = 1/2 q^T Aq q - bq^T q + const, with
 *   Aq = A { dt (1 + 2 r1 dt) D_Act^T D_Act + 2 r2 diag(G h^)^2
 *            + 2 r2 sum_{k in Act} a_k a_k^T + 2 r4 I },
 *   bq = A { D_{Act+Out}^T [f - dt lam - 2 r1 dt (h - f)]
 *            - (2 r2 zeta + mu1) G h^ - sum_k mu2_k a_k + 2 r4 qbar },
 * where D^T spreads row k of D to its faces (the adjoint of D, which is
 * -G by SBP), the bracket is just f = h0 on Out, and a_k is the gradient
 * of phi3_k in q: -Gam^y_k on the outflow x-faces of k, +Gam^x_k on its
 * outflow y-faces.  grad_q L = Aq q - bq = 0 reads
 *   -dt (1 + 2 r1 dt) G D q + [mu1 + 2 r2 (q Gh + zeta)] G h
 *   + sum_k (mu2_k + 2 r2 phi3_k) a_k + 2 r4 (q - qbar)
 *   - G[(1 + 2 r1 dt) f - 2 r1 dt h - dt lam] = 0,
 * the corrected (A1) of docs/MATH.md 5 (the paper's form is dt = 1, and it
 * writes mu1 + 2 r2 and mu2 + 2 r2 where 2 r2 multiplies the constraint).
 * Closed faces are rows of the identity with q = 0; so are LEVEL faces
 * (D13'), whose column is also cleared (q_f = 0 eliminated, Aq stays
 * symmetric); faces into an outlet carry the bound (D15').
 *
 * h step (20), eq. (A2): for fixed q, zeta, L is quadratic in h on Act,
 * L = 1/2 h^T Ah h - bh^T h + const, with
 *   Ah = A { 2 r1 I + 2 r2 sum_{f in F} s_f s_f^T + 2 r2 sum_{k in Act} t_k t_k^T },
 *   bh = A { 2 r1 (f - dt Dq) - lam - sum_f (mu1_f + 2 r2 c_f) s_f
 *            - sum_k (mu2_k + 2 r2 c3_k) t_k },
 * where phi2_f = s_f^T h + c_f and phi3_k = t_k^T h + c3_k split each
 * constraint into its part in the ACTIVE heights and the rest (zeta, the
 * fixed outlet heights).  grad_h L = Ah h - bh = 0 reads
 *   lam + 2 r1 phi1 - D[(mu1 + 2 r2 phi2) q] + (phi3 terms) = 0,
 * the discrete (A2) (the paper's boundary term is the closed faces here).
 * It is solved as the CONSTRAINED minimization over h >= h0 by projected
 * point SOR (Cryer): max(h~, h0) of the unconstrained solution is not the
 * constrained minimizer, because Ah couples cells (docs/MATH.md 5).  Ah is SPD
 * (r1 > 0), Aq is SPD (r4 > 0).
 *
 * zeta step (21): each zeta_f enters only mu1 phi2 + r2 phi2^2, so
 *   zeta_f = max(0, -q_f (Gh^)_f - mu1_f / (2 r2)),                     (A4 at gamma = 0)
 * the seed's p = 0 branch; tested against brute-force minimization.
 *
 * Multipliers (method of multipliers, Glowinski & Le Tallec 1989 p. 402):
 * with r phi^2 penalties the stationarity of L gives the multiplier
 * estimate lam + 2 r phi, so the natural step is 2 r phi and
 *   lam  += 2 theta r1 phi1,   mu2 += 2 theta r2 phi3,
 *   mu1   = max(0, mu1 + 2 theta r2 phi2)   (an inequality multiplier;
 *           for theta = 1 the max never acts, since zeta was just chosen),
 * theta as given (paper [0.8, 1.2]).  The paper writes theta r, about half
 * the natural step: our theta = 1 is its theta = 2.
 *
 * 3. Scaling (units: heights m, q m^2/s, cells 1-100 m, dt s)
 * ------------------------------------------------------------
 * L has units m^2/s per unit area.  The job's r1, r2, r4 are
 * dimensionless numbers rho1, rho2, rho4, turned into penalties by
 *   r1 = rho1 / dt,     r2 = rho2 dt / (dx dy S_c^2),     r4 = rho4 dt / |Omega|,
 * S_c the RMS slope of h0 over the open faces (at least 1e-3), |Omega|
 * the area of the ACTIVE and OUTLET cells.  Why: the energy (D10) is
 * sum A h^2/(2 dt) up to a constant (h = f - dt Dq), so its curvature is
 * A/dt in a height and about 2 A dt/dx^2 in one face flux (grad-div at
 * the grid scale), and dt/|Omega| in the smoothest flux mode of the
 * domain.  r1 is measured against the first (docs/MATH.md 5: r1 must scale like
 * 1/dt); r2 |Gh|^2 against the second at the typical slope of the support,
 * so that rho2 is the weight of the downhill penalty on a 1 % DEM as on a
 * steep one (with r2 = rho2 dt/(dx dy) the penalty weighed rho2 |Gh|^2 =
 * 0.01 against the grad-div term on a 5 % slope, and the two-basin test
 * leaked into B from step 2); r4 against the third: the anchor only has to stop
 * the swirl of section V, and weighed per cell it slowed the lake-scale
 * modes that flatten a lake (on the bowl, 4x more iterations).  Under the
 * similarity x, h -> s x, s h, t -> tau t (the paper's unit square with N
 * x N cells to a DEM of N x N cells of 30 m) every term of (D18) scales by
 * the same factor and S_c is unchanged, so the same rho mean the same
 * iteration.  r3 is the penalty of (14), unused at gamma = 0.  lam is
 * stored in m/s and rescaled by dt_prev/dt when the step changes (dt lam
 * is the height it stands for); mu1, mu2 are dimensionless.
 * Recommended: rho1 = 30, rho2 = 400, rho4 = 0.075, theta = 1, omega =
 * 1.4.  On the two-basin test (spill at step 23) the job defaults (4, 4)
 * stop converging from step 5 and give a wrong step from step 7 (A 1.1 m
 * below its sill); (30, 400) converge and are exact through step 19 and
 * fail from step 20 (A 0.19 m below); the bowl converges in 9-21 outer
 * iterations with either.  Every converged step was right with both.
 *
 * 4. The iteration
 * ----------------
 *   warm start: q, zeta, lam, mu1, mu2 from the previous step; h from
 *     mass conservation with that q, h = max(h0, f - dt Dq).
 *   outer iteration n = 1, 2, ...:
 *     qbar = q, hbar = h                      (section V: q^{n-1} <- q^n)
 *     repeat: q = argmin L (line SOR: x-face rows and y-face columns,
 *                the paper's alternating directions),
 *             h = argmin_{h >= h0} L (projected point SOR),
 *             zeta = argmin_{zeta >= 0} L (closed form)
 *       until neither q nor h changes by more than INNER_TOL times the
 *       characteristic flux / depth in a cycle (or INNER_CYCLES cycles).
 *       Section IV: "(19) and (20) are solved repeatedly with the new
 *       values of p and zeta, etc., until convergence"; updating zeta only
 *       after the (q, h) loop froze a lake's tilt to the slack and took 10x
 *       more iterations on the bowl.
 *     multiplier step; NaN/Inf check; criterion and residuals;
 *     stop when all pass, or at max_iterations.
 * The loop is the skeleton shared with sand.c (al.c, al_internal.h); this
 * file supplies its Lagrangian: the two assemblies, the zeta step, the
 * multiplier step and the test of section 5.  The inner solves go through
 * inner.h (one interface; SOR now, multigrid beside it) with omega from
 * the job.
 *
 * 5. Stopping
 * -----------
 * Section V's criterion, made dimensionless:
 *   C = sqrt( int_{Omega \ Omega1} |q^n - q^{n-1}|^2 / |Omega| ) / q_c
 *     + 2 sqrt( int_{Omega1} (h^n - h^{n-1})^2 / |Omega| ) / d_c,
 * Omega1 the lakes (ACTIVE cells with h - h0 > lake threshold), |q|^2 of a
 * cell the MAC quadrature (qx_w^2 + qx_e^2 + qy_s^2 + qy_n^2)/2,
 *   d_c = max(Qin dt / |Omega|, 1e-6 m)  (the mean depth that lands in one step),
 *   q_c = d_c sqrt(|Omega|) / dt       (= total input rate / width).
 * On the paper's unit square (|Omega| = 1, w = 1) q_c = 1 and C is the
 * paper's left side with the height change in units of w dt; both terms
 * are invariant under the similarity of section 3, so tolerance 1e-3 means
 * the same on a metre DEM.  The exponent is 1/2 (section IV prints a
 * square: a slip, docs/MATH.md 5).
 * That test measures how little the iterates move, not whether the
 * constraints hold (docs/MATH.md 5), so a step also needs
 *   mass residual  max_{Act} |phi1| <= 1e-4 d_c: a volume error below 1e-4
 *     of the step's input even if every cell erred by the maximum (1e-3
 *     let a dry plane pass 1.4e-4 more water than fell; at 1e-5 the bowl
 *     stalled on the floor that the inner alternation leaves at rho1 = 30,
 *     about 1e-4 d_c);
 *   uphill residual max_{k in Act} U_k <= 1e-2, where
 *     U_k = sum_f 1/2 (q_f g_f)^+ / ( sqrt(sum_f 1/2 q_f^2) sqrt(sum_f 1/2 g_f^2) )
 *     over the faces f of k that are not flat and carry more than
 *     1e-3 d_c dx/dt (a flux that moves less than a thousandth of the
 *     step's depth per cell is not counted): the MAC quadrature of max(0, q.grad h)/(|q||grad h|),
 *     in [0, 1] by Cauchy-Schwarz, 0 iff no resolved face runs uphill;
 *   repose residual: the largest height step across a face between two
 *     lake cells <= 1e-2 d_c.  It is the paper's own equilibrium condition
 *     |grad h| = gamma where h > h0 (section III), at gamma = 0: standing
 *     water is flat.  See section 6 for why it is needed;
 *   level-face residual: no LEVEL face of the final h (D13') carries more
 *     than 1e-3 d_c dx/dt (the level faces are imposed from the h before
 *     the last q step; this checks they still hold after it).
 * The outer loop stops when C <= tolerance AND the four residuals pass;
 * converged = 1 then, 0 when max_iterations ran out first.
 *
 * 6. What the method does (test_alg.c; docs/MATH.md 5 found the same in 1D)
 * ------------------------------------------------------------------------
 * Exact (to 2e-4 m of the direct step) while a lake is more than a few
 * steps' rise below its sill; near the sill and at the spill step it does
 * not converge, and says so.  Converged steps always matched the exact
 * step.  The failure is in the model as much as in the iteration: in 2D
 * the constraints (12)-(13) forbid uphill flux but do not make water
 * spread, so the step's own input can raise a flat causeway at the sill
 * level from the source to the sill (every face flat or downhill) and run
 * over it into the lower basin.  Measured: such a state satisfies (11)-(17)
 * to round-off and has lower energy than filling A flat (about 400 against
 * 850 in the units of (D10)); only the repose residual rejects it.  In 1D no
 * causeway can bypass the lake, which is why the prototype was exact up
 * to the spill.  Exempting lake faces from (12) made lakes converge 10x
 * faster but let converged steps tunnel; it was dropped.
 */
#include "alg_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "repose/core/mac.h"
#include "repose/core/stencil.h"

/* Inner (q, h, zeta) cycles per outer iteration.  The block alternation
 * contracts by about 2 rho1 / (1 + 2 rho1) per cycle (q and h are tied by
 * the r1 penalty), so at rho1 = 30 a column of water from a point source
 * needs tens of cycles to spread; 50 took the fewest sweeps over the bowl
 * and two-basin tests of test_alg.c (20 and 200 tried).  The cycle's
 * tolerance and the sweeps per sub-solve are the skeleton's (al.c). */
enum { INNER_CYCLES = 50 };

#define MASS_TOL 1e-4       /* of d_c, section 5 */
#define FLUX_TINY 1e-3      /* of d_c dx/dt: a flux the uphill residual ignores, section 5 */
#define UPHILL_TOL 1e-2     /* section 5 */
#define REPOSE_TOL 1e-2     /* of d_c: lakes flat to 1 % of the step depth, section 5 */
#define SLOPE_FLOOR 1e-3    /* S_c of a flat support, section 3 */

static const rp_al_array alg_arrays[] = {
    /* carried after q and lam, in this order (the checkpoint's state) */
    RP_AL_ARRAY(rp_alg, zeta, RP_AL_FACES, RP_AL_CARRIED | RP_AL_NONNEG),
    RP_AL_ARRAY(rp_alg, mu1, RP_AL_FACES, RP_AL_CARRIED | RP_AL_NONNEG),
    RP_AL_ARRAY(rp_alg, mu2, RP_AL_CELLS, RP_AL_CARRIED),
    /* work */
    RP_AL_ARRAY(rp_alg, hbar, RP_AL_CELLS, 0), RP_AL_ARRAY(rp_alg, out, RP_AL_CELL_BYTES, 0),
    RP_AL_ARRAY(rp_alg, level, RP_AL_FACE_BYTES, 0),
    RP_AL_ARRAY(rp_alg, cqx, RP_AL_CELLS, 0), RP_AL_ARRAY(rp_alg, cqy, RP_AL_CELLS, 0),
    RP_AL_ARRAY(rp_alg, cgx, RP_AL_CELLS, 0), RP_AL_ARRAY(rp_alg, cgy, RP_AL_CELLS, 0),
};

static const rp_al_ops alg_ops; /* the Lagrangian's callbacks, at the end */

static rp_alg *of(rp_al *al) { return (rp_alg *)al; }

static int is_act(const rp_alg *a, size_t k) { return a->al.d->type[k] == RP_CELL_ACTIVE; }

/* ---- geometry of faces ------------------------------------------------ */

/* Face fa of the combined array (x-faces first): is it open, its two
 * cells L (west/south) and R (east/north), and its spacing dx or dy. */
static int face_open(const rp_alg *a, size_t fa) { return rp_mac_face_open(a->al.d, fa); }

static void face_cells(const rp_alg *a, size_t fa, size_t *L, size_t *R, double *delta)
{
    rp_mac_face_cells(&a->al.d->g, fa, L, R, delta);
}

static void cell_faces(const rp_alg *a, int i, int j, size_t fa[4], double dc[4])
{
    rp_mac_cell_faces(&a->al.d->g, i, j, fa, dc);
}

/* ---- creation --------------------------------------------------------- */

/* S_c of section 3: the RMS of |G h0| over the open faces, at least
 * SLOPE_FLOOR so that a flat table still has a finite r2. */
static double support_slope(rp_alg *a)
{
    const rp_al *al = &a->al;
    rp_stencil_grad(al->d, al->d->h0, al->g, al->g + al->nfx);
    double s = 0.0;
    size_t n = 0;
    for (size_t fa = 0; fa < al->nf; fa++)
        if (face_open(a, fa)) {
            s += al->g[fa] * al->g[fa];
            n++;
        }
    double rms = n ? sqrt(s / (double)n) : 0.0;
    return fmax(rms, SLOPE_FLOOR);
}

rp_status rp_alg_create(rp_alg **out, const rp_domain *d, const rp_alg_params *p, rp_error *err)
{
    *out = NULL;
    const rp_al_params ap = {p->r1, p->theta, p->omega, p->tolerance, p->max_iterations,
                             p->flat_threshold_m, p->cancel};
    rp_status st;
    if (d->edge_faces) /* water: an edge cell drains completely (grid.h) */
        return rp_fail(err, RP_ERR_INPUT, "alg: invalid argument: a domain with edge faces "
                       "(RP_EDGE_FACES is for sand; water's open edge is its outlet cells)");
    if ((st = rp_al_check("alg", &ap, err)) ||
        (st = rp_al_check_positive("alg", "r2", p->r2, NULL, err)) ||
        (st = rp_al_check_positive("alg", "r4", p->r4,
                                   "without it the q step is singular on the swirl of a lake "
                                   "(section V)", err)))
        return st;
    rp_alg *a = rp_al_new(sizeof *a, d, &alg_ops, &ap, 1, err);
    if (!a)
        return err ? err->code : RP_ERR_INTERNAL;
    a->al.inner_cycles = INNER_CYCLES;
    a->rho2 = p->r2;
    a->rho4 = p->r4;
    a->slope_c = support_slope(a);
    *out = a;
    return RP_OK;
}


/* ---- step data and derived fields -------------------------------------- */

/* The penalties of section 3 for the step just prepared. */
static void scale(rp_al *al)
{
    rp_alg *a = of(al);
    a->r2 = a->rho2 * al->dt / (al->area * a->slope_c * a->slope_c);
    a->r4 = a->rho4 * al->dt / al->omega_area;
}

/* A face is flat when h changes across it by no more than the flat
 * threshold (section 5): the outflow faces of (D13) and the uphill
 * residual ignore flat faces, so a lake surface has none. */
static double flat_slope(const rp_alg *a, int s)
{
    return a->al.p.flat_threshold_m / (s < 2 ? a->al.d->g.dx : a->al.d->g.dy);
}

/* The LEVEL faces of (D13') at the current h (g = G h^ current). */
static void mark_level(rp_alg *a)
{
    rp_al *al = &a->al;
    const rp_domain *d = al->d;
    const double thr = al->p.flat_threshold_m;
    for (size_t fa = 0; fa < al->nf; fa++) {
        a->level[fa] = 0;
        if (!face_open(a, fa))
            continue;
        size_t L, R;
        double delta;
        face_cells(a, fa, &L, &R, &delta);
        if (fabs(al->g[fa]) * delta > thr)
            continue;
        int wet = is_act(a, L) && is_act(a, R) && al->h[L] - d->h0[L] > thr &&
                  al->h[R] - d->h0[R] > thr;
        a->level[fa] = !wet;
    }
}

/* g = G h^; the outflow faces of each ACTIVE cell and (cgx, cgy) = Gamma,
 * the sum of g over its outflow x-faces and y-faces. */
static void derive_h(rp_alg *a)
{
    rp_al *al = &a->al;
    const rp_grid *g = &al->d->g;
    rp_stencil_grad(al->d, al->h, al->g, al->g + al->nfx);
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j), cf[4];
            double dc[4], G[2] = {0.0, 0.0};
            uint8_t m = 0;
            if (is_act(a, k)) {
                cell_faces(a, i, j, cf, dc);
                for (int s = 0; s < 4; s++) {
                    /* outward slope: -g on W/S faces, +g on E/N (dc has that sign) */
                    double down = dc[s] > 0.0 ? -al->g[cf[s]] : al->g[cf[s]];
                    if (face_open(a, cf[s]) && down > flat_slope(a, s)) {
                        m |= (uint8_t)(1u << s);
                        G[s / 2] += al->g[cf[s]];
                    }
                }
            }
            a->out[k] = m;
            a->cgx[k] = G[0];
            a->cgy[k] = G[1];
        }
    mark_level(a);
}

/* div = D q and (cqx, cqy) = O, the sum of q over the outflow x-faces
 * and y-faces of each ACTIVE cell (derive_h first: it sets the faces). */
static void derive_q(rp_alg *a)
{
    rp_al *al = &a->al;
    const rp_grid *g = &al->d->g;
    rp_stencil_div(g, al->q, al->q + al->nfx, al->div);
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j), cf[4];
            double dc[4], O[2] = {0.0, 0.0};
            cell_faces(a, i, j, cf, dc);
            for (int s = 0; s < 4; s++)
                if (a->out[k] & (1u << s))
                    O[s / 2] += al->q[cf[s]];
            a->cqx[k] = O[0];
            a->cqy[k] = O[1];
        }
}

/* ---- the Lagrangian (D18), evaluated from its definition --------------- */

double rp_alg_lagrangian(rp_alg *a)
{
    const rp_al *al = &a->al;
    const rp_domain *d = al->d;
    derive_h(a);
    derive_q(a);
    const double A = al->area, dt = al->dt;
    double L = 0.0;
    for (size_t k = 0; k < al->nc; k++) {
        if (d->type[k] == RP_CELL_WALL)
            continue;
        L -= A * al->f[k] * al->div[k];
        if (d->type[k] != RP_CELL_ACTIVE)
            continue;
        double p1 = al->h[k] - al->f[k] + dt * al->div[k];
        double p3 = a->cqy[k] * a->cgx[k] - a->cqx[k] * a->cgy[k];
        L += A * (0.5 * dt * al->div[k] * al->div[k] + al->lam[k] * p1 + al->r1 * p1 * p1 +
                  a->mu2[k] * p3 + a->r2 * p3 * p3);
    }
    for (size_t fa = 0; fa < al->nf; fa++) {
        if (!face_open(a, fa))
            continue;
        double p2 = al->q[fa] * al->g[fa] + a->zeta[fa];
        double dq = al->q[fa] - al->qbar[fa];
        L += A * (a->mu1[fa] * p2 + a->r2 * p2 * p2 + a->r4 * dq * dq);
    }
    return L;
}

/* ---- assembly of the two subproblems ----------------------------------- */

/* q_f = 0 on the LEVEL faces (D13'): their rows become rows of the
 * identity with b = 0, and their columns are cleared in the other rows. */
static void eliminate_level(rp_alg *a)
{
    rp_al *al = &a->al;
    rp_csr *M = &al->Aq;
    for (size_t r = 0; r < al->nf; r++) {
        if (a->level[r]) {
            for (size_t p = M->rowptr[r]; p < M->rowptr[r + 1]; p++)
                M->val[p] = 0.0;
            M->val[M->diag[r]] = 1.0;
            al->bq[r] = 0.0;
            continue;
        }
        for (size_t p = M->rowptr[r]; p < M->rowptr[r + 1]; p++)
            if (M->col[p] != r && a->level[M->col[p]])
                M->val[p] = 0.0;
    }
}

rp_status rp_alg_assemble_q(rp_alg *a, rp_error *err)
{
    rp_al *al = &a->al;
    const rp_domain *d = al->d;
    const rp_grid *g = &d->g;
    const double A = al->area, dt = al->dt, r1 = al->r1, r2 = a->r2, r4 = a->r4;
    rp_csr *M = &al->Aq;
    double *b = al->bq;
    int miss = 0;
    derive_h(a);
    rp_csr_zero(M);
    memset(b, 0, al->nf * sizeof *b);
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j);
            if (d->type[k] == RP_CELL_WALL)
                continue;
            size_t cf[4], e[4];
            double dc[4], de[4], ae[4];
            int n = 0;
            cell_faces(a, i, j, cf, dc);
            for (int s = 0; s < 4; s++)
                if (face_open(a, cf[s])) {
                    e[n] = cf[s];
                    de[n] = dc[s];
                    /* grad of phi3_k in q: -Gamma^y on outflow x-faces,
                     * +Gamma^x on outflow y-faces, 0 on the others */
                    ae[n] = !(a->out[k] & (1u << s)) ? 0.0 : s < 2 ? -a->cgy[k] : a->cgx[k];
                    n++;
                }
            if (d->type[k] != RP_CELL_ACTIVE) { /* outlet: -A h0 Dq in (D10) */
                for (int s = 0; s < n; s++)
                    b[e[s]] += A * al->f[k] * de[s];
                continue;
            }
            /* dt/2 (Dq)^2 + r1 phi1^2: curvature dt (1 + 2 r1 dt) */
            miss |= rp_mac_add_outer(M, n, e, de, A * dt * (1.0 + 2.0 * r1 * dt));
            double c = al->f[k] - dt * al->lam[k] - 2.0 * r1 * dt * (al->h[k] - al->f[k]);
            for (int s = 0; s < n; s++)
                b[e[s]] += A * c * de[s];
            /* mu2 phi3 + r2 phi3^2, phi3 = ae . q */
            miss |= rp_mac_add_outer(M, n, e, ae, 2.0 * A * r2);
            for (int s = 0; s < n; s++)
                b[e[s]] -= A * a->mu2[k] * ae[s];
        }
    for (size_t fa = 0; fa < al->nf; fa++) {
        size_t dg = M->diag[fa];
        if (!face_open(a, fa)) {
            M->val[dg] = 1.0; /* q = 0 (eq. 15) */
            b[fa] = 0.0;
            continue;
        }
        double gf = al->g[fa];
        /* mu1 phi2 + r2 phi2^2, phi2 = g q + zeta; r4 (q - qbar)^2 */
        M->val[dg] += 2.0 * A * (r2 * gf * gf + r4);
        b[fa] += -A * (2.0 * r2 * gf * a->zeta[fa] + a->mu1[fa] * gf) + 2.0 * A * r4 * al->qbar[fa];
    }
    eliminate_level(a);
    if (miss)
        return rp_fail(err, RP_ERR_INTERNAL, "alg: q-step entry outside its sparse pattern");
    return RP_OK;
}

/* phi3_k = Oy Gamma^x - Ox Gamma^y of cell (i, j) as t . h + c3 over the
 * ACTIVE heights (idx, t; returns their number) and the fixed rest. */
static int phi3_in_h(const rp_alg *a, int i, int j, size_t idx[5], double t[5], double *c3)
{
    const rp_domain *d = a->al.d;
    const rp_grid *g = &d->g;
    size_t k = rp_idx(g, i, j), cf[4], cell[5];
    double dc[4], cc[5];
    int nc = 0, n = 0;
    cell_faces(a, i, j, cf, dc);
    const size_t nb[4] = {k - 1, k + 1, k - (size_t)g->nx, k + (size_t)g->nx};
    const double wq[4] = {a->cqy[k], a->cqy[k], -a->cqx[k], -a->cqx[k]};
    for (int s = 0; s < 4; s++) {
        if (!(a->out[k] & (1u << s)))
            continue;
        /* face gradient (u_R - u_L)/delta; W and S faces have the
         * neighbour on the L side */
        double v = wq[s] * fabs(dc[s]);
        rp_mac_push_term(cell, cc, &nc, s == 0 || s == 2 ? k : nb[s], v);
        rp_mac_push_term(cell, cc, &nc, s == 0 || s == 2 ? nb[s] : k, -v);
    }
    *c3 = 0.0;
    for (int s = 0; s < nc; s++) {
        if (is_act(a, cell[s])) {
            idx[n] = cell[s];
            t[n++] = cc[s];
        } else {
            *c3 += cc[s] * d->h0[cell[s]];
        }
    }
    return n;
}

rp_status rp_alg_assemble_h(rp_alg *a, rp_error *err)
{
    rp_al *al = &a->al;
    const rp_domain *d = al->d;
    const rp_grid *g = &d->g;
    const double A = al->area, dt = al->dt, r1 = al->r1, r2 = a->r2;
    rp_csr *M = &al->Ah;
    double *b = al->bh;
    int miss = 0;
    derive_q(a);
    rp_csr_zero(M);
    for (size_t k = 0; k < al->nc; k++) {
        if (is_act(a, k)) {
            /* lam phi1 + r1 phi1^2, phi1 = h - (f - dt Dq) */
            M->val[M->diag[k]] += 2.0 * A * r1;
            b[k] = A * (2.0 * r1 * (al->f[k] - dt * al->div[k]) - al->lam[k]);
        } else {
            M->val[M->diag[k]] = 1.0; /* h = h0 */
            b[k] = d->h0[k];
        }
    }
    /* mu1 phi2 + r2 phi2^2 per open face, phi2 = s . h + c */
    for (size_t fa = 0; fa < al->nf; fa++) {
        if (!face_open(a, fa))
            continue;
        size_t L, R, idx[2];
        double delta, s[2];
        int n = 0;
        face_cells(a, fa, &L, &R, &delta);
        double qd = al->q[fa] / delta, c = a->zeta[fa];
        if (is_act(a, R)) {
            idx[n] = R;
            s[n++] = qd;
        } else {
            c += qd * d->h0[R];
        }
        if (is_act(a, L)) {
            idx[n] = L;
            s[n++] = -qd;
        } else {
            c -= qd * d->h0[L];
        }
        miss |= rp_mac_add_outer(M, n, idx, s, 2.0 * A * r2);
        for (int t = 0; t < n; t++)
            b[idx[t]] -= A * (a->mu1[fa] + 2.0 * r2 * c) * s[t];
    }
    /* mu2 phi3 + r2 phi3^2 per active cell, phi3 = t . h + c3 */
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j), idx[5];
            if (!is_act(a, k))
                continue;
            double t[5], c3;
            int n = phi3_in_h(a, i, j, idx, t, &c3);
            miss |= rp_mac_add_outer(M, n, idx, t, 2.0 * A * r2);
            for (int s = 0; s < n; s++)
                b[idx[s]] -= A * (a->mu2[k] + 2.0 * r2 * c3) * t[s];
        }
    if (miss)
        return rp_fail(err, RP_ERR_INTERNAL, "alg: h-step entry outside its sparse pattern");
    return RP_OK;
}

static rp_status assemble_q(rp_al *al, rp_error *err) { return rp_alg_assemble_q(of(al), err); }
static rp_status assemble_h(rp_al *al, rp_error *err) { return rp_alg_assemble_h(of(al), err); }

/* ---- zeta and multipliers ---------------------------------------------- */

void rp_alg_update_zeta(rp_alg *a)
{
    const rp_al *al = &a->al;
    derive_h(a);
    for (size_t fa = 0; fa < al->nf; fa++)
        a->zeta[fa] = face_open(a, fa)
                          ? fmax(0.0, -al->q[fa] * al->g[fa] - a->mu1[fa] / (2.0 * a->r2))
                          : 0.0;
}

static void local(rp_al *al) { rp_alg_update_zeta(of(al)); }

static void begin(rp_al *al) { memcpy(of(al)->hbar, al->h, al->nc * sizeof *al->h); }

static void update_multipliers(rp_al *al)
{
    rp_alg *a = of(al);
    const double th = al->p.theta, dt = al->dt;
    derive_h(a);
    derive_q(a);
    for (size_t k = 0; k < al->nc; k++) {
        if (!is_act(a, k))
            continue;
        double p1 = al->h[k] - al->f[k] + dt * al->div[k];
        double p3 = a->cqy[k] * a->cgx[k] - a->cqx[k] * a->cgy[k];
        al->lam[k] += 2.0 * th * al->r1 * p1;
        a->mu2[k] += 2.0 * th * a->r2 * p3;
    }
    for (size_t fa = 0; fa < al->nf; fa++)
        if (face_open(a, fa))
            a->mu1[fa] =
                fmax(0.0, a->mu1[fa] + 2.0 * th * a->r2 * (al->q[fa] * al->g[fa] + a->zeta[fa]));
}

/* ---- criterion, residuals, outflow (section 5) ------------------------- */

/* C of section 5: q change off the lakes, h change on them, both as RMS
 * over |Omega| in units of q_c and d_c. */
static double criterion(const rp_alg *a)
{
    const rp_al *al = &a->al;
    const rp_domain *d = al->d;
    const rp_grid *g = &d->g;
    double sq = 0.0, sh = 0.0;
    size_t nomega = 0;
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j);
            if (d->type[k] == RP_CELL_WALL)
                continue;
            nomega++;
            if (d->type[k] == RP_CELL_ACTIVE && al->h[k] - d->h0[k] > al->p.flat_threshold_m) {
                double dh = al->h[k] - a->hbar[k];
                sh += dh * dh;
                continue;
            }
            size_t cf[4];
            double dc[4], s = 0.0;
            cell_faces(a, i, j, cf, dc);
            for (int e = 0; e < 4; e++) {
                double dq = al->q[cf[e]] - al->qbar[cf[e]];
                s += 0.5 * dq * dq;
            }
            sq += s;
        }
    /* A cancels between the integrals and |Omega| = nomega A */
    return sqrt(sq / (double)nomega) / al->flux_c + 2.0 * sqrt(sh / (double)nomega) / al->depth_c;
}

static double mass_residual(const rp_alg *a)
{
    const rp_al *al = &a->al;
    double m = 0.0;
    for (size_t k = 0; k < al->nc; k++)
        if (is_act(a, k))
            m = fmax(m, fabs(al->h[k] - al->f[k] + al->dt * al->div[k]));
    return m;
}

static double uphill_residual(const rp_alg *a)
{
    const rp_al *al = &a->al;
    const rp_grid *g = &al->d->g;
    /* a flux that moves less than 1e-3 of the step's depth per cell */
    const double qtiny[2] = {FLUX_TINY * al->depth_c * g->dx / al->dt,
                             FLUX_TINY * al->depth_c * g->dy / al->dt};
    double worst = 0.0;
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            if (!is_act(a, rp_idx(g, i, j)))
                continue;
            size_t cf[4];
            double dc[4], up = 0.0, nq = 0.0, ng = 0.0;
            cell_faces(a, i, j, cf, dc);
            for (int e = 0; e < 4; e++) {
                double qf = al->q[cf[e]], gf = al->g[cf[e]];
                if (fabs(qf) <= qtiny[e / 2] || fabs(gf) <= flat_slope(a, e))
                    continue;
                up += 0.5 * fmax(0.0, qf * gf);
                nq += 0.5 * qf * qf;
                ng += 0.5 * gf * gf;
            }
            if (up > 0.0)
                worst = fmax(worst, up / (sqrt(nq) * sqrt(ng)));
        }
    return worst;
}

/* (D13) as an angle: max over ACTIVE cells whose outflow carries more
 * than the tiny flux of section 5 of |phi3_k| / (|O_k| |Gamma_k|), the
 * sine of the angle between the cell's outflow and its outflow gradient
 * (derive_h and derive_q current). */
static double parallel_residual(const rp_alg *a)
{
    const rp_al *al = &a->al;
    const double qtiny = FLUX_TINY * al->depth_c * fmin(al->d->g.dx, al->d->g.dy) / al->dt;
    double worst = 0.0;
    for (size_t k = 0; k < al->nc; k++) {
        double on = hypot(a->cqx[k], a->cqy[k]), gn = hypot(a->cgx[k], a->cgy[k]);
        if (!is_act(a, k) || on <= qtiny || gn == 0.0)
            continue;
        double p3 = a->cqy[k] * a->cgx[k] - a->cqx[k] * a->cgy[k];
        worst = fmax(worst, fabs(p3) / (on * gn));
    }
    return worst;
}

/* Water not at rest, metres: over the open faces, the height step from
 * the higher surface down to the other cell's, as far as water stands on
 * the higher cell (min(h_up - h_lo, h_up - h0_up)).  Between lake cells it
 * is the discrete |grad h| = gamma = 0 where h > h0 (section III); it also
 * sees water of any depth, below the flat threshold too, left above a lower
 * neighbour: at gamma = 0 the step ends at rest (the exact step does, for
 * any dt), and a film left on a flat beside a pit (every face between its
 * cells level, so (D13') holds it) was a converged, silent wrong answer. */
static double repose_residual(const rp_alg *a)
{
    const rp_al *al = &a->al;
    const rp_domain *d = al->d;
    double m = 0.0;
    for (size_t fa = 0; fa < al->nf; fa++) {
        if (!face_open(a, fa))
            continue;
        size_t L, R;
        double delta;
        face_cells(a, fa, &L, &R, &delta);
        if (!is_act(a, L) && !is_act(a, R))
            continue;
        size_t up = al->h[R] > al->h[L] ? R : L, lo = up == R ? L : R;
        if (!is_act(a, up))
            continue; /* an OUTLET holds no water */
        m = fmax(m, fmin(al->h[up] - al->h[lo], al->h[up] - d->h0[up]));
    }
    return m;
}

/* Largest flux across a LEVEL face of the final h (D13'), in units of
 * the flux that moves 1e-3 d_c per cell (section 5). */
static double level_residual(rp_alg *a)
{
    const rp_al *al = &a->al;
    const rp_grid *g = &al->d->g;
    mark_level(a);
    double m = 0.0;
    for (size_t fa = 0; fa < al->nf; fa++)
        if (a->level[fa]) {
            double qtiny = FLUX_TINY * al->depth_c * (fa < al->nfx ? g->dx : g->dy) / al->dt;
            m = fmax(m, fabs(al->q[fa]) / qtiny);
        }
    return m;
}

/* The stopping test of section 5 (the multiplier step left g, div, O and
 * Gamma current). */
static int test(rp_al *al, int n, rp_step_report *rep)
{
    rp_alg *a = of(al);
    (void)n;
    rep->criterion = criterion(a);
    rep->mass_residual_m = mass_residual(a);
    rep->uphill_residual = uphill_residual(a);
    double fres = repose_residual(a);
    unsigned f = 0;
    f |= rep->criterion <= al->p.tolerance ? 0 : RP_CHECK_CRITERION;
    f |= rep->mass_residual_m <= MASS_TOL * al->depth_c ? 0 : RP_CHECK_MASS;
    f |= rep->uphill_residual <= UPHILL_TOL ? 0 : RP_CHECK_UPHILL;
    f |= parallel_residual(a) <= UPHILL_TOL ? 0 : RP_CHECK_PARALLEL;
    f |= fres <= REPOSE_TOL * al->depth_c ? 0 : RP_CHECK_REPOSE;
    f |= level_residual(a) <= 1.0 ? 0 : RP_CHECK_LEVEL_FLUX;
    rep->failed_checks = f;
    return f == 0;
}

/* ---- the Lagrangian, as the skeleton calls it ----------------------------- */

static const rp_al_ops alg_ops = {
    "alg", alg_arrays, sizeof alg_arrays / sizeof *alg_arrays, scale, begin, assemble_q, NULL,
    assemble_h, local, update_multipliers, test, NULL, NULL,
};

/* ---- one step, free and the warm start: the skeleton's (al_internal.h) --- */

RP_AL_ENTRY_POINTS(rp_alg, rp_alg)
