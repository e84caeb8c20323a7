/* mkdem.c - generates the scene DEMs that config/ and the tests use.
 *
 * The DEMs are generated, not stored, so that a test can also make a
 * variant (another size) of the same scene.  Every scene is a formula;
 * its exact answers are in docs/MATH.md section 2 and in the tests.
 *
 *   mkdem all DIR                     the shipped scenes into DIR
 *   mkdem NAME OUT.tif [N]            one scene, N cells across (default per scene)
 *
 * Scenes (map units metres, north-up, origin at the south-west corner):
 *   bowl            paraboloid h0 = a r^2, a = 0.01 / m, 40 x 40 cells of 10 m
 *   two-reservoirs  the paper's Fig. 6: two paraboloid basins joined over a
 *                   sill, B (west) 1 m deeper than A (east), 60 x 30 cells of 10 m
 *   plane           tilted plane falling east at slope 0.01, 40 x 20 cells of 10 m
 *   demo            a gentle valley with eight pits that fill and spill,
 *                   120 x 80 cells of 10 m
 *   flat-table      a flat table at 0 m, 40 x 40 cells of 0.025 m (sand scenes)
 *   platform        the paper's Figs. 1, 2, 4, 5 (after their description): a unit
 *                   square, 60 x 60 cells; a platform tilted 0.1 north (x < 0.45),
 *                   a 0.1 m step down to a level terrace (0.45 < x < 0.7), then a
 *                   flank of slope 2 (steeper than gamma = 1) to a floor at 0
 *   ridge           the paper's Fig. 3, another support: a ridge along y with
 *                   flanks of slope 1.6 (> gamma = 1) on a floor at 0.05, its
 *                   crest falling 0.1 to the south; unit square, 60 x 60 cells
 *
 * The hard cases of `make stability` (bench/stability.py, not in `all`):
 *   flat-basin      a flat floor at 0 (the middle 200 x 200 m) inside walls
 *                   rising at 0.05, 40 x 40 cells of 10 m
 *   flat-pit        a flat DEM at 0 with one cell 1 m deep at (20, 20),
 *                   40 x 40 cells of 10 m
 *   hill-3, hill-10 a cone-shaped hill h0 = s (0.5 - r) of slope s = 3 or 10
 *                   on the unit square, 20 x 20 cells (steeper than gamma)
 *   noisy-plane     the plane, plus uniform noise of +-1 cm per cell
 *   chain-5         five paraboloid basins (curvature 0.004 / m) along x, each
 *                   1 m deeper than the one west of it, so that each spills
 *                   east into the next; 100 x 20 cells of 10 m
 *   holes           the bowl with three 2 x 2 nodata holes on its flanks
 *   cliff-0.1, cliff-0.3, cliff-1
 *                   a plateau 0.1, 0.3 or 1 m above a floor at 0 for x >= 0.5,
 *                   unit square, 60 x 60 cells
 *   toe-pit         a flat table with a 3 x 3 pit 0.2 m deep whose west side
 *                   lies R + 1.6 cells east of the centre cell's centre, R = 0.3
 *                   (beyond the toe of the cone a centre source builds); unit
 *                   square, 61 x 61 cells
 *   plane-pit-1, plane-pit-3
 *                   a plane rising 1 % to the east with a 1 m pit of 1 x 1 or
 *                   3 x 3 cells in its middle, 20 x 20 cells of 10 m
 * Heights a cell function gives as NaN are written as nodata (-9999).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "repose/io/raster.h"

typedef double (*height_fn)(double x, double y, double lx, double ly);

static double bowl(double x, double y, double lx, double ly)
{
    double dx = x - lx / 2, dy = y - ly / 2;
    return 0.01 * (dx * dx + dy * dy);
}

/* Two paraboloids of curvature a = 0.004 / m with centres 200 m apart;
 * the surface is the lower of the two, so the sill runs north-south at
 * the midpoint x = 300 m at height a * 100^2 = 40 m on the axis. */
static double two_reservoirs(double x, double y, double lx, double ly)
{
    const double a = 0.004, yc = ly / 2;
    double xa = 400.0, xb = 200.0;
    double ha = a * ((x - xa) * (x - xa) + (y - yc) * (y - yc));
    double hb = a * ((x - xb) * (x - xb) + (y - yc) * (y - yc)) - 1.0;
    (void)lx;
    return ha < hb ? ha : hb;
}

static double plane(double x, double y, double lx, double ly)
{
    (void)y;
    (void)ly;
    return 0.01 * (lx - x);
}

/* A valley falling east with eight Gaussian pits of different depths. */
static double demo(double x, double y, double lx, double ly)
{
    static const double pit[8][4] = {
        /* x, y, depth, radius (m) */
        {150, 400, 6, 80}, {300, 250, 4, 90}, {420, 520, 5, 70}, {560, 330, 7, 100},
        {700, 600, 3, 60}, {820, 220, 5, 80}, {950, 450, 4, 90}, {1080, 300, 6, 70},
    };
    double h = 0.004 * (lx - x) + 0.00002 * (y - ly / 2) * (y - ly / 2);
    for (int p = 0; p < 8; p++) {
        double dx = x - pit[p][0], dy = y - pit[p][1];
        h -= pit[p][2] * exp(-(dx * dx + dy * dy) / (pit[p][3] * pit[p][3]));
    }
    h += 0.3 * sin(x / 37.0) * cos(y / 29.0);
    return h + 20.0;
}

