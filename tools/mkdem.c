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

typedef struct {
    const char *name;
    height_fn f;
    int nx, ny;
    double cell;
} scene;

static const scene scenes[] = {
    {"bowl", bowl, 40, 40, 10.0},
    {"two-reservoirs", two_reservoirs, 60, 30, 10.0},
    {"plane", plane, 40, 20, 10.0},
    {"demo", demo, 120, 80, 10.0},
    {"flat-table", flat_table, 40, 40, 0.025},
    {"platform", platform, 60, 60, 1.0 / 60.0},
    {"ridge", ridge, 60, 60, 1.0 / 60.0},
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
    for (int j = 0; j < ny; j++)
        for (int i = 0; i < nx; i++)
            v[(size_t)j * nx + i] = (float)s->f((i + 0.5) * cell, (j + 0.5) * cell, lx, ly);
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
                                   0.0, 0, &err);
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
