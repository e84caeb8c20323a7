/* test_compare.c - compare's metrics on constructed masks and depths whose
 * IoU, lake matching and errors are known by hand.  Grids are not square
 * (12 x 7) to catch i/j swaps. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "repose/solve/compare.h"
#include "repose/io/compare_io.h"

enum { NX = 12, NY = 7, N = NX * NY };

static void rect(double *a, int i0, int i1, int j0, int j1, double v)
{
    for (int j = j0; j <= j1; j++)
        for (int i = i0; i <= i1; i++)
            a[j * NX + i] = v;
}

static const rp_grid G = {NX, NY, 2.0, 3.0}; /* cells of 6 m^2 */

static rp_compare_opts opts(int depth)
{
    rp_compare_opts o = {1e-3, 4, depth, depth};
    return o;
}

/* One 4 x 4 lake against the same shifted one column east:
 * overlap 12, union 20: IoU 0.6, precision = recall = F1 = 0.75. */
static void test_shifted_square(void **state)
{
    (void)state;
    double a[N] = {0}, b[N] = {0};
    rect(a, 1, 4, 1, 4, 1.0);
    rect(b, 2, 5, 1, 4, 1.0);
    rp_compare_opts o = opts(0);
    rp_compare_result r;
    rp_error e;
    assert_int_equal(rp_compare_lakes(&G, a, b, NULL, &o, &r, &e), RP_OK);
    assert_int_equal(r.tp, 12);
    assert_int_equal(r.fp, 4);
    assert_int_equal(r.fn, 4);
    assert_int_equal(r.tn, N - 20);
    assert_true(fabs(r.iou - 0.6) < 1e-15);
    assert_true(fabs(r.precision - 0.75) < 1e-15);
    assert_true(fabs(r.recall - 0.75) < 1e-15);
    assert_true(fabs(r.f1 - 0.75) < 1e-15);
    assert_true(r.area_ref_m2 == 96.0 && r.area_cand_m2 == 96.0);
    assert_int_equal(r.lakes_ref, 1);
    assert_int_equal(r.lakes_cand, 1);
    assert_int_equal(r.matched, 1);
    assert_true(fabs(r.matched_iou_mean - 0.6) < 1e-15);
    assert_int_equal(r.missed + r.spurious + r.split + r.merged, 0);
    assert_false(r.has_depth);
    assert_true(isnan(r.depth_rmse_m));
    rp_compare_free(&r);
    /* Shifted by 3: overlap 4, union 28, IoU 1/7 < 0.5: no match, both
     * partial. */
    memset(b, 0, sizeof b);
    rect(b, 4, 7, 1, 4, 1.0);
    assert_int_equal(rp_compare_lakes(&G, a, b, NULL, &o, &r, &e), RP_OK);
    assert_true(fabs(r.iou - 4.0 / 28.0) < 1e-15);
    assert_int_equal(r.matched, 0);
    assert_int_equal(r.partial_ref, 1);
    assert_int_equal(r.partial_cand, 1);
    rp_compare_free(&r);
}

/* A reference lake split in two by a dry column in the candidate, a
 * missed lake, a spurious lake; then the roles swapped (merged). */
static void test_split_merge_missed(void **state)
{
    (void)state;
    double a[N] = {0}, b[N] = {0};
    rect(a, 0, 6, 0, 1, 2.0);   /* 14 cells */
    rect(b, 0, 2, 0, 1, 2.0);   /* 6 cells inside it */
    rect(b, 4, 6, 0, 1, 2.0);   /* 6 cells inside it */
    rect(a, 10, 11, 5, 6, 1.0); /* missed: 4 cells */
    rect(b, 0, 0, 5, 6, 1.0);   /* spurious: 2 cells */
    rect(b, 3, 3, 5, 5, 1.0);   /* spurious: 1 cell */
    rp_compare_opts o = opts(1);
    rp_compare_result r;
    rp_error e;
    assert_int_equal(rp_compare_lakes(&G, a, b, NULL, &o, &r, &e), RP_OK);
    assert_int_equal(r.lakes_ref, 2);
    assert_int_equal(r.lakes_cand, 4);
    assert_int_equal(r.matched, 0);
    assert_int_equal(r.split, 1);
    assert_int_equal(r.split_parts, 2);
    assert_int_equal(r.merged, 0);
    assert_int_equal(r.missed, 1);
    assert_true(r.missed_area_m2 == 24.0);
    assert_int_equal(r.missed_list[0].cells, 4);
    assert_int_equal(r.missed_list[0].first, 5 * NX + 10);
    assert_int_equal(r.spurious, 2);
    assert_true(r.spurious_area_m2 == 18.0);
    assert_int_equal(r.spurious_list[0].cells, 2); /* largest first */
    assert_int_equal(r.spurious_list[1].cells, 1);
    /* IoU: tp 12, fn 2 + 4, fp 3: 12 / 21. */
    assert_true(fabs(r.iou - 12.0 / 21.0) < 1e-15);
    /* Depths over the union (21 cells): the dry column (2 cells) and the
     * missed lake (4 cells of 1) and spurious (3 cells of 1):
     * errors -2 x2, -1 x4, +1 x3, 0 x12. */
    assert_true(r.has_depth);
    assert_int_equal(r.union_cells, 21);
    assert_true(fabs(r.depth_mean_error_m - (-4.0 - 4.0 + 3.0) / 21.0) < 1e-15);
    assert_true(fabs(r.depth_rmse_m - sqrt((8.0 + 4.0 + 3.0) / 21.0)) < 1e-15);
    assert_true(r.depth_max_abs_error_m == 2.0);
    assert_true(r.volume_ref_m3 == (28.0 + 4.0) * 6.0);
    assert_true(r.volume_cand_m3 == (24.0 + 3.0) * 6.0);
    assert_true(r.volume_error_m3 == -5.0 * 6.0);
    assert_true(fabs(r.volume_rel_error + 5.0 / 32.0) < 1e-15);
    rp_compare_free(&r);
    /* Swapped: the two candidate lakes are merged by one. */
    assert_int_equal(rp_compare_lakes(&G, b, a, NULL, &o, &r, &e), RP_OK);
    assert_int_equal(r.merged, 1);
    assert_int_equal(r.merged_parts, 2);
    assert_int_equal(r.split, 0);
    assert_int_equal(r.missed, 2);
    assert_int_equal(r.spurious, 1);
    assert_true(fabs(r.precision - 12.0 / 18.0) < 1e-15);
    assert_true(fabs(r.recall - 12.0 / 15.0) < 1e-15);
    rp_compare_free(&r);
}

