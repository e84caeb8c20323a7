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
 * The discrete choices, on the stencil of the job (4 or 8 neighbours,
 * direct.h):
 *   - water on a cell with lower open neighbours moves to them in
 *     proportion to slope times face width, (h_c - h_n)/d * L (routing
 *     proportional: q = -m grad h face by face with one m >= 0 per cell,
 *     so q never runs uphill), or all to the steepest (routing steepest);
 *     face widths: the face length on the 4-stencil; on the 8-stencil the
 *     contour lengths of Quinn et al. (1991, Hydrol. Process. 5), half a
 *     face length to a face neighbour and a quarter of the diagonal to a
 *     corner one;
 *   - dry land is routed in one pass over its cells sorted by height,
 *     highest first (sorted once, at create: a cell gives only to lower
 *     cells, which come later); what the pass cannot settle (water leaving
 *     a lake over its edge, water spilled over a sill) goes through a
 *     binary heap, highest first, as every later round does;
 *   - a cell without a lower neighbour is a sink; a sink floods: the flat
 *     around it (cells at exactly its level, joined at no cost) is taken
 *     whole, with the water waiting on it, breadth first; then the lowest
 *     rim cell (pq.h: ties by insertion order) raises the level, until
 *     the volume is used up, or a rim cell lower than the level is found
 *     (the sill is passed: the rest spills there, into the lowest such
 *     cell, after the whole flat at that level has joined), or an OUTLET
 *     is reached (the rest leaves);
 *   - regions at exactly the same height (lakes, DEM flats) join a flood
 *     at no cost, which is how lakes merge and flats drain.
 * The flux of a step is needed only for outputs; rp_direct_flux derives it
 * from mass conservation over the final surface (see there).
 *
 * Memory (bytes per cell, kept between steps): excess 8, the height order
 * 4, flood stamps 4, flags 1; with the flux, face volumes 16 and lake
 * balances 8.  Flood members and sinks are grown as needed.
 */
#include "repose/solve/direct.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "repose/core/pq.h"
#include "repose/core/region_mg.h"

enum {
    F_QUEUED = 1,  /* in the routing heap */
    F_SINK = 2,    /* in the sink list */
    F_FLOODED = 4, /* a member of some flood in this step (bal valid) */
    F_MEMBER = 8,  /* a member of the flood in progress */
    F_SEEN = 16    /* rp_direct_flux: placed in a region */
};

/* Cancel checks: every CHECK_EVERY cells of a long loop (65536 cells take
 * well under a millisecond). */
#define CHECK_EVERY 65536u

struct rp_direct {
    const rp_domain *d;
    rp_direct_opts o;
    int nconn;
    ptrdiff_t off[8];   /* grid offset of direction s (region_mg.h order) */
    double dist[8];     /* centre distance */
    double wfac[8];     /* face width / centre distance: the proportional weight per unit drop */
    double *excess;     /* m^3 waiting to move, per cell; 0 between steps */
    uint32_t *order;    /* ACTIVE cells by h0, highest first, ties by index */
    size_t n_order;
    uint32_t *mark;     /* flood visit stamps; the region map in rp_direct_flux */
    uint32_t epoch;
    uint8_t *flags;
    uint32_t *members;  /* the flood in progress; the region in rp_direct_flux */
    size_t cap_members;
    uint32_t *sinks;
    size_t n_sinks, cap_sinks;
    uint32_t *fifo;     /* a flood's cells found at its level */
    size_t cap_fifo;
    rp_pq pq, heap;
    const double *last_h; /* the surface of the last step, for rp_direct_flux */
    /* What the last step moved, for rp_direct_flux (NULL when o.flux = 0): */
    double *vol_fx, *vol_fy; /* m^3 through each face, positive east/north */
    double *bal;        /* per flooded cell: water in minus rise minus spill, m^3 */
    double *phi;        /* rp_direct_flux scratch */
    uint8_t *pdir;
    size_t cap_scratch;
};

void rp_direct_opts_default(rp_direct_opts *o)
{
    o->connectivity = 4;
    o->routing = RP_ROUTE_PROPORTIONAL;
    o->flux = 1;
    o->cancel = NULL;
}

static int cancelled(const rp_direct *w)
{
    return w->o.cancel && *w->o.cancel;
}

static rp_status interrupted(rp_error *err)
{
    return rp_fail(err, RP_ERR_INTERRUPTED, "direct step interrupted");
}

/* ---- the stencil ---- */

typedef struct {
    uint32_t nb;
    int s; /* direction from the cell, region_mg.h order */
} nbr;

/* The open neighbours of cell k: face neighbours across open faces
 * (grid.h), and on the 8-stencil corner neighbours that are not WALL,
 * where the corner is not shut by two WALLs. */
