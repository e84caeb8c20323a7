/* test_alg.c - the alg method (seed's augmented Lagrangian, gamma = 0).
 *
 * White-box checks of the discrete Lagrangian of alg.c (its Euler
 * equations against finite differences, the zeta step against brute
 * force), then the exact solutions of docs/MATH.md section 2: a closed bowl
 * fills to the discrete lake level, flat; two basins joined by a sill
 * fill and spill.  The figures (iterations, residuals, errors) are
 * printed, so the log records how the method did, not only that it
 * passed.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../../src/solve/alg_internal.h"
#include "repose/solve/direct.h"
#include "repose/core/stencil.h"

static double urand(unsigned *s)
{
    *s = *s * 1103515245u + 12345u;
    return (double)((*s >> 8) & 0xffffff) / 16777216.0;
}

/* Re-apply the open-face rule of grid.h after changing cell types. */
static void reopen_faces(rp_domain *d)
{
    const rp_grid *g = &d->g;
    memset(d->open_fx, 0, rp_nfx(g));
    memset(d->open_fy, 0, rp_nfy(g));
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            uint8_t b = d->type[rp_idx(g, i, j)];
            if (i > 0) {
                uint8_t a = d->type[rp_idx(g, i - 1, j)];
                d->open_fx[rp_fx(g, i, j)] = a != RP_CELL_WALL && b != RP_CELL_WALL &&
                                             !(a == RP_CELL_OUTLET && b == RP_CELL_OUTLET);
            }
            if (j > 0) {
                uint8_t a = d->type[rp_idx(g, i, j - 1)];
                d->open_fy[rp_fy(g, i, j)] = a != RP_CELL_WALL && b != RP_CELL_WALL &&
                                             !(a == RP_CELL_OUTLET && b == RP_CELL_OUTLET);
            }
        }
    d->n_active = d->n_outlet = d->n_wall = 0;
    for (size_t k = 0; k < rp_ncells(g); k++) {
        if (d->type[k] == RP_CELL_ACTIVE) d->n_active++;
        else if (d->type[k] == RP_CELL_OUTLET) d->n_outlet++;
        else d->n_wall++;
    }
}

static int face_is_open(const rp_domain *d, size_t fa)
{
    size_t nfx = rp_nfx(&d->g);
    return fa < nfx ? d->open_fx[fa] : d->open_fy[fa - nfx];
}

/* The paper's parameters as the job passes them, with the penalties this
 * file recommends (alg.c, section 3). */
static rp_alg_params params(double r1, double r2, int max_it)
{
    rp_alg_params p = {r1, r2, 4.0, 0.075, 1.0, 1.4, 1e-3, max_it, 0.0};
    return p;
}

/* ---- 1. Euler equations vs finite differences of L --------------------- */

/* 5 x 4 cells of 3 x 2 m, random support; one WALL (nodata), three OUTLET
 * cells (one of them interior), random q, h, zeta, multipliers. */
