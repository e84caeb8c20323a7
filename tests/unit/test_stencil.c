/* test_stencil.c - the staggered-grid operators of stencil.h.
 *
 * Identities that must hold exactly (to round-off): summation by parts
 * with no-flux edges, zero divergence of a constant flux in the interior,
 * M and M^T adjoint; and exact values on a non-square grid (nx != ny,
 * dx != dy) so that an i/j or dx/dy swap cannot pass.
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

static double urand(unsigned *s)
{
    *s = *s * 1103515245u + 12345u;
    return (double)((*s >> 8) & 0xffffff) / 16777216.0;
}

/* A 7 x 5 grid of 3 x 2 m cells: open edge (perimeter OUTLETs), two
 * nodata WALL cells inside, so that closed faces appear on the outer
 * edge, between outlets, and around walls. */
static void make_domain(rp_domain *d, int open_edge)
{
    rp_grid g = {7, 5, 3.0, 2.0};
    size_t n = rp_ncells(&g);
    double dem[35];
    uint8_t valid[35];
    for (size_t k = 0; k < n; k++) {
        dem[k] = (double)k;
        valid[k] = 1;
    }
    valid[rp_idx(&g, 3, 2)] = 0;
    valid[rp_idx(&g, 4, 2)] = 0;
    rp_error err;
    assert_int_equal(rp_domain_init(d, &g, dem, valid, open_edge, 0, &err), RP_OK);
}

static void random_faces(const rp_domain *d, unsigned *s, double *qx, double *qy)
{
    for (size_t f = 0; f < rp_nfx(&d->g); f++)
        qx[f] = urand(s) - 0.5;
    for (size_t f = 0; f < rp_nfy(&d->g); f++)
        qy[f] = urand(s) - 0.5;
    rp_stencil_mask(d, qx, qy);
}

/* sum_k A h_k (Dq)_k = - sum_f A q_f (Gh)_f for q = 0 on closed faces. */
static void test_summation_by_parts(void **state)
{
    (void)state;
    for (int open = 0; open < 2; open++) {
        rp_domain d;
        make_domain(&d, open);
        const rp_grid *g = &d.g;
        size_t n = rp_ncells(g), nfx = rp_nfx(g), nfy = rp_nfy(g);
        double *qx = malloc(nfx * sizeof *qx), *qy = malloc(nfy * sizeof *qy);
        double *gx = malloc(nfx * sizeof *gx), *gy = malloc(nfy * sizeof *gy);
        double *h = malloc(n * sizeof *h), *div = malloc(n * sizeof *div);
        unsigned s = 17;
        for (int trial = 0; trial < 5; trial++) {
            random_faces(&d, &s, qx, qy);
            for (size_t k = 0; k < n; k++)
                h[k] = 10.0 * urand(&s);
            rp_stencil_div(g, qx, qy, div);
            rp_stencil_grad(&d, h, gx, gy);
            double lhs = rp_stencil_dot_cells(g, h, div);
            double rhs = -rp_stencil_dot_faces(g, qx, qy, gx, gy);
            assert_true(fabs(lhs - rhs) <= 1e-12 * (fabs(lhs) + fabs(rhs) + 1.0));
        }
        /* The total divergence vanishes: the outer edge is closed (eq. 15). */
        double one[35];
        for (size_t k = 0; k < n; k++)
            one[k] = 1.0;
        assert_true(fabs(rp_stencil_dot_cells(g, one, div)) <= 1e-12);
        free(qx), free(qy), free(gx), free(gy), free(h), free(div);
        rp_domain_free(&d);
    }
}

/* A constant flux (a, b) has zero divergence wherever a cell's four faces
 * carry it; exact values on the non-square grid. */
