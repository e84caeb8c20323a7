/* test_direct.c - the exact water step against exact answers and its
 * invariants: h >= h0, flat lakes, mass to round-off, nothing crossing a
 * ridge before the basin behind it is full, flux from mass conservation. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "repose/solve/direct.h"

typedef double (*hfn)(int i, int j, int nx, int ny);

static void make_domain(rp_domain *d, int nx, int ny, double dx, double dy, hfn f, int open)
{
    rp_grid g = {nx, ny, dx, dy};
    size_t n = (size_t)nx * ny;
    double *dem = malloc(n * sizeof *dem);
    uint8_t *valid = malloc(n);
    for (int j = 0; j < ny; j++)
        for (int i = 0; i < nx; i++) {
            dem[(size_t)j * nx + i] = f(i, j, nx, ny);
            valid[(size_t)j * nx + i] = 1;
        }
    rp_error err;
    assert_int_equal(rp_domain_init(d, &g, dem, valid, open, 1, &err), RP_OK);
    free(dem);
    free(valid);
}

static double stored(const rp_domain *d, const double *h)
{
    double s = 0.0;
    for (size_t k = 0; k < rp_ncells(&d->g); k++)
        if (d->type[k] == RP_CELL_ACTIVE)
            s += (h[k] - d->h0[k]) * d->g.dx * d->g.dy;
    return s;
}

/* Lake level H solving sum (H - h0)^+ A = V over cells in mask (bisection). */
static double level_for(const rp_domain *d, const uint8_t *mask, double v)
{
    double lo = -1e6, hi = 1e6, a = d->g.dx * d->g.dy;
    for (int it = 0; it < 200; it++) {
        double mid = 0.5 * (lo + hi), s = 0.0;
        for (size_t k = 0; k < rp_ncells(&d->g); k++)
            if ((!mask || mask[k]) && d->type[k] == RP_CELL_ACTIVE && mid > d->h0[k])
                s += (mid - d->h0[k]) * a;
        if (s < v)
            lo = mid;
        else
            hi = mid;
    }
    return 0.5 * (lo + hi);
}

static double bowl_fn(int i, int j, int nx, int ny)
{
    double x = i - (nx - 1) / 2.0, y = j - (ny - 1) / 2.0;
    return 0.05 * (x * x + 2.0 * y * y);
}

/* A closed paraboloid bowl on a non-square grid with non-square cells,
 * filled from a point source in many steps and in one step: the level
 * is the inverse of the discrete volume both ways, and the lake is flat. */
static void test_bowl_level_any_dt(void **state)
{
    (void)state;
    rp_domain d;
    make_domain(&d, 23, 17, 2.0, 3.0, bowl_fn, 0);
    size_t n = rp_ncells(&d.g), src = rp_idx(&d.g, 4, 5);
    rp_direct *w;
    rp_error err;
    assert_int_equal(rp_direct_create(&w, &d, NULL, &err), RP_OK);
    double *h = malloc(n * sizeof *h), *h1 = malloc(n * sizeof *h1);
    double *in = calloc(n, sizeof *in);
    memcpy(h, d.h0, n * sizeof *h);
    memcpy(h1, d.h0, n * sizeof *h1);
    double total = 0.0, out = 0.0;
    for (int s = 0; s < 40; s++) {
        in[src] = 50.0;
        total += 50.0;
        assert_int_equal(rp_direct_step(w, h, in, &out, &err), RP_OK);
        assert_true(out == 0.0);
        assert_true(fabs(stored(&d, h) - total) <= 1e-9 * total);
    }
    in[src] = total;
    assert_int_equal(rp_direct_step(w, h1, in, &out, &err), RP_OK);
    double H = level_for(&d, NULL, total), lo = 1e300, hi = -1e300;
    for (size_t k = 0; k < n; k++) {
        assert_true(h[k] >= d.h0[k]);
        assert_true(fabs(h[k] - h1[k]) <= 1e-9 * fabs(H));
        if (h[k] > d.h0[k]) {
            lo = fmin(lo, h[k]);
            hi = fmax(hi, h[k]);
        }
    }
    assert_true(fabs(hi - H) <= 1e-9 * fabs(H));
    assert_true(hi - lo <= 1e-12 * fabs(H));
    free(h);
    free(h1);
    free(in);
    rp_direct_free(w);
    rp_domain_free(&d);
}

/* Two basins on a strip, joined over a sill; the source is over basin A
 * (east).  B must stay dry until A is full to the sill; then A stays at
 * the sill and B fills; at the end both levels follow the volume
 * balance of one lake. */
