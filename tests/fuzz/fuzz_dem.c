/* fuzz_dem.c - libFuzzer target for the DEM reader (make fuzz).
 *
 * The input's bytes become the file /vsimem/fuzz.tif, which
 * rp_raster_read_dem reads as any GDAL raster; when that succeeds, the
 * same file is also read back onto the DEM's own grid and onto a shifted,
 * coarser one (rp_raster_read_onto: the copy and the resampling paths).
 * Checked beyond ASan/UBSan: a failure is an input error (or out of
 * memory) with a message; a success has a grid of positive, finite cell
 * sizes within the cell limit, finite heights on every valid cell, and
 * finite resampled values.  Only the drivers a user would feed repose are
 * left registered (GTiff, AAIGrid, VRT, MEM, ENVI, EHdr, XYZ): the point is
 * repose's code, not every GDAL driver's.  This file is the fuzz build's
 * own entry and the only GDAL caller outside raster_gdal.c.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cpl_conv.h>
#include <cpl_vsi.h>
#include <gdal.h>

#include "repose/io/raster.h"

#define FUZZ_MAX_CELLS ((size_t)1 << 16)

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc, (void)argv;
    static const char *const keep[] = {"GTiff", "AAIGrid", "VRT", "MEM", "ENVI", "EHdr", "XYZ"};
    /* GDAL_SKIP is applied by GDALAllRegister, which deletes the skipped
     * drivers properly; the first call only lists the names. */
    static char skip[16384];
    size_t used = 0;
    GDALAllRegister();
    for (int k = 0; k < GDALGetDriverCount(); k++) {
        const char *name = GDALGetDriverShortName(GDALGetDriver(k));
        int wanted = 0;
        for (size_t j = 0; j < sizeof keep / sizeof *keep; j++)
            wanted |= strcmp(name, keep[j]) == 0;
        if (!wanted && used + strlen(name) + 2 < sizeof skip)
            used += (size_t)snprintf(skip + used, sizeof skip - used, "%s ", name);
    }
    CPLSetConfigOption("GDAL_SKIP", skip);
    GDALAllRegister();
    /* no side files, no network (a VRT may name /vsicurl/...) */
    CPLSetConfigOption("GDAL_PAM_ENABLED", "NO");
    CPLSetConfigOption("GDAL_CACHEMAX", "64");
    CPLSetConfigOption("GDAL_HTTP_PROXY", "127.0.0.1:9");
    CPLSetConfigOption("GDAL_HTTP_TIMEOUT", "1");
    CPLSetConfigOption("GDAL_DISABLE_READDIR_ON_OPEN", "EMPTY_DIR");
    return 0;
}

static void broken(const char *what, const char *detail)
{
    fprintf(stderr, "fuzz_dem: %s: %s\n", what, detail ? detail : "");
    abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *name = "/vsimem/fuzz.tif";
    VSILFILE *f = VSIFileFromMemBuffer(name, (GByte *)data, (vsi_l_offset)size, FALSE);
    if (!f)
        return 0;
    VSIFCloseL(f);

    double *dem = NULL, *onto = NULL;
    uint8_t *valid = NULL;
    rp_georef ref;
    rp_error err = {RP_OK, ""};
    rp_status st = rp_raster_read_dem(name, 1, FUZZ_MAX_CELLS, &dem, &valid, &ref, &err);
    if (st != RP_OK) {
        if (st != RP_ERR_INPUT && st != RP_ERR_INTERNAL)
            broken("unexpected status", err.msg);
        if (!err.msg[0])
            broken("failure without a message", NULL);
        if (dem || valid)
            broken("a failed read returned arrays", err.msg);
        VSIUnlink(name);
        return 0;
    }
    const rp_grid *g = &ref.g;
    size_t n = rp_ncells(g);
    if (g->nx < 1 || g->ny < 1 || n > FUZZ_MAX_CELLS)
        broken("grid size", NULL);
    if (!(g->dx > 0) || !(g->dy > 0) || !isfinite(g->dx) || !isfinite(g->dy))
        broken("cell size", NULL);
    for (size_t k = 0; k < n; k++)
        if (valid[k] > 1 || (valid[k] && !isfinite(dem[k])))
            broken("a valid cell without a finite height", NULL);
    for (int j = 0; j < g->ny; j += g->ny > 1 ? g->ny - 1 : 1)
        for (int i = 0; i < g->nx; i += g->nx > 1 ? g->nx - 1 : 1) {
            int ci, cj;
            double x = rp_georef_x(&ref, i), y = rp_georef_y(&ref, j);
            if (!isfinite(x) || !isfinite(y))
                broken("cell centre not finite", NULL);
            if (rp_georef_cell(&ref, x, y, &ci, &cj) && (ci != i || cj != j))
                broken("rp_georef_cell does not invert rp_georef_x/y", NULL);
        }

    /* the copy path: the file onto its own grid */
    if (rp_raster_read_onto(name, &ref, &onto, &err) == RP_OK) {
        for (size_t k = 0; k < n; k++)
            if (!isfinite(onto[k]))
                broken("read_onto gave a non-finite value", NULL);
        free(onto);
        onto = NULL;
    }
    /* the resampling path: a coarser grid shifted by a third of a cell */
    rp_georef other = ref;
    other.crs_wkt = ref.crs_wkt;
    other.g.nx = g->nx > 1 ? (g->nx + 1) / 2 : 1;
    other.g.ny = g->ny > 1 ? (g->ny + 1) / 2 : 1;
    other.geotransform[0] += ref.geotransform[1] / 3.0;
    other.geotransform[1] *= 2.0;
    other.geotransform[5] *= 2.0;
    if (rp_raster_read_onto(name, &other, &onto, &err) == RP_OK) {
        for (size_t k = 0; k < rp_ncells(&other.g); k++)
            if (!isfinite(onto[k]))
                broken("resampling gave a non-finite value", NULL);
        free(onto);
    }
    free(dem);
    free(valid);
    rp_georef_free(&ref);
    VSIUnlink(name);
    return 0;
}
