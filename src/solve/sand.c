/* sand.c - the seed paper's augmented Lagrangian method for granular
 * material, gamma > 0: eqs. (10)-(21), the Appendix, and section IV's
 * reduced formulation.  Notation as in alg.c (the water limit): D, G and
 * A = dx dy from stencil.h; cells ACTIVE (Act), OUTLET (Out) or WALL;
 * h^ is h on Act and h0 on Out; f = h_prev + w dt on Act, h0 on Out.
 *
 * 1. The discrete problem of one step
 * -----------------------------------
 * Unknowns: face fluxes q (0 on closed faces, eq. 15; only into outlets
 * on faces to an outlet), and per ACTIVE cell k a friction flux p_k with
 * one slot per face of k (W, E, S, N), a slack zeta_k >= 0 and the height
 * h_k >= h0_k.  A cell's vectors are measured in the MAC quadrature
 *   <x, y>_k = sum_s x_s y_s / 2,   |x|_k = sqrt(<x, x>_k),
 * which is the Euclidean length sqrt(qx^2 + qy^2) for a uniform flux:
 * the friction is the Euclidean norm of the whole flux vector at a cell
 * (docs/MATH.md 3.2: charging |q| per face grows diamonds 16% too high).
 *
 *   (S10) Phi = sum_Act A [dt/2 (Dq)^2 + gamma |p_k|_k] - sum_{Act+Out} A f Dq
 *   (S11) phi1_k = h_k - f_k + dt (Dq)_k
 *   (S12) phi2_k = <q, G h^>_k + gamma |p_k|_k + zeta_k          (q.grad h + gamma|p| + zeta)
 *   (S13) phi3_k = Qx Gy - Qy Gx, (Qx, Qy), (Gx, Gy) the centred cell
 *         averages of q and G h^ (q.e.grad h, e12 = -e21 = -1)
 *   (S14) phi4_k = q|_k - p_k   (q|_k: the four face values of q at k)
 *   (S16) h >= h0,   (S17) zeta >= 0.
 * (S12) is taken per cell, not per face as alg.c does at gamma = 0: the
 * friction |p|_k lives on the cell, and by Cauchy-Schwarz (S12) <= 0 with
 * zeta >= 0 needs |G h|_k >= gamma along the flux, i.e. the flux runs
 * down a slope at least as steep as the angle of repose, the paper's (7).
 *
 *   L = Phi + sum_Act A [lam phi1 + r1 phi1^2 + mu1 phi2 + r2 phi2^2
 *                        + mu2 phi3 + r2 phi3^2 + <nu, phi4>_k + r3 |phi4|_k^2]   (S18)
 * with the corrections of alg.c section 1 to the paper's (18) (its r1
 * stands for r1 dt; the h-only terms are kept).
 *
 * Reduced formulation (section IV: "when |grad h0| <= gamma everywhere
 * the slack zeta and the constraints (11)-(13) and (16) are not
 * required"): unknowns q and p; h = f - dt Dq (eq. 8) by construction;
 *   L_red = Phi + sum_Act A [<nu, phi4>_k + r3 |phi4|_k^2].
 * It is the dual of the L2 projection of f onto {|grad h| <= gamma}
 * (docs/MATH.md 1), a convex problem, and the iteration below is then ALG2 /
 * ADMM, which converges for any r3 > 0.  On a steeper support it would
 * carve the support (h < h0), so it is refused there.
 * The support test: a cell is steeper than gamma when
 *   S_k = sqrt( max(gW^2, gE^2) + max(gS^2, gN^2) ),  g = G h0 on its
 * open faces, exceeds gamma: exact for a plane, and it sees a one-face
 * step that a centred average would halve.
 *
 * 2. Euler equations (test_sand.c checks them against finite differences
 *    of L)
 * -------------------------------------------------------------------
 * q step (19), (A1): L is quadratic in q, 1/2 q^T Aq q - bq^T q, with
 *   Aq = A { dt (1 + 2 r1 dt) D^T D + 2 r2 sum_k (a_k a_k^T + t_k t_k^T) + r3 W },
 *   bq = A { D^T [f - dt lam - 2 r1 dt (h - f)] - sum_k (mu1 + 2 r2 (gamma|p| + zeta)) a_k
 *            - sum_k mu2 t_k + sum_k (r3 p_k - nu_k / 2) },
 * a_k = (gW, gE, gS, gN)/2 on the faces of k (phi2 = a_k.q + ...), t_k =
 * (Gy, Gy, -Gx, -Gx)/2 (phi3 = t_k.q), W the number of ACTIVE cells beside
 * a face (each slot adds r3 to its face's diagonal).  Reduced: r1 = lam =
 * 0, no a, t terms.  Closed faces are identity rows with q = 0.
 *
 * h step (20), (A2), full only: L is quadratic in h on Act with
 *   Ah = A { 2 r1 I + 2 r2 sum_k (s_k s_k^T + u_k u_k^T) },
 *   bh = A { 2 r1 (f - dt Dq) - lam - sum_k (mu1 + 2 r2 c2_k) s_k - sum_k (mu2 + 2 r2 c3_k) u_k },
 * phi2_k = s_k.h + c2_k and phi3_k = u_k.h + c3_k split into their parts in
 * the ACTIVE heights and the rest; solved over h >= h0 by projected SOR.
 *
 * (p, zeta) step (21): p_k and zeta_k enter only the terms of cell k.
 * For fixed |p| = m, <nu, q - p> + r3 |q - p|^2 is least with p parallel
 * to P = 2 r3 q + nu, where it equals const - |P| m + r3 m^2; so
 *   F(m, z) = (gamma - |P|) m + r3 m^2 + mu1 (c + gamma m + z) + r2 (c + gamma m + z)^2,
 * c = <q, G h>_k, over m >= 0, z >= 0: a convex quadratic (Hessian
 * determinant 4 r2 r3 > 0) on a quadrant.  Its stationary point is
 *   m = (|P| - gamma) / (2 r3),   z = -c - gamma m - mu1 / (2 r2)
 * (the paper's "p >= 0, zeta >= 0" case).  When it lies outside, the
 * minimum is on an edge: on z = 0,
 *   m = max(0, [|P| - gamma (1 + mu1 + 2 r2 c)] / (2 (r3 + r2 gamma^2))),
 * on m = 0, z = max(0, -c - mu1 / (2 r2)); the lower F of the two wins.
 * The paper prints the edge formula with 1 - mu1, a factor 1/2 and
 * (r2 gamma^2 + 2 r3) (docs/MATH.md 5); test_sand.c checks every branch against
 * a brute-force minimization of F.  Reduced: F = (gamma - |P|) m + r3 m^2,
 * m = max(0, (|P| - gamma) / (2 r3)) (shrinkage).
 *
 * Multipliers (alg.c section 2: the natural step with r phi^2 penalties
 * is 2 r phi):  lam += 2 theta r1 phi1,  mu1 = max(0, mu1 + 2 theta r2 phi2),
 *   mu2 += 2 theta r2 phi3,  nu += 2 theta r3 phi4.
 *
 * 3. Scaling
 * ----------
 *   r1 = rho1 / dt,  r2_k = rho2 dt / (A S_k^2),  r3 = rho3 dt / sqrt(A |Omega|),
 * S_k = max(S_c, |G f|_k), S_c = max(gamma, RMS slope of h0).  r1 as in
 * alg.c.  r2 per cell: with one S_c, r2 (q.grad h)^2 at the slope of a
 * fresh source column (600 per cell on the 21-cell cone) made the q step
 * so stiff that the sand never left its cell; scaled by the cell's own
 * slope of f, the penalty weighs alike on every slope.  r3 weighs |q - p|^2
 * against the energy's curvature in q, which runs from about dt / |Omega|
 * (the domain-scale mode) to 2 dt / A (the grid scale, alg.c section 3);
 * ADMM's penalty is best near the geometric mean, dt / sqrt(A |Omega|)
 * (measured on the cone: rho3 in [1, 4] took the fewest sweeps on 41
 * cells, and with r3 = rho3 dt / A the best rho3 moved with the grid).
 * Then r3 is balanced every BALANCE_EVERY iterations (balance_r3) and
 * frozen after BALANCE_UNTIL; each step starts again from the scaled
 * value.  Under the similarity of alg.c section 3 every term scales alike.  lam is stored
 * in m/s and rescaled when dt changes; mu1, mu2, nu are per unit of
 * their constraint.  Chosen defaults (job: solver.r1..r3) were measured on
 * the cone and table tests (tests/unit/test_sand.c, README "Sand").
 *
 * 4. The iteration
 * ----------------
 * Reduced (ADMM): per outer iteration, q = argmin L_red (line SOR on the
 * screened grad-div system, the paper's alternating directions), then p
 * by shrinkage, then nu.  Full: per outer iteration, up to INNER_CYCLES
 * cycles of q (A1), h (A2, projected point SOR), (p, zeta) (21), until q
 * and h stop moving; then the four multipliers.
 *
 * 5. Stopping
 * -----------
 * Section IV's criterion with the square root, made dimensionless like
 * the water one (alg.c section 5):
 *   C = sqrt( sum_{Act+Out} |q^n - q^{n-1}|_k^2 / n_Omega ) / q_c,
 *   d_c = max(Qin dt / |Omega|, 1e-6 m), q_c = d_c sqrt(|Omega|) / dt.
 * It measures how little q moves, not how far q still is from its limit:
 * ADMM contracts linearly with a rate rho close to 1 (on the 41-cell cone
 * the pile was 2 % too high when C first fell below 1e-3, and C kept
 * falling), so a step also needs the remaining distance, estimated from
 * the rate over the last RATE_WINDOW iterations,
 *   R = C rho / (1 - rho),  rho = (C_n / C_{n-W})^(1/W)  (infinite when C grows),
 * to be <= tolerance.  Neither says whether the constraints hold
 * (docs/MATH.md 5), so a step also needs
 *   split residual  sqrt( sum_Act |q - p|_k^2 / n_Omega ) / q_c <= tolerance;
 *   repose residual max over sand cells (h - h0 > threshold, not next to a
 *     WALL) of (|Gbar h|_k - gamma) / gamma <= REPOSE_TOL, Gbar per axis the
 *     mean slope of the faces to sand neighbours and to lower bare ones (a
 *     cone's apex has one-sided slopes of opposite sign, the mean is the
 *     flank's; a bare support rising above the pile may be steeper);
 *     REPOSE_TOL says why 0.25;
 *   support residual max (h0 - h)^+ <= MASS_TOL d_c;
 *   full only: mass residual max |phi1| <= MASS_TOL d_c and downhill
 *     residual max over cells with flux above FLUX_TINY d_c dx / dt of
 *     phi2 without the slack, (<q, G h>_k + gamma |q|_k)^+ / (|q|_k max(|G h|_k, gamma)),
 *     <= DOWNHILL_TOL.
 */
