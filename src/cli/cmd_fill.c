/* cmd_fill.c - the `fill` verb: the steady state of a DEM without a time
 * loop (fill.h), written as rasters and a summary.
 *
 * The recipe: check every option (before any raster is opened); read the
 * DEM and build the domain (open edge and nodata rules as in a job);
 * fill it (Priority-Flood for water, fast marching for sand); label the
 * lakes and measure them; write surface, depth and lakes rasters and
 * summary.json into a staging folder inside OUT_DIR, and only when all are
 * complete and closed move them into place, summary.json last (an old
 * summary.json is removed first, so a folder caught half-way never looks
 * finished).  A failure removes the staging folder and leaves what was
 * there before intact.
 *
 * Domain without outlets (--boundary closed and no nodata outlet): water
 * (or sand) under unlimited supply never comes to rest, so there is no
 * steady surface.  The verb then writes the DEM unfilled, with a warning
 * on stderr and in summary.json ("undrained_cells"), and exits 0; the same
 * holds for any region that WALL cells cut off from every outlet.
 */
#include <errno.h>
#include <dirent.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "repose/cli/cmd.h"
#include "cmd_args.h"
#include "repose/solve/fill.h"
#include "repose/io/fill_summary.h"
#include "repose/io/outdir.h"
#include "repose/core/grid.h"
#include "repose/io/raster.h"
#include "repose/core/status.h"

#define PFX "repose fill: "

typedef struct {
    const char *dem, *out_dir;
    double repose_angle_deg;
    int open_edge;
    int nodata_outlet;
    int connectivity, connectivity_given;
    int band;
    const char *format;
    size_t max_cells;
    double threshold_m;
    rp_fill_variant variant;
} fill_opts;

static void usage(FILE *f)
{
    fprintf(f,
            "usage: repose fill DEM OUT_DIR [options]\n"
            "  steady state of DEM under unlimited supply, without a time loop:\n"
            "  water (default) fills every depression to its spill level (Priority-Flood);\n"
            "  sand (--repose-angle-deg A > 0) piles to slope tan(A) wherever it rests.\n"
            "  Writes OUT_DIR/surface.tif, depth.tif (surface - DEM), lakes.tif (labels,\n"
            "  0 = none) and summary.json (last; it marks a complete output).\n"
            "options:\n"
            "  --repose-angle-deg A     0 (water, default) or 0 < A < 90 (sand)\n"
            "  --boundary open|closed   DEM edge cells are outlets (open, default) or not\n"
            "  --nodata outlet|wall     nodata cells drain (outlet, default) or are walls\n"
            "  --connectivity 4|8       water leaves a cell through its 4 faces (default)\n"
            "                           or also its 4 corners; also the lakes' connectivity\n"
            "  --threshold-m T          a lake cell is deeper than T metres (default 0)\n"
            "  --band N                 DEM band (default 1)\n"
            "  --format DRIVER          GDAL driver of the rasters (default GTiff; AAIGrid\n"
            "                           writes ESRI ASCII .asc that landlab reads)\n"
            "  --max-cells N            largest DEM accepted (default %zu)\n"
            "  --variant original|improved|zhou\n"
            "                           Priority-Flood variant (default zhou; all give the\n"
            "                           same surface; for benchmarks)\n"
            "exit status: 0 ok, 2 usage error, 5 input error, 6 output error\n",
            RP_DEFAULT_MAX_CELLS);
}

/* ---- options -------------------------------------------------------- */


/* Parse argv into o; 0 on success, RP_ERR_USAGE after printing why, or
 * -1 after printing help (exit 0). */
