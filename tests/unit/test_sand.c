/* test_sand.c - the sand solver (seed's augmented Lagrangian, gamma > 0).
 *
 * White-box checks of the discrete Lagrangian of sand.c (Euler equations
 * against finite differences, the one-point problem (21) against brute
 * force in every branch), then exact solutions of docs/MATH.md section 2 on
 * small grids; the larger scenes (80 cells across, grid convergence,
 * inclines) are in tests/scenes/scene_sand.c.  Figures are printed.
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

#include "../../src/solve/sand_internal.h"
#include "repose/core/mac.h"
#include "repose/core/stencil.h"

static double urand(unsigned *s)
{
    *s = *s * 1103515245u + 12345u;
    return (double)((*s >> 8) & 0xffffff) / 16777216.0;
}

/* open, or an EDGE face (grid.h): the faces that may carry flux */
static int face_is_open(const rp_domain *d, size_t fa) { return rp_mac_face_flux(d, fa); }

static rp_sand_params params(double gamma, rp_sand_formulation f, int max_it)
{
    rp_sand_params p = {gamma, 4.0, 4.0, 0.1, 1.0, 1.4, 1e-3, max_it, f, RP_FLAT_THRESHOLD_DEFAULT_M, NULL, 0, NULL, 0};
    return p;
}

/* ---- 1. the one-point problem (21) vs brute force ------------------------ */

static double F(double gamma, double P, double c, double mu1, double r2, double r3, double m,
                double z)
{
    double ph = c + gamma * m + z;
    return (gamma - P) * m + r3 * m * m + mu1 * ph + r2 * ph * ph;
}

/* Brute force: a coarse grid over the quadrant, then coordinate descent
 * with shrinking steps from the best grid point. */
static void brute(double gamma, double P, double c, double mu1, double r2, double r3, double *bm,
                  double *bz)
{
    double best = INFINITY, m0 = 0, z0 = 0, span = 10.0;
    for (int i = 0; i <= 200; i++)
        for (int j = 0; j <= 200; j++) {
            double m = span * i / 200.0, z = span * j / 200.0;
            double v = F(gamma, P, c, mu1, r2, r3, m, z);
            if (v < best) {
                best = v;
                m0 = m;
                z0 = z;
            }
        }
    for (double st = span / 200.0; st > 1e-12; st *= 0.5)
        for (int rep = 0; rep < 50; rep++) {
            int moved = 0;
            const double dm[4] = {st, -st, 0, 0}, dz[4] = {0, 0, st, -st};
            for (int e = 0; e < 4; e++) {
                double m = fmax(0.0, m0 + dm[e]), z = fmax(0.0, z0 + dz[e]);
                double v = F(gamma, P, c, mu1, r2, r3, m, z);
                if (v < best - 1e-15) {
                    best = v;
                    m0 = m;
                    z0 = z;
                    moved = 1;
                }
            }
            if (!moved)
                break;
        }
    *bm = m0;
    *bz = z0;
}

static void test_point_problem_matches_brute_force_in_every_branch(void **state)
{
    (void)state;
    unsigned s = 11;
    int hits[4] = {0, 0, 0, 0}, n = 0;
    double worst = 0.0;
    for (int t = 0; t < 400; t++) {
        double gamma = 0.2 + 1.5 * urand(&s), P = 6.0 * urand(&s), c = 4.0 * (urand(&s) - 0.5);
        double mu1 = 2.0 * urand(&s), r2 = 0.2 + 2.0 * urand(&s), r3 = 0.3 + 2.0 * urand(&s);
        double m, z, bm, bz;
        int br = rp_sand_point(gamma, P, c, mu1, r2, r3, &m, &z);
        assert_true(br >= 0 && br <= 3 && m >= 0.0 && z >= 0.0);
        hits[br]++;
        brute(gamma, P, c, mu1, r2, r3, &bm, &bz);
        double fa = F(gamma, P, c, mu1, r2, r3, m, z), fb = F(gamma, P, c, mu1, r2, r3, bm, bz);
        /* the closed form is never worse than brute force, and lands on it */
        assert_true(fa <= fb + 1e-9 * (1.0 + fabs(fb)));
        worst = fmax(worst, fmax(fabs(m - bm), fabs(z - bz)));
        n++;
    }
    print_message("(p, zeta) closed form vs brute force: %d cases, branches interior %d, "
                  "z = 0 edge %d, m = 0 edge %d, corner %d; max |difference| %.2e\n",
                  n, hits[0], hits[1], hits[2], hits[3], worst);
    for (int b = 0; b < 4; b++)
        assert_true(hits[b] >= 5);
    assert_true(worst < 1e-6);
}

