/* test_storm.c - hyetographs (sources.h) and losses (losses.h).
 *
 * A hyetograph's integral over any interval is exact for both joins:
 * checked against integrals worked by hand (rectangles and trapezoids)
 * over intervals that straddle its points, lie before the first and after
 * the last, and against the sum of many small steps; a discharge
 * hyetograph spreads exactly its volume.  Losses take min(e dt, h - h0)
 * from ACTIVE cells only, never below the ground, and the volume they
 * report is the volume the surface lost.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "repose/core/georef.h"
#include "repose/core/grid.h"
#include "repose/solve/losses.h"
#include "repose/solve/sources.h"

enum { NX = 4, NY = 3 };

static void make_domain(rp_georef *ref, rp_domain *d, int wall_cell)
{
    memset(ref, 0, sizeof *ref);
    ref->g = (rp_grid){NX, NY, 5.0, 2.0};
    double gt[6] = {0.0, 5.0, 0.0, 6.0, 0.0, -2.0};
    memcpy(ref->geotransform, gt, sizeof gt);
    double dem[NX * NY];
    uint8_t valid[NX * NY];
    for (int k = 0; k < NX * NY; k++) {
        dem[k] = 10.0;
        valid[k] = k != wall_cell;
    }
    rp_error err;
    /* closed edges, nodata walls */
    assert_int_equal(rp_domain_init(d, &ref->g, dem, valid, 0, 0, &err), RP_OK);
}

/* points (0, 0), (10, 20), (30, 5), (60, 0) */
static const double T4[4] = {0.0, 10.0, 30.0, 60.0}, V4[4] = {0.0, 20.0, 5.0, 0.0};

static double integral_of(int linear, double a, double b)
{
    rp_georef ref;
    rp_domain d;
    make_domain(&ref, &d, -1);
    rp_source_spec spec = {.shape = RP_SHAPE_UNIFORM, .start_s = 0.0, .end_s = INFINITY,
                           .series_t_s = T4, .series_v = V4, .n_series = 4, .linear = linear};
    rp_sources s;
    rp_error err;
    assert_int_equal(rp_sources_init(&s, &spec, 1, &d, &ref, &err), RP_OK);
    double v = rp_sources_integral(&s, 0, a, b);
    rp_sources_free(&s);
    rp_domain_free(&d);
    return v;
}

static void test_step_integrals(void **state)
{
    (void)state;
    /* step: 0 on [0, 10), 20 on [10, 30), 5 on [30, 60), 0 after */
    assert_true(fabs(integral_of(0, 5.0, 15.0) - 100.0) < 1e-12);
    assert_true(fabs(integral_of(0, 25.0, 40.0) - (5 * 20.0 + 10 * 5.0)) < 1e-12);
    assert_true(fabs(integral_of(0, 0.0, 100.0) - (400.0 + 150.0)) < 1e-12);
    assert_true(integral_of(0, 60.0, 90.0) == 0.0);
    assert_true(integral_of(0, -5.0, 0.0) == 0.0);
}

static void test_linear_integrals(void **state)
{
    (void)state;
    /* linear: ramp 0 -> 20 over [0, 10], 20 -> 5 over [10, 30], 5 -> 0 over [30, 60] */
    assert_true(fabs(integral_of(1, 0.0, 10.0) - 100.0) < 1e-12);
    /* [5, 20]: 5 s of the ramp from 10 to 20 (75), then 10 s from 20 to 12.5 (162.5) */
    assert_true(fabs(integral_of(1, 5.0, 20.0) - (75.0 + 162.5)) < 1e-12);
    assert_true(fabs(integral_of(1, 0.0, 60.0) - (100.0 + 250.0 + 75.0)) < 1e-12);
    assert_true(integral_of(1, 60.0, 1e6) == 0.0); /* the last value, 0, holds */
}

/* The mean rates of many small steps add up to the whole integral, and a
 * discharge hyetograph spreads exactly its volume over the cells. */
static void test_steps_add_up_and_discharge(void **state)
{
    (void)state;
    rp_georef ref;
    rp_domain d;
    make_domain(&ref, &d, 5);
    rp_source_spec spec = {.shape = RP_SHAPE_UNIFORM, .is_discharge = 1, .start_s = 2.0,
                           .end_s = 50.0, .series_t_s = T4, .series_v = V4, .n_series = 4,
                           .linear = 1};
    rp_sources s;
    rp_error err;
    assert_int_equal(rp_sources_init(&s, &spec, 1, &d, &ref, &err), RP_OK);
    double w[NX * NY], vol = 0.0, dt = 0.7;
    for (double t = 0.0; t < 70.0; t += dt) {
        rp_sources_rate(&s, t, t + dt, w);
        assert_true(w[5] == 0.0); /* the WALL cell gets nothing */
        for (int k = 0; k < NX * NY; k++)
            vol += w[k] * dt * ref.g.dx * ref.g.dy;
    }
    /* m^3/s over [2, 50]: the linear function's integral */
    double want = rp_sources_integral(&s, 0, 0.0, 70.0);
    double by_hand = (100.0 - 0.5 * 2.0 * 4.0) + 250.0 + (75.0 - 0.5 * 10.0 * (5.0 / 3.0));
    assert_true(fabs(want - by_hand) < 1e-12);
    assert_true(fabs(vol - want) < 1e-12 * want);
    rp_sources_free(&s);
    rp_domain_free(&d);
}

static void test_losses_take_standing_water_only(void **state)
{
    (void)state;
    rp_georef ref;
    rp_domain d;
    make_domain(&ref, &d, 5);
    double h[NX * NY], e[NX * NY];
    for (int k = 0; k < NX * NY; k++) {
        h[k] = d.h0[k] + 0.001 * k; /* cell 0 dry, the others 1 mm ... 11 mm */
        e[k] = 1e-4;                /* 0.4 mm in 4 s */
    }
    e[2] = 1.0; /* far more than its 2 mm */
    double before = 0.0, after = 0.0;
    for (int k = 0; k < NX * NY; k++)
        if (d.type[k] == RP_CELL_ACTIVE)
            before += (h[k] - d.h0[k]) * ref.g.dx * ref.g.dy;
    double lost = rp_losses_apply(&d, e, 4.0, h);
    for (int k = 0; k < NX * NY; k++) {
        assert_true(h[k] >= d.h0[k]);
        if (d.type[k] == RP_CELL_ACTIVE)
            after += (h[k] - d.h0[k]) * ref.g.dx * ref.g.dy;
    }
    assert_true(h[0] == d.h0[0]);  /* dry: nothing to take */
    assert_true(h[2] == d.h0[2]);  /* all its water, exactly the ground */
    assert_true(fabs((h[7] - d.h0[7]) - (0.007 - 0.0004)) < 1e-12);
    assert_true(fabs(before - after - lost) < 1e-12 * before);
    rp_domain_free(&d);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_step_integrals),
        cmocka_unit_test(test_linear_integrals),
        cmocka_unit_test(test_steps_add_up_and_discharge),
        cmocka_unit_test(test_losses_take_standing_water_only),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
