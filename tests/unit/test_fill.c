/* test_fill.c - Priority-Flood on hand-drawn DEMs, its three variants
 * against each other and against a brute-force oracle, the sand fill
 * against gamma * distance on a square and a disk table, lake labels and
 * their statistics.
 *
 * Hand-drawn DEMs are written as text with the NORTH row first (as they
 * are read), and turned into grid order (row j = 0 south) by dem_from();
 * several are not square, to catch i/j swaps.
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "repose/solve/fill.h"
#include "repose/core/grid.h"

#define NODATA -9999.0

/* rows[0] is the north row; values separated by spaces; NODATA is "x". */
static void dem_from(const char *const *rows, int nx, int ny, double *dem, uint8_t *valid)
{
    for (int r = 0; r < ny; r++) {
        int j = ny - 1 - r;
        const char *s = rows[r];
        for (int i = 0; i < nx; i++) {
            while (*s == ' ')
                s++;
            size_t k = (size_t)j * (size_t)nx + (size_t)i;
            if (*s == 'x') {
                valid[k] = 0;
                dem[k] = NODATA;
                s++;
            } else {
                char *end;
                dem[k] = strtod(s, &end);
                assert_true(end != s);
                valid[k] = 1;
                s = end;
            }
        }
    }
}

/* The expected surface, same notation ("x" cells are not checked). */
static void check_rows(const char *const *rows, int nx, int ny, const double *got)
{
    double *want = malloc((size_t)nx * ny * sizeof *want);
    uint8_t *chk = malloc((size_t)nx * ny);
    dem_from(rows, nx, ny, want, chk);
    for (size_t k = 0; k < (size_t)nx * ny; k++)
        if (chk[k] && got[k] != want[k]) {
            fail_msg("cell i=%d j=%d: got %g, want %g", (int)(k % (size_t)nx),
                     (int)(k / (size_t)nx), got[k], want[k]);
        }
    free(want);
    free(chk);
}

static void make_domain(rp_domain *d, const char *const *rows, int nx, int ny, int open_edge,
                        int nodata_outlet)
{
    double *dem = malloc((size_t)nx * ny * sizeof *dem);
    uint8_t *valid = malloc((size_t)nx * ny);
    dem_from(rows, nx, ny, dem, valid);
    rp_grid g = {nx, ny, 1.0, 1.0};
    rp_error e;
    assert_int_equal(rp_domain_init(d, &g, dem, valid, open_edge, nodata_outlet, &e), RP_OK);
    free(dem);
    free(valid);
}

/* Fill with every variant, check they agree bit for bit, return ZHOU's. */
static double *fill_all(const rp_domain *d, int conn, size_t *undrained)
{
    size_t n = rp_ncells(&d->g);
    double *out[3];
    size_t und[3];
    rp_error e;
    for (int v = 0; v < 3; v++) {
        out[v] = malloc(n * sizeof *out[v]);
        assert_int_equal(rp_fill_water_variant(d, conn, (rp_fill_variant)v, out[v], &und[v], &e),
                         RP_OK);
    }
    for (int v = 1; v < 3; v++) {
        assert_memory_equal(out[0], out[v], n * sizeof *out[0]);
        assert_int_equal(und[0], und[v]);
    }
    free(out[0]);
    free(out[1]);
    if (undrained)
        *undrained = und[2];
    /* The fixed entry point is the ZHOU variant. */
    double *f = malloc(n * sizeof *f);
    assert_int_equal(rp_fill_water(d, conn, f, &e), RP_OK);
    assert_memory_equal(f, out[2], n * sizeof *f);
    free(f);
    return out[2];
}

