/* direct.c - the exact water step (gamma = 0): fill and spill.
 *
 * Why this is the minimizer of (10)-(17) at gamma = 0.  With no friction
 * the functional of one step is, up to a constant (docs/MATH.md section 1),
 *     Phi = (1/(2 dt)) sum_k h_k^2 dx dy,     h = f - dt div q,
 * to be minimized under h >= h0 (16), the downhill constraints
 * q.grad h <= 0 (12 with gamma = 0, zeta >= 0) and q x grad h = 0 (13),
 * and no flux across closed faces (15).  (12)-(13) let material move only
 * down the final surface, along its steepest descent; so a unit of new
 * water can only end in the basin its descent path leads to (it cannot
 * tunnel under a ridge, docs/MATH.md 3.1).  Inside one basin, sum h^2 at fixed
 * volume is least when h is as even as h >= h0 allows: a flat lake at
 * the level H with sum (H - h0)^+ = volume (an obstacle problem whose
 * solution is the flat water table).  A lake whose level reaches its
 * lowest sill cannot rise further without its surface sloping down over
 * the sill, where (12)-(13) then let, and energy makes, the excess run on
 * into the next basin; at an OUTLET it leaves (h = h0 there).  Repeating
 * that until no water is left above a sill is fill and spill, computed
 * here exactly (to round-off) for any dt.  The step therefore needs no
 * friction variables, no multipliers and no iteration to a tolerance.
 *
 * The discrete choices, on the five-point stencil (4 neighbours):
 *   - water on a cell with lower open neighbours moves to them in
 *     proportion to slope times face length, (h_c - h_n)/d * L: this is
 *     q = -m grad h face by face with one m >= 0 per cell, so q is along
 *     the steepest descent of a plane and never runs uphill;
 *   - a cell without a lower neighbour is a sink; a sink floods by a
 *     priority flood (lowest rim cell first, ties by insertion order,
 *     pq.h) raising a flat water table until its volume is used up or
 *     the rim cell popped is lower than the table (the sill is passed:
 *     spill there) or is an OUTLET (leave);
 *   - regions at exactly the same height (lakes, DEM flats) join a flood
 *     at no cost, which is how lakes merge and flats drain.
 * The flux of a step is needed only for outputs; rp_direct_flux derives it
 * from mass conservation over the final surface (see there).
 */
#include "repose/solve/direct.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "repose/core/pq.h"

struct rp_direct {
    const rp_domain *d;
    double *excess;     /* m^3 waiting to move, per cell */
    uint32_t *stamp;    /* flood visit marks */
    uint32_t epoch;
    uint8_t *queued;    /* in the routing heap */
    size_t *members;    /* cells of the current flood */
    size_t *sinks;
    size_t n_sinks;
    uint8_t *is_sink;
    rp_pq pq, heap;
    size_t *parent;     /* the member that reached a cell in a flood */
    /* What the last step moved, for rp_direct_flux: */
    double *vol_fx, *vol_fy; /* m^3 through each face, positive east/north */
    double *bal;        /* per flooded cell: water in minus rise minus spill, m^3 */
    uint8_t *flooded;   /* cell was a member of a flood in the step */
    int32_t *group;     /* position within a flooded region, -1 otherwise */
    double *cg[5];      /* CG vectors over a region */
};

/* The open 4-neighbours of cell k.  For each: the neighbour, its face, the
 * axis (0 = x, 1 = y), +1 when flow from k to it runs in the positive axis
 * direction, the centre distance and the face length. */
typedef struct {
    size_t nb, face;
    int axis, sign;
    double dist, len;
} nbr;

static int neighbours(const rp_domain *d, size_t k, nbr out[4])
{
    const rp_grid *g = &d->g;
    int i = (int)(k % (size_t)g->nx), j = (int)(k / (size_t)g->nx);
    int n = 0;
    if (i + 1 < g->nx && d->open_fx[rp_fx(g, i + 1, j)])
        out[n++] = (nbr){k + 1, rp_fx(g, i + 1, j), 0, +1, g->dx, g->dy};
    if (i > 0 && d->open_fx[rp_fx(g, i, j)])
        out[n++] = (nbr){k - 1, rp_fx(g, i, j), 0, -1, g->dx, g->dy};
    if (j + 1 < g->ny && d->open_fy[rp_fy(g, i, j + 1)])
        out[n++] = (nbr){k + (size_t)g->nx, rp_fy(g, i, j + 1), 1, +1, g->dy, g->dx};
    if (j > 0 && d->open_fy[rp_fy(g, i, j)])
        out[n++] = (nbr){k - (size_t)g->nx, rp_fy(g, i, j), 1, -1, g->dy, g->dx};
    return n;
}

