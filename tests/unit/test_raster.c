/* test_raster.c - the GDAL adapter (raster_gdal.c): row order, nodata,
 * refusals, drivers, geographic cell sizes and resampling.
 *
 * Grids are non-square (5 x 3 and the like) with non-square cells, so that
 * a swapped i/j or dx/dy shows.  Files go to a fresh folder under /tmp;
 * raw GDAL calls check what the adapter wrote independently of its reader.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cpl_conv.h>
#include <cpl_error.h>
#include <gdal.h>
#include <ogr_srs_api.h>

#include "repose/io/raster.h"
#include "test_util.h"


static void path_in(char *buf, size_t size, const char *name)
{
    snprintf(buf, size, "%s/%s", tu_dir, name);
}

static char *wkt_of_epsg(int code)
{
    OGRSpatialReferenceH srs = OSRNewSpatialReference(NULL);
    assert_non_null(srs);
    assert_int_equal(OSRImportFromEPSG(srs, code), OGRERR_NONE);
    char *w = NULL;
    assert_int_equal(OSRExportToWkt(srs, &w), OGRERR_NONE);
    char *copy = strdup(w);
    CPLFree(w);
    OSRDestroySpatialReference(srs);
    return copy;
}

static void make_ref(rp_georef *ref, int nx, int ny, const double gt[6], const char *wkt)
{
    memset(ref, 0, sizeof *ref);
    ref->g.nx = nx;
    ref->g.ny = ny;
    ref->g.dx = fabs(gt[1]);
    ref->g.dy = fabs(gt[5]);
    memcpy(ref->geotransform, gt, 6 * sizeof(double));
    ref->crs_wkt = strdup(wkt ? wkt : "");
}

/* Grid-order test data: distinct in every cell, identifying (i, j). */
static float value_at(int i, int j)
{
    return (float)(100 * j + i) + 0.25f;
}

static void write_float(const char *path, const char *driver, const rp_georef *ref,
                        const float *data, double nodata, int use_nodata)
{
    const void *bands[1] = {data};
    const char *names[1] = {"depth"};
    rp_error err = {0};
    rp_status st = rp_raster_write(path, driver, ref, RP_BAND_FLOAT32, 1, bands, names,
                                   NULL, 0, nodata, use_nodata, &err);
    if (st != RP_OK)
        fail_msg("write %s: %s", path, err.msg);
}

/* Create a one-band Float64 GTiff with raw GDAL, data given in FILE order. */
static void raw_gtiff(const char *path, int nx, int ny, const double gt[6],
                      const double *file_order, const char *wkt)
{
    GDALDriverH drv = GDALGetDriverByName("GTiff");
    assert_non_null(drv);
    GDALDatasetH ds = GDALCreate(drv, path, nx, ny, 1, GDT_Float64, NULL);
    assert_non_null(ds);
    double g[6];
    memcpy(g, gt, sizeof g);
    assert_int_equal(GDALSetGeoTransform(ds, g), CE_None);
    if (wkt)
        assert_int_equal(GDALSetProjection(ds, wkt), CE_None);
    assert_int_equal(GDALRasterIO(GDALGetRasterBand(ds, 1), GF_Write, 0, 0, nx, ny,
                                  (void *)file_order, nx, ny, GDT_Float64, 0, 0),
                     CE_None);
    GDALClose(ds);
}

static int setup(void **state)
{
    (void)state;
    GDALAllRegister();
    CPLPushErrorHandler(CPLQuietErrorHandler); /* the raw calls in the tests */
    return tu_dir_make("raster");
}

static int teardown(void **state)
{
    (void)state;
    CPLPopErrorHandler();
    return tu_dir_remove();
}

/* ---- round trip and row order --------------------------------------- */

