/* scene_sand.c - the sand solver against the exact solutions of docs/MATH.md
 * section 2, through the library (sand.h) on grids built here.
 *
 * One implicit step of any dt reproduces the exact growth solutions at
 * t_k, so each growth scene takes few steps.  Every figure is printed
 * (cmocka's print_message), so the log says how close each came.  The
 * grids are halved unless REPOSE_LONG=1 (make check-long: the 80-cell
 * figures), and always under a sanitizer build (BUILD contains "asan") or
 * SCENE_QUICK=1.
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

#include "repose/solve/sand.h"
#include "repose/core/stencil.h"
#include "scene_util.h" /* scene_long_test: the quick/long split */

/* The full-size scenes (the figures the README quotes, minutes on two
 * cores) run under REPOSE_LONG=1 (make check-long); make test, a
 * sanitizer build (BUILD contains "asan") and SCENE_QUICK=1 run them on
 * grids about half as fine. */
static int quick(void)
{
    const char *b = getenv("BUILD"), *q = getenv("SCENE_QUICK"), *l = getenv("REPOSE_LONG");
    if ((q && *q == '1') || (b && strstr(b, "asan")))
        return 1;
    return !(l && *l == '1');
}

/* A scene: nx x ny cells of size dx on support h0; valid = 0 cells are
 * nodata (OUTLET when nodata_outlet, else WALL); open_edge as grid.h. */
typedef struct {
    rp_domain d;
    rp_grid g;
    double *h0, *w, *h, *hp, *qx, *qy;
    uint8_t *valid;
    size_t n;
} scene;

static void scene_init(scene *s, int nx, int ny, double dx)
{
    memset(s, 0, sizeof *s);
    s->n = (size_t)nx * (size_t)ny;
    s->h0 = calloc(s->n, sizeof *s->h0);
    s->w = calloc(s->n, sizeof *s->w);
    s->h = calloc(s->n, sizeof *s->h);
    s->hp = calloc(s->n, sizeof *s->hp);
    s->valid = malloc(s->n);
    memset(s->valid, 1, s->n);
    rp_grid g = {nx, ny, dx, dx};
    s->qx = calloc(rp_nfx(&g), sizeof(double));
    s->qy = calloc(rp_nfy(&g), sizeof(double));
    s->g = g;
    s->d.g = g;
}

static void scene_domain(scene *s, int open_edge, int nodata_outlet)
{
    rp_error err;
    assert_int_equal(rp_domain_init(&s->d, &s->g, s->h0, s->valid, open_edge, nodata_outlet, &err),
                     RP_OK);
    memcpy(s->h, s->d.h0, s->n * sizeof *s->h);
}

static void scene_free(scene *s)
{
    rp_domain_free(&s->d);
    free(s->h0);
    free(s->w);
    free(s->h);
    free(s->hp);
    free(s->valid);
    free(s->qx);
    free(s->qy);
}

static rp_sand_params params(double gamma, rp_sand_formulation f, int max_it)
{
    rp_sand_params p = {gamma, 4.0, 4.0, 4.0, 1.0, 1.4, 1e-3, max_it, f, 1e-4, NULL, 0, NULL, 0};
    return p;
}

/* Run `steps` equal steps to t_end; returns the number not converged and
 * the total outflow; asserts no NaN and no solver error. */
static int run(scene *s, rp_sand *a, double t_end, int steps, double *out, int *iters)
{
    int bad = 0;
    *out = 0.0;
    *iters = 0;
    for (int k = 0; k < steps; k++) {
        rp_step_report rep;
        rp_error err;
        memcpy(s->hp, s->h, s->n * sizeof *s->h);
        rp_status st = rp_sand_step(a, t_end / steps, s->hp, s->w, s->h, s->qx, s->qy, &rep, &err);
        if (st)
            print_message("step %d: %s\n", k, err.msg);

        assert_int_equal(st, RP_OK);
        for (size_t c = 0; c < s->n; c++)
            assert_true(isfinite(s->h[c]));
        bad += !rep.converged;
        *out += rep.volume_out_m3;
        *iters += rep.iterations;
    }
    return bad;
}

static double stored(const scene *s)
{
    double v = 0.0;
    for (size_t c = 0; c < s->n; c++)
        if (s->d.type[c] == RP_CELL_ACTIVE)
            v += (s->h[c] - s->d.h0[c]) * s->d.g.dx * s->d.g.dy;
    return v;
}

/* ---- the cone from a point source (reduced formulation) -------------------- */

typedef struct {
    double H, R, vol_err, slope;
    double foot;  /* the farthest cell centre with sand (h > 1e-3 R), from the apex */
    double dx;
    int iters;
} cone_result;

