/* test_region_mg.c - the lake-flux Poisson solver (region_mg.h) against a
 * dense solve on small regions of both stencils, its spanning-tree flow
 * against the divergence it must carry, its convergence on regions of
 * 10^5 to 1.4 x 10^6 cells (isotropic and geographic-like anisotropic
 * cells; the iteration counts go to the log), its cancel flag and its
 * start from a guess. */
#include <math.h>
#include <setjmp.h>
#include <signal.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "repose/core/grid.h"
#include "repose/core/region_mg.h"

typedef struct {
    int nx, ny;
    size_t m;
    uint32_t *cells;
    int32_t *pos;
} region;

/* Cells where in(i, j) holds, in grid order. */
static void make_region(region *R, int nx, int ny, int (*in)(int, int, int, int))
{
    R->nx = nx;
    R->ny = ny;
    size_t n = (size_t)nx * ny;
    R->cells = malloc(n * sizeof *R->cells);
    R->pos = malloc(n * sizeof *R->pos);
    R->m = 0;
    for (int j = 0; j < ny; j++)
        for (int i = 0; i < nx; i++) {
            size_t k = (size_t)j * nx + i;
            R->pos[k] = -1;
            if (in(i, j, nx, ny)) {
                R->pos[k] = (int32_t)R->m;
                R->cells[R->m++] = (uint32_t)k;
            }
        }
}

static void free_region(region *R)
{
    free(R->cells);
    free(R->pos);
}

static int in_ell(int i, int j, int nx, int ny)
{
    return !(i > nx / 2 && j > ny / 2) && !(i == 3 && j > 1); /* an L with a slit */
}

static int in_disk(int i, int j, int nx, int ny)
{
    double x = i - nx / 2.0, y = j - ny / 2.0;
    return x * x + y * y < 0.2 * nx * ny;
}

/* A disk with square islands, connected around them. */
static int in_holed(int i, int j, int nx, int ny)
{
    return in_disk(i, j, nx, ny) && !((i / 16 + j / 16) % 3 == 0 && i % 16 < 12 && j % 16 < 12);
}

/* A disk cut by walls of land one cell thick (every 7th column, inside a
 * smaller disk, with gaps every 64 rows): coarse blocks across a wall hold
 * water on both sides of it, joined only around its ends (a coast of
 * spits and sounds). */
static int in_walled(int i, int j, int nx, int ny)
{
    double x = i - nx / 2.0, y = j - ny / 2.0;
    return in_disk(i, j, nx, ny) && !(i % 7 == 3 && j % 64 > 8 && x * x + y * y < 0.15 * nx * ny);
}

static double urand(unsigned *s)
{
    *s = *s * 1103515245u + 12345u;
    return ((*s >> 8) & 0xffffff) / 16777216.0;
}

/* (L x)_a over the region's edges (region_mg.h eq. 1). */
static void apply(const rp_rmg_graph *g, const region *R, const double *x, double *y)
{
    int ns = g->connectivity == 8 ? 8 : 4;
    for (size_t a = 0; a < R->m; a++) {
        int i = (int)(R->cells[a] % (uint32_t)R->nx), j = (int)(R->cells[a] / (uint32_t)R->nx);
        double acc = 0.0;
        for (int s = 0; s < ns; s++) {
            if (!rp_rmg_edge_open(g, i, j, s))
                continue;
            int32_t b = R->pos[(size_t)(j + RP_RMG_DJ[s]) * R->nx + (size_t)(i + RP_RMG_DI[s])];
            if (b >= 0)
                acc += rp_rmg_edge_weight(g, s) * (x[a] - x[b]);
        }
        y[a] = acc;
    }
}