static double two_fn(int i, int j, int nx, int ny)
{
    (void)ny;
    (void)nx;
    double xa = 30.0, xb = 10.0, x = i;
    double ha = 0.1 * (x - xa) * (x - xa), hb = 0.1 * (x - xb) * (x - xb) - 2.0;
    return (ha < hb ? ha : hb) + 0.001 * j;
}

static void test_two_reservoirs_fill_then_spill(void **state)
{
    (void)state;
    rp_domain d;
    make_domain(&d, 40, 3, 1.0, 1.0, two_fn, 0);
    size_t n = rp_ncells(&d.g), src = rp_idx(&d.g, 30, 1);
    /* the sill: the highest point on the lowest path between the basins */
    double sill = -1e300;
    int isill = 0;
    for (int i = 10; i <= 30; i++) {
        double m = 1e300;
        for (int j = 0; j < 3; j++)
            m = fmin(m, d.h0[rp_idx(&d.g, i, j)]);
        if (m > sill) {
            sill = m;
            isill = i;
        }
    }
    uint8_t *ma = calloc(n, 1), *mb = calloc(n, 1);
    for (size_t k = 0; k < n; k++) {
        int i = (int)(k % 40);
        ma[k] = i > isill;
        mb[k] = i < isill;
    }
    double va = 0.0, vb = 0.0;
    for (size_t k = 0; k < n; k++)
        if (d.h0[k] < sill) {
            if (ma[k]) va += sill - d.h0[k];
            if (mb[k]) vb += sill - d.h0[k];
        }
    rp_direct *w;
    rp_error err;
    assert_int_equal(rp_direct_create(&w, &d, NULL, &err), RP_OK);
    double *h = malloc(n * sizeof *h), *in = calloc(n, sizeof *in);
    memcpy(h, d.h0, n * sizeof *h);
    double q = va / 17.3, total = 0.0, out;
    int spilled_at = -1;
    for (int s = 1; s <= 60; s++) {
        in[src] = q;
        total += q;
        assert_int_equal(rp_direct_step(w, h, in, &out, &err), RP_OK);
        double sa = 0.0, sb = 0.0;
        for (size_t k = 0; k < n; k++) {
            if (ma[k]) sa += h[k] - d.h0[k];
            if (mb[k]) sb += h[k] - d.h0[k];
        }
        sa += 0; /* sill cell itself stores nothing below the sill */
        if (total <= va * (1 - 1e-12))
            assert_true(sb == 0.0); /* not a drop in B before A is full */
        else if (spilled_at < 0)
            spilled_at = s;
        if (total > va && total < va + vb) {
            /* A sits at the sill, B holds the rest */
            for (size_t k = 0; k < n; k++)
                if (ma[k] && d.h0[k] < sill)
                    assert_true(fabs(h[k] - sill) < 1e-9);
            assert_true(fabs(sb - (total - va)) < 1e-9 * total);
        }
        assert_true(fabs(stored(&d, h) - total) <= 1e-9 * total);
    }
    assert_int_equal(spilled_at, 18); /* t1 = V_A / Q = 17.3 steps */
    /* the end: one lake over both basins */
    double H = level_for(&d, NULL, total);
    for (size_t k = 0; k < n; k++)
        if (d.h0[k] < H)
            assert_true(fabs(h[k] - H) < 1e-9 * fabs(H) + 1e-12);
    free(ma);
    free(mb);
    free(h);
    free(in);
    rp_direct_free(w);
    rp_domain_free(&d);
}

static double plane_fn(int i, int j, int nx, int ny)
{
    (void)j;
    (void)ny;
    return 0.02 * (nx - i);
}

/* A tilted plane with open edges: nothing stays, outflow = inflow every
 * step, and the flux grows linearly downslope (|q| = w x). */