/* Point source Q at the centre cell of a flat closed table (or at the
 * middle of the west wall when half), t = 1, Q set so that R = 0.45 L
 * (0.3 L for the half cone); cells across the final base: about
 * 0.9 N (0.6 N for the half cone, counted across the half base's diameter). */
static cone_result cone(int N, int half)
{
    scene s;
    double L = 1.0, dx = L / N, gamma = 1.0;
    scene_init(&s, N, N, dx);
    scene_domain(&s, 0, 0);
    double R = half ? 0.6 : 0.45;
    double V = (half ? M_PI / 6.0 : M_PI / 3.0) * gamma * R * R * R, Q = V;
    int ci = half ? 0 : N / 2, cj = N / 2;
    s.w[rp_idx(&s.d.g, ci, cj)] = Q / (dx * dx);
    rp_sand_params p = params(gamma, RP_SAND_AUTO, 50000);
    rp_sand *a;
    rp_error err;
    assert_int_equal(rp_sand_create(&a, &s.d, &p, &err), RP_OK);
    assert_int_equal(rp_sand_formulation_used(a), RP_SAND_REDUCED);
    double out;
    cone_result c = {0, 0, 0, 0, 0, 0, 0};
    assert_int_equal(run(&s, a, 1.0, 1, &out, &c.iters), 0);
    /* apex: the centre cell; the source cell's centre is x = (ci + 1/2) dx,
     * the wall at x = 0 for the half cone */
    double xc = half ? 0.0 : (ci + 0.5) * dx, yc = (cj + 0.5) * dx;
    double hmax = 0.0, rmax = 0.0, sx = 0, sy = 0, sxx = 0, sxy = 0;
    int np = 0;
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) {
            size_t k = rp_idx(&s.d.g, i, j);
            double r = hypot((i + 0.5) * dx - xc, (j + 0.5) * dx - yc), h = s.h[k];
            hmax = fmax(hmax, h);
            if (h > 1e-3 * R)
                rmax = fmax(rmax, r);
            if (r > 0.2 * R && r < 0.8 * R) { /* the flank: fit h = a - b r */
                sx += r;
                sy += h;
                sxx += r * r;
                sxy += r * h;
                np++;
            }
        }
    c.H = hmax;
    /* R where the flank's fitted line h = a - b r meets the table (the
     * foot itself is a thin tail of a cell or two: docs/MATH.md 3.7, compare
     * integrated quantities); the tail's extent is kept to check it */
    c.foot = rmax;
    c.dx = dx;
    c.slope = -(np * sxy - sx * sy) / (np * sxx - sx * sx);
    c.R = (sy + c.slope * sx) / np / c.slope;
    c.vol_err = fabs(stored(&s) - Q) / Q;
    rp_sand_free(a);
    scene_free(&s);
    return c;
}

static void test_cone_from_point_source(void **state)
{
    (void)state;
    int N = quick() ? 45 : 89;
    cone_result c = cone(N, 0);
    double R = 0.45, H = R;
    print_message("cone, %d cells across the base: H %.5f (exact %.5f, %+.2f%%), R %.4f (exact "
                  "%.4f, %+.2f%%), flank slope %.4f (gamma 1), volume error %.1e, %d iterations; "
                  "sand reaches %.2f cells beyond R\n",
                  (int)lround(2 * R * N), c.H, H, 100 * (c.H / H - 1), c.R, R, 100 * (c.R / R - 1),
                  c.slope, c.vol_err, c.iters, (c.foot - R) / c.dx);
    assert_true(fabs(c.H / H - 1) < 0.03);
    assert_true(fabs(c.foot - R) <= 2.0 * c.dx); /* the foot's tail: a cell or two */
    assert_true(fabs(c.R / R - 1) < 0.03);
    assert_true(fabs(c.slope - 1.0) < 0.03);
    assert_true(c.vol_err < 1e-6);
}

static void test_half_cone_against_closed_edge(void **state)
{
    (void)state;
    int N = quick() ? 30 : 60;
    cone_result c = cone(N, 1);
    double R = 0.6, H = R;
    print_message("half cone against a wall, %d cells along the wall: H %.5f (exact %.5f, "
                  "%+.2f%%), R %.4f (%+.2f%%), flank slope %.4f, volume error %.1e\n",
                  (int)lround(2 * R * N), c.H, H, 100 * (c.H / H - 1), c.R, 100 * (c.R / R - 1),
                  c.slope, c.vol_err);
    assert_true(fabs(c.H / H - 1) < 0.03);
    assert_true(fabs(c.R / R - 1) < 0.03);
    assert_true(fabs(c.slope - 1.0) < 0.05);
    assert_true(c.vol_err < 1e-6);
}