static int parse_args(int argc, char **argv, fill_opts *o)
{
    memset(o, 0, sizeof *o);
    o->open_edge = 1;
    o->nodata_outlet = 1;
    o->connectivity = 4;
    o->band = 1;
    o->format = "GTiff";
    o->max_cells = RP_DEFAULT_MAX_CELLS;
    o->variant = RP_FILL_ZHOU;
    static const char *const boundaries[] = {"closed", "open", NULL};   /* index = open_edge */
    static const char *const nodatas[] = {"wall", "outlet", NULL};      /* index = outlet */
    static const char *const variants[] = {"original", "improved", "zhou", NULL};
    static const char *const conns[] = {"4", "8", NULL};
    int conn = 0, variant = 2;
    const rp_opt opts[] = {
        {.name = "repose-angle-deg", .kind = RP_OPT_DOUBLE, .dest = &o->repose_angle_deg,
         .min = 0, .max = 90 - 1e-9, .what = "degrees in [0, 90) (0 = water)"},
        {.name = "boundary", .kind = RP_OPT_CHOICE, .dest = &o->open_edge, .choices = boundaries,
         .what = "open or closed"},
        {.name = "nodata", .kind = RP_OPT_CHOICE, .dest = &o->nodata_outlet, .choices = nodatas,
         .what = "outlet or wall"},
        {.name = "connectivity", .kind = RP_OPT_CHOICE, .dest = &conn, .choices = conns,
         .what = "4 or 8", .given = &o->connectivity_given},
        {.name = "threshold-m", .kind = RP_OPT_DOUBLE, .dest = &o->threshold_m, .min = 0,
         .max = 1e300, .what = "metres >= 0"},
        {.name = "band", .kind = RP_OPT_INT, .dest = &o->band, .min = 1, .max = 1e6,
         .what = "a band number >= 1"},
        {.name = "format", .kind = RP_OPT_STRING, .dest = &o->format},
        {.name = "max-cells", .kind = RP_OPT_COUNT, .dest = &o->max_cells, .min = 1, .max = 1e18,
         .what = "a number of cells >= 1"},
        {.name = "variant", .kind = RP_OPT_CHOICE, .dest = &variant, .choices = variants},
    };
    const char *pos[2];
    int npos = 0;
    int rc = rp_args_parse("fill", argc, argv, opts, sizeof opts / sizeof *opts, pos, 2, 2, &npos,
                           "DEM OUT_DIR", usage);
    if (rc != 0)
        return rc;
    o->connectivity = conn ? 8 : 4;
    o->variant = variant == 0 ? RP_FILL_ORIGINAL : variant == 1 ? RP_FILL_IMPROVED : RP_FILL_ZHOU;
    o->dem = pos[0];
    o->out_dir = pos[1];
    if (!o->out_dir[0]) {
        fprintf(stderr, PFX "OUT_DIR is empty\n");
        return RP_ERR_USAGE;
    }
    if (!rp_raster_driver_ok(o->format)) {
        fprintf(stderr, PFX "--format <%s>: GDAL has no raster driver of that name that can "
                "write (e.g. GTiff, AAIGrid)\n", o->format);
        return RP_ERR_USAGE;
    }
    return 0;
}

/* ---- the output folder ---------------------------------------------- */

/* ---- provenance ----------------------------------------------------- */

/* "repose fill ARGS..." with shell quoting where needed (malloc'ed). */
static char *command_line(int argc, char **argv)
{
    char *args = rp_args_command_line(argc, argv, NULL);
    size_t n = args ? strlen(args) + 8 : 0;
    char *s = args ? malloc(n) : NULL;
    if (s)
        snprintf(s, n, "repose %s", args);
    free(args);
    return s;
}

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* ---- summary.json --------------------------------------------------- */

/* The algorithm, one line, for summary.json's "method". */
static void method_text(const fill_opts *o, double gamma, char *buf, size_t size)
{
    if (o->repose_angle_deg == 0.0)
        snprintf(buf, size, "Priority-Flood (Barnes et al. 2014%s), %d-connected",
                 o->variant == RP_FILL_ZHOU ? "; Zhou et al. 2016 variant"
                 : o->variant == RP_FILL_IMPROVED ? ", improved variant" : ", original",
                 o->connectivity);
    else
        snprintf(buf, size,
                 "fast marching with obstacle, gamma = tan(%g deg) = %.6g; Euclidean distance",
                 o->repose_angle_deg, gamma);
}

/* ---- the verb ------------------------------------------------------- */

#define MAX_WARNINGS 8

