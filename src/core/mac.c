/* mac.c - sparse patterns and line blocks of the staggered grid, shared by
 * the augmented Lagrangian solvers (repose/core/mac.h). */
#include "repose/core/mac.h"

#include <math.h>

#include "repose/core/stencil.h"

rp_status rp_mac_q_pattern(const rp_domain *d, rp_csr *m, rp_error *err)
{
    const rp_grid *g = &d->g;
    size_t nf = rp_stencil_nfaces(g);
    rp_status st = rp_csr_init(m, nf, nf * 7, err);
    for (size_t fa = 0; !st && fa < nf; fa++) {
        size_t side[2], ns = 0, k;
        if (rp_mac_edge_face(d, fa, &k, NULL)) {
            side[ns++] = k;
        } else if (rp_mac_face_open(d, fa)) {
            double delta;
            rp_mac_face_cells(g, fa, &side[0], &side[1], &delta);
            ns = 2;
        }
        for (size_t s = 0; s < ns && !st; s++) {
            if (d->type[side[s]] != RP_CELL_ACTIVE)
                continue;
            int i = (int)(side[s] % (size_t)g->nx), j = (int)(side[s] / (size_t)g->nx);
            size_t cf[4];
            double dc[4];
            rp_mac_cell_faces(g, i, j, cf, dc);
            for (int e = 0; e < 4 && !st; e++)
                if (rp_mac_face_flux(d, cf[e]))
                    st = rp_csr_push(m, cf[e], err);
        }
        if (!st)
            st = rp_csr_end_row(m, err);
    }
    return st;
}

rp_status rp_mac_h_pattern(const rp_domain *d, rp_csr *m, rp_error *err)
{
    static const int off[13][2] = {{0, 0},  {1, 0},  {-1, 0}, {0, 1},  {0, -1},
                                   {2, 0},  {-2, 0}, {0, 2},  {0, -2}, {1, 1},
                                   {1, -1}, {-1, 1}, {-1, -1}};
    const rp_grid *g = &d->g;
    rp_status st = rp_csr_init(m, rp_ncells(g), rp_ncells(g) * 13, err);
    for (int j = 0; !st && j < g->ny; j++)
        for (int i = 0; !st && i < g->nx; i++) {
            if (d->type[rp_idx(g, i, j)] == RP_CELL_ACTIVE)
                for (int o = 0; o < 13 && !st; o++) {
                    int ii = i + off[o][0], jj = j + off[o][1];
                    if (ii < 0 || jj < 0 || ii >= g->nx || jj >= g->ny)
                        continue;
                    if (d->type[rp_idx(g, ii, jj)] == RP_CELL_ACTIVE)
                        st = rp_csr_push(m, rp_idx(g, ii, jj), err);
                }
            if (!st)
                st = rp_csr_end_row(m, err);
        }
    return st;
}

void rp_mac_q_bounds_lines(const rp_domain *d, double *qlo, double *qhi, size_t *start,
                           size_t *idx, uint8_t *member, rp_lines *lines)
{
    const rp_grid *g = &d->g;
    const uint8_t *type = d->type;
    size_t nf = rp_stencil_nfaces(g), nfx = rp_nfx(g), nl = 0, ni = 0;
    for (size_t fa = 0; fa < nf; fa++) {
        qlo[fa] = -INFINITY;
        qhi[fa] = INFINITY;
        member[fa] = 0;
        double outward;
        if (rp_mac_edge_face(d, fa, NULL, &outward)) { /* out through the DEM's edge */
            if (outward > 0.0)
                qlo[fa] = 0.0;
            else
                qhi[fa] = 0.0;
            continue;
        }
        if (!rp_mac_face_open(d, fa)) {
            qlo[fa] = qhi[fa] = 0.0;
            continue;
        }
        size_t L, R;
        double delta;
        rp_mac_face_cells(g, fa, &L, &R, &delta);
        if (type[R] == RP_CELL_OUTLET)
            qlo[fa] = 0.0;
        if (type[L] == RP_CELL_OUTLET)
            qhi[fa] = 0.0;
        member[fa] = type[L] == RP_CELL_ACTIVE && type[R] == RP_CELL_ACTIVE;
    }
    start[0] = 0;
    for (int pass = 0; pass < 2; pass++) {
        int nlines = pass == 0 ? g->ny : g->nx;
        int len = pass == 0 ? g->nx + 1 : g->ny + 1;
        for (int l = 0; l < nlines; l++) {
            size_t run = 0;
            for (int p = 0; p <= len; p++) {
                size_t fa = 0;
                int in = 0;
                if (p < len) {
                    fa = pass == 0 ? rp_fx(g, p, l) : nfx + rp_fy(g, l, p);
                    in = member[fa];
                }
                if (in) {
                    idx[ni++] = fa;
                    run++;
                } else if (run) {
                    start[++nl] = ni;
                    run = 0;
                }
            }
        }
    }
    lines->n_lines = nl;
    lines->start = start;
    lines->idx = idx;
    lines->member = member;
}

