/* mkbench.c - benchmark DEMs for `make bench` (bench/fill.sh): large,
 * deterministic terrain with many depressions, written as GeoTIFF.
 *
 *   mkbench fractal N OUT.tif [SEED]   N x N cells of fractal terrain
 *   mkbench nested  N OUT.tif [SEED]   rimmed basins inside rimmed basins
 *   mkbench lake    N OUT.tif [SEED]   one round basin that floods into a
 *                                      single lake of about 0.785 N^2 cells
 *
 * "fractal" is fractional Brownian motion from value noise: octaves of a
 * bilinearly interpolated lattice of hashed values, each octave of twice
 * the frequency and half the amplitude (spectral slope beta = 2 + 2H with
 * H = 1, like the "fractal" DEMs of docs/PEERS.md), plus a little white noise
 * (5 cm) that leaves a pit in most cells' neighbourhoods.  "nested" lays a
 * grid of bowls whose rims rise towards a few larger bowls, the kind of
 * DEM where most cells lie in depressions of known spill level.  "lake" is
 * the paraboloid z = 10 r^2 (r = distance from the centre over the side)
 * with 1 cm of white noise: with open edges it spills where it meets the
 * middle of an edge, at r = 1/2 and 2.5 m, so that about 1 m of rain over
 * the square fills one lake over the inscribed disk (1.13 million cells at
 * N = 1200: the bench of a step against `repose fill`).  Heights in
 * metres on 1 m cells, origin (0, 0), no CRS.  The hash (a 64-bit
 * finaliser of MurmurHash3, public domain) makes every run identical.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "repose/io/raster.h"

static uint64_t mix(uint64_t x)
{
    x ^= x >> 33;
    x *= 0xff51afd7ed558ccdULL;
    x ^= x >> 33;
    x *= 0xc4ceb9fe1a85ec53ULL;
    x ^= x >> 33;
    return x;
}

/* Uniform in [0, 1) at lattice point (a, b) of octave o. */
static double lattice(uint64_t seed, int o, int64_t a, int64_t b)
{
    uint64_t h = mix(seed ^ mix((uint64_t)o * 0x9e3779b97f4a7c15ULL ^ mix((uint64_t)a ^ mix((uint64_t)b))));
    return (double)(h >> 11) * (1.0 / 9007199254740992.0);
}

static double value_noise(uint64_t seed, int o, double x, double y)
{
    double fx = floor(x), fy = floor(y);
    int64_t a = (int64_t)fx, b = (int64_t)fy;
    double u = x - fx, v = y - fy;
    /* smoothstep weights keep the surface C1 across lattice lines */
    u = u * u * (3.0 - 2.0 * u);
    v = v * v * (3.0 - 2.0 * v);
    double z00 = lattice(seed, o, a, b), z10 = lattice(seed, o, a + 1, b);
    double z01 = lattice(seed, o, a, b + 1), z11 = lattice(seed, o, a + 1, b + 1);
    return (1 - v) * ((1 - u) * z00 + u * z10) + v * ((1 - u) * z01 + u * z11);
}

static float fractal(uint64_t seed, int n, int i, int j)
{
    double z = 0.0, amp = 0.5 * n, f = 4.0 / n; /* 4 largest features across */
    for (int o = 0; o < 24 && f < 1.0; o++, amp *= 0.5, f *= 2.0)
        z += amp * 0.1 * value_noise(seed, o, i * f, j * f);
    z += 0.05 * lattice(seed, 99, i, j);
    return (float)z;
}

/* Bowls of size s (cells) rimmed at their edges, rims rising with the
 * larger bowl they sit in: depth 1 m per level. */
static float nested(uint64_t seed, int n, int i, int j)
{
    double z = 0.0;
    for (int s = n / 4, lev = 0; s >= 8; s /= 4, lev++) {
        double x = (double)(i % s) / s - 0.5, y = (double)(j % s) / s - 0.5;
        double r = fmax(fabs(x), fabs(y));          /* 0 at the centre, 0.5 at the rim */
        z += (4.0 - lev) * (1.0 - pow(1.0 - 2.0 * r, 2.0)); /* bowl, rim at 1 */
    }
    z += 0.01 * lattice(seed, 98, i, j);
    return (float)z;
}

static float lake(uint64_t seed, int n, int i, int j)
{
    double x = (i + 0.5) / n - 0.5, y = (j + 0.5) / n - 0.5;
    return (float)(10.0 * (x * x + y * y) + 0.01 * lattice(seed, 97, i, j));
}

int main(int argc, char **argv)
{
    if (argc < 4 || (strcmp(argv[1], "fractal") && strcmp(argv[1], "nested") &&
                     strcmp(argv[1], "lake"))) {
        fprintf(stderr, "usage: mkbench fractal|nested|lake N OUT.tif [SEED]\n");
        return 2;
    }
    int n = atoi(argv[2]);
    if (n < 8 || n > 65536) {
        fprintf(stderr, "mkbench: N <%s> must be in [8, 65536]\n", argv[2]);
        return 2;
    }
    uint64_t seed = argc > 4 ? strtoull(argv[4], NULL, 10) : 1;
    int frac = !strcmp(argv[1], "fractal"), one = !strcmp(argv[1], "lake");
    size_t cells = (size_t)n * (size_t)n;
    float *z = malloc(cells * sizeof *z);
    if (!z) {
        fprintf(stderr, "mkbench: out of memory for %d x %d cells\n", n, n);
        return 1;
    }
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++)
            z[(size_t)j * n + i] = one ? lake(seed, n, i, j)
                                   : frac ? fractal(seed, n, i, j) : nested(seed, n, i, j);
    rp_georef ref;
    memset(&ref, 0, sizeof ref);
    ref.g.nx = ref.g.ny = n;
    ref.g.dx = ref.g.dy = 1.0;
    double gt[6] = {0.0, 1.0, 0.0, (double)n, 0.0, -1.0};
    memcpy(ref.geotransform, gt, sizeof gt);
    ref.crs_wkt = "";
    const void *b[1] = {z};
    const char *names[1] = {one ? "one basin (m)" : frac ? "fractal terrain (m)"
                                                          : "nested basins (m)"};
    rp_meta_item meta[1] = {{"REPOSE_BENCH", argv[1]}};
    rp_error err;
    rp_status st = rp_raster_write(argv[3], "GTiff", &ref, RP_BAND_FLOAT32, 1, b, names, meta, 1,
                                   0.0, 0, &err);
    free(z);
    if (st != RP_OK) {
        fprintf(stderr, "mkbench: %s\n", err.msg);
        return (int)st;
    }
    return 0;
}