static void test_roundtrip_north_up(void **state)
{
    (void)state;
    enum { NX = 5, NY = 3 };
    double gt[6] = {500000.0, 10.0, 0.0, 4000000.0, 0.0, -20.0};
    char *wkt = wkt_of_epsg(32633);
    rp_georef ref;
    make_ref(&ref, NX, NY, gt, wkt);
    float data[NX * NY];
    for (int j = 0; j < NY; j++)
        for (int i = 0; i < NX; i++)
            data[j * NX + i] = value_at(i, j);
    char path[512];
    path_in(path, sizeof path, "rt.tif");
    write_float(path, "GTiff", &ref, data, 0.0, 0);

    /* Raw GDAL: the southern grid row (j = 0) is the LAST file row. */
    GDALDatasetH ds = GDALOpen(path, GA_ReadOnly);
    assert_non_null(ds);
    float row[NX];
    GDALRasterBandH b = GDALGetRasterBand(ds, 1);
    assert_int_equal(GDALRasterIO(b, GF_Read, 0, NY - 1, NX, 1, row, NX, 1, GDT_Float32, 0, 0),
                     CE_None);
    for (int i = 0; i < NX; i++)
        assert_true(row[i] == value_at(i, 0));
    assert_int_equal(GDALRasterIO(b, GF_Read, 0, 0, NX, 1, row, NX, 1, GDT_Float32, 0, 0),
                     CE_None);
    for (int i = 0; i < NX; i++)
        assert_true(row[i] == value_at(i, NY - 1));
    double fgt[6];
    assert_int_equal(GDALGetGeoTransform(ds, fgt), CE_None);
    for (int k = 0; k < 6; k++)
        assert_true(fgt[k] == gt[k]);
    assert_string_equal(GDALGetDescription(b), "depth");
    int has = 1;
    GDALGetRasterNoDataValue(b, &has);
    assert_false(has);
    GDALClose(ds);

    double *dem = NULL;
    uint8_t *valid = NULL;
    rp_georef back;
    rp_error err = {0};
    assert_int_equal(rp_raster_read_dem(path, 1, RP_DEFAULT_MAX_CELLS, &dem, &valid, &back, &err),
                     RP_OK);
    assert_int_equal(back.g.nx, NX);
    assert_int_equal(back.g.ny, NY);
    assert_true(back.g.dx == 10.0);
    assert_true(back.g.dy == 20.0);
    assert_false(back.geographic);
    assert_false(back.has_nodata);
    assert_true(strstr(back.crs_wkt, "UTM zone 33N") != NULL);
    for (int k = 0; k < 6; k++)
        assert_true(back.geotransform[k] == gt[k]);
    for (int k = 0; k < NX * NY; k++) {
        assert_true(dem[k] == (double)data[k]);
        assert_int_equal(valid[k], 1);
    }
    free(dem);
    free(valid);
    rp_georef_free(&back);
    rp_georef_free(&ref);
    free(wkt);
}

static void test_coordinates(void **state)
{
    (void)state;
    enum { NX = 5, NY = 3 };
    double gt[6] = {1000.0, 10.0, 0.0, 2000.0, 0.0, -20.0};
    rp_georef ref;
    make_ref(&ref, NX, NY, gt, "");
    assert_true(rp_georef_x(&ref, 0) == 1005.0);
    assert_true(rp_georef_x(&ref, NX - 1) == 1045.0);
    /* j = 0 is the south row: its centre is 10 m above the bottom edge. */
    assert_true(rp_georef_y(&ref, 0) == 2000.0 - 60.0 + 10.0);
    assert_true(rp_georef_y(&ref, NY - 1) == 1990.0);
    for (int j = 0; j < NY; j++)
        for (int i = 0; i < NX; i++) {
            int ci = -1, cj = -1;
            assert_true(rp_georef_cell(&ref, rp_georef_x(&ref, i), rp_georef_y(&ref, j), &ci, &cj));
            assert_int_equal(ci, i);
            assert_int_equal(cj, j);
        }
    int ci, cj;
    assert_false(rp_georef_cell(&ref, 999.0, 1950.0, &ci, &cj));
    assert_false(rp_georef_cell(&ref, 1051.0, 1950.0, &ci, &cj));
    assert_false(rp_georef_cell(&ref, 1005.0, 2001.0, &ci, &cj));
    assert_false(rp_georef_cell(&ref, 1005.0, 1939.0, &ci, &cj));

    /* South-up: file row 0 is grid row 0. */
    double su[6] = {1000.0, 10.0, 0.0, 1940.0, 0.0, 20.0};
    memcpy(ref.geotransform, su, sizeof su);
    assert_true(rp_georef_y(&ref, 0) == 1950.0);
    assert_true(rp_georef_cell(&ref, 1005.0, 1951.0, &ci, &cj));
    assert_int_equal(cj, 0);
    rp_georef_free(&ref);
}

static void test_south_up_not_flipped(void **state)
{
    (void)state;
    enum { NX = 4, NY = 3 };
    double gt[6] = {0.0, 2.0, 0.0, 0.0, 0.0, 3.0};
    double file[NX * NY];
    for (int k = 0; k < NX * NY; k++)
        file[k] = k;
    char path[512];
    path_in(path, sizeof path, "southup.tif");
    raw_gtiff(path, NX, NY, gt, file, NULL);
    double *dem = NULL;
    uint8_t *valid = NULL;
    rp_georef ref;
    rp_error err = {0};
    assert_int_equal(rp_raster_read_dem(path, 1, 1000, &dem, &valid, &ref, &err), RP_OK);
    for (int k = 0; k < NX * NY; k++)
        assert_true(dem[k] == file[k]);
    assert_true(ref.g.dx == 2.0 && ref.g.dy == 3.0);
    assert_string_equal(ref.crs_wkt, "");

    /* And writing it back keeps file order. */
    float f[NX * NY];
    for (int k = 0; k < NX * NY; k++)
        f[k] = (float)dem[k];
    char out[512];
    path_in(out, sizeof out, "southup_out.tif");
    write_float(out, "GTiff", &ref, f, 0.0, 0);
    GDALDatasetH ds = GDALOpen(out, GA_ReadOnly);
    assert_non_null(ds);
    double got[NX * NY];
    assert_int_equal(GDALRasterIO(GDALGetRasterBand(ds, 1), GF_Read, 0, 0, NX, NY, got, NX, NY,
                                  GDT_Float64, 0, 0), CE_None);
    GDALClose(ds);
    for (int k = 0; k < NX * NY; k++)
        assert_true(got[k] == file[k]);
    free(dem);
    free(valid);
    rp_georef_free(&ref);
}