#include "sand_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "repose/core/mac.h"
#include "repose/core/stencil.h"

enum { INNER_CYCLES = 20, INNER_SWEEPS = 50 };
#define INNER_TOL 1e-6
#define MASS_TOL 1e-4
#define FLUX_TINY 1e-3
#define DOWNHILL_TOL 1e-2
/* The repose residual is a discretization measure more than an iteration
 * one: converged piles stand 1 % over gamma on the flank of the 41-cell
 * cone, 3 % on the creases of a table's roof and 16 % on the diagonal of a
 * skirt four cells wide.  It rejects gross failures (a column standing in
 * its source cell), not those. */
#define REPOSE_TOL 0.25
/* RATE_WINDOW: iterations over which the contraction rate is measured.
 * BALANCE_UNTIL: r3 is frozen after that many iterations; ADMM converges
 * only with an eventually fixed penalty, and balancing all along made the
 * 44-cell table's roof-closing step cycle with residuals near 1e-3. */
enum { RATE_WINDOW = 10, BALANCE_EVERY = 10, BALANCE_UNTIL = 200 };
#define STILL 1e-3 /* of tolerance: C this small means q no longer moves */
#define BALANCE_RATIO 10.0
#define BALANCE_STEP 2.0
/* r3 stays within BALANCE_RANGE of its scaled value either way: a small r3
 * leaves the q step an ill-conditioned grad-div problem that a fixed number
 * of sweeps no longer solves, and inexact ADMM stalls */
#define BALANCE_RANGE 8.0
#define DEPTH_FLOOR_M 1e-6
#define SAND_THRESHOLD_M 1e-3

static int is_act(const rp_sand *s, size_t k) { return s->d->type[k] == RP_CELL_ACTIVE; }
static int face_open(const rp_sand *s, size_t fa) { return rp_mac_face_open(s->d, fa); }