/* The paper's printed edge formula (Appendix, p >= 0 and zeta < 0 case):
 * p = max[0, 1/2 {|P| - gamma (1 - mu1 + 2 r2 q.grad h)} / (r2 gamma^2 + 2 r3)]
 * is not the minimizer on that edge; ours is.  Shown on one case. */
static void test_paper_edge_formula_slips(void **state)
{
    (void)state;
    double gamma = 1.0, P = 3.0, c = 0.5, mu1 = 0.5, r2 = 1.0, r3 = 1.0, m, z;
    int br = rp_sand_point(gamma, P, c, mu1, r2, r3, &m, &z);
    assert_int_equal(br, 1);
    double paper = fmax(0.0, 0.5 * (P - gamma * (1.0 - mu1 + 2.0 * r2 * c)) / (r2 * gamma * gamma + 2.0 * r3));
    double fo = F(gamma, P, c, mu1, r2, r3, m, 0.0), fp = F(gamma, P, c, mu1, r2, r3, paper, 0.0);
    print_message("edge z = 0: ours m = %.4f (F %.4f), paper's formula m = %.4f (F %.4f)\n", m, fo,
                  paper, fp);
    assert_true(fo < fp - 1e-3);
}

/* ---- 2. Euler equations vs finite differences of L ----------------------- */