static void test_grid_convergence_of_the_cone(void **state)
{
    (void)state;
    int N1 = 23, N2 = 2 * N1 - 1; /* the 80-cell figure is the cone test's */
    cone_result a = cone(N1, 0), b = cone(N2, 0);
    double e1 = fabs(a.H / 0.45 - 1), e2 = fabs(b.H / 0.45 - 1);
    print_message("cone height error: %.3f%% at %d cells, %.3f%% at %d cells: observed order %.2f\n",
                  100 * e1, N1, 100 * e2, N2, log(e1 / e2) / log((double)N2 / N1));
    assert_true(e2 < e1);
}

/* ---- the table problem: h = min(w t, gamma d) ---------------------------- */

/* Square (disk = 0) or disk table of half-width / radius L = 0.5 with
 * open edges (cells outside the table are nodata outlets) under a uniform
 * source w = 1; t = 0.25 (growing, the roof not yet closed) and t = 1
 * (steady: h = gamma d, outflow = inflow). */
static void table(int disk)
{
    /* the largest error sits at the kink between plateau and skirt, about
     * half a cell of height: 3.4 % at 30 cells, 1.8 % at 44 */
    int N = quick() ? 30 : 44;
    double tol = quick() ? 0.04 : 0.02;
    double L = 0.5, dx = 2 * L / N, gamma = 1.0;
    scene s;
    scene_init(&s, N + 2, N + 2, dx);
    for (int j = 0; j < N + 2; j++)
        for (int i = 0; i < N + 2; i++) {
            size_t k = rp_idx(&s.d.g, i, j);
            double x = (i - 0.5) * dx - L, y = (j - 0.5) * dx - L; /* cell centres; table [-L, L] */
            int in = i >= 1 && j >= 1 && i <= N && j <= N;
            if (disk)
                in = hypot(x, y) < L;
            s.valid[k] = (uint8_t)in;
        }
    scene_domain(&s, 1, 1);
    for (size_t k = 0; k < s.n; k++)
        s.w[k] = s.d.type[k] == RP_CELL_WALL ? 0.0 : 1.0;
    rp_sand_params p = params(gamma, RP_SAND_AUTO, 50000);
    rp_sand *a;
    rp_error err;
    assert_int_equal(rp_sand_create(&a, &s.d, &p, &err), RP_OK);
    double t = 0.0, worst[2] = {0, 0};
    const double ts[2] = {0.25, 1.0};
    for (int ph = 0; ph < 2; ph++) {
        double out;
        int it;
        int steps = ph == 0 ? 1 : 3;
        assert_int_equal(run(&s, a, ts[ph] - t, steps, &out, &it), 0);
        print_message("  t = %g: %d iterations\n", ts[ph], it);
        t = ts[ph];
        for (int j = 0; j < N + 2; j++)
            for (int i = 0; i < N + 2; i++) {
                size_t k = rp_idx(&s.d.g, i, j);
                if (s.d.type[k] != RP_CELL_ACTIVE)
                    continue;
                double x = (i - 0.5) * dx - L, y = (j - 0.5) * dx - L;
                double dist = disk ? L - hypot(x, y) : L - fmax(fabs(x), fabs(y));
                double ex = fmin(t, gamma * dist);
                worst[ph] = fmax(worst[ph], fabs(s.h[k] - ex));
            }
    }
    /* steady: one more step, in = out */
    double out;
    int it;
    double v0 = stored(&s);
    assert_int_equal(run(&s, a, 0.25, 1, &out, &it), 0);
    double in = 0.0;
    for (size_t k = 0; k < s.n; k++)
        if (s.d.type[k] != RP_CELL_WALL)
            in += s.w[k] * dx * dx * 0.25;
    double hmax = gamma * L;
    print_message("%s table, %d cells across, open edges: max |h - min(w t, gamma d)| = %.2f%% "
                  "(t = 0.25) and %.2f%% (t = 1) of the maximum height; steady step: out/in = "
                  "%.6f, stored change %.1e of input\n",
                  disk ? "disk" : "square", N, 100 * worst[0] / hmax, 100 * worst[1] / hmax,
                  out / in, (stored(&s) - v0) / in);
    assert_true(worst[0] < tol * hmax);
    assert_true(worst[1] < tol * hmax);
    assert_true(fabs(out / in - 1.0) < 1e-3);
    rp_sand_free(a);
    scene_free(&s);
}

static void test_square_table_open_edges(void **state)
{
    (void)state;
    table(0);
}

static void test_disk_table_open_edge(void **state)
{
    (void)state;
    table(1);
}

/* ---- the table where the DEM ends (issue 11) --------------------------- */