static void test_euler_equations_match_finite_differences(void **state)
{
    (void)state;
    rp_grid g = {5, 4, 3.0, 2.0};
    double dem[20];
    uint8_t valid[20];
    unsigned s = 7;
    for (size_t k = 0; k < 20; k++) {
        dem[k] = 2.0 * urand(&s);
        valid[k] = 1;
    }
    valid[rp_idx(&g, 2, 1)] = 0;
    rp_domain d;
    rp_error err;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 0, 0, &err), RP_OK);
    d.type[rp_idx(&g, 0, 0)] = RP_CELL_OUTLET;
    d.type[rp_idx(&g, 4, 1)] = RP_CELL_OUTLET;
    d.type[rp_idx(&g, 1, 2)] = RP_CELL_OUTLET;
    reopen_faces(&d);
    assert_true(d.n_wall == 1 && d.n_outlet == 3);

    rp_alg_params p = params(4.0, 4.0, 10);
    rp_alg *a;
    assert_int_equal(rp_alg_create(&a, &d, &p, &err), RP_OK);
    double hp[20], w[20];
    for (size_t k = 0; k < 20; k++) {
        hp[k] = d.h0[k] + 0.5 * urand(&s);
        w[k] = 1e-4 * urand(&s);
    }
    assert_int_equal(rp_alg_prepare(a, 30.0, hp, w, &err), RP_OK);
    for (size_t f = 0; f < a->nf; f++) {
        int o = face_is_open(&d, f);
        a->q[f] = o ? 0.1 * (urand(&s) - 0.5) : 0.0;
        a->qbar[f] = o ? 0.1 * (urand(&s) - 0.5) : 0.0;
        a->zeta[f] = o ? 0.01 * urand(&s) : 0.0;
        a->mu1[f] = urand(&s);
    }
    for (size_t k = 0; k < 20; k++) {
        a->h[k] = d.type[k] == RP_CELL_ACTIVE ? d.h0[k] + urand(&s) : d.h0[k];
        a->lam[k] = urand(&s) - 0.5;
        a->mu2[k] = urand(&s) - 0.5;
    }

    /* dL/dq = Aq q - bq on open faces */
    double gq[80], gh[20];
    assert_int_equal(rp_alg_assemble_q(a, &err), RP_OK);
    rp_csr_apply(&a->Aq, a->q, gq);
    double worst_q = 0.0;
    int nq = 0;
    for (size_t f = 0; f < a->nf; f++) {
        if (!face_is_open(&d, f))
            continue;
        double q0 = a->q[f], e = 1e-4 * fmax(1e-3, fabs(q0));
        a->q[f] = q0 + e;
        double lp = rp_alg_lagrangian(a);
        a->q[f] = q0 - e;
        double lm = rp_alg_lagrangian(a);
        a->q[f] = q0;
        double fd = (lp - lm) / (2.0 * e), an = gq[f] - a->bq[f];
        worst_q = fmax(worst_q, fabs(fd - an) / fmax(fabs(fd), 1e-8));
        nq++;
    }
    /* dL/dh = Ah h - bh on ACTIVE cells */
    assert_int_equal(rp_alg_assemble_h(a, &err), RP_OK);
    rp_csr_apply(&a->Ah, a->h, gh);
    double worst_h = 0.0;
    int nh = 0;
    for (size_t k = 0; k < 20; k++) {
        if (d.type[k] != RP_CELL_ACTIVE)
            continue;
        double h0 = a->h[k], e = 1e-5;
        a->h[k] = h0 + e;
        double lp = rp_alg_lagrangian(a);
        a->h[k] = h0 - e;
        double lm = rp_alg_lagrangian(a);
        a->h[k] = h0;
        double fd = (lp - lm) / (2.0 * e), an = gh[k] - a->bh[k];
        worst_h = fmax(worst_h, fabs(fd - an) / fmax(fabs(fd), 1e-8));
        nh++;
    }
    print_message("FD check: %d faces, max rel err dL/dq %.2e; %d cells, dL/dh %.2e\n", nq,
                  worst_q, nh, worst_h);
    assert_true(nq > 20 && nh == 16);
    assert_true(worst_q < 1e-6);
    assert_true(worst_h < 1e-6);
    rp_alg_free(a);
    rp_domain_free(&d);
}

/* ---- 2. zeta step vs brute force ----------------------------------------- */