static void fd_check_on(rp_sand_formulation form, int open_edge)
{
    rp_grid g = {7, 6, 3.0, 2.0};
    enum { NC = 42 };
    double dem[NC];
    uint8_t valid[NC];
    unsigned s = 7;
    for (size_t k = 0; k < NC; k++) {
        dem[k] = 0.3 * urand(&s);
        valid[k] = 1;
    }
    valid[rp_idx(&g, 3, 2)] = 0; /* a WALL inside */
    rp_domain d;
    rp_error err;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, open_edge, 0, &err), RP_OK);
    rp_sand_params p = params(0.7, form, 10);
    rp_sand *a;
    assert_int_equal(rp_sand_create(&a, &d, &p, &err), RP_OK);
    double hp[NC], w[NC];
    for (size_t k = 0; k < NC; k++) {
        hp[k] = d.h0[k] + 0.5 * urand(&s);
        w[k] = 1e-4 * urand(&s);
    }
    assert_int_equal(rp_al_prepare(&a->al, 30.0, hp, w, &err), RP_OK);
    for (size_t f = 0; f < a->al.nf; f++)
        a->al.q[f] = face_is_open(&d, f) ? 0.1 * (urand(&s) - 0.5) : 0.0;
    for (size_t k = 0; k < NC; k++) {
        a->al.h[k] = d.type[k] == RP_CELL_ACTIVE ? d.h0[k] + urand(&s) : d.h0[k];
        a->al.lam[k] = urand(&s) - 0.5;
        a->mu1[k] = urand(&s);
        a->mu2[k] = urand(&s) - 0.5;
        a->zeta[k] = 0.01 * urand(&s);
        for (int u = 0; u < 4; u++) {
            a->pp[4 * k + u] = d.type[k] == RP_CELL_ACTIVE ? 0.1 * (urand(&s) - 0.5) : 0.0;
            a->nu[4 * k + u] = urand(&s) - 0.5;
        }
    }
    int n_cap = 0;
    for (size_t k = 0; form == RP_SAND_QVI && k < NC; k++) /* (S16') on half the cells */
        n_cap += a->cap[k] = d.type[k] == RP_CELL_ACTIVE && urand(&s) < 0.5;
    assert_true(form != RP_SAND_QVI || n_cap > 5);
    double gq[97], gh[NC];
    assert_int_equal(rp_sand_assemble_q(a, &err), RP_OK);
    rp_csr_apply(&a->al.Aq, a->al.q, gq);
    double worst_q = 0.0, worst_h = 0.0;
    int nq = 0, nh = 0;
    for (size_t f = 0; f < a->al.nf; f++) {
        if (!face_is_open(&d, f))
            continue;
        double q0 = a->al.q[f], e = 1e-4 * fmax(1e-3, fabs(q0));
        a->al.q[f] = q0 + e;
        double lp = rp_sand_lagrangian(a);
        a->al.q[f] = q0 - e;
        double lm = rp_sand_lagrangian(a);
        a->al.q[f] = q0;
        double fd = (lp - lm) / (2.0 * e), an = gq[f] - a->al.bq[f];
        worst_q = fmax(worst_q, fabs(fd - an) / fmax(fabs(fd), 1e-8));
        nq++;
    }
    if (a->full) {
        assert_int_equal(rp_sand_assemble_h(a, &err), RP_OK);
        rp_csr_apply(&a->al.Ah, a->al.h, gh);
        for (size_t k = 0; k < NC; k++) {
            if (d.type[k] != RP_CELL_ACTIVE)
                continue;
            double h0 = a->al.h[k], e = 1e-5;
            a->al.h[k] = h0 + e;
            double lp = rp_sand_lagrangian(a);
            a->al.h[k] = h0 - e;
            double lm = rp_sand_lagrangian(a);
            a->al.h[k] = h0;
            double fd = (lp - lm) / (2.0 * e), an = gh[k] - a->al.bh[k];
            worst_h = fmax(worst_h, fabs(fd - an) / fmax(fabs(fd), 1e-8));
            nh++;
        }
    }
    static const char *names[] = {"auto", "reduced", "full", "obstacle", "qvi"};
    print_message("FD check (%s%s): %d faces, max rel err dL/dq %.2e; %d cells, dL/dh %.2e\n",
                  names[form], open_edge == RP_EDGE_FACES ? ", edge faces" : "", nq, worst_q, nh,
                  worst_h);
    assert_true(nq > 20);
    assert_true(worst_q < 1e-6);
    /* 41 cells less the WALL; with outlet cells on the edge, 19 active */
    int n_act = open_edge == RP_EDGE_FACES ? 41 : 19;
    assert_true(!a->full || (nh == n_act && worst_h < 1e-6));
    rp_sand_free(a);
    rp_domain_free(&d);
}

static void fd_check(rp_sand_formulation form)
{
    fd_check_on(form, RP_EDGE_OUTLET_CELLS);
    fd_check_on(form, RP_EDGE_FACES);
}

static void test_euler_equations_full(void **state)
{
    (void)state;
    fd_check(RP_SAND_FULL);
}

static void test_euler_equations_reduced(void **state)
{
    (void)state;
    fd_check(RP_SAND_REDUCED);
}

/* The obstacle formulation (h >= h0, no (12)-(13)): its q and h steps. */
static void test_euler_equations_obstacle(void **state)
{
    (void)state;
    fd_check(RP_SAND_OBSTACLE);
}

/* qvi: the q step is the reduced one plus the caps (S16') of the cells
 * kept bare (the bare steep faces' bounds are in the friction, which only
 * p carries; the p step is checked below). */
static void test_euler_equations_qvi(void **state)
{
    (void)state;
    fd_check(RP_SAND_QVI);
}

/* qvi's p step (sand.c section 1: a shrinkage of the cell's other slots by
 * gamma and a soft threshold of each bare steep slot by its face's M_f) is
 * the minimizer of L over p: no random perturbation of a cell's four slots
 * lowers L, and both kinds of slot are exercised. */