static void test_tiny_shapes(void **state)
{
    (void)state;
    int shapes[3][2] = {{1, 1}, {1, 7}, {7, 1}};
    for (int s = 0; s < 3; s++) {
        int nx = shapes[s][0], ny = shapes[s][1];
        double gt[6] = {0.0, 1.0, 0.0, (double)ny, 0.0, -1.0};
        rp_georef ref;
        make_ref(&ref, nx, ny, gt, "");
        float data[7];
        for (int k = 0; k < nx * ny; k++)
            data[k] = (float)(k + 1);
        char path[512];
        snprintf(path, sizeof path, "%s/tiny_%dx%d.tif", tu_dir, nx, ny);
        write_float(path, "GTiff", &ref, data, 0.0, 0);
        double *dem = NULL;
        uint8_t *valid = NULL;
        rp_georef back;
        rp_error err = {0};
        assert_int_equal(rp_raster_read_dem(path, 1, 100, &dem, &valid, &back, &err), RP_OK);
        assert_int_equal(back.g.nx, nx);
        assert_int_equal(back.g.ny, ny);
        for (int k = 0; k < nx * ny; k++)
            assert_true(dem[k] == data[k] && valid[k] == 1);
        free(dem);
        free(valid);
        rp_georef_free(&back);
        rp_georef_free(&ref);
    }
}

/* ---- nodata --------------------------------------------------------- */

static void test_nodata_and_nan(void **state)
{
    (void)state;
    enum { NX = 5, NY = 3 };
    double gt[6] = {0.0, 1.0, 0.0, 3.0, 0.0, -1.0};
    rp_georef ref;
    make_ref(&ref, NX, NY, gt, "");
    float data[NX * NY];
    for (int k = 0; k < NX * NY; k++)
        data[k] = (float)k;
    data[1 * NX + 2] = -9999.9f; /* not exact in double: float compare */
    data[0 * NX + 4] = NAN;
    data[2 * NX + 0] = INFINITY;
    char path[512];
    path_in(path, sizeof path, "nodata.tif");
    write_float(path, "GTiff", &ref, data, -9999.9, 1);

    double *dem = NULL;
    uint8_t *valid = NULL;
    rp_georef back;
    rp_error err = {0};
    assert_int_equal(rp_raster_read_dem(path, 1, 100, &dem, &valid, &back, &err), RP_OK);
    assert_true(back.has_nodata);
    assert_true(fabs(back.nodata - -9999.9) < 1e-3);
    for (int k = 0; k < NX * NY; k++) {
        int expect = !(k == 1 * NX + 2 || k == 0 * NX + 4 || k == 2 * NX + 0);
        assert_int_equal(valid[k], expect);
        if (expect)
            assert_true(dem[k] == k);
    }
    free(dem);
    free(valid);
    rp_georef_free(&back);

    /* NaN without any nodata value is still nodata. */
    path_in(path, sizeof path, "nan.tif");
    data[1 * NX + 2] = 7.0f;
    write_float(path, "GTiff", &ref, data, 0.0, 0);
    assert_int_equal(rp_raster_read_dem(path, 1, 100, &dem, &valid, &back, &err), RP_OK);
    assert_false(back.has_nodata);
    for (int k = 0; k < NX * NY; k++)
        assert_int_equal(valid[k], !(k == 0 * NX + 4 || k == 2 * NX + 0));
    free(dem);
    free(valid);
    rp_georef_free(&back);
    rp_georef_free(&ref);
}

static void test_mask_band(void **state)
{
    (void)state;
    enum { NX = 4, NY = 3 };
    double gt[6] = {0.0, 1.0, 0.0, 3.0, 0.0, -1.0};
    char path[512];
    path_in(path, sizeof path, "mask.tif");
    GDALDatasetH ds = GDALCreate(GDALGetDriverByName("GTiff"), path, NX, NY, 1, GDT_Float32, NULL);
    assert_non_null(ds);
    assert_int_equal(GDALSetGeoTransform(ds, gt), CE_None);
    float v[NX * NY];
    for (int k = 0; k < NX * NY; k++)
        v[k] = 1.0f;
    GDALRasterBandH b = GDALGetRasterBand(ds, 1);
    assert_int_equal(GDALRasterIO(b, GF_Write, 0, 0, NX, NY, v, NX, NY, GDT_Float32, 0, 0), CE_None);
    assert_int_equal(GDALCreateDatasetMaskBand(ds, GMF_PER_DATASET), CE_None);
    uint8_t m[NX * NY];
    memset(m, 255, sizeof m);
    m[0] = 0; /* file row 0, col 0 = north-west = grid (0, NY-1) */
    assert_int_equal(GDALRasterIO(GDALGetMaskBand(b), GF_Write, 0, 0, NX, NY, m, NX, NY, GDT_Byte,
                                  0, 0), CE_None);
    GDALClose(ds);

    double *dem = NULL;
    uint8_t *valid = NULL;
    rp_georef ref;
    rp_error err = {0};
    assert_int_equal(rp_raster_read_dem(path, 1, 100, &dem, &valid, &ref, &err), RP_OK);
    for (int j = 0; j < NY; j++)
        for (int i = 0; i < NX; i++)
            assert_int_equal(valid[j * NX + i], !(i == 0 && j == NY - 1));
    free(dem);
    free(valid);
    rp_georef_free(&ref);
}

