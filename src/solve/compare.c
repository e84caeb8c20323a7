/* compare.c - lake-extent, per-lake and depth metrics of a candidate
 * against a reference on one grid (compare.h states the definitions).
 *
 * The per-lake part labels both sides, then counts the overlap of every
 * (reference lake, candidate lake) pair that shares a cell: one pass
 * packs each shared cell's label pair into a 64-bit key, a sort groups
 * the keys, and each run of equal keys is one pair with its overlap.
 * Everything else follows from the pairs and the two lakes' sizes.
 */
#include "repose/solve/compare.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "repose/solve/fill.h"

typedef struct {
    int32_t a, b;    /* reference and candidate label */
    size_t overlap;  /* cells */
} pair;

static int cmp_u64(const void *x, const void *y)
{
    uint64_t a = *(const uint64_t *)x, b = *(const uint64_t *)y;
    return (a > b) - (a < b);
}

/* Largest first; among equals, lower label first (deterministic). */
static int cmp_lake(const void *x, const void *y)
{
    const rp_compare_lake *a = x, *b = y;
    if (a->cells != b->cells)
        return a->cells < b->cells ? 1 : -1;
    return (a->label > b->label) - (a->label < b->label);
}

static int is_lake(double v, int is_depth, double t)
{
    return is_depth ? v > t : v > 0.0;
}

static double depth_of(double v)
{
    return isfinite(v) && v > 0.0 ? v : 0.0;
}

void rp_compare_free(rp_compare_result *r)
{
    free(r->missed_list);
    free(r->spurious_list);
    r->missed_list = r->spurious_list = NULL;
}

/* Cell counts and depth errors; ma, mb get each side's lake mask.
 * Returns the number of cells that are lake on both sides. */
static size_t count_cells(size_t n, double cell, const double *ref, const double *cand,
                          const uint8_t *valid, const rp_compare_opts *o, uint8_t *ma,
                          uint8_t *mb, rp_compare_result *r)
{
    r->has_depth = o->ref_is_depth && o->cand_is_depth;
    double sum_e = 0.0, sum_e2 = 0.0, max_e = 0.0;
    for (size_t k = 0; k < n; k++) {
        int ok = (!valid || valid[k]) && !isnan(ref[k]) && !isnan(cand[k]);
        ma[k] = mb[k] = 0;
        if (!ok) {
            r->cells_excluded++;
            continue;
        }
        r->cells_compared++;
        ma[k] = (uint8_t)is_lake(ref[k], o->ref_is_depth, o->threshold_m);
        mb[k] = (uint8_t)is_lake(cand[k], o->cand_is_depth, o->threshold_m);
        if (ma[k] && mb[k]) r->tp++;
        else if (ma[k]) r->fn++;
        else if (mb[k]) r->fp++;
        else r->tn++;
        if (!r->has_depth)
            continue;
        if (ma[k])
            r->volume_ref_m3 += depth_of(ref[k]) * cell;
        if (mb[k])
            r->volume_cand_m3 += depth_of(cand[k]) * cell;
        if (ma[k] || mb[k]) {
            double e = depth_of(cand[k]) - depth_of(ref[k]);
            sum_e += e;
            sum_e2 += e * e;
            max_e = fmax(max_e, fabs(e));
        }
    }
    size_t uni = r->tp + r->fp + r->fn;
    r->union_cells = uni;
    /* an empty union leaves IoU undefined (NaN), never 1: two maps without
     * a lake say nothing about how well lakes are found */
    r->iou = uni ? (double)r->tp / (double)uni : NAN;
    r->precision = (r->tp + r->fp) ? (double)r->tp / (double)(r->tp + r->fp) : NAN;
    r->recall = (r->tp + r->fn) ? (double)r->tp / (double)(r->tp + r->fn) : NAN;
    r->f1 = uni ? 2.0 * (double)r->tp / (double)(2 * r->tp + r->fp + r->fn) : NAN;
    r->area_ref_m2 = (double)(r->tp + r->fn) * cell;
    r->area_cand_m2 = (double)(r->tp + r->fp) * cell;
    if (r->has_depth) {
        r->depth_mean_error_m = uni ? sum_e / (double)uni : 0.0;
        r->depth_rmse_m = uni ? sqrt(sum_e2 / (double)uni) : 0.0;
        r->depth_max_abs_error_m = max_e;
        r->volume_error_m3 = r->volume_cand_m3 - r->volume_ref_m3;
        r->volume_rel_error = r->volume_ref_m3 > 0.0 ? r->volume_error_m3 / r->volume_ref_m3 : NAN;
    } else {
        r->depth_mean_error_m = r->depth_rmse_m = r->depth_max_abs_error_m = NAN;
        r->volume_ref_m3 = r->volume_cand_m3 = r->volume_error_m3 = r->volume_rel_error = NAN;
    }
    return r->tp;
}

/* The labelled lakes of both sides, their sizes and first cells, and the
 * (reference, candidate) pairs that share cells with their overlaps. */
