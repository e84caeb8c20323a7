/* test_al.c - the augmented-Lagrangian skeleton (src/solve/al.c) on a toy
 * Lagrangian whose minimizer is known: L(q) = A/2 |q - q*|^2 on the open
 * faces, so one q step lands on q* and the driver must stop there.
 *
 * What the skeleton promises and is checked here: the arrays of a solver
 * come from its one table (double and byte arrays, cells, faces, slots);
 * the warm start is the carried arrays in table order (core q and lam
 * first) plus dt_prev, restored exactly and refused when a NONNEG entry
 * is negative or a value is not finite; the loop stops when the test
 * passes and reports the iteration limit otherwise; NaN/Inf aborts the
 * step with h = h_prev, q = 0 and the warm start zeroed; parameters out
 * of range are invalid arguments that name the parameter.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <math.h>
#include <string.h>

#include "../../src/solve/al_internal.h"
#include "repose/core/mac.h"

typedef struct {
    rp_al al;
    double *mult;     /* slots, carried, >= 0 */
    double *extra;    /* cells, carried */
    double *work;     /* faces */
    uint8_t *mask;    /* cells, bytes */
    double target;    /* q* on every open face */
    int poison_at;    /* iteration at which the q step writes NaN (0: never) */
    int iteration, passes_after;
    int cancel_at;    /* the test sets *cancel after this iteration (0: never) */
    volatile sig_atomic_t *cancel;
} toy;

static const rp_al_array toy_arrays[] = {
    RP_AL_ARRAY(toy, mult, RP_AL_SLOTS, RP_AL_CARRIED | RP_AL_NONNEG),
    RP_AL_ARRAY(toy, extra, RP_AL_CELLS, RP_AL_CARRIED),
    RP_AL_ARRAY(toy, work, RP_AL_FACES, 0),
    RP_AL_ARRAY(toy, mask, RP_AL_CELL_BYTES, 0),
};

static void toy_scale(rp_al *al) { (void)al; }
static void toy_begin(rp_al *al) { ((toy *)al)->iteration++; }

static rp_status toy_q(rp_al *al, rp_error *err)
{
    toy *t = (toy *)al;
    rp_csr_zero(&al->Aq);
    for (size_t f = 0; f < al->nf; f++) {
        int open = rp_mac_face_open(al->d, f);
        al->Aq.val[al->Aq.diag[f]] = open ? al->area : 1.0;
        al->bq[f] = open ? al->area * t->target : 0.0;
        if (t->poison_at && t->iteration == t->poison_at)
            al->bq[f] = NAN;
    }
    (void)err;
    return RP_OK;
}

static rp_status toy_h(rp_al *al, rp_error *err)
{
    (void)al;
    (void)err;
    return RP_OK;
}

static void toy_local(rp_al *al)
{
    toy *t = (toy *)al;
    for (size_t k = 0; k < 4 * al->nc; k++)
        t->mult[k] = 1.0;
    t->mask[0] = 1;
}

static void toy_multipliers(rp_al *al)
{
    for (size_t k = 0; k < al->nc; k++)
        ((toy *)al)->extra[k] = (double)k;
}

static int toy_test(rp_al *al, int n, rp_step_report *rep)
{
    toy *t = (toy *)al;
    rep->criterion = rp_mac_max_change(al->q, al->qbar, al->nf);
    rep->failed_checks = n >= t->passes_after ? 0 : RP_CHECK_CRITERION;
    if (t->cancel_at && n == t->cancel_at)
        *t->cancel = 1;
    return rep->failed_checks == 0;
}

static const rp_al_ops toy_ops = {
    "toy", toy_arrays, sizeof toy_arrays / sizeof *toy_arrays, toy_scale, toy_begin, toy_q, NULL,
    toy_h, toy_local, toy_multipliers, toy_test, NULL, NULL,
};

enum { NX = 5, NY = 4, NC = NX * NY };