/* Dense Gaussian elimination of L phi = b with phi_0 = 0. */
static void dense_solve(const rp_rmg_graph *g, const region *R, const double *b, double *phi)
{
    size_t m = R->m;
    double *A = calloc(m * m, sizeof *A), *e = calloc(m, sizeof *e), *col = malloc(m * sizeof *col);
    for (size_t c = 0; c < m; c++) {
        e[c] = 1.0;
        apply(g, R, e, col);
        e[c] = 0.0;
        for (size_t r = 0; r < m; r++)
            A[r * m + c] = col[r];
    }
    double *rhs = malloc(m * sizeof *rhs);
    memcpy(rhs, b, m * sizeof *rhs);
    for (size_t c = 0; c < m; c++) /* pin phi_0: replace row 0 */
        A[c] = c == 0;
    rhs[0] = 0.0;
    for (size_t p = 0; p < m; p++) {
        size_t best = p;
        for (size_t r = p + 1; r < m; r++)
            if (fabs(A[r * m + p]) > fabs(A[best * m + p]))
                best = r;
        for (size_t c = 0; c < m; c++) {
            double t = A[p * m + c];
            A[p * m + c] = A[best * m + c];
            A[best * m + c] = t;
        }
        double t = rhs[p];
        rhs[p] = rhs[best];
        rhs[best] = t;
        for (size_t r = p + 1; r < m; r++) {
            double f = A[r * m + p] / A[p * m + p];
            for (size_t c = p; c < m; c++)
                A[r * m + c] -= f * A[p * m + c];
            rhs[r] -= f * rhs[p];
        }
    }
    for (size_t p = m; p-- > 0;) {
        double s = rhs[p];
        for (size_t c = p + 1; c < m; c++)
            s -= A[p * m + c] * phi[c];
        phi[p] = s / A[p * m + p];
    }
    free(A);
    free(e);
    free(col);
    free(rhs);
}

static void random_source(double *b, size_t m, unsigned seed)
{
    double mean = 0.0;
    for (size_t a = 0; a < m; a++)
        mean += (b[a] = urand(&seed) - 0.5);
    mean /= (double)m;
    for (size_t a = 0; a < m; a++)
        b[a] -= mean;
}

/* Small regions, both stencils, non-square cells, a WALL corner: the
 * potential differences agree with a dense solve to 1e-7 of their size. */
static void test_against_dense(void **state)
{
    (void)state;
    for (int conn = 4; conn <= 8; conn += 4) {
        region R;
        make_region(&R, 13, 9, in_ell);
        uint8_t *type = calloc((size_t)13 * 9, 1);
        type[(size_t)5 * 13 + 9] = RP_CELL_WALL; /* outside R; shuts nothing alone */
        rp_rmg_graph g = {13, 9, conn, 1.7, 0.6, 0.25, type};
        if (conn == 4)
            g.wd = 0.0;
        double *b = malloc(R.m * sizeof *b), *b0 = malloc(R.m * sizeof *b0);
        double *phi = malloc(R.m * sizeof *phi), *ref = malloc(R.m * sizeof *ref);
        random_source(b, R.m, 7u + (unsigned)conn);
        memcpy(b0, b, R.m * sizeof *b);
        rp_rmg_report rep;
        rp_error err;
        assert_int_equal(rp_rmg_solve(&g, R.cells, R.m, R.pos, b, phi, 1e-12, 200, NULL, &rep,
                                      &err), RP_OK);
        assert_true(rep.converged);
        dense_solve(&g, &R, b0, ref);
        double scale = 0.0, worst = 0.0;
        for (size_t a = 0; a < R.m; a++)
            scale = fmax(scale, fabs(ref[a] - ref[0]));
        for (size_t a = 0; a < R.m; a++)
            worst = fmax(worst, fabs((phi[a] - phi[0]) - (ref[a] - ref[0])));
        print_message("dense check, %d neighbours, %zu cells: %d iterations, worst %.2e of %.2e\n",
                      conn, R.m, rep.iterations, worst, scale);
        assert_true(worst <= 1e-7 * scale);
        free(b);
        free(b0);
        free(phi);
        free(ref);
        free(type);
        free_region(&R);
    }
}

/* The tree flow carries r exactly: its divergence is r to round-off. */
static void test_tree_flow_exact(void **state)
{
    (void)state;
    for (int conn = 4; conn <= 8; conn += 4) {
        region R;
        make_region(&R, 61, 47, in_holed);
        rp_rmg_graph g = {61, 47, conn, 1.0, 1.0, 0.25, NULL};
        double *r = malloc(R.m * sizeof *r), *r0 = malloc(R.m * sizeof *r0);
        double *div = calloc(R.m, sizeof *div);
        uint8_t *dir = malloc(R.m);
        random_source(r, R.m, 3u);
        memcpy(r0, r, R.m * sizeof *r);
        rp_error err;
        assert_int_equal(rp_rmg_tree_flow(&g, R.cells, R.m, R.pos, r, dir, &err), RP_OK);
        assert_int_equal(dir[0], 255);
        for (size_t a = 1; a < R.m; a++) {
            assert_true(dir[a] < conn);
            int i = (int)(R.cells[a] % 61u), j = (int)(R.cells[a] / 61u);
            int32_t p = R.pos[(size_t)(j + RP_RMG_DJ[dir[a]]) * 61 + (size_t)(i + RP_RMG_DI[dir[a]])];
            assert_true(p >= 0);
            div[a] += r[a]; /* out of a */
            div[p] -= r[a]; /* into its parent */
        }
        double worst = 0.0;
        for (size_t a = 0; a < R.m; a++)
            worst = fmax(worst, fabs(div[a] - r0[a]));
        assert_true(worst < 1e-12 * (double)R.m);
        free(r);
        free(r0);
        free(div);
        free(dir);
        free_region(&R);
    }
}