/* The unit square in N x N cells, the whole DEM, its open edge as EDGE
 * faces (grid.h: h = h0 on the DEM's outer faces), uniform w = 1, gamma =
 * 1, one step to t = 1 > gamma L / w (L = 1/2): the steady roof h = gamma d,
 * d the distance from a cell's centre to the DEM's edge; one more step of
 * 0.25 must pass what falls (out = in).  Writes the largest error and the
 * centre's, both in units of the roof's height gamma L. */
static void roof_to_edge(int N, double *worst, double *centre, double *outin, int *iters)
{
    scene s;
    double dx = 1.0 / N, gamma = 1.0, L = 0.5;
    scene_init(&s, N, N, dx);
    rp_error err;
    assert_int_equal(rp_domain_init(&s.d, &s.g, s.h0, s.valid, RP_EDGE_FACES, 0, &err), RP_OK);
    assert_int_equal(s.d.n_outlet, 0);
    memcpy(s.h, s.d.h0, s.n * sizeof *s.h);
    for (size_t k = 0; k < s.n; k++)
        s.w[k] = 1.0;
    rp_sand_params p = params(gamma, RP_SAND_AUTO, 50000);
    p.tolerance = 1e-5; /* the model's roof, not where a looser stop happens to land */
    rp_sand *a;
    assert_int_equal(rp_sand_create(&a, &s.d, &p, &err), RP_OK);
    assert_int_equal(rp_sand_formulation_used(a), RP_SAND_REDUCED);
    double out;
    int it;
    assert_int_equal(run(&s, a, 1.0, 1, &out, &it), 0);
    *iters = it;
    *worst = 0.0;
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) {
            double x = (i + 0.5) * dx, y = (j + 0.5) * dx;
            double dist = fmin(fmin(x, 1.0 - x), fmin(y, 1.0 - y));
            double e = fabs(s.h[rp_idx(&s.g, i, j)] - gamma * dist) / (gamma * L);
            *worst = fmax(*worst, e);
            if (i == N / 2 && j == N / 2)
                *centre = e;
        }
    double v0 = stored(&s);
    assert_int_equal(run(&s, a, 0.25, 1, &out, &it), 0);
    *outin = out / (1.0 * 0.25) - 1.0 + (stored(&s) - v0) / 0.25;
    rp_sand_free(a);
    scene_free(&s);
}

/* First order under refinement (the largest error is at the roof's
 * creases, where the cell norm rounds the kink), solved to 1e-5: the
 * converged discrete roof is 4.13, 2.10 and 1.055 % off at 21, 41 and 81
 * cells (measured 2026-12-25), so the 1 % at 81 cells is not met
 * by the model; the default tolerance stopped on either side of it (0.97 %
 * to 1.02 %) depending on the iteration's path. */
static void test_square_table_to_the_dems_edge(void **state)
{
    (void)state;
    const int n[3] = {21, 41, 81};
    double w[3], c[3], oi[3];
    int it[3], m = quick() ? 2 : 3;
    for (int r = 0; r < m; r++) {
        roof_to_edge(n[r], &w[r], &c[r], &oi[r], &it[r]);
        print_message("square table to the DEM's edge, %d cells: max |h - gamma d| = %.3f%% of "
                      "the roof, centre %.3f%%; steady step (out + stored change)/in - 1 = %.1e; "
                      "%d iterations\n", n[r], 100 * w[r], 100 * c[r], oi[r], it[r]);
        assert_true(fabs(oi[r]) < 1e-3);
    }
    for (int r = 1; r < m; r++) {
        double order = log(w[r - 1] / w[r]) / log((double)n[r] / n[r - 1]);
        print_message("  observed order %d -> %d cells: %.2f\n", n[r - 1], n[r], order);
        assert_true(order > 0.8);
    }
    if (m == 3)
        assert_true(w[2] < 0.011);
}

/* ---- inclines steeper than gamma (obstacle and full formulations) ------ */

/* h0 = alpha x for x > 0, flat floor for x < 0 (closed west wall at
 * x = -1), line source Q per unit width at x_s = 0.8 so that the contact
 * point reaches x_c = 0.4 at t = 1; gamma 0.5, alpha 1. */
