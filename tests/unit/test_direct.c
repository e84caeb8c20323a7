/* test_direct.c - the exact water step against exact answers and its
 * invariants: h >= h0, flat lakes, mass to round-off, nothing crossing a
 * ridge before the basin behind it is full, flux from mass conservation. */
#include <math.h>
#include <setjmp.h>
#include <signal.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "repose/core/stencil.h"
#include "repose/solve/direct.h"
#include "repose/solve/fill.h"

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

/* ---- the lake flux of a region of 10^5 cells ---- */

static double wide_bowl_fn(int i, int j, int nx, int ny)
{
    double x = (i - (nx - 1) / 2.0) / nx, y = (j - (ny - 1) / 2.0) / ny;
    return 10.0 * (x * x + y * y) + 0.01 * sin(0.37 * i) * cos(0.23 * j);
}

/* A closed bowl of 126,000 cells (non-square cells) filled into one lake,
 * then rained on again: the flux of the second step closes the balance of
 * every cell to round-off, carries nothing uphill across any face, and
 * inside the lake that stood before the step is a gradient (no swirl: the
 * circulation around each square of four lake cells vanishes). */
static void test_big_lake_flux(void **state)
{
    (void)state;
    rp_domain d;
    const int nx = 420, ny = 300;
    const double dx = 2.0, dy = 3.0, dt = 3600.0;
    make_domain(&d, nx, ny, dx, dy, wide_bowl_fn, 0);
    size_t n = rp_ncells(&d.g);
    rp_direct *w;
    rp_error err;
    assert_int_equal(rp_direct_create(&w, &d, NULL, &err), RP_OK);
    double *h = malloc(n * sizeof *h), *hp = malloc(n * sizeof *hp), *in = calloc(n, sizeof *in);
    double *qx = calloc(rp_nfx(&d.g), sizeof *qx), *qy = calloc(rp_nfy(&d.g), sizeof *qy);
    memcpy(h, d.h0, n * sizeof *h);
    double out;
    for (size_t k = 0; k < n; k++)
        in[k] = 2.0 * dx * dy; /* 2 m everywhere: one lake over most of the bowl */
    assert_int_equal(rp_direct_step(w, h, in, &out, &err), RP_OK);
    for (size_t k = 0; k < n; k++)
        in[k] = 0.05 * dx * dy;
    memcpy(hp, h, n * sizeof *h);
    assert_int_equal(rp_direct_step(w, h, in, &out, &err), RP_OK);
    rp_direct_flux_report rep;
    assert_int_equal(rp_direct_flux(w, dt, qx, qy, &rep, &err), RP_OK);
    print_message("lake flux: %zu regions, %zu cells, largest %zu, %ld PCG iterations (at most "
                  "%d), worst residual %.2e\n", rep.regions, rep.cells, rep.largest,
                  rep.iterations, rep.iterations_max, rep.residual_max);
    assert_true(rep.largest >= 100000);
    assert_true(rep.complete);
    assert_true(rep.residual_max <= RP_DIRECT_FLUX_TOL);
    const rp_grid *g = &d.g;
    double worst = 0.0, scale = 0.0, circ = 0.0, qmax = 0.0;
    size_t uphill = 0, squares = 0;
    for (int j = 0; j < ny; j++)
        for (int i = 0; i < nx; i++) {
            size_t k = rp_idx(g, i, j);
            double div = (qx[rp_fx(g, i + 1, j)] - qx[rp_fx(g, i, j)]) / dx +
                         (qy[rp_fy(g, i, j + 1)] - qy[rp_fy(g, i, j)]) / dy;
            double f = hp[k] + in[k] / (dx * dy);
            worst = fmax(worst, fabs(dt * div - (f - h[k])));
            scale = fmax(scale, fabs(f - h[k]));
            qmax = fmax(qmax, fmax(fabs(qx[rp_fx(g, i, j)]), fabs(qy[rp_fy(g, i, j)])));
            if (i > 0 && h[k] != h[k - 1] && (h[k] - h[k - 1]) * qx[rp_fx(g, i, j)] > 0.0)
                uphill++; /* eastward flux into a higher cell, or westward */
            if (j > 0 && h[k] != h[k - nx] && (h[k] - h[k - nx]) * qy[rp_fy(g, i, j)] > 0.0)
                uphill++;
        }
    for (int j = 0; j + 1 < ny; j++)
        for (int i = 0; i + 1 < nx; i++) {
            size_t a = rp_idx(g, i, j), b = a + 1, c = b + nx, e = a + nx;
            if (!(hp[a] > d.h0[a] && hp[b] > d.h0[b] && hp[c] > d.h0[c] && hp[e] > d.h0[e]))
                continue; /* only squares that were lake before the step */
            squares++;
            double z = qx[rp_fx(g, i + 1, j)] * dx + qy[rp_fy(g, i + 1, j + 1)] * dy -
                       qx[rp_fx(g, i + 1, j + 1)] * dx - qy[rp_fy(g, i, j + 1)] * dy;
            circ = fmax(circ, fabs(z));
        }
    print_message("balance: worst |dt div q - (f - h)| %.2e m of %.2e; uphill faces %zu; "
                  "worst circulation %.2e m^3/s over %zu squares (|q| up to %.2e m^2/s)\n",
                  worst, scale, uphill, circ, squares, qmax);
    assert_true(worst <= 1e-12); /* round-off: 3.1e-14 m measured, of steps of 5e-2 m */
    assert_int_equal(uphill, 0);
    assert_true(squares > 50000);
    assert_true(circ <= 1e-6 * qmax * fmax(dx, dy));
    free(h);
    free(hp);
    free(in);
    free(qx);
    free(qy);
    rp_direct_free(w);
    rp_domain_free(&d);
}

