/* cmd_compare.c - the `compare` verb: how far a candidate lake map is from
 * a reference, printed as text, JSON or CSV.
 *
 * The recipe: check every option and settle what each input holds (its
 * kind, from --reference-kind/--candidate-kind or its name) before any
 * raster is opened; read both (compare_io.c: landlab netCDF and ESRI
 * ASCII, repose output folders, surfaces minus --dem); check that the
 * grids coincide or, with --align, resample the candidate; measure
 * (compare.c); print.  The exit status is 0 whatever the score, since this
 * is a measurement; --fail-below-iou X makes it RP_COMPARE_EXIT_BELOW (9)
 * when the IoU is below X, for scripts.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "repose/cli/cmd.h"
#include "cmd_args.h"
#include "repose/solve/compare.h"
#include "repose/io/compare_io.h"
#include "repose/io/raster.h"
#include "repose/core/status.h"

#define PFX "repose compare: "

typedef enum { OUT_TEXT = 0, OUT_JSON, OUT_CSV } out_format;

typedef struct {
    const char *ref, *cand, *dem;
    double threshold_m;
    int align, by_pixel;
    out_format format;
    double fail_below;  /* NaN: not asked */
    int connectivity;
    rp_compare_kind ref_kind, cand_kind;
    size_t max_cells;
    int list;
} cmp_opts;

static void usage(FILE *f)
{
    fprintf(f,
            "usage: repose compare REFERENCE CANDIDATE [options]\n"
            "  lake extents, per-lake matching and depth errors of CANDIDATE against\n"
            "  REFERENCE. Each is a raster of lake depth, a lake mask or labels, a filled\n"
            "  surface (with --dem), a landlab netCDF file (depression__depth, and\n"
            "  drainage_area / surface_water__discharge when both have them) or a repose\n"
            "  output folder.\n"
            "options:\n"
            "  --threshold-m T          a lake cell is deeper than T metres (default %g)\n"
            "  --dem DEM                subtract DEM from filled-surface inputs\n"
            "  --align                  resample the candidate onto the reference grid\n"
            "                           (nearest neighbour) over their overlap (none: exit 5)\n"
            "  --by-pixel               pair cells by row and column: rasters of one shape,\n"
            "                           one or both without georeferencing\n"
            "  --format text|json|csv   output (default text)\n"
            "  --connectivity 4|8       lakes are 4- (default) or 8-connected components\n"
            "  --reference-kind K, --candidate-kind K\n"
            "                           depth, mask, surface, flood-status or lake-id\n"
            "                           (default: guessed from the name)\n"
            "  --fail-below-iou X       exit %d when the IoU is below X (for scripts)\n"
            "  --list N                 missed and spurious lakes listed (default 10)\n"
            "  --max-cells N            largest raster accepted (default %zu)\n"
            "IoU is undefined (n/a, JSON null) when neither has a lake cell.\n"
            "exit status: 0 measured (whatever the score), 2 usage error, 5 input error\n"
            "(unreadable, grids that differ without --align, rasters that do not overlap),\n"
            "%d IoU below --fail-below-iou (or undefined)\n",
            RP_COMPARE_DEFAULT_THRESHOLD_M, RP_COMPARE_EXIT_BELOW, RP_DEFAULT_MAX_CELLS,
            RP_COMPARE_EXIT_BELOW);
}


static int parse_kind(const char *v, void *dest)
{
    rp_compare_kind k = rp_compare_kind_parse(v);
    if (k == RP_KIND_AUTO)
        return -1;
    *(rp_compare_kind *)dest = k;
    return 0;
}

