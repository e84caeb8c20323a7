/* test_sources.c - sources laid on the grid (sources.h).
 *
 * On a non-square grid of non-square cells, north-up (so that row order
 * and the sign of the geotransform matter): which cells each shape takes,
 * that a discharge is spread to exactly its volume, that a step's rate is
 * the source's strength times the fraction of the interval it is on (so
 * step volumes are exact whatever the step), that WALL cells receive
 * nothing, and that a source covering no cell is refused naming itself.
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
#include "repose/solve/sources.h"

enum { NX = 9, NY = 7 };

typedef struct {
    rp_georef ref;
    rp_domain d;
} world;

/* 9 x 7 cells of 20 x 10 m, north-up with the north-west corner at
 * (1000, 5000); cell (3, 3) is nodata, a WALL. */
static void make_world(world *w)
{
    memset(w, 0, sizeof *w);
    w->ref.g = (rp_grid){NX, NY, 20.0, 10.0};
    double gt[6] = {1000.0, 20.0, 0.0, 5000.0, 0.0, -10.0};
    memcpy(w->ref.geotransform, gt, sizeof gt);
    double dem[NX * NY];
    uint8_t valid[NX * NY];
    for (int k = 0; k < NX * NY; k++) {
        dem[k] = 1.0;
        valid[k] = 1;
    }
    valid[rp_idx(&w->ref.g, 3, 3)] = 0;
    rp_error err;
    assert_int_equal(rp_domain_init(&w->d, &w->ref.g, dem, valid, 0, 0, &err), RP_OK);
}

static double sum(const double *v, size_t n)
{
    double s = 0.0;
    for (size_t k = 0; k < n; k++)
        s += v[k];
    return s;
}

static void test_cell_centres_north_up(void **state)
{
    (void)state;
    world w;
    make_world(&w);
    /* column 0 is centred 10 m east of the west edge; row j = 0 is the
     * SOUTHERN row, 5 m north of the south edge at y = 5000 - 70 */
    assert_true(fabs(rp_georef_x(&w.ref, 0) - 1010.0) < 1e-12);
    assert_true(fabs(rp_georef_y(&w.ref, 0) - 4935.0) < 1e-12);
    assert_true(fabs(rp_georef_y(&w.ref, NY - 1) - 4995.0) < 1e-12);
    int i, j;
    assert_int_equal(rp_georef_cell(&w.ref, 1065.0, 4996.0, &i, &j), 1);
    assert_int_equal(i, 3);
    assert_int_equal(j, NY - 1);
    assert_int_equal(rp_georef_cell(&w.ref, 999.0, 4996.0, &i, &j), 0);
    rp_domain_free(&w.d);
}

static void test_shapes_take_their_cells(void **state)
{
    (void)state;
    world w;
    make_world(&w);
    const rp_grid *g = &w.d.g;
    size_t n = rp_ncells(g);
    rp_source_spec spec[3] = {
        {.shape = RP_SHAPE_UNIFORM, .rate_m_per_s = 2e-6, .start_s = 0, .end_s = INFINITY,
         .where = "uniform"},
        /* a disk of 25 m about the centre of cell (4, 3): the cells whose
         * centre lies within 25 m (20 m cells east-west, 10 m north-south) */
        {.shape = RP_SHAPE_DISK, .rate_m_per_s = 1e-6, .center_x = rp_georef_x(&w.ref, 4),
         .center_y = rp_georef_y(&w.ref, 3), .radius_m = 25.0, .start_s = 0, .end_s = INFINITY,
         .where = "disk"},
        /* a point source (radius below a cell) of 0.5 m3/s on cell (6, 1) */
        {.shape = RP_SHAPE_DISK, .is_discharge = 1, .discharge_m3_per_s = 0.5,
         .center_x = rp_georef_x(&w.ref, 6) + 3.0, .center_y = rp_georef_y(&w.ref, 1) - 2.0,
         .radius_m = 1.0, .start_s = 0, .end_s = INFINITY, .where = "point"},
    };
    for (int s = 0; s < 3; s++) {
        rp_sources src;
        rp_error err;
        assert_int_equal(rp_sources_init(&src, &spec[s], 1, &w.d, &w.ref, &err), RP_OK);
        double *rate = malloc(n * sizeof *rate);
        rp_sources_rate(&src, 0.0, 100.0, rate);
        for (int j = 0; j < g->ny; j++)
            for (int i = 0; i < g->nx; i++) {
                size_t k = rp_idx(g, i, j);
                double want;
                if (w.d.type[k] == RP_CELL_WALL)
                    want = 0.0;
                else if (s == 0)
                    want = 2e-6;
                else if (s == 1)
                    want = hypot(20.0 * (i - 4), 10.0 * (j - 3)) <= 25.0 ? 1e-6 : 0.0;
                else
                    want = i == 6 && j == 1 ? 0.5 / (20.0 * 10.0) : 0.0;
                assert_true(fabs(rate[k] - want) <= 1e-15 * fmax(1.0, want));
            }
        if (s == 2) /* the discharge arrives whole */
            assert_true(fabs(sum(rate, n) * 200.0 - 0.5) < 1e-12);
        free(rate);
        rp_sources_free(&src);
    }
    rp_domain_free(&w.d);
}