static void test_zeta_update_is_the_constrained_minimizer(void **state)
{
    (void)state;
    rp_grid g = {4, 3, 10.0, 7.0};
    double dem[12];
    uint8_t valid[12];
    unsigned s = 11;
    for (size_t k = 0; k < 12; k++) {
        dem[k] = urand(&s);
        valid[k] = 1;
    }
    rp_domain d;
    rp_error err;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 0, 0, &err), RP_OK);
    rp_alg_params p = params(4.0, 4.0, 10);
    rp_alg *a;
    assert_int_equal(rp_alg_create(&a, &d, &p, &err), RP_OK);
    double hp[12], w[12];
    for (size_t k = 0; k < 12; k++) {
        hp[k] = d.h0[k] + urand(&s);
        w[k] = 1e-5;
    }
    assert_int_equal(rp_alg_prepare(a, 600.0, hp, w, &err), RP_OK);
    for (size_t k = 0; k < 12; k++)
        a->h[k] = hp[k];
    for (size_t f = 0; f < a->nf; f++)
        if (face_is_open(&d, f)) {
            a->q[f] = 1e-3 * (urand(&s) - 0.5);
            a->mu1[f] = 0.05 * urand(&s);
        }
    rp_alg_update_zeta(a);
    int clipped = 0, inside = 0;
    for (size_t f = 0; f < a->nf; f++) {
        if (!face_is_open(&d, f))
            continue;
        double zc = a->zeta[f], qg = fabs(a->q[f] * a->g[f]);
        /* L is convex in zeta_f: sample [0, Z] densely, then refine by
         * golden section on the best bracket. */
        double Z = 4.0 * (qg + a->mu1[f] / (2.0 * a->r2)) + 1e-12;
        double best = INFINITY, zb = 0.0;
        for (int t = 0; t <= 4000; t++) {
            a->zeta[f] = Z * t / 4000.0;
            double L = rp_alg_lagrangian(a);
            if (L < best) {
                best = L;
                zb = a->zeta[f];
            }
        }
        double lo = fmax(0.0, zb - Z / 4000.0), hi = zb + Z / 4000.0;
        const double gr = 0.5 * (sqrt(5.0) - 1.0);
        for (int t = 0; t < 80; t++) {
            double x1 = hi - gr * (hi - lo), x2 = lo + gr * (hi - lo);
            a->zeta[f] = x1;
            double l1 = rp_alg_lagrangian(a);
            a->zeta[f] = x2;
            double l2 = rp_alg_lagrangian(a);
            if (l1 < l2)
                hi = x2;
            else
                lo = x1;
        }
        zb = 0.5 * (lo + hi);
        if (zb < 1e-3 * Z / 4000.0)
            zb = 0.0;
        a->zeta[f] = zc;
        assert_true(fabs(zc - zb) <= 1e-6 * Z);
        if (zc == 0.0)
            clipped++;
        else
            inside++;
    }
    print_message("zeta: %d faces at the bound zeta = 0, %d inside, all match brute force\n",
                  clipped, inside);
    assert_true(clipped > 0 && inside > 0); /* both branches of (A4) exercised */
    rp_alg_free(a);
    rp_domain_free(&d);
}

/* ---- helpers for the scenes ---------------------------------------------- */

/* Level H with sum over ACTIVE cells (H - h0)^+ A = V (docs/MATH.md 2: the
 * inverse of the discrete volume), restricted to cells with mask[k]. */
static double discrete_level(const rp_domain *d, const uint8_t *mask, double V)
{
    double lo = -1e4, hi = 1e4, A = d->g.dx * d->g.dy;
    for (int it = 0; it < 200; it++) {
        double m = 0.5 * (lo + hi), s = 0.0;
        for (size_t k = 0; k < rp_ncells(&d->g); k++)
            if (d->type[k] == RP_CELL_ACTIVE && (!mask || mask[k]) && m > d->h0[k])
                s += (m - d->h0[k]) * A;
        if (s > V)
            hi = m;
        else
            lo = m;
    }
    return 0.5 * (lo + hi);
}

/* ---- 3. closed bowl ------------------------------------------------------ */

/* Paraboloid on 12 x 10 cells of 10 x 8 m, closed edge, all ACTIVE,
 * uniform input 1e-5 m/s, five steps of one hour: each step must end
 * with one flat lake at the discrete level of the volume fallen so far. */