static int neighbours(const rp_direct *w, uint32_t k, nbr out[8])
{
    const rp_domain *d = w->d;
    const rp_grid *g = &d->g;
    int i = (int)(k % (uint32_t)g->nx), j = (int)(k / (uint32_t)g->nx);
    int n = 0;
    if (i + 1 < g->nx && d->open_fx[rp_fx(g, i + 1, j)])
        out[n++] = (nbr){k + 1, 0};
    if (i > 0 && d->open_fx[rp_fx(g, i, j)])
        out[n++] = (nbr){k - 1, 1};
    if (j + 1 < g->ny && d->open_fy[rp_fy(g, i, j + 1)])
        out[n++] = (nbr){k + (uint32_t)g->nx, 2};
    if (j > 0 && d->open_fy[rp_fy(g, i, j)])
        out[n++] = (nbr){k - (uint32_t)g->nx, 3};
    if (w->nconn == 4)
        return n;
    for (int s = 4; s < 8; s++) {
        int a = i + RP_RMG_DI[s], b = j + RP_RMG_DJ[s];
        if (a < 0 || b < 0 || a >= g->nx || b >= g->ny)
            continue;
        uint32_t o = (uint32_t)((ptrdiff_t)k + w->off[s]);
        if (d->type[o] == RP_CELL_WALL || (d->type[k] == RP_CELL_OUTLET &&
                                           d->type[o] == RP_CELL_OUTLET))
            continue;
        if (d->type[rp_idx(g, a, j)] == RP_CELL_WALL && d->type[rp_idx(g, i, b)] == RP_CELL_WALL)
            continue;
        out[n++] = (nbr){o, s};
    }
    return n;
}

/* Add transfer v from cell k in direction s to the face arrays ax (x-faces,
 * scaled by sx) and ay (y-faces, by sy); a corner transfer goes half along
 * each L-shaped path (all along one when the other side cell is a WALL). */
static void add_transfer(const rp_domain *d, double *ax, double *ay, double sx, double sy,
                         uint32_t k, int s, double v)
{
    const rp_grid *g = &d->g;
    int i = (int)(k % (uint32_t)g->nx), j = (int)(k / (uint32_t)g->nx);
    switch (s) {
    case 0: ax[rp_fx(g, i + 1, j)] += sx * v; return;
    case 1: ax[rp_fx(g, i, j)] -= sx * v; return;
    case 2: ay[rp_fy(g, i, j + 1)] += sy * v; return;
    case 3: ay[rp_fy(g, i, j)] -= sy * v; return;
    }
    int di = RP_RMG_DI[s], dj = RP_RMG_DJ[s];
    int wall1 = d->type[rp_idx(g, i + di, j)] == RP_CELL_WALL;
    int wall2 = d->type[rp_idx(g, i, j + dj)] == RP_CELL_WALL;
    double v1 = wall1 ? 0.0 : wall2 ? v : 0.5 * v, v2 = v - v1;
    /* path 1: along x to (i + di, j), then along y */
    ax[rp_fx(g, di > 0 ? i + 1 : i, j)] += di * sx * v1;
    ay[rp_fy(g, i + di, dj > 0 ? j + 1 : j)] += dj * sy * v1;
    /* path 2: along y to (i, j + dj), then along x */
    ay[rp_fy(g, i, dj > 0 ? j + 1 : j)] += dj * sy * v2;
    ax[rp_fx(g, di > 0 ? i + 1 : i, j + dj)] += di * sx * v2;
}

/* Record volume v (m^3) moving from cell k in direction s. */
static inline void record(rp_direct *w, uint32_t k, int s, double v)
{
    if (w->vol_fx)
        add_transfer(w->d, w->vol_fx, w->vol_fy, 1.0, 1.0, k, s, v);
}

/* Receivers of cell k on surface h: lower open neighbours, and OUTLET
 * neighbours no higher than k.  Proportional weights are slope times face
 * width; when every receiver is level with k (an outlet at the same
 * height) they share equally.  Steepest keeps the one of largest drop per
 * distance (the first among equals) with weight 1.  Returns the number of
 * receivers. */
static int receivers(const rp_direct *w, const double *h, uint32_t k, nbr nb[8],
                     double wgt[8], double *wsum)
{
    const rp_domain *d = w->d;
    nbr all[8];
    int n = neighbours(w, k, all), m = 0;
    double s = 0.0, hk = h[k];
    for (int a = 0; a < n; a++) {
        uint32_t o = all[a].nb;
        int lower = d->type[o] == RP_CELL_OUTLET ? h[o] <= hk : h[o] < hk;
        if (!lower)
            continue;
        nb[m] = all[a];
        wgt[m] = (hk - h[o]) * w->wfac[all[a].s];
        s += wgt[m];
        m++;
    }
    if (m > 0 && w->o.routing == RP_ROUTE_STEEPEST) {
        int best = 0;
        double bs = -1.0;
        for (int a = 0; a < m; a++) {
            double slope = (hk - h[nb[a].nb]) / w->dist[nb[a].s];
            if (slope > bs) {
                bs = slope;
                best = a;
            }
        }
        nb[0] = nb[best];
        wgt[0] = 1.0;
        *wsum = 1.0;
        return 1;
    }
    if (m > 0 && !(s > 0.0)) {
        for (int a = 0; a < m; a++)
            wgt[a] = 1.0;
        s = m;
    }
    *wsum = s;
    return m;
}

/* ---- create ---- */