/* Threshold, connectivity of the lake matching, nodata exclusion, empty
 * inputs. */
static void test_threshold_and_edges(void **state)
{
    (void)state;
    double a[N] = {0}, b[N] = {0};
    rect(a, 0, 0, 0, 0, 0.5);
    rect(a, 1, 1, 1, 1, 0.5); /* diagonal neighbour */
    rect(b, 0, 0, 0, 0, 0.5);
    rect(b, 1, 1, 1, 1, 1e-4); /* below the threshold */
    rp_compare_opts o = opts(1);
    rp_compare_result r;
    rp_error e;
    assert_int_equal(rp_compare_lakes(&G, a, b, NULL, &o, &r, &e), RP_OK);
    assert_int_equal(r.lakes_ref, 2);
    assert_true(fabs(r.iou - 0.5) < 1e-15);
    assert_int_equal(r.matched, 1);
    assert_int_equal(r.missed, 1);
    rp_compare_free(&r);
    o.connectivity = 8;
    assert_int_equal(rp_compare_lakes(&G, a, b, NULL, &o, &r, &e), RP_OK);
    assert_int_equal(r.lakes_ref, 1);
    assert_int_equal(r.matched, 1); /* IoU 1/2 */
    rp_compare_free(&r);
    /* Nodata: NaN or valid = 0 excludes a cell from everything. */
    uint8_t valid[N];
    memset(valid, 1, sizeof valid);
    valid[1 * NX + 1] = 0;
    assert_int_equal(rp_compare_lakes(&G, a, b, valid, &o, &r, &e), RP_OK);
    assert_true(r.iou == 1.0);
    assert_int_equal(r.cells_excluded, 1);
    assert_int_equal(r.cells_compared, N - 1);
    rp_compare_free(&r);
    b[0] = NAN;
    assert_int_equal(rp_compare_lakes(&G, a, b, valid, &o, &r, &e), RP_OK);
    assert_int_equal(r.cells_excluded, 2);
    /* no lake cell left on either side: IoU undefined, never 1 (issue 13) */
    assert_true(isnan(r.iou) && isnan(r.f1));
    assert_true(isnan(r.precision) && isnan(r.recall));
    assert_int_equal(r.lakes_ref + r.lakes_cand, 0);
    rp_compare_free(&r);
    /* A lake cell is deeper than the threshold, not as deep (one rule with
     * fill): threshold 0 leaves dry cells dry. */
    double z[N] = {0};
    z[3] = 0.2;
    o.threshold_m = 0.0;
    assert_int_equal(rp_compare_lakes(&G, z, z, NULL, &o, &r, &e), RP_OK);
    assert_int_equal(r.tp + r.fn, 1);
    assert_true(r.iou == 1.0);
    rp_compare_free(&r);
    o.threshold_m = 0.2; /* depth 0.2 is not deeper than 0.2 */
    assert_int_equal(rp_compare_lakes(&G, z, z, NULL, &o, &r, &e), RP_OK);
    assert_int_equal(r.tp + r.fn, 0);
    rp_compare_free(&r);
}

/* Identical depth maps: every score perfect, every error 0. */
static void test_identical(void **state)
{
    (void)state;
    double a[N];
    for (int k = 0; k < N; k++)
        a[k] = (k * 7919 % 13) < 4 ? 0.01 * (k % 5 + 1) : 0.0;
    rp_compare_opts o = opts(1);
    rp_compare_result r;
    rp_error e;
    assert_int_equal(rp_compare_lakes(&G, a, a, NULL, &o, &r, &e), RP_OK);
    assert_true(r.iou == 1.0 && r.precision == 1.0 && r.recall == 1.0 && r.f1 == 1.0);
    assert_int_equal(r.matched, r.lakes_ref);
    assert_int_equal(r.lakes_ref, r.lakes_cand);
    assert_true(r.depth_rmse_m == 0.0 && r.volume_error_m3 == 0.0);
    rp_compare_free(&r);
}

