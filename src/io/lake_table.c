/* lake_table.c - summary.json's head and its lake table, streamed
 * (lake_table.h). */
#include "repose/io/lake_table.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "partial.h"

static void num(FILE *f, double v)
{
    if (isfinite(v))
        fprintf(f, "%.12g", v);
    else
        fputs("null", f);
}

rp_status rp_lake_table_write(const char *path, const char *head_json, const char *table_key,
                              const rp_lake *lakes, size_t n, int water, const rp_georef *ref,
                              int nx, rp_error *err)
{
    /* the head without its closing brace (and the white space before it) */
    size_t len = strlen(head_json);
    while (len > 0 && head_json[len - 1] != '}')
        len--;
    if (len == 0 || head_json[0] != '{')
        return rp_fail(err, RP_ERR_INTERNAL, "<%s>: the summary head is not a JSON object", path);
    size_t body = len - 1;
    while (body > 1 && (head_json[body - 1] == ' ' || head_json[body - 1] == '\n'))
        body--;
    int empty = body == 1;
    FILE *f = fopen(path, "w");
    if (!f)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s", path, strerror(errno));
    fwrite(head_json, 1, body, f);
    fprintf(f, "%s\n  \"%s\": {\n    \"columns\": [\"id\", \"cells\", \"area_m2\", \"volume_m3\", "
            "\"max_depth_m\", %s, \"deepest_i\", \"deepest_j\", \"deepest_x\", \"deepest_y\"],\n"
            "    \"rows\": [", empty ? "" : ",", table_key,
            water ? "\"spill_elevation_m\"" : "\"surface_min_m\", \"surface_max_m\"");
    for (size_t l = 0; l < n; l++) {
        const rp_lake *L = &lakes[l];
        int i = (int)(L->deepest % (size_t)nx), j = (int)(L->deepest / (size_t)nx);
        fprintf(f, "%s\n      [%d, %zu, ", l ? "," : "", (int)L->label, L->cells);
        num(f, L->area_m2);
        fputs(", ", f);
        num(f, L->volume_m3);
        fputs(", ", f);
        num(f, L->max_depth_m);
        fputs(", ", f);
        if (!water) {
            num(f, L->level_min_m);
            fputs(", ", f);
        }
        num(f, L->level_max_m);
        fprintf(f, ", %d, %d, ", i, j);
        num(f, rp_georef_x(ref, i));
        fputs(", ", f);
        num(f, rp_georef_y(ref, j));
        fputc(']', f);
    }
    fprintf(f, "%s]\n  }\n}\n", n ? "\n    " : "");
    /* flushed and synced, or no file: a half-written summary must not
     * look complete */
    return io_finish_file(f, path, 1, err);
}
