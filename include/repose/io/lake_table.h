/* lake_table.h - a JSON document whose last member is a long table of
 * lakes, written as a stream: one line per lake, nothing held in memory
 * but the line (a json-c tree of 336,948 depressions took 36 % of a fill's
 * time and most of its memory).
 *
 * The table is an object of two members,
 *     "columns": ["id", "cells", "area_m2", "volume_m3", "max_depth_m",
 *                 <level columns>, "deepest_i", "deepest_j", "deepest_x",
 *                 "deepest_y"],
 *     "rows": [[1, 20, 20, 3.5, 0.4, 101.2, 4, 7, 504000, 6170300], ...]
 * where the level columns are "spill_elevation_m" for water and
 * "surface_min_m", "surface_max_m" for sand; deepest_i/j are the grid
 * column and row counted from the south-west (grid.h), x/y the map
 * coordinates of that cell's centre.  Numbers are written with 12
 * significant digits (%.12g), a non-finite one as null.
 */
#ifndef REPOSE_IO_LAKE_TABLE_H
#define REPOSE_IO_LAKE_TABLE_H

#include <stddef.h>

#include "repose/core/georef.h"
#include "repose/core/status.h"
#include "repose/solve/fill.h"

/* Write path: the JSON object head_json (a complete object "{...}", e.g.
 * from a JSON library; may be "{}") with the member table_key holding the
 * table of lakes[0..n) added as its last member.  water selects the level
 * columns.  The file is written, flushed, synced and closed (checked) here;
 * a failed write removes it. */
rp_status rp_lake_table_write(const char *path, const char *head_json, const char *table_key,
                              const rp_lake *lakes, size_t n, int water, const rp_georef *ref,
                              int nx, rp_error *err);

#endif