static void test_closed_bowl_fills_flat_to_discrete_level(void **state)
{
    (void)state;
    rp_grid g = {12, 10, 10.0, 8.0};
    size_t n = rp_ncells(&g);
    double *dem = malloc(n * sizeof *dem), *w = malloc(n * sizeof *w);
    double *h = malloc(n * sizeof *h), *hp = malloc(n * sizeof *hp);
    double *qx = malloc(rp_nfx(&g) * sizeof *qx), *qy = malloc(rp_nfy(&g) * sizeof *qy);
    uint8_t *valid = malloc(n);
    for (int j = 0; j < g.ny; j++)
        for (int i = 0; i < g.nx; i++) {
            double x = (i + 0.5) * g.dx - 60.0, y = (j + 0.5) * g.dy - 40.0;
            dem[rp_idx(&g, i, j)] = 100.0 + 0.002 * (x * x + y * y);
            valid[rp_idx(&g, i, j)] = 1;
            w[rp_idx(&g, i, j)] = 1e-5;
        }
    rp_domain d;
    rp_error err;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 0, 0, &err), RP_OK);
    const double dt = 3600.0, A = g.dx * g.dy, bottom = 100.0 + 0.002 * (25.0 + 16.0);
    for (int pass = 0; pass < 2; pass++) {
        /* pass 0: the recommended penalties; pass 1: the job defaults */
        rp_alg_params p = pass == 0 ? params(30.0, 400.0, 500) : params(4.0, 4.0, 500);
        rp_alg *a;
        assert_int_equal(rp_alg_create(&a, &d, &p, &err), RP_OK);
        memcpy(h, d.h0, n * sizeof *h);
        double vin = 0.0;
        for (int step = 1; step <= 5; step++) {
            memcpy(hp, h, n * sizeof *h);
            rp_step_report rep;
            assert_int_equal(rp_alg_step(a, dt, hp, w, h, qx, qy, &rep, &err), RP_OK);
            vin += 1e-5 * dt * A * (double)n;
            double H = discrete_level(&d, NULL, vin), lo = INFINITY, hi = -INFINITY, stored = 0.0;
            for (size_t k = 0; k < n; k++) {
                stored += (h[k] - d.h0[k]) * A;
                if (h[k] - d.h0[k] > 1e-3) {
                    lo = fmin(lo, h[k]);
                    hi = fmax(hi, h[k]);
                }
            }
            double depth = H - bottom;
            print_message("bowl r1=%g r2=%g step %d: %d it, %ld sweeps, crit %.2e, mass res %.2e m, "
                          "uphill %.2e; level %.6f m vs %.6f (err %.2e of depth), spread %.2e of "
                          "depth, stored/input - 1 = %.1e\n",
                          p.r1, p.r2, step, rep.iterations, rep.inner_iterations, rep.criterion,
                          rep.mass_residual_m, rep.uphill_residual, 0.5 * (lo + hi), H,
                          (0.5 * (lo + hi) - H) / depth, (hi - lo) / depth, stored / vin - 1.0);
            assert_true(rep.converged);
            assert_true(fabs(0.5 * (lo + hi) - H) <= 0.01 * depth);
            assert_true(hi - lo <= 1e-3 * depth);
            assert_true(rep.mass_residual_m <= 1e-4 * 1e-5 * dt);
            assert_true(fabs(stored - vin) <= 1e-4 * vin);
            assert_true(rep.volume_out_m3 == 0.0); /* closed: nothing leaves */
        }
        rp_alg_free(a);
    }
    rp_domain_free(&d);
    free(dem), free(w), free(h), free(hp), free(qx), free(qy), free(valid);
}

/* ---- 4. two basins over a sill ------------------------------------------- */

/* 24 x 3 cells of 10 m, closed ends.  Basin A (i <= 10): h0 = 2 + 0.05
 * (i - 5)^2; sill cells i = 11, 12 at Hs = 4 m; basin B (i >= 13): h0 =
 * 0.05 (i - 18)^2, lower than A.  Source over A: 0.06 m^3/s on column 5.
 * V_A(Hs) = 300 m^2 sum (4 - h0) = 4950 m^3, so A alone fills for 22.9
 * one-hour steps (216 m^3 each), then a river carries Q over the sill.
 * Without the downhill constraint (12) the water would run to B at once. */
enum { NSTEPS = 24 };
#define HS 4.0
#define VA_FULL 4950.0
#define QDT 216.0

typedef struct {
    rp_domain d;
    uint8_t inA[72];
    rp_step_report rep[NSTEPS + 1];
    double vin[NSTEPS + 1], vA[NSTEPS + 1], vB[NSTEPS + 1], levelA[NSTEPS + 1],
        hBmax[NSTEPS + 1], vs_direct[NSTEPS + 1];
} basins;