/* 0 ok, -1 help printed, else RP_ERR_USAGE after printing why. */
static int parse_args(int argc, char **argv, cmp_opts *o)
{
    memset(o, 0, sizeof *o);
    o->threshold_m = RP_COMPARE_DEFAULT_THRESHOLD_M;
    o->fail_below = NAN;
    o->connectivity = 4;
    o->max_cells = RP_DEFAULT_MAX_CELLS;
    o->list = 10;
    static const char *const formats[] = {"text", "json", "csv", NULL}; /* out_format order */
    static const char *const conns[] = {"4", "8", NULL};
    int conn = 0, format = 0;
    const char *kinds = "depth, mask, surface, flood-status or lake-id";
    const rp_opt opts[] = {
        {.name = "threshold-m", .kind = RP_OPT_DOUBLE, .dest = &o->threshold_m, .min = 0,
         .max = 1e300, .what = "metres >= 0"},
        {.name = "format", .kind = RP_OPT_CHOICE, .dest = &format, .choices = formats},
        {.name = "dem", .kind = RP_OPT_STRING, .dest = &o->dem},
        {.name = "align", .kind = RP_OPT_FLAG, .dest = &o->align},
        {.name = "by-pixel", .kind = RP_OPT_FLAG, .dest = &o->by_pixel},
        {.name = "fail-below-iou", .kind = RP_OPT_DOUBLE, .dest = &o->fail_below, .min = 0,
         .max = 1, .what = "a number in [0, 1]"},
        {.name = "connectivity", .kind = RP_OPT_CHOICE, .dest = &conn, .choices = conns,
         .what = "4 or 8"},
        {.name = "reference-kind", .kind = RP_OPT_CUSTOM, .dest = &o->ref_kind,
         .parse = parse_kind, .what = kinds},
        {.name = "candidate-kind", .kind = RP_OPT_CUSTOM, .dest = &o->cand_kind,
         .parse = parse_kind, .what = kinds},
        {.name = "max-cells", .kind = RP_OPT_COUNT, .dest = &o->max_cells, .min = 1, .max = 1e18,
         .what = "a number of cells >= 1"},
        {.name = "list", .kind = RP_OPT_INT, .dest = &o->list, .min = 0, .max = 1e6,
         .what = "a count >= 0"},
    };
    const char *pos[2];
    int npos = 0;
    int rc = rp_args_parse("compare", argc, argv, opts, sizeof opts / sizeof *opts, pos, 2, 2,
                           &npos, "REFERENCE CANDIDATE", usage);
    if (rc != 0)
        return rc;
    o->connectivity = conn ? 8 : 4;
    o->format = (out_format)format;
    if (o->align && o->by_pixel) {
        fprintf(stderr, PFX "--align and --by-pixel exclude each other: --align places cells by "
                "their coordinates, --by-pixel by their row and column\n");
        usage(stderr);
        return RP_ERR_USAGE;
    }
    o->ref = pos[0];
    o->cand = pos[1];
    if (o->ref_kind == RP_KIND_AUTO)
        o->ref_kind = rp_compare_guess_kind(o->ref, o->dem != NULL);
    if (o->cand_kind == RP_KIND_AUTO)
        o->cand_kind = rp_compare_guess_kind(o->cand, o->dem != NULL);
    if (!o->dem && (o->ref_kind == RP_KIND_SURFACE || o->cand_kind == RP_KIND_SURFACE)) {
        fprintf(stderr, PFX "<%s> is a filled surface: give the DEM to subtract with --dem "
                "(or say what it holds with --%s-kind)\n",
                o->ref_kind == RP_KIND_SURFACE ? o->ref : o->cand,
                o->ref_kind == RP_KIND_SURFACE ? "reference" : "candidate");
        return RP_ERR_USAGE;
    }
    return 0;
}

/* NaN as "n/a" in text. */
static void num(FILE *f, const char *fmt, double v)
{
    if (isfinite(v))
        fprintf(f, fmt, v);
    else
        fputs("n/a", f);
}

static void csv_num(FILE *f, double v)
{
    if (isfinite(v))
        fprintf(f, ",%.10g", v);
    else
        fputs(",", f);
}

static void print_lakes(const rp_compare_lake *l, int n, int max, const rp_georef *g,
                        const char *what)
{
    for (int q = 0; q < n && q < max; q++) {
        int i = (int)(l[q].first % (size_t)g->g.nx), j = (int)(l[q].first / (size_t)g->g.nx);
        printf("  %s: %zu cells, %.6g m^2, first cell (i %d, j %d) at x %.10g, y %.10g\n", what,
               l[q].cells, l[q].area_m2, i, j, rp_georef_x(g, i), rp_georef_y(g, j));
    }
    if (n > max && max > 0)
        printf("  ... and %d more (--list N)\n", n - max);
}