typedef struct {
    int na, nb;
    int32_t *la, *lb;
    size_t *sa, *sb, *firsta, *firstb;
    pair *pairs;
    size_t np;
} lake_pairs;

static void lake_pairs_free(lake_pairs *P)
{
    void *v[] = {P->la, P->lb, P->sa, P->sb, P->firsta, P->firstb, P->pairs};
    for (size_t k = 0; k < sizeof v / sizeof *v; k++)
        free(v[k]);
}

static rp_status find_pairs(const rp_grid *g, const uint8_t *ma, const uint8_t *mb, int conn,
                            size_t nshared, lake_pairs *P, rp_error *err)
{
    size_t n = rp_ncells(g);
    memset(P, 0, sizeof *P);
    P->la = malloc(n * sizeof *P->la);
    P->lb = malloc(n * sizeof *P->lb);
    if (!P->la || !P->lb)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory comparing %d x %d grids", g->nx, g->ny);
    rp_status st;
    if ((st = rp_label_mask(g, ma, conn, P->la, &P->na, err)) ||
        (st = rp_label_mask(g, mb, conn, P->lb, &P->nb, err)))
        return st;
    P->sa = calloc((size_t)P->na + 1, sizeof *P->sa);
    P->sb = calloc((size_t)P->nb + 1, sizeof *P->sb);
    P->firsta = calloc((size_t)P->na + 1, sizeof *P->firsta);
    P->firstb = calloc((size_t)P->nb + 1, sizeof *P->firstb);
    uint64_t *keys = malloc((nshared ? nshared : 1) * sizeof *keys);
    P->pairs = malloc((nshared ? nshared : 1) * sizeof *P->pairs);
    if (!P->sa || !P->sb || !P->firsta || !P->firstb || !keys || !P->pairs) {
        free(keys);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory matching lakes");
    }
    size_t nk = 0;
    for (size_t k = 0; k < n; k++) {
        int32_t a = P->la[k], b = P->lb[k];
        if (a && P->sa[a]++ == 0)
            P->firsta[a] = k;
        if (b && P->sb[b]++ == 0)
            P->firstb[b] = k;
        if (a && b)
            keys[nk++] = ((uint64_t)(uint32_t)a << 32) | (uint32_t)b;
    }
    qsort(keys, nk, sizeof *keys, cmp_u64);
    for (size_t s = 0; s < nk;) {
        size_t e = s;
        while (e < nk && keys[e] == keys[s])
            e++;
        P->pairs[P->np++] = (pair){(int32_t)(keys[s] >> 32), (int32_t)(keys[s] & 0xffffffffu),
                                   e - s};
        s = e;
    }
    free(keys);
    return RP_OK;
}

/* Matched pairs (IoU >= 0.5), then splits and merges among the rest;
 * role: 0 untouched, 1 touched, 2 matched, 3 split/merged (whole), 4 part
 * of a split or merge. */
static void classify(const lake_pairs *P, uint8_t *role_a, uint8_t *role_b, int *matched_a,
                     int *matched_b, int *cnt_a, int *cnt_b, rp_compare_result *r)
{
    double iou_sum = 0.0;
    for (size_t p = 0; p < P->np; p++) {
        const pair *Q = &P->pairs[p];
        role_a[Q->a] = role_a[Q->a] ? role_a[Q->a] : 1;
        role_b[Q->b] = role_b[Q->b] ? role_b[Q->b] : 1;
        double iou = (double)Q->overlap / (double)(P->sa[Q->a] + P->sb[Q->b] - Q->overlap);
        if (iou >= 0.5) {
            matched_a[Q->a] = Q->b;
            matched_b[Q->b] = Q->a;
            role_a[Q->a] = role_b[Q->b] = 2;
            r->matched++;
            iou_sum += iou;
        }
    }
    r->matched_iou_mean = r->matched ? iou_sum / r->matched : NAN;
    /* cnt_a[a]: candidate lakes mostly inside a; cnt_b[b]: reference lakes
     * mostly inside b. */
    for (size_t p = 0; p < P->np; p++) {
        const pair *Q = &P->pairs[p];
        if (!matched_a[Q->a] && 2 * Q->overlap > P->sb[Q->b])
            cnt_a[Q->a]++;
        if (!matched_b[Q->b] && 2 * Q->overlap > P->sa[Q->a])
            cnt_b[Q->b]++;
    }
    for (int a = 1; a <= P->na; a++)
        if (cnt_a[a] >= 2) {
            r->split++;
            role_a[a] = 3;
        }
    for (int b = 1; b <= P->nb; b++)
        if (cnt_b[b] >= 2) {
            r->merged++;
            role_b[b] = 3;
        }
    for (size_t p = 0; p < P->np; p++) {
        const pair *Q = &P->pairs[p];
        if (role_a[Q->a] == 3 && 2 * Q->overlap > P->sb[Q->b] && role_b[Q->b] < 2) {
            role_b[Q->b] = 4;
            r->split_parts++;
        }
        if (role_b[Q->b] == 3 && 2 * Q->overlap > P->sa[Q->a] && role_a[Q->a] < 2) {
            role_a[Q->a] = 4;
            r->merged_parts++;
        }
    }
}