/* The lake flux of a snapshot starts from the last snapshot's potential
 * of the same lake, mapped cell by cell (the lake grew in between): the
 * bowl above rained on three times, with a flux after the second and third
 * steps (A) and only after the third (B, from zero).  The third fluxes
 * agree to the solve's tolerance, A's took fewer iterations, the depths
 * are the same, and both close every cell's balance. */
static void test_lake_flux_warm_start(void **state)
{
    (void)state;
    rp_domain d;
    const int nx = 420, ny = 300;
    const double dx = 2.0, dy = 3.0, dt = 3600.0;
    make_domain(&d, nx, ny, dx, dy, wide_bowl_fn, 0);
    const rp_grid *g = &d.g;
    size_t n = rp_ncells(g), nfx = rp_nfx(g), nfy = rp_nfy(g);
    rp_direct *wa, *wb;
    rp_error err;
    assert_int_equal(rp_direct_create(&wa, &d, NULL, &err), RP_OK);
    assert_int_equal(rp_direct_create(&wb, &d, NULL, &err), RP_OK);
    double *ha = malloc(n * sizeof *ha), *hb = malloc(n * sizeof *hb), *hp = malloc(n * sizeof *hp);
    double *in = malloc(n * sizeof *in);
    double *ax = calloc(nfx, sizeof *ax), *ay = calloc(nfy, sizeof *ay);
    double *bx = calloc(nfx, sizeof *bx), *by = calloc(nfy, sizeof *by);
    memcpy(ha, d.h0, n * sizeof *ha);
    memcpy(hb, d.h0, n * sizeof *hb);
    const double depth[3] = {2.0, 0.05, 0.06};
    rp_direct_flux_report ra = {0}, rb = {0};
    double out;
    for (int s = 0; s < 3; s++) {
        for (int j = 0; j < ny; j++)
            for (int i = 0; i < nx; i++) /* more on the west: the inflow is not uniform */
                in[rp_idx(g, i, j)] = depth[s] * (1.0 + (double)(nx - i) / nx) * dx * dy;
        memcpy(hp, ha, n * sizeof *ha);
        assert_int_equal(rp_direct_step(wa, ha, in, &out, &err), RP_OK);
        assert_int_equal(rp_direct_step(wb, hb, in, &out, &err), RP_OK);
        assert_memory_equal(ha, hb, n * sizeof *ha);
        if (s >= 1)
            assert_int_equal(rp_direct_flux(wa, dt, ax, ay, &ra, &err), RP_OK);
        if (s == 1)
            print_message("A's first flux: largest lake %zu cells, %ld iterations\n", ra.largest,
                          ra.iterations);
    }
    assert_int_equal(rp_direct_flux(wb, dt, bx, by, &rb, &err), RP_OK);
    double dq = 0.0, qmax = 0.0, worst = 0.0;
    for (size_t f = 0; f < nfx; f++) {
        dq = fmax(dq, fabs(ax[f] - bx[f]));
        qmax = fmax(qmax, fabs(bx[f]));
    }
    for (size_t f = 0; f < nfy; f++) {
        dq = fmax(dq, fabs(ay[f] - by[f]));
        qmax = fmax(qmax, fabs(by[f]));
    }
    for (int j = 0; j < ny; j++)
        for (int i = 0; i < nx; i++) {
            size_t k = rp_idx(g, i, j);
            double fl = hp[k] + in[k] / (dx * dy);
            double da = (ax[rp_fx(g, i + 1, j)] - ax[rp_fx(g, i, j)]) / dx +
                        (ay[rp_fy(g, i, j + 1)] - ay[rp_fy(g, i, j)]) / dy;
            double db = (bx[rp_fx(g, i + 1, j)] - bx[rp_fx(g, i, j)]) / dx +
                        (by[rp_fy(g, i, j + 1)] - by[rp_fy(g, i, j)]) / dy;
            worst = fmax(worst, fmax(fabs(dt * da - (fl - ha[k])), fabs(dt * db - (fl - ha[k]))));
        }
    print_message("third flux, largest lake %zu cells: %ld iterations from the last potential, "
                  "%ld from zero; fluxes differ by %.2e m^2/s of %.2e; worst balance %.2e m\n",
                  ra.largest, ra.iterations, rb.iterations, dq, qmax, worst);
    assert_true(ra.largest >= 100000 && ra.largest == rb.largest);
    assert_true(ra.complete && rb.complete);
    assert_true(ra.iterations < rb.iterations);
    assert_true(dq <= 1e-5 * qmax); /* both within 6e-8 of the flux, in its energy norm */
    assert_true(worst <= 1e-12);
    free(ha);
    free(hb);
    free(hp);
    free(in);
    free(ax);
    free(ay);
    free(bx);
    free(by);
    rp_direct_free(wa);
    rp_direct_free(wb);
    rp_domain_free(&d);
}