static void print_field(const char *name, const rp_field_error *f)
{
    printf("%s over %zu cells: mean error %.6g, RMSE %.6g, max |error| %.6g "
           "(mean reference %.6g, relative RMSE ", name, f->cells, f->mean_error, f->rmse,
           f->max_abs_error, f->mean_ref);
    num(stdout, "%.4g", f->rel_rmse);
    printf(")\n");
}

static void print_text(const cmp_opts *o, const rp_compare_report *r,
                       const rp_compare_input *ref, const rp_compare_input *cand)
{
    const rp_compare_result *L = &r->lakes;
    printf("reference  %s: %s%s%s\n", ref->path, rp_compare_kind_name(ref->kind),
           ref->note[0] ? "; " : "", ref->note);
    printf("candidate  %s: %s%s%s\n", cand->path, rp_compare_kind_name(cand->kind),
           cand->note[0] ? "; " : "", cand->note);
    printf("grid: %d x %d cells of %.6g x %.6g m; %zu compared, %zu left out (nodata or outside)\n",
           r->nx, r->ny, r->dx_m, r->dy_m, L->cells_compared, L->cells_excluded);
    if (r->grid_note[0])
        printf("note: %s\n", r->grid_note);
    printf("lake cells (depth > %g m, or mask > 0): reference %zu, candidate %zu, both %zu\n",
           o->threshold_m, L->tp + L->fn, L->tp + L->fp, L->tp);
    printf("IoU ");
    num(stdout, "%.6f", L->iou);
    if (!isfinite(L->iou))
        printf(" (undefined: neither has a lake cell)");
    printf("  precision ");
    num(stdout, "%.6f", L->precision);
    printf("  recall ");
    num(stdout, "%.6f", L->recall);
    printf("  F1 ");
    num(stdout, "%.6f", L->f1);
    printf("\n");
    printf("lakes (%d-connected): reference %d, candidate %d; matched %d (IoU >= 0.5, mean ",
           o->connectivity, L->lakes_ref, L->lakes_cand, L->matched);
    num(stdout, "%.4f", L->matched_iou_mean);
    printf("); split %d (into %d), merged %d (of %d); partly overlapping %d / %d\n", L->split,
           L->split_parts, L->merged, L->merged_parts, L->partial_ref, L->partial_cand);
    printf("missed %d lakes (%.6g m^2), spurious %d lakes (%.6g m^2)\n", L->missed,
           L->missed_area_m2, L->spurious, L->spurious_area_m2);
    print_lakes(L->missed_list, L->missed, o->list, &ref->ref, "missed");
    print_lakes(L->spurious_list, L->spurious, o->list, &ref->ref, "spurious");
    if (L->has_depth) {
        printf("depth error over the %zu union cells: mean %.6g m, RMSE %.6g m, max %.6g m\n",
               L->union_cells, L->depth_mean_error_m, L->depth_rmse_m, L->depth_max_abs_error_m);
        printf("volume: reference %.8g m^3, candidate %.8g m^3, error %.6g m^3 (", L->volume_ref_m3,
               L->volume_cand_m3, L->volume_error_m3);
        num(stdout, "%.4g%%", 100.0 * L->volume_rel_error);
        printf(")\n");
    } else {
        printf("depth: not compared (an input is a mask)\n");
    }
    if (r->has_area)
        print_field("drainage area (m^2)", &r->area);
    if (r->has_discharge)
        print_field("discharge (m^3/s)", &r->discharge);
}