static void test_field(void **state)
{
    (void)state;
    double a[4] = {1, 2, 3, NAN}, b[4] = {2, 2, 1, 5};
    rp_field_error f;
    rp_compare_field(4, a, b, NULL, &f);
    assert_int_equal(f.cells, 3);
    assert_true(fabs(f.mean_error - (-1.0 / 3.0)) < 1e-15);
    assert_true(fabs(f.rmse - sqrt(5.0 / 3.0)) < 1e-15);
    assert_true(f.max_abs_error == 2.0);
    assert_true(fabs(f.mean_ref - 2.0) < 1e-15);
}

static rp_georef geo(int nx, int ny, double x0, double ytop, double c, char *wkt)
{
    rp_georef r;
    memset(&r, 0, sizeof r);
    r.g = (rp_grid){nx, ny, c, c};
    double gt[6] = {x0, c, 0.0, ytop, 0.0, -c};
    memcpy(r.geotransform, gt, sizeof gt);
    r.crs_wkt = wkt;
    return r;
}

/* Mismatched grids are named exactly; tolerated differences are noted. */
static void test_same_grid(void **state)
{
    (void)state;
    char why[1024], note[1024];
    char none[] = "";
    char wkt1[] = "GEOGCS[\"NAD83\",DATUM[\"North_American_Datum_1983\",AUTHORITY[\"EPSG\",\"6269\"]],"
                  "AUTHORITY[\"EPSG\",\"4269\"]]";
    char wkt2[] = "GEOGCRS[\"NAD83\",DATUM[\"North American Datum 1983\"],ID[\"EPSG\",4269]]";
    char wkt3[] = "GEOGCS[\"NAD83\",DATUM[\"North_American_Datum_1983\",AUTHORITY[\"EPSG\",\"6269\"]]]";
    char utm[] = "PROJCS[\"WGS 84 / UTM zone 11N\",GEOGCS[\"WGS 84\"],AUTHORITY[\"EPSG\",\"32611\"]]";
    rp_georef a = geo(NX, NY, 0, 70, 10, none);
    rp_georef b = geo(NX, NY, 0, 70, 10, none);
    assert_int_equal(rp_compare_same_grid(&a, &b, why, sizeof why, note, sizeof note), 1);
    assert_string_equal(note, "");
    b = geo(NX - 1, NY, 0, 70, 10, none);
    assert_int_equal(rp_compare_same_grid(&a, &b, why, sizeof why, note, sizeof note), 0);
    assert_non_null(strstr(why, "size 12 x 7 cells (reference) vs 11 x 7 (candidate)"));
    b = geo(NX, NY, 0, 70, 5, none);
    assert_int_equal(rp_compare_same_grid(&a, &b, why, sizeof why, NULL, 0), 0);
    assert_non_null(strstr(why, "cells 10 x 10 vs 5 x 5"));
    /* half a cell off: the same grid, with a note naming landlab's issue */
    b = geo(NX, NY, 5, 75, 10, none);
    assert_int_equal(rp_compare_same_grid(&a, &b, why, sizeof why, note, sizeof note), 1);
    assert_non_null(strstr(note, "offset by 0.5, 0.5 cells"));
    b = geo(NX, NY, 20, 70, 10, none);
    assert_int_equal(rp_compare_same_grid(&a, &b, why, sizeof why, note, sizeof note), 0);
    assert_non_null(strstr(why, "lies 2, 0 cells from the reference"));
    /* CRS: the same one in WKT1 and WKT2; a datum's code is not the CRS's */
    a = geo(NX, NY, 0, 70, 10, wkt1);
    b = geo(NX, NY, 0, 70, 10, wkt2);
    assert_int_equal(rp_compare_same_grid(&a, &b, why, sizeof why, note, sizeof note), 1);
    b = geo(NX, NY, 0, 70, 10, wkt3);
    assert_int_equal(rp_compare_same_grid(&a, &b, why, sizeof why, note, sizeof note), 1);
    b = geo(NX, NY, 0, 70, 10, utm);
    assert_int_equal(rp_compare_same_grid(&a, &b, why, sizeof why, note, sizeof note), 0);
    assert_non_null(strstr(why, "CRS <NAD83, EPSG:4269> vs <WGS 84 / UTM zone 11N, EPSG:32611>"));
    b = geo(NX, NY, 0, 70, 10, none);
    assert_int_equal(rp_compare_same_grid(&a, &b, why, sizeof why, note, sizeof note), 1);
    assert_non_null(strstr(note, "the candidate has no CRS"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_shifted_square),
        cmocka_unit_test(test_split_merge_missed),
        cmocka_unit_test(test_threshold_and_edges),
        cmocka_unit_test(test_identical),
        cmocka_unit_test(test_field),
        cmocka_unit_test(test_same_grid),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