/* ---- 8 neighbours, steepest routing, cancel, no flux ---- */

/* A pit at (2, 2) whose only lower neighbour is the corner (1, 1), which
 * in turn drains only to the corner outlet (0, 0). */
static double corner_fn(int i, int j, int nx, int ny)
{
    (void)nx;
    (void)ny;
    if (i == 0 && j == 0) return 0.0;
    if (i == 1 && j == 1) return 0.5;
    if (i == 2 && j == 2) return 1.0;
    return (i == 0 || j == 0 || i == 4 || j == 4) ? 9.0 : 3.0;
}

static void run_long_storm(const rp_domain *d, int conn, rp_direct_routing routing, double *h)
{
    size_t n = rp_ncells(&d->g);
    rp_direct_opts o;
    rp_direct_opts_default(&o);
    o.connectivity = conn;
    o.routing = routing;
    rp_direct *w;
    rp_error err;
    assert_int_equal(rp_direct_create(&w, d, &o, &err), RP_OK);
    double *in = malloc(n * sizeof *in), out;
    for (size_t k = 0; k < n; k++)
        in[k] = 1e4 * d->g.dx * d->g.dy; /* far more than any depression holds */
    memcpy(h, d->h0, n * sizeof *h);
    assert_int_equal(rp_direct_step(w, h, in, &out, &err), RP_OK);
    free(in);
    rp_direct_free(w);
}

static void test_corner_drain(void **state)
{
    (void)state;
    rp_domain d;
    make_domain(&d, 5, 5, 1.0, 1.0, corner_fn, 1);
    double h[25];
    run_long_storm(&d, 4, RP_ROUTE_PROPORTIONAL, h);
    /* 4 neighbours: the interior is shut in by the rim of 9 (the outlet at
     * the corner touches it only diagonally) and fills to 9 */
    assert_true(h[rp_idx(&d.g, 2, 2)] == 9.0);
    assert_true(h[rp_idx(&d.g, 1, 1)] == 9.0);
    run_long_storm(&d, 8, RP_ROUTE_PROPORTIONAL, h);
    assert_true(h[rp_idx(&d.g, 2, 2)] == 1.0); /* 8: they drain through the corners */
    assert_true(h[rp_idx(&d.g, 1, 1)] == 0.5);
    rp_domain_free(&d);
}

static double noise_fn(int i, int j, int nx, int ny)
{
    (void)nx;
    (void)ny;
    unsigned s = (unsigned)(i * 7919 + j * 104729) * 2654435761u;
    s ^= s >> 13;
    s *= 2246822519u;
    return 0.02 * i + 0.01 * j + (double)((s >> 8) & 0xffff) / 65536.0;
}

