/* test_step.c - the step-method interface (step.h): one oracle for every
 * registered method.
 *
 * Each method of rp_step_methods[] runs two steps of rain (water) or a
 * point source (sand) on a small closed bowl, through the function table
 * only, and must: keep h >= h0 on ACTIVE cells; conserve mass (volume
 * stored = volume in, the bowl is closed); give a flux whose divergence
 * matches the step (dt div q = h_prev + w dt - h, eq. 8) to the method's
 * own tolerance; describe itself; and restore its warm start exactly
 * (state_get after step 1, then state_set into a fresh instance, gives the
 * same step 2 bit for bit).  The water methods agree with each other on a
 * step that fills the bowl without spilling.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "repose/core/grid.h"
#include "repose/core/stencil.h"
#include "repose/solve/sand.h"
#include "repose/solve/step.h"

enum { N = 15 };

/* A paraboloid bowl h0 = 0.01 r^2 on 15 x 15 cells of 2 m, closed edges. */
static void make_bowl(rp_domain *d)
{
    rp_grid g = {N, N, 2.0, 2.0};
    double dem[N * N];
    uint8_t valid[N * N];
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) {
            double x = 2.0 * (i - N / 2), y = 2.0 * (j - N / 2);
            dem[rp_idx(&g, i, j)] = 0.01 * (x * x + y * y);
            valid[rp_idx(&g, i, j)] = 1;
        }
    rp_error err;
    assert_int_equal(rp_domain_init(d, &g, dem, valid, 0, 0, &err), RP_OK);
}

static rp_step_params params_for(const rp_step_method *m)
{
    rp_step_params p = {.gamma = m->sand ? 1.0 : 0.0, .r1 = 4, .r2 = 4, .r3 = 4, .r4 = 0.075,
                        .theta = 1.0, .omega = 1.4, .tolerance = 1e-4,
                        .max_iterations = m->sand ? 20000 : 2000,
                        .formulation = RP_SAND_AUTO,
                        .flat_threshold_m = RP_FLAT_THRESHOLD_DEFAULT_M};
    return p;
}

/* The input of the test: rain everywhere for water, a point source in the
 * bowl's bottom cell for sand (m/s). */
static void input_for(const rp_step_method *m, const rp_domain *d, double *w)
{
    size_t n = rp_ncells(&d->g);
    for (size_t k = 0; k < n; k++)
        w[k] = m->sand ? 0.0 : 1e-5;
    if (m->sand)
        w[rp_idx(&d->g, N / 2, N / 2)] = 5e-4;
}

typedef struct {
    double h1[N * N], h2[N * N];
    rp_step_report rep1, rep2;
} two_steps;

static void run_two(const rp_step_method *m, const rp_domain *d, two_steps *out,
                    double *state, size_t *n_state)
{
    size_t n = rp_ncells(&d->g);
    rp_step_params p = params_for(m);
    void *self = NULL;
    rp_error err;
    assert_int_equal(m->create(&self, d, &p, &err), RP_OK);
    assert_non_null(self);
    double w[N * N];
    input_for(m, d, w);
    const double dt = 600.0;
    assert_int_equal(m->step(self, dt, d->h0, w, out->h1, &out->rep1, &err), RP_OK);
    *n_state = m->state_size(self);
    if (*n_state)
        m->state_get(self, state);
    assert_int_equal(m->step(self, dt, out->h1, w, out->h2, &out->rep2, &err), RP_OK);
    /* eq. 8 on the second step, with the method's own flux */
    double *qx = calloc(rp_nfx(&d->g), sizeof *qx), *qy = calloc(rp_nfy(&d->g), sizeof *qy);
    double *div = malloc(n * sizeof *div);
    unsigned failed = 0;
    assert_int_equal(m->flux(self, qx, qy, &failed, &err), RP_OK);
    rp_stencil_div(&d->g, qx, qy, div);
    double depth = 0.0, worst = 0.0;
    for (size_t k = 0; k < n; k++) {
        depth = fmax(depth, out->h2[k] - d->h0[k]);
        worst = fmax(worst, fabs(out->h1[k] + w[k] * dt - out->h2[k] - dt * div[k]));
    }
    assert_true(worst <= 1e-3 * depth);
    free(qx);
    free(qy);
    free(div);
    rp_step_description desc;
    m->describe(self, &desc);
    assert_non_null(desc.method);
    assert_true(desc.formulation[0] != 0);
    assert_true(m->sand == (desc.formulation_name != NULL));
    char text[512];
    m->report_text(&out->rep2, text, sizeof text);
    m->free(self);
}