static double flat_table(double x, double y, double lx, double ly)
{
    (void)x; (void)y; (void)lx; (void)ly;
    return 0.0;
}

static double platform(double x, double y, double lx, double ly)
{
    (void)lx; (void)ly;
    if (x < 0.45)
        return 0.3 + 0.1 * (y - 0.5);
    if (x < 0.7)
        return 0.2;
    return fmax(0.0, 0.2 - 2.0 * (x - 0.7));
}

static double ridge(double x, double y, double lx, double ly)
{
    (void)lx; (void)ly;
    return fmax(0.05, 0.45 + 0.1 * (y - 1.0) - 1.6 * fabs(x - 0.5));
}


/* ---- the hard cases of `make stability` -------------------------------- */

/* Cell functions see the grid: (i, j) from the south-west, nx x ny cells of
 * size `cell`.  NaN is nodata. */
typedef double (*cell_fn)(int i, int j, int nx, int ny, double cell);

static double flat_basin(double x, double y, double lx, double ly)
{
    double d = fmax(fabs(x - lx / 2), fabs(y - ly / 2)) - lx / 4;
    return d > 0 ? 0.05 * d : 0.0;
}

static double flat_pit(int i, int j, int nx, int ny, double cell)
{
    (void)cell;
    return i == nx / 2 && j == ny / 2 ? -1.0 : 0.0;
}

static double hill(double x, double y, double s)
{
    return s * (0.5 - hypot(x - 0.5, y - 0.5));
}

static double hill3(double x, double y, double lx, double ly)
{
    (void)lx; (void)ly;
    return hill(x, y, 3.0);
}

static double hill10(double x, double y, double lx, double ly)
{
    (void)lx; (void)ly;
    return hill(x, y, 10.0);
}

/* the MurmurHash3 finaliser (public domain), as in mkbench.c: the same
 * noise on every run */
static double hash01(unsigned long long a)
{
    a ^= a >> 33;
    a *= 0xff51afd7ed558ccdULL;
    a ^= a >> 33;
    a *= 0xc4ceb9fe1a85ec53ULL;
    a ^= a >> 33;
    return (double)(a >> 11) * (1.0 / 9007199254740992.0);
}

static double noisy_plane(int i, int j, int nx, int ny, double cell)
{
    (void)ny;
    double x = (i + 0.5) * cell, lx = nx * cell;
    return 0.01 * (lx - x) + 0.02 * (hash01(((unsigned long long)j << 32) + (unsigned)i + 7) - 0.5);
}

/* Basin k (k = 0..4) centred at x = 100 + 200 k: the sill between k and k + 1
 * lies lower than the one between k - 1 and k, so water poured into basin 0
 * fills 0, spills into 1, and so on. */
static double chain5(double x, double y, double lx, double ly)
{
    (void)lx;
    double h = 1e30;
    for (int k = 0; k < 5; k++) {
        double dx = x - (100.0 + 200.0 * k), dy = y - ly / 2;
        h = fmin(h, 0.004 * (dx * dx + dy * dy) - 1.0 * k);
    }
    return h;
}

static double holes(int i, int j, int nx, int ny, double cell)
{
    static const int at[3][2] = {{8, 8}, {29, 12}, {18, 30}}; /* on a 40 x 40 grid */
    for (int h = 0; h < 3; h++) {
        int hi = at[h][0] * nx / 40, hj = at[h][1] * ny / 40;
        if (i >= hi && i < hi + 2 && j >= hj && j < hj + 2)
            return NAN;
    }
    return bowl((i + 0.5) * cell, (j + 0.5) * cell, nx * cell, ny * cell);
}

static double cliff(double x, double c) { return x < 0.5 ? c : 0.0; }
static double cliff01(double x, double y, double lx, double ly) { (void)y; (void)lx; (void)ly; return cliff(x, 0.1); }
static double cliff03(double x, double y, double lx, double ly) { (void)y; (void)lx; (void)ly; return cliff(x, 0.3); }
static double cliff1(double x, double y, double lx, double ly) { (void)y; (void)lx; (void)ly; return cliff(x, 1.0); }

static double toe_pit(int i, int j, int nx, int ny, double cell)
{
    double xc = (nx / 2 + 0.5) * cell, near = xc + 0.3 + 1.6 * cell, x0 = i * cell;
    int in = x0 >= near - 1e-9 && x0 < near + 3 * cell - 1e-9 && abs(j - ny / 2) <= 1;
    return in ? -0.2 : 0.0;
}

static double plane_pit(int i, int j, int nx, int ny, double cell, int side)
{
    int p0 = nx / 2 - side / 2, q0 = ny / 2 - side / 2;
    int in = i >= p0 && i < p0 + side && j >= q0 && j < q0 + side;
    return 0.01 * (i + 0.5) * cell - (in ? 1.0 : 0.0);
}