/* The lakes of one side that no lake of the other touches, largest first. */
static rp_compare_lake *untouched(int n, const uint8_t *role, const size_t *size,
                                  const size_t *first, double cell, int *count, double *area)
{
    *count = 0;
    *area = 0.0;
    for (int a = 1; a <= n; a++)
        if (role[a] == 0) {
            (*count)++;
            *area += (double)size[a] * cell;
        }
    rp_compare_lake *list = malloc((size_t)(*count ? *count : 1) * sizeof *list);
    int m = 0;
    for (int a = 1; list && a <= n; a++)
        if (role[a] == 0)
            list[m++] = (rp_compare_lake){a, size[a], (double)size[a] * cell, first[a]};
    if (list)
        qsort(list, (size_t)m, sizeof *list, cmp_lake);
    return list;
}

rp_status rp_compare_lakes(const rp_grid *g, const double *ref, const double *cand,
                           const uint8_t *valid, const rp_compare_opts *o,
                           rp_compare_result *r, rp_error *err)
{
    memset(r, 0, sizeof *r);
    const size_t n = rp_ncells(g);
    const double cell = g->dx * g->dy;
    uint8_t *ma = malloc(n), *mb = malloc(n);
    lake_pairs P;
    memset(&P, 0, sizeof P);
    if (!ma || !mb) {
        free(ma);
        free(mb);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory comparing %d x %d grids", g->nx, g->ny);
    }
    size_t nshared = count_cells(n, cell, ref, cand, valid, o, ma, mb, r);
    rp_status st = find_pairs(g, ma, mb, o->connectivity, nshared, &P, err);
    free(ma);
    free(mb);
    r->lakes_ref = P.na;
    r->lakes_cand = P.nb;
    int *ia = NULL, *ib = NULL, *ca = NULL, *cb = NULL;
    uint8_t *role_a = NULL, *role_b = NULL;
    if (st == RP_OK) {
        ia = calloc((size_t)P.na + 1, sizeof *ia);
        ib = calloc((size_t)P.nb + 1, sizeof *ib);
        ca = calloc((size_t)P.na + 1, sizeof *ca);
        cb = calloc((size_t)P.nb + 1, sizeof *cb);
        role_a = calloc((size_t)P.na + 1, 1);
        role_b = calloc((size_t)P.nb + 1, 1);
        if (!ia || !ib || !ca || !cb || !role_a || !role_b)
            st = rp_fail(err, RP_ERR_INTERNAL, "out of memory matching lakes");
    }
    if (st == RP_OK) {
        classify(&P, role_a, role_b, ia, ib, ca, cb, r);
        for (int a = 1; a <= P.na; a++)
            r->partial_ref += role_a[a] == 1;
        for (int b = 1; b <= P.nb; b++)
            r->partial_cand += role_b[b] == 1;
        r->missed_list = untouched(P.na, role_a, P.sa, P.firsta, cell, &r->missed,
                                   &r->missed_area_m2);
        r->spurious_list = untouched(P.nb, role_b, P.sb, P.firstb, cell, &r->spurious,
                                     &r->spurious_area_m2);
        if (!r->missed_list || !r->spurious_list)
            st = rp_fail(err, RP_ERR_INTERNAL, "out of memory listing unmatched lakes");
    }
    if (st != RP_OK)
        rp_compare_free(r);
    void *v[] = {ia, ib, ca, cb, role_a, role_b};
    for (size_t k = 0; k < sizeof v / sizeof *v; k++)
        free(v[k]);
    lake_pairs_free(&P);
    return st;
}

void rp_compare_field(size_t n, const double *ref, const double *cand,
                      const uint8_t *valid, rp_field_error *out)
{
    memset(out, 0, sizeof *out);
    double se = 0.0, se2 = 0.0, sr = 0.0, mx = 0.0;
    for (size_t k = 0; k < n; k++) {
        if ((valid && !valid[k]) || !isfinite(ref[k]) || !isfinite(cand[k]))
            continue;
        double e = cand[k] - ref[k];
        out->cells++;
        se += e;
        se2 += e * e;
        sr += fabs(ref[k]);
        if (fabs(e) > mx)
            mx = fabs(e);
    }
    if (out->cells == 0) {
        out->mean_error = out->rmse = out->max_abs_error = out->mean_ref = out->rel_rmse = NAN;
        return;
    }
    double c = (double)out->cells;
    out->mean_error = se / c;
    out->rmse = sqrt(se2 / c);
    out->max_abs_error = mx;
    out->mean_ref = sr / c;
    out->rel_rmse = out->mean_ref > 0.0 ? out->rmse / out->mean_ref : NAN;
}