static void big(int n, int conn, double aniso, int (*in)(int, int, int, int), int max_it)
{
    region R;
    make_region(&R, n, n, in);
    rp_rmg_graph g = {n, n, conn, aniso, 1.0 / aniso, 0.25, NULL};
    if (conn == 8) {
        g.wx *= 0.5;
        g.wy *= 0.5;
    }
    double *b = malloc(R.m * sizeof *b), *phi = malloc(R.m * sizeof *phi);
    double *lp = malloc(R.m * sizeof *lp), *b0 = malloc(R.m * sizeof *b0);
    random_source(b, R.m, 11u);
    memcpy(b0, b, R.m * sizeof *b);
    rp_rmg_report rep;
    rp_error err;
    assert_int_equal(rp_rmg_solve(&g, R.cells, R.m, R.pos, b, phi, 5.96e-8, 200, NULL, &rep,
                                  &err), RP_OK);
    /* the residual returned is the true one */
    apply(&g, &R, phi, lp);
    double rn = 0.0, bn = 0.0, worst = 0.0;
    for (size_t a = 0; a < R.m; a++) {
        rn += (b0[a] - lp[a]) * (b0[a] - lp[a]);
        bn += b0[a] * b0[a];
        worst = fmax(worst, fabs(b0[a] - lp[a] - b[a]));
    }
    print_message("%d x %d grid, %zu cells, %d neighbours, wx/wy = %.2f: %d PCG iterations, %d "
                  "levels, residual %.2e\n", n, n, R.m, conn, g.wx / g.wy, rep.iterations,
                  rep.levels, rep.residual);
    assert_true(rep.converged);
    assert_true(rep.iterations <= max_it);
    assert_true(sqrt(rn / bn) <= 5.96e-8 * 1.01);
    assert_true(worst <= 1e-9 * sqrt(bn));
    free(b);
    free(b0);
    free(phi);
    free(lp);
    free_region(&R);
}

/* Work proportional to the cells: the iterations barely grow from 10^5 to
 * 1.4 x 10^6 cells; anisotropic cells (wx/wy = 3.4, a 3 arc-second grid
 * at 57 degrees north), islands and thin walls of land cost a few more. */
static void test_large_regions(void **state)
{
    (void)state;
    big(500, 4, 1.0, in_disk, 20);
    big(1500, 4, 1.0, in_disk, 20);
    big(1000, 8, 1.0, in_holed, 25);
    big(1000, 4, 1.85, in_disk, 30);
    big(1000, 4, 1.0, in_walled, 45); /* 67 before blocks were split into their parts */
}

/* ||x||_L^2 = x . L x over the region. */
static double energy(const rp_rmg_graph *g, const region *R, const double *x)
{
    double *lx = malloc(R->m * sizeof *lx), e = 0.0;
    apply(g, R, x, lx);
    for (size_t a = 0; a < R->m; a++)
        e += x[a] * lx[a];
    free(lx);
    return e;
}

/* A start from a guess (rp_rmg_solve_from): the last snapshot's potential
 * for a source changed by 1 % takes fewer iterations than a start from
 * zero and meets the same tolerance; a guess off by a factor (the inflow
 * grew) is scaled back; a guess that is not finite is ignored. */