/* ---- the one-point problem (21) ------------------------------------------ */

static double point_F(double gamma, double P, double c, double mu1, double r2, double r3,
                      double m, double z)
{
    double ph = c + gamma * m + z;
    return (gamma - P) * m + r3 * m * m + mu1 * ph + r2 * ph * ph;
}

int rp_sand_point(double gamma, double P, double c, double mu1, double r2, double r3, double *m,
                  double *z)
{
    double mi = (P - gamma) / (2.0 * r3);
    double zi = -c - gamma * mi - mu1 / (2.0 * r2);
    if (mi > 0.0 && zi > 0.0) {
        *m = mi;
        *z = zi;
        return 0;
    }
    double ma = fmax(0.0, (P - gamma * (1.0 + mu1 + 2.0 * r2 * c)) / (2.0 * (r3 + r2 * gamma * gamma)));
    double zb = fmax(0.0, -c - mu1 / (2.0 * r2));
    double Fa = point_F(gamma, P, c, mu1, r2, r3, ma, 0.0);
    double Fb = point_F(gamma, P, c, mu1, r2, r3, 0.0, zb);
    if (Fa <= Fb) {
        *m = ma;
        *z = 0.0;
        return ma > 0.0 ? 1 : 3;
    }
    *m = 0.0;
    *z = zb;
    return zb > 0.0 ? 2 : 3;
}

/* ---- per-cell geometry ----------------------------------------------------- */

/* The open faces of cell k = (i, j): indices, D coefficients and the mask. */
static int cell_open_faces(const rp_sand *s, size_t k, size_t cf[4], double dc[4], int open[4])
{
    const rp_grid *g = &s->d->g;
    rp_mac_cell_faces(g, (int)(k % (size_t)g->nx), (int)(k / (size_t)g->nx), cf, dc);
    int n = 0;
    for (int e = 0; e < 4; e++)
        n += open[e] = face_open(s, cf[e]);
    return n;
}

/* |x|_k^2 of the slots x[0..3] */
static double norm2(const double *x)
{
    return 0.5 * (x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3]);
}

/* Face values of a face array at cell k (0 on closed faces). */
static void at_cell(const rp_sand *s, const double *fv, size_t k, double out[4])
{
    size_t cf[4];
    double dc[4];
    int op[4];
    cell_open_faces(s, k, cf, dc, op);
    for (int e = 0; e < 4; e++)
        out[e] = op[e] ? fv[cf[e]] : 0.0;
}

static double support_slope_cell(const rp_sand *s, size_t k, const double *g0)
{
    double v[4];
    at_cell(s, g0, k, v);
    double ax = fmax(v[0] * v[0], v[1] * v[1]), ay = fmax(v[2] * v[2], v[3] * v[3]);
    return sqrt(ax + ay);
}

/* ---- creation ----------------------------------------------------------------- */

static rp_status check_params(const rp_sand_params *p, rp_error *err)
{
    if (!(p->gamma > 0.0 && isfinite(p->gamma)))
        return rp_fail(err, RP_ERR_JOB, "sand: gamma = tan(repose angle) must be > 0 (got %g)",
                       p->gamma);
    if (!(p->r1 > 0.0 && isfinite(p->r1)) || !(p->r2 > 0.0 && isfinite(p->r2)) ||
        !(p->r3 > 0.0 && isfinite(p->r3)))
        return rp_fail(err, RP_ERR_JOB, "sand: penalties r1, r2, r3 must be > 0 (got %g, %g, %g)",
                       p->r1, p->r2, p->r3);
    if (!(p->theta > 0.0 && p->theta <= 2.0))
        return rp_fail(err, RP_ERR_JOB, "sand: theta must be in (0, 2] (got %g)", p->theta);
    if (!(p->omega > 0.0 && p->omega < 2.0))
        return rp_fail(err, RP_ERR_JOB, "sand: omega must be in (0, 2) (got %g)", p->omega);
    if (!(p->tolerance > 0.0 && isfinite(p->tolerance)))
        return rp_fail(err, RP_ERR_JOB, "sand: tolerance must be > 0 (got %g)", p->tolerance);
    if (p->max_iterations < 1)
        return rp_fail(err, RP_ERR_JOB, "sand: max_iterations must be >= 1 (got %d)",
                       p->max_iterations);
    if (!(p->sand_threshold_m >= 0.0 && isfinite(p->sand_threshold_m)))
        return rp_fail(err, RP_ERR_JOB, "sand: threshold must be >= 0 m (got %g)",
                       p->sand_threshold_m);
    return RP_OK;
}