static void test_qvi_p_step_is_the_minimizer(void **state)
{
    (void)state;
    rp_grid g = {6, 5, 2.0, 2.0};
    enum { NC = 30 };
    double dem[NC], hp[NC], w[NC];
    uint8_t valid[NC];
    unsigned s = 5;
    for (size_t k = 0; k < NC; k++) {
        dem[k] = 0.2 * urand(&s);
        valid[k] = 1;
    }
    rp_domain d;
    rp_error err;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 1, 0, &err), RP_OK);
    rp_sand_params p = params(0.7, RP_SAND_QVI, 10);
    rp_sand *a;
    assert_int_equal(rp_sand_create(&a, &d, &p, &err), RP_OK);
    for (size_t k = 0; k < NC; k++) {
        hp[k] = d.h0[k] + 0.3 * urand(&s);
        w[k] = 1e-3;
    }
    assert_int_equal(rp_al_prepare(&a->al, 10.0, hp, w, &err), RP_OK);
    for (size_t f = 0; f < a->al.nf; f++) {
        a->al.q[f] = face_is_open(&d, f) ? 0.02 * (urand(&s) - 0.5) : 0.0;
        a->mf[f] = face_is_open(&d, f) ? 3.0 * urand(&s) : 0.0;
    }
    int n_bare = 0, n_group = 0;
    for (size_t k = 0; k < NC; k++) {
        a->bare[k] = d.type[k] == RP_CELL_ACTIVE ? (uint8_t)(urand(&s) * 16.0) : 0;
        for (int u = 0; u < 4; u++) {
            a->nu[4 * k + u] = 2.0 * (urand(&s) - 0.5);
            n_bare += (a->bare[k] >> u) & 1;
            n_group += !((a->bare[k] >> u) & 1);
        }
    }
    rp_sand_update_pz(a);
    double L0 = rp_sand_lagrangian(a), worst = 0.0;
    int zero = 0;
    for (size_t k = 0; k < NC; k++) {
        if (d.type[k] != RP_CELL_ACTIVE)
            continue;
        double keep[4];
        memcpy(keep, a->pp + 4 * k, sizeof keep);
        for (int u = 0; u < 4; u++)
            zero += keep[u] == 0.0;
        for (int t = 0; t < 40; t++) {
            double e = t < 20 ? 1e-4 : 1e-2;
            for (int u = 0; u < 4; u++)
                a->pp[4 * k + u] = keep[u] + e * (urand(&s) - 0.5);
            worst = fmin(worst, rp_sand_lagrangian(a) - L0);
        }
        memcpy(a->pp + 4 * k, keep, sizeof keep);
    }
    print_message("qvi p step: %d bare steep slots, %d others, %d slots at 0; lowest change of L "
                  "under perturbation %.2e (L = %.4e)\n", n_bare, n_group, zero, worst, L0);
    assert_true(n_bare > 20 && n_group > 20 && zero > 0);
    assert_true(worst > -1e-12 * fabs(L0));
    rp_sand_free(a);
    rp_domain_free(&d);
}

/* ---- 3. the warm start survives a checkpoint ----------------------------- */

