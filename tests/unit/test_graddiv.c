/* test_graddiv.c - the exact grad-div solver (core/graddiv.c).
 *
 * On grids wider and taller than long (both band orderings), with WALL,
 * OUTLET and EDGE faces: the solution of (Lam + D^T C D) q = b with random
 * Lam, C, b has a residual at round-off, computed here from the
 * definition (D applied face by face); with the one-sided bounds of the
 * outlet and edge faces, the KKT conditions hold (q within its bounds,
 * the residual zero on free faces and of the bound's sign on held ones).
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "repose/core/graddiv.h"
#include "repose/core/mac.h"
#include "repose/core/stencil.h"

static double urand(unsigned *s)
{
    *s = *s * 1103515245u + 12345u;
    return (double)((*s >> 8) & 0xffffff) / 16777216.0;
}

/* r = b - (Lam + D^T C D) q on the faces that carry flux. */
static void residual(const rp_domain *d, const double *lam, const double *c, const double *b,
                     const double *q, double *r)
{
    const rp_grid *g = &d->g;
    size_t nc = rp_ncells(g), nf = rp_stencil_nfaces(g);
    double *dq = calloc(nc, sizeof *dq);
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j), cf[4];
            double dc[4];
            if (d->type[k] != RP_CELL_ACTIVE)
                continue;
            rp_mac_cell_faces(g, i, j, cf, dc);
            for (int e = 0; e < 4; e++)
                if (rp_mac_face_flux(d, cf[e]))
                    dq[k] += dc[e] * q[cf[e]];
        }
    for (size_t f = 0; f < nf; f++)
        r[f] = rp_mac_face_flux(d, f) ? b[f] - lam[f] * q[f] : 0.0;
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j), cf[4];
            double dc[4];
            if (d->type[k] != RP_CELL_ACTIVE)
                continue;
            rp_mac_cell_faces(g, i, j, cf, dc);
            for (int e = 0; e < 4; e++)
                if (rp_mac_face_flux(d, cf[e]))
                    r[cf[e]] -= dc[e] * c[k] * dq[k];
        }
    free(dq);
}

static void check(int nx, int ny, int edge, int bounded)
{
    rp_grid g = {nx, ny, 0.7, 1.3};
    size_t nc = rp_ncells(&g), nf = rp_stencil_nfaces(&g);
    double *dem = calloc(nc, sizeof *dem);
    uint8_t *valid = malloc(nc);
    unsigned s = 3 + (unsigned)(nx * 7 + ny + edge);
    for (size_t k = 0; k < nc; k++)
        valid[k] = urand(&s) > 0.08; /* nodata: outlets */
    rp_domain d;
    rp_error err;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, edge, 1, &err), RP_OK);
    double *lam = malloc(nf * sizeof *lam), *b = malloc(nf * sizeof *b);
    double *lo = malloc(nf * sizeof *lo), *hi = malloc(nf * sizeof *hi);
    double *q = calloc(nf, sizeof *q), *r = malloc(nf * sizeof *r), *c = malloc(nc * sizeof *c);
    size_t *st = malloc((nf + 1) * sizeof *st), *idx = malloc(nf * sizeof *idx);
    uint8_t *mem = malloc(nf);
    rp_lines lines;
    rp_mac_q_bounds_lines(&d, lo, hi, st, idx, mem, &lines);
    for (size_t f = 0; f < nf; f++) {
        lam[f] = 0.5 + urand(&s);
        b[f] = urand(&s) - 0.5;
    }
    for (size_t k = 0; k < nc; k++)
        c[k] = 10.0 * (0.5 + urand(&s));
    rp_graddiv *gd;
    assert_int_equal(rp_graddiv_create(&gd, &d, &err), RP_OK);
    assert_int_equal(rp_graddiv_factor(gd, lam, c, &err), RP_OK);
    int nfact = 0;
    assert_int_equal(rp_graddiv_solve(gd, b, bounded ? lo : NULL, bounded ? hi : NULL, q, &nfact,
                                      &err),
                     RP_OK);
    residual(&d, lam, c, b, q, r);
    double worst = 0.0, scale = 0.0;
    int held = 0, nbounded = 0;
    for (size_t f = 0; f < nf; f++) {
        scale = fmax(scale, fabs(b[f]));
        if (!rp_mac_face_flux(&d, f)) {
            assert_true(q[f] == 0.0);
            continue;
        }
        int bnd = bounded && (isfinite(lo[f]) || isfinite(hi[f]));
        nbounded += bnd;
        if (bnd && q[f] == 0.0) {
            held++;
            /* held at 0 by lo = 0: the multiplier pushes down (r <= 0); by hi = 0, up */
            assert_true(isfinite(lo[f]) ? r[f] <= 1e-10 : r[f] >= -1e-10);
            continue;
        }
        if (bnd)
            assert_true(q[f] >= lo[f] && q[f] <= hi[f]);
        worst = fmax(worst, fabs(r[f]));
    }
    print_message("grad-div %d x %d (%s%s): max residual %.2e of |b| %.2e; %d of %d bounded faces "
                  "held, %d refactorizations\n", nx, ny,
                  edge == RP_EDGE_FACES ? "edge faces" : edge ? "outlet cells" : "closed",
                  bounded ? ", bounded" : "", worst, scale, held, nbounded, nfact);
    assert_true(worst < 1e-10 * scale);
    if (bounded)
        assert_true(nbounded > 0 && held > 0);
    rp_graddiv_free(gd);
    rp_domain_free(&d);
    free(dem), free(valid), free(lam), free(b), free(lo), free(hi), free(q), free(r), free(c);
    free(st), free(idx), free(mem);
}

static void test_unbounded_solve_is_exact(void **state)
{
    (void)state;
    check(9, 13, RP_EDGE_OUTLET_CELLS, 0);
    check(14, 6, RP_EDGE_FACES, 0);
    check(1, 7, RP_EDGE_CLOSED, 0);
}

static void test_bounds_meet_the_kkt_conditions(void **state)
{
    (void)state;
    check(11, 8, RP_EDGE_OUTLET_CELLS, 1);
    check(7, 12, RP_EDGE_FACES, 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_unbounded_solve_is_exact),
        cmocka_unit_test(test_bounds_meet_the_kkt_conditions),
    };
    return cmocka_run_group_tests_name("graddiv", tests, NULL, NULL);
}