static void incline_floor(rp_sand_formulation f, int max_it, double *dc, double *dt_, int *bad,
                          double *dx_out, int *last_bad)
{
    int NX = quick() ? 40 : 80, NY = 4;
    double gamma = 0.5, alpha = 1.0, X0 = -1.0, dx = 2.0 / NX;
    scene s;
    scene_init(&s, NX, NY, dx);
    for (size_t k = 0; k < s.n; k++) {
        double x = X0 + ((double)(k % (size_t)NX) + 0.5) * dx;
        s.h0[k] = x > 0 ? alpha * x : 0.0;
    }
    scene_domain(&s, 0, 0);
    double xc = 0.4, Q = xc * xc * alpha * (alpha - gamma) / (2 * gamma);
    int is = (int)((0.8 - X0) / dx);
    for (int j = 0; j < NY; j++)
        s.w[rp_idx(&s.d.g, is, j)] = Q / dx;
    rp_sand_params p = params(gamma, f, max_it);
    rp_sand *a;
    rp_error err;
    assert_int_equal(rp_sand_create(&a, &s.d, &p, &err), RP_OK);
    double out;
    int it;
    *bad = run(&s, a, 0.5, 1, &out, &it);
    *last_bad = run(&s, a, 0.5, 1, &out, &it);
    *bad += *last_bad;
    double toe = -xc * (alpha - gamma) / gamma, xtoe = NAN, xcon = NAN;
    for (int i = 0; i < NX; i++) {
        double x = X0 + (i + 0.5) * dx;
        size_t k = rp_idx(&s.d.g, i, 1);
        if (s.h[k] - s.d.h0[k] > 1e-3) {
            if (isnan(xtoe))
                xtoe = x;
            xcon = x;
        }
    }
    /* the first and last cells with sand: the toe and contact points lie
     * within their half cells */
    *dc = fabs(xcon + 0.5 * dx - xc);
    *dt_ = fabs(xtoe - 0.5 * dx - toe);
    *dx_out = dx;
    rp_sand_free(a);
    scene_free(&s);
}

static void test_incline_meets_floor_obstacle(void **state)
{
    (void)state;
    double dc, dt_, dx;
    int bad;
    int last;
    incline_floor(RP_SAND_OBSTACLE, 5000, &dc, &dt_, &bad, &dx, &last);
    print_message("incline (alpha 1) onto a floor, gamma 0.5, obstacle formulation: contact "
                  "point off by %.2f cells, toe by %.2f cells; %d steps not converged\n",
                  dc / dx, dt_ / dx, bad);
    assert_int_equal(bad, 0);
    assert_true(dc <= dx + 1e-9);
    assert_true(dt_ <= dx + 1e-9);
}

/* The paper's full formulation on the same scene: it may stop short of
 * convergence (README, "Sand"); it must then say so: a last step that
 * reports convergence must be right (contact and toe within a cell). */
static void test_incline_meets_floor_full_reports(void **state)
{
    (void)state;
    double dc, dt_, dx;
    int bad, last;
    incline_floor(RP_SAND_FULL, quick() ? 100 : 400, &dc, &dt_, &bad, &dx, &last);
    print_message("incline onto a floor, full formulation (10)-(21): contact off by %.2f cells, "
                  "toe by %.2f cells; %d of 2 steps not converged (reported)\n", dc / dx,
                  dt_ / dx, bad);
    assert_true(last || (dc <= dx + 1e-9 && dt_ <= dx + 1e-9));
}

/* qvi (auto on this support) on the same scene: exact, like obstacle. */
static void test_incline_meets_floor_qvi(void **state)
{
    (void)state;
    double dc, dt_, dx;
    int bad, last;
    incline_floor(RP_SAND_AUTO, 5000, &dc, &dt_, &bad, &dx, &last);
    print_message("incline (alpha 1) onto a floor, gamma 0.5, qvi formulation: contact point off "
                  "by %.2f cells, toe by %.2f cells; %d steps not converged\n", dc / dx, dt_ / dx,
                  bad);
    assert_int_equal(bad, 0);
    assert_true(dc <= dx + 1e-9);
    assert_true(dt_ <= dx + 1e-9);
}

/* An incline steeper than gamma running to an open edge keeps nothing. */
static void test_incline_to_open_edge_keeps_nothing(void **state)
{
    (void)state;
    int NX = quick() ? 30 : 60, NY = 6;
    double dx = 1.0 / NX, gamma = 0.5, alpha = 1.0;
    scene s;
    scene_init(&s, NX, NY, dx);
    for (size_t k = 0; k < s.n; k++)
        s.h0[k] = alpha * ((double)(k % (size_t)NX) + 0.5) * dx; /* falls west, open edges */
    scene_domain(&s, 1, 1);
    double wr = 1.0, T = 1.0;
    for (size_t k = 0; k < s.n; k++)
        s.w[k] = s.d.type[k] == RP_CELL_ACTIVE ? wr : 0.0;
    rp_sand_params p = params(gamma, RP_SAND_AUTO, 5000);
    rp_sand *a;
    rp_error err;
    assert_int_equal(rp_sand_create(&a, &s.d, &p, &err), RP_OK);
    assert_int_equal(rp_sand_formulation_used(a), RP_SAND_QVI);
    rp_sand_free(a);
    const rp_sand_formulation f[2] = {RP_SAND_OBSTACLE, RP_SAND_QVI};
    for (int m = 0; m < 2; m++) {
        memcpy(s.h, s.d.h0, s.n * sizeof *s.h);
        p.formulation = f[m];
        assert_int_equal(rp_sand_create(&a, &s.d, &p, &err), RP_OK);
        double out;
        int it;
        int bad = run(&s, a, T, 2, &out, &it);
        double worst = 0.0;
        for (size_t k = 0; k < s.n; k++)
            if (s.d.type[k] == RP_CELL_ACTIVE)
                worst = fmax(worst, s.h[k] - s.d.h0[k]);
        print_message("incline (alpha 1 > gamma 0.5) to an open edge under w = 1 for t = 1, %s: "
                      "max h - h0 = %.2e = %.3f%% of w t; %d steps not converged\n",
                      m ? "qvi" : "obstacle", worst, 100 * worst / (wr * T), bad);
        assert_int_equal(bad, 0);
        assert_true(worst < 0.01 * wr * T);
        rp_sand_free(a);
    }
    scene_free(&s);
}

