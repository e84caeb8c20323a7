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
 *     cells, which come later); in later rounds (water spilled over a
 *     sill) the dry cells it reaches are queued by their place in that
 *     order (a bit each, scanned forward), and only lake cells go through
 *     a binary heap;
 *   - a cell without a lower neighbour is a sink; a sink floods: the flat
 *     around it (cells at exactly its level, joined at no cost) is taken
 *     whole, with the water waiting on it, breadth first; then the lowest
 *     rim cell (pq.h: ties by insertion order) raises the level, until
 *     the volume is used up, or a rim cell lower than the level is found
 *     (the sill is passed: the rest spills there, into the lowest such
 *     cell), or an OUTLET is reached (the rest leaves);
 *   - a flooded region is a lake of the step (see "lakes and floods"): it
 *     keeps its rim and its state, so water reaching it later rises from
 *     where it stopped or passes over its sill, and a lake that rises to
 *     another's level absorbs it (union-find, rims melded) instead of
 *     flooding it again: every cell is taken once per step;
 *   - regions at exactly the same height (lakes, DEM flats) join a flood
 *     at no cost, which is how lakes merge and flats drain.  Where cells
 *     of one height compete (two ways out at one height, on integer DEMs),
 *     the one found first in the step goes first, whichever lake found it
 *     (one count of rim pushes for the whole step).  Before the lakes were
 *     kept, each flood had its own count, so on such DEMs a step can
 *     differ from the old order by which basin a tied sill feeds (on
 *     taudem_MED_01_01, 50 mm on 8 neighbours, lake IoU against
 *     Fill-Spill-Merge went from 0.982 to 0.992); without ties the depths
 *     are those of before, and a long storm ends on the fill exactly.
 * The flux of a step is needed only for outputs; rp_direct_flux derives it
 * from mass conservation over the final surface (see there).
 *
 * Memory (bytes per cell, kept between steps): excess 8 (none of direct's
 * own when the caller lends an array, opts.excess, as the run lends its
 * rates), the height order and each cell's place in it 8, lake numbers 4,
 * flags 1, open directions 1, the queue of dry cells to route 1/8; with
 * the flux, face volumes 16 (none of direct's own when the caller lends its
 * flux arrays, opts.face_x), and lake balances 8 from a step whose flux may
 * be asked (rp_direct_record_next) until that flux is laid in place (written
 * only on flooded cells).  In a step: a lake record (88 bytes) per sink that
 * flooded, the rims (16 bytes an item), the flood's lists and the routing
 * heap, let go when the step ends (release_lists).  h is written only when
 * the step is complete, so an interrupted step leaves it as it was.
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
    F_FLOODED = 4, /* a member of a lake of this step (bal valid; mark: its lake) */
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
    double *excess;     /* m^3 waiting to move, per cell; 0 after a step (the caller's
                           when lent, opts.excess: then nothing in it between calls) */
    int own_excess;
    uint32_t *order;    /* ACTIVE cells by h0, highest first, ties by index */
    size_t n_order;
    uint32_t *rank;     /* a cell's place in order (UINT32_MAX: not ACTIVE) */
    uint8_t *nbmask;    /* bit s: the neighbour in direction s is open (neighbours_slow) */
    uint64_t *pending;  /* dry cells queued for routing, by rank (a bit each) */
    uint32_t pending_lo; /* no bit below this rank */
    uint32_t *mark;     /* in a step: a member's lake, else the lake whose rim holds the
                           cell (or NO_LAKE); the region map in rp_direct_flux */
    struct lake *lakes; /* the lakes of the step in progress */
    size_t n_lakes, cap_lakes;
    uint32_t rim_count; /* rim pushes so far in the step (ties: first found first) */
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
    double *vol_e, *vol_n; /* m^3 through each cell's east and north face, positive
                              east/north (a face by the cell west or south of it);
                              the caller's flux arrays when given (opts.face_x, face_y) */
    int own_faces;      /* vol_e, vol_n are direct's own */
    int faces_laid;     /* they hold the flux of the last step on the faces (lay_faces) */
    rp_direct_flux_report laid_rep; /* the report of the rp_direct_flux that laid them */
    double *bal;        /* per flooded cell: water in minus rise minus spill, m^3 */
    int record_next;    /* rp_direct_record_next: the next step records into the above */
    int recorded;       /* the last step did (rp_direct_flux may follow) */
    double *rec_e, *rec_n, *rec_bal; /* in a step: vol_e, vol_n, bal when it records, else NULL */
    double *phi;        /* rp_direct_flux scratch */
    uint8_t *pdir;
    size_t cap_scratch;
    /* The potential of the largest lake of the last rp_direct_flux (of at
     * least WARM_MIN cells) and its cells (ascending): the next flux's
     * solve of a region that shares most of them starts from it. */
    float *warm_phi;    /* float: a start needs no more (its error is that of the change) */
    uint32_t *warm_cells;
    size_t warm_m, warm_cap;
    size_t warm_best;   /* in rp_direct_flux: cells of the largest lake kept so far */
    int warm_taken;     /* in rp_direct_flux: the kept potential was used (or replaced) */
};

void rp_direct_opts_default(rp_direct_opts *o)
{
    o->connectivity = 4;
    o->routing = RP_ROUTE_PROPORTIONAL;
    o->flux = 1;
    o->cancel = NULL;
    o->face_x = o->face_y = NULL;
    o->excess = NULL;
}