/* The IEEE bits of x as an unsigned key in the order of x (-0 as +0). */
static inline uint64_t sortable(double x)
{
    uint64_t u;
    x += 0.0;
    memcpy(&u, &x, sizeof u);
    return (u >> 63) ? ~u : u | 0x8000000000000000ull;
}

/* The ACTIVE cells sorted by h0, highest first, ties by index (a stable
 * least-significant-digit radix sort on the IEEE bits of -h0, 16 bits a
 * pass, skipping passes where every key has the same digit). */
static int sort_by_height(rp_direct *w)
{
    const rp_domain *d = w->d;
    size_t n = rp_ncells(&d->g), m = 0;
    for (size_t k = 0; k < n; k++)
        m += d->type[k] == RP_CELL_ACTIVE;
    w->n_order = m;
    w->order = malloc((m ? m : 1) * sizeof *w->order);
    uint32_t *tmp = malloc((m ? m : 1) * sizeof *tmp);
    size_t *count = malloc(65536 * sizeof *count);
    if (!w->order || !tmp || !count) {
        free(tmp);
        free(count);
        return -1;
    }
    for (size_t k = 0, a = 0; k < n; k++)
        if (d->type[k] == RP_CELL_ACTIVE)
            w->order[a++] = (uint32_t)k;
    uint32_t *src = w->order, *dst = tmp;
    for (int pass = 0; pass < 4; pass++) {
        int shift = 16 * pass;
        memset(count, 0, 65536 * sizeof *count);
        for (size_t a = 0; a < m; a++) {
            count[(sortable(-d->h0[src[a]]) >> shift) & 0xffff]++;
        }
        int trivial = 0;
        for (size_t b = 0; b < 65536; b++)
            if (count[b] == m)
                trivial = 1;
        if (trivial)
            continue;
        size_t acc = 0;
        for (size_t b = 0; b < 65536; b++) {
            size_t c = count[b];
            count[b] = acc;
            acc += c;
        }
        for (size_t a = 0; a < m; a++) {
            dst[count[(sortable(-d->h0[src[a]]) >> shift) & 0xffff]++] = src[a];
        }
        uint32_t *t = src;
        src = dst;
        dst = t;
    }
    if (src != w->order)
        memcpy(w->order, src, m * sizeof *w->order);
    free(tmp);
    free(count);
    return 0;
}

rp_status rp_direct_create(rp_direct **out, const rp_domain *d, const rp_direct_opts *o,
                           rp_error *err)
{
    *out = NULL;
    size_t n = rp_ncells(&d->g);
    rp_direct_opts def;
    rp_direct_opts_default(&def);
    if (!o)
        o = &def;
    if (o->connectivity != 4 && o->connectivity != 8)
        return rp_fail(err, RP_ERR_INPUT, "direct: connectivity must be 4 or 8, not %d",
                       o->connectivity);
    if (o->routing != RP_ROUTE_PROPORTIONAL && o->routing != RP_ROUTE_STEEPEST)
        return rp_fail(err, RP_ERR_INPUT, "direct: unknown routing %d", (int)o->routing);
    if (n >= UINT32_MAX)
        return rp_fail(err, RP_ERR_INPUT, "direct: a grid of %zu cells is beyond its 32-bit "
                       "cell indices (at most %u)", n, UINT32_MAX - 1);
    rp_direct *w = calloc(1, sizeof *w);
    if (!w)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the direct solver");
    w->d = d;
    w->o = *o;
    w->nconn = o->connectivity;
    const double dx = d->g.dx, dy = d->g.dy, dd = sqrt(dx * dx + dy * dy);
    /* Face widths (header comment): the face length on the 4-stencil;
     * half of it and a quarter of the diagonal on the 8-stencil. */
    const double c = w->nconn == 8 ? 0.5 : 1.0;
    for (int s = 0; s < 8; s++) {
        w->off[s] = (ptrdiff_t)RP_RMG_DJ[s] * d->g.nx + RP_RMG_DI[s];
        w->dist[s] = s < 2 ? dx : s < 4 ? dy : dd;
        w->wfac[s] = s < 2 ? c * dy / dx : s < 4 ? c * dx / dy : 0.25;
    }
    w->excess = calloc(n ? n : 1, sizeof *w->excess);
    w->mark = calloc(n ? n : 1, sizeof *w->mark);
    w->flags = calloc(n ? n : 1, 1);
    int ok = w->excess && w->mark && w->flags && sort_by_height(w) == 0;
    if (ok && o->flux) {
        w->vol_fx = calloc(rp_nfx(&d->g), sizeof *w->vol_fx);
        w->vol_fy = calloc(rp_nfy(&d->g), sizeof *w->vol_fy);
        w->bal = calloc(n ? n : 1, sizeof *w->bal);
        ok = w->vol_fx && w->vol_fy && w->bal;
    }
    rp_pq_init(&w->pq);
    rp_pq_init(&w->heap);
    if (!ok) {
        rp_direct_free(w);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the direct solver (%zu cells)", n);
    }
    *out = w;
    return RP_OK;
}