static void make_domain(rp_domain *d)
{
    rp_grid g = {NX, NY, 2.0, 3.0};
    double dem[NC];
    uint8_t valid[NC];
    for (int k = 0; k < NC; k++) {
        dem[k] = 0.1 * k;
        valid[k] = 1;
    }
    rp_error err;
    assert_int_equal(rp_domain_init(d, &g, dem, valid, 0, 0, &err), RP_OK); /* closed: q unbounded */
}

static const rp_al_params good = {4.0, 1.0, 1.4, 1e-3, 10, 1e-3, NULL};

static void test_step_lands_on_the_minimizer_and_reports(void **state)
{
    (void)state;
    rp_domain d;
    make_domain(&d);
    rp_error err;
    toy *t = rp_al_new(sizeof *t, &d, &toy_ops, &good, 0, &err);
    assert_non_null(t);
    t->target = 0.25;
    t->passes_after = 3;
    double hp[NC], w[NC], h[NC], qx[(NX + 1) * NY], qy[NX * (NY + 1)];
    for (int k = 0; k < NC; k++) {
        hp[k] = d.h0[k];
        w[k] = 1e-3;
    }
    rp_step_report rep;
    assert_int_equal(rp_al_step(&t->al, 10.0, hp, w, h, qx, qy, &rep, &err), RP_OK);
    assert_true(rep.converged);
    assert_int_equal(rep.iterations, 3);
    assert_int_equal(rep.failed_checks, 0);
    /* the inner SOR (omega 1.4) contracts by 0.4 a sweep toward q* */
    for (size_t f = 0; f < t->al.nfx; f++)
        assert_true(fabs(qx[f] - (d.open_fx[f] ? 0.25 : 0.0)) < 1e-9);
    /* not passing within max_iterations: reported, with the failed check */
    t->passes_after = 1000;
    assert_int_equal(rp_al_step(&t->al, 10.0, hp, w, h, qx, qy, &rep, &err), RP_OK);
    assert_false(rep.converged);
    assert_int_equal(rep.iterations, good.max_iterations);
    assert_int_equal(rep.failed_checks, RP_CHECK_CRITERION | RP_CHECK_ITERATIONS);
    assert_string_equal(rp_step_check_name(0), "criterion"); /* bit 0 */
    rp_al_free(&t->al);
    rp_domain_free(&d);
}

static void test_warm_start_is_the_carried_arrays(void **state)
{
    (void)state;
    rp_domain d;
    make_domain(&d);
    rp_error err;
    toy *a = rp_al_new(sizeof *a, &d, &toy_ops, &good, 0, &err);
    toy *b = rp_al_new(sizeof *b, &d, &toy_ops, &good, 0, &err);
    assert_non_null(a);
    assert_non_null(b);
    size_t nf = a->al.nf, n = rp_al_state_size(&a->al);
    /* q, lam, mult (slots), extra, dt_prev */
    assert_int_equal(n, nf + NC + 4 * NC + NC + 1);
    a->target = 0.5;
    a->passes_after = 1;
    double hp[NC] = {0}, w[NC] = {0}, h[NC], qx[(NX + 1) * NY], qy[NX * (NY + 1)];
    memcpy(hp, d.h0, sizeof hp);
    rp_step_report rep;
    assert_int_equal(rp_al_step(&a->al, 7.0, hp, w, h, qx, qy, &rep, &err), RP_OK);
    double s1[2000], s2[2000];
    assert_true(n <= 2000);
    rp_al_state_get(&a->al, s1);
    assert_true(s1[n - 1] == 7.0);
    assert_true(s1[nf + NC] == 1.0);        /* the first slot of mult */
    assert_true(s1[nf + 5 * NC + 3] == 3.0); /* extra[3] */
    assert_int_equal(rp_al_state_set(&b->al, s1, &err), RP_OK);
    rp_al_state_get(&b->al, s2);
    assert_memory_equal(s1, s2, n * sizeof *s1);
    s1[nf + NC + 2] = -1.0; /* a NONNEG entry */
    assert_int_equal(rp_al_state_set(&b->al, s1, &err), RP_ERR_INPUT);
    assert_non_null(strstr(err.msg, "negative"));
    s1[nf + NC + 2] = 1.0;
    s1[nf + 5 * NC] = -1.0; /* extra may be negative */
    assert_int_equal(rp_al_state_set(&b->al, s1, &err), RP_OK);
    s1[0] = INFINITY;
    assert_int_equal(rp_al_state_set(&b->al, s1, &err), RP_ERR_INPUT);
    rp_al_free(&a->al);
    rp_al_free(&b->al);
    rp_domain_free(&d);
}