static int basins_setup(void **state)
{
    basins *b = calloc(1, sizeof *b);
    if (!b)
        return -1;
    rp_grid g = {24, 3, 10.0, 10.0};
    double dem[72], w[72], h[72], hp[72], hd[72], input[72], qx[75], qy[96];
    uint8_t valid[72];
    for (int j = 0; j < 3; j++)
        for (int i = 0; i < 24; i++) {
            size_t k = rp_idx(&g, i, j);
            dem[k] = i <= 10 ? 2.0 + 0.05 * (i - 5) * (i - 5)
                             : i <= 12 ? HS : 0.05 * (i - 18) * (i - 18);
            valid[k] = 1;
            w[k] = i == 5 ? 0.06 / 300.0 : 0.0;
            b->inA[k] = i <= 10;
        }
    rp_error err;
    if (rp_domain_init(&b->d, &g, dem, valid, 0, 0, &err))
        return -1;
    rp_alg_params p = params(30.0, 400.0, 200);
    rp_alg *a;
    rp_direct *dir;
    if (rp_alg_create(&a, &b->d, &p, &err) || rp_direct_create(&dir, &b->d, NULL, &err))
        return -1;
    memcpy(h, b->d.h0, sizeof h);
    for (int s = 1; s <= NSTEPS; s++) {
        memcpy(hp, h, sizeof h);
        if (rp_alg_step(a, 3600.0, hp, w, h, qx, qy, &b->rep[s], &err))
            return -1;
        /* the exact step from the same h_prev (direct.c, docs/MATH.md 5) */
        memcpy(hd, hp, sizeof hd);
        for (size_t k = 0; k < 72; k++)
            input[k] = w[k] * 3600.0 * 100.0;
        double out;
        if (rp_direct_step(dir, hd, input, &out, &err))
            return -1;
        b->vin[s] = QDT * s;
        b->levelA[s] = h[rp_idx(&g, 5, 1)];
        for (size_t k = 0; k < 72; k++) {
            double v = (h[k] - b->d.h0[k]) * 100.0;
            if (b->inA[k])
                b->vA[s] += v;
            else if (k % 24 >= 13) {
                b->vB[s] += v;
                b->hBmax[s] = fmax(b->hBmax[s], h[k] - b->d.h0[k]);
            }
            b->vs_direct[s] = fmax(b->vs_direct[s], fabs(h[k] - hd[k]));
        }
        print_message("basins step %2d: %s, %3d it, %7ld sweeps, crit %.2e, mass %.2e m, uphill "
                      "%.2f | V_A %7.1f V_B %7.1f (exact %6.1f, %6.1f), |h - direct| %.2e m\n",
                      s, b->rep[s].converged ? "converged    " : "NOT converged",
                      b->rep[s].iterations, b->rep[s].inner_iterations, b->rep[s].criterion,
                      b->rep[s].mass_residual_m, b->rep[s].uphill_residual, b->vA[s], b->vB[s],
                      fmin(b->vin[s], VA_FULL), fmax(0.0, b->vin[s] - VA_FULL), b->vs_direct[s]);
    }
    rp_direct_free(dir);
    rp_alg_free(a);
    *state = b;
    return 0;
}

static int basins_teardown(void **state)
{
    basins *b = *state;
    rp_domain_free(&b->d);
    free(b);
    return 0;
}

/* While A's exact level stays five or more steps' rise below the sill,
 * every step converges, A holds all the water at the exact level, and
 * not a drop reaches B.  (Closer to the sill the steps start to fail,
 * at 3 to 4 rises depending on the inner-cycle cap: the next test.) */
static void test_two_basins_exact_and_dry_before_spill(void **state)
{
    basins *b = *state;
    const double rise = QDT / (33.0 * 100.0); /* once A's whole floor is wet */
    int checked = 0;
    for (int s = 1; s <= NSTEPS; s++) {
        double H = discrete_level(&b->d, b->inA, b->vin[s]);
        if (H > HS - 5.0 * rise)
            break;
        checked++;
        assert_true(b->rep[s].converged);
        assert_true(b->hBmax[s] < 1e-3);             /* below the lake threshold */
        assert_true(b->vB[s] <= 1e-3 * b->vin[s]);
        assert_true(fabs(b->vA[s] - b->vin[s]) <= 1e-3 * b->vin[s]);
        assert_true(fabs(b->levelA[s] - H) <= 0.01 * (H - 2.0));
    }
    int first_fail = 0;
    for (int s = NSTEPS; s >= 1; s--)
        if (!b->rep[s].converged)
            first_fail = s;
    print_message("basins: steps 1-%d (A at least 5 rises below the sill) exact, B dry; first "
                  "unconverged step %d (A %.2f m below the sill)\n", checked, first_fail,
                  HS - discrete_level(&b->d, b->inA, b->vin[first_fail]));
    assert_true(checked >= 15);
}