/* A pit in a non-square DEM whose rim is lowest (4) on the east side. */
static void test_pit(void **state)
{
    (void)state;
    const char *dem[] = {
        "9 9 9 9 9 9 9",
        "9 6 6 6 6 6 9",
        "9 6 1 2 3 4 4",
        "9 6 6 6 6 6 9",
    };
    const char *want[] = {
        "9 9 9 9 9 9 9",
        "9 6 6 6 6 6 9",
        "9 6 4 4 4 4 4",
        "9 6 6 6 6 6 9",
    };
    rp_domain d;
    make_domain(&d, dem, 7, 4, 1, 1);
    size_t und = 99;
    double *f = fill_all(&d, 4, &und);
    check_rows(want, 7, 4, f);
    assert_int_equal(und, 0);
    /* lake: 4 cells, depths 3, 2, 1, 0 -> 3 cells above 0, volume 6 */
    size_t n = rp_ncells(&d.g);
    double *depth = malloc(n * sizeof *depth);
    for (size_t k = 0; k < n; k++)
        depth[k] = f[k] - d.h0[k];
    int32_t *lab = malloc(n * sizeof *lab);
    int nl = -1;
    rp_error e;
    assert_int_equal(rp_label_lakes(&d, depth, 0.0, 4, lab, &nl, &e), RP_OK);
    assert_int_equal(nl, 1);
    rp_lake L;
    assert_int_equal(rp_lake_stats(&d, depth, lab, nl, &L, &e), RP_OK);
    assert_int_equal(L.cells, 3);
    assert_true(L.volume_m3 == 6.0);
    assert_true(L.level_min_m == 4.0 && L.level_max_m == 4.0);
    assert_true(L.max_depth_m == 3.0);
    assert_int_equal(L.deepest, rp_idx(&d.g, 2, 1));
    free(depth);
    free(lab);
    free(f);
    rp_domain_free(&d);
}

/* Two pits in one basin, apart at a sill of 5: both lie under the one
 * lake that the basin's spill (7, through the east edge) holds. */
static void test_nested(void **state)
{
    (void)state;
    const char *dem[] = {
        "9 9 9 9 9 9 9 9",
        "9 8 8 8 8 8 8 9",
        "9 8 1 5 2 3 6 7",
        "9 8 8 8 8 8 8 9",
        "9 9 9 9 9 9 9 9",
    };
    const char *want[] = {
        "9 9 9 9 9 9 9 9",
        "9 8 8 8 8 8 8 9",
        "9 8 7 7 7 7 7 7",
        "9 8 8 8 8 8 8 9",
        "9 9 9 9 9 9 9 9",
    };
    rp_domain d;
    make_domain(&d, dem, 8, 5, 1, 1);
    double *f = fill_all(&d, 4, NULL);
    check_rows(want, 8, 5, f);
    free(f);
    rp_domain_free(&d);
    /* The same with the basin's rim breached at 6 on the east: the pits
     * are nested under one lake at 6. */
    const char *dem2[] = {
        "9 9 9 9 9 9 9",
        "9 1 5 2 3 6 6",
        "9 9 9 9 9 9 9",
    };
    const char *want2[] = {
        "9 9 9 9 9 9 9",
        "9 6 6 6 6 6 6",
        "9 9 9 9 9 9 9",
    };
    make_domain(&d, dem2, 7, 3, 1, 1);
    f = fill_all(&d, 4, NULL);
    check_rows(want2, 7, 3, f);
    free(f);
    rp_domain_free(&d);
}

/* A flat: nothing fills, no lake. */
static void test_flat(void **state)
{
    (void)state;
    const char *dem[] = {"3 3 3 3 3", "3 3 3 3 3", "3 3 3 3 3"};
    rp_domain d;
    make_domain(&d, dem, 5, 3, 1, 1);
    double *f = fill_all(&d, 8, NULL);
    check_rows(dem, 5, 3, f);
    int32_t lab[15];
    double depth[15] = {0};
    int nl = -1;
    rp_error e;
    assert_int_equal(rp_label_lakes(&d, depth, 0.0, 8, lab, &nl, &e), RP_OK);
    assert_int_equal(nl, 0);
    free(f);
    rp_domain_free(&d);
}

/* A nodata hole in a pit: as an outlet it drains the pit; as a wall the
 * pit fills around it. */