rp_status rp_sand_create(rp_sand **out, const rp_domain *d, const rp_sand_params *p,
                         rp_error *err)
{
    *out = NULL;
    rp_status st = check_params(p, err);
    if (st)
        return st;
    rp_sand *s = calloc(1, sizeof *s);
    if (!s)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the sand solver");
    const rp_grid *g = &d->g;
    s->d = d;
    s->p = *p;
    if (s->p.sand_threshold_m == 0.0)
        s->p.sand_threshold_m = SAND_THRESHOLD_M;
    s->nc = rp_ncells(g);
    s->nfx = rp_nfx(g);
    s->nf = rp_stencil_nfaces(g);
    s->area = g->dx * g->dy;
    size_t nc = s->nc, nf = s->nf;
    double **cellv[] = {&s->zeta, &s->lam, &s->mu1, &s->mu2, &s->f, &s->w, &s->r2k,
                        &s->h, &s->div, &s->th, &s->bh, &s->hlo};
    double **facev[] = {&s->q, &s->qbar, &s->g, &s->tq, &s->bq, &s->qlo, &s->qhi};
    int oom = 0;
    for (size_t v = 0; v < sizeof cellv / sizeof *cellv; v++)
        oom |= !(*cellv[v] = calloc(nc, sizeof(double)));
    for (size_t v = 0; v < sizeof facev / sizeof *facev; v++)
        oom |= !(*facev[v] = calloc(nf, sizeof(double)));
    oom |= !(s->pp = calloc(4 * nc, sizeof(double)));
    oom |= !(s->nu = calloc(4 * nc, sizeof(double)));
    oom |= !(s->pprev = calloc(4 * nc, sizeof(double)));
    s->ql_start = calloc(nf + 1, sizeof *s->ql_start);
    s->ql_idx = calloc(nf, sizeof *s->ql_idx);
    s->ql_member = calloc(nf, 1);
    oom |= !s->ql_start || !s->ql_idx || !s->ql_member;
    if (oom) {
        rp_sand_free(s);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the sand solver on %d x %d cells",
                       g->nx, g->ny);
    }
    /* The support: steep cells, the largest slope, S_c. */
    rp_stencil_grad(d, d->h0, s->g, s->g + s->nfx);
    double ss = 0.0;
    size_t ns = 0;
    for (size_t fa = 0; fa < nf; fa++)
        if (face_open(s, fa)) {
            ss += s->g[fa] * s->g[fa];
            ns++;
        }
    for (size_t k = 0; k < nc; k++)
        if (is_act(s, k)) {
            double sk = support_slope_cell(s, k, s->g);
            s->max_slope = fmax(s->max_slope, sk);
            s->n_steep += sk > p->gamma * (1.0 + 1e-9);
        }
    s->slope_c = fmax(p->gamma, ns ? sqrt(ss / (double)ns) : 0.0);
    if (s->p.formulation == RP_SAND_AUTO)
        s->p.formulation = s->n_steep ? RP_SAND_FULL : RP_SAND_REDUCED;
    else if (s->p.formulation == RP_SAND_REDUCED && s->n_steep) {
        size_t n_steep = s->n_steep;
        double max_slope = s->max_slope;
        rp_sand_free(s);
        return rp_fail(err, RP_ERR_JOB,
                       "sand: the reduced formulation needs |grad h0| <= gamma = %g everywhere, "
                       "but %zu cells are steeper (up to %g); use formulation: full or auto",
                       p->gamma, n_steep, max_slope);
    }
    s->full = s->p.formulation == RP_SAND_FULL || s->p.formulation == RP_SAND_OBSTACLE;
    s->downhill = s->p.formulation == RP_SAND_FULL;
    size_t maxline = (size_t)(g->nx > g->ny ? g->nx : g->ny) + 1;
    if ((st = rp_mac_q_pattern(d, &s->Aq, err)) ||
        (s->full && (st = rp_mac_h_pattern(d, &s->Ah, err))) ||
        (st = rp_inner_sor_create(&s->inner, maxline, err))) {
        rp_sand_free(s);
        return st;
    }
    rp_mac_q_bounds_lines(d, s->qlo, s->qhi, s->ql_start, s->ql_idx, s->ql_member, &s->qlines);
    for (size_t k = 0; k < nc; k++)
        s->hlo[k] = d->h0[k];
    s->omega_area = (double)(d->n_active + d->n_outlet) * s->area;
    *out = s;
    return RP_OK;
}

rp_sand_formulation rp_sand_formulation_used(const rp_sand *s) { return s->p.formulation; }

void rp_sand_support(const rp_sand *s, size_t *n_steep, double *max_slope)
{
    *n_steep = s->n_steep;
    *max_slope = s->max_slope;
}

void rp_sand_free(rp_sand *s)
{
    if (!s)
        return;
    double *v[] = {s->zeta, s->lam, s->mu1, s->mu2, s->f, s->w, s->r2k, s->h, s->div, s->th,
                   s->bh, s->hlo, s->q, s->qbar, s->g, s->tq, s->bq, s->qlo, s->qhi,
                   s->pp, s->nu, s->pprev};
    for (size_t i = 0; i < sizeof v / sizeof *v; i++)
        free(v[i]);
    free(s->ql_start);
    free(s->ql_idx);
    free(s->ql_member);
    rp_csr_free(&s->Aq);
    rp_csr_free(&s->Ah);
    rp_inner_destroy(s->inner);
    free(s);
}

/* ---- step data ------------------------------------------------------------------ */

rp_status rp_sand_prepare(rp_sand *s, double dt, const double *h_prev, const double *w,
                          rp_error *err)
{
    double qin;
    rp_status st = rp_mac_step_input(s->d, "sand", dt, h_prev, w, s->w, s->f, &qin, err);
    if (st)
        return st;
    const rp_domain *d = s->d;
    s->dt = dt;
    s->r1 = s->p.r1 / dt;
    s->r2 = s->p.r2 * dt / (s->area * s->slope_c * s->slope_c);
    /* per cell: the slope S_k of f where it is steeper than S_c (section 3) */
    rp_stencil_grad(d, s->f, s->g, s->g + s->nfx);
    for (size_t k = 0; k < s->nc; k++) {
        double gv[4];
        at_cell(s, s->g, k, gv);
        double sk = fmax(s->slope_c, sqrt(norm2(gv)));
        s->r2k[k] = s->p.r2 * dt / (s->area * sk * sk);
    }
    s->r3 = s->p.r3 * dt / (sqrt(s->area) * sqrt(s->omega_area));
    s->depth_c = fmax(qin * dt / s->omega_area, DEPTH_FLOOR_M);
    s->flux_c = s->depth_c * sqrt(s->omega_area) / dt;
    if (s->dt_prev > 0.0 && s->dt_prev != dt)
        for (size_t k = 0; k < s->nc; k++)
            s->lam[k] *= s->dt_prev / dt;
    s->dt_prev = dt;
    return RP_OK;
}

/* g = G h^, div = D q; in the reduced formulation h = f - dt Dq first. */
static void derive(rp_sand *s)
{
    const rp_domain *d = s->d;
    rp_stencil_div(&d->g, s->q, s->q + s->nfx, s->div);
    if (!s->full)
        for (size_t k = 0; k < s->nc; k++)
            s->h[k] = is_act(s, k) ? s->f[k] - s->dt * s->div[k] : d->h0[k];
    rp_stencil_grad(d, s->h, s->g, s->g + s->nfx);
}

/* The pieces of (S12)-(S14) at cell k from the current q, g, p. */
typedef struct {
    double q[4], g[4], p[4];
    double c;       /* <q, G h>_k */
    double phi3;    /* Qx Gy - Qy Gx */
    double pn;      /* |p|_k */
} cell_terms;