/* On a pitted DEM with nodata outlets (some touching valid cells only at
 * a corner), a long storm on 8 neighbours ends exactly on the 8-connected
 * Priority-Flood, under both routings; every 8-connected lake is flat and
 * the water is conserved. */
static void test_eight_long_storm_is_fill(void **state)
{
    (void)state;
    const int nx = 47, ny = 33;
    size_t n = (size_t)nx * ny;
    double *dem = malloc(n * sizeof *dem);
    uint8_t *valid = malloc(n);
    for (int j = 0; j < ny; j++)
        for (int i = 0; i < nx; i++) {
            size_t k = (size_t)j * nx + i;
            dem[k] = noise_fn(i, j, nx, ny);
            valid[k] = !((i == 20 && j == 10) || (i >= 30 && i <= 33 && j >= 20 && j <= 22) ||
                         (i == 10 && j == 25) || (i == 11 && j == 26)); /* a diagonal pair */
        }
    rp_grid g = {nx, ny, 1.5, 2.0};
    rp_domain d;
    rp_error err;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 0, 1, &err), RP_OK);
    rp_domain_outlets_8(&d, valid);
    double *fill = malloc(n * sizeof *fill), *h = malloc(n * sizeof *h);
    assert_int_equal(rp_fill_water(&d, 8, fill, &err), RP_OK);
    int32_t *lab = malloc(n * sizeof *lab);
    for (int r = 0; r < 2; r++) {
        run_long_storm(&d, 8, r ? RP_ROUTE_STEEPEST : RP_ROUTE_PROPORTIONAL, h);
        size_t lakes = 0;
        for (size_t k = 0; k < n; k++) {
            if (d.type[k] == RP_CELL_ACTIVE)
                assert_true(h[k] == fill[k]);
            lakes += h[k] > d.h0[k];
        }
        assert_true(lakes > 20);
        double *depth = malloc(n * sizeof *depth);
        for (size_t k = 0; k < n; k++)
            depth[k] = d.type[k] == RP_CELL_ACTIVE ? h[k] - d.h0[k] : 0.0;
        int nl;
        assert_int_equal(rp_label_lakes(&d, depth, 0.0, 8, lab, &nl, &err), RP_OK);
        double *lev = malloc((size_t)(nl + 1) * sizeof *lev);
        for (int l = 0; l <= nl; l++)
            lev[l] = NAN;
        for (size_t k = 0; k < n; k++)
            if (lab[k] > 0) {
                if (isnan(lev[lab[k]]))
                    lev[lab[k]] = h[k];
                assert_true(h[k] == lev[lab[k]]); /* flat */
            }
        free(lev);
        free(depth);
    }
    /* a few steps of moderate rain: mass to round-off */
    rp_direct_opts o;
    rp_direct_opts_default(&o);
    o.connectivity = 8;
    rp_direct *w;
    assert_int_equal(rp_direct_create(&w, &d, &o, &err), RP_OK);
    double *in = malloc(n * sizeof *in), out, total = 0.0, left = 0.0;
    memcpy(h, d.h0, n * sizeof *h);
    for (int s = 0; s < 5; s++) {
        for (size_t k = 0; k < n; k++) {
            in[k] = d.type[k] == RP_CELL_WALL ? 0.0 : 0.2 * g.dx * g.dy;
            total += in[k];
        }
        assert_int_equal(rp_direct_step(w, h, in, &out, &err), RP_OK);
        left += out;
        assert_true(fabs(stored(&d, h) + left - total) <= 1e-10 * total);
    }
    free(in);
    rp_direct_free(w);
    free(lab);
    free(fill);
    free(h);
    free(dem);
    free(valid);
    rp_domain_free(&d);
}

static double ties_fn(int i, int j, int nx, int ny)
{
    return floor(4.0 * noise_fn(i, j, nx, ny)); /* integer heights: many sills tie */
}

/* Water at rest: no wet cell (h > h0) has an open neighbour lower than
 * it (else it would still run on); every lake, under the stencil, flat. */
static void assert_at_rest(const rp_domain *d, int conn, const double *h)
{
    const rp_grid *g = &d->g;
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j);
            if (d->type[k] != RP_CELL_ACTIVE)
                continue;
            assert_true(h[k] >= d->h0[k]);
            if (!(h[k] > d->h0[k]))
                continue;
            for (int dj = -1; dj <= 1; dj++)
                for (int di = -1; di <= 1; di++) {
                    int a = i + di, b = j + dj;
                    if ((di == 0 && dj == 0) || a < 0 || b < 0 || a >= g->nx || b >= g->ny ||
                        (conn == 4 && di && dj))
                        continue;
                    size_t o = rp_idx(g, a, b);
                    if (d->type[o] == RP_CELL_WALL)
                        continue;
                    if (!di || !dj) { /* a face: open? */
                        int open = di ? d->open_fx[rp_fx(g, di > 0 ? i + 1 : i, j)]
                                      : d->open_fy[rp_fy(g, i, dj > 0 ? j + 1 : j)];
                        if (!open)
                            continue;
                    }
                    assert_true(h[o] >= h[k]);
                }
        }
}