/* What the verb holds between its phases. */
typedef struct {
    fill_opts o;
    char *cmd;
    rp_georef ref;
    rp_domain d;
    double *surf;      /* the DEM's array, filled in place; depth is surf - h0, laid over
                          h0's array as float only for its raster (depth_over_h0) */
    uint8_t *valid;    /* the DEM's validity, a byte a cell: only while the domain is built */
    uint8_t *nodata;   /* then a bit a cell (bit k % 8 of byte k / 8): 1 where the DEM had none */
    float *fbuf;       /* shares labels' buffer (4 bytes a cell): the labels first */
    int32_t *labels;
    rp_lake *lakes;
    int n_lakes;
    size_t n_nodata, n_und;
    double area, vol, maxd, t_fill, t_compute;
    rp_outdir od;
    char warn[MAX_WARNINGS][1024];
    int n_warn;
} fill_run;

/* The DEM and the domain (the surface is filled in the DEM's array). */
static rp_status fill_read(fill_run *F, rp_error *err)
{
    const fill_opts *o = &F->o;
    rp_status st = rp_raster_read_dem(o->dem, o->band, o->max_cells, &F->surf, &F->valid, &F->ref,
                                      err);
    if (st != RP_OK)
        return st;
    if (F->ref.note[0] && F->n_warn < MAX_WARNINGS)
        snprintf(F->warn[F->n_warn++], sizeof F->warn[0], "%s", F->ref.note);
    if ((st = rp_domain_init(&F->d, &F->ref.g, F->surf, F->valid, o->open_edge, o->nodata_outlet,
                             err)) != RP_OK) {
        rp_error_prefix(err, "DEM <%s>", o->dem);
        return st;
    }
    /* as a run's domain (run_tile.c): on 8 neighbours a cell touching a
     * nodata outlet only at a corner drains into it at its own height */
    if (o->connectivity == 8 && o->repose_angle_deg == 0.0)
        rp_domain_outlets_8(&F->d, F->valid);
    size_t n = rp_ncells(&F->d.g);
    /* the validity kept as bits: 7 bytes in 8 less for the rest of the run */
    F->nodata = calloc(n / 8 + 1, 1);
    if (!F->nodata)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the nodata mask of a %d x %d grid",
                       F->d.g.nx, F->d.g.ny);
    for (size_t k = 0; k < n; k++)
        if (!F->valid[k]) {
            F->n_nodata++;
            F->nodata[k / 8] |= (uint8_t)(1u << (k % 8));
        }
    free(F->valid);
    F->valid = NULL;
    return RP_OK;
}

/* Fill, label, measure. */
static rp_status fill_compute(fill_run *F, rp_error *err)
{
    const fill_opts *o = &F->o;
    const rp_domain *d = &F->d;
    size_t n = rp_ncells(&d->g);
    const int water = o->repose_angle_deg == 0.0;
    double t0 = now_s();
    rp_status st = water ? rp_fill_water_variant(d, o->connectivity, o->variant, F->surf, &F->n_und,
                                                 err)
                         : rp_fill_sand(d, tan(o->repose_angle_deg * M_PI / 180.0), F->surf,
                                        &F->n_und, err);
    F->t_fill = now_s() - t0;
    if (st != RP_OK)
        return st;
    /* the labels' buffer only now that the fill's own work arrays are gone */
    F->labels = malloc(n * sizeof *F->labels);
    F->fbuf = (float *)F->labels;
    if (!F->labels)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the outputs of a %d x %d grid",
                       d->g.nx, d->g.ny);
    if ((st = rp_label_lakes_surface(d, F->surf, o->threshold_m, o->connectivity, F->labels,
                                     &F->n_lakes, err)))
        return st;
    F->lakes = malloc((size_t)(F->n_lakes > 0 ? F->n_lakes : 1) * sizeof *F->lakes);
    if (!F->lakes)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for %d lakes", F->n_lakes);
    if ((st = rp_lake_stats_surface(d, F->surf, F->labels, F->n_lakes, F->lakes, err)))
        return st;
    F->t_compute = now_s() - t0;
    for (int l = 0; l < F->n_lakes; l++) {
        F->area += F->lakes[l].area_m2;
        F->vol += F->lakes[l].volume_m3;
        F->maxd = fmax(F->maxd, F->lakes[l].max_depth_m);
    }
    if (F->n_und > 0 && F->n_warn < MAX_WARNINGS)
        snprintf(F->warn[F->n_warn++], sizeof F->warn[0],
                 "%zu of %zu cells reach no outlet (%s): %s never comes to rest there, and "
                 "they are left at the DEM's height%s", F->n_und, d->n_active + d->n_outlet,
                 d->n_outlet == 0 ? "the domain has no outlet: --boundary closed and no "
                                    "nodata outlet" : "walled off by nodata walls",
                 water ? "water" : "sand",
                 d->n_outlet == 0 ? "; use --boundary open or --nodata outlet" : "");
    return RP_OK;
}

