/* fill_summary.c - summary.json of `repose fill` (fill_summary.h).
 *
 * The content is the verb's since it began: the options, the grid with
 * its CRS, the domain's cell counts, the totals, one entry per depression
 * (water) or deposit (sand) with its deepest cell, the files and the
 * timings.  The list of depressions is the one part that grows with the
 * DEM: it is streamed last as a table (lake_table.h), not built as a tree.
 */
#include "repose/io/fill_summary.h"

#include <stdio.h>
#include <stdlib.h>

#include "repose/io/json_out.h"
#include "repose/io/lake_table.h"

static void dem_grid_json(rp_json_doc *j, rp_json *root, const rp_fill_summary *s)
{
    const rp_domain *d = s->d;
    rp_json *dem = rp_json_object(j, root, "dem");
    rp_json_str(j, dem, "path", s->dem);
    rp_json_int(j, dem, "band", s->band);
    rp_json_int(j, dem, "nodata_cells", (int64_t)s->n_nodata);
    if (s->ref->has_nodata)
        rp_json_num(j, dem, "nodata_value", s->ref->nodata);
    else
        rp_json_null(j, dem, "nodata_value");

    rp_json *grid = rp_json_object(j, root, "grid");
    rp_json_int(j, grid, "nx", d->g.nx);
    rp_json_int(j, grid, "ny", d->g.ny);
    rp_json_num(j, grid, "dx_m", d->g.dx);
    rp_json_num(j, grid, "dy_m", d->g.dy);
    rp_json *gt = rp_json_array(j, grid, "geotransform");
    for (int q = 0; q < 6; q++)
        rp_json_num(j, gt, NULL, s->ref->geotransform[q]);
    rp_json_str(j, grid, "crs_wkt", s->ref->crs_wkt ? s->ref->crs_wkt : "");
    rp_json_bool(j, grid, "geographic", s->ref->geographic);
}

static void options_json(rp_json_doc *j, rp_json *root, const rp_fill_summary *s)
{
    rp_json *opt = rp_json_object(j, root, "options");
    rp_json_str(j, opt, "material", s->water ? "water" : "sand");
    rp_json_num(j, opt, "repose_angle_deg", s->repose_angle_deg);
    rp_json_str(j, opt, "boundary", s->open_edge ? "open" : "closed");
    rp_json_str(j, opt, "nodata", s->nodata_outlet ? "outlet" : "wall");
    rp_json_int(j, opt, "connectivity", s->connectivity);
    rp_json_num(j, opt, "lake_threshold_m", s->threshold_m);
    rp_json_str(j, opt, "format", s->format);
    rp_json_str(j, root, "method", s->method);
    if (s->water)
        rp_json_str(j, root, "variant", s->variant);
    else
        rp_json_num(j, root, "gamma", s->gamma);
}

static void files_json(rp_json_doc *j, rp_json *root, const rp_fill_summary *s)
{
    static const char *const layers[3] = {"surface", "depth", "lakes"};
    rp_json *files = rp_json_object(j, root, "files");
    for (int q = 0; q < 3; q++) {
        char nm[64];
        snprintf(nm, sizeof nm, "%s.%s", layers[q], s->ext);
        rp_json_str(j, files, layers[q], nm);
    }
}

rp_status rp_fill_summary_write(const char *path, const rp_fill_summary *s, rp_error *err)
{
    const rp_domain *d = s->d;
    rp_json_doc j = {0};
    rp_json *root = rp_json_root(&j, 0);
    rp_json_str(&j, root, "repose_version", s->version);
    rp_json_str(&j, root, "verb", "fill");
    rp_json_str(&j, root, "command", s->command);
    rp_json_int(&j, root, "exit_status", 0);
    dem_grid_json(&j, root, s);
    options_json(&j, root, s);

    rp_json *dom = rp_json_object(&j, root, "domain");
    rp_json_int(&j, dom, "active_cells", (int64_t)d->n_active);
    rp_json_int(&j, dom, "outlet_cells", (int64_t)d->n_outlet);
    rp_json_int(&j, dom, "wall_cells", (int64_t)d->n_wall);
    rp_json_int(&j, dom, "undrained_cells", (int64_t)s->n_undrained);

    rp_json *tot = rp_json_object(&j, root, s->water ? "lakes" : "deposits");
    rp_json_int(&j, tot, "count", s->n_lakes);
    rp_json_num(&j, tot, "area_m2", s->area_m2);
    rp_json_num(&j, tot, "volume_m3", s->volume_m3);
    rp_json_num(&j, tot, "max_depth_m", s->max_depth_m);
    files_json(&j, root, s);

    rp_json_num(&j, root, "fill_seconds", s->fill_s);
    rp_json_num(&j, root, "compute_seconds", s->compute_s);
    rp_json_num(&j, root, "wall_seconds", s->wall_s);
    rp_json *w = rp_json_array(&j, root, "warnings");
    for (int q = 0; q < s->n_warnings; q++)
        rp_json_str(&j, w, NULL, s->warnings[q]);
    /* The depression list goes last, streamed as a table (lake_table.h):
     * a tree of 336,948 of them took a third of a fill's time. */
    char *head = rp_json_text(&j, root);
    rp_json_free(root);
    if (!head)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory writing <%s>", path);
    rp_status st = rp_lake_table_write(path, head, s->water ? "depressions" : "deposit_list",
                                       s->lakes, (size_t)s->n_lakes, s->water, s->ref,
                                       s->d->g.nx, err);
    free(head);
    return st;
}