/* Integer heights, where ways out tie and lakes merge at shared sills, on
 * 4 and 8 neighbours: many small steps keep the water at rest and
 * conserved after every step; a long storm then ends exactly on the fill
 * of the same stencil. */
static void test_ties_at_rest_and_long_storm(void **state)
{
    (void)state;
    rp_domain d;
    make_domain(&d, 61, 43, 1.0, 1.0, ties_fn, 1);
    size_t n = rp_ncells(&d.g);
    double *h = malloc(n * sizeof *h), *in = malloc(n * sizeof *in), *fill = malloc(n * sizeof *fill);
    rp_error err;
    for (int conn = 4; conn <= 8; conn += 4) {
        rp_direct_opts o;
        rp_direct_opts_default(&o);
        o.connectivity = conn;
        rp_direct *w;
        assert_int_equal(rp_direct_create(&w, &d, &o, &err), RP_OK);
        memcpy(h, d.h0, n * sizeof *h);
        double total = 0.0, left = 0.0, out;
        for (int s = 0; s < 12; s++) {
            for (size_t k = 0; k < n; k++) {
                in[k] = d.type[k] == RP_CELL_WALL ? 0.0 : (0.05 + 0.02 * (s % 3)) * d.g.dx * d.g.dy;
                total += in[k];
            }
            assert_int_equal(rp_direct_step(w, h, in, &out, &err), RP_OK);
            left += out;
            assert_true(fabs(stored(&d, h) + left - total) <= 1e-11 * total);
            assert_at_rest(&d, conn, h);
        }
        rp_direct_free(w);
        run_long_storm(&d, conn, RP_ROUTE_PROPORTIONAL, h);
        assert_int_equal(rp_fill_water(&d, conn, fill, &err), RP_OK);
        size_t wet = 0;
        for (size_t k = 0; k < n; k++)
            if (d.type[k] == RP_CELL_ACTIVE) {
                assert_true(h[k] == fill[k]);
                wet += h[k] > d.h0[k];
            }
        assert_true(wet > 100);
        assert_at_rest(&d, conn, h);
    }
    free(h);
    free(in);
    free(fill);
    rp_domain_free(&d);
}

/* The flux laid out in the caller's own arrays (opts.face_x, face_y, which
 * hold the step's moves by cell in between) equals the flux into separate
 * arrays bit for bit, on 4 and 8 neighbours; asking again gives it again. */
static void test_flux_in_caller_arrays(void **state)
{
    (void)state;
    rp_domain d;
    make_domain(&d, 37, 23, 1.5, 2.5, ties_fn, 1);
    size_t n = rp_ncells(&d.g), nfx = rp_nfx(&d.g), nfy = rp_nfy(&d.g);
    rp_error err;
    double *in = malloc(n * sizeof *in), *h1 = malloc(n * sizeof *h1), *h2 = malloc(n * sizeof *h2);
    double *ax = malloc(nfx * sizeof *ax), *ay = malloc(nfy * sizeof *ay);
    double *bx = malloc(nfx * sizeof *bx), *by = malloc(nfy * sizeof *by);
    for (size_t k = 0; k < n; k++)
        in[k] = 0.3 * d.g.dx * d.g.dy;
    for (int conn = 4; conn <= 8; conn += 4) {
        rp_direct_opts o;
        rp_direct_opts_default(&o);
        o.connectivity = conn;
        rp_direct *w1, *w2;
        assert_int_equal(rp_direct_create(&w1, &d, &o, &err), RP_OK);
        o.face_x = bx;
        o.face_y = by;
        assert_int_equal(rp_direct_create(&w2, &d, &o, &err), RP_OK);
        memcpy(h1, d.h0, n * sizeof *h1);
        memcpy(h2, d.h0, n * sizeof *h2);
        double out1, out2;
        for (int s = 0; s < 3; s++) {
            assert_int_equal(rp_direct_step(w1, h1, in, &out1, &err), RP_OK);
            assert_int_equal(rp_direct_step(w2, h2, in, &out2, &err), RP_OK);
            assert_true(out1 == out2);
        }
        assert_int_equal(rp_direct_flux(w1, 60.0, ax, ay, NULL, &err), RP_OK);
        assert_int_equal(rp_direct_flux(w2, 60.0, bx, by, NULL, &err), RP_OK);
        for (int again = 0; again < 2; again++) {
            size_t moving = 0;
            for (size_t f = 0; f < nfx; f++) {
                assert_true(ax[f] == bx[f]);
                moving += ax[f] != 0.0;
            }
            for (size_t f = 0; f < nfy; f++)
                assert_true(ay[f] == by[f]);
            assert_true(moving > n / 4);
            rp_direct_flux_report rep2;
            assert_int_equal(rp_direct_flux(w2, 60.0, bx, by, &rep2, &err), RP_OK);
            assert_true(rep2.complete); /* asked again: the report of the solve that laid it */
        }
        rp_direct_free(w1);
        rp_direct_free(w2);
    }
    free(in);
    free(h1);
    free(h2);
    free(ax);
    free(ay);
    free(bx);
    free(by);
    rp_domain_free(&d);
}

