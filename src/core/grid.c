/* domain.c - cell types and open faces of the computational domain.
 *
 * The rules are stated in grid.h; this file applies them once, before the
 * first step, so that every solver reads the same masks.
 */
#include "repose/core/grid.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static int is_open_face(uint8_t a, uint8_t b)
{
    if (a == RP_CELL_WALL || b == RP_CELL_WALL)
        return 0;
    if (a == RP_CELL_OUTLET && b == RP_CELL_OUTLET)
        return 0;
    return 1;
}

static void faces_and_counts(rp_domain *d);

rp_status rp_domain_init(rp_domain *d, const rp_grid *g, const double *dem,
                         const uint8_t *valid, int open_edge,
                         int nodata_is_outlet, rp_error *err)
{
    memset(d, 0, sizeof *d);
    d->g = *g;
    size_t n = rp_ncells(g);
    d->h0 = malloc(n * sizeof *d->h0);
    d->type = malloc(n);
    d->open_fx = calloc(rp_nfx(g), 1);
    d->open_fy = calloc(rp_nfy(g), 1);
    if (!d->h0 || !d->type || !d->open_fx || !d->open_fy) {
        rp_domain_free(d);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for a %d x %d domain", g->nx, g->ny);
    }
    d->edge_faces = open_edge == RP_EDGE_FACES;
    double lowest = INFINITY;
    size_t nvalid = 0;
    for (size_t k = 0; k < n; k++)
        if (valid[k]) {
            nvalid++;
            if (dem[k] < lowest)
                lowest = dem[k];
        }
    if (nvalid == 0) {
        rp_domain_free(d);
        return rp_fail(err, RP_ERR_INPUT, "every cell of the DEM is nodata");
    }
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j);
            if (valid[k]) {
                int edge = (i == 0 || j == 0 || i == g->nx - 1 || j == g->ny - 1);
                int outlet = open_edge && open_edge != RP_EDGE_FACES && edge;
                d->type[k] = outlet ? RP_CELL_OUTLET : RP_CELL_ACTIVE;
                d->h0[k] = dem[k];
                continue;
            }
            if (!nodata_is_outlet) {
                d->type[k] = RP_CELL_WALL;
                d->h0[k] = 0.0;
                continue;
            }
            /* A nodata outlet stands no higher than its lowest valid
             * neighbour, so whatever reaches it can leave. */
            double m = INFINITY;
            static const int di[4] = {1, -1, 0, 0}, dj[4] = {0, 0, 1, -1};
            for (int s = 0; s < 4; s++) {
                int a = i + di[s], b = j + dj[s];
                if (a < 0 || b < 0 || a >= g->nx || b >= g->ny)
                    continue;
                size_t kn = rp_idx(g, a, b);
                if (valid[kn] && dem[kn] < m)
                    m = dem[kn];
            }
            d->type[k] = RP_CELL_OUTLET;
            d->h0[k] = isfinite(m) ? m : lowest;
        }
    faces_and_counts(d);
    return RP_OK;
}

/* The open faces and the counts of d from its types (grid.h). */
static void faces_and_counts(rp_domain *d)
{
    const rp_grid *g = &d->g;
    for (int j = 0; j < g->ny; j++)
        for (int i = 1; i < g->nx; i++)
            d->open_fx[rp_fx(g, i, j)] =
                (uint8_t)is_open_face(d->type[rp_idx(g, i - 1, j)], d->type[rp_idx(g, i, j)]);
    for (int j = 1; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++)
            d->open_fy[rp_fy(g, i, j)] =
                (uint8_t)is_open_face(d->type[rp_idx(g, i, j - 1)], d->type[rp_idx(g, i, j)]);
    d->n_active = d->n_outlet = d->n_wall = 0;
    for (size_t k = 0; k < rp_ncells(g); k++) {
        if (d->type[k] == RP_CELL_ACTIVE) d->n_active++;
        else if (d->type[k] == RP_CELL_OUTLET) d->n_outlet++;
        else d->n_wall++;
    }
}

rp_status rp_domain_window(rp_domain *w, const rp_domain *full, int i0, int j0, int nx, int ny,
                           rp_error *err)
{
    const rp_grid *G = &full->g;
    memset(w, 0, sizeof *w);
    if (i0 < 0 || j0 < 0 || nx < 1 || ny < 1 || i0 + nx > G->nx || j0 + ny > G->ny)
        return rp_fail(err, RP_ERR_INPUT, "window %d x %d at (%d, %d) outside the %d x %d grid",
                       nx, ny, i0, j0, G->nx, G->ny);
    rp_grid g = {nx, ny, G->dx, G->dy};
    w->g = g;
    size_t n = rp_ncells(&g);
    w->h0 = malloc(n * sizeof *w->h0);
    w->type = malloc(n);
    w->open_fx = calloc(rp_nfx(&g), 1);
    w->open_fy = calloc(rp_nfy(&g), 1);
    if (!w->h0 || !w->type || !w->open_fx || !w->open_fy) {
        rp_domain_free(w);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for a %d x %d window", nx, ny);
    }
    w->edge_faces = full->edge_faces;
    const int wall_w = i0 > 0, wall_e = i0 + nx < G->nx, wall_s = j0 > 0,
              wall_n = j0 + ny < G->ny;
    for (int j = 0; j < ny; j++)
        for (int i = 0; i < nx; i++) {
            size_t k = rp_idx(&g, i, j), kf = rp_idx(G, i0 + i, j0 + j);
            int inner = (wall_w && i == 0) || (wall_e && i == nx - 1) ||
                        (wall_s && j == 0) || (wall_n && j == ny - 1);
            w->type[k] = inner ? RP_CELL_WALL : full->type[kf];
            w->h0[k] = inner ? 0.0 : full->h0[kf];
        }
    faces_and_counts(w);
    if (w->n_active + w->n_outlet == 0) {
        rp_domain_free(w);
        return rp_fail(err, RP_ERR_INPUT, "window %d x %d at (%d, %d) holds no cell", nx, ny,
                       i0, j0);
    }
    return RP_OK;
}

void rp_domain_free(rp_domain *d)
{
    free(d->h0);
    free(d->type);
    free(d->open_fx);
    free(d->open_fy);
    memset(d, 0, sizeof *d);
}

void rp_domain_outlets_8(rp_domain *d, const uint8_t *valid)
{
    const rp_grid *g = &d->g;
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j);
            if (valid[k] || d->type[k] != RP_CELL_OUTLET)
                continue;
            double m = d->h0[k];
            for (int b = j - 1; b <= j + 1; b++)
                for (int a = i - 1; a <= i + 1; a++) {
                    if (a < 0 || b < 0 || a >= g->nx || b >= g->ny)
                        continue;
                    size_t kn = rp_idx(g, a, b);
                    if (valid[kn] && d->h0[kn] < m)
                        m = d->h0[kn];
                }
            d->h0[k] = m;
        }
}