static void test_nonfinite_drops_the_warm_start(void **state)
{
    (void)state;
    rp_domain d;
    make_domain(&d);
    rp_error err;
    toy *t = rp_al_new(sizeof *t, &d, &toy_ops, &good, 0, &err);
    assert_non_null(t);
    t->target = 0.5;
    t->passes_after = 5;
    t->poison_at = 2;
    double hp[NC], w[NC] = {0}, h[NC], qx[(NX + 1) * NY], qy[NX * (NY + 1)];
    memcpy(hp, d.h0, sizeof hp);
    rp_step_report rep;
    assert_int_equal(rp_al_step(&t->al, 3.0, hp, w, h, qx, qy, &rep, &err), RP_ERR_NUMERIC);
    assert_true(rep.nonfinite && rep.nonfinite_iteration == 2);
    assert_true(rep.failed_checks & RP_CHECK_FINITE);
    assert_memory_equal(h, hp, sizeof h);
    for (size_t f = 0; f < t->al.nfx; f++)
        assert_true(qx[f] == 0.0);
    size_t n = rp_al_state_size(&t->al);
    double s[2000];
    rp_al_state_get(&t->al, s);
    for (size_t i = 0; i < n; i++)
        assert_true(s[i] == 0.0);
    rp_al_free(&t->al);
    rp_domain_free(&d);
}

/* A cancel request abandons the step at the next outer iteration and puts
 * the warm start back as it was when the step began (a checkpoint
 * written then resumes exactly). */
static void test_cancel_restores_the_warm_start(void **state)
{
    (void)state;
    rp_domain d;
    make_domain(&d);
    rp_error err;
    volatile sig_atomic_t stop = 0;
    rp_al_params p = good;
    p.cancel = &stop;
    toy *t = rp_al_new(sizeof *t, &d, &toy_ops, &p, 0, &err);
    assert_non_null(t);
    t->target = 0.5;
    t->passes_after = 1;
    double hp[NC], w[NC] = {0}, h[NC], qx[(NX + 1) * NY], qy[NX * (NY + 1)];
    memcpy(hp, d.h0, sizeof hp);
    rp_step_report rep;
    assert_int_equal(rp_al_step(&t->al, 3.0, hp, w, h, qx, qy, &rep, &err), RP_OK);
    size_t n = rp_al_state_size(&t->al);
    double before[2000], after[2000];
    rp_al_state_get(&t->al, before);
    t->target = 0.9; /* a step that would change q */
    t->passes_after = 5;
    t->cancel_at = 2;
    t->cancel = &stop;
    assert_int_equal(rp_al_step(&t->al, 5.0, hp, w, h, qx, qy, &rep, &err), RP_ERR_INTERRUPTED);
    assert_int_equal(rep.iterations, 2);
    rp_al_state_get(&t->al, after);
    assert_memory_equal(before, after, n * sizeof *before);
    rp_al_free(&t->al);
    rp_domain_free(&d);
}