static int cancelled(const rp_direct *w)
{
    return w->o.cancel && *w->o.cancel;
}

static rp_status interrupted(rp_error *err)
{
    return rp_fail(err, RP_ERR_INTERRUPTED, "direct step interrupted");
}

#define NO_LAKE UINT32_MAX

typedef struct lake {
    uint32_t parent;         /* union-find; itself when a root */
    uint32_t n;              /* members */
    uint32_t sp_from, sp_to; /* spilling: the member at the sill and the cell beyond */
    int8_t sp_dir;           /* direction from sp_from to sp_to; -1: not spilling */
    double href, level, sum, e;
    rp_pq rim;
} lake;

static void drop_lakes(rp_direct *w);

static rp_status goto_oom(rp_error *err)
{
    return rp_fail(err, RP_ERR_INTERNAL, "out of memory flooding a lake");
}

static uint32_t lake_root(rp_direct *w, uint32_t a)
{
    lake *L = w->lakes;
    while (L[a].parent != a) {
        L[a].parent = L[L[a].parent].parent; /* path halving */
        a = L[a].parent;
    }
    return a;
}

/* The surface at cell c now: the level of its lake, or h. */
static inline double lake_height(rp_direct *w, const double *h, uint32_t c)
{
    return (w->flags[c] & F_FLOODED) ? w->lakes[lake_root(w, w->mark[c])].level : h[c];
}

/* ---- the stencil ---- */

typedef struct {
    uint32_t nb;
    int s; /* direction from the cell, region_mg.h order */
} nbr;

/* The open neighbours of cell k: face neighbours across open faces
 * (grid.h), and on the 8-stencil corner neighbours that are not WALL,
 * where the corner is not shut by two WALLs. */
static int neighbours_slow(const rp_direct *w, uint32_t k, nbr out[8])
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

/* The same from the mask made at create (no division, no face lookups),
 * in the same order. */