/* The caller's input array lent as the water in motion (opts.excess, the
 * run's rates): each step reads it and then uses it, so it holds no rain
 * afterwards; depths, outflow and flux are those of direct's own excess
 * bit for bit, on 4 and 8 neighbours, over steps of rain that differs
 * from cell to cell and step to step. */
static void test_excess_in_input(void **state)
{
    (void)state;
    rp_domain d;
    make_domain(&d, 37, 23, 1.5, 2.5, ties_fn, 1);
    size_t n = rp_ncells(&d.g), nfx = rp_nfx(&d.g), nfy = rp_nfy(&d.g);
    rp_error err;
    double *in1 = malloc(n * sizeof *in1), *in2 = malloc(n * sizeof *in2);
    double *h1 = malloc(n * sizeof *h1), *h2 = malloc(n * sizeof *h2);
    double *ax = malloc(nfx * sizeof *ax), *ay = malloc(nfy * sizeof *ay);
    double *bx = malloc(nfx * sizeof *bx), *by = malloc(nfy * sizeof *by);
    for (int conn = 4; conn <= 8; conn += 4) {
        rp_direct_opts o;
        rp_direct_opts_default(&o);
        o.connectivity = conn;
        rp_direct *w1, *w2;
        assert_int_equal(rp_direct_create(&w1, &d, &o, &err), RP_OK);
        o.face_x = bx;
        o.face_y = by;
        o.excess = in2;
        assert_int_equal(rp_direct_create(&w2, &d, &o, &err), RP_OK);
        memcpy(h1, d.h0, n * sizeof *h1);
        memcpy(h2, d.h0, n * sizeof *h2);
        for (int s = 0; s < 4; s++) {
            for (size_t k = 0; k < n; k++)
                in1[k] = in2[k] = 1e-5 * (double)(1 + (k * 7 + (size_t)s * 3) % 11);
            double out1, out2;
            assert_int_equal(rp_direct_step_scaled(w1, h1, in1, 600.0, &out1, &err), RP_OK);
            assert_int_equal(rp_direct_step_scaled(w2, h2, in2, 600.0, &out2, &err), RP_OK);
            assert_true(out1 == out2);
            size_t left1 = 0, left2 = 0;
            for (size_t k = 0; k < n; k++) {
                assert_true(h1[k] == h2[k]);
                left1 += in1[k] != 0.0;
                left2 += in2[k] != 0.0;
            }
            assert_int_equal(left1, n); /* its own excess: the input as it was */
            assert_int_equal(left2, 0); /* lent: all the water has come to rest */
        }
        assert_int_equal(rp_direct_flux(w1, 600.0, ax, ay, NULL, &err), RP_OK);
        assert_int_equal(rp_direct_flux(w2, 600.0, bx, by, NULL, &err), RP_OK);
        size_t moving = 0;
        for (size_t f = 0; f < nfx; f++) {
            assert_true(ax[f] == bx[f]);
            moving += ax[f] != 0.0;
        }
        for (size_t f = 0; f < nfy; f++)
            assert_true(ay[f] == by[f]);
        assert_true(moving > n / 4);
        rp_direct_free(w1);
        rp_direct_free(w2);
    }
    free(in1);
    free(in2);
    free(h1);
    free(h2);
    free(ax);
    free(ay);
    free(bx);
    free(by);
    rp_domain_free(&d);
}