static void test_parameters_are_named_invalid_arguments(void **state)
{
    (void)state;
    rp_error err;
    rp_al_params p = good;
    assert_int_equal(rp_al_check("toy", &p, &err), RP_OK);
    p.theta = 2.5;
    assert_int_equal(rp_al_check("toy", &p, &err), RP_ERR_INPUT);
    assert_non_null(strstr(err.msg, "invalid argument: theta"));
    p = good;
    p.flat_threshold_m = -1e-3;
    assert_int_equal(rp_al_check("toy", &p, &err), RP_ERR_INPUT);
    assert_non_null(strstr(err.msg, "flat_threshold_m"));
    p = good;
    p.max_iterations = 0;
    assert_int_equal(rp_al_check("toy", &p, &err), RP_ERR_INPUT);
    assert_non_null(strstr(err.msg, "max_iterations"));
    assert_int_equal(rp_al_check_positive("toy", "r9", NAN, NULL, &err), RP_ERR_INPUT);
    assert_non_null(strstr(err.msg, "r9"));
    assert_null(strstr(err.msg, "solver."));
}


/* ---- Anderson acceleration (al.c) on a toy fixed point -------------------

 * The carried cell array x is iterated by a slow fixed-point map in the
 * multiplier step, x_k <- 1 + rate_k (x_k - 1) while x_k <= 1 (rates 0.99,
 * 0.9, 0.5: plain iteration needs over 2,000 iterations to 1e-9), and
 * x_k <- 1 - KINK (x_k - 1) above 1, a map that an extrapolation past the
 * fixed point makes worse; a NONNEG slot array follows y = x - 1 (<= 0:
 * clipped at 0 when extrapolated).  The test passes when every x_k is
 * within 1e-9 of 1. */
typedef struct {
    rp_al al;
    double *x;        /* cells, carried */
    double *y;        /* slots, carried, >= 0 */
    double kink;
    int memory;       /* 0: no acceleration */
    int restart_at;   /* the test asks for a restart at this iteration (0: never) */
    int negative_y;   /* an extrapolated y below 0 was seen */
} fp;

static const rp_al_array fp_arrays[] = {
    RP_AL_ARRAY(fp, x, RP_AL_CELLS, RP_AL_CARRIED),
    RP_AL_ARRAY(fp, y, RP_AL_SLOTS, RP_AL_CARRIED | RP_AL_NONNEG),
};

static void fp_local(rp_al *al) { (void)al; }

static void fp_multipliers(rp_al *al)
{
    fp *t = (fp *)al;
    static const double rate[3] = {0.99, 0.9, 0.5};
    for (size_t k = 0; k < al->nc; k++) {
        t->negative_y |= t->y[4 * k] < 0.0;
        double e = t->x[k] - 1.0;
        t->x[k] = 1.0 + (e <= 0.0 ? rate[k % 3] * e : -t->kink * e);
        t->y[4 * k] = fmax(0.0, 1.0 - t->x[k]);
    }
}

static int fp_test(rp_al *al, int n, rp_step_report *rep)
{
    fp *t = (fp *)al;
    double e = 0.0;
    for (size_t k = 0; k < al->nc; k++)
        e = fmax(e, fabs(t->x[k] - 1.0));
    rep->criterion = e;
    rep->failed_checks = e <= 1e-9 ? 0 : RP_CHECK_CRITERION;
    if (n == t->restart_at)
        al->accel_restart = 1;
    return rep->failed_checks == 0;
}

static int fp_weights(rp_al *al, double *w)
{
    fp *t = (fp *)al;
    size_t o = al->nf + al->nc; /* after q and lam */
    for (size_t k = 0; k < al->nc; k++) {
        w[o + k] = 1.0;
        w[o + al->nc + 4 * k] = 1.0;
    }
    return t->memory;
}

/* fp's own begin and q step: toy's would read and write toy's fields past
 * the end of an fp (ASan: heap-buffer-overflow in toy_begin). */
static void fp_begin(rp_al *al) { (void)al; }

static rp_status fp_q(rp_al *al, rp_error *err)
{
    rp_csr_zero(&al->Aq);
    for (size_t f = 0; f < al->nf; f++) {
        al->Aq.val[al->Aq.diag[f]] = rp_mac_face_open(al->d, f) ? al->area : 1.0;
        al->bq[f] = 0.0;
    }
    (void)err;
    return RP_OK;
}