/* The step in which the input passes V_A(Hs) does not converge, and the
 * report says so; so does every step in which B received water while A
 * was below its sill (ridge tunnelling, alg.c section 6). */
static void test_spill_step_nonconvergence_is_reported(void **state)
{
    basins *b = *state;
    int spill = (int)ceil(VA_FULL / QDT); /* step 23 */
    assert_true(spill <= NSTEPS);
    assert_false(b->rep[spill].converged);
    for (int s = 1; s <= NSTEPS; s++) {
        double gained = b->vB[s] - (s > 1 ? b->vB[s - 1] : 0.0);
        if (b->vin[s] < VA_FULL && gained > 1e-3 * QDT)
            assert_false(b->rep[s].converged);
    }
}

/* Whatever the step, converged means right: the result is the exact step
 * from the same h_prev (direct.c) to 1 mm. */
static void test_converged_steps_match_the_exact_step(void **state)
{
    basins *b = *state;
    int conv = 0;
    for (int s = 1; s <= NSTEPS; s++)
        if (b->rep[s].converged) {
            conv++;
            assert_true(b->vs_direct[s] <= 1e-3);
        }
    print_message("basins: %d of %d steps converged, each within 1 mm of the exact step\n", conv,
                  NSTEPS);
}

/* ---- 5. outflow, errors, state ------------------------------------------- */

/* A plane tilted toward an open edge: whatever falls leaves, and
 * volume_out_m3 accounts for it (flux into outlets plus the input that
 * falls on them). */
static void test_outflow_balances_input_on_open_plane(void **state)
{
    (void)state;
    rp_grid g = {8, 6, 20.0, 15.0};
    size_t n = rp_ncells(&g);
    double dem[48], w[48], h[48], hp[48], qx[54], qy[56];
    uint8_t valid[48];
    for (int j = 0; j < g.ny; j++)
        for (int i = 0; i < g.nx; i++) {
            dem[rp_idx(&g, i, j)] = 0.05 * i * g.dx + 0.02 * j * g.dy;
            valid[rp_idx(&g, i, j)] = 1;
            w[rp_idx(&g, i, j)] = 2e-5;
        }
    rp_domain d;
    rp_error err;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 1, 0, &err), RP_OK);
    rp_alg_params p = params(30.0, 400.0, 500);
    rp_alg *a;
    assert_int_equal(rp_alg_create(&a, &d, &p, &err), RP_OK);
    memcpy(h, d.h0, sizeof h);
    const double dt = 1800.0, vin = 2e-5 * dt * g.dx * g.dy * (double)n;
    for (int s = 1; s <= 3; s++) {
        memcpy(hp, h, sizeof h);
        rp_step_report rep;
        assert_int_equal(rp_alg_step(a, dt, hp, w, h, qx, qy, &rep, &err), RP_OK);
        double stored = 0.0;
        for (size_t k = 0; k < n; k++)
            stored += (h[k] - hp[k]) * g.dx * g.dy;
        print_message("plane step %d: %s, %d it, out %.3f m3 of %.3f, stored %.2e m3\n", s,
                      rep.converged ? "converged" : "NOT converged", rep.iterations,
                      rep.volume_out_m3, vin, stored);
        assert_true(rep.converged);
        assert_true(fabs(rep.volume_out_m3 + stored - vin) <= 1e-4 * vin);
        assert_true(fabs(stored) <= 1e-3 * vin); /* a plane holds no water at gamma = 0 */
    }
    rp_alg_free(a);
    rp_domain_free(&d);
}