static void terms(const rp_sand *s, size_t k, cell_terms *t)
{
    at_cell(s, s->q, k, t->q);
    at_cell(s, s->g, k, t->g);
    memcpy(t->p, s->pp + 4 * k, sizeof t->p);
    t->c = 0.5 * (t->q[0] * t->g[0] + t->q[1] * t->g[1] + t->q[2] * t->g[2] + t->q[3] * t->g[3]);
    double Qx = 0.5 * (t->q[0] + t->q[1]), Qy = 0.5 * (t->q[2] + t->q[3]);
    double Gx = 0.5 * (t->g[0] + t->g[1]), Gy = 0.5 * (t->g[2] + t->g[3]);
    t->phi3 = Qx * Gy - Qy * Gx;
    t->pn = sqrt(norm2(t->p));
}

/* ---- the Lagrangian (S18) ---------------------------------------------------------- */

double rp_sand_lagrangian(rp_sand *s)
{
    const rp_domain *d = s->d;
    derive(s);
    const double A = s->area, dt = s->dt, gam = s->p.gamma;
    double L = 0.0;
    for (size_t k = 0; k < s->nc; k++) {
        if (d->type[k] == RP_CELL_WALL)
            continue;
        L -= A * s->f[k] * s->div[k];
        if (!is_act(s, k))
            continue;
        cell_terms t;
        terms(s, k, &t);
        double e = 0.5 * dt * s->div[k] * s->div[k] + gam * t.pn;
        double p4[4], n4 = 0.0;
        for (int e4 = 0; e4 < 4; e4++) {
            p4[e4] = t.q[e4] - t.p[e4];
            n4 += 0.5 * s->nu[4 * k + e4] * p4[e4];
        }
        e += n4 + s->r3 * norm2(p4);
        if (s->full) {
            double p1 = s->h[k] - s->f[k] + dt * s->div[k];
            double p2 = t.c + gam * t.pn + s->zeta[k];
            e += s->lam[k] * p1 + s->r1 * p1 * p1;
            if (s->downhill)
                e += s->mu1[k] * p2 + s->r2k[k] * p2 * p2 + s->mu2[k] * t.phi3 +
                     s->r2k[k] * t.phi3 * t.phi3;
        }
        L += A * e;
    }
    return L;
}

/* ---- assembly -------------------------------------------------------------------------- */

rp_status rp_sand_assemble_q(rp_sand *s, rp_error *err)
{
    const rp_domain *d = s->d;
    const double A = s->area, dt = s->dt, r1 = s->full ? s->r1 : 0.0, r3 = s->r3;
    const double gam = s->p.gamma;
    rp_csr *M = &s->Aq;
    double *b = s->bq;
    int miss = 0;
    derive(s);
    rp_csr_zero(M);
    memset(b, 0, s->nf * sizeof *b);
    for (size_t k = 0; k < s->nc; k++) {
        if (d->type[k] == RP_CELL_WALL)
            continue;
        size_t cf[4], e[4];
        double dc[4], de[4], ae[4], te[4];
        int op[4], n = 0, slot[4];
        cell_open_faces(s, k, cf, dc, op);
        cell_terms t;
        if (is_act(s, k))
            terms(s, k, &t);
        for (int u = 0; u < 4; u++)
            if (op[u]) {
                e[n] = cf[u];
                de[n] = dc[u];
                slot[n] = u;
                if (is_act(s, k)) {
                    double Gx = 0.5 * (t.g[0] + t.g[1]), Gy = 0.5 * (t.g[2] + t.g[3]);
                    ae[n] = 0.5 * t.g[u];
                    te[n] = u < 2 ? 0.5 * Gy : -0.5 * Gx;
                }
                n++;
            }
        if (!is_act(s, k)) { /* outlet: -A h0 Dq in (S10) */
            for (int u = 0; u < n; u++)
                b[e[u]] += A * s->f[k] * de[u];
            continue;
        }
        miss |= rp_mac_add_outer(M, n, e, de, A * dt * (1.0 + 2.0 * r1 * dt));
        double c = s->f[k];
        if (s->full)
            c += -dt * s->lam[k] - 2.0 * r1 * dt * (s->h[k] - s->f[k]);
        for (int u = 0; u < n; u++)
            b[e[u]] += A * c * de[u];
        if (s->downhill) {
            const double r2 = s->r2k[k];
            miss |= rp_mac_add_outer(M, n, e, ae, 2.0 * A * r2);
            miss |= rp_mac_add_outer(M, n, e, te, 2.0 * A * r2);
            double c2 = gam * t.pn + s->zeta[k];
            for (int u = 0; u < n; u++)
                b[e[u]] -= A * ((s->mu1[k] + 2.0 * r2 * c2) * ae[u] + s->mu2[k] * te[u]);
        }
        for (int u = 0; u < n; u++) {
            miss |= rp_csr_add(M, e[u], e[u], A * r3);
            b[e[u]] += A * (r3 * s->pp[4 * k + slot[u]] - 0.5 * s->nu[4 * k + slot[u]]);
        }
    }
    for (size_t fa = 0; fa < s->nf; fa++)
        if (!face_open(s, fa)) {
            M->val[M->diag[fa]] = 1.0;
            b[fa] = 0.0;
        }
    if (miss)
        return rp_fail(err, RP_ERR_INTERNAL, "sand: q-step entry outside its sparse pattern");
    return RP_OK;
}

/* Append (cell, coefficient), merging repeats. */
static void push_term(size_t *idx, double *c, int *n, size_t cell, double v)
{
    for (int u = 0; u < *n; u++)
        if (idx[u] == cell) {
            c[u] += v;
            return;
        }
    idx[*n] = cell;
    c[*n] = v;
    (*n)++;
}

/* Add the square of a constraint linear in the heights, sum_u cc[u]
 * h[cell[u]] + c0, weighted by 2 A r2, with multiplier mu: ACTIVE cells
 * go to the matrix, the others (fixed h0) to the constant. */
static int add_height_constraint(rp_sand *s, const size_t *cell, const double *cc, int nc,
                                 double c0, double mu, double r2)
{
    const rp_domain *d = s->d;
    size_t idx[5] = {0};
    double t[5] = {0};
    int n = 0;
    for (int u = 0; u < nc; u++) {
        if (is_act(s, cell[u])) {
            idx[n] = cell[u];
            t[n++] = cc[u];
        } else {
            c0 += cc[u] * d->h0[cell[u]];
        }
    }
    int miss = rp_mac_add_outer(&s->Ah, n, idx, t, 2.0 * s->area * r2);
    for (int u = 0; u < n; u++)
        s->bh[idx[u]] -= s->area * (mu + 2.0 * r2 * c0) * t[u];
    return miss;
}