static void test_warm_start(void **state)
{
    (void)state;
    const double tol = 5.96e-8;
    region R;
    make_region(&R, 400, 400, in_holed);
    rp_rmg_graph g = {400, 400, 4, 1.85, 1.0 / 1.85, 0.25, NULL};
    size_t m = R.m;
    double *b1 = malloc(m * sizeof *b1), *b2 = malloc(m * sizeof *b2), *b = malloc(m * sizeof *b);
    double *phi1 = malloc(m * sizeof *phi1), *ref = malloc(m * sizeof *ref);
    double *phi = malloc(m * sizeof *phi), *d = malloc(m * sizeof *d);
    random_source(b1, m, 21u);
    random_source(b2, m, 22u);
    for (size_t a = 0; a < m; a++)
        b2[a] = b1[a] + 0.01 * b2[a];
    rp_rmg_report rep;
    rp_error err;
    memcpy(b, b1, m * sizeof *b);
    assert_int_equal(rp_rmg_solve(&g, R.cells, m, R.pos, b, phi1, tol, 200, NULL, &rep, &err),
                     RP_OK);
    assert_true(rep.converged);
    memcpy(b, b2, m * sizeof *b);
    assert_int_equal(rp_rmg_solve(&g, R.cells, m, R.pos, b, ref, tol, 200, NULL, &rep, &err),
                     RP_OK);
    assert_true(rep.converged);
    int cold = rep.iterations;
    /* from phi1 */
    memcpy(b, b2, m * sizeof *b);
    memcpy(phi, phi1, m * sizeof *phi);
    assert_int_equal(rp_rmg_solve_from(&g, R.cells, m, R.pos, b, phi, 1, tol, 200, NULL, &rep,
                                       &err), RP_OK);
    assert_true(rep.converged);
    int warm = rep.iterations;
    for (size_t a = 0; a < m; a++)
        d[a] = phi[a] - ref[a];
    double rel = sqrt(energy(&g, &R, d) / energy(&g, &R, ref));
    print_message("warm start, %zu cells, source changed by 1 %%: %d iterations from zero, %d "
                  "from the last potential; the two differ by %.2e (energy norm)\n", m, cold,
                  warm, rel);
    assert_true(warm < cold);
    assert_true(rel <= 4.0 * tol); /* each within tol of the solution (an estimate) */
    /* from 3 phi1 for the source of phi1: the scaling alone solves it */
    memcpy(b, b1, m * sizeof *b);
    for (size_t a = 0; a < m; a++)
        phi[a] = 3.0 * phi1[a];
    assert_int_equal(rp_rmg_solve_from(&g, R.cells, m, R.pos, b, phi, 1, tol, 200, NULL, &rep,
                                       &err), RP_OK);
    assert_true(rep.converged);
    print_message("from 3 x the solution: %d iterations\n", rep.iterations);
    assert_true(rep.iterations <= 6);
    /* a guess with a NaN: as from zero, iteration for iteration */
    memcpy(b, b2, m * sizeof *b);
    memcpy(phi, phi1, m * sizeof *phi);
    phi[m / 2] = NAN;
    assert_int_equal(rp_rmg_solve_from(&g, R.cells, m, R.pos, b, phi, 1, tol, 200, NULL, &rep,
                                       &err), RP_OK);
    assert_int_equal(rep.iterations, cold);
    for (size_t a = 0; a < m; a++)
        assert_true(phi[a] == ref[a]);
    free(b1);
    free(b2);
    free(b);
    free(phi1);
    free(ref);
    free(phi);
    free(d);
    free_region(&R);
}

/* A set flag stops the solve with RP_ERR_INTERRUPTED before any work. */
static void test_cancel(void **state)
{
    (void)state;
    region R;
    make_region(&R, 200, 200, in_disk);
    rp_rmg_graph g = {200, 200, 4, 1.0, 1.0, 0.25, NULL};
    double *b = malloc(R.m * sizeof *b), *phi = malloc(R.m * sizeof *phi);
    random_source(b, R.m, 5u);
    volatile sig_atomic_t stop = 1;
    rp_rmg_report rep;
    rp_error err;
    assert_int_equal(rp_rmg_solve(&g, R.cells, R.m, R.pos, b, phi, 1e-10, 200, &stop, &rep, &err),
                     RP_ERR_INTERRUPTED);
    assert_int_equal(rep.iterations, 0);
    free(b);
    free(phi);
    free_region(&R);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_against_dense),
        cmocka_unit_test(test_tree_flow_exact),
        cmocka_unit_test(test_large_regions),
        cmocka_unit_test(test_cancel),
        cmocka_unit_test(test_warm_start),
    };
    return cmocka_run_group_tests_name("region_mg", tests, NULL, NULL);
}