static void test_nodata_hole(void **state)
{
    (void)state;
    const char *dem[] = {
        "9 9 9 9 9",
        "9 2 2 2 9",
        "9 2 x 2 9",
        "9 2 2 2 9",
        "9 9 9 9 9",
    };
    const char *as_wall[] = {
        "9 9 9 9 9",
        "9 9 9 9 9",
        "9 9 x 9 9",
        "9 9 9 9 9",
        "9 9 9 9 9",
    };
    rp_domain d;
    make_domain(&d, dem, 5, 5, 1, 1);
    double *f = fill_all(&d, 4, NULL);
    check_rows(dem, 5, 5, f);
    free(f);
    rp_domain_free(&d);
    make_domain(&d, dem, 5, 5, 1, 0);
    f = fill_all(&d, 4, NULL);
    check_rows(as_wall, 5, 5, f);
    assert_true(f[rp_idx(&d.g, 2, 2)] == d.h0[rp_idx(&d.g, 2, 2)]); /* h0 on WALL */
    free(f);
    rp_domain_free(&d);
}

/* Closed boundary: the only outlet is a nodata cell on the edge. */
static void test_edge_outlet(void **state)
{
    (void)state;
    const char *dem[] = {
        "9 9 9 9 9 9",
        "9 1 3 1 4 x",
        "9 9 9 9 9 9",
    };
    const char *want[] = {
        "9 9 9 9 9 9",
        "9 4 4 4 4 x",
        "9 9 9 9 9 9",
    };
    rp_domain d;
    make_domain(&d, dem, 6, 3, 0, 1);
    size_t und = 99;
    double *f = fill_all(&d, 4, &und);
    check_rows(want, 6, 3, f);
    assert_int_equal(und, 0);
    free(f);
    rp_domain_free(&d);
}

/* With no outlet at all nothing drains: the surface stays h0 and every
 * non-WALL cell is reported; a region walled off is reported alone. */
static void test_no_outlet(void **state)
{
    (void)state;
    const char *dem[] = {"5 5 5", "5 1 5", "5 5 5"};
    rp_domain d;
    make_domain(&d, dem, 3, 3, 0, 0);
    size_t und = 0;
    double *f = fill_all(&d, 4, &und);
    check_rows(dem, 3, 3, f);
    assert_int_equal(und, 9);
    free(f);
    rp_domain_free(&d);
    const char *dem2[] = {
        "5 5 5 5 5 5 5",
        "5 x x x 3 3 5",
        "5 x 1 x 3 1 5",
        "5 x x x 3 3 5",
        "5 5 5 5 5 5 5",
    };
    const char *want2[] = {
        "5 5 5 5 5 5 5",
        "5 x x x 5 5 5",
        "5 x 1 x 5 5 5",
        "5 x x x 5 5 5",
        "5 5 5 5 5 5 5",
    };
    make_domain(&d, dem2, 7, 5, 1, 0);
    f = fill_all(&d, 8, &und);
    check_rows(want2, 7, 5, f);
    assert_int_equal(und, 1);
    free(f);
    rp_domain_free(&d);
}

/* A pit whose rim is breached only at a corner: 8-connected water leaves
 * through it, 4-connected water does not. */
static void test_connectivity(void **state)
{
    (void)state;
    const char *dem[] = {
        "9 9 9 9 0",
        "9 9 9 2 9",
        "9 9 1 9 9",
        "9 9 9 9 9",
        "9 9 9 9 9",
    };
    rp_domain d;
    make_domain(&d, dem, 5, 5, 1, 1);
    double *f4 = fill_all(&d, 4, NULL);
    double *f8 = fill_all(&d, 8, NULL);
    size_t c = rp_idx(&d.g, 2, 2), r = rp_idx(&d.g, 3, 3);
    assert_true(f4[c] == 9.0 && f4[r] == 9.0);
    assert_true(f8[c] == 2.0 && f8[r] == 2.0);
    free(f4);
    free(f8);
    rp_domain_free(&d);
}

