/* quicklook.h - pictures of a run for a person to look at: one PNG per
 * snapshot (quicklook_NNN.png) and the run's story (timeseries.png).
 *
 * Drawn in-process with cairo (text, colour bar, scale bar, plots; its
 * PNG writer) over rasters GDAL resamples and shades (quicklook_cairo.c,
 * plot_cairo.c).  Nothing here writes a PNG or rasterizes a glyph by
 * hand.
 *
 * A snapshot quicklook: the map, resampled to QL_LONG_SIDE pixels on its
 * longer side (cubic convolution when enlarging, averaging when
 * shrinking), a multidirectional hillshade of the ground (water) or of the
 * surface (sand), the material's thickness over it in a sequential colour
 * ramp (water: light to dark blue; sand: yellow to brown) from 0 to the
 * ramp's top, and, for water, rivers: cells where |q| exceeds river_q_m2_s
 * in a solid blue; then the tile name above, and below the time stamp, a
 * scale bar in metres (or km) and, on the right, the colour bar with its
 * unit.  Nodata cells are white.
 */
#ifndef REPOSE_IO_QUICKLOOK_H
#define REPOSE_IO_QUICKLOOK_H

#include <stddef.h>
#include <stdint.h>

#include "repose/core/georef.h"
#include "repose/core/status.h"
#include "repose/io/series.h"

/* The longer side of the map, in pixels. */
#define RP_QUICKLOOK_LONG_SIDE 800

typedef struct {
    const rp_georef *ref;    /* the grid (cell sizes in metres) */
    const double *h0;        /* the ground, grid order */
    const double *h;         /* the surface at the snapshot, grid order */
    const uint8_t *valid;    /* 0: nodata (white) */
    const float *q_mag;      /* |q| at cell centres (m2/s), or NULL: no rivers */
    double river_q_m2_s;     /* rivers: |q| above this (and not lake) */
    double min_depth_m;      /* thinner material is not coloured (the lake threshold) */
    int sand;                /* 1: sand (hillshade of h, sand ramp); 0: water */
    double ramp_top_m;       /* the colour ramp's top, metres (> 0) */
    const char *title;       /* the tile's name */
    const char *time_text;   /* "t = 3 h  (2024-06-01 15:00 UTC)" */
} rp_quicklook;

/* Write q's picture to exactly `path`.  RP_ERR_OUTPUT naming path when it
 * cannot be written (no partial file is left). */
rp_status rp_quicklook_write(const char *path, const rp_quicklook *q, rp_error *err);

/* timeseries.png: two panels against time, above volume in, stored, out
 * (and lost, when any was) in m^3, below lake area (left axis) and lake
 * count (right axis); t.v[k] in rp_series_step_var order.  water = 0 draws
 * the lower panel as "no lakes (sand)". */
rp_status rp_timeseries_write(const char *path, const rp_step_table *t, const char *title,
                              int water, rp_error *err);

/* steps.csv: one row per step, the columns of series.h5's per-step
 * variables (time_s, the step's end, first), under a header line naming
 * them (their units are series.h5's).  Numbers are written %.17g, so
 * that they read back exactly. */
rp_status rp_steps_csv_write(const char *path, const rp_step_table *t, rp_error *err);

/* Release the fonts cairo (and fontconfig under it) keep cached between
 * pictures; call when no picture is being drawn (the end of a run), so
 * that a leak checker sees none. */
void rp_pictures_release(void);

/* A number of the form {1, 2, 5} x 10^k at or above v (> 0), for ramp
 * tops and scale bars; below v when down is set. */
double rp_nice_number(double v, int down);

#endif