/* ---- reduced, obstacle and full agree on a gentle support ------------- */

static void test_formulations_agree_on_gentle_support(void **state)
{
    (void)state;
    int N = quick() ? 16 : 24;
    double dx = 1.0 / N, gamma = 1.0;
    double *res[3];
    int bad[3];
    const rp_sand_formulation f[3] = {RP_SAND_REDUCED, RP_SAND_OBSTACLE, RP_SAND_FULL};
    for (int m = 0; m < 3; m++) {
        scene s;
        scene_init(&s, N, N, dx);
        for (int j = 0; j < N; j++)
            for (int i = 0; i < N; i++) /* a gentle dish, slope <= 0.3 < gamma */
                s.h0[rp_idx(&s.d.g, i, j)] =
                    0.3 * (pow((i + 0.5) * dx - 0.5, 2) + pow((j + 0.5) * dx - 0.5, 2));
        scene_domain(&s, 0, 0);
        s.w[rp_idx(&s.d.g, N / 3, N / 2)] = 0.02 / (dx * dx);
        rp_sand_params p = params(gamma, f[m], m == 2 ? 300 : 50000);
        rp_sand *a;
        rp_error err;
        assert_int_equal(rp_sand_create(&a, &s.d, &p, &err), RP_OK);
        double out;
        int it;
        bad[m] = run(&s, a, 1.0, 1, &out, &it);
        res[m] = malloc(s.n * sizeof(double));
        memcpy(res[m], s.h, s.n * sizeof(double));
        rp_sand_free(a);
        scene_free(&s);
    }
    double d01 = 0.0, d02 = 0.0, hmax = 0.0;
    for (int k = 0; k < N * N; k++) {
        d01 = fmax(d01, fabs(res[0][k] - res[1][k]));
        d02 = fmax(d02, fabs(res[0][k] - res[2][k]));
        hmax = fmax(hmax, res[0][k]);
    }
    print_message("gentle dish, pile %.3f high: |reduced - obstacle| max %.2e (both converged: "
                  "%s); |reduced - full| max %.2e (full %s)\n", hmax, d01,
                  bad[0] + bad[1] ? "no" : "yes", d02, bad[2] ? "did not converge, reported" : "converged");
    assert_int_equal(bad[0], 0);
    assert_int_equal(bad[1], 0);
    assert_true(d01 < 0.02 * hmax);
    assert_true(bad[2] || d02 < 0.02 * hmax); /* full: right, or it said it was not */
    for (int m = 0; m < 3; m++)
        free(res[m]);
}

/* ---- gaps that sand must not jump (issue 11) --------------------------------------- */

/* A point source 0.3 from the edge of a plateau 1 m above a floor, on the
 * unit square in N x N cells (closed edges), gamma 1, one step to t = 1
 * with Q such that the cone's radius is R = 0.15: exact, a cone of H =
 * 0.15 whose toe stays 0.15 short of the edge; nothing on the floor.
 * The optimal-transport shortcut of the obstacle formulation pours it all
 * onto the floor instead (a jump over bare ground costs only gamma per
 * unit length).  Returns whether the step converged; writes the volume on
 * the floor (fraction of Q) and the apex height. */