/* Ties: a plateau at the spill level and many equal cells; the surface is
 * the same from every variant and on repeated runs. */
static void test_ties_determinism(void **state)
{
    (void)state;
    const char *dem[] = {
        "5 5 5 5 5 5",
        "5 2 3 3 2 5",
        "5 3 3 3 3 3",
        "5 2 3 3 2 5",
        "5 5 5 5 5 5",
    };
    const char *want[] = {
        "5 5 5 5 5 5",
        "5 3 3 3 3 5",
        "5 3 3 3 3 3",
        "5 3 3 3 3 5",
        "5 5 5 5 5 5",
    };
    rp_domain d;
    make_domain(&d, dem, 6, 5, 1, 1);
    double *a = fill_all(&d, 8, NULL);
    double *b = fill_all(&d, 8, NULL);
    check_rows(want, 6, 5, a);
    assert_memory_equal(a, b, rp_ncells(&d.g) * sizeof *a);
    free(a);
    free(b);
    rp_domain_free(&d);
}

/* A deterministic pseudo-random DEM (LCG of Numerical Recipes, 32 bit). */
static uint32_t lcg(uint32_t *s)
{
    *s = *s * 1664525u + 1013904223u;
    return *s;
}

/* The oracle: relax H(k) = max(h0(k), min over neighbours H(n)) from
 * H = inf (outlets h0) until nothing changes (a Bellman-Ford sweep).  A
 * corner between two WALLs is no way (the direct step's stencil). */
static void oracle(const rp_domain *d, int conn, double *H)
{
    const rp_grid *g = &d->g;
    size_t n = rp_ncells(g);
    static const int di[8] = {1, 0, -1, 0, 1, -1, -1, 1};
    static const int dj[8] = {0, 1, 0, -1, 1, 1, -1, -1};
    for (size_t k = 0; k < n; k++)
        H[k] = d->type[k] == RP_CELL_OUTLET ? d->h0[k] : INFINITY;
    for (int changed = 1; changed;) {
        changed = 0;
        for (int j = 0; j < g->ny; j++)
            for (int i = 0; i < g->nx; i++) {
                size_t k = rp_idx(g, i, j);
                if (d->type[k] != RP_CELL_ACTIVE)
                    continue;
                double m = INFINITY;
                for (int s = 0; s < conn; s++) {
                    int a = i + di[s], b = j + dj[s];
                    if (a < 0 || b < 0 || a >= g->nx || b >= g->ny)
                        continue;
                    size_t kn = rp_idx(g, a, b);
                    if (s >= 4 && d->type[rp_idx(g, a, j)] == RP_CELL_WALL &&
                        d->type[rp_idx(g, i, b)] == RP_CELL_WALL)
                        continue;
                    if (d->type[kn] != RP_CELL_WALL && H[kn] < m)
                        m = H[kn];
                }
                double v = m > d->h0[k] ? m : d->h0[k];
                if (v < H[k]) {
                    H[k] = v;
                    changed = 1;
                }
            }
    }
    for (size_t k = 0; k < n; k++)
        if (!isfinite(H[k]))
            H[k] = d->h0[k];
}

/* Random DEMs with quantised heights (many ties) and some nodata: every
 * variant equals the oracle; fill >= dem; filling a filled DEM changes
 * nothing (idempotence). */