/* ---- refusals ------------------------------------------------------- */

static void test_max_cells_refused(void **state)
{
    (void)state;
    double gt[6] = {0.0, 1.0, 0.0, 3.0, 0.0, -1.0};
    double file[15] = {0};
    char path[512];
    path_in(path, sizeof path, "big.tif");
    raw_gtiff(path, 5, 3, gt, file, NULL);
    double *dem = (double *)1;
    uint8_t *valid = (uint8_t *)1;
    rp_georef ref;
    rp_error err = {0};
    assert_int_equal(rp_raster_read_dem(path, 1, 14, &dem, &valid, &ref, &err), RP_ERR_INPUT);
    assert_null(dem);
    assert_null(valid);
    assert_non_null(strstr(err.msg, path));
    assert_non_null(strstr(err.msg, "15 cells"));
    assert_non_null(strstr(err.msg, "limit is 14 cells"));
    assert_non_null(strstr(err.msg, "about 1.8 kB")); /* 15 x 120 bytes */
    assert_non_null(strstr(err.msg, "--max-cells"));
    /* exactly at the limit is fine */
    assert_int_equal(rp_raster_read_dem(path, 1, 15, &dem, &valid, &ref, &err), RP_OK);
    free(dem);
    free(valid);
    rp_georef_free(&ref);
}

static void test_rotated_refused(void **state)
{
    (void)state;
    double gt[6] = {0.0, 1.0, 0.5, 3.0, 0.0, -1.0};
    double file[6] = {0};
    char path[512];
    path_in(path, sizeof path, "rotated.tif");
    raw_gtiff(path, 3, 2, gt, file, NULL);
    double *dem = NULL;
    uint8_t *valid = NULL;
    rp_georef ref;
    rp_error err = {0};
    assert_int_equal(rp_raster_read_dem(path, 1, 100, &dem, &valid, &ref, &err), RP_ERR_INPUT);
    assert_non_null(strstr(err.msg, "rotated"));
    assert_non_null(strstr(err.msg, path));
    assert_null(dem);
    assert_null(ref.crs_wkt);
}

static void test_missing_and_bad_band(void **state)
{
    (void)state;
    double *dem = NULL;
    uint8_t *valid = NULL;
    rp_georef ref;
    rp_error err = {0};
    const char *missing = "/nonexistent/folder/dem.tif";
    assert_int_equal(rp_raster_read_dem(missing, 1, 100, &dem, &valid, &ref, &err), RP_ERR_INPUT);
    assert_non_null(strstr(err.msg, "cannot open DEM </nonexistent/folder/dem.tif>: "));
    assert_true(strlen(err.msg) > strlen("cannot open DEM </nonexistent/folder/dem.tif>: "));

    double gt[6] = {0.0, 1.0, 0.0, 2.0, 0.0, -1.0};
    double file[6] = {0};
    char path[512];
    path_in(path, sizeof path, "oneband.tif");
    raw_gtiff(path, 3, 2, gt, file, NULL);
    assert_int_equal(rp_raster_read_dem(path, 2, 100, &dem, &valid, &ref, &err), RP_ERR_INPUT);
    assert_non_null(strstr(err.msg, "has 1 band; band 2 does not exist"));

    /* a file that is not a raster */
    path_in(path, sizeof path, "junk.tif");
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs("not a raster\n", f);
    fclose(f);
    assert_int_equal(rp_raster_read_dem(path, 1, 100, &dem, &valid, &ref, &err), RP_ERR_INPUT);
    assert_non_null(strstr(err.msg, path));
}

/* ---- other bands and drivers ---------------------------------------- */