/* Receivers of cell k on surface h: lower open neighbours, and OUTLET
 * neighbours no higher than k.  Weights are slope times face length;
 * when every receiver is level with k (an outlet at the same height) they
 * share equally.  Returns the number of receivers. */
static int receivers(const rp_domain *d, const double *h, size_t k, nbr nb[4],
                     double wgt[4], double *wsum)
{
    nbr all[4];
    int n = neighbours(d, k, all), m = 0;
    double s = 0.0;
    for (int a = 0; a < n; a++) {
        size_t o = all[a].nb;
        int lower = d->type[o] == RP_CELL_OUTLET ? h[o] <= h[k] : h[o] < h[k];
        if (!lower)
            continue;
        nb[m] = all[a];
        wgt[m] = (h[k] - h[o]) / all[a].dist * all[a].len;
        s += wgt[m];
        m++;
    }
    if (m > 0 && !(s > 0.0)) {
        for (int a = 0; a < m; a++)
            wgt[a] = 1.0;
        s = m;
    }
    *wsum = s;
    return m;
}

rp_status rp_direct_create(rp_direct **out, const rp_domain *d, rp_error *err)
{
    size_t n = rp_ncells(&d->g);
    rp_direct *w = calloc(1, sizeof *w);
    if (!w)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the direct solver");
    w->d = d;
    w->excess = calloc(n, sizeof *w->excess);
    w->stamp = calloc(n, sizeof *w->stamp);
    w->queued = calloc(n, 1);
    w->is_sink = calloc(n, 1);
    w->members = malloc(n * sizeof *w->members);
    w->sinks = malloc(n * sizeof *w->sinks);
    w->parent = malloc(n * sizeof *w->parent);
    w->vol_fx = calloc(rp_nfx(&d->g), sizeof *w->vol_fx);
    w->vol_fy = calloc(rp_nfy(&d->g), sizeof *w->vol_fy);
    w->bal = calloc(n, sizeof *w->bal);
    w->flooded = calloc(n, 1);
    w->group = malloc(n * sizeof *w->group);
    int ok = w->excess && w->stamp && w->queued && w->is_sink && w->members &&
             w->sinks && w->parent && w->vol_fx && w->vol_fy && w->bal && w->flooded &&
             w->group;
    for (int v = 0; v < 5; v++) {
        w->cg[v] = malloc(n * sizeof(double));
        ok = ok && w->cg[v];
    }
    rp_pq_init(&w->pq);
    rp_pq_init(&w->heap);
    if (!ok) {
        rp_direct_free(w);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the direct solver (%zu cells)", n);
    }
    for (size_t k = 0; k < n; k++)
        w->group[k] = -1;
    *out = w;
    return RP_OK;
}

void rp_direct_free(rp_direct *w)
{
    if (!w)
        return;
    free(w->excess);
    free(w->stamp);
    free(w->queued);
    free(w->is_sink);
    free(w->members);
    free(w->sinks);
    free(w->parent);
    free(w->vol_fx);
    free(w->vol_fy);
    free(w->bal);
    free(w->flooded);
    free(w->group);
    for (int v = 0; v < 5; v++)
        free(w->cg[v]);
    rp_pq_free(&w->pq);
    rp_pq_free(&w->heap);
    free(w);
}

/* Record volume v (m^3) moving from a cell through face e. */
static void record(rp_direct *w, const nbr *e, double v)
{
    if (e->axis == 0)
        w->vol_fx[e->face] += e->sign * v;
    else
        w->vol_fy[e->face] += e->sign * v;
}

/* Put cell c in the routing heap (highest first) unless it is there. */
static int queue_for_routing(rp_direct *w, const double *h, size_t c)
{
    if (w->queued[c])
        return 0;
    w->queued[c] = 1;
    return rp_pq_push(&w->heap, -h[c], c);
}

/* Move all excess downhill (highest cell first, so that a cell passes on
 * everything it received) until it sits on sinks or has left. */
