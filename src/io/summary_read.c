/* summary_read.c - reading repose's own JSON back (summary.h): what a
 * later run needs of an earlier summary.json (its status, the hashes of
 * its job and DEM, its list of files) and the rows of a batch table.  The
 * reading side of the JSON adapter (json_out.c writes); json-c parses. */
#include "repose/io/summary.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <json-c/json.h>

static void copy_member(json_object *o, const char *key, char *dst, size_t size)
{
    json_object *v;
    if (json_object_object_get_ex(o, key, &v) && json_object_is_type(v, json_type_string))
        snprintf(dst, size, "%s", json_object_get_string(v));
}

static rp_status parse_files(json_object *arr, rp_summary_info *info, rp_error *err)
{
    size_t n = json_object_array_length(arr);
    info->files = calloc(n ? n : 1, sizeof *info->files);
    if (!info->files)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory reading a summary");
    for (size_t k = 0; k < n; k++) {
        json_object *f = json_object_array_get_idx(arr, k), *b;
        rp_output_file *o = &info->files[info->n_files];
        if (!json_object_is_type(f, json_type_object))
            continue;
        copy_member(f, "name", o->name, sizeof o->name);
        copy_member(f, "sha256", o->sha256, sizeof o->sha256);
        o->bytes = json_object_object_get_ex(f, "bytes", &b) && json_object_is_type(b, json_type_int)
                       ? json_object_get_int64(b) : -1;
        if (o->name[0] && strlen(o->sha256) == RP_SHA256_HEX - 1 && o->bytes >= 0)
            info->n_files++;
    }
    return RP_OK;
}

rp_status rp_summary_parse(const char *text, rp_summary_info *info, rp_error *err)
{
    memset(info, 0, sizeof *info);
    info->exit_code = -1;
    json_object *root = json_tokener_parse(text), *v, *c;
    if (!root || !json_object_is_type(root, json_type_object)) {
        json_object_put(root);
        return rp_fail(err, RP_ERR_INPUT, "not a summary.json (no JSON object)");
    }
    if (json_object_object_get_ex(root, "status", &v) &&
        json_object_object_get_ex(v, "exit_code", &c) && json_object_is_type(c, json_type_int))
        info->exit_code = json_object_get_int(c);
    copy_member(root, "job_sha256", info->job_sha256, sizeof info->job_sha256);
    copy_member(root, "dem_sha256", info->dem_sha256, sizeof info->dem_sha256);
    rp_status st = RP_OK;
    if (json_object_object_get_ex(root, "files", &v) && json_object_is_type(v, json_type_array))
        st = parse_files(v, info, err);
    json_object_put(root);
    return st;
}

void rp_summary_info_free(rp_summary_info *info)
{
    free(info->files);
    info->files = NULL;
    info->n_files = 0;
}

/* ---- batch tables ---------------------------------------------------- */

static char *dup_member(json_object *o, const char *key)
{
    json_object *v;
    const char *s = json_object_object_get_ex(o, key, &v) ? json_object_get_string(v) : NULL;
    return strdup(s ? s : "");
}

static double num_member(json_object *o, const char *key)
{
    json_object *v;
    return json_object_object_get_ex(o, key, &v) && v ? json_object_get_double(v) : NAN;
}

static int row_from_json(json_object *o, rp_batch_row *r)
{
    json_object *v;
    char *s[5] = {dup_member(o, "tile"), dup_member(o, "dem"), dup_member(o, "output_dir"),
                  dup_member(o, "status"), dup_member(o, "message")};
    r->tile = s[0];
    r->dem = s[1];
    r->output_dir = s[2];
    r->status = s[3];
    r->message = s[4];
    r->exit_code = json_object_object_get_ex(o, "exit_code", &v) ? json_object_get_int(v) : 1;
    r->lake_count = json_object_object_get_ex(o, "lake_count", &v) ? json_object_get_int(v) : 0;
    r->lake_area_m2 = num_member(o, "lake_area_m2");
    r->lake_volume_m3 = num_member(o, "lake_volume_m3");
    r->mass_error_max_abs = num_member(o, "mass_error_max_abs");
    r->iterations = json_object_object_get_ex(o, "iterations", &v) ? (long)json_object_get_int64(v)
                                                                   : 0;
    r->wall_seconds = num_member(o, "wall_seconds");
    return s[0] && s[1] && s[2] && s[3] && s[4] ? 0 : -1;
}

rp_status rp_batch_read_json(const char *text, rp_batch_row **rows, size_t *n, rp_error *err)
{
    *rows = NULL;
    *n = 0;
    json_object *root = json_tokener_parse(text), *arr;
    if (!root || !json_object_object_get_ex(root, "tiles", &arr) ||
        !json_object_is_type(arr, json_type_array)) {
        json_object_put(root);
        return rp_fail(err, RP_ERR_INPUT, "not a batch table (no \"tiles\" list)");
    }
    size_t len = json_object_array_length(arr);
    rp_batch_row *r = calloc(len ? len : 1, sizeof *r);
    rp_status st = r ? RP_OK : rp_fail(err, RP_ERR_INTERNAL, "out of memory reading a batch table");
    for (size_t k = 0; st == RP_OK && k < len; k++) {
        json_object *o = json_object_array_get_idx(arr, k);
        if (!json_object_is_type(o, json_type_object))
            continue;
        if (row_from_json(o, &r[*n]) != 0)
            st = rp_fail(err, RP_ERR_INTERNAL, "out of memory reading a batch table");
        (*n)++;
    }
    json_object_put(root);
    if (st != RP_OK) {
        rp_batch_rows_free(r, *n);
        *n = 0;
        return st;
    }
    *rows = r;
    return RP_OK;
}

void rp_batch_rows_free(rp_batch_row *rows, size_t n)
{
    for (size_t k = 0; rows && k < n; k++) {
        free((char *)rows[k].tile);
        free((char *)rows[k].dem);
        free((char *)rows[k].output_dir);
        free((char *)rows[k].status);
        free((char *)rows[k].message);
    }
    free(rows);
}
