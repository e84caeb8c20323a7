/* test_inner_sor.c - projected point and line SOR (inner_sor.c) on
 * manufactured problems whose minimizer is known exactly.
 *
 * A is the screened 5-point Laplacian of an NX x NY grid of cells,
 *     (A x)_k = (4 + c) x_k - sum of the 4 neighbours' x   (c = 0.5),
 * symmetric positive definite.  For a chosen x*:
 *   - unbounded: b = A x*, so x* minimizes 1/2 x^T A x - b^T x;
 *   - bounded: lo and hi equal x* on chosen sets L and U, and
 *     b = A x* - mu + nu with mu > 0 on L, nu > 0 on U (0 elsewhere):
 *     then A x* - b = mu - nu is the KKT multiplier, with strict
 *     complementarity, so x* is the unique minimizer of the bounded QP of
 *     inner.h, and the unbounded minimizer of the same b breaks the bounds.
 * Checked: both relaxations reach x* (to 1e-10), the bounded one sits
 * exactly on its bounds on L and U; line relaxation (grid rows as lines)
 * and point relaxation agree; mixed lines and bounded points; a warm start
 * at the answer stops after one sweep; running out of sweeps is reported
 * in the result, not as an error; the refusals (omega outside (0, 2), a
 * bounded unknown in a line, a line longer than max_line). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "repose/core/inner.h"

enum { NX = 24, NY = 18, N = NX * NY };
#define SCREEN 0.5

typedef struct {
    rp_csr a;
    rp_grid g;
    double xs[N], b[N], lo[N], hi[N];
    uint8_t on_lo[N], on_hi[N];
    /* rows of the grid as lines */
    size_t start[NY + 1], idx[N];
    uint8_t member[N];
    rp_lines lines;
} problem;

static void build(problem *P)
{
    rp_error err;
    memset(P, 0, sizeof *P);
    P->g = (rp_grid){NX, NY, 1.0, 1.0};
    assert_int_equal(rp_csr_init(&P->a, N, 5 * N, &err), RP_OK);
    for (int j = 0; j < NY; j++)
        for (int i = 0; i < NX; i++) {
            int k = j * NX + i;
            if (i > 0) assert_int_equal(rp_csr_push(&P->a, (size_t)k - 1, &err), RP_OK);
            if (i < NX - 1) assert_int_equal(rp_csr_push(&P->a, (size_t)k + 1, &err), RP_OK);
            if (j > 0) assert_int_equal(rp_csr_push(&P->a, (size_t)(k - NX), &err), RP_OK);
            if (j < NY - 1) assert_int_equal(rp_csr_push(&P->a, (size_t)(k + NX), &err), RP_OK);
            assert_int_equal(rp_csr_end_row(&P->a, &err), RP_OK);
        }
    for (size_t r = 0; r < N; r++)
        for (size_t p = P->a.rowptr[r]; p < P->a.rowptr[r + 1]; p++)
            P->a.val[p] = P->a.col[p] == r ? 4.0 + SCREEN : -1.0;
    /* a smooth x* with both signs */
    for (int j = 0; j < NY; j++)
        for (int i = 0; i < NX; i++)
            P->xs[j * NX + i] = sin(0.3 * i) * cos(0.2 * j) + 0.1 * i - 0.05 * j;
    rp_csr_apply(&P->a, P->xs, P->b);
    for (int j = 0; j <= NY; j++)
        P->start[j] = (size_t)j * NX;
    for (size_t k = 0; k < N; k++) {
        P->idx[k] = k;
        P->member[k] = 1;
        P->lo[k] = -INFINITY;
        P->hi[k] = INFINITY;
    }
    P->lines = (rp_lines){NY, P->start, P->idx, P->member};
}

/* Bounds active on two blocks: x >= lo = x* on the west block with
 * multiplier mu = 0.7, x <= hi = x* on an east block with nu = 0.4;
 * elsewhere the bounds are loose by 0.5. */
static void add_bounds(problem *P)
{
    for (int j = 0; j < NY; j++)
        for (int i = 0; i < NX; i++) {
            int k = j * NX + i;
            P->on_lo[k] = i >= 2 && i < 8 && j >= 3 && j < 12;
            P->on_hi[k] = i >= 14 && i < 20 && j >= 6 && j < 15;
            P->lo[k] = P->on_lo[k] ? P->xs[k] : P->xs[k] - 0.5;
            P->hi[k] = P->on_hi[k] ? P->xs[k] : P->xs[k] + 0.5;
            P->b[k] -= P->on_lo[k] ? 0.7 : 0.0;
            P->b[k] += P->on_hi[k] ? 0.4 : 0.0;
        }
}