static void test_plane_no_lake_linear_flux(void **state)
{
    (void)state;
    rp_domain d;
    const int nx = 30, ny = 9;
    const double dx = 5.0, dy = 4.0, rate = 1e-5, dt = 100.0;
    make_domain(&d, nx, ny, dx, dy, plane_fn, 1);
    size_t n = rp_ncells(&d.g);
    rp_direct *w;
    rp_error err;
    assert_int_equal(rp_direct_create(&w, &d, NULL, &err), RP_OK);
    double *h = malloc(n * sizeof *h), *hp = malloc(n * sizeof *hp), *in = calloc(n, sizeof *in);
    double *qx = calloc(rp_nfx(&d.g), sizeof *qx), *qy = calloc(rp_nfy(&d.g), sizeof *qy);
    memcpy(h, d.h0, n * sizeof *h);
    double vin = 0.0;
    for (size_t k = 0; k < n; k++) {
        in[k] = rate * dt * dx * dy;
        vin += in[k];
    }
    memcpy(hp, h, n * sizeof *h);
    double out;
    assert_int_equal(rp_direct_step(w, h, in, &out, &err), RP_OK);
    assert_true(fabs(out - vin) <= 1e-12 * vin);
    for (size_t k = 0; k < n; k++)
        assert_true(h[k] == d.h0[k]);
    assert_int_equal(rp_direct_flux(w, dt, qx, qy, NULL, &err), RP_OK);
    /* interior row: face (i, j) east flux = w * (distance from the west
     * active edge), the west perimeter column being an outlet */
    int j = ny / 2;
    for (int i = 2; i < nx - 1; i++) {
        double x = (i - 1) * dx; /* faces east of cells 1..i-1 */
        double q = qx[rp_fx(&d.g, i, j)];
        assert_true(fabs(q - rate * x) <= 1e-9 * rate * x);
    }
    /* no flux runs uphill (west) anywhere */
    for (size_t f = 0; f < rp_nfx(&d.g); f++)
        assert_true(qx[f] >= 0.0);
    free(h);
    free(hp);
    free(in);
    free(qx);
    free(qy);
    rp_direct_free(w);
    rp_domain_free(&d);
}

/* The flux of a filling lake closes the mass balance cell by cell:
 * dt div q = f - h everywhere, inside the lake included, and a flat with
 * an exit drains. */
static double pit_flat_fn(int i, int j, int nx, int ny)
{
    (void)nx;
    (void)ny;
    if (i >= 12 && i <= 16 && j >= 3 && j <= 7)
        return 5.0; /* a flat plateau ... */
    if (i == 11 && j == 5)
        return 4.5; /* ... that drains west through this notch into the bowl */
    double x = i - 6.0, y = j - 5.0;
    return 1.0 + 0.2 * (x * x + y * y) * (i < 12 ? 1.0 : 0.0) + (i >= 12 ? 6.0 : 0.0) +
           (i >= 17 ? 0.5 * (i - 16) : 0.0);
}

static void test_flux_closes_mass_balance(void **state)
{
    (void)state;
    rp_domain d;
    const double dx = 2.0, dy = 3.0, dt = 10.0;
    make_domain(&d, 22, 11, dx, dy, pit_flat_fn, 0);
    size_t n = rp_ncells(&d.g);
    rp_direct *w;
    rp_error err;
    assert_int_equal(rp_direct_create(&w, &d, NULL, &err), RP_OK);
    double *h = malloc(n * sizeof *h), *hp = malloc(n * sizeof *hp), *in = calloc(n, sizeof *in);
    double *qx = calloc(rp_nfx(&d.g), sizeof *qx), *qy = calloc(rp_nfy(&d.g), sizeof *qy);
    memcpy(h, d.h0, n * sizeof *h);
    for (size_t k = 0; k < n; k++)
        in[k] = 0.01 * dx * dy;
    double out;
    for (int s = 0; s < 3; s++) {
        memcpy(hp, h, n * sizeof *h);
        assert_int_equal(rp_direct_step(w, h, in, &out, &err), RP_OK);
    }
    assert_int_equal(rp_direct_flux(w, dt, qx, qy, NULL, &err), RP_OK);
    double worst = 0.0;
    for (int j = 0; j < d.g.ny; j++)
        for (int i = 0; i < d.g.nx; i++) {
            size_t k = rp_idx(&d.g, i, j);
            double div = (qx[rp_fx(&d.g, i + 1, j)] - qx[rp_fx(&d.g, i, j)]) / dx +
                         (qy[rp_fy(&d.g, i, j + 1)] - qy[rp_fy(&d.g, i, j)]) / dy;
            double f = hp[k] + in[k] / (dx * dy);
            worst = fmax(worst, fabs(dt * div - (f - h[k])));
        }
    assert_true(worst < 1e-9);
    /* the plateau holds no water */
    assert_true(h[rp_idx(&d.g, 14, 5)] == d.h0[rp_idx(&d.g, 14, 5)]);
    free(h);
    free(hp);
    free(in);
    free(qx);
    free(qy);
    rp_direct_free(w);
    rp_domain_free(&d);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bowl_level_any_dt),
        cmocka_unit_test(test_two_reservoirs_fill_then_spill),
        cmocka_unit_test(test_plane_no_lake_linear_flux),
        cmocka_unit_test(test_flux_closes_mass_balance),
    };
    return cmocka_run_group_tests_name("direct", tests, NULL, NULL);
}
