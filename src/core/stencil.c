/* stencil.c - divergence, gradient and averaging on the staggered grid.
 *
 * The formulas and the summation-by-parts identity they satisfy are in
 * stencil.h.  Fluxes are one loop over faces (Basilisk style): each face
 * value is read once; the divergence is one loop over cells.
 */
#include "repose/core/stencil.h"

void rp_stencil_div(const rp_grid *g, const double *qx, const double *qy, double *div)
{
    const double rdx = 1.0 / g->dx, rdy = 1.0 / g->dy;
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++)
            div[rp_idx(g, i, j)] = (qx[rp_fx(g, i + 1, j)] - qx[rp_fx(g, i, j)]) * rdx +
                                   (qy[rp_fy(g, i, j + 1)] - qy[rp_fy(g, i, j)]) * rdy;
}

void rp_stencil_grad(const rp_domain *d, const double *u, double *gx, double *gy)
{
    const rp_grid *g = &d->g;
    const double rdx = 1.0 / g->dx, rdy = 1.0 / g->dy;
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i <= g->nx; i++) {
            size_t f = rp_fx(g, i, j);
            gx[f] = d->open_fx[f] ? (u[rp_idx(g, i, j)] - u[rp_idx(g, i - 1, j)]) * rdx : 0.0;
        }
    for (int j = 0; j <= g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t f = rp_fy(g, i, j);
            gy[f] = d->open_fy[f] ? (u[rp_idx(g, i, j)] - u[rp_idx(g, i, j - 1)]) * rdy : 0.0;
        }
}

void rp_stencil_to_cells(const rp_grid *g, const double *qx, const double *qy, double *cx,
                         double *cy)
{
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j);
            cx[k] = 0.5 * (qx[rp_fx(g, i, j)] + qx[rp_fx(g, i + 1, j)]);
            cy[k] = 0.5 * (qy[rp_fy(g, i, j)] + qy[rp_fy(g, i, j + 1)]);
        }
}

void rp_stencil_to_faces_add(const rp_grid *g, const double *cx, const double *cy, double *fx,
                             double *fy)
{
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j);
            fx[rp_fx(g, i, j)] += 0.5 * cx[k];
            fx[rp_fx(g, i + 1, j)] += 0.5 * cx[k];
            fy[rp_fy(g, i, j)] += 0.5 * cy[k];
            fy[rp_fy(g, i, j + 1)] += 0.5 * cy[k];
        }
}

void rp_stencil_mask(const rp_domain *d, double *qx, double *qy)
{
    size_t nfx = rp_nfx(&d->g), nfy = rp_nfy(&d->g);
    for (size_t f = 0; f < nfx; f++)
        if (!d->open_fx[f])
            qx[f] = 0.0;
    for (size_t f = 0; f < nfy; f++)
        if (!d->open_fy[f])
            qy[f] = 0.0;
}

double rp_stencil_dot_cells(const rp_grid *g, const double *u, const double *v)
{
    double s = 0.0;
    size_t n = rp_ncells(g);
    for (size_t k = 0; k < n; k++)
        s += u[k] * v[k];
    return s * g->dx * g->dy;
}

double rp_stencil_dot_faces(const rp_grid *g, const double *ax, const double *ay,
                            const double *bx, const double *by)
{
    double s = 0.0;
    size_t nfx = rp_nfx(g), nfy = rp_nfy(g);
    for (size_t f = 0; f < nfx; f++)
        s += ax[f] * bx[f];
    for (size_t f = 0; f < nfy; f++)
        s += ay[f] * by[f];
    return s * g->dx * g->dy;
}
