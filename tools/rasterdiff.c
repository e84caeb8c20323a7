/* rasterdiff.c - max and RMS difference of band 1 of two rasters on the
 * same grid, over the cells valid in both: "max rms" on one line.  The
 * benchmark uses it for each method's error against direct. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "repose/io/raster.h"

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: rasterdiff A B\n");
        return 2;
    }
    double *a, *b;
    uint8_t *va, *vb;
    rp_georef ra, rb;
    rp_error err;
    if (rp_raster_read_dem(argv[1], 1, RP_DEFAULT_MAX_CELLS, &a, &va, &ra, &err) ||
        rp_raster_read_dem(argv[2], 1, RP_DEFAULT_MAX_CELLS, &b, &vb, &rb, &err)) {
        fprintf(stderr, "rasterdiff: %s\n", err.msg);
        return 5;
    }
    if (ra.g.nx != rb.g.nx || ra.g.ny != rb.g.ny) {
        fprintf(stderr, "rasterdiff: grids differ (%d x %d, %d x %d)\n", ra.g.nx, ra.g.ny,
                rb.g.nx, rb.g.ny);
        return 5;
    }
    double mx = 0.0, ss = 0.0;
    size_t n = rp_ncells(&ra.g), m = 0;
    for (size_t k = 0; k < n; k++)
        if (va[k] && vb[k]) {
            double d = fabs(a[k] - b[k]);
            mx = fmax(mx, d);
            ss += d * d;
            m++;
        }
    printf("%.6g %.6g\n", mx, m ? sqrt(ss / m) : 0.0);
    free(a); free(b); free(va); free(vb);
    rp_georef_free(&ra);
    rp_georef_free(&rb);
    return 0;
}