static double tilted_fn(int i, int j, int nx, int ny)
{
    (void)ny;
    return 0.02 * (nx - i) + 0.004 * j;
}

/* Steepest routing sends all of a cell's water one way: on a plane
 * falling west and, less steeply, south, nothing crosses a y-face; the
 * proportional split sends part of it south. */
static void test_steepest_routing(void **state)
{
    (void)state;
    rp_domain d;
    make_domain(&d, 20, 12, 1.0, 1.0, tilted_fn, 1);
    size_t n = rp_ncells(&d.g);
    double *h = malloc(n * sizeof *h), *in = malloc(n * sizeof *in), out;
    double *qx = calloc(rp_nfx(&d.g), sizeof *qx), *qy = calloc(rp_nfy(&d.g), sizeof *qy);
    for (int r = 0; r < 2; r++) {
        rp_direct_opts o;
        rp_direct_opts_default(&o);
        o.routing = r ? RP_ROUTE_STEEPEST : RP_ROUTE_PROPORTIONAL;
        rp_direct *w;
        rp_error err;
        assert_int_equal(rp_direct_create(&w, &d, &o, &err), RP_OK);
        memcpy(h, d.h0, n * sizeof *h);
        for (size_t k = 0; k < n; k++)
            in[k] = 1.0;
        assert_int_equal(rp_direct_step(w, h, in, &out, &err), RP_OK);
        assert_int_equal(rp_direct_flux(w, 1.0, qx, qy, NULL, &err), RP_OK);
        double ymax = 0.0;
        for (size_t f = 0; f < rp_nfy(&d.g); f++)
            ymax = fmax(ymax, fabs(qy[f]));
        if (r)
            assert_true(ymax == 0.0);
        else
            assert_true(ymax > 0.0);
        rp_direct_free(w);
    }
    free(h);
    free(in);
    free(qx);
    free(qy);
    rp_domain_free(&d);
}

/* Random heights (lakes, sills, spills on 4 and 8 neighbours): steps that
 * do not record their moves (rp_direct_record_next(w, 0)) end on the same
 * surface bit for bit as steps that do; a flux after such a step fails;
 * the flux of a recording step after skipped ones equals that of a solver
 * that recorded every step, bit for bit (noise_fn above). */
static void test_record_next(void **state)
{
    (void)state;
    rp_domain d;
    make_domain(&d, 40, 30, 1.0, 1.0, noise_fn, 1);
    size_t n = rp_ncells(&d.g);
    rp_error err;
    for (int conn = 4; conn <= 8; conn += 4) {
        rp_direct_opts o;
        rp_direct_opts_default(&o);
        o.connectivity = conn;
        rp_direct *wa, *wb;
        assert_int_equal(rp_direct_create(&wa, &d, &o, &err), RP_OK);
        assert_int_equal(rp_direct_create(&wb, &d, &o, &err), RP_OK);
        double *ha = malloc(n * sizeof *ha), *hb = malloc(n * sizeof *hb);
        double *in = malloc(n * sizeof *in), oa, ob;
        double *qa = calloc(rp_nfx(&d.g), sizeof *qa), *qb = calloc(rp_nfx(&d.g), sizeof *qb);
        double *ya = calloc(rp_nfy(&d.g), sizeof *ya), *yb = calloc(rp_nfy(&d.g), sizeof *yb);
        memcpy(ha, d.h0, n * sizeof *ha);
        memcpy(hb, d.h0, n * sizeof *hb);
        for (size_t k = 0; k < n; k++)
            in[k] = 0.3 + 0.1 * (double)(k % 7);
        for (int s = 0; s < 6; s++) {
            int rec = s == 5;
            rp_direct_record_next(wb, rec);
            assert_int_equal(rp_direct_step(wa, ha, in, &oa, &err), RP_OK);
            assert_int_equal(rp_direct_step(wb, hb, in, &ob, &err), RP_OK);
            assert_memory_equal(ha, hb, n * sizeof *ha);
            assert_true(oa == ob);
            if (!rec)
                assert_int_equal(rp_direct_flux(wb, 60.0, qb, yb, NULL, &err), RP_ERR_INTERNAL);
        }
        assert_int_equal(rp_direct_flux(wa, 60.0, qa, ya, NULL, &err), RP_OK);
        assert_int_equal(rp_direct_flux(wb, 60.0, qb, yb, NULL, &err), RP_OK);
        assert_memory_equal(qa, qb, rp_nfx(&d.g) * sizeof *qa);
        assert_memory_equal(ya, yb, rp_nfy(&d.g) * sizeof *ya);
        double qmax = 0.0;
        for (size_t f = 0; f < rp_nfx(&d.g); f++)
            qmax = fmax(qmax, fabs(qa[f]));
        assert_true(qmax > 0.0); /* water moved: the comparison is not of zeros */
        rp_direct_free(wa);
        rp_direct_free(wb);
        free(ha);
        free(hb);
        free(in);
        free(qa);
        free(qb);
        free(ya);
        free(yb);
    }
    rp_domain_free(&d);
}