static inline int neighbours(const rp_direct *w, uint32_t k, nbr out[8])
{
    unsigned m = w->nbmask[k];
    int n = 0;
    while (m) {
        int s = __builtin_ctz(m);
        m &= m - 1;
        out[n++] = (nbr){(uint32_t)((ptrdiff_t)k + w->off[s]), s};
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
    double *e = w->rec_e, *no = w->rec_n;
    if (!e)
        return;
    const ptrdiff_t nx = w->d->g.nx;
    switch (s) {
    case 0: e[k] += v; return;
    case 1: e[k - 1] -= v; return;
    case 2: no[k] += v; return;
    case 3: no[k - nx] -= v; return;
    }
    /* a corner: half along each L-shaped path (add_transfer) */
    const int di = RP_RMG_DI[s], dj = RP_RMG_DJ[s];
    const uint8_t *type = w->d->type;
    const ptrdiff_t kx = (ptrdiff_t)k + di, ky = (ptrdiff_t)k + dj * nx;
    int wall1 = type[kx] == RP_CELL_WALL, wall2 = type[ky] == RP_CELL_WALL;
    double v1 = wall1 ? 0.0 : wall2 ? v : 0.5 * v, v2 = v - v1;
    e[di > 0 ? (ptrdiff_t)k : (ptrdiff_t)k - 1] += di * v1;  /* x, then y */
    no[dj > 0 ? kx : kx - nx] += dj * v1;
    no[dj > 0 ? (ptrdiff_t)k : (ptrdiff_t)k - nx] += dj * v2; /* y, then x */
    e[di > 0 ? ky : ky - 1] += di * v2;
}

/* Receivers of cell k on surface h: lower open neighbours, and OUTLET
 * neighbours no higher than k.  Proportional weights are slope times face
 * width; when every receiver is level with k (an outlet at the same
 * height) they share equally.  Steepest keeps the one of largest drop per
 * distance (the first among equals) with weight 1.  Returns the number of
 * receivers. */
static int receivers(rp_direct *w, const double *h, uint32_t k, nbr nb[8],
                     double wgt[8], double *wsum)
{
    const uint8_t *type = w->d->type, *flags = w->flags;
    int m = 0;
    double s = 0.0, hk = lake_height(w, h, k), hn[8];
    /* the open neighbours in the order of neighbours(), read straight off
     * the mask; a dry one's height without the lake lookup */
    for (unsigned bits = w->nbmask[k]; bits; bits &= bits - 1) {
        int dir = __builtin_ctz(bits);
        uint32_t o = (uint32_t)((ptrdiff_t)k + w->off[dir]);
        double ho = (flags[o] & F_FLOODED) ? w->lakes[lake_root(w, w->mark[o])].level : h[o];
        int lower = type[o] == RP_CELL_OUTLET ? ho <= hk : ho < hk;
        if (!lower)
            continue;
        nb[m] = (nbr){o, dir};
        hn[m] = ho;
        wgt[m] = (hk - ho) * w->wfac[dir];
        s += wgt[m];
        m++;
    }
    if (m > 0 && w->o.routing == RP_ROUTE_STEEPEST) {
        int best = 0;
        double bs = -1.0;
        for (int a = 0; a < m; a++) {
            double slope = (hk - hn[a]) / w->dist[nb[a].s];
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

static void sort_desc(uint32_t *a, uint32_t *tmp, size_t m, const double *key);

/* The ACTIVE cells sorted by h0, highest first, ties by index (sort_desc). */
static int sort_by_height(rp_direct *w)
{
    const rp_domain *d = w->d;
    size_t n = rp_ncells(&d->g), m = 0;
    for (size_t k = 0; k < n; k++)
        m += d->type[k] == RP_CELL_ACTIVE;
    w->n_order = m;
    w->order = malloc((m ? m : 1) * sizeof *w->order);
    uint32_t *tmp = malloc((m ? m : 1) * sizeof *tmp);
    if (!w->order || !tmp) {
        free(tmp);
        return -1;
    }
    for (size_t k = 0, a = 0; k < n; k++)
        if (d->type[k] == RP_CELL_ACTIVE)
            w->order[a++] = (uint32_t)k;
    sort_desc(w->order, tmp, m, d->h0);
    free(tmp);
    w->rank = malloc((n ? n : 1) * sizeof *w->rank);
    w->pending = calloc((m + 63) / 64 + 1, sizeof *w->pending);
    if (!w->rank || !w->pending)
        return -1;
    memset(w->rank, 0xff, n * sizeof *w->rank);
    for (size_t a = 0; a < m; a++)
        w->rank[w->order[a]] = (uint32_t)a;
    w->pending_lo = (uint32_t)m;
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
    w->own_excess = !o->excess;
    w->excess = w->own_excess ? calloc(n ? n : 1, sizeof *w->excess) : o->excess;
    w->mark = calloc(n ? n : 1, sizeof *w->mark);
    w->flags = calloc(n ? n : 1, 1);
    w->nbmask = malloc(n ? n : 1);
    int ok = w->excess && w->mark && w->flags && w->nbmask && sort_by_height(w) == 0;
    for (size_t k = 0; ok && k < n; k++) {
        nbr nb[8];
        int m = neighbours_slow(w, (uint32_t)k, nb);
        uint8_t bits = 0;
        for (int t = 0; t < m; t++)
            bits |= (uint8_t)(1u << nb[t].s);
        w->nbmask[k] = bits;
    }
    if (ok && o->flux) {
        w->own_faces = !(o->face_x && o->face_y);
        w->vol_e = w->own_faces ? calloc(n ? n : 1, sizeof *w->vol_e) : o->face_x;
        w->vol_n = w->own_faces ? calloc(n ? n : 1, sizeof *w->vol_n) : o->face_y;
        ok = w->vol_e && w->vol_n; /* bal: made by the first step that records */
        w->record_next = 1;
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
    if (w->own_excess)
        free(w->excess);
    free(w->order);
    free(w->rank);
    free(w->pending);
    free(w->mark);
    free(w->flags);
    free(w->members);
    free(w->sinks);
    free(w->fifo);
    if (w->own_faces) {
        free(w->vol_e);
        free(w->vol_n);
    }
    free(w->nbmask);
    free(w->bal);
    free(w->phi);
    free(w->pdir);
    free(w->warm_phi);
    free(w->warm_cells);
    rp_pq_free(&w->pq);
    rp_pq_free(&w->heap);
    drop_lakes(w);
    free(w->lakes);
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

/* Queue cell c for routing (highest first) unless it is queued: a dry
 * cell by its place in the height order (a bit), any other (a lake cell)
 * in the routing heap. */
static int queue_for_routing(rp_direct *w, const double *h, uint32_t c)
{
    if (w->flags[c] & F_QUEUED)
        return 0;
    w->flags[c] |= F_QUEUED;
    uint32_t r = w->rank[c];
    if (r != UINT32_MAX && !(w->flags[c] & F_FLOODED) && h[c] == w->d->h0[c]) {
        w->pending[r >> 6] |= 1ull << (r & 63);
        if (r < w->pending_lo)
            w->pending_lo = r;
        return 0;
    }
    return rp_pq_push(&w->heap, -lake_height(w, h, c), c);
}

/* The queued dry cell highest in the height order, or UINT32_MAX. */
static uint32_t next_pending(rp_direct *w)
{
    size_t nw = (w->n_order + 63) >> 6;
    for (size_t b = w->pending_lo >> 6; b < nw; b++)
        if (w->pending[b]) {
            uint32_t r = (uint32_t)(b << 6) + (uint32_t)__builtin_ctzll(w->pending[b]);
            w->pending_lo = r;
            return r;
        }
    w->pending_lo = (uint32_t)w->n_order;
    return UINT32_MAX;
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
    for (;;) {
        if (++tick % CHECK_EVERY == 0 && cancelled(w))
            return interrupted(err);
        uint32_t r = next_pending(w), c;
        if (r == UINT32_MAX && rp_pq_empty(hp))
            break;
        if (r != UINT32_MAX &&
            (rp_pq_empty(hp) || h[w->order[r]] >= -hp->items[0].key)) { /* the dry cell */
            c = w->order[r];
            w->pending[r >> 6] &= ~(1ull << (r & 63));
        } else {
            c = rp_pq_pop(hp).cell;
        }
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

/* ---- lakes and floods ----
 *
 * A lake of the step is a set of cells flooded to one level; lakes merge
 * (union-find over lake numbers, with the smaller rim heap poured into
 * the larger) when one rises to the level of another, so a merged lake
 * goes on from the rims of both instead of being flooded again.  Member
 * cells keep their height of the start of the step in h until the end of
 * the step; their level is the lake's (lake_height).  Per lake:
 *   e      water held, m^3 (all that entered it, less what it spilled);
 *   cost   (n (H - href) - sum) A: what raising every member from its
 *          height at the start of the step to H takes, so that a lake at
 *          rest has level href + (e / A + sum) / n;
 *   rim    the cells found beside it and not taken yet, lowest first
 *          (pq.h; a key can be below the cell's height now, when the cell
 *          has since joined a lake that rose: it is put back at its
 *          height when it comes up; heights only rise within a step);
 *   spill  where its water goes on once it stands at a sill. */

/* Every rim push of a step takes the next number of one count, so that
 * ties (cells of one height) go by which was found first in the step,
 * whichever lake found it and whatever merged since. */
static int rim_push(rp_direct *w, rp_pq *rim, double key, uint32_t c)
{
    return rp_pq_push_order(rim, key, w->rim_count++, c);
}

/* Is c a member of lake P (a root)? */
static inline int member_of(rp_direct *w, uint32_t c, uint32_t P)
{
    return (w->flags[c] & F_FLOODED) && lake_root(w, w->mark[c]) == P;
}

static double lake_cost(const lake *L, double H, double area)
{
    return ((double)L->n * (H - L->href) - L->sum) * area;
}

/* A new lake seeded at cell s (not yet a member); its number, or NO_LAKE
 * when out of memory. */
static uint32_t new_lake(rp_direct *w, const double *h, uint32_t s)
{
    if (w->n_lakes == w->cap_lakes) {
        size_t c = w->cap_lakes ? 2 * w->cap_lakes : 1024;
        lake *b = realloc(w->lakes, c * sizeof *b);
        if (!b)
            return NO_LAKE;
        w->lakes = b;
        w->cap_lakes = c;
    }
    uint32_t P = (uint32_t)w->n_lakes++;
    lake *L = &w->lakes[P];
    *L = (lake){.parent = P, .sp_dir = -1, .href = h[s], .level = h[s]};
    rp_pq_init(&L->rim);
    return P;
}

/* Make c a member of lake P: the water waiting on it joins the lake. */
static void join(rp_direct *w, const double *h, uint32_t c, lake *L, uint32_t P)
{
    w->mark[c] = P;
    w->flags[c] |= F_FLOODED;
    if (w->rec_bal)
        w->rec_bal[c] = 0.0;
    L->n++;
    L->sum += h[c] - L->href;
    double x = w->excess[c];
    if (x > 0.0) {
        L->e += x;
        if (w->rec_bal)
            w->rec_bal[c] += x;
        w->excess[c] = 0.0;
    }
}

/* Pass volume v over from member p in direction s to cell o. */
static int spill(rp_direct *w, const double *h, uint32_t p, int s, uint32_t o, double v,
                 double *out_m3)
{
    record(w, p, s, v);
    if (w->rec_bal)
        w->rec_bal[p] -= v;
    if (w->d->type[o] == RP_CELL_OUTLET) {
        *out_m3 += v;
        return 0;
    }
    w->excess[o] += v;
    return queue_for_routing(w, h, o);
}

/* Lake P stands at its level over a sill (member p, direction s, cell o
 * beyond): what it holds above that level goes on to o. */
static int spill_over(rp_direct *w, const double *h, uint32_t P, uint32_t p, int s, uint32_t o,
                      double *out_m3)
{
    lake *L = &w->lakes[P];
    const double area = w->d->g.dx * w->d->g.dy;
    double v = L->e - lake_cost(L, L->level, area);
    L->sp_from = p;
    L->sp_to = o;
    L->sp_dir = (int8_t)s;
    if (!(v > 0.0)) /* round-off of a merge: nothing above the sill */
        return 0;
    L->e -= v;
    return spill(w, h, p, s, o, v, out_m3);
}

/* The member of lake P beside cell c (the first in stencil order) and
 * the direction from it to c; returns 0 when there is none. */
static int member_beside(rp_direct *w, uint32_t c, uint32_t P, uint32_t *p, int *s)
{
    nbr nb[8];
    int m = neighbours(w, c, nb);
    for (int t = 0; t < m; t++)
        if (member_of(w, nb[t].nb, P)) {
            *p = nb[t].nb;
            *s = RP_RMG_OPP[nb[t].s];
            return 1;
        }
    return 0;
}

/* Cells found at exactly the level wait in w->fifo[head..tail) (the order
 * one heap would give them, without its cost); when a flood stops, the
 * ones left join the rim at the level. */
typedef struct {
    size_t head, tail;
} flood_queue;

static int fifo_push(rp_direct *w, flood_queue *F, uint32_t c)
{
    if (grow(&w->fifo, &w->cap_fifo, F->tail + 1))
        return -1;
    w->fifo[F->tail++] = c;
    return 0;
}

static int flood_stop(rp_direct *w, lake *L, flood_queue *F)
{
    for (; F->head < F->tail; F->head++)
        if (rim_push(w, &L->rim, L->level, w->fifo[F->head]))
            return -1;
    return 0;
}

typedef struct {
    rp_direct *w;
    uint32_t P;
} keep_ctx;

static int not_member(void *ctx, uint32_t c)
{
    keep_ctx *k = ctx;
    return !member_of(k->w, c, k->P);
}

/* Lake Q (a root at P's level) joins lake P: counts, water, rims (Q's
 * items as if found after P's, members of P left out).  When Q was
 * spilling, the cell beyond its sill waits in the queue, as the flood
 * of a flat would reach it.  Returns -1 when out of memory. */
static int merge(rp_direct *w, uint32_t P, uint32_t Q, flood_queue *F)
{
    lake *LP = &w->lakes[P], *LQ = &w->lakes[Q];
    LP->sum += LQ->sum + (double)LQ->n * (LQ->href - LP->href);
    LP->n += LQ->n;
    LP->e += LQ->e;
    LQ->parent = P;
    keep_ctx k = {w, P};
    if (rp_pq_absorb(&LP->rim, &LQ->rim, not_member, &k))
        return -1;
    if (LQ->sp_dir < 0 || member_of(w, LQ->sp_to, P))
        return 0;
    return fifo_push(w, F, LQ->sp_to);
}

/* Cell c (at P's level) joins lake P and its neighbours are found: a way
 * out lower than the level makes P spill (the lowest found from c;
 * returns 1); cells at the level wait in the queue, higher ones go to the
 * rim.  Returns -1 when out of memory. */
static int take(rp_direct *w, const double *h, uint32_t P, uint32_t c, flood_queue *F,
                double *out_m3)
{
    lake *L = &w->lakes[P];
    join(w, h, c, L, P);
    nbr nb[8];
    int m = neighbours(w, c, nb);
    uint32_t wo = UINT32_MAX;
    int wo_dir = 0;
    double wo_h = 0.0;
    for (int t = 0; t < m; t++) {
        uint32_t o = nb[t].nb;
        double ho;
        if (w->flags[o] & F_FLOODED) {
            uint32_t Q = lake_root(w, w->mark[o]);
            if (Q == P)
                continue;
            ho = w->lakes[Q].level;
        } else {
            if (w->mark[o] != NO_LAKE && lake_root(w, w->mark[o]) == P)
                continue; /* already found */
            w->mark[o] = P;
            ho = h[o];
        }
        if (ho < L->level) { /* a way out: the lowest goes first, the others to the rim */
            uint32_t x = o;
            double hx = ho;
            if (wo == UINT32_MAX || ho < wo_h) {
                x = wo;
                hx = wo_h;
                wo = o;
                wo_dir = nb[t].s;
                wo_h = ho;
            }
            if (x != UINT32_MAX && rim_push(w, &L->rim, hx, x))
                return -1;
        } else if (ho == L->level) {
            if (fifo_push(w, F, o))
                return -1;
        } else if (rim_push(w, &L->rim, ho, o)) {
            return -1;
        }
    }
    if (wo == UINT32_MAX)
        return 0;
    return spill_over(w, h, P, c, wo_dir, wo, out_m3) ? -1 : 1;
}

/* Lake P, which has just taken in water (or, with c != NO_LAKE, is new
 * and starts from its seed c), rises: the queue of cells at the level
 * first (rim cells of that key ahead of it: they were found earlier),
 * then the lowest rim cell, until its water is used up (it rests below
 * the rim), it stands over a sill (the rest spills there, into the
 * lowest cell the member just taken found), or it reaches an OUTLET (the
 * rest leaves).  A lake already spilling passes its new water on. */
static rp_status flood(rp_direct *w, const double *h, uint32_t P, uint32_t c, double *out_m3,
                       rp_error *err)
{
    const uint8_t *type = w->d->type;
    const double area = w->d->g.dx * w->d->g.dy;
    lake *L = &w->lakes[P];
    flood_queue F = {0, 0};
    int r = 0;
    if (c == NO_LAKE && L->sp_dir >= 0) {
        uint32_t o = L->sp_to;
        if (type[o] == RP_CELL_OUTLET || lake_height(w, h, o) < L->level)
            return spill_over(w, h, P, L->sp_from, L->sp_dir, o, out_m3) ? goto_oom(err) : RP_OK;
        L->sp_dir = -1; /* what was beyond the sill has risen to the level */
        if (!member_of(w, o, P) && fifo_push(w, &F, o))
            return goto_oom(err);
    }
    for (unsigned tick = 1;; tick++) {
        if (tick % CHECK_EVERY == 0 && cancelled(w))
            return interrupted(err);
        if (c != NO_LAKE) {
            if (w->flags[c] & F_FLOODED) {
                uint32_t Q = lake_root(w, w->mark[c]);
                r = Q == P ? 0 : merge(w, P, Q, &F);
            } else {
                r = take(w, h, P, c, &F, out_m3);
            }
            L = &w->lakes[P];
            if (r < 0)
                return goto_oom(err);
            if (r > 0)
                return flood_stop(w, L, &F) ? goto_oom(err) : RP_OK;
            c = NO_LAKE;
        }
        /* the next cell: rim cells of the level's key first, then the
         * queue, then the rim */
        rp_pq *rim = &L->rim;
        if ((rp_pq_empty(rim) || rim->items[0].key > L->level) && F.head < F.tail) {
            c = w->fifo[F.head++];
            if (member_of(w, c, P)) {
                c = NO_LAKE;
                continue;
            }
            /* an outlet at the level, or below it the cell beyond the sill
             * of a lake that joined: leave there */
            if (type[c] == RP_CELL_OUTLET || lake_height(w, h, c) < L->level) {
                uint32_t p;
                int dir;
                if (member_beside(w, c, P, &p, &dir) && spill_over(w, h, P, p, dir, c, out_m3))
                    return goto_oom(err);
                return flood_stop(w, L, &F) ? goto_oom(err) : RP_OK;
            }
            continue;
        }
        if (rp_pq_empty(rim)) { /* no way out: a closed domain fills as one lake */
            L->level = L->href + (L->e / area + L->sum) / (double)L->n;
            return RP_OK;
        }
        rp_pq_item top = rim->items[0];
        if (member_of(w, top.cell, P)) {
            rp_pq_pop(rim);
            continue;
        }
        double hc = lake_height(w, h, top.cell);
        if (hc > top.key) { /* it joined a lake that has risen since */
            rp_pq_pop(rim);
            if (rim_push(w, rim, hc, top.cell))
                return goto_oom(err);
            continue;
        }
        if (lake_cost(L, hc, area) >= L->e) {
            L->level = L->href + (L->e / area + L->sum) / (double)L->n;
            return flood_stop(w, L, &F) ? goto_oom(err) : RP_OK;
        }
        rp_pq_pop(rim);
        if (hc < L->level) { /* a way out found earlier (merge() or take()) */
            uint32_t p;
            int dir;
            if (member_beside(w, top.cell, P, &p, &dir) &&
                spill_over(w, h, P, p, dir, top.cell, out_m3))
                return goto_oom(err);
            return flood_stop(w, L, &F) ? goto_oom(err) : RP_OK;
        }
        L->level = hc;
        if (type[top.cell] == RP_CELL_OUTLET) { /* rise to it; the rest leaves there */
            uint32_t p;
            int dir;
            if (member_beside(w, top.cell, P, &p, &dir) &&
                spill_over(w, h, P, p, dir, top.cell, out_m3))
                return goto_oom(err);
            return flood_stop(w, L, &F) ? goto_oom(err) : RP_OK;
        }
        c = top.cell;
    }
}

/* A sink of the round: a cell with water and no lower neighbour seeds a
 * new lake; a member of a lake hands its water to its lake, which rises
 * or passes it on. */
static rp_status flood_sink(rp_direct *w, const double *h, uint32_t s, double *out_m3,
                            rp_error *err)
{
    double x = w->excess[s];
    if (!(x > 0.0))
        return RP_OK;
    if (w->flags[s] & F_FLOODED) {
        uint32_t P = lake_root(w, w->mark[s]);
        w->excess[s] = 0.0;
        w->lakes[P].e += x;
        if (w->rec_bal)
            w->rec_bal[s] += x;
        return flood(w, h, P, NO_LAKE, out_m3, err);
    }
    uint32_t P = new_lake(w, h, s);
    if (P == NO_LAKE)
        return goto_oom(err);
    w->mark[s] = P;
    return flood(w, h, P, s, out_m3, err);
}

/* Let the lakes of the step go (an interrupted step leaves some). */
static void drop_lakes(rp_direct *w)
{
    for (size_t a = 0; a < w->n_lakes; a++)
        rp_pq_free(&w->lakes[a].rim);
    w->n_lakes = 0;
}

/* The end of the step: every member takes its lake's level, its rise
 * charged to its balance; the lakes are let go. */
static void settle_lakes(rp_direct *w, double *h)
{
    const double area = w->d->g.dx * w->d->g.dy;
    const size_t n = rp_ncells(&w->d->g);
    if (w->n_lakes > 0)
        for (size_t k = 0; k < n; k++) {
            if (!(w->flags[k] & F_FLOODED))
                continue;
            double lev = w->lakes[lake_root(w, w->mark[k])].level;
            if (w->rec_bal)
                w->rec_bal[k] -= (lev - h[k]) * area;
            h[k] = lev;
        }
    drop_lakes(w);
}

/* The work lists that grow in a step or a flux (the lakes' records, the
 * flood's members and queue, the sinks, the routing heap): let go once it
 * is over, so that they do not lie beside the outputs' buffers and the
 * next step's lists; they grow again from their first size. */
static void release_lists(rp_direct *w)
{
    drop_lakes(w);
    free(w->lakes);
    w->lakes = NULL;
    w->cap_lakes = 0;
    free(w->members);
    w->members = NULL;
    w->cap_members = 0;
    free(w->sinks);
    w->sinks = NULL;
    w->n_sinks = w->cap_sinks = 0;
    free(w->fifo);
    w->fifo = NULL;
    w->cap_fifo = 0;
    rp_pq_free(&w->heap);
    rp_pq_free(&w->pq);
}

rp_status rp_direct_step(rp_direct *w, double *h, const double *input_m3,
                         double *out_m3, rp_error *err)
{
    return rp_direct_step_scaled(w, h, input_m3, 1.0, out_m3, err);
}

rp_status rp_direct_step_scaled(rp_direct *w, double *h, const double *input, double scale,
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
    memset(w->pending, 0, (w->n_order + 63) / 64 * sizeof *w->pending);
    w->pending_lo = (uint32_t)w->n_order;
    drop_lakes(w); /* none, unless the last step was interrupted */
    w->rim_count = 0;
    /* what the step moves, only when its flux may be asked */
    w->recorded = 0;
    w->faces_laid = 0;
    w->rec_e = w->rec_n = w->rec_bal = NULL;
    if (w->vol_e && w->record_next) {
        /* the balances live from a step that records to its flux laid in
         * place (rp_direct_flux); only flooded cells are written */
        if (!w->bal && !(w->bal = calloc(n ? n : 1, sizeof *w->bal)))
            return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the lake balances "
                           "(%zu cells)", n);
        w->rec_e = w->vol_e;
        w->rec_n = w->vol_n;
        w->rec_bal = w->bal;
        memset(w->vol_e, 0, n * sizeof *w->vol_e);
        memset(w->vol_n, 0, n * sizeof *w->vol_n);
    }
    memset(w->mark, 0xff, n * sizeof *w->mark); /* NO_LAKE */
    for (size_t k = 0; k < n; k++) {
        w->flags[k] = 0;
        double v = input[k] * scale;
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
            if ((st = flood_sink(w, h, s, out_m3, err)) != RP_OK)
                return st;
        }
        w->n_sinks = 0;
        if ((st = route(w, h, out_m3, err)) != RP_OK)
            return st;
    }
    settle_lakes(w, h);
    release_lists(w);
    w->recorded = w->rec_e != NULL;
    return RP_OK;
}

void rp_direct_record_next(rp_direct *w, int on)
{
    w->record_next = on && w->vol_e;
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

/* Regions of fewer cells solve in a few milliseconds: not kept. */
#define WARM_MIN 4096

/* Is cell k among the kept lake's cells (binary search)? */
static int warm_has(const rp_direct *w, uint32_t k)
{
    size_t lo = 0, hi = w->warm_m;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (w->warm_cells[mid] < k)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo < w->warm_m && w->warm_cells[lo] == k;
}

/* The kept potential mapped onto the region cells[0..m) into phi: each
 * cell the kept lake had gets its value, each new one (the lake grew) that
 * of a neighbour that has one, passes outward, or the mean 0 after
 * WARM_PASSES.  Returns 0 (phi untouched) unless the two regions share
 * more than half of the cells of each: then it is another lake.  A poor
 * start costs iterations, never accuracy (the stopping test does not
 * depend on the start). */
#define WARM_PASSES 4
static int warm_map(rp_direct *w, const uint32_t *cells, size_t m, const int32_t *pos,
                    double *phi)
{
    if (!w->warm_phi || w->warm_m == 0 || m == 0 || 2 * w->warm_m < m || 2 * m < w->warm_m)
        return 0;
    int hits = 0; /* a sample first: most regions share nothing with it */
    for (int t = 0; t < 64; t++)
        hits += warm_has(w, cells[(size_t)t * (m - 1) / 63]);
    if (hits <= 32)
        return 0;
    uint8_t *got = w->pdir; /* scratch here: 1 = has a value */
    size_t shared = 0, o = 0;
    for (size_t a = 0; a < m; a++) {
        while (o < w->warm_m && w->warm_cells[o] < cells[a])
            o++;
        got[a] = o < w->warm_m && w->warm_cells[o] == cells[a];
        phi[a] = got[a] ? (double)w->warm_phi[o] : 0.0;
        shared += got[a];
    }
    if (2 * shared <= m || 2 * shared <= w->warm_m)
        return 0;
    const rp_grid *g = &w->d->g;
    size_t missing = m - shared;
    for (int pass = 0; pass < WARM_PASSES && missing > 0; pass++) {
        for (size_t a = 0; a < m; a++) {
            if (got[a])
                continue;
            uint32_t k = cells[a];
            int i = (int)(k % (uint32_t)g->nx), j = (int)(k / (uint32_t)g->nx);
            for (int s = 0; s < 4; s++) {
                int ii = i + RP_RMG_DI[s], jj = j + RP_RMG_DJ[s];
                if (ii < 0 || jj < 0 || ii >= g->nx || jj >= g->ny)
                    continue;
                int32_t b = pos[(ptrdiff_t)k + w->off[s]];
                if (b >= 0 && got[b] == 1) {
                    phi[a] = phi[b];
                    got[a] = 2; /* 2: filled in this pass, a source from the next */
                    missing--;
                    break;
                }
            }
        }
        for (size_t a = 0; a < m; a++) /* filled in this pass: sources in the next */
            got[a] = got[a] != 0;
    }
    return 1;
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
    double *b = w->excess; /* zero after the step; zeroed again below (a lent excess may
                              hold anything: only b[0..m) is read, after it is set) */
    for (size_t a = 0; a < m; a++) {
        pos[cells[a]] = (int32_t)a;
        b[a] = w->bal[cells[a]] / dt_s;
    }
    rp_rmg_graph G = {g->nx, g->ny, w->nconn, w->wfac[0], w->wfac[2], w->wfac[4], d->type};
    rp_rmg_report rr;
    int warm = 0;
    if (m >= WARM_MIN && !w->warm_taken && warm_map(w, cells, m, pos, w->phi)) {
        warm = 1;
        w->warm_taken = 1;
    }
    rp_status st = rp_rmg_solve_from(&G, cells, m, pos, b, w->phi, warm, RP_DIRECT_FLUX_TOL,
                                     RP_DIRECT_FLUX_MAX_ITERATIONS, w->o.cancel, &rr, err);
    /* keep the largest lake's potential for the next flux, unless the kept
     * one may still be asked for by a region further on (of at most its size) */
    if (st == RP_OK && rr.converged && m >= WARM_MIN && m > w->warm_best &&
        (w->warm_taken || m >= w->warm_m)) {
        if (m > w->warm_cap) {
            free(w->warm_phi);
            free(w->warm_cells);
            w->warm_phi = malloc(m * sizeof *w->warm_phi);
            w->warm_cells = malloc(m * sizeof *w->warm_cells);
            w->warm_cap = w->warm_phi && w->warm_cells ? m : 0;
            w->warm_m = 0;
        }
        if (w->warm_cap) { /* without the memory, no start: the flux is the same */
            for (size_t a = 0; a < m; a++)
                w->warm_phi[a] = (float)w->phi[a];
            memcpy(w->warm_cells, cells, m * sizeof *cells);
            w->warm_m = m;
            w->warm_best = m;
            w->warm_taken = 1;
        }
    }
    if (st == RP_ERR_INTERRUPTED) { /* stopped early: phi is the last iterate, b its
                                       residual, which the tree carries exactly */
        st = RP_OK;
        rep->interrupted = 1;
    }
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

/* The step's volumes, kept by cell in the caller's face arrays, laid out
 * on the faces in place as flux (m^2/s): a face (i + 1, j) sits at k + j + 1
 * and (i, j + 1) at k + nx, never before its cell, so a pass from the last
 * cell back moves each value before anything overwrites it; the edge faces
 * get 0.  The same divisions as the copy into separate arrays. */
static void lay_faces(rp_direct *w, double dt_s)
{
    const rp_grid *g = &w->d->g;
    double *e = w->vol_e, *no = w->vol_n;
    for (int j = g->ny - 1; j >= 0; j--)
        for (int i = g->nx - 1; i >= 0; i--) {
            size_t k = rp_idx(g, i, j);
            double ve = e[k], vn = no[k];
            e[rp_fx(g, i + 1, j)] = i + 1 < g->nx ? ve / (g->dy * dt_s) : 0.0;
            no[rp_fy(g, i, j + 1)] = j + 1 < g->ny ? vn / (g->dx * dt_s) : 0.0;
        }
    for (int j = 0; j < g->ny; j++)
        e[rp_fx(g, 0, j)] = 0.0;
    for (int i = 0; i < g->nx; i++)
        no[rp_fy(g, i, 0)] = 0.0;
    w->faces_laid = 1;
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
    if (!w->vol_e)
        return rp_fail(err, RP_ERR_INTERNAL, "direct flux: the solver was made without the flux");
    if (!w->last_h)
        return rp_fail(err, RP_ERR_INTERNAL, "direct flux: no step yet");
    if (!w->recorded)
        return rp_fail(err, RP_ERR_INTERNAL, "direct flux: the last step did not record its moves "
                       "(rp_direct_record_next)");
    const double *h = w->last_h;
    if (w->faces_laid) { /* the caller's arrays, laid out by an earlier call */
        if (qx != w->vol_e || qy != w->vol_n)
            return rp_fail(err, RP_ERR_INTERNAL, "direct flux: asked again into other arrays");
        if (rep_out)
            *rep_out = w->laid_rep;
        return RP_OK;
    }
    if (qx == w->vol_e && qy == w->vol_n) { /* the caller's arrays (opts.face_x, face_y) */
        lay_faces(w, dt_s);
    } else {
        /* the face volumes, by the cell west or south of each face; the
         * domain's edge faces carry nothing */
        memset(qx, 0, rp_nfx(g) * sizeof *qx);
        memset(qy, 0, rp_nfy(g) * sizeof *qy);
        for (int j = 0; j < g->ny; j++)
            for (int i = 0; i < g->nx; i++) {
                size_t k = rp_idx(g, i, j);
                if (i + 1 < g->nx)
                    qx[rp_fx(g, i + 1, j)] = w->vol_e[k] / (g->dy * dt_s);
                if (j + 1 < g->ny)
                    qy[rp_fy(g, i, j + 1)] = w->vol_n[k] / (g->dx * dt_s);
            }
    }
    /* mark becomes the region map (-1 outside); the flood stamps restart */
    memset(w->mark, 0xff, n * sizeof *w->mark);
    w->warm_best = 0;
    w->warm_taken = 0;
    rp_status st = RP_OK;
    for (size_t k0 = 0; k0 < n && st == RP_OK; k0++) {
        if ((w->flags[k0] & (F_FLOODED | F_SEEN)) != F_FLOODED)
            continue;
        size_t m = region_of(w, h, (uint32_t)k0);
        if (m == 0)
            st = rp_fail(err, RP_ERR_INTERNAL, "out of memory for the lake flux");
        else if (m > 1)
            st = region_flux(w, m, dt_s, qx, qy, &rep, err);
    }
    for (size_t k = 0; k < n; k++)
        w->flags[k] &= (uint8_t)~F_SEEN;
    free(w->phi); /* scratch of the largest lake: not kept between snapshots */
    free(w->pdir);
    w->phi = NULL;
    w->pdir = NULL;
    w->cap_scratch = 0;
    release_lists(w);
    if (w->faces_laid) { /* asked again, it gives the faces laid: no balance is read */
        free(w->bal);
        w->bal = NULL;
    }
    rep.complete = rep.regions_short == 0;
    if (rep_out)
        *rep_out = rep;
    w->laid_rep = rep;
    return st;
}