static rp_status route(rp_direct *w, const double *h, double *out_m3, rp_error *err)
{
    const rp_domain *d = w->d;
    rp_pq *hp = &w->heap;
    while (!rp_pq_empty(hp)) {
        size_t c = rp_pq_pop(hp).cell;
        w->queued[c] = 0;
        double e = w->excess[c];
        if (!(e > 0.0))
            continue;
        nbr nb[4];
        double wg[4], ws;
        int m = receivers(d, h, c, nb, wg, &ws);
        if (m == 0) {
            if (!w->is_sink[c]) {
                w->is_sink[c] = 1;
                w->sinks[w->n_sinks++] = c;
            }
            continue;
        }
        w->excess[c] = 0.0;
        for (int a = 0; a < m; a++) {
            size_t o = nb[a].nb;
            double share = e * (wg[a] / ws);
            record(w, &nb[a], share);
            if (d->type[o] == RP_CELL_OUTLET) {
                *out_m3 += share;
                continue;
            }
            w->excess[o] += share;
            if (queue_for_routing(w, h, o))
                return rp_fail(err, RP_ERR_INTERNAL, "out of memory routing water");
        }
    }
    return RP_OK;
}


/* Raise the members of a flood to `level`, charging each rise to its
 * cell's balance. */
static void settle(rp_direct *w, double *h, size_t n, double level)
{
    const double area = w->d->g.dx * w->d->g.dy;
    for (size_t a = 0; a < n; a++) {
        size_t m = w->members[a];
        w->bal[m] -= (level - h[m]) * area;
        h[m] = level;
    }
}

/* The face between neighbouring cells a and b, as seen from a. */
static nbr face_between(const rp_domain *d, size_t a, size_t b)
{
    nbr nb[4];
    int m = neighbours(d, a, nb);
    for (int t = 0; t < m; t++)
        if (nb[t].nb == b)
            return nb[t];
    return nb[0]; /* unreachable: b was pushed as a neighbour of a */
}

/* Flood from sink s with the excess it holds (see the header comment).
 * Cells of the flood are set to the final level.  The volume that passes
 * the sill is put on the cell beyond it (queued for routing) or, at an
 * OUTLET, added to *out_m3.  What enters, rises and leaves is recorded
 * per cell (bal) and per face (vol_f*) for rp_direct_flux. */
static rp_status flood(rp_direct *w, double *h, size_t s, double *out_m3, rp_error *err)
{
    const rp_domain *d = w->d;
    const double area = d->g.dx * d->g.dy;
    rp_pq *pq = &w->pq;
    /* e: the whole volume of the flood.  cost(H) = (n (H - href) - sum) A
     * is what raising every member from its height to H takes, so it is
     * compared with e as a whole, never decremented step by step. */
    double e = w->excess[s];
    w->excess[s] = 0.0;
    if (!(e > 0.0))
        return RP_OK;
    w->bal[s] += e;
    if (++w->epoch == 0) {
        memset(w->stamp, 0, rp_ncells(&d->g) * sizeof *w->stamp);
        w->epoch = 1;
    }
    rp_pq_clear(pq);
    const double href = h[s];
    double level = h[s], sum = 0.0; /* sum over members of (h - href) */
    size_t n = 0;
    w->stamp[s] = w->epoch;
    w->parent[s] = s;
    if (rp_pq_push(pq, h[s], s))
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory flooding a lake");
    while (!rp_pq_empty(pq)) {
        rp_pq_item it = rp_pq_pop(pq);
        size_t c = it.cell;
        double hc = h[c];
        int outlet = d->type[c] == RP_CELL_OUTLET;
        if (outlet || hc < level) {
            /* A way out: an outlet, or a cell beyond the sill. */
            double target = hc > level ? hc : level;
            double cost = ((double)n * (target - href) - sum) * area;
            if (cost >= e) {
                settle(w, h, n, href + (e / area + sum) / (double)n);
                return RP_OK;
            }
            settle(w, h, n, target);
            e -= cost; /* what passes the sill */
            size_t p = w->parent[c];
            nbr f = face_between(d, p, c);
            record(w, &f, e);
            w->bal[p] -= e;
            if (outlet) {
                *out_m3 += e;
            } else {
                w->excess[c] += e;
                if (queue_for_routing(w, h, c))
                    return rp_fail(err, RP_ERR_INTERNAL, "out of memory routing water");
            }
            return RP_OK;
        }
        if (n > 0) {
            double cost = ((double)n * (hc - href) - sum) * area;
            if (cost >= e) {
                settle(w, h, n, href + (e / area + sum) / (double)n);
                return RP_OK;
            }
        }
        level = hc;
        w->members[n++] = c;
        w->flooded[c] = 1;
        sum += hc - href;
        /* water already waiting there joins the flood */
        e += w->excess[c];
        w->bal[c] += w->excess[c];
        w->excess[c] = 0.0;
        nbr nb[4];
        int m = neighbours(d, c, nb);
        for (int a = 0; a < m; a++) {
            size_t o = nb[a].nb;
            if (w->stamp[o] == w->epoch)
                continue;
            w->stamp[o] = w->epoch;
            w->parent[o] = c;
            if (rp_pq_push(pq, h[o], o))
                return rp_fail(err, RP_ERR_INTERNAL, "out of memory flooding a lake");
        }
    }
    /* No way out: a closed domain fills as one lake. */
    settle(w, h, n, href + (e / area + sum) / (double)n);
    return RP_OK;
}