void rp_direct_free(rp_direct *w)
{
    if (!w)
        return;
    free(w->excess);
    free(w->order);
    free(w->mark);
    free(w->flags);
    free(w->members);
    free(w->sinks);
    free(w->fifo);
    free(w->vol_fx);
    free(w->vol_fy);
    free(w->bal);
    free(w->phi);
    free(w->pdir);
    rp_pq_free(&w->pq);
    rp_pq_free(&w->heap);
    free(w);
}

/* ---- routing ---- */

static int grow(uint32_t **a, size_t *cap, size_t need)
{
    if (need <= *cap)
        return 0;
    size_t c = *cap ? *cap : 1024;
    while (c < need)
        c *= 2;
    uint32_t *b = realloc(*a, c * sizeof *b);
    if (!b)
        return -1;
    *a = b;
    *cap = c;
    return 0;
}

static int add_sink(rp_direct *w, uint32_t c)
{
    if (w->flags[c] & F_SINK)
        return 0;
    if (grow(&w->sinks, &w->cap_sinks, w->n_sinks + 1))
        return -1;
    w->flags[c] |= F_SINK;
    w->sinks[w->n_sinks++] = c;
    return 0;
}

/* Put cell c in the routing heap (highest first) unless it is there. */
static int queue_for_routing(rp_direct *w, const double *h, uint32_t c)
{
    if (w->flags[c] & F_QUEUED)
        return 0;
    w->flags[c] |= F_QUEUED;
    return rp_pq_push(&w->heap, -h[c], c);
}

/* Pass the excess of cell c to its receivers, or list c as a sink when it
 * has none.  queue 2: every receiver goes to the routing heap (later
 * rounds); 1: only lake cells (the first round, route_first). */
static int route_cell(rp_direct *w, const double *h, uint32_t c, int queue, double *out_m3)
{
    const rp_domain *d = w->d;
    double e = w->excess[c];
    nbr nb[8];
    double wg[8], ws;
    int m = receivers(w, h, c, nb, wg, &ws);
    if (m == 0)
        return add_sink(w, c);
    w->excess[c] = 0.0;
    for (int a = 0; a < m; a++) {
        uint32_t o = nb[a].nb;
        double share = m == 1 ? e : e * (wg[a] / ws);
        record(w, c, nb[a].s, share);
        if (d->type[o] == RP_CELL_OUTLET) {
            *out_m3 += share;
            continue;
        }
        w->excess[o] += share;
        /* In the first round a dry receiver is later in the height order
         * anyway; only a lake cell (out of place there) needs the heap. */
        if ((queue == 2 || (queue == 1 && h[o] > d->h0[o])) && queue_for_routing(w, h, o))
            return -1;
    }
    return 0;
}

/* Move all excess in the heap downhill (highest cell first, so that a cell
 * passes on everything it received) until it sits on sinks or has left. */
static rp_status route(rp_direct *w, const double *h, double *out_m3, rp_error *err)
{
    rp_pq *hp = &w->heap;
    unsigned tick = 0;
    while (!rp_pq_empty(hp)) {
        if (++tick % CHECK_EVERY == 0 && cancelled(w))
            return interrupted(err);
        uint32_t c = rp_pq_pop(hp).cell;
        w->flags[c] &= (uint8_t)~F_QUEUED;
        if (!(w->excess[c] > 0.0))
            continue;
        if (route_cell(w, h, c, 2, out_m3))
            return rp_fail(err, RP_ERR_INTERNAL, "out of memory routing water");
    }
    return RP_OK;
}

/* Sort cells a[0..m) by key, highest first, ties by cell index (a stable
 * least-significant-digit radix sort on the IEEE bits of -key, 8 bits a
 * pass, skipping passes where every key has the same digit), through tmp
 * (m entries).  a must come in ascending index order. */
static void sort_desc(uint32_t *a, uint32_t *tmp, size_t m, const double *key)
{
    size_t count[256];
    uint32_t *src = a, *dst = tmp;
    for (int shift = 0; shift < 64; shift += 8) {
        memset(count, 0, sizeof count);
        for (size_t t = 0; t < m; t++)
            count[(sortable(-key[src[t]]) >> shift) & 0xff]++;
        int trivial = 0;
        for (int b = 0; b < 256; b++)
            trivial |= count[b] == m;
        if (trivial)
            continue;
        size_t acc = 0;
        for (int b = 0; b < 256; b++) {
            size_t c = count[b];
            count[b] = acc;
            acc += c;
        }
        for (size_t t = 0; t < m; t++)
            dst[count[(sortable(-key[src[t]]) >> shift) & 0xff]++] = src[t];
        uint32_t *x = src;
        src = dst;
        dst = x;
    }
    if (src != a)
        memcpy(a, src, m * sizeof *a);
}

/* The first round, highest cell first as a heap would take them (ties by
 * index): dry cells in the height order of create, merged with the wet
 * lake cells (h > h0, out of place in that order) sorted by their level.
 * A cell gives only to lower cells, which come later, so each passes on
 * everything it received; one without a lower neighbour is a sink. */