static void test_int32_and_metadata(void **state)
{
    (void)state;
    enum { NX = 5, NY = 3 };
    double gt[6] = {0.0, 2.0, 0.0, 30.0, 0.0, -10.0};
    rp_georef ref;
    make_ref(&ref, NX, NY, gt, "");
    int32_t a[NX * NY], b[NX * NY];
    for (int k = 0; k < NX * NY; k++) {
        a[k] = k;
        b[k] = -1000000 * k;
    }
    const void *bands[2] = {a, b};
    const char *names[2] = {"lake_id", "other"};
    rp_meta_item meta[2] = {{"REPOSE_VERSION", "0.1.0"}, {"REPOSE_JOB", "dem: x.tif"}};
    char path[512];
    path_in(path, sizeof path, "lakes.tif");
    rp_error err = {0};
    assert_int_equal(rp_raster_write(path, "GTiff", &ref, RP_BAND_INT32, 2, bands, names, meta, 2,
                                     -9999.0, 1, &err), RP_OK);
    GDALDatasetH ds = GDALOpen(path, GA_ReadOnly);
    assert_non_null(ds);
    assert_int_equal(GDALGetRasterCount(ds), 2);
    assert_string_equal(GDALGetMetadataItem(ds, "REPOSE_VERSION", NULL), "0.1.0");
    assert_string_equal(GDALGetMetadataItem(ds, "REPOSE_JOB", NULL), "dem: x.tif");
    for (int k = 0; k < 2; k++) {
        GDALRasterBandH hb = GDALGetRasterBand(ds, k + 1);
        assert_int_equal(GDALGetRasterDataType(hb), GDT_Int32);
        assert_string_equal(GDALGetDescription(hb), names[k]);
        int has = 0;
        double nd = GDALGetRasterNoDataValue(hb, &has);
        assert_true(has && nd == -9999.0); /* int bands take the nodata too (lakes: -1) */
        int32_t got[NX * NY];
        assert_int_equal(GDALRasterIO(hb, GF_Read, 0, 0, NX, NY, got, NX, NY, GDT_Int32, 0, 0),
                         CE_None);
        const int32_t *src = k == 0 ? a : b;
        for (int j = 0; j < NY; j++)
            for (int i = 0; i < NX; i++)
                assert_int_equal(got[(NY - 1 - j) * NX + i], src[j * NX + i]);
    }
    assert_string_equal(GDALGetMetadataItem(ds, "COMPRESSION", "IMAGE_STRUCTURE"), "DEFLATE");
    GDALClose(ds);
    rp_georef_free(&ref);
}

static void test_tiled_when_large(void **state)
{
    (void)state;
    enum { NX = 256, NY = 300 };
    double gt[6] = {0.0, 1.0, 0.0, NY, 0.0, -1.0};
    rp_georef ref;
    make_ref(&ref, NX, NY, gt, "");
    float *data = calloc((size_t)NX * NY, sizeof *data);
    assert_non_null(data);
    data[0] = 1.0f;
    char path[512];
    path_in(path, sizeof path, "large.tif");
    write_float(path, "GTiff", &ref, data, 0.0, 0);
    GDALDatasetH ds = GDALOpen(path, GA_ReadOnly);
    assert_non_null(ds);
    int bx = 0, by = 0;
    GDALGetBlockSize(GDALGetRasterBand(ds, 1), &bx, &by);
    assert_int_equal(bx, 256);
    assert_int_equal(by, 256);
    float last;
    assert_int_equal(GDALRasterIO(GDALGetRasterBand(ds, 1), GF_Read, 0, NY - 1, 1, 1, &last, 1, 1,
                                  GDT_Float32, 0, 0), CE_None);
    assert_true(last == 1.0f);
    GDALClose(ds);
    free(data);
    rp_georef_free(&ref);
}

static void test_aaigrid_createcopy(void **state)
{
    (void)state;
    enum { NX = 5, NY = 3 };
    assert_true(rp_raster_driver_ok("AAIGrid"));
    assert_true(rp_raster_driver_ok("GTiff"));
    assert_false(rp_raster_driver_ok("NoSuchDriver"));
    assert_false(rp_raster_driver_ok(NULL));
    GDALDriverH drv = GDALGetDriverByName("AAIGrid");
    assert_null(GDALGetMetadataItem(drv, GDAL_DCAP_CREATE, NULL)); /* the path under test */

    double gt[6] = {100.0, 5.0, 0.0, 215.0, 0.0, -5.0};
    rp_georef ref;
    make_ref(&ref, NX, NY, gt, "");
    float data[NX * NY];
    for (int j = 0; j < NY; j++)
        for (int i = 0; i < NX; i++)
            data[j * NX + i] = value_at(i, j);
    data[3] = -9999.0f;
    char path[512];
    path_in(path, sizeof path, "grid.asc");
    write_float(path, "AAIGrid", &ref, data, -9999.0, 1);

    double *dem = NULL;
    uint8_t *valid = NULL;
    rp_georef back;
    rp_error err = {0};
    assert_int_equal(rp_raster_read_dem(path, 1, 100, &dem, &valid, &back, &err), RP_OK);
    assert_int_equal(back.g.nx, NX);
    assert_int_equal(back.g.ny, NY);
    assert_true(back.has_nodata);
    for (int k = 0; k < NX * NY; k++) {
        assert_int_equal(valid[k], k != 3);
        if (k != 3)
            assert_true(fabs(dem[k] - data[k]) < 1e-4);
    }
    for (int k = 0; k < 6; k++)
        assert_true(fabs(back.geotransform[k] - gt[k]) < 1e-9);
    free(dem);
    free(valid);
    rp_georef_free(&back);
    rp_georef_free(&ref);
}