static void test_every_method_keeps_the_invariants(void **state)
{
    (void)state;
    rp_domain d;
    make_bowl(&d);
    size_t n = rp_ncells(&d.g);
    for (size_t a = 0; rp_step_methods[a]; a++) {
        const rp_step_method *m = rp_step_methods[a];
        two_steps *s = calloc(1, sizeof *s);
        double *st = malloc(64 * n * sizeof *st);
        size_t n_state = 0;
        run_two(m, &d, s, st, &n_state);
        assert_true(n_state <= 64 * n);
        assert_true(s->rep1.converged && s->rep2.converged);
        double w[N * N];
        input_for(m, &d, w);
        double vin = 0.0, stored = 0.0, below = 0.0, depth = 0.0;
        for (size_t k = 0; k < n; k++) {
            vin += 2.0 * w[k] * 600.0 * 4.0;
            stored += (s->h2[k] - d.h0[k]) * 4.0;
            below = fmax(below, d.h0[k] - s->h2[k]);
            depth = fmax(depth, s->h2[k] - d.h0[k]);
        }
        print_message("%s (%s): max (h0 - h)+ = %.3g m of a %.3g m pile; stored/in - 1 = %.3g\n",
                      m->name, m->sand ? "sand" : "water", below, depth, stored / vin - 1.0);
        /* the sand solvers' support check allows 1e-4 of the step's depth */
        assert_true(below <= (m->sand ? 1e-4 * depth : 1e-12));
        assert_true(fabs(stored - vin) <= 1e-3 * vin); /* a closed bowl keeps it all */
        free(s);
        free(st);
    }
    rp_domain_free(&d);
}

/* state_get / state_set: a fresh instance given the state after step 1
 * repeats step 2 exactly. */
static void test_every_method_restores_its_warm_start(void **state)
{
    (void)state;
    rp_domain d;
    make_bowl(&d);
    size_t n = rp_ncells(&d.g);
    for (size_t a = 0; rp_step_methods[a]; a++) {
        const rp_step_method *m = rp_step_methods[a];
        two_steps *s = calloc(1, sizeof *s);
        double *st = malloc(64 * n * sizeof *st);
        size_t n_state = 0;
        run_two(m, &d, s, st, &n_state);
        rp_step_params p = params_for(m);
        void *self = NULL;
        rp_error err;
        assert_int_equal(m->create(&self, &d, &p, &err), RP_OK);
        if (n_state)
            assert_int_equal(m->state_set(self, st, &err), RP_OK);
        double w[N * N], h2[N * N];
        rp_step_report rep;
        input_for(m, &d, w);
        assert_int_equal(m->step(self, 600.0, s->h1, w, h2, &rep, &err), RP_OK);
        assert_memory_equal(h2, s->h2, n * sizeof *h2);
        assert_int_equal(rep.iterations, s->rep2.iterations);
        m->free(self);
        free(s);
        free(st);
    }
    rp_domain_free(&d);
}

/* Before any lake reaches a sill (the bowl has none), water's exact step
 * and the augmented Lagrangian agree to alg's tolerance. */