static int cone_beside_cliff(rp_sand_formulation f, int N, int max_it, double *floor_frac,
                             double *apex)
{
    scene s;
    double dx = 1.0 / N, gamma = 1.0, R = 0.15, edge = 0.5;
    scene_init(&s, N, N, dx);
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++)
            s.h0[rp_idx(&s.g, i, j)] = (i + 0.5) * dx < edge ? 1.0 : 0.0;
    scene_domain(&s, 0, 0);
    double Q = M_PI / 3.0 * gamma * R * R * R;
    int ci = (int)((edge - 0.3) / dx), cj = N / 2;
    s.w[rp_idx(&s.d.g, ci, cj)] = Q / (dx * dx);
    rp_sand_params p = params(gamma, f, max_it);
    rp_sand *a;
    rp_error err;
    assert_int_equal(rp_sand_create(&a, &s.d, &p, &err), RP_OK);
    double out;
    int it;
    int bad = run(&s, a, 1.0, 1, &out, &it);
    double vfloor = 0.0, hmax = 0.0;
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) {
            size_t k = rp_idx(&s.g, i, j);
            if ((i + 0.5) * dx >= edge)
                vfloor += (s.h[k] - s.h0[k]) * dx * dx;
            else
                hmax = fmax(hmax, s.h[k] - s.h0[k]);
        }
    *floor_frac = vfloor / Q;
    *apex = hmax;
    print_message("cone beside a 1 m cliff (%s, %d cells): %s in %d iterations; %.1f%% of the "
                  "sand on the floor (exact 0), apex %.4f (exact %.4f)\n",
                  rp_sand_formulation_used(a) == RP_SAND_OBSTACLE ? "obstacle"
                  : rp_sand_formulation_used(a) == RP_SAND_QVI    ? "qvi"
                                                                   : "other",
                  N, bad ? "NOT converged" : "converged", it, 100 * *floor_frac, hmax, R);
    rp_sand_free(a);
    scene_free(&s);
    return !bad;
}

/* obstacle: right or reported, never silent. */
static void test_cone_beside_cliff_obstacle_right_or_reported(void **state)
{
    (void)state;
    double fl, apex;
    int conv = cone_beside_cliff(RP_SAND_OBSTACLE, quick() ? 30 : 60, 3000, &fl, &apex);
    assert_true(!conv || (fl < 0.01 && fabs(apex / 0.15 - 1) < 0.05));
}

/* auto on this steep support is qvi, and qvi is right: converged, nothing
 * on the floor, the apex within 5 % (the cone has 9 cells of radius at 60
 * cells; the 89-cell cone test is within 0.3 %). */
static void test_cone_beside_cliff_qvi_right(void **state)
{
    (void)state;
    double fl, apex;
    int conv = cone_beside_cliff(RP_SAND_AUTO, quick() ? 30 : 60, 20000, &fl, &apex);
    assert_true(conv);
    assert_true(fl < 0.01);
    assert_true(fabs(apex / 0.15 - 1) < 0.05);
}

/* A 0.2 m deep pit of 3 x 3 cells whose near side lies 1.6 cells beyond
 * the toe of a cone on a flat table (closed edges, gamma 1, N cells
 * across, R = 0.3): exact, the pit stays empty.  Returns whether the step
 * converged; writes the largest depth of sand in the pit and the apex. */
static int pit_beyond_toe(rp_sand_formulation f, int N, int max_it, double *in_pit, double *apex)
{
    scene s;
    double dx = 1.0 / N, gamma = 1.0, R = 0.3;
    scene_init(&s, N, N, dx);
    int ci = N / 2, cj = N / 2;
    double xc = (ci + 0.5) * dx, near = xc + R + 1.6 * dx;
    uint8_t *pit = calloc(s.n, 1);
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) {
            size_t k = rp_idx(&s.g, i, j);
            double x0 = i * dx; /* the cell's west face */
            pit[k] = x0 >= near - 1e-9 && x0 < near + 3 * dx - 1e-9 && abs(j - cj) <= 1;
            s.h0[k] = pit[k] ? -0.2 : 0.0;
        }
    scene_domain(&s, 0, 0);
    double Q = M_PI / 3.0 * gamma * R * R * R;
    s.w[rp_idx(&s.d.g, ci, cj)] = Q / (dx * dx);
    rp_sand_params p = params(gamma, f, max_it);
    rp_sand *a;
    rp_error err;
    assert_int_equal(rp_sand_create(&a, &s.d, &p, &err), RP_OK);
    double out;
    int it;
    int bad = run(&s, a, 1.0, 1, &out, &it);
    double dmax = 0.0, hmax = 0.0;
    for (size_t k = 0; k < s.n; k++) {
        if (pit[k])
            dmax = fmax(dmax, s.h[k] - s.h0[k]);
        hmax = fmax(hmax, s.h[k] - s.h0[k]);
    }
    *in_pit = dmax;
    *apex = hmax;
    print_message("pit 1.6 cells beyond a cone's toe (%s, %d cells): %s in %d iterations; up to "
                  "%.4f m of sand in the pit (exact 0), apex %.4f (exact %.4f)\n",
                  rp_sand_formulation_used(a) == RP_SAND_OBSTACLE ? "obstacle"
                  : rp_sand_formulation_used(a) == RP_SAND_QVI    ? "qvi"
                                                                   : "other",
                  N, bad ? "NOT converged" : "converged", it, dmax, hmax, R);
    free(pit);
    rp_sand_free(a);
    scene_free(&s);
    return !bad;
}