int rp_mac_add_outer(rp_csr *m, int n, const size_t *idx, const double *c, double w)
{
    int miss = 0;
    for (int r = 0; r < n; r++)
        for (int s = 0; s < n; s++)
            miss |= rp_csr_add(m, idx[r], idx[s], w * c[r] * c[s]);
    return miss;
}

void rp_mac_mask(const rp_domain *d, double *q)
{
    size_t nf = rp_stencil_nfaces(&d->g);
    for (size_t fa = 0; fa < nf; fa++)
        if (!rp_mac_face_flux(d, fa))
            q[fa] = 0.0;
}

void rp_mac_push_term(size_t *idx, double *c, int *n, size_t cell, double v)
{
    for (int s = 0; s < *n; s++)
        if (idx[s] == cell) {
            c[s] += v;
            return;
        }
    idx[*n] = cell;
    c[*n] = v;
    (*n)++;
}

double rp_mac_volume_out(const rp_domain *d, const double *q, const double *w, double dt)
{
    const rp_grid *g = &d->g;
    size_t nf = rp_stencil_nfaces(g), nfx = rp_nfx(g);
    double v = 0.0;
    for (size_t fa = 0; fa < nf; fa++) {
        double outward;
        if (rp_mac_edge_face(d, fa, NULL, &outward)) {
            v += outward * q[fa] * (fa < nfx ? g->dy : g->dx) * dt;
            continue;
        }
        if (!rp_mac_face_open(d, fa))
            continue;
        size_t L, R;
        double delta;
        rp_mac_face_cells(g, fa, &L, &R, &delta);
        double len = fa < nfx ? g->dy : g->dx;
        if (d->type[R] == RP_CELL_OUTLET && d->type[L] == RP_CELL_ACTIVE)
            v += q[fa] * len * dt;
        else if (d->type[L] == RP_CELL_OUTLET && d->type[R] == RP_CELL_ACTIVE)
            v -= q[fa] * len * dt;
    }
    for (size_t k = 0; k < rp_ncells(g); k++)
        if (d->type[k] == RP_CELL_OUTLET)
            v += w[k] * g->dx * g->dy * dt;
    return v;
}

rp_status rp_mac_step_input(const rp_domain *d, const char *who, double dt, const double *h_prev,
                            const double *w, double *wout, double *f, double *qin, rp_error *err)
{
    const rp_grid *g = &d->g;
    if (!(dt > 0.0 && isfinite(dt)))
        return rp_fail(err, RP_ERR_INTERNAL, "%s step: time step %g s is not > 0", who, dt);
    *qin = 0.0;
    for (size_t k = 0; k < rp_ncells(g); k++) {
        if (d->type[k] == RP_CELL_WALL) {
            wout[k] = f[k] = 0.0;
            continue;
        }
        if (!isfinite(h_prev[k]) || !isfinite(w[k]) || w[k] < 0.0)
            return rp_fail(err, RP_ERR_INPUT,
                           "%s step: cell (%zu, %zu): h_prev %g m, input rate %g m/s (need "
                           "finite, rate >= 0)", who, k % (size_t)g->nx, k / (size_t)g->nx,
                           h_prev[k], w[k]);
        wout[k] = w[k];
        f[k] = d->type[k] == RP_CELL_ACTIVE ? h_prev[k] + w[k] * dt : d->h0[k];
        *qin += w[k] * g->dx * g->dy;
    }
    return RP_OK;
}