static rp_inner_result solve(problem *P, int use_lines, int bounded, double omega, double *x,
                             rp_status *st)
{
    rp_inner *s;
    rp_error err;
    assert_int_equal(rp_inner_sor_create(&s, NX, &err), RP_OK);
    assert_string_equal(s->name, "sor");
    rp_inner_problem pb = {&P->a, P->b, bounded ? P->lo : NULL, bounded ? P->hi : NULL,
                           use_lines ? &P->lines : NULL, &P->g, RP_INNER_CELLS};
    rp_inner_control c = {20000, 1e-13, omega};
    rp_inner_result r = {0, 0.0};
    *st = rp_inner_solve(s, &pb, &c, x, &r, &err);
    rp_inner_destroy(s);
    return r;
}

static double max_err(const double *x, const double *y)
{
    double e = 0.0;
    for (size_t k = 0; k < N; k++)
        e = fmax(e, fabs(x[k] - y[k]));
    return e;
}

static void test_unbounded_point_and_line_reach_the_solution(void **state)
{
    (void)state;
    problem *P = malloc(sizeof *P);
    build(P);
    double xp[N] = {0}, xl[N] = {0};
    rp_status st;
    rp_inner_result rp_ = solve(P, 0, 0, 1.5, xp, &st);
    assert_int_equal(st, RP_OK);
    rp_inner_result rl = solve(P, 1, 0, 1.5, xl, &st);
    assert_int_equal(st, RP_OK);
    double ep = max_err(xp, P->xs), el = max_err(xl, P->xs), d = max_err(xp, xl);
    print_message("unbounded: point SOR %d sweeps, error %.2e; line SOR %d sweeps, error %.2e; "
                  "|point - line| %.2e\n", rp_.sweeps, ep, rl.sweeps, el, d);
    assert_true(rp_.sweeps < 20000 && rp_.change <= 1e-13);
    assert_true(rl.sweeps < 20000 && rl.change <= 1e-13);
    assert_true(ep < 1e-10);
    assert_true(el < 1e-10);
    assert_true(d < 1e-10);
    /* a line solves its row exactly: fewer sweeps than point by point */
    assert_true(rl.sweeps < rp_.sweeps);
    rp_csr_free(&P->a);
    free(P);
}

/* omega 1 (Gauss-Seidel) and a strong over-relaxation reach the same x*. */
static void test_any_omega_in_range_converges(void **state)
{
    (void)state;
    problem *P = malloc(sizeof *P);
    build(P);
    const double om[3] = {0.8, 1.0, 1.8};
    for (int m = 0; m < 3; m++) {
        double x[N] = {0};
        rp_status st;
        rp_inner_result r = solve(P, m == 1, 0, om[m], x, &st);
        assert_int_equal(st, RP_OK);
        print_message("omega %.1f (%s): %d sweeps, error %.2e\n", om[m], m == 1 ? "lines" : "points",
                      r.sweeps, max_err(x, P->xs));
        assert_true(max_err(x, P->xs) < 1e-10);
    }
    rp_csr_free(&P->a);
    free(P);
}

static void test_bounds_active_point_relaxation(void **state)
{
    (void)state;
    problem *P = malloc(sizeof *P);
    build(P);
    add_bounds(P);
    /* the unbounded minimizer of the same b breaks both bounds */
    double xu[N] = {0};
    rp_status st;
    solve(P, 0, 0, 1.5, xu, &st);
    assert_int_equal(st, RP_OK);
    int below = 0, above = 0;
    for (size_t k = 0; k < N; k++) {
        below += xu[k] < P->lo[k] - 1e-6;
        above += xu[k] > P->hi[k] + 1e-6;
    }
    assert_true(below > 0 && above > 0);
    double x[N] = {0};
    rp_inner_result r = solve(P, 0, 1, 1.5, x, &st);
    assert_int_equal(st, RP_OK);
    int nl = 0, nh = 0;
    for (size_t k = 0; k < N; k++) {
        assert_true(x[k] >= P->lo[k] && x[k] <= P->hi[k]);
        if (P->on_lo[k]) { assert_true(x[k] == P->lo[k]); nl++; }
        if (P->on_hi[k]) { assert_true(x[k] == P->hi[k]); nh++; }
    }
    double e = max_err(x, P->xs);
    print_message("bounded: %d sweeps, error %.2e; %d unknowns on lo, %d on hi (the unbounded "
                  "minimizer breaks lo at %d, hi at %d)\n", r.sweeps, e, nl, nh, below, above);
    assert_true(e < 1e-10);
    rp_csr_free(&P->a);
    free(P);
}

/* Lines on the rows free of bounds, bounded points on the others (inner.h:
 * members of lines are unbounded; every other unknown is relaxed point by
 * point): the same x* as point relaxation. */