/* A ring's discharge is spread evenly over its cells: the volume is exact. */
static void test_ring_discharge_volume(void **state)
{
    (void)state;
    world w;
    make_world(&w);
    size_t n = rp_ncells(&w.d.g);
    rp_source_spec spec = {.shape = RP_SHAPE_RING, .is_discharge = 1, .discharge_m3_per_s = 3.0,
                           .center_x = 1090.0, .center_y = 4965.0, .inner_m = 15.0,
                           .outer_m = 45.0, .start_s = 0, .end_s = INFINITY, .where = "ring"};
    rp_sources src;
    rp_error err;
    assert_int_equal(rp_sources_init(&src, &spec, 1, &w.d, &w.ref, &err), RP_OK);
    double *rate = malloc(n * sizeof *rate);
    rp_sources_rate(&src, 0.0, 10.0, rate);
    size_t cells = 0;
    for (size_t k = 0; k < n; k++)
        cells += rate[k] > 0.0;
    assert_true(cells > 4);
    assert_true(fabs(sum(rate, n) * 200.0 - 3.0) < 1e-12);
    free(rate);
    rp_sources_free(&src);
    rp_domain_free(&w.d);
}

/* A source on during [100, 400) s seen by steps of 250 s: each step's
 * volume is the strength times the time it is on within the step. */
static void test_rate_is_the_mean_over_the_step(void **state)
{
    (void)state;
    world w;
    make_world(&w);
    size_t n = rp_ncells(&w.d.g);
    rp_source_spec spec[2] = {
        {.shape = RP_SHAPE_UNIFORM, .rate_m_per_s = 1e-3, .start_s = 100, .end_s = 400,
         .where = "a"},
        {.shape = RP_SHAPE_UNIFORM, .rate_m_per_s = 2e-3, .start_s = 300, .end_s = INFINITY,
         .where = "b"},
    };
    rp_sources src;
    rp_error err;
    assert_int_equal(rp_sources_init(&src, spec, 2, &w.d, &w.ref, &err), RP_OK);
    double *rate = malloc(n * sizeof *rate);
    const double t[4] = {0, 250, 500, 750};
    const double want[3] = {(150 * 1e-3) / 250, (150 * 1e-3 + 200 * 2e-3) / 250, 2e-3};
    for (int s = 0; s < 3; s++) {
        rp_sources_rate(&src, t[s], t[s + 1], rate);
        assert_true(fabs(rate[rp_idx(&w.d.g, 0, 0)] - want[s]) < 1e-15);
        assert_true(rate[rp_idx(&w.d.g, 3, 3)] == 0.0); /* the WALL cell */
    }
    rp_sources_rate(&src, 500, 500, rate); /* an empty interval gives nothing */
    assert_true(sum(rate, n) == 0.0);
    free(rate);
    rp_sources_free(&src);
    rp_domain_free(&w.d);
}