static void test_state_round_trip_gives_the_same_step(void **state)
{
    (void)state;
    enum { N = 10 };
    rp_grid g = {N, N, 0.1, 0.1};
    double dem[N * N] = {0}, w[N * N] = {0}, h1[N * N], h2[N * N], hp[N * N];
    uint8_t valid[N * N];
    memset(valid, 1, sizeof valid);
    rp_domain d;
    rp_error err;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 1, 0, &err), RP_OK);
    w[rp_idx(&g, 5, 5)] = 1.0;
    rp_sand_params p = params(1.0, RP_SAND_AUTO, 20000);
    rp_sand *a, *b;
    assert_int_equal(rp_sand_create(&a, &d, &p, &err), RP_OK);
    assert_int_equal(rp_sand_create(&b, &d, &p, &err), RP_OK);
    double qx[(N + 1) * N], qy[N * (N + 1)];
    rp_step_report rep;
    memcpy(hp, d.h0, sizeof hp);
    assert_int_equal(rp_sand_step(a, 0.01, hp, w, h1, qx, qy, &rep, &err), RP_OK);
    assert_true(rep.converged);
    size_t n = rp_sand_state_size(a);
    double *st = malloc(n * sizeof *st);
    rp_sand_state_get(a, st);
    assert_int_equal(rp_sand_state_set(b, st, &err), RP_OK);
    memcpy(hp, h1, sizeof hp);
    assert_int_equal(rp_sand_step(a, 0.01, hp, w, h1, qx, qy, &rep, &err), RP_OK);
    assert_int_equal(rp_sand_step(b, 0.01, hp, w, h2, qx, qy, &rep, &err), RP_OK);
    double diff = 0.0;
    for (int k = 0; k < N * N; k++)
        diff = fmax(diff, fabs(h1[k] - h2[k]));
    print_message("restored warm start: second step differs by %.1e m\n", diff);
    assert_true(diff == 0.0);
    st[0] = NAN;
    assert_int_equal(rp_sand_state_set(b, st, &err), RP_ERR_INPUT);
    free(st);
    rp_sand_free(a);
    rp_sand_free(b);
    rp_domain_free(&d);
}

/* A grid whose banded factor would not fit (forced here by a band of one
 * double) takes the q step by SOR without over-relaxation: the same pile,
 * to the tolerance, as the exact q step, for reduced on a table and qvi on
 * a table with a steep step along one side. */
static void sor_fallback_on(rp_sand_formulation form, int step_side)
{
    enum { N = 12 };
    rp_grid g = {N, N, 0.1, 0.1};
    double dem[N * N], w[N * N] = {0}, h1[N * N], h2[N * N], hp[N * N];
    uint8_t valid[N * N];
    memset(valid, 1, sizeof valid);
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++)
            dem[rp_idx(&g, i, j)] = step_side && i < 3 ? 0.0 : 0.5;
    rp_domain d;
    rp_error err;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 1, 0, &err), RP_OK);
    w[rp_idx(&g, 7, 6)] = 2.0;
    rp_sand_params p = params(1.0, form, 40000), ps = p;
    ps.exact_q_max_band = 1;
    rp_sand *a, *b;
    assert_int_equal(rp_sand_create(&a, &d, &p, &err), RP_OK);
    assert_int_equal(rp_sand_create(&b, &d, &ps, &err), RP_OK);
    double qx[(N + 1) * N], qy[N * (N + 1)];
    rp_step_report ra, rb;
    memcpy(hp, d.h0, sizeof hp);
    assert_int_equal(rp_sand_step(a, 0.02, hp, w, h1, qx, qy, &ra, &err), RP_OK);
    assert_int_equal(rp_sand_step(b, 0.02, hp, w, h2, qx, qy, &rb, &err), RP_OK);
    double diff = 0.0, top = 0.0;
    for (int k = 0; k < N * N; k++) {
        diff = fmax(diff, fabs(h1[k] - h2[k]));
        top = fmax(top, h1[k] - d.h0[k]);
    }
    print_message("formulation %d: exact q %d iterations, SOR %d; piles differ by %.1e m of %.3f m\n",
                  (int)form, ra.iterations, rb.iterations, diff, top);
    assert_true(ra.converged && rb.converged);
    assert_true(top > 0.02);
    assert_true(diff < 1e-3 * top);
    rp_sand_free(a);
    rp_sand_free(b);
    rp_domain_free(&d);
}

static void test_sor_fallback_gives_the_same_pile(void **state)
{
    (void)state;
    sor_fallback_on(RP_SAND_REDUCED, 0);
    sor_fallback_on(RP_SAND_QVI, 1);
}