static rp_status route_first(rp_direct *w, const double *h, double *out_m3, rp_error *err)
{
    const double *h0 = w->d->h0;
    size_t nl = 0; /* the wet lake cells, by index, into members */
    const size_t n = rp_ncells(&w->d->g);
    for (size_t k = 0; k < n; k++) {
        if (!(w->excess[k] > 0.0) || !(h[k] > h0[k]))
            continue;
        if (grow(&w->members, &w->cap_members, nl + 1))
            return rp_fail(err, RP_ERR_INTERNAL, "out of memory routing water");
        w->members[nl++] = (uint32_t)k;
        w->flags[k] |= F_QUEUED; /* scheduled: water reaching it waits for its turn */
    }
    if (nl > 1) {
        if (grow(&w->sinks, &w->cap_sinks, nl))
            return rp_fail(err, RP_ERR_INTERNAL, "out of memory routing water");
        sort_desc(w->members, w->sinks, nl, h);
    }
    /* Three streams, highest first: dry cells, the lake list, and the heap
     * of lake cells that water reached without their being wet (they come
     * last among equals, as cells pushed later would). */
    size_t a = 0, l = 0;
    for (size_t t = 0;; t++) {
        if ((t + 1) % CHECK_EVERY == 0 && cancelled(w))
            return interrupted(err);
        while (a < w->n_order && h[w->order[a]] != h0[w->order[a]])
            a++; /* a lake cell: taken from the lake list */
        uint32_t c = UINT32_MAX;
        int from = -1;
        if (a < w->n_order) {
            c = w->order[a];
            from = 0;
        }
        if (l < nl) {
            uint32_t y = w->members[l];
            if (from < 0 || h[y] > h[c] || (h[y] == h[c] && y < c)) {
                c = y;
                from = 1;
            }
        }
        if (!rp_pq_empty(&w->heap)) {
            uint32_t y = w->heap.items[0].cell;
            if (from < 0 || h[y] > h[c])
                from = 2;
        }
        if (from < 0)
            break;
        if (from == 0) {
            a++;
        } else if (from == 1) {
            l++;
            w->flags[c] &= (uint8_t)~F_QUEUED;
        } else {
            c = rp_pq_pop(&w->heap).cell;
            w->flags[c] &= (uint8_t)~F_QUEUED;
        }
        if (w->excess[c] > 0.0 && route_cell(w, h, c, 1, out_m3))
            return rp_fail(err, RP_ERR_INTERNAL, "out of memory routing water");
    }
    return RP_OK;
}

/* ---- floods ---- */

typedef struct {
    double e;          /* the whole volume of the flood, m^3 */
    double href, level;
    double sum;        /* over members of (h - href) */
    size_t n;          /* members */
    size_t head, tail; /* the queue of cells found at the level (w->fifo) */
} flood_state;

/* Make c a member: the water waiting on it joins the flood. */
static int join(rp_direct *w, const double *h, uint32_t c, flood_state *F)
{
    if (grow(&w->members, &w->cap_members, F->n + 1))
        return -1;
    w->members[F->n++] = c;
    uint8_t fl = w->flags[c];
    if (w->bal && !(fl & F_FLOODED))
        w->bal[c] = 0.0;
    w->flags[c] = fl | F_MEMBER | F_FLOODED;
    F->sum += h[c] - F->href;
    double x = w->excess[c];
    if (x > 0.0) {
        F->e += x;
        if (w->bal)
            w->bal[c] += x;
        w->excess[c] = 0.0;
    }
    return 0;
}

/* Raise the members to `level`, charging each rise to its balance. */
static void settle(rp_direct *w, double *h, const flood_state *F, double level)
{
    const double area = w->d->g.dx * w->d->g.dy;
    for (size_t a = 0; a < F->n; a++) {
        uint32_t m = w->members[a];
        if (w->bal)
            w->bal[m] -= (level - h[m]) * area;
        h[m] = level;
        w->flags[m] &= (uint8_t)~F_MEMBER;
    }
}

/* Pass volume v over from member p in direction s to cell o. */
static int spill(rp_direct *w, const double *h, uint32_t p, int s, uint32_t o, double v,
                 double *out_m3)
{
    record(w, p, s, v);
    if (w->bal)
        w->bal[p] -= v;
    if (w->d->type[o] == RP_CELL_OUTLET) {
        *out_m3 += v;
        return 0;
    }
    w->excess[o] += v;
    return queue_for_routing(w, h, o);
}

/* The member of the flood beside cell c (the first in stencil order) and
 * the direction from it to c; returns 0 when there is none. */
static int member_beside(const rp_direct *w, uint32_t c, uint32_t *p, int *s)
{
    nbr nb[8];
    int m = neighbours(w, c, nb);
    for (int t = 0; t < m; t++)
        if (w->flags[nb[t].nb] & F_MEMBER) {
            *p = nb[t].nb;
            *s = RP_RMG_OPP[nb[t].s];
            return 1;
        }
    return 0;
}