/* A raster source takes its values (read onto the grid by the caller);
 * negative and non-finite ones count as 0. */
static void test_raster_field(void **state)
{
    (void)state;
    world w;
    make_world(&w);
    size_t n = rp_ncells(&w.d.g);
    double *field = malloc(n * sizeof *field);
    for (size_t k = 0; k < n; k++)
        field[k] = k % 3 == 0 ? 1e-6 * (double)k : k % 3 == 1 ? -1.0 : NAN;
    rp_source_spec spec = {.shape = RP_SHAPE_RASTER, .field = field, .field_name = "rain.tif",
                           .start_s = 0, .end_s = INFINITY, .where = "raster"};
    rp_sources src;
    rp_error err;
    assert_int_equal(rp_sources_init(&src, &spec, 1, &w.d, &w.ref, &err), RP_OK);
    double *rate = malloc(n * sizeof *rate);
    rp_sources_rate(&src, 0.0, 1.0, rate);
    for (size_t k = 0; k < n; k++) {
        double want = w.d.type[k] == RP_CELL_WALL ? 0.0 : k % 3 == 0 ? 1e-6 * (double)k : 0.0;
        assert_true(rate[k] == want);
    }
    free(rate);
    rp_sources_free(&src);
    /* all non-positive: refused, naming the raster */
    for (size_t k = 0; k < n; k++)
        field[k] = 0.0;
    assert_int_equal(rp_sources_init(&src, &spec, 1, &w.d, &w.ref, &err), RP_ERR_INPUT);
    assert_non_null(strstr(err.msg, "raster: raster <rain.tif> gives no positive rate"));
    free(field);
    rp_domain_free(&w.d);
}

static void test_source_outside_is_refused(void **state)
{
    (void)state;
    world w;
    make_world(&w);
    rp_source_spec ok = {.shape = RP_SHAPE_UNIFORM, .rate_m_per_s = 1, .end_s = INFINITY,
                         .where = "first"};
    rp_source_spec out = {.shape = RP_SHAPE_DISK, .rate_m_per_s = 1, .center_x = 0.0,
                          .center_y = 0.0, .radius_m = 50.0, .end_s = INFINITY,
                          .where = "job.yaml:9:5: sources[1] (disk)"};
    rp_source_spec spec[2] = {ok, out};
    rp_sources src;
    rp_error err;
    assert_int_equal(rp_sources_init(&src, spec, 2, &w.d, &w.ref, &err), RP_ERR_INPUT);
    assert_non_null(strstr(err.msg, "job.yaml:9:5: sources[1] (disk): the source covers no cell"));
    /* the point source on the WALL cell covers nothing either */
    rp_source_spec wall = {.shape = RP_SHAPE_DISK, .rate_m_per_s = 1,
                           .center_x = rp_georef_x(&w.ref, 3), .center_y = rp_georef_y(&w.ref, 3),
                           .radius_m = 0.0, .end_s = INFINITY, .where = "wall"};
    assert_int_equal(rp_sources_init(&src, &wall, 1, &w.d, &w.ref, &err), RP_ERR_INPUT);
    /* no sources at all is fine, and gives nothing */
    assert_int_equal(rp_sources_init(&src, NULL, 0, &w.d, &w.ref, &err), RP_OK);
    double rate[NX * NY];
    rp_sources_rate(&src, 0.0, 1.0, rate);
    assert_true(sum(rate, NX * NY) == 0.0);
    rp_sources_free(&src);
    rp_domain_free(&w.d);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cell_centres_north_up),
        cmocka_unit_test(test_shapes_take_their_cells),
        cmocka_unit_test(test_ring_discharge_volume),
        cmocka_unit_test(test_rate_is_the_mean_over_the_step),
        cmocka_unit_test(test_raster_field),
        cmocka_unit_test(test_source_outside_is_refused),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