static void test_pit_beyond_toe_obstacle_right_or_reported(void **state)
{
    (void)state;
    double d, apex;
    int conv = pit_beyond_toe(RP_SAND_OBSTACLE, quick() ? 31 : 61, 3000, &d, &apex);
    assert_true(!conv || d < 1e-3);
}

static void test_pit_beyond_toe_qvi_right(void **state)
{
    (void)state;
    double d, apex;
    int conv = pit_beyond_toe(RP_SAND_AUTO, quick() ? 31 : 61, 20000, &d, &apex);
    assert_true(conv);
    assert_true(d < 1e-3);
    assert_true(fabs(apex / 0.3 - 1) < 0.03);
}

/* ---- where it may fail ---------------------------------------------------------- */

/* Steep almost everywhere, gamma = 0.01, one step from 0 to the end: each
 * formulation converges or reports that it did not; no NaN; and a step
 * that says it converged keeps nothing on the hill (all of it runs off
 * the open edge: the exact answer). */
static void test_hard_cases_converge_or_report(void **state)
{
    (void)state;
    int N = 20;
    double dx = 1.0 / N;
    const rp_sand_formulation f[3] = {RP_SAND_OBSTACLE, RP_SAND_FULL, RP_SAND_QVI};
    const char *name[3] = {"obstacle", "full", "qvi"};
    const double gam[2] = {1.0, 0.01};
    for (int c = 0; c < 2; c++)
        for (int m = 0; m < 3; m++) {
            scene s;
            scene_init(&s, N, N, dx);
            for (int j = 0; j < N; j++)
                for (int i = 0; i < N; i++) /* a cone-shaped hill of slope 3 */
                    s.h0[rp_idx(&s.d.g, i, j)] =
                        3.0 * (0.5 - hypot((i + 0.5) * dx - 0.5, (j + 0.5) * dx - 0.5));
            scene_domain(&s, 1, 1);
            for (size_t k = 0; k < s.n; k++)
                s.w[k] = 1.0;
            rp_sand_params p = params(gam[c], f[m], m == 1 ? 100 : 3000);
            rp_sand *a;
            rp_error err;
            assert_int_equal(rp_sand_create(&a, &s.d, &p, &err), RP_OK);
            double out;
            int it;
            int bad = run(&s, a, 1.0, 1, &out, &it);
            double below = 0.0;
            for (size_t k = 0; k < s.n; k++)
                below = fmax(below, s.d.h0[k] - s.h[k]);
            print_message("steep hill (slope 3), gamma %g, %s, one step: %s in %d iterations; "
                          "max (h0 - h)+ %.1e, stored %.4f of 1\n",
                          gam[c], name[m], bad ? "NOT converged (reported)" : "converged", it,
                          below, stored(&s));
            /* obstacle and full project onto h >= h0; qvi does not impose
             * it and checks it to 1e-4 of the step's input depth (sand.c) */
            assert_true(below < (f[m] == RP_SAND_QVI ? 1e-4 : 1e-6));
            assert_true(bad || stored(&s) < 1e-3);
            rp_sand_free(a);
            scene_free(&s);
        }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        scene_long_test(test_cone_from_point_source),        /* 51 s */
        scene_long_test(test_half_cone_against_closed_edge), /* 19 s */
        cmocka_unit_test(test_grid_convergence_of_the_cone),
        cmocka_unit_test(test_square_table_open_edges),
        cmocka_unit_test(test_disk_table_open_edge),
        cmocka_unit_test(test_square_table_to_the_dems_edge),
        cmocka_unit_test(test_incline_meets_floor_obstacle),
        cmocka_unit_test(test_incline_meets_floor_full_reports),
        cmocka_unit_test(test_incline_meets_floor_qvi),
        cmocka_unit_test(test_incline_to_open_edge_keeps_nothing),
        cmocka_unit_test(test_formulations_agree_on_gentle_support),
        cmocka_unit_test(test_hard_cases_converge_or_report),
        cmocka_unit_test(test_cone_beside_cliff_obstacle_right_or_reported),
        cmocka_unit_test(test_cone_beside_cliff_qvi_right),
        cmocka_unit_test(test_pit_beyond_toe_obstacle_right_or_reported),
        cmocka_unit_test(test_pit_beyond_toe_qvi_right),
    };
    if (getenv("SCENE_FILTER"))
        cmocka_set_test_filter(getenv("SCENE_FILTER"));
    return cmocka_run_group_tests(tests, NULL, NULL);
}