static void print_csv(const rp_compare_report *r, const rp_compare_input *ref,
                      const rp_compare_input *cand)
{
    const rp_compare_result *L = &r->lakes;
    printf("reference,candidate,threshold_m,cells_compared,iou,precision,recall,f1,"
           "lakes_reference,lakes_candidate,matched,split,merged,missed,missed_area_m2,"
           "spurious,spurious_area_m2,depth_mean_error_m,depth_rmse_m,depth_max_abs_error_m,"
           "volume_reference_m3,volume_candidate_m3,volume_error_m3\n");
    /* Paths are quoted, with quotes doubled (RFC 4180). */
    const char *p[2] = {ref->path, cand->path};
    for (int q = 0; q < 2; q++) {
        if (q)
            putchar(',');
        putchar('"');
        for (const char *c = p[q]; *c; c++) {
            if (*c == '"')
                putchar('"');
            putchar(*c);
        }
        putchar('"');
    }
    csv_num(stdout, r->opts.threshold_m);
    printf(",%zu", L->cells_compared);
    csv_num(stdout, L->iou);
    csv_num(stdout, L->precision);
    csv_num(stdout, L->recall);
    csv_num(stdout, L->f1);
    printf(",%d,%d,%d,%d,%d,%d", L->lakes_ref, L->lakes_cand, L->matched, L->split, L->merged,
           L->missed);
    csv_num(stdout, L->missed_area_m2);
    printf(",%d", L->spurious);
    csv_num(stdout, L->spurious_area_m2);
    csv_num(stdout, L->depth_mean_error_m);
    csv_num(stdout, L->depth_rmse_m);
    csv_num(stdout, L->depth_max_abs_error_m);
    csv_num(stdout, L->volume_ref_m3);
    csv_num(stdout, L->volume_cand_m3);
    csv_num(stdout, L->volume_error_m3);
    putchar('\n');
}

int rp_cmd_compare(int argc, char **argv)
{
    cmp_opts o;
    int rc = parse_args(argc, argv, &o);
    if (rc == -1)
        return RP_OK;
    if (rc != 0)
        return rc;
    rp_error err = {0};
    rp_compare_input ref, cand;
    memset(&ref, 0, sizeof ref);
    memset(&cand, 0, sizeof cand);
    rp_compare_report rep;
    memset(&rep, 0, sizeof rep);
    rp_status st;
    int mode = o.by_pixel ? RP_COMPARE_BY_PIXEL : o.align ? RP_COMPARE_ALIGN : RP_COMPARE_SAME;
    if ((st = rp_compare_input_read(o.ref, o.ref_kind, o.dem, mode, o.max_cells, &ref, &err)))
        goto done;
    if ((st = rp_compare_input_read(o.cand, o.cand_kind, o.dem, mode, o.max_cells, &cand,
                                    &err)))
        goto done;
    rp_compare_opts co = {o.threshold_m, o.connectivity, 1, 1};
    if ((st = rp_compare_inputs(&ref, &cand, mode, &co, &rep, &err)))
        goto done;
    if (o.format == OUT_JSON) {
        char *js = rp_compare_report_json(&rep, &ref, &cand, o.list);
        if (!js) {
            st = rp_fail(&err, RP_ERR_INTERNAL, "out of memory writing JSON");
            goto done;
        }
        printf("%s\n", js);
        free(js);
    } else if (o.format == OUT_CSV) {
        print_csv(&rep, &ref, &cand);
    } else {
        print_text(&o, &rep, &ref, &cand);
    }
    if ((o.align || o.by_pixel) && o.format != OUT_TEXT)
        fprintf(stderr, PFX "%s\n", rep.grid_note);
    if (fflush(stdout) != 0) {
        st = rp_fail(&err, RP_ERR_OUTPUT, "cannot write the report to standard output: %s",
                     strerror(errno));
        goto done;
    }
    /* an undefined IoU (no lake on either side) passes no threshold */
    if (isfinite(o.fail_below) && !(rep.lakes.iou >= o.fail_below)) {
        if (isnan(rep.lakes.iou))
            fprintf(stderr, PFX "IoU is undefined (neither has a lake cell): --fail-below-iou "
                    "%g fails\n", o.fail_below);
        else
            fprintf(stderr, PFX "IoU %.6f is below --fail-below-iou %g\n", rep.lakes.iou,
                    o.fail_below);
        rp_compare_report_free(&rep);
        rp_compare_input_free(&ref);
        rp_compare_input_free(&cand);
        return RP_COMPARE_EXIT_BELOW;
    }
done:
    if (st != RP_OK)
        fprintf(stderr, PFX "%s\n", err.msg);
    rp_compare_report_free(&rep);
    rp_compare_input_free(&ref);
    rp_compare_input_free(&cand);
    return (int)st;
}