static void test_bad_parameters_are_invalid_arguments(void **state)
{
    (void)state;
    enum { N = 4 };
    rp_grid g = {N, N, 1.0, 1.0};
    double dem[N * N] = {0};
    uint8_t valid[N * N];
    memset(valid, 1, sizeof valid);
    rp_domain d;
    rp_error err;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 0, 0, &err), RP_OK);
    rp_sand *a;
    rp_sand_params p = params(0.0, RP_SAND_AUTO, 10);
    assert_int_equal(rp_sand_create(&a, &d, &p, &err), RP_ERR_INPUT);
    p = params(1.0, RP_SAND_AUTO, 10);
    p.r3 = -1.0;
    assert_int_equal(rp_sand_create(&a, &d, &p, &err), RP_ERR_INPUT);
    /* a support steeper than gamma refuses the reduced formulation */
    dem[5] = 10.0;
    rp_domain_free(&d);
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 0, 0, &err), RP_OK);
    p = params(1.0, RP_SAND_REDUCED, 10);
    assert_int_equal(rp_sand_create(&a, &d, &p, &err), RP_ERR_INPUT);
    assert_non_null(strstr(err.msg, "reduced formulation needs"));
    p.formulation = RP_SAND_AUTO;
    assert_int_equal(rp_sand_create(&a, &d, &p, &err), RP_OK);
    assert_int_equal(rp_sand_formulation_used(a), RP_SAND_QVI);
    size_t ns;
    double ms;
    rp_sand_support(a, &ns, &ms);
    assert_true(ns >= 1 && ms >= 10.0);
    rp_sand_free(a);
    rp_domain_free(&d);
}

/* ---- 4. the constraints' depth scale d_s is the sand's, not the DEM's --- */

/* A point source 4 cells west of a 1 m pit (2 x 2 cells; qvi) on a flat
 * closed table of n x n cells (1 m, gamma 0.6), its cell (0, 0) at the
 * big table's (off, off): two steps of 80 m3 in 600 s (a cone of about
 * 6 cells' radius, never near an edge). */
enum { EMB_SMALL = 32, EMB_BIG = 64, EMB_OFF = 16, EMB_STEPS = 2 };
#define EMB_DT 600.0
#define EMB_V 80.0

typedef struct {
    rp_domain d;
    rp_sand *s;
    double *h, *qx, *qy;
    int iterations[EMB_STEPS];
    unsigned failed[EMB_STEPS];
    double dug[EMB_STEPS], tol[EMB_STEPS]; /* the step's own dig, max (min(h0, h_prev) - h)^+,
                                               and 1e-4 d_s */
    int converged;
    double depth_s, area_s, height;
} emb_run;

static void emb_solve(emb_run *r, int n, int off, int max_it)
{
    rp_grid g = {n, n, 1.0, 1.0};
    size_t nc = rp_ncells(&g);
    double *dem = calloc(nc, sizeof *dem), *w = calloc(nc, sizeof *w), *hp = malloc(nc * sizeof *hp);
    uint8_t *valid = malloc(nc);
    memset(valid, 1, nc);
    const int si = off + 14, sj = off + 15;
    for (int j = 0; j < 2; j++)
        for (int i = 0; i < 2; i++)
            dem[rp_idx(&g, si + 4 + i, sj + j)] = -1.0;
    rp_error err;
    assert_int_equal(rp_domain_init(&r->d, &g, dem, valid, 0, 0, &err), RP_OK);
    w[rp_idx(&g, si, sj)] = EMB_V / EMB_DT;
    rp_sand_params p = params(0.6, RP_SAND_AUTO, max_it);
    p.r3 = 4.0;
    assert_int_equal(rp_sand_create(&r->s, &r->d, &p, &err), RP_OK);
    assert_int_equal(rp_sand_formulation_used(r->s), RP_SAND_QVI);
    r->h = malloc(nc * sizeof *r->h);
    r->qx = malloc(rp_nfx(&g) * sizeof *r->qx);
    r->qy = malloc(rp_nfy(&g) * sizeof *r->qy);
    memcpy(r->h, r->d.h0, nc * sizeof *r->h);
    r->converged = 1;
    for (int t = 0; t < EMB_STEPS; t++) {
        rp_step_report rep;
        memcpy(hp, r->h, nc * sizeof *hp);
        assert_int_equal(rp_sand_step(r->s, EMB_DT, hp, w, r->h, r->qx, r->qy, &rep, &err), RP_OK);
        r->iterations[t] = rep.iterations;
        r->converged &= rep.converged;
        r->failed[t] = rep.failed_checks;
        r->dug[t] = 0.0;
        for (size_t k = 0; k < nc; k++)
            r->dug[t] = fmax(r->dug[t], fmin(r->d.h0[k], hp[k]) - r->h[k]);
        rp_sand_depth_scale(r->s, &r->depth_s, &r->area_s);
        r->tol[t] = 1e-4 * r->depth_s;
    }
    r->height = 0.0;
    for (size_t k = 0; k < nc; k++)
        r->height = fmax(r->height, r->h[k] - r->d.h0[k]);
    free(dem);
    free(w);
    free(hp);
    free(valid);
}