static void test_random_against_oracle(void **state)
{
    (void)state;
    uint32_t seed = 12345u;
    for (int trial = 0; trial < 40; trial++) {
        int nx = 3 + (int)(lcg(&seed) % 29), ny = 3 + (int)(lcg(&seed) % 23);
        size_t n = (size_t)nx * ny;
        double *dem = malloc(n * sizeof *dem);
        uint8_t *valid = malloc(n);
        for (size_t k = 0; k < n; k++) {
            dem[k] = (double)(lcg(&seed) >> 28); /* 0..15 */
            valid[k] = (lcg(&seed) % 17) != 0;
        }
        valid[0] = 1;
        rp_grid g = {nx, ny, 1.0, 2.0};
        int open_edge = trial % 3 != 2, nd_out = trial % 2;
        int conn = (trial / 2) % 2 ? 8 : 4;
        rp_domain d;
        rp_error e;
        assert_int_equal(rp_domain_init(&d, &g, dem, valid, open_edge, nd_out, &e), RP_OK);
        double *f = fill_all(&d, conn, NULL);
        double *H = malloc(n * sizeof *H);
        oracle(&d, conn, H);
        assert_memory_equal(f, H, n * sizeof *f);
        for (size_t k = 0; k < n; k++) {
            if (d.type[k] == RP_CELL_WALL)
                continue;
            assert_true(f[k] >= d.h0[k]);
            if (d.type[k] == RP_CELL_OUTLET)
                assert_true(f[k] == d.h0[k]);
        }
        /* Idempotence: a domain whose h0 is the filled surface. */
        rp_domain d2;
        assert_int_equal(rp_domain_init(&d2, &g, f, valid, open_edge, nd_out, &e), RP_OK);
        for (size_t k = 0; k < n; k++)
            if (d.type[k] == RP_CELL_OUTLET && !valid[k])
                d2.h0[k] = d.h0[k]; /* the same nodata outlet levels */
        double *f2 = fill_all(&d2, conn, NULL);
        for (size_t k = 0; k < n; k++)
            if (d.type[k] == RP_CELL_ACTIVE)
                assert_true(f2[k] == f[k]);
        free(f2);
        rp_domain_free(&d2);
        free(H);
        free(f);
        rp_domain_free(&d);
        free(dem);
        free(valid);
    }
}

static void test_bad_args(void **state)
{
    (void)state;
    const char *dem[] = {"1 1", "1 1"};
    rp_domain d;
    make_domain(&d, dem, 2, 2, 1, 1);
    double f[4];
    rp_error e;
    assert_int_equal(rp_fill_water(&d, 6, f, &e), RP_ERR_INTERNAL);
    assert_non_null(strstr(e.msg, "connectivity"));
    assert_int_equal(rp_fill_sand(&d, 0.0, f, NULL, &e), RP_ERR_INTERNAL);
    rp_domain_free(&d);
}

/* ---- sand ----------------------------------------------------------- */

/* A flat square table of N x N cells with open edges: the perimeter cells
 * are outlets at 0, and the steady pile is gamma * (distance from a cell
 * centre to the nearest perimeter cell centre), the pyramid of docs/MATH.md
 * section 2 (there the distance runs to the table's edge, half a cell
 * further: within the allowed gamma * dx). */
static void test_sand_square(void **state)
{
    (void)state;
    const int N = 41;
    const double dx = 0.5, gamma = tan(30.0 * M_PI / 180.0);
    size_t n = (size_t)N * N;
    double *dem = calloc(n, sizeof *dem);
    uint8_t *valid = malloc(n);
    memset(valid, 1, n);
    rp_grid g = {N, N, dx, dx};
    rp_domain d;
    rp_error e;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 1, 1, &e), RP_OK);
    double *h = malloc(n * sizeof *h);
    size_t und = 9;
    assert_int_equal(rp_fill_sand(&d, gamma, h, &und, &e), RP_OK);
    assert_int_equal(und, 0);
    double maxerr = 0.0, maxerr_axis = 0.0;
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) {
            int m = i < j ? i : j;
            m = m < N - 1 - i ? m : N - 1 - i;
            m = m < N - 1 - j ? m : N - 1 - j;
            double exact = gamma * m * dx;
            double err = fabs(h[rp_idx(&g, i, j)] - exact);
            if (err > maxerr)
                maxerr = err;
            /* Away from the pyramid's ridges the front is a plane and
             * first-order fast marching is exact; the two-sided update
             * where two fronts meet lowers the ridge (by gamma dx
             * (1 - 1/sqrt 2) at most), an error that decays geometrically
             * away from the ridge (1e-7 of gamma dx three cells off). */
            int ridge = abs(i - j) <= 2 || abs(i - (N - 1 - j)) <= 2;
            if (!ridge && err > maxerr_axis)
                maxerr_axis = err;
            assert_true(h[rp_idx(&g, i, j)] <= exact + 1e-12);
        }
    printf("sand square %dx%d: max |h - gamma d| = %.3g (gamma dx = %.3g), off the ridges %.3g\n",
           N, N, maxerr, gamma * dx, maxerr_axis);
    assert_true(maxerr <= gamma * dx);
    assert_true(maxerr_axis < 1e-6 * gamma * dx);
    free(h);
    free(dem);
    free(valid);
    rp_domain_free(&d);
}

