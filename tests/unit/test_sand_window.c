/* test_sand_window.c - the active window of the sand step (step_sand.c).
 *
 * The window is invisible: the same steps on the whole DEM (solver.window:
 * off) give the same pile, to the solver's tolerance, everywhere on the
 * DEM and in mass; the window grows with the pile and when a step's sand
 * reaches an inner edge (the step is solved again, wider); where it reaches
 * a true open edge of the DEM the sand drains there as on the whole DEM;
 * and the checkpoint's state (window and warm start) repeats a step
 * exactly.  Flat tables of 100 x 100 cells (1 m), gamma = 0.6.  Figures are
 * printed.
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

#include "repose/core/grid.h"
#include "repose/solve/sand.h"
#include "repose/solve/step.h"

enum { N = 100 };
#define GAMMA 0.6
#define DT 600.0

typedef struct {
    rp_domain d;
    double *h, *hp, *w;
    size_t n;
} table;

static void table_init(table *t, int open_edge)
{
    rp_grid g = {N, N, 1.0, 1.0};
    t->n = rp_ncells(&g);
    double *dem = calloc(t->n, sizeof *dem);
    uint8_t *valid = malloc(t->n);
    memset(valid, 1, t->n);
    rp_error err;
    assert_int_equal(rp_domain_init(&t->d, &g, dem, valid,
                                    open_edge ? RP_EDGE_FACES : RP_EDGE_CLOSED, 0, &err),
                     RP_OK);
    free(dem);
    free(valid);
    t->h = calloc(t->n, sizeof *t->h);
    t->hp = calloc(t->n, sizeof *t->hp);
    t->w = calloc(t->n, sizeof *t->w);
}

static void table_free(table *t)
{
    rp_domain_free(&t->d);
    free(t->h);
    free(t->hp);
    free(t->w);
}

static rp_step_params params(int window)
{
    rp_step_params p = {.gamma = GAMMA, .r1 = 4, .r2 = 4, .r3 = 4, .theta = 1.0, .omega = 1.4,
                        .tolerance = 1e-3, .max_iterations = 20000,
                        .formulation = RP_SAND_AUTO,
                        .flat_threshold_m = RP_FLAT_THRESHOLD_DEFAULT_M, .window = window};
    return p;
}

/* What a run of `steps` steps from h (the table's h on entry) gives. */
typedef struct {
    double *h;           /* at the end */
    double out_m3;       /* drained through the open edge */
    int nx[8], ny[8];    /* the window after each step (the checkpoint's header) */
    int converged;
    long iterations;     /* outer iterations, summed */
} result;

static result run(const table *t, int window, int steps)
{
    const rp_step_method *m = rp_step_method_find("alg", 1);
    assert_non_null(m);
    rp_step_params p = params(window);
    void *self = NULL;
    rp_error err;
    assert_int_equal(m->create(&self, &t->d, &p, &err), RP_OK);
    result r = {.h = malloc(t->n * sizeof *r.h), .converged = 1};
    double *hp = malloc(t->n * sizeof *hp), *st = malloc(m->state_size(self) * sizeof *st);
    memcpy(r.h, t->h, t->n * sizeof *r.h);
    for (int k = 0; k < steps; k++) {
        rp_step_report rep;
        memcpy(hp, r.h, t->n * sizeof *hp);
        assert_int_equal(m->step(self, DT, hp, t->w, r.h, &rep, &err), RP_OK);
        r.converged &= rep.converged;
        r.iterations += rep.iterations;
        r.out_m3 += rep.volume_out_m3;
        m->state_get(self, st);
        r.nx[k] = (int)st[2];
        r.ny[k] = (int)st[3];
    }
    m->free(self);
    free(hp);
    free(st);
    return r;
}

static double stored(const table *t, const double *h)
{
    double v = 0.0;
    for (size_t k = 0; k < t->n; k++)
        v += h[k] - t->d.h0[k];
    return v;
}

/* max |a - b| over the DEM, and the pile's height in a */
static double diff(const table *t, const double *a, const double *b, double *height)
{
    double m = 0.0;
    *height = 0.0;
    for (size_t k = 0; k < t->n; k++) {
        m = fmax(m, fabs(a[k] - b[k]));
        *height = fmax(*height, a[k] - t->d.h0[k]);
    }
    return m;
}

/* The window and the whole DEM give the same pile: within 1 % of its
 * height everywhere (the tolerance 1e-3 of the criterion leaves piles
 * that far apart: sand.c, section 5), the same mass to round-off. */
static void same_pile(const table *t, const result *a, const result *b, double vin,
                      const char *what)
{
    double H, dh = diff(t, a->h, b->h, &H);
    double va = stored(t, a->h) + a->out_m3, vb = stored(t, b->h) + b->out_m3;
    print_message("%s: pile %.3f m high; window against whole DEM: max |dh| %.2e m (%.2f%% of "
                  "the height), stored + drained %.6g and %.6g m3 of %.6g; %ld and %ld "
                  "iterations, converged %d and %d\n",
                  what, H, dh, 100.0 * dh / H, va, vb, vin, a->iterations, b->iterations,
                  a->converged, b->converged);
    assert_true(a->converged && b->converged);
    assert_true(H > 0.5);
    assert_true(dh <= 1e-2 * H);
    assert_true(fabs(va - vin) <= 1e-9 * vin);
    assert_true(fabs(vb - vin) <= 1e-9 * vin);
}

/* A point source near the middle of a closed table, three steps: the
 * window grows with the pile (never shrinking), stays far smaller than the DEM, and gives
 * the whole DEM's pile. */