rp_status rp_direct_step(rp_direct *w, double *h, const double *input_m3,
                         double *out_m3, rp_error *err)
{
    const rp_domain *d = w->d;
    size_t n = rp_ncells(&d->g);
    rp_status st = RP_OK;
    *out_m3 = 0.0;
    rp_pq_clear(&w->heap);
    memset(w->vol_fx, 0, rp_nfx(&d->g) * sizeof *w->vol_fx);
    memset(w->vol_fy, 0, rp_nfy(&d->g) * sizeof *w->vol_fy);
    memset(w->flooded, 0, n);
    for (size_t k = 0; k < n; k++) {
        w->bal[k] = 0.0;
        w->excess[k] = 0.0;
        w->queued[k] = 0;
        w->is_sink[k] = 0;
        if (!(input_m3[k] > 0.0) || d->type[k] == RP_CELL_WALL)
            continue;
        if (d->type[k] == RP_CELL_OUTLET) {
            *out_m3 += input_m3[k];
            continue;
        }
        w->excess[k] = input_m3[k];
        w->queued[k] = 1;
        if (rp_pq_push(&w->heap, -h[k], k))
            return rp_fail(err, RP_ERR_INTERNAL, "out of memory routing water");
    }
    /* Each round moves water to sinks, then floods each sink once; a
     * flood either uses its water up or passes it over a sill, strictly
     * downhill of the lake it leaves.  The bound guards against a bug
     * turning into a hang; it is far above what fill and spill needs. */
    size_t max_rounds = 4 * n + 64;
    for (size_t round = 0;; round++) {
        if (round > max_rounds)
            return rp_fail(err, RP_ERR_INTERNAL,
                           "direct step: fill and spill did not settle after %zu rounds", round);
        w->n_sinks = 0;
        if ((st = route(w, h, out_m3, err)) != RP_OK)
            return st;
        if (w->n_sinks == 0)
            break;
        size_t ns = w->n_sinks;
        for (size_t a = 0; a < ns; a++) {
            size_t s = w->sinks[a];
            w->is_sink[s] = 0;
            if ((st = flood(w, h, s, out_m3, err)) != RP_OK)
                return st;
        }
        if (rp_pq_empty(&w->heap))
            break;
    }
    return RP_OK;
}

/* ---- the flux of a step ----
 *
 * The step recorded what it moved: the volume through every face on the
 * way downhill (slope-weighted, so q = -m grad h face by face) and over
 * every sill, and for each cell of a flood its balance b_k = water that
 * entered the flood there - its rise - what spilled from it.  Dividing by
 * dt gives the flux outside the lakes.  Inside each flooded region (a
 * 4-connected set of cells flooded in the step; its balances sum to zero)
 * the face fluxes F that carry the balances are taken of least norm:
 * minimize sum F_f^2 d_f / L_f subject to sum_out F - sum_in F = b_k/dt,
 * whose optimality conditions make F_f = (L_f/d_f)(phi_a - phi_b) for a
 * potential phi solving a Neumann graph Laplacian, by conjugate gradients.
 * A gradient field has no swirl: the role the r4 penalty plays in the
 * paper, taken to its limit.  So dt div q = f - h holds cell by cell. */

/* Least-norm flux inside region cells mem[0..m) with balances b (m^3/s,
 * by position in mem); w->group holds the positions. */