rp_status rp_sand_assemble_h(rp_sand *s, rp_error *err)
{
    const rp_domain *d = s->d;
    const rp_grid *g = &d->g;
    const double A = s->area, dt = s->dt, r1 = s->r1, gam = s->p.gamma;
    rp_csr *M = &s->Ah;
    double *b = s->bh;
    int miss = 0;
    derive(s);
    rp_csr_zero(M);
    for (size_t k = 0; k < s->nc; k++) {
        if (is_act(s, k)) {
            M->val[M->diag[k]] += 2.0 * A * r1;
            b[k] = A * (2.0 * r1 * (s->f[k] - dt * s->div[k]) - s->lam[k]);
        } else {
            M->val[M->diag[k]] = 1.0;
            b[k] = d->h0[k];
        }
    }
    for (size_t k = 0; s->downhill && k < s->nc; k++) {
        if (!is_act(s, k))
            continue;
        size_t cf[4];
        double dc[4];
        int op[4];
        cell_open_faces(s, k, cf, dc, op);
        cell_terms t;
        terms(s, k, &t);
        const size_t nb[4] = {k - 1, k + 1, k - (size_t)g->nx, k + (size_t)g->nx};
        /* face u's gradient: W/S (h_k - h_nb)/delta, E/N (h_nb - h_k)/delta;
         * |dc| = 1/delta, sign(dc) = +1 on E/N */
        double Qx = 0.5 * (t.q[0] + t.q[1]), Qy = 0.5 * (t.q[2] + t.q[3]);
        size_t cell2[5], cell3[5];
        double c2c[5], c3c[5];
        int n2 = 0, n3 = 0;
        for (int u = 0; u < 4; u++) {
            if (!op[u])
                continue;
            double inv = fabs(dc[u]), sg = dc[u] > 0.0 ? 1.0 : -1.0;
            /* g_u = sg * inv * (h_nb - h_k) */
            double w2 = 0.5 * t.q[u];                 /* phi2: <q, g>_k */
            double w3 = u < 2 ? -0.5 * Qy : 0.5 * Qx; /* phi3: Qx Gy - Qy Gx */
            push_term(cell2, c2c, &n2, nb[u], w2 * sg * inv);
            push_term(cell2, c2c, &n2, k, -w2 * sg * inv);
            push_term(cell3, c3c, &n3, nb[u], w3 * sg * inv);
            push_term(cell3, c3c, &n3, k, -w3 * sg * inv);
        }
        miss |= add_height_constraint(s, cell2, c2c, n2, gam * t.pn + s->zeta[k], s->mu1[k],
                                      s->r2k[k]);
        miss |= add_height_constraint(s, cell3, c3c, n3, 0.0, s->mu2[k], s->r2k[k]);
    }
    if (miss)
        return rp_fail(err, RP_ERR_INTERNAL, "sand: h-step entry outside its sparse pattern");
    return RP_OK;
}

void rp_sand_update_pz(rp_sand *s)
{
    derive(s);
    const double gam = s->p.gamma, r3 = s->r3;
    for (size_t k = 0; k < s->nc; k++) {
        double *p = s->pp + 4 * k;
        if (!is_act(s, k)) {
            memset(p, 0, 4 * sizeof *p);
            continue;
        }
        cell_terms t;
        terms(s, k, &t);
        double P[4];
        for (int u = 0; u < 4; u++)
            P[u] = 2.0 * r3 * t.q[u] + s->nu[4 * k + u];
        double Pn = sqrt(norm2(P)), m, z = 0.0;
        if (s->downhill)
            rp_sand_point(gam, Pn, t.c, s->mu1[k], s->r2k[k], r3, &m, &z);
        else
            m = fmax(0.0, (Pn - gam) / (2.0 * r3));
        for (int u = 0; u < 4; u++)
            p[u] = Pn > 0.0 ? m * P[u] / Pn : 0.0;
        s->zeta[k] = z;
    }
}

/* The multiplier step; leaves g and div current for measure. */
static void update_multipliers(rp_sand *s)
{
    const double th = s->p.theta, gam = s->p.gamma;
    derive(s);
    for (size_t k = 0; k < s->nc; k++) {
        if (!is_act(s, k))
            continue;
        cell_terms t;
        terms(s, k, &t);
        for (int u = 0; u < 4; u++)
            s->nu[4 * k + u] += 2.0 * th * s->r3 * (t.q[u] - t.p[u]);
        if (s->full) {
            double p1 = s->h[k] - s->f[k] + s->dt * s->div[k];
            s->lam[k] += 2.0 * th * s->r1 * p1;
            if (!s->downhill)
                continue;
            s->mu1[k] = fmax(0.0, s->mu1[k] + 2.0 * th * s->r2k[k] * (t.c + gam * t.pn + s->zeta[k]));
            s->mu2[k] += 2.0 * th * s->r2k[k] * t.phi3;
        }
    }
}

/* ---- criterion and residuals (section 5) -------------------------------------- */

typedef struct {
    double crit, remaining, split, repose, below, mass, downhill;
} residuals;

static int next_to_wall(const rp_sand *s, size_t k)
{
    const rp_grid *g = &s->d->g;
    int i = (int)(k % (size_t)g->nx), j = (int)(k / (size_t)g->nx);
    const int di[4] = {-1, 1, 0, 0}, dj[4] = {0, 0, -1, 1};
    for (int u = 0; u < 4; u++) {
        int ii = i + di[u], jj = j + dj[u];
        if (ii < 0 || jj < 0 || ii >= g->nx || jj >= g->ny ||
            s->d->type[rp_idx(g, ii, jj)] == RP_CELL_WALL)
            return 1;
    }
    return 0;
}

/* |grad h| of the pile at sand cell k: per axis the mean of the face
 * slopes to sand neighbours and to lower bare ones (a cliff at the pile's
 * edge counts; a bare support rising above the pile, steeper than gamma
 * by right, does not). */
static double pile_slope(const rp_sand *s, size_t k, const cell_terms *t)
{
    const rp_grid *gr = &s->d->g;
    const size_t nb[4] = {k - 1, k + 1, k - (size_t)gr->nx, k + (size_t)gr->nx};
    double G[2] = {0.0, 0.0};
    for (int ax = 0; ax < 2; ax++) {
        double sum = 0.0;
        int cnt = 0;
        for (int u = 2 * ax; u < 2 * ax + 2; u++) {
            if (t->g[u] == 0.0)
                continue; /* closed, or level */
            size_t m = nb[u];
            int sand = s->h[m] - s->d->h0[m] > s->p.sand_threshold_m;
            if (sand || s->h[m] < s->h[k]) {
                sum += t->g[u];
                cnt++;
            }
        }
        G[ax] = cnt ? sum / cnt : 0.0;
    }
    return sqrt(G[0] * G[0] + G[1] * G[1]);
}