/* A disk table of radius L (cells outside are nodata outlets at the
 * table's height): a cone h = gamma (L - r), to within a cell's slope. */
static void test_sand_disk(void **state)
{
    (void)state;
    const int N = 81;
    const double dx = 1.0, L = 38.0, gamma = tan(34.0 * M_PI / 180.0), top = 100.0;
    size_t n = (size_t)N * N;
    double *dem = malloc(n * sizeof *dem);
    uint8_t *valid = malloc(n);
    const double c = 0.5 * (N - 1);
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) {
            size_t k = (size_t)j * N + i;
            double r = hypot(i - c, j - c) * dx;
            valid[k] = r < L;
            dem[k] = top;
        }
    rp_grid g = {N, N, dx, dx};
    rp_domain d;
    rp_error e;
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 1, 1, &e), RP_OK);
    double *h = malloc(n * sizeof *h);
    assert_int_equal(rp_fill_sand(&d, gamma, h, NULL, &e), RP_OK);
    double maxerr = 0.0, apex = 0.0;
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) {
            size_t k = (size_t)j * N + i;
            if (!valid[k])
                continue;
            double r = hypot(i - c, j - c) * dx;
            double err = fabs(h[k] - top - gamma * (L - r));
            if (err > maxerr)
                maxerr = err;
            if (h[k] - top > apex)
                apex = h[k] - top;
        }
    printf("sand disk L=%g: max |h - gamma (L - r)| = %.3g (gamma dx = %.3g), apex %.4g vs %.4g\n",
           L, maxerr, gamma * dx, apex, gamma * L);
    assert_true(maxerr <= gamma * dx);
    free(h);
    free(dem);
    free(valid);
    rp_domain_free(&d);
}

/* An incline steeper than gamma running to an open edge keeps nothing;
 * one gentler than gamma with a pit at its foot is filled to slope gamma
 * from the outlet.  Also dx != dy. */
static void test_sand_incline(void **state)
{
    (void)state;
    const int nx = 30, ny = 7;
    const double dx = 2.0, dy = 0.5, gamma = 0.4;
    size_t n = (size_t)nx * ny;
    double *dem = malloc(n * sizeof *dem);
    uint8_t *valid = malloc(n);
    memset(valid, 1, n);
    for (int j = 0; j < ny; j++)
        for (int i = 0; i < nx; i++)
            dem[(size_t)j * nx + i] = 0.9 * dx * i; /* slope 0.9 > gamma, east up */
    rp_grid g = {nx, ny, dx, dy};
    rp_domain d;
    rp_error e;
    /* Closed sides except the west edge: a nodata column outside it. */
    assert_int_equal(rp_domain_init(&d, &g, dem, valid, 0, 1, &e), RP_OK);
    for (int j = 0; j < ny; j++)
        d.type[rp_idx(&g, 0, j)] = RP_CELL_OUTLET;
    double *h = malloc(n * sizeof *h);
    assert_int_equal(rp_fill_sand(&d, gamma, h, NULL, &e), RP_OK);
    for (size_t k = 0; k < n; k++)
        assert_true(h[k] == dem[k]);
    /* A flat floor instead: slope gamma rising from the west edge. */
    for (size_t k = 0; k < n; k++)
        d.h0[k] = 0.0;
    assert_int_equal(rp_fill_sand(&d, gamma, h, NULL, &e), RP_OK);
    for (int j = 0; j < ny; j++)
        for (int i = 0; i < nx; i++)
            assert_true(fabs(h[rp_idx(&g, i, j)] - gamma * dx * i) < 1e-9);
    free(h);
    free(dem);
    free(valid);
    rp_domain_free(&d);
}