/* Other writable drivers the job's output.format may name: values, row
 * order, nodata and metadata survive each (netCDF's SetMetadataItem
 * reports failure in GDAL 3.6 although it writes; this caught that). */
static void test_other_drivers(void **state)
{
    (void)state;
    enum { NX = 5, NY = 3 };
    const char *drivers[3] = {"netCDF", "HFA", "ENVI"};
    const char *ext[3] = {"nc", "img", "envi"};
    double gt[6] = {500000.0, 10.0, 0.0, 4000000.0, 0.0, -20.0};
    char *wkt = wkt_of_epsg(32633);
    rp_georef ref;
    make_ref(&ref, NX, NY, gt, wkt);
    float data[NX * NY];
    for (int j = 0; j < NY; j++)
        for (int i = 0; i < NX; i++)
            data[j * NX + i] = value_at(i, j);
    data[4] = -9999.0f;
    rp_meta_item meta[2] = {{"REPOSE_VERSION", "0.1.0"}, {"REPOSE_METHOD", "direct"}};
    const void *bands[1] = {data};
    const char *names[1] = {"depth"};
    for (int d = 0; d < 3; d++) {
        if (!rp_raster_driver_ok(drivers[d])) {
            print_message("skipped: no GDAL driver %s\n", drivers[d]);
            continue;
        }
        char path[512];
        snprintf(path, sizeof path, "%s/other.%s", tu_dir, ext[d]);
        rp_error err = {0};
        if (rp_raster_write(path, drivers[d], &ref, RP_BAND_FLOAT32, 1, bands, names, meta, 2,
                            -9999.0, 1, &err) != RP_OK)
            fail_msg("%s: %s", drivers[d], err.msg);
        double *dem = NULL;
        uint8_t *valid = NULL;
        rp_georef back;
        assert_int_equal(rp_raster_read_dem(path, 1, 100, &dem, &valid, &back, &err), RP_OK);
        for (int k = 0; k < NX * NY; k++) {
            assert_int_equal(valid[k], k != 4);
            if (k != 4)
                assert_true(dem[k] == (double)data[k]);
        }
        for (int k = 0; k < 6; k++)
            assert_true(fabs(back.geotransform[k] - gt[k]) < 1e-6);
        assert_true(back.crs_wkt[0] != '\0');
        free(dem);
        free(valid);
        rp_georef_free(&back);
    }
    rp_georef_free(&ref);
    free(wkt);
}

/* ---- geographic ----------------------------------------------------- */

static void test_geographic_metres(void **state)
{
    (void)state;
    enum { NX = 6, NY = 4 };
    /* 0.001 deg cells, centred on latitude 45.498 N */
    double gt[6] = {10.0, 0.001, 0.0, 45.5, 0.0, -0.001};
    char *wkt = wkt_of_epsg(4326);
    double file[NX * NY] = {0};
    char path[512];
    path_in(path, sizeof path, "geo.tif");
    raw_gtiff(path, NX, NY, gt, file, wkt);
    double *dem = NULL;
    uint8_t *valid = NULL;
    rp_georef ref;
    rp_error err = {0};
    assert_int_equal(rp_raster_read_dem(path, 1, 100, &dem, &valid, &ref, &err), RP_OK);
    assert_true(ref.geographic);
    assert_non_null(strstr(ref.note, "geographic"));
    assert_non_null(strstr(ref.note, path));
    /* WGS84 at 45.498 deg: N = 6388836 m, M = 6367352 m (Snyder 4-18, 4-20);
     * dx = 1e-3 * pi/180 * N cos(lat) = 78.14 m, dy = 111.13 m. */
    double lat = 45.498 * M_PI / 180.0;
    double e2 = 0.00669437999014, s = sin(lat);
    double n = 6378137.0 / sqrt(1 - e2 * s * s);
    double m = 6378137.0 * (1 - e2) / pow(1 - e2 * s * s, 1.5);
    assert_true(fabs(ref.g.dx - 1e-3 * M_PI / 180 * n * cos(lat)) < 1e-6);
    assert_true(fabs(ref.g.dy - 1e-3 * M_PI / 180 * m) < 1e-6);
    assert_true(ref.g.dx > 78.0 && ref.g.dx < 78.3);
    assert_true(ref.g.dy > 111.0 && ref.g.dy < 111.3);
    /* the geotransform stays in degrees */
    assert_true(ref.geotransform[1] == 0.001);
    free(dem);
    free(valid);
    rp_georef_free(&ref);
    free(wkt);
}

/* ---- read_onto ------------------------------------------------------ */