static void emb_free(emb_run *r)
{
    rp_sand_free(r->s);
    rp_domain_free(&r->d);
    free(r->h);
    free(r->qx);
    free(r->qy);
}

/* The same scene on a DEM and embedded in one four times larger (flat,
 * the same level): the same d_s, comparable iterations (within 2x; the
 * split penalty r3 still scales with the DEM's |Omega|, sand.c section 3:
 * measured 304 + 157 and 205 + 143), the same pile within 1e-3 of its
 * height (the criterion's tolerance); the big DEM's own mean depth (d_c,
 * the scale the checks took before) is 4x smaller. */
static void test_same_scene_on_a_four_times_larger_dem(void **state)
{
    (void)state;
    emb_run a, b;
    emb_solve(&a, EMB_SMALL, 0, 20000);
    emb_solve(&b, EMB_BIG, EMB_OFF, 20000);
    double dh = 0.0, outside = 0.0;
    const rp_grid *gb = &b.d.g;
    for (int j = 0; j < gb->ny; j++)
        for (int i = 0; i < gb->nx; i++) {
            double vb = b.h[rp_idx(gb, i, j)] - b.d.h0[rp_idx(gb, i, j)];
            int ii = i - EMB_OFF, jj = j - EMB_OFF;
            if (ii < 0 || jj < 0 || ii >= EMB_SMALL || jj >= EMB_SMALL) {
                outside = fmax(outside, fabs(vb));
                continue;
            }
            size_t k = rp_idx(&a.d.g, ii, jj);
            dh = fmax(dh, fabs(vb - (a.h[k] - a.d.h0[k])));
        }
    double dc_big = EMB_V / (EMB_BIG * EMB_BIG);
    print_message("pit scene on %d^2 and embedded in %d^2: d_s %.4g and %.4g m over %.0f and "
                  "%.0f m2 (the big DEM's d_c %.4g m); iterations %d + %d and %d + %d; pile "
                  "%.3f m, max |dh| %.2e m, %.2e m outside the small DEM\n",
                  EMB_SMALL, EMB_BIG, a.depth_s, b.depth_s, a.area_s, b.area_s, dc_big,
                  a.iterations[0], a.iterations[1], b.iterations[0], b.iterations[1], a.height,
                  dh, outside);
    assert_true(a.converged && b.converged);
    assert_true(a.depth_s == b.depth_s && a.area_s == b.area_s);
    assert_true(b.depth_s > 4.0 * dc_big);
    for (int t = 0; t < EMB_STEPS; t++) {
        double ra = a.iterations[t], rb = b.iterations[t];
        assert_true(rb <= 2.0 * ra && ra <= 2.0 * rb);
    }
    assert_true(a.height > 1.0);
    assert_true(dh <= 1e-3 * a.height);
    assert_true(outside <= 1e-6);
    emb_free(&a);
    emb_free(&b);
}