/* Labels: 4- against 8-connected components, numbered in grid order. */
static void test_labels(void **state)
{
    (void)state;
    const char *depth_rows[] = {
        "1 0 0 0 2",
        "0 1 0 0 2",
        "0 0 0 0 0",
        "3 3 0 1 0",
    };
    const char *flat[] = {"0 0 0 0 0", "0 0 0 0 0", "0 0 0 0 0", "0 0 0 0 0"};
    rp_domain d;
    make_domain(&d, flat, 5, 4, 1, 1);
    double depth[20];
    uint8_t v[20];
    dem_from(depth_rows, 5, 4, depth, v);
    int32_t lab[20];
    int nl;
    rp_error e;
    assert_int_equal(rp_label_lakes(&d, depth, 0.0, 4, lab, &nl, &e), RP_OK);
    assert_int_equal(nl, 5);
    /* grid order: the south row (3 3 0 1 0) first */
    assert_int_equal(lab[rp_idx(&d.g, 0, 0)], 1);
    assert_int_equal(lab[rp_idx(&d.g, 1, 0)], 1);
    assert_int_equal(lab[rp_idx(&d.g, 3, 0)], 2);
    assert_int_equal(lab[rp_idx(&d.g, 1, 2)], 3);
    assert_int_equal(lab[rp_idx(&d.g, 4, 2)], 4);
    assert_int_equal(lab[rp_idx(&d.g, 4, 3)], 4);
    assert_int_equal(lab[rp_idx(&d.g, 0, 3)], 5);
    assert_int_equal(rp_label_lakes(&d, depth, 0.0, 8, lab, &nl, &e), RP_OK);
    assert_int_equal(nl, 4);
    assert_int_equal(lab[rp_idx(&d.g, 1, 2)], lab[rp_idx(&d.g, 0, 3)]);
    assert_int_equal(rp_label_lakes(&d, depth, 1.5, 4, lab, &nl, &e), RP_OK);
    assert_int_equal(nl, 2);
    rp_lake L[2];
    assert_int_equal(rp_lake_stats(&d, depth, lab, nl, L, &e), RP_OK);
    assert_int_equal(L[0].cells, 2);
    assert_true(L[0].volume_m3 == 6.0 && L[1].volume_m3 == 4.0);
    rp_domain_free(&d);
}

/* Issue 9, part 4: with 8 neighbours and nodata outlets, a cell that
 * touches nodata only at a corner drains into it at its own height (as
 * richdem seeds every cell beside nodata), whatever the nodata cell's
 * 4-neighbours are: the pit of 1 below is left alone.  With 4 neighbours
 * the corner is no way out and the pit fills to its rim of 5.  Outlets
 * amid outlets seed nothing, and the answer is the same. */
static void test_corner_nodata_outlet(void **state)
{
    (void)state;
    static const char *const dem[] = {
        "5 5 5 5 5",
        "5 5 5 5 5",
        "5 5 1 5 5",
        "5 5 5 x 9",
        "5 5 5 9 x",
    };
    double z[25];
    uint8_t valid[25];
    dem_from(dem, 5, 5, z, valid);
    rp_grid g = {5, 5, 1.0, 1.0};
    double got[25];
    rp_error e;
    for (int conn = 4; conn <= 8; conn += 4) {
        rp_domain d;
        assert_int_equal(rp_domain_init(&d, &g, z, valid, 0, 1, &e), RP_OK);
        if (conn == 8)
            rp_domain_outlets_8(&d, valid);
        assert_int_equal(rp_fill_water(&d, conn, got, &e), RP_OK);
        size_t pit = (size_t)2 * 5 + 2;
        assert_true(got[pit] == (conn == 8 ? 1.0 : 5.0));
        rp_domain_free(&d);
    }
}