static void test_read_onto_resampled(void **state)
{
    (void)state;
    /* DEM grid: 6 x 4 cells of 10 m; source: 3 x 2 cells of 20 m over the
     * same extent, holding f = x + 2 y at its cell centres.  Bilinear
     * interpolation reproduces a linear f exactly between source centres. */
    enum { NX = 6, NY = 4, SX = 3, SY = 2 };
    double x0 = 1000.0, ytop = 2040.0;
    double gt[6] = {x0, 10.0, 0.0, ytop, 0.0, -10.0};
    double sgt[6] = {x0, 20.0, 0.0, ytop, 0.0, -20.0};
    char *wkt = wkt_of_epsg(32633);
    double file[SX * SY];
    for (int r = 0; r < SY; r++)
        for (int c = 0; c < SX; c++) {
            double x = x0 + (c + 0.5) * 20.0, y = ytop - (r + 0.5) * 20.0;
            file[r * SX + c] = (x - x0) + 2.0 * (y - 2000.0);
        }
    char path[512];
    path_in(path, sizeof path, "coarse.tif");
    raw_gtiff(path, SX, SY, sgt, file, NULL); /* no CRS: taken as the DEM's */
    rp_georef ref;
    make_ref(&ref, NX, NY, gt, wkt);
    double *v = NULL;
    rp_error err = {0};
    assert_int_equal(rp_raster_read_onto(path, &ref, &v, &err), RP_OK);
    for (int j = 0; j < NY; j++)
        for (int i = 0; i < NX; i++) {
            double x = rp_georef_x(&ref, i), y = rp_georef_y(&ref, j);
            double f = (x - x0) + 2.0 * (y - 2000.0);
            double got = v[j * NX + i];
            assert_true(isfinite(got));
            if (i >= 1 && i <= NX - 2 && j >= 1 && j <= NY - 2)
                assert_true(fabs(got - f) < 1e-6);
            else
                assert_true(got >= 30.0 - 1e-9 && got <= 110.0 + 1e-9); /* source range */
        }
    /* grid order: north rows hold larger values */
    assert_true(v[(NY - 1) * NX + 2] > v[2]);
    free(v);

    /* A source shifted half out of the DEM: outside is 0, nodata is 0. */
    double shifted[6] = {x0 + 30.0, 10.0, 0.0, ytop, 0.0, -10.0};
    double sfile[NX * NY];
    for (int k = 0; k < NX * NY; k++)
        sfile[k] = 5.0;
    path_in(path, sizeof path, "shifted.tif");
    raw_gtiff(path, NX, NY, shifted, sfile, wkt);
    assert_int_equal(rp_raster_read_onto(path, &ref, &v, &err), RP_OK);
    for (int j = 0; j < NY; j++)
        for (int i = 0; i < NX; i++) {
            double got = v[j * NX + i];
            if (i < 3)
                assert_true(got == 0.0);
            else
                assert_true(fabs(got - 5.0) < 1e-9);
        }
    free(v);
    rp_georef_free(&ref);
    free(wkt);
}

static void test_read_onto_same_grid(void **state)
{
    (void)state;
    enum { NX = 5, NY = 3 };
    double gt[6] = {0.0, 1.0, 0.0, 3.0, 0.0, -2.0};
    rp_georef ref;
    make_ref(&ref, NX, NY, gt, "");
    float data[NX * NY];
    for (int j = 0; j < NY; j++)
        for (int i = 0; i < NX; i++)
            data[j * NX + i] = value_at(i, j) * 1e-6f;
    data[2] = -1.0f;
    data[7] = NAN;
    char path[512];
    path_in(path, sizeof path, "rates.tif");
    write_float(path, "GTiff", &ref, data, -1.0, 1);
    double *v = NULL;
    rp_error err = {0};
    assert_int_equal(rp_raster_read_onto(path, &ref, &v, &err), RP_OK);
    for (int k = 0; k < NX * NY; k++)
        assert_true(v[k] == ((k == 2 || k == 7) ? 0.0 : (double)data[k]));
    free(v);

    assert_int_equal(rp_raster_read_onto("/nonexistent/r.tif", &ref, &v, &err), RP_ERR_INPUT);
    assert_non_null(strstr(err.msg, "</nonexistent/r.tif>"));
    assert_null(v);
    rp_georef_free(&ref);
}

/* ---- write failures ------------------------------------------------- */