/* Flood from sink s with the excess it holds (see the header comment).
 * The cells are taken in the order of one priority queue of the rim (pq.h:
 * lowest first, ties by insertion), as Barnes et al.'s Priority-Flood
 * would: a rim cell lower than the level is a way out and is taken next
 * (the lowest of those the member just taken has found); cells found at
 * exactly the level go through a FIFO instead of the heap, which gives the
 * same order (they were inserted after every queued cell of that key) at
 * no heap cost, so a lake is joined in linear time.  Cells of the flood
 * are set to the final level.  The volume that passes the sill is put on
 * the cell beyond it (queued for routing) or, at an OUTLET, added to
 * *out_m3.  What enters, rises and leaves is recorded per cell (bal) and
 * per face (vol_f*) for rp_direct_flux. */
static rp_status flood(rp_direct *w, double *h, uint32_t s, double *out_m3, rp_error *err)
{
    const rp_domain *d = w->d;
    const uint8_t *type = d->type;
    const double area = d->g.dx * d->g.dy;
    if (!(w->excess[s] > 0.0))
        return RP_OK;
    if (++w->epoch == 0) {
        memset(w->mark, 0, rp_ncells(&d->g) * sizeof *w->mark);
        w->epoch = 1;
    }
    rp_pq_clear(&w->pq);
    /* cost(H) = (n (H - href) - sum) A is what raising every member from
     * its height to H takes; it is compared with e as a whole. */
    flood_state F = {0.0, h[s], h[s], 0.0, 0, 0, 0};
    w->mark[s] = w->epoch;
    uint32_t c = s;
    for (unsigned tick = 1;; tick++) {
        if (tick % CHECK_EVERY == 0 && cancelled(w))
            return interrupted(err);
        /* c is taken: it joins, and its neighbours are found */
        if (join(w, h, c, &F))
            goto oom;
        nbr nb[8];
        int m = neighbours(w, c, nb);
        uint32_t wo = UINT32_MAX;
        int wo_dir = 0;
        for (int t = 0; t < m; t++) {
            uint32_t o = nb[t].nb;
            if (w->mark[o] == w->epoch)
                continue;
            w->mark[o] = w->epoch;
            double ho = h[o];
            if (ho < F.level) { /* a way out: the lowest found from c goes first */
                if (wo == UINT32_MAX || ho < h[wo]) {
                    wo = o;
                    wo_dir = nb[t].s;
                }
            } else if (ho == F.level) {
                if (grow(&w->fifo, &w->cap_fifo, F.tail + 1))
                    goto oom;
                w->fifo[F.tail++] = o;
            } else if (rp_pq_push(&w->pq, ho, o)) {
                goto oom;
            }
        }
        if (wo != UINT32_MAX) {
            double cost = ((double)F.n * (F.level - F.href) - F.sum) * area;
            settle(w, h, &F, F.level);
            if (spill(w, h, c, wo_dir, wo, F.e - cost, out_m3))
                goto oom;
            return RP_OK;
        }
        /* the next cell: queued ones of this key first (inserted earlier),
         * then those found at the level, then the rim */
        int from_pq = !rp_pq_empty(&w->pq) && w->pq.items[0].key == F.level;
        if (!from_pq && F.head < F.tail) {
            c = w->fifo[F.head++];
            if (type[c] == RP_CELL_OUTLET) { /* an outlet at the level: leave there */
                double cost = ((double)F.n * (F.level - F.href) - F.sum) * area;
                uint32_t p;
                int dir;
                int found = member_beside(w, c, &p, &dir);
                settle(w, h, &F, F.level);
                if (found && spill(w, h, p, dir, c, F.e - cost, out_m3))
                    goto oom;
                return RP_OK;
            }
            continue;
        }
        if (rp_pq_empty(&w->pq)) { /* no way out: a closed domain fills as one lake */
            settle(w, h, &F, F.href + (F.e / area + F.sum) / (double)F.n);
            return RP_OK;
        }
        c = rp_pq_pop(&w->pq).cell;
        double hc = h[c];
        double cost = ((double)F.n * (hc - F.href) - F.sum) * area;
        if (cost >= F.e) {
            settle(w, h, &F, F.href + (F.e / area + F.sum) / (double)F.n);
            return RP_OK;
        }
        if (type[c] == RP_CELL_OUTLET) { /* rise to it; the rest leaves there */
            uint32_t p;
            int dir;
            int found = member_beside(w, c, &p, &dir);
            settle(w, h, &F, hc);
            if (found && spill(w, h, p, dir, c, F.e - cost, out_m3))
                goto oom;
            return RP_OK;
        }
        F.level = hc;
    }
oom:
    return rp_fail(err, RP_ERR_INTERNAL, "out of memory flooding a lake");
}