/* Once the lakes are labelled and measured, h0 serves only the depth
 * raster: the depth is laid over h0's own array as float32 (element k at
 * byte 4k, made from the double at byte 8k >= 4k, so the ascending pass
 * never reads what it wrote; memcpy keeps the types' rules) and the
 * array's second half is given back: 4 bytes a cell less while the rasters
 * are written (a fill's peak is now where its lakes are labelled, in
 * fill_compute).  After it F->d.h0 holds no heights. */
static const float *depth_over_h0(fill_run *F, float nod)
{
    rp_domain *d = &F->d;
    size_t n = rp_ncells(&d->g);
    unsigned char *b = (unsigned char *)d->h0;
    for (size_t k = 0; k < n; k++) {
        double h0;
        memcpy(&h0, b + k * sizeof h0, sizeof h0);
        float v = F->nodata[k / 8] >> (k % 8) & 1u ? nod
                  : d->type[k] == RP_CELL_WALL ? 0.0f : (float)(F->surf[k] - h0);
        memcpy(b + k * sizeof v, &v, sizeof v);
    }
    double *shrunk = realloc(d->h0, (n ? n : 1) * sizeof(float));
    if (shrunk)
        d->h0 = shrunk;
    return (const float *)d->h0;
}

/* Lakes, surface and depth into the staging folder: the labels first,
 * then their buffer takes the surface; the depth lies over h0's array. */
static rp_status fill_write(fill_run *F, const char *ext, rp_error *err)
{
    const fill_opts *o = &F->o;
    const int water = o->repose_angle_deg == 0.0;
    size_t n = rp_ncells(&F->d.g);
    const float nod = (float)(F->ref.has_nodata ? F->ref.nodata : -9999.0);
    const int has_nod = F->ref.has_nodata || F->n_nodata > 0;
    char path[4400], file[300];
    rp_meta_item meta[4] = {{"REPOSE_VERSION", REPOSE_VERSION}, {"REPOSE_COMMAND", F->cmd},
                            {"REPOSE_DEM", o->dem}, {"REPOSE_LAYER", ""}};
    const float *depth = depth_over_h0(F, nod);
    const char *name[3] = {"surface", "depth", "lakes"};
    const char *band[3] = {water ? "water surface (m)" : "sand surface (m)",
                           water ? "water depth (m)" : "sand thickness (m)", "lake label (0 = none)"};
    for (int p = 0; p < 3; p++) {
        int q = (p + 2) % 3; /* lakes, surface, depth */
        for (size_t k = 0; q == 0 && k < n; k++)
            F->fbuf[k] = F->nodata[k / 8] >> (k % 8) & 1u ? nod : (float)F->surf[k];
        snprintf(file, sizeof file, "%s%s%s", name[q], ext[0] ? "." : "", ext);
        rp_outdir_path(&F->od, file, path, sizeof path);
        meta[3].value = name[q];
        const void *b[1] = {q == 0 ? (const void *)F->fbuf : q == 1 ? (const void *)depth
                                                                      : (const void *)F->labels};
        const char *bn[1] = {band[q]};
        rp_status st = rp_raster_write(path, o->format, &F->ref, q < 2 ? RP_BAND_FLOAT32
                                                                       : RP_BAND_INT32, 1, b, bn,
                                       meta, 4, q < 2 ? nod : 0.0, q < 2 && has_nod, err);
        if (st != RP_OK)
            return st;
    }
    return RP_OK;
}