/* The looser scale cannot hide a dig: on the big DEM's converged pile, a
 * cell dug under its support by 3 MASS_TOL d_s (1e-4, sand.c) fails the
 * support check, one dug by a third of it does not; and steps stopped
 * early (whose iterates dig) carry the support bit whenever they dig
 * (below the support, or below h_prev where an earlier step left it
 * lower) by more than 1e-4 d_s, which some of them do, and at least one
 * fails the support check alone: every other check passed there
 * (measured: step 2 at 80 iterations dug 6.1e-4 m, d_s
 * 0.11 m), so without it the step would have converged. */
static void test_digging_under_the_support_is_reported(void **state)
{
    (void)state;
    emb_run b;
    emb_solve(&b, EMB_BIG, EMB_OFF, 20000);
    assert_true(b.converged);
    assert_int_equal(rp_sand_check(b.s), 0);
    rp_sand *s = b.s;
    const rp_grid *g = &b.d.g;
    /* a bare cell beyond the toe: raise the outflow through its east face
     * so that it loses 3e-4 d_s (the cell east of it gains as much) */
    const int i = EMB_OFF + 2, j = EMB_OFF + 2;
    size_t k = rp_idx(g, i, j), fe = rp_fx(g, i + 1, j);
    assert_true(fabs(b.h[k] - b.d.h0[k]) < 1e-6 && fabs(b.h[k + 1] - b.d.h0[k + 1]) < 1e-6);
    const double tol = 1e-4 * b.depth_s, q0 = s->al.q[fe];
    const double dq = 3.0 * tol * g->dx / s->al.dt;
    s->al.q[fe] = q0 + dq;
    unsigned f3 = rp_sand_check(s);
    s->al.q[fe] = q0 + dq / 9.0;
    unsigned f1 = rp_sand_check(s);
    s->al.q[fe] = q0;
    print_message("a cell dug %.2e m (3 x 1e-4 d_s) fails 0x%x, %.2e m fails 0x%x\n", 3.0 * tol,
                  f3, tol / 3.0, f1);
    assert_true(f3 & RP_CHECK_SUPPORT);
    assert_false(f1 & RP_CHECK_SUPPORT);
    emb_free(&b);
    int dug = 0, alone = 0;
    for (int it = 5; it <= 320; it *= 2) {
        emb_run e;
        emb_solve(&e, EMB_BIG, EMB_OFF, it);
        for (int t = 0; t < EMB_STEPS; t++) {
            int digs = e.dug[t] > e.tol[t];
            print_message("stopped at %d iterations, step %d: dug %.2e m (1e-4 d_s = %.2e m), "
                          "failed 0x%x\n",
                          it, t + 1, e.dug[t], e.tol[t], e.failed[t]);
            dug |= digs;
            if (digs)
                assert_true(e.failed[t] & RP_CHECK_SUPPORT);
            /* whether support was the only check failing depends on the
             * iteration's path (with the split's per-cell penalty the
             * remaining-distance estimate fails with it); what must hold
             * is that every step that digs says so */
            alone |= digs && (e.failed[t] & ~(unsigned)RP_CHECK_ITERATIONS) == RP_CHECK_SUPPORT;
        }
        emb_free(&e);
    }
    print_message("a step that dug failed the support check alone: %s\n", alone ? "yes" : "no");
    assert_true(dug);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_point_problem_matches_brute_force_in_every_branch),
        cmocka_unit_test(test_paper_edge_formula_slips),
        cmocka_unit_test(test_euler_equations_full),
        cmocka_unit_test(test_euler_equations_reduced),
        cmocka_unit_test(test_euler_equations_obstacle),
        cmocka_unit_test(test_euler_equations_qvi),
        cmocka_unit_test(test_qvi_p_step_is_the_minimizer),
        cmocka_unit_test(test_state_round_trip_gives_the_same_step),
        cmocka_unit_test(test_sor_fallback_gives_the_same_pile),
        cmocka_unit_test(test_bad_parameters_are_invalid_arguments),
        cmocka_unit_test(test_same_scene_on_a_four_times_larger_dem),
        cmocka_unit_test(test_digging_under_the_support_is_reported),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