/* On 8 neighbours a corner is shut when both cells beside it are nodata
 * WALLs, as in the direct step's stencil (README, Stencil): the pit of 1
 * below may not leave through its north-west corner to the 2 that drains
 * to the edge's 0, and fills to its rim of 9, where a long storm of a run
 * leaves it.  With one side cell valid the corner is open and the pit
 * fills only to the 2 it spills over.  `fill` once let water through
 * every corner between two walls. */
static void test_corner_shut_by_walls(void **state)
{
    (void)state;
    static const char *const shut[] = {
        "9 0 9 9 9",
        "9 2 x 9 9",
        "9 x 1 9 9",
        "9 9 9 9 9",
        "9 9 9 9 9",
    };
    static const char *const open[] = {
        "9 0 9 9 9",
        "9 2 x 9 9",
        "9 9 1 9 9",
        "9 9 9 9 9",
        "9 9 9 9 9",
    };
    size_t pit = (size_t)2 * 5 + 2;
    rp_domain d;
    make_domain(&d, shut, 5, 5, 1, 0);
    double *f8 = fill_all(&d, 8, NULL);
    double *f4 = fill_all(&d, 4, NULL);
    assert_true(f8[pit] == 9.0);
    assert_true(f4[pit] == 9.0);
    free(f8);
    free(f4);
    rp_domain_free(&d);
    make_domain(&d, open, 5, 5, 1, 0);
    f8 = fill_all(&d, 8, NULL);
    assert_true(f8[pit] == 2.0);
    free(f8);
    rp_domain_free(&d);
}

/* Lake labels on 8 neighbours join two cells across a corner unless both
 * cells beside it are WALL, as the fill and the direct step do. */
static void test_labels_corner_shut(void **state)
{
    (void)state;
    static const char *const shut[] = {"9 9 9 9", "9 1 x 9", "9 x 1 9", "9 9 9 9"};
    static const char *const half[] = {"9 9 9 9", "9 1 x 9", "9 9 1 9", "9 9 9 9"};
    static const char *const mirror[] = {"9 9 9 9", "9 x 1 9", "9 1 x 9", "9 9 9 9"};
    const char *const *dems[3] = {shut, half, mirror};
    const int want8[3] = {2, 1, 2};
    for (int c = 0; c < 3; c++) {
        rp_domain d;
        make_domain(&d, dems[c], 4, 4, 1, 0);
        double depth[16] = {0};
        for (int k = 0; k < 16; k++)
            depth[k] = d.type[k] != RP_CELL_WALL && d.h0[k] == 1.0 ? 1.0 : 0.0;
        int32_t lab[16];
        int nl = -1;
        rp_error e;
        assert_int_equal(rp_label_lakes(&d, depth, 0.0, 8, lab, &nl, &e), RP_OK);
        assert_int_equal(nl, want8[c]);
        assert_int_equal(rp_label_lakes(&d, depth, 0.0, 4, lab, &nl, &e), RP_OK);
        assert_int_equal(nl, 2);
        rp_domain_free(&d);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pit),
        cmocka_unit_test(test_nested),
        cmocka_unit_test(test_flat),
        cmocka_unit_test(test_nodata_hole),
        cmocka_unit_test(test_edge_outlet),
        cmocka_unit_test(test_no_outlet),
        cmocka_unit_test(test_connectivity),
        cmocka_unit_test(test_corner_nodata_outlet),
        cmocka_unit_test(test_corner_shut_by_walls),
        cmocka_unit_test(test_ties_determinism),
        cmocka_unit_test(test_random_against_oracle),
        cmocka_unit_test(test_bad_args),
        cmocka_unit_test(test_sand_square),
        cmocka_unit_test(test_sand_disk),
        cmocka_unit_test(test_sand_incline),
        cmocka_unit_test(test_labels),
        cmocka_unit_test(test_labels_corner_shut),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