static void test_growing_cone_matches_the_whole_dem(void **state)
{
    (void)state;
    table t;
    table_init(&t, 0);
    const double V = 80.0; /* m3 a step: a cone of radius 8 cells after 4 */
    t.w[rp_idx(&t.d.g, 47, 52)] = V / DT;
    result a = run(&t, RP_WINDOW_AUTO, 3), b = run(&t, RP_WINDOW_OFF, 3);
    print_message("windows after each step: %d x %d, %d x %d, %d x %d of %d x %d\n", a.nx[0],
                  a.ny[0], a.nx[1], a.ny[1], a.nx[2], a.ny[2], N, N);
    same_pile(&t, &a, &b, 3 * V, "growing cone, 3 steps");
    /* it never shrinks and has grown by the end; whether a step needs a
     * wider one than the last depends on where the pile's toe ended */
    assert_true(a.nx[1] >= a.nx[0] && a.nx[2] >= a.nx[1] && a.nx[2] > a.nx[0]);
    assert_true(a.nx[2] < N / 2 && a.ny[2] < N / 2);
    assert_int_equal(b.nx[2], N);
    free(a.h);
    free(b.h);
    table_free(&t);
}

/* A column left standing in h_prev (no input, so the margin is the least)
 * collapses into a cone wider than the first window: the step reaches the
 * inner edges, is solved again wider, and gives the whole DEM's pile. */
static void test_collapse_past_the_margin_grows_the_window(void **state)
{
    (void)state;
    table t;
    table_init(&t, 0);
    const double V = 200.0; /* a cone of radius 6.8 cells, the first window 5 */
    t.h[rp_idx(&t.d.g, 50, 50)] = V;
    result a = run(&t, RP_WINDOW_AUTO, 1), b = run(&t, RP_WINDOW_OFF, 1);
    print_message("collapse: first window 11 x 11, accepted %d x %d\n", a.nx[0], a.ny[0]);
    same_pile(&t, &a, &b, V, "collapsing column");
    assert_true(a.nx[0] > 11 && a.ny[0] > 11);
    free(a.h);
    free(b.h);
    table_free(&t);
}

/* A source five cells from the east edge of a table with open edges: the
 * window reaches the DEM's own edge, which drains as it does on the whole
 * DEM (the inner edges do not). */
static void test_open_dem_edge_still_drains(void **state)
{
    (void)state;
    table t;
    table_init(&t, 1);
    const double V = 80.0;
    t.w[rp_idx(&t.d.g, N - 6, 50)] = V / DT;
    result a = run(&t, RP_WINDOW_AUTO, 2), b = run(&t, RP_WINDOW_OFF, 2);
    print_message("source by the open edge: drained %.4g m3 (window) and %.4g m3 (whole DEM) "
                  "of %.4g; window %d x %d\n",
                  a.out_m3, b.out_m3, 2 * V, a.nx[1], a.ny[1]);
    same_pile(&t, &a, &b, 2 * V, "source by an open edge");
    assert_true(a.out_m3 > 0.05 * 2 * V);
    assert_true(fabs(a.out_m3 - b.out_m3) <= 1e-2 * b.out_m3);
    assert_true(a.nx[1] < N / 2);
    free(a.h);
    free(b.h);
    table_free(&t);
}

/* The state after step 1 (window and warm start) given to a new stepper
 * repeats step 2 bit for bit, also when step 2 widens the window. */
static void test_state_round_trip_with_the_window(void **state)
{
    (void)state;
    table t;
    table_init(&t, 0);
    t.w[rp_idx(&t.d.g, 40, 60)] = 80.0 / DT;
    const rp_step_method *m = rp_step_method_find("alg", 1);
    rp_step_params p = params(RP_WINDOW_AUTO);
    void *a = NULL, *b = NULL;
    rp_error err;
    assert_int_equal(m->create(&a, &t.d, &p, &err), RP_OK);
    assert_int_equal(m->create(&b, &t.d, &p, &err), RP_OK);
    size_t ns = m->state_size(a);
    double *st = malloc(ns * sizeof *st), *st2 = malloc(ns * sizeof *st2);
    double *h1 = malloc(t.n * sizeof *h1), *h2 = malloc(t.n * sizeof *h2),
           *h2b = malloc(t.n * sizeof *h2b);
    rp_step_report r1, r2, r2b;
    assert_int_equal(m->step(a, DT, t.h, t.w, h1, &r1, &err), RP_OK);
    m->state_get(a, st);
    assert_int_equal(m->step(a, DT, h1, t.w, h2, &r2, &err), RP_OK);
    assert_int_equal(m->state_set(b, st, &err), RP_OK);
    m->state_get(b, st2);
    assert_memory_equal(st, st2, ns * sizeof *st);
    assert_int_equal(m->step(b, DT, h1, t.w, h2b, &r2b, &err), RP_OK);
    assert_memory_equal(h2, h2b, t.n * sizeof *h2);
    assert_int_equal(r2.iterations, r2b.iterations);
    /* a window that does not fit is refused, naming it */
    st[2] = N + 1;
    assert_int_equal(m->state_set(b, st, &err), RP_ERR_INPUT);
    assert_non_null(strstr(err.msg, "window"));
    m->free(a);
    m->free(b);
    free(st);
    free(st2);
    free(h1);
    free(h2);
    free(h2b);
    table_free(&t);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_growing_cone_matches_the_whole_dem),
        cmocka_unit_test(test_collapse_past_the_margin_grows_the_window),
        cmocka_unit_test(test_open_dem_edge_still_drains),
        cmocka_unit_test(test_state_round_trip_with_the_window),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