static double plane_pit1(int i, int j, int nx, int ny, double cell) { return plane_pit(i, j, nx, ny, cell, 1); }
static double plane_pit3(int i, int j, int nx, int ny, double cell) { return plane_pit(i, j, nx, ny, cell, 3); }

typedef struct {
    const char *name;
    height_fn f;
    int nx, ny;
    double cell;
    cell_fn fc;  /* instead of f, for scenes tied to the grid */
    int in_all;  /* written by `mkdem all` (the shipped scenes) */
} scene;

static const scene scenes[] = {
    {"bowl", bowl, 40, 40, 10.0, NULL, 1},
    {"two-reservoirs", two_reservoirs, 60, 30, 10.0, NULL, 1},
    {"plane", plane, 40, 20, 10.0, NULL, 1},
    {"demo", demo, 120, 80, 10.0, NULL, 1},
    {"flat-table", flat_table, 40, 40, 0.025, NULL, 1},
    {"platform", platform, 60, 60, 1.0 / 60.0, NULL, 1},
    {"ridge", ridge, 60, 60, 1.0 / 60.0, NULL, 1},
    {"flat-basin", flat_basin, 40, 40, 10.0, NULL, 0},
    {"flat-pit", NULL, 40, 40, 10.0, flat_pit, 0},
    {"hill-3", hill3, 20, 20, 0.05, NULL, 0},
    {"hill-10", hill10, 20, 20, 0.05, NULL, 0},
    {"noisy-plane", NULL, 40, 20, 10.0, noisy_plane, 0},
    {"chain-5", chain5, 100, 20, 10.0, NULL, 0},
    {"holes", NULL, 40, 40, 10.0, holes, 0},
    {"cliff-0.1", cliff01, 60, 60, 1.0 / 60.0, NULL, 0},
    {"cliff-0.3", cliff03, 60, 60, 1.0 / 60.0, NULL, 0},
    {"cliff-1", cliff1, 60, 60, 1.0 / 60.0, NULL, 0},
    {"toe-pit", NULL, 61, 61, 1.0 / 61.0, toe_pit, 0},
    {"plane-pit-1", NULL, 20, 20, 10.0, plane_pit1, 0},
    {"plane-pit-3", NULL, 20, 20, 10.0, plane_pit3, 0},
};

static int make(const scene *s, const char *path, int nx_override)
{
    int nx = s->nx, ny = s->ny;
    double cell = s->cell;
    if (nx_override > 0) {
        double lx = nx * cell;
        ny = (int)lround((double)ny * nx_override / nx);
        if (ny < 1)
            ny = 1;
        nx = nx_override;
        cell = lx / nx;
    }
    double lx = nx * cell, ly = ny * cell;
    float *v = malloc((size_t)nx * ny * sizeof *v);
    if (!v)
        return 1;
    int nodata = 0;
    for (int j = 0; j < ny; j++)
        for (int i = 0; i < nx; i++) {
            double z = s->fc ? s->fc(i, j, nx, ny, cell)
                             : s->f((i + 0.5) * cell, (j + 0.5) * cell, lx, ly);
            nodata |= isnan(z);
            v[(size_t)j * nx + i] = isnan(z) ? -9999.0f : (float)z;
        }
    rp_georef ref;
    memset(&ref, 0, sizeof ref);
    ref.g = (rp_grid){nx, ny, cell, cell};
    double gt[6] = {0.0, cell, 0.0, ly, 0.0, -cell};
    memcpy(ref.geotransform, gt, sizeof gt);
    ref.crs_wkt = "";
    const void *bands[1] = {v};
    const char *names[1] = {"elevation (m)"};
    rp_meta_item meta[1] = {{"REPOSE_SCENE", s->name}};
    rp_error err;
    rp_status st = rp_raster_write(path, "GTiff", &ref, RP_BAND_FLOAT32, 1, bands, names, meta, 1,
                                   -9999.0, nodata, &err);
    free(v);
    if (st != RP_OK) {
        fprintf(stderr, "mkdem: %s\n", err.msg);
        return 1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    size_t ns = sizeof scenes / sizeof scenes[0];
    if (argc == 3 && !strcmp(argv[1], "all")) {
        char path[4096];
        for (size_t s = 0; s < ns; s++) {
            if (!scenes[s].in_all)
                continue;
            snprintf(path, sizeof path, "%s/%s.tif", argv[2], scenes[s].name);
            if (make(&scenes[s], path, 0))
                return 1;
        }
        return 0;
    }
    if (argc == 3 || argc == 4) {
        for (size_t s = 0; s < ns; s++)
            if (!strcmp(argv[1], scenes[s].name))
                return make(&scenes[s], argv[2], argc == 4 ? atoi(argv[3]) : 0);
        fprintf(stderr, "mkdem: unknown scene <%s>\n", argv[1]);
        return 2;
    }
    fprintf(stderr, "usage: mkdem all DIR | mkdem NAME OUT.tif [NX]\n");
    return 2;
}