static void test_bad_input_and_nonfinite_are_reported(void **state)
{
    (void)state;
    rp_grid g = {4, 3, 10.0, 10.0};
    double dem[12], w[12], h[12], hp[12], qx[15], qy[16];
    uint8_t valid[12];
    for (size_t k = 0; k < 12; k++) {
        dem[k] = (double)(k % 4) * (double)(k % 3);
        valid[k] = 1;
        w[k] = 1e-5;
    }
    rp_domain d;
    rp_error err;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 0, 0, &err), RP_OK);
    rp_alg_params bad = params(4.0, 4.0, 10);
    bad.r4 = 0.0;
    rp_alg *a;
    assert_int_equal(rp_alg_create(&a, &d, &bad, &err), RP_ERR_JOB);
    assert_non_null(strstr(err.msg, "r4"));
    rp_alg_params p = params(4.0, 4.0, 10);
    assert_int_equal(rp_alg_create(&a, &d, &p, &err), RP_OK);
    rp_step_report rep;
    memcpy(hp, d.h0, sizeof hp);
    hp[5] = NAN;
    assert_int_equal(rp_alg_step(a, 60.0, hp, w, h, qx, qy, &rep, &err), RP_ERR_INPUT);
    memcpy(hp, d.h0, sizeof hp);
    /* an input rate whose terms overflow: NaN/Inf inside the iteration */
    for (size_t k = 0; k < 12; k++)
        w[k] = 1e306;
    assert_int_equal(rp_alg_step(a, 60.0, hp, w, h, qx, qy, &rep, &err), RP_ERR_NUMERIC);
    assert_true(rep.nonfinite && rep.nonfinite_iteration == 1);
    assert_memory_equal(h, hp, sizeof h);
    /* the warm start was dropped: a sane step works again */
    for (size_t k = 0; k < 12; k++)
        w[k] = 1e-5;
    assert_int_equal(rp_alg_step(a, 60.0, hp, w, h, qx, qy, &rep, &err), RP_OK);
    for (size_t k = 0; k < 12; k++)
        assert_true(isfinite(h[k]));
    rp_alg_free(a);
    rp_domain_free(&d);
}

static void test_warm_state_round_trip(void **state)
{
    (void)state;
    rp_grid g = {5, 4, 10.0, 10.0};
    double dem[20], w[20], h[20], qx[24], qy[25];
    uint8_t valid[20];
    for (size_t k = 0; k < 20; k++) {
        dem[k] = (double)((k * 7) % 5);
        valid[k] = 1;
        w[k] = 1e-5;
    }
    rp_domain d;
    rp_error err;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 0, 0, &err), RP_OK);
    rp_alg_params p = params(4.0, 4.0, 50);
    rp_alg *a, *b;
    assert_int_equal(rp_alg_create(&a, &d, &p, &err), RP_OK);
    assert_int_equal(rp_alg_create(&b, &d, &p, &err), RP_OK);
    rp_step_report rep;
    assert_int_equal(rp_alg_step(a, 600.0, d.h0, w, h, qx, qy, &rep, &err), RP_OK);
    size_t ns = rp_alg_state_size(a);
    double *s1 = malloc(ns * sizeof *s1), *s2 = malloc(ns * sizeof *s2);
    rp_alg_state_get(a, s1);
    assert_int_equal(rp_alg_state_set(b, s1, &err), RP_OK);
    rp_alg_state_get(b, s2);
    assert_memory_equal(s1, s2, ns * sizeof *s1);
    s1[ns - 1] = NAN;
    assert_int_equal(rp_alg_state_set(b, s1, &err), RP_ERR_INPUT);
    free(s1), free(s2);
    rp_alg_free(a);
    rp_alg_free(b);
    rp_domain_free(&d);
}

int main(void)
{
    const struct CMUnitTest unit[] = {
        cmocka_unit_test(test_euler_equations_match_finite_differences),
        cmocka_unit_test(test_zeta_update_is_the_constrained_minimizer),
        cmocka_unit_test(test_closed_bowl_fills_flat_to_discrete_level),
        cmocka_unit_test(test_outflow_balances_input_on_open_plane),
        cmocka_unit_test(test_bad_input_and_nonfinite_are_reported),
        cmocka_unit_test(test_warm_state_round_trip),
    };
    const struct CMUnitTest spill[] = {
        cmocka_unit_test(test_two_basins_exact_and_dry_before_spill),
        cmocka_unit_test(test_spill_step_nonconvergence_is_reported),
        cmocka_unit_test(test_converged_steps_match_the_exact_step),
    };
    int fails = cmocka_run_group_tests_name("alg", unit, NULL, NULL);
    fails += cmocka_run_group_tests_name("alg_two_basins", spill, basins_setup, basins_teardown);
    return fails;
}
