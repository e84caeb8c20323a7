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
    size_t cap = 16;
    for (int a = 0; a < argc; a++)
        cap += 4 * strlen(argv[a]) + 3;
    char *s = malloc(cap);
    if (!s)
        return NULL;
    size_t n = (size_t)snprintf(s, cap, "repose");
    for (int a = 0; a < argc; a++) {
        const char *v = argv[a];
        int plain = v[0] != 0;
        for (const char *c = v; *c; c++)
            if (!strchr("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"
                        "-_./=:,+@%", *c))
                plain = 0;
        s[n++] = ' ';
        if (plain) {
            memcpy(s + n, v, strlen(v));
            n += strlen(v);
            continue;
        }
        s[n++] = '\'';
        for (const char *c = v; *c; c++) {
            if (*c == '\'') {
                memcpy(s + n, "'\\''", 4);
                n += 4;
            } else {
                s[n++] = *c;
            }
        }
        s[n++] = '\'';
    }
    s[n] = 0;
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

int rp_cmd_fill(int argc, char **argv)
{
    double t_start = now_s();
    fill_opts o;
    int rc = parse_args(argc, argv, &o);
    if (rc == -1)
        return RP_OK;
    if (rc != 0)
        return rc;

    rp_status st = RP_OK;
    rp_error err = {0};
    rp_georef ref;
    memset(&ref, 0, sizeof ref);
    rp_domain d;
    memset(&d, 0, sizeof d);
    double *dem = NULL, *surf = NULL;
    uint8_t *valid = NULL;
    float *fbuf = NULL;
    int32_t *labels = NULL;
    rp_lake *lakes = NULL;
    char *cmd = NULL;
    rp_outdir od;
    memset(&od, 0, sizeof od);
    od.lock_fd = -1;
    char warn[MAX_WARNINGS][1024];
    const char *warn_p[MAX_WARNINGS];
    int n_warn = 0;
    const int water = o.repose_angle_deg == 0.0;
    const double gamma = water ? 0.0 : tan(o.repose_angle_deg * M_PI / 180.0);

    cmd = command_line(argc, argv);
    if (!cmd) {
        st = rp_fail(&err, RP_ERR_INTERNAL, "out of memory");
        goto done;
    }
    if (!water && o.connectivity_given)
        snprintf(warn[n_warn++], sizeof warn[0],
                 "--connectivity %d applies to the lakes' labels only: sand piles by "
                 "Euclidean distance, not along grid neighbours", o.connectivity);

    /* The DEM and the domain. */
    if ((st = rp_raster_read_dem(o.dem, o.band, o.max_cells, &dem, &valid, &ref, &err)) != RP_OK)
        goto done;
    if (ref.note[0] && n_warn < MAX_WARNINGS)
        snprintf(warn[n_warn++], sizeof warn[0], "%s", ref.note);
    if ((st = rp_domain_init(&d, &ref.g, dem, valid, o.open_edge, o.nodata_outlet, &err)) != RP_OK) {
        rp_error_prefix(&err, "DEM <%s>", o.dem);
        goto done;
    }
    const rp_grid *g = &d.g;
    size_t n = rp_ncells(g), n_nodata = 0;
    for (size_t k = 0; k < n; k++)
        n_nodata += !valid[k];

    /* The output folder, before the work, so that a bad path fails fast. */
    if ((st = rp_outdir_open(&od, o.out_dir, 0, &err)))
        goto done;

    /* Fill, label, measure.  The surface goes into the DEM's array, which
     * the domain has copied and which is already in memory (as richdem
     * fills in place); depth is never stored (surface - h0); one buffer of
     * 4 bytes a cell holds the labels, then each float raster in turn. */
    surf = dem;
    dem = NULL;
    labels = malloc(n * sizeof *labels);
    fbuf = (float *)labels;
    if (!labels) {
        st = rp_fail(&err, RP_ERR_INTERNAL, "out of memory for the outputs of a %d x %d grid",
                     g->nx, g->ny);
        goto done;
    }
    size_t n_und = 0;
    double t0 = now_s();
    if (water)
        st = rp_fill_water_variant(&d, o.connectivity, o.variant, surf, &n_und, &err);
    else
        st = rp_fill_sand(&d, gamma, surf, &n_und, &err);
    double t1 = now_s();
    if (st != RP_OK)
        goto done;
    int n_lakes = 0;
    if ((st = rp_label_lakes_surface(&d, surf, o.threshold_m, o.connectivity, labels, &n_lakes,
                                     &err)))
        goto done;
    lakes = malloc((size_t)(n_lakes > 0 ? n_lakes : 1) * sizeof *lakes);
    if (!lakes) {
        st = rp_fail(&err, RP_ERR_INTERNAL, "out of memory for %d lakes", n_lakes);
        goto done;
    }
    if ((st = rp_lake_stats_surface(&d, surf, labels, n_lakes, lakes, &err)))
        goto done;
    double t2 = now_s();
    double area = 0.0, vol = 0.0, maxd = 0.0;
    for (int l = 0; l < n_lakes; l++) {
        area += lakes[l].area_m2;
        vol += lakes[l].volume_m3;
        if (lakes[l].max_depth_m > maxd)
            maxd = lakes[l].max_depth_m;
    }
    if (n_und > 0 && n_warn < MAX_WARNINGS)
        snprintf(warn[n_warn++], sizeof warn[0],
                 "%zu of %zu cells reach no outlet (%s): %s never comes to rest there, and "
                 "they are left at the DEM's height%s",
                 n_und, d.n_active + d.n_outlet,
                 d.n_outlet == 0 ? "the domain has no outlet: --boundary closed and no "
                                   "nodata outlet" : "walled off by nodata walls",
                 water ? "water" : "sand",
                 d.n_outlet == 0 ? "; use --boundary open or --nodata outlet" : "");

    /* Rasters into the staging folder: the labels first, then the buffer
     * takes the surface and the depth. */
    const char *ext = rp_format_ext(o.format);
    const float nod = (float)(ref.has_nodata ? ref.nodata : -9999.0);
    const int has_nod = ref.has_nodata || n_nodata > 0;
    char path[4400];
    rp_meta_item meta[4] = {{"REPOSE_VERSION", REPOSE_VERSION},
                            {"REPOSE_COMMAND", cmd},
                            {"REPOSE_DEM", o.dem},
                            {"REPOSE_LAYER", ""}};
    {
        snprintf(path, sizeof path, "%s/lakes.%s", od.stage, ext);
        meta[3].value = "lakes";
        const void *b[1] = {labels};
        const char *bn[1] = {"lake label (0 = none)"};
        if ((st = rp_raster_write(path, o.format, &ref, RP_BAND_INT32, 1, b, bn, meta, 4, 0.0, 0,
                                  &err)))
            goto done;
    }
    struct {
        const char *name, *band;
    } layer[2] = {{"surface", water ? "water surface (m)" : "sand surface (m)"},
                  {"depth", water ? "water depth (m)" : "sand thickness (m)"}};
    for (int q = 0; q < 2; q++) {
        for (size_t k = 0; k < n; k++)
            fbuf[k] = !valid[k] ? nod
                      : (float)(q == 0 ? surf[k]
                                       : d.type[k] == RP_CELL_WALL ? 0.0 : surf[k] - d.h0[k]);
        snprintf(path, sizeof path, "%s/%s.%s", od.stage, layer[q].name, ext);
        meta[3].value = layer[q].name;
        const void *b[1] = {fbuf};
        const char *bn[1] = {layer[q].band};
        if ((st = rp_raster_write(path, o.format, &ref, RP_BAND_FLOAT32, 1, b, bn, meta, 4,
                                  nod, has_nod, &err)))
            goto done;
    }
    for (int q = 0; q < n_warn; q++)
        warn_p[q] = warn[q];
    static const char *const vname[] = {"original", "improved", "zhou"};
    char method[200];
    method_text(&o, gamma, method, sizeof method);
    rp_fill_summary R = {.version = REPOSE_VERSION, .command = cmd, .dem = o.dem, .band = o.band,
                         .ref = &ref, .d = &d, .n_nodata = n_nodata, .water = water,
                         .repose_angle_deg = o.repose_angle_deg, .gamma = gamma,
                         .open_edge = o.open_edge, .nodata_outlet = o.nodata_outlet,
                         .connectivity = o.connectivity, .threshold_m = o.threshold_m,
                         .format = o.format, .method = method, .variant = vname[o.variant],
                         .lakes = lakes, .n_lakes = n_lakes, .area_m2 = area, .volume_m3 = vol,
                         .max_depth_m = maxd, .n_undrained = n_und, .fill_s = t1 - t0,
                         .compute_s = t2 - t0, .ext = ext, .warnings = warn_p,
                         .n_warnings = n_warn};
    R.wall_s = now_s() - t_start;
    snprintf(path, sizeof path, "%s/summary.json", od.stage);
    if ((st = rp_fill_summary_write(path, &R, &err)))
        goto done;
    if ((st = rp_outdir_commit(&od, &err)))
        goto done;

    for (int q = 0; q < n_warn; q++)
        fprintf(stderr, PFX "warning: %s\n", warn[q]);
    printf("%s: %d %s, %.6g m^2, %.6g m^3, deepest %.6g m; %s in %.3f s\n", o.dem, n_lakes,
           water ? (n_lakes == 1 ? "lake" : "lakes") : (n_lakes == 1 ? "deposit" : "deposits"),
           area, vol, maxd, water ? "filled" : "piled", t1 - t0);
    printf("wrote %s/{surface,depth,lakes}.%s and %s/summary.json\n", o.out_dir, ext, o.out_dir);

done:
    if (st != RP_OK) {
        fprintf(stderr, PFX "%s\n", err.msg);
        rp_outdir_discard(&od);
    }
    rp_outdir_close(&od);
    free(cmd);
    free(dem);
    free(valid);
    free(surf);
    free(labels); /* fbuf shares it */
    free(lakes);
    rp_domain_free(&d);
    rp_georef_free(&ref);
    return (int)st;
}