static void test_water_methods_agree(void **state)
{
    (void)state;
    rp_domain d;
    make_bowl(&d);
    size_t n = rp_ncells(&d.g);
    const rp_step_method *dm = rp_step_method_find("direct", 0), *am = rp_step_method_find("alg", 0);
    assert_non_null(dm);
    assert_non_null(am);
    assert_null(rp_step_method_find("direct", 1)); /* sand has no exact step */
    two_steps *a = calloc(1, sizeof *a), *b = calloc(1, sizeof *b);
    double *st = malloc(64 * n * sizeof *st);
    size_t ns;
    run_two(dm, &d, a, st, &ns);
    run_two(am, &d, b, st, &ns);
    double depth = 0.0, diff = 0.0;
    for (size_t k = 0; k < n; k++) {
        depth = fmax(depth, a->h2[k] - d.h0[k]);
        diff = fmax(diff, fabs(a->h2[k] - b->h2[k]));
    }
    assert_true(depth > 0.0);
    assert_true(diff <= 1e-2 * depth);
    free(a);
    free(b);
    free(st);
    rp_domain_free(&d);
}

/* alg's own checks pass on a 1 % plane (20 x 20 cells of 10 m, open
 * edges) with a 1 m one-cell pit under 2 h of 5 mm/h, holding about 5 %
 * less in the pit than the exact step; through the step interface the
 * step is checked against the exact step and reported (exact-step), and
 * the bowl of the other tests, where alg is right, is not. */
static void test_alg_is_checked_against_the_exact_step(void **state)
{
    (void)state;
    enum { M = 20 };
    rp_grid g = {M, M, 10.0, 10.0};
    double dem[M * M], w[M * M], h[M * M], hp[M * M];
    uint8_t valid[M * M];
    for (int j = 0; j < M; j++)
        for (int i = 0; i < M; i++) {
            dem[rp_idx(&g, i, j)] = 0.01 * 10.0 * (M - 1 - i);
            valid[rp_idx(&g, i, j)] = 1;
            w[rp_idx(&g, i, j)] = 5e-3 / 3600.0;
        }
    dem[rp_idx(&g, 10, 10)] -= 1.0;
    rp_domain d;
    rp_error err;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 1, 0, &err), RP_OK);
    const rp_step_method *am = rp_step_method_find("alg", 0);
    rp_step_params p = params_for(am);
    p.tolerance = 1e-3;
    p.max_iterations = 300;
    void *self;
    assert_int_equal(am->create(&self, &d, &p, &err), RP_OK);
    memcpy(hp, d.h0, sizeof hp);
    rp_step_report rep;
    assert_int_equal(am->step(self, 7200.0, hp, w, h, &rep, &err), RP_OK);
    char names[256];
    rp_step_checks_text(rep.failed_checks, names, sizeof names);
    print_message("pit in a plane: alg %s (failed: %s), %.3g m from the exact step\n",
                  rep.converged ? "converged" : "not converged", names, rep.exact_step_diff_m);
    assert_false(rep.converged);
    assert_true(rep.failed_checks & RP_CHECK_EXACT_STEP);
    am->free(self);
    rp_domain_free(&d);

    make_bowl(&d);
    size_t n = rp_ncells(&d.g);
    double *wb = calloc(n, sizeof *wb), *hb = malloc(n * sizeof *hb);
    input_for(am, &d, wb);
    p = params_for(am);
    assert_int_equal(am->create(&self, &d, &p, &err), RP_OK);
    assert_int_equal(am->step(self, 3600.0, d.h0, wb, hb, &rep, &err), RP_OK);
    print_message("bowl: alg %.3g m from the exact step\n", rep.exact_step_diff_m);
    assert_false(rep.failed_checks & RP_CHECK_EXACT_STEP);
    am->free(self);
    free(wb);
    free(hb);
    rp_domain_free(&d);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_every_method_keeps_the_invariants),
        cmocka_unit_test(test_every_method_restores_its_warm_start),
        cmocka_unit_test(test_water_methods_agree),
        cmocka_unit_test(test_alg_is_checked_against_the_exact_step),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