/* The cancel flag stops a step (RP_ERR_INTERRUPTED); without the flux
 * recorded, asking for it is an error, not a silent zero. */
static void test_cancel_and_no_flux(void **state)
{
    (void)state;
    rp_domain d;
    make_domain(&d, 30, 20, 1.0, 1.0, bowl_fn, 0);
    size_t n = rp_ncells(&d.g);
    volatile sig_atomic_t stop = 1;
    rp_direct_opts o;
    rp_direct_opts_default(&o);
    o.cancel = &stop;
    o.flux = 0;
    rp_direct *w;
    rp_error err;
    assert_int_equal(rp_direct_create(&w, &d, &o, &err), RP_OK);
    double *h = malloc(n * sizeof *h), *in = malloc(n * sizeof *in), out;
    memcpy(h, d.h0, n * sizeof *h);
    for (size_t k = 0; k < n; k++)
        in[k] = 1.0;
    assert_int_equal(rp_direct_step(w, h, in, &out, &err), RP_ERR_INTERRUPTED);
    stop = 0;
    assert_int_equal(rp_direct_step(w, h, in, &out, &err), RP_OK);
    double *qx = calloc(rp_nfx(&d.g), sizeof *qx), *qy = calloc(rp_nfy(&d.g), sizeof *qy);
    assert_int_not_equal(rp_direct_flux(w, 1.0, qx, qy, NULL, &err), RP_OK);
    /* with the flux recorded, a stop that arrives after the step cuts the
     * lake solves short but not the flux (direct.h): it still closes every
     * cell's balance, and the report says it was cut */
    rp_direct_opts of = o;
    of.flux = 1;
    rp_direct *wf;
    assert_int_equal(rp_direct_create(&wf, &d, &of, &err), RP_OK);
    double *h1 = malloc(n * sizeof *h1), *div = malloc(n * sizeof *div);
    memcpy(h, d.h0, n * sizeof *h);
    memcpy(h1, h, n * sizeof *h);
    assert_int_equal(rp_direct_step(wf, h1, in, &out, &err), RP_OK);
    stop = 1;
    rp_direct_flux_report fr;
    assert_int_equal(rp_direct_flux(wf, 1.0, qx, qy, &fr, &err), RP_OK);
    assert_true(fr.interrupted && !fr.complete && fr.regions > 0);
    rp_stencil_div(&d.g, qx, qy, div);
    double worst = 0.0;
    for (size_t k = 0; k < n; k++)
        if (d.type[k] == RP_CELL_ACTIVE)
            worst = fmax(worst, fabs(h[k] + in[k] / (d.g.dx * d.g.dy) - h1[k] - div[k]));
    print_message("flux cut by the stop flag: %zu lakes, balance closed to %.1e m\n", fr.regions,
                  worst);
    assert_true(worst < 1e-9);
    free(h1);
    free(div);
    rp_direct_free(wf);
    o.connectivity = 6;
    rp_direct *w2 = NULL;
    assert_int_equal(rp_direct_create(&w2, &d, &o, &err), RP_ERR_INPUT);
    free(qx);
    free(qy);
    free(h);
    free(in);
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
        cmocka_unit_test(test_big_lake_flux),
        cmocka_unit_test(test_lake_flux_warm_start),
        cmocka_unit_test(test_corner_drain),
        cmocka_unit_test(test_eight_long_storm_is_fill),
        cmocka_unit_test(test_ties_at_rest_and_long_storm),
        cmocka_unit_test(test_flux_in_caller_arrays),
        cmocka_unit_test(test_excess_in_input),
        cmocka_unit_test(test_steepest_routing),
        cmocka_unit_test(test_cancel_and_no_flux),
        cmocka_unit_test(test_record_next),
    };
    return cmocka_run_group_tests_name("direct", tests, NULL, NULL);
}