static rp_status region_flux(rp_direct *w, const size_t *mem, size_t m, double *b,
                             double *qx, double *qy, rp_error *err)
{
    const rp_domain *d = w->d;
    double *phi = w->cg[0], *r = w->cg[1], *p = w->cg[2], *ap = w->cg[3];
    double mean = 0.0, bnorm = 0.0;
    for (size_t a = 0; a < m; a++)
        mean += b[a];
    mean /= (double)m; /* round-off only: each flood balances */
    for (size_t a = 0; a < m; a++) {
        b[a] -= mean;
        bnorm += b[a] * b[a];
        phi[a] = 0.0;
        r[a] = b[a];
        p[a] = b[a];
    }
    bnorm = sqrt(bnorm);
    double rr = bnorm * bnorm;
    size_t maxit = 20 * m + 100;
    for (size_t it = 0; it < maxit && rr > 0.0 && sqrt(rr) > 1e-13 * bnorm; it++) {
        double pap = 0.0;
        for (size_t a = 0; a < m; a++) {
            nbr nb[4];
            int k = neighbours(d, mem[a], nb);
            double acc = 0.0;
            for (int t = 0; t < k; t++) {
                int32_t gb = w->group[nb[t].nb];
                if (gb >= 0)
                    acc += nb[t].len / nb[t].dist * (p[a] - p[gb]);
            }
            ap[a] = acc;
            pap += p[a] * acc;
        }
        if (!(pap > 0.0))
            break;
        double alpha = rr / pap, rr_new = 0.0;
        for (size_t a = 0; a < m; a++) {
            phi[a] += alpha * p[a];
            r[a] -= alpha * ap[a];
            rr_new += r[a] * r[a];
        }
        double beta = rr_new / rr;
        rr = rr_new;
        for (size_t a = 0; a < m; a++)
            p[a] = r[a] + beta * p[a];
    }
    if (!isfinite(rr))
        return rp_fail(err, RP_ERR_NUMERIC, "direct flux: the lake flux solve gave NaN");
    for (size_t a = 0; a < m; a++) {
        nbr nb[4];
        int k = neighbours(d, mem[a], nb);
        for (int t = 0; t < k; t++) {
            int32_t gb = w->group[nb[t].nb];
            if (gb < 0 || (size_t)gb <= a)
                continue; /* each internal face once */
            double f = nb[t].len / nb[t].dist * (phi[a] - phi[gb]) / nb[t].len;
            if (nb[t].axis == 0)
                qx[nb[t].face] += nb[t].sign * f;
            else
                qy[nb[t].face] += nb[t].sign * f;
        }
    }
    return RP_OK;
}

rp_status rp_direct_flux(rp_direct *w, double dt_s, double *qx, double *qy, rp_error *err)
{
    const rp_domain *d = w->d;
    const rp_grid *g = &d->g;
    size_t n = rp_ncells(g);
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i <= g->nx; i++) {
            size_t f = rp_fx(g, i, j);
            qx[f] = w->vol_fx[f] / (g->dy * dt_s);
        }
    for (int j = 0; j <= g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t f = rp_fy(g, i, j);
            qy[f] = w->vol_fy[f] / (g->dx * dt_s);
        }
    uint8_t *seen = w->queued; /* reused as a visited mark */
    memset(seen, 0, n);
    size_t *mem = w->sinks;    /* reused: the region's cells */
    double *b = w->cg[4];
    for (size_t k0 = 0; k0 < n; k0++) {
        if (!w->flooded[k0] || seen[k0])
            continue;
        size_t m = 0;
        mem[m++] = k0;
        seen[k0] = 1;
        for (size_t a = 0; a < m; a++) {
            nbr nb[4];
            int c = neighbours(d, mem[a], nb);
            for (int t = 0; t < c; t++) {
                size_t x = nb[t].nb;
                if (w->flooded[x] && !seen[x]) {
                    seen[x] = 1;
                    mem[m++] = x;
                }
            }
        }
        for (size_t a = 0; a < m; a++) {
            w->group[mem[a]] = (int32_t)a;
            b[a] = w->bal[mem[a]] / dt_s;
        }
        rp_status st = m > 1 ? region_flux(w, mem, m, b, qx, qy, err) : RP_OK;
        for (size_t a = 0; a < m; a++)
            w->group[mem[a]] = -1;
        if (st != RP_OK)
            return st;
    }
    return RP_OK;
}