static void fill_free(fill_run *F)
{
    rp_outdir_close(&F->od);
    free(F->cmd);
    free(F->valid);
    free(F->nodata);
    free(F->surf);
    free(F->labels); /* fbuf shares it */
    free(F->lakes);
    rp_domain_free(&F->d);
    rp_georef_free(&F->ref);
}

int rp_cmd_fill(int argc, char **argv)
{
    double t_start = now_s();
    fill_run F;
    memset(&F, 0, sizeof F);
    rp_outdir_init(&F.od);
    int rc = parse_args(argc, argv, &F.o);
    if (rc != 0)
        return rc == -1 ? RP_OK : rc;
    const fill_opts *o = &F.o;
    const int water = o->repose_angle_deg == 0.0;
    rp_error err = {0};
    rp_status st = (F.cmd = command_line(argc, argv)) ? RP_OK
                                                       : rp_fail(&err, RP_ERR_INTERNAL, "out of memory");
    if (st == RP_OK && !water && o->connectivity_given)
        snprintf(F.warn[F.n_warn++], sizeof F.warn[0],
                 "--connectivity %d applies to the lakes' labels only: sand piles by "
                 "Euclidean distance, not along grid neighbours", o->connectivity);
    /* the output folder before the work, so that a bad path fails fast */
    if (st == RP_OK && (st = fill_read(&F, &err)) == RP_OK &&
        (st = rp_outdir_open(&F.od, o->out_dir, 0, &err)) == RP_OK &&
        (st = fill_compute(&F, &err)) == RP_OK)
        st = fill_write(&F, rp_raster_format_ext(o->format), &err);
    const char *warn_p[MAX_WARNINGS];
    for (int q = 0; q < F.n_warn; q++)
        warn_p[q] = F.warn[q];
    const char *ext = rp_raster_format_ext(o->format);
    static const char *const vname[] = {"original", "improved", "zhou"};
    const double gamma = water ? 0.0 : tan(o->repose_angle_deg * M_PI / 180.0);
    char method[200];
    method_text(o, gamma, method, sizeof method);
    rp_fill_summary R = {.version = REPOSE_VERSION, .command = F.cmd, .dem = o->dem,
                         .band = o->band, .ref = &F.ref, .d = &F.d, .n_nodata = F.n_nodata,
                         .water = water, .repose_angle_deg = o->repose_angle_deg,
                         .gamma = gamma, .open_edge = o->open_edge,
                         .nodata_outlet = o->nodata_outlet, .connectivity = o->connectivity,
                         .threshold_m = o->threshold_m, .format = o->format, .method = method,
                         .variant = vname[o->variant], .lakes = F.lakes, .n_lakes = F.n_lakes,
                         .area_m2 = F.area, .volume_m3 = F.vol, .max_depth_m = F.maxd,
                         .n_undrained = F.n_und, .fill_s = F.t_fill, .compute_s = F.t_compute,
                         .ext = ext, .warnings = warn_p, .n_warnings = F.n_warn};
    R.wall_s = now_s() - t_start;
    char path[4400];
    rp_outdir_path(&F.od, "summary.json", path, sizeof path);
    if (st == RP_OK && (st = rp_fill_summary_write(path, &R, &err)) == RP_OK)
        st = rp_outdir_commit(&F.od, &err);
    if (st == RP_OK) {
        for (int q = 0; q < F.n_warn; q++)
            fprintf(stderr, PFX "warning: %s\n", F.warn[q]);
        printf("%s: %d %s, %.6g m^2, %.6g m^3, deepest %.6g m; %s in %.3f s\n", o->dem, F.n_lakes,
               water ? (F.n_lakes == 1 ? "lake" : "lakes") : (F.n_lakes == 1 ? "deposit" : "deposits"),
               F.area, F.vol, F.maxd, water ? "filled" : "piled", F.t_fill);
        printf("wrote %s/{surface,depth,lakes}%s%s and %s/summary.json\n", o->out_dir,
               ext[0] ? "." : "", ext, o->out_dir);
    } else {
        rp_outdir_unmask(&F.od, err.msg, sizeof err.msg);
        fprintf(stderr, PFX "%s\n", err.msg);
        rp_outdir_discard(&F.od);
    }
    fill_free(&F);
    return (int)st;
}