rp_status rp_direct_step(rp_direct *w, double *h, const double *input_m3,
                         double *out_m3, rp_error *err)
{
    const rp_domain *d = w->d;
    size_t n = rp_ncells(&d->g);
    rp_status st = RP_OK;
    *out_m3 = 0.0;
    if (cancelled(w))
        return interrupted(err);
    w->last_h = h;
    w->n_sinks = 0;
    rp_pq_clear(&w->heap);
    if (w->vol_fx) {
        memset(w->vol_fx, 0, rp_nfx(&d->g) * sizeof *w->vol_fx);
        memset(w->vol_fy, 0, rp_nfy(&d->g) * sizeof *w->vol_fy);
    }
    for (size_t k = 0; k < n; k++) {
        w->flags[k] = 0;
        double v = input_m3[k];
        w->excess[k] = 0.0;
        if (!(v > 0.0) || d->type[k] == RP_CELL_WALL)
            continue;
        if (d->type[k] == RP_CELL_OUTLET)
            *out_m3 += v;
        else
            w->excess[k] = v;
    }
    if ((st = route_first(w, h, out_m3, err)) || (st = route(w, h, out_m3, err)))
        return st;
    /* Each round floods each sink once, then routes what spilled; a flood
     * either uses its water up or passes it over a sill, strictly
     * downhill of the lake it leaves.  The bound guards against a bug
     * turning into a hang; it is far above what fill and spill needs. */
    size_t max_rounds = 4 * n + 64;
    for (size_t round = 0; w->n_sinks > 0; round++) {
        if (round > max_rounds)
            return rp_fail(err, RP_ERR_INTERNAL,
                           "direct step: fill and spill did not settle after %zu rounds", round);
        if (cancelled(w))
            return interrupted(err);
        size_t ns = w->n_sinks;
        for (size_t a = 0; a < ns; a++) {
            uint32_t s = w->sinks[a];
            w->flags[s] &= (uint8_t)~F_SINK;
            if ((st = flood(w, h, s, out_m3, err)) != RP_OK)
                return st;
        }
        w->n_sinks = 0;
        if ((st = route(w, h, out_m3, err)) != RP_OK)
            return st;
    }
    return RP_OK;
}

/* ---- the flux of a step ----
 *
 * The step recorded what it moved: the volume through every face on the
 * way downhill (slope-weighted, so q = -m grad h face by face) and over
 * every sill, and for each cell of a flood its balance b_k = water that
 * entered the flood there - its rise - what spilled from it.  Dividing by
 * dt gives the flux outside the lakes.  Inside each flooded region (cells
 * flooded in the step at one final level, connected under the stencil;
 * its balances sum to zero, since each flood's do and a flood's members
 * end at one level) the edge flows F that carry the balances are taken of
 * least norm: minimize sum F_e^2 / w_e (w_e = face width / centre
 * distance) subject to sum_out F - sum_in F = b_k/dt, whose optimality
 * conditions make F_e = w_e (phi_a - phi_b) for a potential phi solving a
 * Neumann graph Laplacian (region_mg.h), to RP_DIRECT_FLUX_TOL; what the
 * solve leaves of the balance is carried exactly on a spanning tree.  A
 * gradient field has no swirl: the role the r4 penalty plays in the
 * paper, taken to its limit.  So dt div q = f - h holds cell by cell, and
 * a lake at one level carries nothing uphill. */

#define POS_NONE UINT32_MAX

static int cmp_u32(const void *a, const void *b)
{
    uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;
    return (x > y) - (x < y);
}

/* Sort a[0..m) ascending: qsort when small, else a radix sort (16 bits a
 * pass) through tmp (m entries).  Returns -1 when out of memory. */
static int sort_u32(uint32_t *a, uint32_t *tmp, size_t m)
{
    if (m < 65536) {
        qsort(a, m, sizeof *a, cmp_u32);
        return 0;
    }
    size_t *count = malloc(65536 * sizeof *count);
    if (!count)
        return -1;
    uint32_t *src = a, *dst = tmp;
    for (int shift = 0; shift < 32; shift += 16) {
        memset(count, 0, 65536 * sizeof *count);
        for (size_t t = 0; t < m; t++)
            count[(src[t] >> shift) & 0xffff]++;
        size_t acc = 0;
        for (size_t b = 0; b < 65536; b++) {
            size_t c = count[b];
            count[b] = acc;
            acc += c;
        }
        for (size_t t = 0; t < m; t++)
            dst[count[(src[t] >> shift) & 0xffff]++] = src[t];
        uint32_t *x = src;
        src = dst;
        dst = x;
    }
    free(count);
    return 0;
}

/* The region of k0 (flooded, at h[k0], connected) into members[0..m),
 * ascending; returns m, or 0 when out of memory. */
static size_t region_of(rp_direct *w, const double *h, uint32_t k0)
{
    size_t m = 0;
    if (grow(&w->members, &w->cap_members, 1))
        return 0;
    w->members[m++] = k0;
    w->flags[k0] |= F_SEEN;
    for (size_t a = 0; a < m; a++) {
        nbr nb[8];
        int c = neighbours(w, w->members[a], nb);
        for (int t = 0; t < c; t++) {
            uint32_t x = nb[t].nb;
            if ((w->flags[x] & (F_FLOODED | F_SEEN)) != F_FLOODED || h[x] != h[k0])
                continue;
            if (grow(&w->members, &w->cap_members, m + 1))
                return 0;
            w->flags[x] |= F_SEEN;
            w->members[m++] = x;
        }
    }
    if (grow(&w->sinks, &w->cap_sinks, m) || sort_u32(w->members, w->sinks, m))
        return 0;
    return m;
}