/* The residuals of section 5 at the current state; g and div must be
 * current (update_multipliers leaves them so). */
static void measure(rp_sand *s, residuals *r)
{
    const rp_domain *d = s->d;
    const double gam = s->p.gamma, thr = s->p.sand_threshold_m;
    const double qtiny = FLUX_TINY * s->depth_c * fmin(d->g.dx, d->g.dy) / s->dt;
    double sq = 0.0, s4 = 0.0;
    size_t nomega = 0;
    memset(r, 0, sizeof *r);
    for (size_t k = 0; k < s->nc; k++) {
        if (d->type[k] == RP_CELL_WALL)
            continue;
        nomega++;
        double dq[4], qb[4], qk[4];
        at_cell(s, s->q, k, qk);
        at_cell(s, s->qbar, k, qb);
        for (int u = 0; u < 4; u++)
            dq[u] = qk[u] - qb[u];
        sq += norm2(dq);
        if (!is_act(s, k))
            continue;
        cell_terms t;
        terms(s, k, &t);
        double p4[4];
        for (int u = 0; u < 4; u++)
            p4[u] = t.q[u] - t.p[u];
        s4 += norm2(p4);
        r->below = fmax(r->below, d->h0[k] - s->h[k]);
        if (s->h[k] - d->h0[k] > thr && !next_to_wall(s, k))
            r->repose = fmax(r->repose, (pile_slope(s, k, &t) - gam) / gam);
        if (s->full) {
            r->mass = fmax(r->mass, fabs(s->h[k] - s->f[k] + s->dt * s->div[k]));
            double qn = sqrt(norm2(t.q)), gn = sqrt(norm2(t.g));
            if (s->downhill && qn > qtiny)
                r->downhill = fmax(r->downhill, fmax(0.0, t.c + gam * qn) / (qn * fmax(gn, gam)));
        }
    }
    r->crit = sqrt(sq / (double)nomega) / s->flux_c;
    r->split = sqrt(s4 / (double)nomega) / s->flux_c;
}

/* Residual balancing (Boyd et al., Found. Trends Mach. Learn. 3 (2011),
 * section 3.4.1): the split penalty r3 sets how ADMM trades the primal
 * residual |q - p| against the dual one 2 r3 |p - p_prev|; when one
 * exceeds BALANCE_RATIO times the other, r3 moves by BALANCE_STEP toward
 * balance, within BALANCE_RANGE of its scaled value.  nu is kept (it is
 * the unscaled multiplier), so the iteration stays ADMM with a varying
 * penalty. */
static void balance_r3(rp_sand *s, const residuals *r)
{
    double sd = 0.0;
    size_t nomega = 0;
    for (size_t k = 0; k < s->nc; k++) {
        if (s->d->type[k] == RP_CELL_WALL)
            continue;
        nomega++;
        double dp[4];
        for (int u = 0; u < 4; u++)
            dp[u] = s->pp[4 * k + u] - s->pprev[4 * k + u];
        sd += norm2(dp);
    }
    /* both relative: flux in q_c, multiplier change in gamma */
    double dual = 2.0 * s->r3 * sqrt(sd / (double)nomega) / s->p.gamma;
    double primal = r->split;
    double base = s->p.r3 * s->dt / (sqrt(s->area) * sqrt(s->omega_area));
    if (primal > BALANCE_RATIO * dual && s->r3 < BALANCE_RANGE * base)
        s->r3 *= BALANCE_STEP;
    else if (dual > BALANCE_RATIO * primal && s->r3 > base / BALANCE_RANGE)
        s->r3 /= BALANCE_STEP;
}

static int passes(const rp_sand *s, const residuals *r)
{
    return r->crit <= s->p.tolerance && r->remaining <= s->p.tolerance &&
           r->split <= s->p.tolerance && r->repose <= REPOSE_TOL &&
           r->below <= MASS_TOL * s->depth_c && r->mass <= MASS_TOL * s->depth_c &&
           r->downhill <= DOWNHILL_TOL;
}

static void reset_state(rp_sand *s)
{
    memset(s->q, 0, s->nf * sizeof *s->q);
    memset(s->pp, 0, 4 * s->nc * sizeof *s->pp);
    memset(s->nu, 0, 4 * s->nc * sizeof *s->nu);
    double *cv[] = {s->zeta, s->lam, s->mu1, s->mu2};
    for (int v = 0; v < 4; v++)
        memset(cv[v], 0, s->nc * sizeof(double));
    s->dt_prev = 0.0;
}

/* ---- one step ------------------------------------------------------------------------ */

