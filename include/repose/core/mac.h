/* mac.h - face and cell geometry of the staggered (MAC) grid
 * shared by the two augmented Lagrangian solvers (alg.c for water,
 * sand.c for gamma > 0): which faces are open, the cells on each side
 * of a face, the faces of a cell, and the sparse patterns and line
 * blocks of their inner solves.  Face arrays have nfx + nfy entries,
 * x-faces first (stencil.h).  Not installed. */
#ifndef REPOSE_CORE_MAC_H
#define REPOSE_CORE_MAC_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include "repose/core/csr.h"
#include "repose/core/grid.h"
#include "repose/core/inner.h"

static inline int rp_mac_face_open(const rp_domain *d, size_t fa)
{
    size_t nfx = rp_nfx(&d->g);
    return fa < nfx ? d->open_fx[fa] : d->open_fy[fa - nfx];
}

/* An EDGE face (grid.h): an outer face of the grid beside an ACTIVE cell,
 * in a domain with edge_faces.  Writes that cell and the sign of the
 * face's outward normal (+1 east or north, -1 west or south). */
static inline int rp_mac_edge_face(const rp_domain *d, size_t fa, size_t *k, double *outward)
{
    if (!d->edge_faces)
        return 0;
    const rp_grid *g = &d->g;
    size_t nfx = rp_nfx(g), c;
    double o;
    if (fa < nfx) {
        size_t i = fa % (size_t)(g->nx + 1), j = fa / (size_t)(g->nx + 1);
        if (i != 0 && i != (size_t)g->nx)
            return 0;
        c = rp_idx(g, i == 0 ? 0 : g->nx - 1, (int)j);
        o = i == 0 ? -1.0 : 1.0;
    } else {
        size_t f = fa - nfx, i = f % (size_t)g->nx, j = f / (size_t)g->nx;
        if (j != 0 && j != (size_t)g->ny)
            return 0;
        c = rp_idx(g, (int)i, j == 0 ? 0 : g->ny - 1);
        o = j == 0 ? -1.0 : 1.0;
    }
    if (d->type[c] != RP_CELL_ACTIVE)
        return 0;
    if (k)
        *k = c;
    if (outward)
        *outward = o;
    return 1;
}

/* Face fa may carry flux: open, or an EDGE face. */
static inline int rp_mac_face_flux(const rp_domain *d, size_t fa)
{
    return rp_mac_face_open(d, fa) || rp_mac_edge_face(d, fa, NULL, NULL);
}

/* Face fa: its two cells L (west/south) and R (east/north), and its
 * spacing dx or dy.  L is only meaningful on open faces. */
static inline void rp_mac_face_cells(const rp_grid *g, size_t fa, size_t *L, size_t *R,
                                     double *delta)
{
    size_t nfx = rp_nfx(g);
    if (fa < nfx) {
        size_t j = fa / (size_t)(g->nx + 1), i = fa % (size_t)(g->nx + 1);
        *R = rp_idx(g, (int)i, (int)j);
        *L = *R - 1;
        *delta = g->dx;
    } else {
        size_t f = fa - nfx;
        *R = f; /* rp_fy(g, i, j) == rp_idx(g, i, j) */
        *L = f - (size_t)g->nx;
        *delta = g->dy;
    }
}

/* The four faces of cell (i, j) in the order W, E, S, N and their
 * coefficients in (D q)_k: -1/dx, +1/dx, -1/dy, +1/dy. */
static inline void rp_mac_cell_faces(const rp_grid *g, int i, int j, size_t fa[4], double dc[4])
{
    size_t nfx = rp_nfx(g);
    fa[0] = rp_fx(g, i, j);
    fa[1] = rp_fx(g, i + 1, j);
    fa[2] = nfx + rp_fy(g, i, j);
    fa[3] = nfx + rp_fy(g, i, j + 1);
    dc[0] = -1.0 / g->dx;
    dc[1] = 1.0 / g->dx;
    dc[2] = -1.0 / g->dy;
    dc[3] = 1.0 / g->dy;
}

/* Pattern of the q step: each face that may carry flux (open or EDGE)
 * couples to every such face of its ACTIVE neighbour cells (grad-div and
 * any per-cell rank-one term); closed faces hold only their diagonal. */
rp_status rp_mac_q_pattern(const rp_domain *d, rp_csr *m, rp_error *err);

/* Pattern of the h step on the cells: ACTIVE cells couple to the ACTIVE
 * cells of the 13-point stencil (offsets (1,0), (2,0), (1,1) and their
 * reflections: the square of any per-cell term in the gradients of a
 * cell's four faces); other cells hold only their diagonal. */
rp_status rp_mac_h_pattern(const rp_domain *d, rp_csr *m, rp_error *err);

/* Bounds of q (flux only INTO outlet cells and OUT through EDGE faces; 0
 * on closed faces) and the line blocks of the q step: maximal runs of
 * consecutive faces between two ACTIVE cells along x-face rows and y-face
 * columns.  start has nf + 1 entries, idx and member nf. */
void rp_mac_q_bounds_lines(const rp_domain *d, double *qlo, double *qhi, size_t *start,
                           size_t *idx, uint8_t *member, rp_lines *lines);

/* M += w c c^T over the n entries (idx, c); returns nonzero when an
 * entry falls outside the pattern. */
int rp_mac_add_outer(rp_csr *m, int n, const size_t *idx, const double *c, double w);

/* Append (cell, v) to the small list (idx, c) of *n terms of a
 * constraint that is linear in the heights, adding v to the cell's
 * coefficient when it is already listed. */
void rp_mac_push_term(size_t *idx, double *c, int *n, size_t cell, double v);

/* The step's input, checked: on non-WALL cells h_prev and the rate w
 * (m/s) must be finite and w >= 0 (else RP_ERR_INPUT naming the cell and
 * `who`); writes wout = w (0 on WALL cells), f = h_prev + w dt on ACTIVE
 * cells, h0 on OUTLET cells, 0 on WALL cells (eq. 8), and *qin the input
 * rate in m^3/s. */
rp_status rp_mac_step_input(const rp_domain *d, const char *who, double dt, const double *h_prev,
                            const double *w, double *wout, double *f, double *qin, rp_error *err);

/* q = 0 on the faces that cannot carry flux (eq. 15; EDGE faces keep
 * theirs). */
void rp_mac_mask(const rp_domain *d, double *q);

static inline int rp_mac_all_finite(const double *x, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if (!isfinite(x[i]))
            return 0;
    return 1;
}

/* max |x - y| over n entries */
static inline double rp_mac_max_change(const double *x, const double *y, size_t n)
{
    double m = 0.0;
    for (size_t i = 0; i < n; i++)
        m = fmax(m, fabs(x[i] - y[i]));
    return m;
}

/* Volume that leaves in a step of dt seconds: the flux q (faces) from
 * ACTIVE into OUTLET cells and out through EDGE faces times face length
 * times dt, plus the input w (m/s) that falls on OUTLET cells (it leaves
 * at once). */
double rp_mac_volume_out(const rp_domain *d, const double *q, const double *w, double dt);

#endif