static void test_write_failures(void **state)
{
    (void)state;
    enum { NX = 5, NY = 3 };
    double gt[6] = {0.0, 1.0, 0.0, 3.0, 0.0, -1.0};
    rp_georef ref;
    make_ref(&ref, NX, NY, gt, "");
    float data[NX * NY] = {0};
    const void *bands[1] = {data};
    rp_error err = {0};

    const char *nodir = "/nonexistent_repose_dir/depth.tif";
    assert_int_equal(rp_raster_write(nodir, "GTiff", &ref, RP_BAND_FLOAT32, 1, bands, NULL, NULL,
                                     0, 0.0, 0, &err), RP_ERR_OUTPUT);
    assert_non_null(strstr(err.msg, "cannot write </nonexistent_repose_dir/depth.tif>: "));

    /* A full disk: the error may come only at flush or close. */
    struct stat sb;
    if (stat("/dev/full", &sb) == 0) {
        assert_int_equal(rp_raster_write("/dev/full", "GTiff", &ref, RP_BAND_FLOAT32, 1, bands,
                                         NULL, NULL, 0, 0.0, 0, &err), RP_ERR_OUTPUT);
        assert_non_null(strstr(err.msg, "</dev/full>"));
        assert_int_equal(stat("/dev/full", &sb), 0); /* not removed */
        assert_true(S_ISCHR(sb.st_mode));
        assert_int_equal(rp_raster_write("/dev/full", "AAIGrid", &ref, RP_BAND_FLOAT32, 1, bands,
                                         NULL, NULL, 0, 0.0, 0, &err), RP_ERR_OUTPUT);
        assert_non_null(strstr(err.msg, "</dev/full>"));
    } else {
        print_message("skipped: no /dev/full\n");
    }

    /* A disk that fills up half way (a file size limit, EFBIG): the
     * partial file is removed. */
    {
        enum { BX = 64, BY = 50 };
        double bgt[6] = {0.0, 1.0, 0.0, BY, 0.0, -1.0};
        rp_georef big;
        make_ref(&big, BX, BY, bgt, "");
        float noise[BX * BY];
        unsigned u = 12345;
        for (int k = 0; k < BX * BY; k++) {
            u = u * 1103515245u + 12345u; /* incompressible enough */
            noise[k] = (float)(u >> 8);
        }
        const void *nb[1] = {noise};
        const char *drivers[2] = {"GTiff", "AAIGrid"};
        for (int d = 0; d < 2; d++) {
            char part[512];
            snprintf(part, sizeof part, "%s/partial_%s", tu_dir, drivers[d]);
            struct rlimit old, lim;
            assert_int_equal(getrlimit(RLIMIT_FSIZE, &old), 0);
            lim = old;
            lim.rlim_cur = 4096;
            void (*prev)(int) = signal(SIGXFSZ, SIG_IGN);
            assert_int_equal(setrlimit(RLIMIT_FSIZE, &lim), 0);
            rp_status st = rp_raster_write(part, drivers[d], &big, RP_BAND_FLOAT32, 1, nb, NULL,
                                           NULL, 0, 0.0, 0, &err);
            assert_int_equal(setrlimit(RLIMIT_FSIZE, &old), 0);
            signal(SIGXFSZ, prev);
            assert_int_equal(st, RP_ERR_OUTPUT);
            assert_non_null(strstr(err.msg, part));
            assert_int_not_equal(stat(part, &sb), 0); /* removed */
        }
        rp_georef_free(&big);
    }

    /* A read-only folder (root writes anyway, so only as another user). */
    char ro[512], path[600];
    path_in(ro, sizeof ro, "readonly");
    assert_int_equal(mkdir(ro, 0555), 0);
    snprintf(path, sizeof path, "%s/depth.tif", ro);
    if (geteuid() != 0) {
        assert_int_equal(rp_raster_write(path, "GTiff", &ref, RP_BAND_FLOAT32, 1, bands, NULL,
                                         NULL, 0, 0.0, 0, &err), RP_ERR_OUTPUT);
        assert_non_null(strstr(err.msg, path));
    } else {
        print_message("skipped read-only folder: running as root\n");
    }
    chmod(ro, 0755);

    assert_int_equal(rp_raster_write("x.tif", "NoSuchDriver", &ref, RP_BAND_FLOAT32, 1, bands,
                                     NULL, NULL, 0, 0.0, 0, &err), RP_ERR_OUTPUT);
    assert_non_null(strstr(err.msg, "<NoSuchDriver>"));
    rp_georef_free(&ref);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_roundtrip_north_up),
        cmocka_unit_test(test_coordinates),
        cmocka_unit_test(test_south_up_not_flipped),
        cmocka_unit_test(test_tiny_shapes),
        cmocka_unit_test(test_nodata_and_nan),
        cmocka_unit_test(test_mask_band),
        cmocka_unit_test(test_max_cells_refused),
        cmocka_unit_test(test_rotated_refused),
        cmocka_unit_test(test_missing_and_bad_band),
        cmocka_unit_test(test_int32_and_metadata),
        cmocka_unit_test(test_tiled_when_large),
        cmocka_unit_test(test_aaigrid_createcopy),
        cmocka_unit_test(test_other_drivers),
        cmocka_unit_test(test_geographic_metres),
        cmocka_unit_test(test_read_onto_resampled),
        cmocka_unit_test(test_read_onto_same_grid),
        cmocka_unit_test(test_write_failures),
    };
    int rc = cmocka_run_group_tests(tests, setup, teardown);
    GDALDestroyDriverManager();
    return rc;
}