static void test_lines_and_bounded_points_mixed(void **state)
{
    (void)state;
    problem *P = malloc(sizeof *P);
    build(P);
    add_bounds(P);
    size_t nl = 0, m = 0;
    P->start[0] = 0;
    for (int j = 0; j < NY; j++) {
        int free_row = 1;
        for (int i = 0; i < NX; i++)
            free_row &= !P->on_lo[j * NX + i] && !P->on_hi[j * NX + i];
        for (int i = 0; i < NX; i++) {
            size_t k = (size_t)(j * NX + i);
            P->member[k] = (uint8_t)free_row;
            if (free_row) {
                P->idx[m++] = k;
                P->lo[k] = -INFINITY; /* line members carry no bound */
                P->hi[k] = INFINITY;
            }
        }
        if (free_row)
            P->start[++nl] = m;
    }
    assert_true(nl > 0 && nl < NY);
    P->lines.n_lines = nl;
    double xm[N] = {0}, xp[N] = {0};
    rp_status st;
    rp_inner_result r = solve(P, 1, 1, 1.5, xm, &st);
    assert_int_equal(st, RP_OK);
    solve(P, 0, 1, 1.5, xp, &st);
    assert_int_equal(st, RP_OK);
    print_message("%zu rows as lines, the rest bounded points: %d sweeps, error %.2e, |mixed - "
                  "point| %.2e\n", nl, r.sweeps, max_err(xm, P->xs), max_err(xm, xp));
    assert_true(max_err(xm, P->xs) < 1e-10);
    assert_true(max_err(xm, xp) < 1e-10);
    for (size_t k = 0; k < N; k++)
        if (P->on_lo[k])
            assert_true(xm[k] == P->lo[k]);
    rp_csr_free(&P->a);
    free(P);
}

/* A warm start at the answer: one sweep, nothing moves (to round-off).
 * Too few sweeps: RP_OK, the sweeps done and a change above atol. */
static void test_warm_start_and_sweep_limit(void **state)
{
    (void)state;
    problem *P = malloc(sizeof *P);
    build(P);
    rp_inner *s;
    rp_error err;
    assert_int_equal(rp_inner_sor_create(&s, NX, &err), RP_OK);
    rp_inner_problem pb = {&P->a, P->b, NULL, NULL, &P->lines, &P->g, RP_INNER_CELLS};
    double x[N];
    memcpy(x, P->xs, sizeof x);
    rp_inner_control c = {100, 1e-10, 1.5};
    rp_inner_result r;
    assert_int_equal(rp_inner_solve(s, &pb, &c, x, &r, &err), RP_OK);
    assert_int_equal(r.sweeps, 1);
    assert_true(r.change <= 1e-10);
    memset(x, 0, sizeof x);
    c.max_sweeps = 3;
    assert_int_equal(rp_inner_solve(s, &pb, &c, x, &r, &err), RP_OK);
    assert_int_equal(r.sweeps, 3);
    assert_true(r.change > 1e-10);
    c.max_sweeps = 0; /* no work: x untouched */
    x[0] = 42.0;
    assert_int_equal(rp_inner_solve(s, &pb, &c, x, &r, &err), RP_OK);
    assert_int_equal(r.sweeps, 0);
    assert_true(x[0] == 42.0);
    rp_inner_destroy(s);
    rp_csr_free(&P->a);
    free(P);
}

static void test_refusals(void **state)
{
    (void)state;
    problem *P = malloc(sizeof *P);
    build(P);
    rp_inner *s;
    rp_error err;
    double x[N] = {0};
    rp_inner_result r;
    assert_int_equal(rp_inner_sor_create(&s, NX, &err), RP_OK);
    rp_inner_problem pb = {&P->a, P->b, NULL, NULL, NULL, &P->g, RP_INNER_CELLS};
    const double bad_omega[4] = {0.0, 2.0, -1.0, NAN};
    for (int m = 0; m < 4; m++) {
        rp_inner_control c = {10, 1e-10, bad_omega[m]};
        assert_int_equal(rp_inner_solve(s, &pb, &c, x, &r, &err), RP_ERR_INTERNAL);
        assert_non_null(strstr(err.msg, "omega"));
    }
    rp_inner_control c = {10, 1e-10, 1.5};
    /* a bounded unknown inside a line */
    add_bounds(P);
    pb.lo = P->lo;
    pb.lines = &P->lines;
    assert_int_equal(rp_inner_solve(s, &pb, &c, x, &r, &err), RP_ERR_INTERNAL);
    assert_non_null(strstr(err.msg, "bounded"));
    rp_inner_destroy(s);
    /* a line longer than the room made at creation */
    assert_int_equal(rp_inner_sor_create(&s, NX - 1, &err), RP_OK);
    pb.lo = NULL;
    assert_int_equal(rp_inner_solve(s, &pb, &c, x, &r, &err), RP_ERR_INTERNAL);
    assert_non_null(strstr(err.msg, "line"));
    rp_inner_destroy(s);
    rp_inner_destroy(NULL); /* allowed */
    rp_csr_free(&P->a);
    free(P);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_unbounded_point_and_line_reach_the_solution),
        cmocka_unit_test(test_any_omega_in_range_converges),
        cmocka_unit_test(test_bounds_active_point_relaxation),
        cmocka_unit_test(test_lines_and_bounded_points_mixed),
        cmocka_unit_test(test_warm_start_and_sweep_limit),
        cmocka_unit_test(test_refusals),
    };
    return cmocka_run_group_tests_name("inner_sor", tests, NULL, NULL);
}