/* The least-norm flux of the region in members[0..m) into qx, qy. */
static rp_status region_flux(rp_direct *w, size_t m, double dt_s, double *qx, double *qy,
                             rp_direct_flux_report *rep, rp_error *err)
{
    const rp_domain *d = w->d;
    const rp_grid *g = &d->g;
    if (m > w->cap_scratch) {
        free(w->phi);
        free(w->pdir);
        w->phi = malloc(m * sizeof *w->phi);
        w->pdir = malloc(m);
        w->cap_scratch = w->phi && w->pdir ? m : 0;
        if (!w->cap_scratch)
            return rp_fail(err, RP_ERR_INTERNAL, "out of memory for a lake flux of %zu cells", m);
    }
    const uint32_t *cells = w->members;
    int32_t *pos = (int32_t *)w->mark;
    double *b = w->excess; /* zero after the step; zeroed again below */
    for (size_t a = 0; a < m; a++) {
        pos[cells[a]] = (int32_t)a;
        b[a] = w->bal[cells[a]] / dt_s;
    }
    rp_rmg_graph G = {g->nx, g->ny, w->nconn, w->wfac[0], w->wfac[2], w->wfac[4], d->type};
    rp_rmg_report rr;
    rp_status st = rp_rmg_solve(&G, cells, m, pos, b, w->phi, RP_DIRECT_FLUX_TOL,
                                RP_DIRECT_FLUX_MAX_ITERATIONS, w->o.cancel, &rr, err);
    if (st == RP_OK)
        st = rp_rmg_tree_flow(&G, cells, m, pos, b, w->pdir, err);
    if (st == RP_OK) {
        const double sx = 1.0 / g->dy, sy = 1.0 / g->dx;
        static const int fwd[4] = {0, 2, 4, 5}; /* E, N, NE, NW: each edge once */
        int nf = w->nconn == 8 ? 4 : 2;
        for (size_t a = 0; a < m; a++) {
            uint32_t k = cells[a];
            int i = (int)(k % (uint32_t)g->nx), j = (int)(k / (uint32_t)g->nx);
            for (int t = 0; t < nf; t++) {
                int s = fwd[t];
                if (!rp_rmg_edge_open(&G, i, j, s))
                    continue;
                int32_t o = pos[(ptrdiff_t)k + w->off[s]];
                if (o < 0)
                    continue;
                add_transfer(d, qx, qy, sx, sy, k, s, w->wfac[s] * (w->phi[a] - w->phi[o]));
            }
            if (w->pdir[a] < 8)
                add_transfer(d, qx, qy, sx, sy, k, w->pdir[a], b[a]);
        }
        rep->regions++;
        rep->cells += m;
        if (m > rep->largest)
            rep->largest = m;
        rep->iterations += rr.iterations;
        if (rr.iterations > rep->iterations_max)
            rep->iterations_max = rr.iterations;
        if (rr.residual > rep->residual_max)
            rep->residual_max = rr.residual;
        if (rr.energy_error > rep->error_max)
            rep->error_max = rr.energy_error;
        if (!rr.converged)
            rep->regions_short++;
    }
    for (size_t a = 0; a < m; a++) {
        pos[cells[a]] = -1;
        b[a] = 0.0;
    }
    return st;
}

rp_status rp_direct_flux(rp_direct *w, double dt_s, double *qx, double *qy,
                         rp_direct_flux_report *rep_out, rp_error *err)
{
    const rp_domain *d = w->d;
    const rp_grid *g = &d->g;
    size_t n = rp_ncells(g);
    rp_direct_flux_report rep;
    memset(&rep, 0, sizeof rep);
    if (rep_out)
        *rep_out = rep;
    if (!w->vol_fx)
        return rp_fail(err, RP_ERR_INTERNAL, "direct flux: the solver was made without the flux");
    if (!w->last_h)
        return rp_fail(err, RP_ERR_INTERNAL, "direct flux: no step yet");
    const double *h = w->last_h;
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
    /* mark becomes the region map (-1 outside); the flood stamps restart */
    memset(w->mark, 0xff, n * sizeof *w->mark);
    rp_status st = RP_OK;
    for (size_t k0 = 0; k0 < n && st == RP_OK; k0++) {
        if ((w->flags[k0] & (F_FLOODED | F_SEEN)) != F_FLOODED)
            continue;
        size_t m = region_of(w, h, (uint32_t)k0);
        if (m == 0)
            st = rp_fail(err, RP_ERR_INTERNAL, "out of memory for the lake flux");
        else if (m > 1)
            st = region_flux(w, m, dt_s, qx, qy, &rep, err);
        if (st == RP_OK && cancelled(w))
            st = rp_fail(err, RP_ERR_INTERRUPTED, "direct flux interrupted");
    }
    for (size_t k = 0; k < n; k++)
        w->flags[k] &= (uint8_t)~F_SEEN;
    memset(w->mark, 0, n * sizeof *w->mark);
    w->epoch = 0;
    free(w->phi); /* scratch of the largest lake: not kept between snapshots */
    free(w->pdir);
    w->phi = NULL;
    w->pdir = NULL;
    w->cap_scratch = 0;
    rep.complete = rep.regions_short == 0;
    if (rep_out)
        *rep_out = rep;
    return st;
}
