/* grid.h - the one indexing convention of the numerics, and the domain.
 *
 * Cells: i is the column (x, east), j the row (y, NORTH), row-major:
 * cell (i, j) is at index j*nx + i, and j = 0 is the SOUTHERN row.  The
 * raster adapter (raster_gdal.c) is the one place that turns GDAL's
 * north-up scanlines into this order and back.
 *
 * Staggered (MAC) layout, docs/MATH.md section 4: heights at cell centres,
 * flux components on faces.
 *   qx on the x-faces: face (i, j), 0 <= i <= nx, lies between cells
 *      (i-1, j) and (i, j); index j*(nx+1) + i; positive east.
 *   qy on the y-faces: face (i, j), 0 <= j <= ny, lies between cells
 *      (i, j-1) and (i, j); index j*nx + i; positive north.
 * Flux components are in m^2/s (volume per second per metre of face).
 *
 * Cell types: ACTIVE cells carry material; OUTLET cells hold h = h0 and
 * take whatever reaches them (the open DEM edge, and nodata cells under
 * `nodata: outlet`); WALL cells are outside the domain (nodata under
 * `nodata: wall`).  A face is open (may carry flux) iff it lies inside the
 * grid, neither side is a WALL, and not both sides are OUTLETs: the outer
 * edge of the grid is therefore no-flux (eq. 15), and an open edge drains
 * through its perimeter OUTLET cells.
 *
 * Edge faces (open_edge = RP_EDGE_FACES, for sand): the open boundary is
 * where the DEM ends instead.  The perimeter cells stay ACTIVE, and the
 * grid's outer faces of ACTIVE cells are EDGE faces: flux may leave
 * through them (never enter), and h = h0 of the cell holds on the face
 * itself, half a cell from the cell's centre.  They are not in open_fx /
 * open_fy (the water solvers and the stencil never see them); mac.h says
 * how the sand solver reads them.
 */
#ifndef REPOSE_GRID_H
#define REPOSE_GRID_H

#include <stddef.h>
#include <stdint.h>

#include "repose/core/status.h"

typedef struct {
    int nx, ny;      /* columns, rows; both >= 1 */
    double dx, dy;   /* cell size in metres, > 0 */
} rp_grid;

enum { RP_CELL_ACTIVE = 0, RP_CELL_OUTLET = 1, RP_CELL_WALL = 2 };

static inline size_t rp_idx(const rp_grid *g, int i, int j)
{
    return (size_t)j * (size_t)g->nx + (size_t)i;
}
static inline size_t rp_ncells(const rp_grid *g)
{
    return (size_t)g->nx * (size_t)g->ny;
}
static inline size_t rp_fx(const rp_grid *g, int i, int j)
{
    return (size_t)j * (size_t)(g->nx + 1) + (size_t)i;
}
static inline size_t rp_fy(const rp_grid *g, int i, int j)
{
    return (size_t)j * (size_t)g->nx + (size_t)i;
}
static inline size_t rp_nfx(const rp_grid *g)
{
    return (size_t)(g->nx + 1) * (size_t)g->ny;
}
static inline size_t rp_nfy(const rp_grid *g)
{
    return (size_t)g->nx * (size_t)(g->ny + 1);
}

/* The computational domain: the support h0 (metres) and the cell types.
 * Invariant: h0 is finite on every cell; on OUTLET cells that were nodata
 * it is the lowest valid neighbouring h0 (or the lowest h0 of the DEM),
 * so that they never stand above the cells that drain into them; on WALL
 * cells it is 0 and never read. */
typedef struct {
    rp_grid g;
    double *h0;
    uint8_t *type;
    uint8_t *open_fx;  /* 1 where the x-face may carry flux, see above */
    uint8_t *open_fy;
    size_t n_active, n_outlet, n_wall;
    int edge_faces;    /* the outer faces of ACTIVE cells are EDGE faces */
} rp_domain;

/* open_edge of rp_domain_init: no-flux, perimeter OUTLET cells (water),
 * or EDGE faces (sand: h = h0 where the DEM ends). */
enum { RP_EDGE_CLOSED = 0, RP_EDGE_OUTLET_CELLS = 1, RP_EDGE_FACES = 2 };

/* Build the domain from a DEM given in this order.  valid[k] = 0 marks a
 * nodata cell.  open_edge: RP_EDGE_OUTLET_CELLS (or any other nonzero
 * value but RP_EDGE_FACES): perimeter valid cells become OUTLETs;
 * RP_EDGE_FACES: they stay ACTIVE and the grid's outer faces are EDGE
 * faces (above).
 * nodata_is_outlet: nodata cells become OUTLETs (else WALLs).
 * Fails with RP_ERR_INPUT when no cell is valid. */
rp_status rp_domain_init(rp_domain *d, const rp_grid *g, const double *dem,
                         const uint8_t *valid, int open_edge,
                         int nodata_is_outlet, rp_error *err);
void rp_domain_free(rp_domain *d);

/* The window [i0, i0 + nx) x [j0, j0 + ny) of the domain `full` as a
 * domain of its own (solve/step_sand.c): cell (i, j) is full's (i0 + i,
 * j0 + j), with its h0 and type; where the window reaches the grid's edge
 * that edge is full's (edge_faces as full's); on each side where it does
 * not, the window's outermost row or column becomes WALL, so that an edge
 * inside the DEM is closed (no flux, eq. 15) and never drains.  Fails with
 * RP_ERR_INPUT when the rectangle is not inside full's grid or leaves no
 * cell that is not a WALL. */
rp_status rp_domain_window(rp_domain *w, const rp_domain *full, int i0, int j0, int nx, int ny,
                           rp_error *err);

/* For the 8-neighbour stencil: lower each nodata OUTLET (valid[k] = 0, as
 * given to rp_domain_init) to the lowest valid h0 among its 8 neighbours
 * when that is lower, so that a cell touching nodata only at a corner
 * drains into it at its own height too (as richdem's Priority-Flood, which
 * seeds every cell beside nodata at its own height).  Not for the
 * 4-stencil, whose outlets keep their 4-neighbour height (the proportional
 * split of direct depends on it). */
void rp_domain_outlets_8(rp_domain *d, const uint8_t *valid);

#endif