static const rp_al_ops fp_ops = {
    "fp", fp_arrays, sizeof fp_arrays / sizeof *fp_arrays, toy_scale, fp_begin, fp_q, NULL,
    toy_h, fp_local, fp_multipliers, fp_test, NULL, fp_weights,
};

/* One step of the fixed point from x = 0; its report in rep. */
static void fp_run(int memory, double kink, int restart_at, rp_step_report *rep, long *accel,
                   long *rejected)
{
    rp_domain d;
    make_domain(&d);
    rp_error err;
    rp_al_params p = good;
    p.max_iterations = 5000;
    fp *t = rp_al_new(sizeof *t, &d, &fp_ops, &p, 0, &err);
    assert_non_null(t);
    t->memory = memory;
    t->kink = kink;
    t->restart_at = restart_at;
    double hp[NC], w[NC], h[NC], qx[(NX + 1) * NY], qy[NX * (NY + 1)];
    for (int k = 0; k < NC; k++) {
        hp[k] = d.h0[k];
        w[k] = 1e-3;
    }
    assert_int_equal(rp_al_step(&t->al, 10.0, hp, w, h, qx, qy, rep, &err), RP_OK);
    for (size_t k = 0; k < t->al.nc; k++) {
        assert_true(fabs(t->x[k] - 1.0) <= 1e-9);
        assert_true(t->y[4 * k] >= 0.0);
    }
    assert_false(t->negative_y); /* clipped before the map saw it */
    *accel = t->al.accel_steps;
    *rejected = t->al.accel_rejected;
    rp_al_free(&t->al);
    rp_domain_free(&d);
}

static void test_anderson_acceleration_of_the_outer_fixed_point(void **state)
{
    (void)state;
    rp_step_report plain, fast, kinked, restarted, off;
    long a0, r0, a1, r1, a2, r2, a3, r3, a4, r4;
    fp_run(0, 0.5, 0, &plain, &a0, &r0);
    fp_run(5, 0.5, 0, &fast, &a1, &r1);
    fp_run(1, 20.0, 0, &kinked, &a2, &r2);
    fp_run(5, 0.5, 3, &restarted, &a3, &r3);
    fp_run(0, 20.0, 0, &off, &a4, &r4);
    print_message("fixed point: plain %d iterations; Anderson (m = 5) %d (%ld extrapolated, "
                  "%ld rejected); past a steep kink, m = 1, %d (%ld, %ld rejected); restarted at "
                  "iteration 3: %d\n",
                  plain.iterations, fast.iterations, a1, r1, kinked.iterations, a2, r2,
                  restarted.iterations);
    assert_true(plain.converged && fast.converged && kinked.converged && restarted.converged);
    assert_int_equal(a0, 0); /* memory 0: the plain iteration */
    assert_int_equal(plain.iterations, off.iterations); /* which the kink never touches */
    assert_true(plain.iterations > 2000);
    assert_true(fast.iterations * 10 < plain.iterations);
    assert_true(a1 > 0);
    /* the safeguard: extrapolations past the kink are refused, and the
     * step still ends on the fixed point, faster than the plain iteration */
    assert_true(r2 > 0);
    assert_true(kinked.iterations < plain.iterations);
    assert_true(restarted.iterations < plain.iterations);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_step_lands_on_the_minimizer_and_reports),
        cmocka_unit_test(test_warm_start_is_the_carried_arrays),
        cmocka_unit_test(test_nonfinite_drops_the_warm_start),
        cmocka_unit_test(test_cancel_restores_the_warm_start),
        cmocka_unit_test(test_parameters_are_named_invalid_arguments),
        cmocka_unit_test(test_anderson_acceleration_of_the_outer_fixed_point),
    };
    return cmocka_run_group_tests_name("al", tests, NULL, NULL);
}