static void test_constant_flux_and_exact_values(void **state)
{
    (void)state;
    rp_grid g = {7, 5, 3.0, 2.0};
    size_t nfx = rp_nfx(&g), nfy = rp_nfy(&g), n = rp_ncells(&g);
    double qx[40], qy[42], div[35];
    for (size_t f = 0; f < nfx; f++)
        qx[f] = 1.5;
    for (size_t f = 0; f < nfy; f++)
        qy[f] = -0.25;
    rp_stencil_div(&g, qx, qy, div);
    for (size_t k = 0; k < n; k++)
        assert_true(fabs(div[k]) <= 1e-15);
    /* On a domain with walls and an open edge, after masking the closed
     * faces: zero exactly in every cell whose four faces are open, and
     * not zero next to a closed face (the mask acts). */
    rp_domain dm;
    make_domain(&dm, 1);
    rp_stencil_mask(&dm, qx, qy);
    rp_stencil_div(&g, qx, qy, div);
    int interior = 0, edge = 0;
    for (int j = 0; j < g.ny; j++)
        for (int i = 0; i < g.nx; i++) {
            int all = dm.open_fx[rp_fx(&g, i, j)] && dm.open_fx[rp_fx(&g, i + 1, j)] &&
                      dm.open_fy[rp_fy(&g, i, j)] && dm.open_fy[rp_fy(&g, i, j + 1)];
            if (all) {
                assert_true(div[rp_idx(&g, i, j)] == 0.0);
                interior++;
            } else if (dm.type[rp_idx(&g, i, j)] != RP_CELL_WALL &&
                       fabs(div[rp_idx(&g, i, j)]) > 0.1) {
                edge++;
            }
        }
    assert_true(interior >= 6 && edge > 0);
    rp_domain_free(&dm);

    /* qx = x-face index i, qy = 10 * y-face index j: (Dq) = 1/dx + 10/dy
     * everywhere, and a swap of dx and dy (3 vs 2) gives 1/2 + 10/3. */
    for (int j = 0; j < g.ny; j++)
        for (int i = 0; i <= g.nx; i++)
            qx[rp_fx(&g, i, j)] = i;
    for (int j = 0; j <= g.ny; j++)
        for (int i = 0; i < g.nx; i++)
            qy[rp_fy(&g, i, j)] = 10.0 * j;
    rp_stencil_div(&g, qx, qy, div);
    for (size_t k = 0; k < n; k++)
        assert_true(fabs(div[k] - (1.0 / 3.0 + 10.0 / 2.0)) <= 1e-14);

    /* Gradient of h = 2 x + 5 y (x = (i + 1/2) dx, y = (j + 1/2) dy) on a
     * closed 7 x 5 domain: 2 on every interior x-face, 5 on every
     * interior y-face, 0 on the closed edge. */
    rp_domain d;
    double dem[35];
    uint8_t valid[35];
    for (int j = 0; j < g.ny; j++)
        for (int i = 0; i < g.nx; i++) {
            dem[rp_idx(&g, i, j)] = 2.0 * (i + 0.5) * g.dx + 5.0 * (j + 0.5) * g.dy;
            valid[rp_idx(&g, i, j)] = 1;
        }
    rp_error err;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 0, 0, &err), RP_OK);
    double gx[40], gy[42];
    rp_stencil_grad(&d, dem, gx, gy);
    for (int j = 0; j < g.ny; j++)
        for (int i = 0; i <= g.nx; i++)
            assert_true(fabs(gx[rp_fx(&g, i, j)] - ((i == 0 || i == g.nx) ? 0.0 : 2.0)) <= 1e-12);
    for (int j = 0; j <= g.ny; j++)
        for (int i = 0; i < g.nx; i++)
            assert_true(fabs(gy[rp_fy(&g, i, j)] - ((j == 0 || j == g.ny) ? 0.0 : 5.0)) <= 1e-12);

    /* Face-to-cell average of that gradient: (2, 5) inside, half of it in
     * the edge cells (the closed face contributes 0). */
    double cx[35], cy[35];
    rp_stencil_to_cells(&g, gx, gy, cx, cy);
    for (int j = 0; j < g.ny; j++)
        for (int i = 0; i < g.nx; i++) {
            size_t k = rp_idx(&g, i, j);
            double ex = (i == 0 || i == g.nx - 1) ? 1.0 : 2.0;
            double ey = (j == 0 || j == g.ny - 1) ? 2.5 : 5.0;
            assert_true(fabs(cx[k] - ex) <= 1e-12 && fabs(cy[k] - ey) <= 1e-12);
        }
    rp_domain_free(&d);
}

/* <M q, c>_cells = <q, M^T c>_faces, both with weight A. */
static void test_average_adjoint(void **state)
{
    (void)state;
    rp_domain d;
    make_domain(&d, 1);
    const rp_grid *g = &d.g;
    size_t n = rp_ncells(g), nfx = rp_nfx(g), nfy = rp_nfy(g);
    double qx[40], qy[42], cx[35], cy[35], ux[35], uy[35], fx[40], fy[42];
    unsigned s = 5;
    for (size_t f = 0; f < nfx; f++)
        qx[f] = urand(&s);
    for (size_t f = 0; f < nfy; f++)
        qy[f] = urand(&s);
    for (size_t k = 0; k < n; k++) {
        ux[k] = urand(&s);
        uy[k] = urand(&s);
    }
    rp_stencil_to_cells(g, qx, qy, cx, cy);
    memset(fx, 0, sizeof fx);
    memset(fy, 0, sizeof fy);
    rp_stencil_to_faces_add(g, ux, uy, fx, fy);
    double lhs = rp_stencil_dot_cells(g, cx, ux) + rp_stencil_dot_cells(g, cy, uy);
    double rhs = rp_stencil_dot_faces(g, qx, qy, fx, fy);
    assert_true(fabs(lhs - rhs) <= 1e-12 * fabs(lhs));
    rp_domain_free(&d);
}

/* The mask zeroes exactly the closed faces: the outer edge, faces
 * between two outlets and faces touching a wall. */
static void test_mask_closed_faces(void **state)
{
    (void)state;
    rp_domain d;
    make_domain(&d, 1);
    const rp_grid *g = &d.g;
    double qx[40], qy[42];
    for (size_t f = 0; f < rp_nfx(g); f++)
        qx[f] = 1.0;
    for (size_t f = 0; f < rp_nfy(g); f++)
        qy[f] = 1.0;
    rp_stencil_mask(&d, qx, qy);
    assert_true(qx[rp_fx(g, 0, 2)] == 0.0 && qx[rp_fx(g, g->nx, 2)] == 0.0); /* outer edge */
    assert_true(qx[rp_fx(g, 1, 0)] == 0.0);  /* two outlets on the south row */
    assert_true(qx[rp_fx(g, 3, 2)] == 0.0);  /* active | wall */
    assert_true(qx[rp_fx(g, 4, 2)] == 0.0);  /* wall | wall */
    assert_true(qy[rp_fy(g, 3, 2)] == 0.0);  /* active below a wall */
    assert_true(qx[rp_fx(g, 1, 2)] == 1.0);  /* outlet | active: open */
    assert_true(qx[rp_fx(g, 2, 2)] == 1.0);  /* active | active */
    rp_domain_free(&d);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_summation_by_parts),
        cmocka_unit_test(test_constant_flux_and_exact_values),
        cmocka_unit_test(test_average_adjoint),
        cmocka_unit_test(test_mask_closed_faces),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
