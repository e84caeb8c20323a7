/* compare.h - how far a candidate lake map is from a reference one, on one
 * grid: pure numerics (no I/O; compare_io.h reads the rasters).
 *
 * A cell is a lake cell when its depth is greater than threshold_m (depth
 * inputs; the rule of fill.h, everywhere) or its value is positive (masks
 * and label rasters).  Over the
 * cells valid in both inputs:
 *   IoU = TP / (TP + FP + FN), precision = TP / (TP + FP),
 *   recall = TP / (TP + FN), F1 = 2 TP / (2 TP + FP + FN),
 * with IoU and F1 undefined (NaN) when neither input has a lake cell
 * (an empty union says nothing about finding lakes: never 1), and
 * precision, recall NaN when undefined (no lake cell on the side they
 * divide by).
 *
 * Per lake: lakes are the connected components (4 or 8) of lake cells of
 * each side.  A reference lake A and a candidate lake B are a matched pair
 * when IoU(A, B) >= 0.5 (a lake can be in at most one such pair, since
 * each then holds more than half of the other).  Among the unmatched:
 *   - a reference lake is SPLIT when two or more candidate lakes each have
 *     more than half of their cells inside it (those are its parts);
 *   - a candidate lake MERGES when two or more reference lakes each have
 *     more than half of their cells inside it;
 *   - a reference lake is MISSED when no candidate lake cell touches it,
 *     a candidate lake SPURIOUS when no reference lake cell touches it;
 *   - the rest overlap only partly ("partial").
 * Depth errors are cand - ref over the union of lake cells (depth inputs
 * only, negative depths taken as 0); volumes sum depth * dx * dy over each
 * side's own lake cells.
 */
#ifndef REPOSE_COMPARE_H
#define REPOSE_COMPARE_H

#include <stddef.h>
#include <stdint.h>

#include "repose/core/grid.h"
#include "repose/core/status.h"
#include "repose/solve/fill.h" /* RP_LAKE_THRESHOLD_DEFAULT_M */

/* Exit status of `repose compare --fail-below-iou X` when IoU < X: apart
 * from every rp_status value, so that a script can tell "worse than asked"
 * from "could not measure". */
#define RP_COMPARE_EXIT_BELOW 9

/* Default lake threshold: the job's output.lake_threshold_m default. */
#define RP_COMPARE_DEFAULT_THRESHOLD_M RP_LAKE_THRESHOLD_DEFAULT_M

typedef struct {
    double threshold_m;   /* lake cell: depth > threshold_m */
    int connectivity;     /* 4 or 8, for the per-lake matching */
    int ref_is_depth;     /* 1: values are depths; 0: a mask or labels (> 0 = lake) */
    int cand_is_depth;
} rp_compare_opts;

/* One unmatched lake, for the missed and spurious lists. */
typedef struct {
    int32_t label;        /* in its side's labelling (grid-order numbering) */
    size_t cells;
    double area_m2;
    size_t first;         /* grid index of its first cell in grid order */
} rp_compare_lake;

typedef struct {
    size_t cells_compared;     /* valid in both */
    size_t cells_excluded;     /* nodata in either (or outside the overlap) */
    size_t tp, fp, fn, tn;
    double iou, precision, recall, f1;
    double area_ref_m2, area_cand_m2;

    int lakes_ref, lakes_cand;
    int matched;               /* pairs with IoU >= 0.5 */
    double matched_iou_mean;   /* NaN when none */
    int split;                 /* reference lakes split ... */
    int split_parts;           /* ... into this many candidate lakes */
    int merged;                /* candidate lakes merging ... */
    int merged_parts;          /* ... this many reference lakes */
    int partial_ref, partial_cand;
    int missed, spurious;
    double missed_area_m2, spurious_area_m2;
    rp_compare_lake *missed_list;   /* missed lakes, largest first */
    rp_compare_lake *spurious_list; /* spurious lakes, largest first */

    int has_depth;             /* both inputs were depths */
    size_t union_cells;
    double depth_mean_error_m, depth_rmse_m, depth_max_abs_error_m;
    double volume_ref_m3, volume_cand_m3, volume_error_m3;
    double volume_rel_error;   /* error / ref volume; NaN when that is 0 */
} rp_compare_result;

/* Compare ref and cand (nx*ny values each, grid order) over the cells
 * where valid[k] != 0 (valid may be NULL: every cell).  Fills *r; free its
 * lists with rp_compare_free. */
rp_status rp_compare_lakes(const rp_grid *g, const double *ref, const double *cand,
                           const uint8_t *valid, const rp_compare_opts *o,
                           rp_compare_result *r, rp_error *err);
void rp_compare_free(rp_compare_result *r);

/* Error of a continuous field (drainage area, discharge): cand - ref over
 * the cells where valid[k] != 0 and both values are finite. */
typedef struct {
    size_t cells;
    double mean_error, rmse, max_abs_error;
    double mean_ref;          /* to scale the errors by */
    double rel_rmse;          /* rmse / mean |ref|; NaN when that is 0 */
} rp_field_error;

void rp_compare_field(size_t n, const double *ref, const double *cand,
                      const uint8_t *valid, rp_field_error *out);

#endif
