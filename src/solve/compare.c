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

rp_status rp_compare_lakes(const rp_grid *g, const double *ref, const double *cand,
                           const uint8_t *valid, const rp_compare_opts *o,
                           rp_compare_result *r, rp_error *err)
{
    memset(r, 0, sizeof *r);
    const size_t n = rp_ncells(g);
    const double cell = g->dx * g->dy;
    rp_status st = RP_OK;
    uint8_t *ma = malloc(n), *mb = malloc(n);
    int32_t *la = malloc(n * sizeof *la), *lb = malloc(n * sizeof *lb);
    uint64_t *keys = NULL;
    size_t *sa = NULL, *sb = NULL, *firsta = NULL, *firstb = NULL;
    int *matched_a = NULL, *matched_b = NULL, *cnt_a = NULL, *cnt_b = NULL;
    uint8_t *role_a = NULL, *role_b = NULL;
    pair *pairs = NULL;
    if (!ma || !mb || !la || !lb) {
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory comparing %d x %d grids", g->nx, g->ny);
        goto done;
    }

    /* Cell counts and depth errors. */
    r->has_depth = o->ref_is_depth && o->cand_is_depth;
    double sum_e = 0.0, sum_e2 = 0.0, max_e = 0.0;
    size_t nshared = 0;
    for (size_t k = 0; k < n; k++) {
        int ok = (!valid || valid[k]) && !isnan(ref[k]) && !isnan(cand[k]);
        if (!ok) {
            r->cells_excluded++;
            ma[k] = mb[k] = 0;
            continue;
        }
        r->cells_compared++;
        ma[k] = (uint8_t)is_lake(ref[k], o->ref_is_depth, o->threshold_m);
        mb[k] = (uint8_t)is_lake(cand[k], o->cand_is_depth, o->threshold_m);
        if (ma[k] && mb[k]) { r->tp++; nshared++; }
        else if (ma[k]) r->fn++;
        else if (mb[k]) r->fp++;
        else r->tn++;
        if (r->has_depth) {
            if (ma[k])
                r->volume_ref_m3 += depth_of(ref[k]) * cell;
            if (mb[k])
                r->volume_cand_m3 += depth_of(cand[k]) * cell;
            if (ma[k] || mb[k]) {
                double e = depth_of(cand[k]) - depth_of(ref[k]);
                sum_e += e;
                sum_e2 += e * e;
                if (fabs(e) > max_e)
                    max_e = fabs(e);
            }
        }
    }
    size_t uni = r->tp + r->fp + r->fn;
    r->union_cells = uni;
    r->iou = uni ? (double)r->tp / (double)uni : 1.0;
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

    /* Lakes of each side. */
    int na = 0, nb = 0;
    if ((st = rp_label_mask(g, ma, o->connectivity, la, &na, err)) != RP_OK)
        goto done;
    if ((st = rp_label_mask(g, mb, o->connectivity, lb, &nb, err)) != RP_OK)
        goto done;
    r->lakes_ref = na;
    r->lakes_cand = nb;
    sa = calloc((size_t)na + 1, sizeof *sa);
    sb = calloc((size_t)nb + 1, sizeof *sb);
    firsta = calloc((size_t)na + 1, sizeof *firsta);
    firstb = calloc((size_t)nb + 1, sizeof *firstb);
    keys = malloc((nshared ? nshared : 1) * sizeof *keys);
    if (!sa || !sb || !firsta || !firstb || !keys) {
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory matching lakes");
        goto done;
    }
    size_t nk = 0;
    for (size_t k = 0; k < n; k++) {
        if (la[k]) {
            if (sa[la[k]]++ == 0)
                firsta[la[k]] = k;
        }
        if (lb[k]) {
            if (sb[lb[k]]++ == 0)
                firstb[lb[k]] = k;
        }
        if (la[k] && lb[k])
            keys[nk++] = ((uint64_t)(uint32_t)la[k] << 32) | (uint32_t)lb[k];
    }
    qsort(keys, nk, sizeof *keys, cmp_u64);
    size_t np = 0;
    pairs = malloc((nk ? nk : 1) * sizeof *pairs);
    if (!pairs) {
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory matching lakes");
        goto done;
    }
    for (size_t s = 0; s < nk;) {
        size_t e = s;
        while (e < nk && keys[e] == keys[s])
            e++;
        pairs[np].a = (int32_t)(keys[s] >> 32);
        pairs[np].b = (int32_t)(keys[s] & 0xffffffffu);
        pairs[np].overlap = e - s;
        np++;
        s = e;
    }

    matched_a = calloc((size_t)na + 1, sizeof *matched_a);
    matched_b = calloc((size_t)nb + 1, sizeof *matched_b);
    cnt_a = calloc((size_t)na + 1, sizeof *cnt_a);
    cnt_b = calloc((size_t)nb + 1, sizeof *cnt_b);
    /* role: 0 untouched, 1 touched, 2 matched, 3 split/merged (whole),
     * 4 part of a split or merge */
    role_a = calloc((size_t)na + 1, 1);
    role_b = calloc((size_t)nb + 1, 1);
    if (!matched_a || !matched_b || !cnt_a || !cnt_b || !role_a || !role_b) {
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory matching lakes");
        goto done;
    }
    double iou_sum = 0.0;
    for (size_t p = 0; p < np; p++) {
        const pair *P = &pairs[p];
        role_a[P->a] = role_a[P->a] ? role_a[P->a] : 1;
        role_b[P->b] = role_b[P->b] ? role_b[P->b] : 1;
        double iou = (double)P->overlap / (double)(sa[P->a] + sb[P->b] - P->overlap);
        if (iou >= 0.5) {
            matched_a[P->a] = P->b;
            matched_b[P->b] = P->a;
            role_a[P->a] = role_b[P->b] = 2;
            r->matched++;
            iou_sum += iou;
        }
    }
    r->matched_iou_mean = r->matched ? iou_sum / r->matched : NAN;
    /* cnt_a[a]: candidate lakes mostly inside a; cnt_b[b]: reference lakes
     * mostly inside b. */
    for (size_t p = 0; p < np; p++) {
        const pair *P = &pairs[p];
        if (!matched_a[P->a] && 2 * P->overlap > sb[P->b])
            cnt_a[P->a]++;
        if (!matched_b[P->b] && 2 * P->overlap > sa[P->a])
            cnt_b[P->b]++;
    }
    for (int a = 1; a <= na; a++)
        if (cnt_a[a] >= 2) {
            r->split++;
            role_a[a] = 3;
        }
    for (int b = 1; b <= nb; b++)
        if (cnt_b[b] >= 2) {
            r->merged++;
            role_b[b] = 3;
        }
    for (size_t p = 0; p < np; p++) {
        const pair *P = &pairs[p];
        if (role_a[P->a] == 3 && 2 * P->overlap > sb[P->b] && role_b[P->b] < 2) {
            role_b[P->b] = 4;
            r->split_parts++;
        }
        if (role_b[P->b] == 3 && 2 * P->overlap > sa[P->a] && role_a[P->a] < 2) {
            role_a[P->a] = 4;
            r->merged_parts++;
        }
    }
    for (int a = 1; a <= na; a++) {
        if (role_a[a] == 0) {
            r->missed++;
            r->missed_area_m2 += (double)sa[a] * cell;
        } else if (role_a[a] == 1) {
            r->partial_ref++;
        }
    }
    for (int b = 1; b <= nb; b++) {
        if (role_b[b] == 0) {
            r->spurious++;
            r->spurious_area_m2 += (double)sb[b] * cell;
        } else if (role_b[b] == 1) {
            r->partial_cand++;
        }
    }
    r->missed_list = malloc((size_t)(r->missed ? r->missed : 1) * sizeof *r->missed_list);
    r->spurious_list = malloc((size_t)(r->spurious ? r->spurious : 1) * sizeof *r->spurious_list);
    if (!r->missed_list || !r->spurious_list) {
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory listing unmatched lakes");
        goto done;
    }
    int m = 0;
    for (int a = 1; a <= na; a++)
        if (role_a[a] == 0)
            r->missed_list[m++] = (rp_compare_lake){a, sa[a], (double)sa[a] * cell, firsta[a]};
    qsort(r->missed_list, (size_t)m, sizeof *r->missed_list, cmp_lake);
    m = 0;
    for (int b = 1; b <= nb; b++)
        if (role_b[b] == 0)
            r->spurious_list[m++] = (rp_compare_lake){b, sb[b], (double)sb[b] * cell, firstb[b]};
    qsort(r->spurious_list, (size_t)m, sizeof *r->spurious_list, cmp_lake);

done:
    if (st != RP_OK)
        rp_compare_free(r);
    free(ma);
    free(mb);
    free(la);
    free(lb);
    free(keys);
    free(pairs);
    free(sa);
    free(sb);
    free(firsta);
    free(firstb);
    free(matched_a);
    free(matched_b);
    free(cnt_a);
    free(cnt_b);
    free(role_a);
    free(role_b);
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