rp_status rp_sand_step(rp_sand *s, double dt_s, const double *h_prev, const double *w_m_per_s,
                       double *h, double *qx, double *qy, rp_step_report *rep, rp_error *err)
{
    const rp_domain *d = s->d;
    memset(rep, 0, sizeof *rep);
    rp_status st = rp_sand_prepare(s, dt_s, h_prev, w_m_per_s, err);
    if (st)
        return st;
    rp_stencil_div(&d->g, s->q, s->q + s->nfx, s->div);
    for (size_t k = 0; k < s->nc; k++)
        s->h[k] = is_act(s, k) ? fmax(d->h0[k], s->f[k] - dt_s * s->div[k]) : d->h0[k];

    const rp_inner_control cq = {INNER_SWEEPS, INNER_TOL * s->flux_c, s->p.omega};
    const rp_inner_control ch = {INNER_SWEEPS, INNER_TOL * s->depth_c, s->p.omega};
    const rp_inner_problem pq = {&s->Aq, s->bq, s->qlo, s->qhi, &s->qlines, &d->g, RP_INNER_FACES};
    const rp_inner_problem ph = {&s->Ah, s->bh, s->hlo, NULL, NULL, &d->g, RP_INNER_CELLS};
    residuals res = {INFINITY, INFINITY, INFINITY, INFINITY, INFINITY, INFINITY, INFINITY};
    double hist[RATE_WINDOW + 1];
    int n;
    for (n = 1; n <= s->p.max_iterations; n++) {
        memcpy(s->qbar, s->q, s->nf * sizeof *s->q);
        memcpy(s->pprev, s->pp, 4 * s->nc * sizeof *s->pp);
        int cycles = s->full ? INNER_CYCLES : 1;
        for (int cyc = 0; cyc < cycles; cyc++) {
            rp_inner_result r;
            memcpy(s->tq, s->q, s->nf * sizeof *s->q);
            memcpy(s->th, s->h, s->nc * sizeof *s->h);
            if ((st = rp_sand_assemble_q(s, err)) ||
                (st = rp_inner_solve(s->inner, &pq, &cq, s->q, &r, err)))
                return st;
            rep->inner_iterations += r.sweeps;
            if (s->full) {
                if ((st = rp_sand_assemble_h(s, err)) ||
                    (st = rp_inner_solve(s->inner, &ph, &ch, s->h, &r, err)))
                    return st;
                rep->inner_iterations += r.sweeps;
            }
            rp_sand_update_pz(s);
            if (!(rp_mac_max_change(s->q, s->tq, s->nf) > INNER_TOL * s->flux_c) &&
                !(rp_mac_max_change(s->h, s->th, s->nc) > INNER_TOL * s->depth_c))
                break;
        }
        update_multipliers(s);
        if (!rp_mac_all_finite(s->q, s->nf) || !rp_mac_all_finite(s->h, s->nc) ||
            !rp_mac_all_finite(s->pp, 4 * s->nc) || !rp_mac_all_finite(s->nu, 4 * s->nc) ||
            !rp_mac_all_finite(s->lam, s->nc) || !rp_mac_all_finite(s->mu1, s->nc) ||
            !rp_mac_all_finite(s->mu2, s->nc) || !rp_mac_all_finite(s->zeta, s->nc)) {
            rep->iterations = n;
            rep->nonfinite = 1;
            rep->nonfinite_iteration = n;
            memcpy(h, h_prev, s->nc * sizeof *h);
            memset(qx, 0, s->nfx * sizeof *qx);
            memset(qy, 0, (s->nf - s->nfx) * sizeof *qy);
            reset_state(s);
            return rp_fail(err, RP_ERR_NUMERIC, "sand step: NaN or Inf at outer iteration %d", n);
        }
        measure(s, &res);
        if (n % BALANCE_EVERY == 0 && n <= BALANCE_UNTIL)
            balance_r3(s, &res);
        /* how far the iterates still have to go: C rho / (1 - rho), rho the
         * contraction per iteration over the last RATE_WINDOW (section 5) */
        hist[n % (RATE_WINDOW + 1)] = res.crit;
        res.remaining = INFINITY;
        if (n > RATE_WINDOW) {
            double old = hist[(n - RATE_WINDOW) % (RATE_WINDOW + 1)];
            double rho = old > 0.0 ? pow(res.crit / old, 1.0 / RATE_WINDOW) : 0.0;
            if (rho < 1.0)
                res.remaining = res.crit * rho / (1.0 - rho);
        }
        /* iterates that have stopped moving (round-off) have no rate */
        if (res.crit <= STILL * s->p.tolerance)
            res.remaining = res.crit;
        if (passes(s, &res)) {
            rep->converged = 1;
            break;
        }
    }
    rep->iterations = n > s->p.max_iterations ? s->p.max_iterations : n;
    rep->criterion = res.crit;
    rep->mass_residual_m = s->full ? res.mass : 0.0;
    rep->downhill_residual = res.downhill;
    rep->repose_residual = res.repose;
    rep->split_residual = res.split;
    rep->volume_out_m3 = rp_mac_volume_out(d, s->q, s->w, s->dt);
    for (size_t k = 0; k < s->nc; k++)
        h[k] = d->type[k] == RP_CELL_WALL ? h_prev[k] : s->h[k];
    memcpy(qx, s->q, s->nfx * sizeof *qx);
    memcpy(qy, s->q + s->nfx, (s->nf - s->nfx) * sizeof *qy);
    return RP_OK;
}

/* ---- the warm start as a flat array ---------------------------------------------------- */

size_t rp_sand_state_size(const rp_sand *s) { return s->nf + 8 * s->nc + 4 * s->nc + 1; }

void rp_sand_state_get(const rp_sand *s, double *x)
{
    size_t o = 0;
    memcpy(x + o, s->q, s->nf * sizeof *x), o += s->nf;
    memcpy(x + o, s->pp, 4 * s->nc * sizeof *x), o += 4 * s->nc;
    memcpy(x + o, s->nu, 4 * s->nc * sizeof *x), o += 4 * s->nc;
    const double *cv[] = {s->zeta, s->lam, s->mu1, s->mu2};
    for (int v = 0; v < 4; v++)
        memcpy(x + o, cv[v], s->nc * sizeof *x), o += s->nc;
    x[o] = s->dt_prev;
}

rp_status rp_sand_state_set(rp_sand *s, const double *x, rp_error *err)
{
    size_t n = rp_sand_state_size(s);
    for (size_t i = 0; i < n; i++)
        if (!isfinite(x[i]))
            return rp_fail(err, RP_ERR_INPUT, "sand state: value %zu of %zu is not finite", i, n);
    size_t o = s->nf + 8 * s->nc;
    for (size_t i = 0; i < s->nc; i++)
        if (x[o + i] < 0.0 || x[o + 2 * s->nc + i] < 0.0)
            return rp_fail(err, RP_ERR_INPUT, "sand state: negative slack or multiplier at %zu", i);
    if (x[n - 1] < 0.0)
        return rp_fail(err, RP_ERR_INPUT, "sand state: negative time step %g s", x[n - 1]);
    o = 0;
    memcpy(s->q, x + o, s->nf * sizeof *x), o += s->nf;
    memcpy(s->pp, x + o, 4 * s->nc * sizeof *x), o += 4 * s->nc;
    memcpy(s->nu, x + o, 4 * s->nc * sizeof *x), o += 4 * s->nc;
    double *cv[] = {s->zeta, s->lam, s->mu1, s->mu2};
    for (int v = 0; v < 4; v++)
        memcpy(cv[v], x + o, s->nc * sizeof *x), o += s->nc;
    s->dt_prev = x[o];
    rp_stencil_mask(s->d, s->q, s->q + s->nfx);
    return RP_OK;
}
