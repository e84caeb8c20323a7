/* fill.h - steady-state references: the depression-filled surface of a
 * DEM for water (Priority-Flood) and the steady pile of sand at the angle
 * of repose (an eikonal obstacle problem), and the lakes they hold.
 *
 * Water (gamma = 0, docs/MATH.md section 2): under rain everywhere and open
 * outlets every depression fills to its spill level.  The filled surface
 *     H(k) = min over paths P from k to an OUTLET of max over P of h0,
 * is unique, so every Priority-Flood variant below returns the same
 * numbers bit for bit; ties in the priority queue are broken by insertion
 * order (pq.h), which fixes the processing order as well.
 *
 * Sand (gamma = tan(repose angle) > 0): the largest h >= h0 with
 * |grad h| <= gamma wherever h > h0 and h = h0 on OUTLET cells.  It is the
 * viscosity solution of the eikonal equation with an obstacle,
 *     h = max(h0, u),  |grad u| = gamma where h > h0,  h = h0 on outlets,
 * i.e. h(x) = max(h0(x), min over neighbours y of h(y) + gamma |x - y|),
 * built outward from the outlets in order of rising h by fast marching
 * (Sethian 1996: the first-order upwind update in x and y solved as one
 * quadratic), so that distances are Euclidean, not an 8-neighbour metric:
 * a flat table with open edges gives gamma times the distance to its edge
 * to within gamma * max(dx, dy) (exact off the ridges of the pyramid), a
 * disk table a cone to the same bound.  Where the support is steeper than
 * gamma the surface is the support itself.
 *
 * Cells that cannot reach any OUTLET (a domain with no outlet, or a region
 * walled off by WALL cells) have no steady state: under unlimited supply
 * their level rises without bound.  These functions leave them at h0 and
 * report how many there were (n_undrained); the caller says so.
 */
#ifndef REPOSE_FILL_H
#define REPOSE_FILL_H

#include <stddef.h>
#include <stdint.h>

#include "repose/core/grid.h"
#include "repose/core/status.h"

/* Depression-filled surface of d->h0 by Priority-Flood (Barnes et al. 2014), seeded from every OUTLET cell,
   connectivity 4 or 8; WALL cells never entered; filled[k] for ACTIVE cells >= h0, = h0 on OUTLET cells, h0 on WALL. */
rp_status rp_fill_water(const rp_domain *d, int connectivity, double *filled, rp_error *err);
/* The one rule of what a lake cell is, everywhere (lakes.tif, the lake
 * counts, `repose compare`, `repose fill --threshold-m`): depth > threshold.
 * The default threshold (output.lake_threshold_m, compare --threshold-m):
 * 1 mm, a film of rain is not a lake anybody maps. */
#define RP_LAKE_THRESHOLD_DEFAULT_M 1e-3

/* Lake labels of a filled surface: connected (4- or 8-) components of cells with filled - h0 > threshold_m, 1..n, 0 = none. */
rp_status rp_label_lakes(const rp_domain *d, const double *depth, double threshold_m, int connectivity, int32_t *labels, int *n_lakes, rp_error *err);

/* Connected components (4 or 8) of the cells with mask[k] != 0, numbered
 * 1..n in grid order of their first cell (south-west first); 0 elsewhere. */
rp_status rp_label_mask(const rp_grid *g, const uint8_t *mask, int connectivity,
                        int32_t *labels, int *n_labels, rp_error *err);

/* The Priority-Flood variants, all giving the same surface:
 *   ORIGINAL  Barnes, Lehman & Mulla 2014, Algorithm 1: every cell goes
 *             through the priority queue.
 *   IMPROVED  the same paper, Algorithm 2: cells raised to the spill level
 *             of a depression go through a plain FIFO queue instead.
 *   ZHOU      Zhou, Sun & Fu 2016 (Computers & Geosciences 90): as
 *             IMPROVED, and cells on slopes rising away from the front are
 *             traced through a second FIFO queue; only cells that still
 *             border a lower unvisited cell enter the priority queue.
 * rp_fill_water uses ZHOU, the fastest here on every DEM measured (fractal
 * and nested terrain of bench/fill.sh, and docs/PEERS.md's richdem figures). */
typedef enum {
    RP_FILL_ORIGINAL = 0,
    RP_FILL_IMPROVED = 1,
    RP_FILL_ZHOU = 2
} rp_fill_variant;

/* rp_fill_water with a chosen variant; *n_undrained (may be NULL) gets the
 * number of non-WALL cells that reach no OUTLET (left at h0). */
rp_status rp_fill_water_variant(const rp_domain *d, int connectivity,
                                rp_fill_variant variant, double *filled,
                                size_t *n_undrained, rp_error *err);

/* The steady sand surface for gamma = tan(repose angle) > 0, see above.
 * surface gets nx*ny heights (h0 on WALL cells); *n_undrained as above. */
rp_status rp_fill_sand(const rp_domain *d, double gamma, double *surface,
                       size_t *n_undrained, rp_error *err);

/* One lake (or sand deposit) of a labelling. */
typedef struct {
    int32_t label;        /* 1..n */
    size_t cells;
    double area_m2;       /* cells * dx * dy */
    double volume_m3;     /* sum of depth * dx * dy */
    double max_depth_m;
    double level_min_m;   /* lowest and highest h0 + depth over the lake: */
    double level_max_m;   /* equal for a water fill (its spill elevation) */
    size_t deepest;       /* grid index of the deepest cell (first in
                             grid order among equals) */
} rp_lake;

/* Statistics of lakes 1..n_lakes of a labelling (labels from
 * rp_label_lakes on the same depth); lakes[l-1] describes label l. */
rp_status rp_lake_stats(const rp_domain *d, const double *depth,
                        const int32_t *labels, int n_lakes, rp_lake *lakes,
                        rp_error *err);

/* The same two from the filled surface itself (depth = surface - h0, 0 on
 * WALL cells), with no depth array: `repose fill` needs none. */
rp_status rp_label_lakes_surface(const rp_domain *d, const double *surface, double threshold_m,
                                 int connectivity, int32_t *labels, int *n_lakes, rp_error *err);
rp_status rp_lake_stats_surface(const rp_domain *d, const double *surface,
                                const int32_t *labels, int n_lakes, rp_lake *lakes,
                                rp_error *err);

#endif
