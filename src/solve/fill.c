/* fill.c - steady-state references: Priority-Flood for water, fast
 * marching with an obstacle for sand, and the lakes they hold (fill.h).
 *
 * Water.  The filled surface H(k) = min over paths to an outlet of the
 * highest h0 on the path is built outward from the outlets in order of
 * rising H (Barnes, Lehman & Mulla 2014, Algorithm 1): when a cell c
 * leaves the priority queue its value is final, and each unvisited
 * neighbour n gets H(n) = max(h0(n), H(c)).  The improved variant
 * (Algorithm 2 of the same paper) sends the neighbours that are raised to
 * H(c) through a FIFO queue, since they all carry the same value.  Zhou,
 * Sun & Fu 2016 go further: a neighbour n higher than H(c) is final at
 * h0(n) too, and so is every cell reached from it by a path that never
 * descends; those are traced through a second FIFO queue, and a traced
 * cell enters the priority queue only when it borders an unvisited cell
 * lower than itself, whose value it cannot yet decide.
 *
 * Sand.  Fast marching (Sethian 1996) ordered by h: an accepted cell
 * updates its four neighbours with the upwind solution u of
 *     ((u - hx)^+ / dx)^2 + ((u - hy)^+ / dy)^2 = gamma^2,
 * hx, hy the lower accepted neighbour in x and in y (one-sided when only
 * one exists or the two-sided root falls below the larger), and the
 * obstacle is h = max(h0, u).  Since every update is at least the value
 * it came from, the heap order stays monotone as in Dijkstra's method.
 */
#include "repose/solve/fill.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "repose/core/pq.h"

/* A FIFO of padded indices.  It is drained completely before the flood
 * moves on, so head and tail are reset whenever it empties and the array
 * only ever holds one depression or one slope at a time. */
typedef struct {
    size_t *a;
    size_t head, tail, cap;
} fifo;

static int fifo_push(fifo *q, size_t p)
{
    if (q->tail == q->cap) {
        if (q->head > 0 && q->head >= q->cap / 2) {
            /* Slide the live part down rather than grow. */
            memmove(q->a, q->a + q->head, (q->tail - q->head) * sizeof *q->a);
            q->tail -= q->head;
            q->head = 0;
        } else {
            size_t cap = q->cap ? 2 * q->cap : 4096;
            size_t *a = realloc(q->a, cap * sizeof *a);
            if (!a)
                return -1;
            q->a = a;
            q->cap = cap;
        }
    }
    q->a[q->tail++] = p;
    return 0;
}

static inline int fifo_empty(const fifo *q) { return q->head == q->tail; }

static inline size_t fifo_pop(fifo *q)
{
    size_t p = q->a[q->head++];
    if (q->head == q->tail)
        q->head = q->tail = 0;
    return p;
}

/* The sand march runs on a padded copy of the grid: one ring of cells
 * around it (and every WALL cell) is marked accepted from the start with
 * no value, so that the four neighbours of a cell are always p +- 1 and
 * p +- (nx + 2), with no bounds test.  Padded index p of cell (i, j) is
 * (j + 1) * (nx + 2) + (i + 1). */
typedef struct {
    int nx, ny;
    size_t w;          /* padded row length nx + 2 */
    size_t np;         /* padded cell count */
    double *z;         /* h0, then the surface, on the padded grid */
    uint8_t *seen;     /* 1 once accepted (and on the ring and WALLs) */
} pad;

static void pad_free(pad *P)
{
    free(P->z);
    free(P->seen);
}

static rp_status pad_init(pad *P, const rp_domain *d, rp_error *err)
{
    memset(P, 0, sizeof *P);
    const rp_grid *g = &d->g;
    P->nx = g->nx;
    P->ny = g->ny;
    P->w = (size_t)g->nx + 2;
    P->np = P->w * ((size_t)g->ny + 2);
    P->z = malloc(P->np * sizeof *P->z);
    P->seen = malloc(P->np);
    if (!P->z || !P->seen) {
        pad_free(P);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the fill of a %d x %d grid",
                       g->nx, g->ny);
    }
    memset(P->seen, 1, P->np);
    for (size_t p = 0; p < P->np; p++)
        P->z[p] = INFINITY;
    for (int j = 0; j < g->ny; j++) {
        size_t p = (size_t)(j + 1) * P->w + 1;
        const size_t k0 = rp_idx(g, 0, j);
        for (int i = 0; i < g->nx; i++, p++) {
            size_t k = k0 + (size_t)i;
            if (d->type[k] == RP_CELL_WALL)
                continue;
            P->z[p] = d->h0[k];
            P->seen[p] = 0;
        }
    }
    return RP_OK;
}

static inline size_t pad_index(const pad *P, int i, int j)
{
    return (size_t)(j + 1) * P->w + (size_t)(i + 1);
}

/* Copy the padded surface back to grid order; cells never visited (and
 * not WALL) reach no outlet and keep h0. */
static void pad_unload(const pad *P, const rp_domain *d, double *out,
                       size_t *n_undrained)
{
    size_t und = 0;
    for (int j = 0; j < P->ny; j++) {
        size_t p = pad_index(P, 0, j);
        size_t k = rp_idx(&d->g, 0, j);
        for (int i = 0; i < P->nx; i++, p++, k++) {
            if (d->type[k] == RP_CELL_WALL) {
                out[k] = d->h0[k];
                continue;
            }
            if (!P->seen[p]) {
                und++;
                out[k] = d->h0[k];
            } else {
                out[k] = P->z[p];
            }
        }
    }
    if (n_undrained)
        *n_undrained = und;
}

/* ---- water ---------------------------------------------------------- */

/* The water flood works in place on the output array, in grid order.  A
 * flag byte per cell says whether it was visited and whether it lies on
 * the grid's perimeter: interior cells find their neighbours at fixed
 * offsets, and only perimeter cells pay for bounds tests.  (A padded copy
 * would spare even that, at the price of copying every height in and out,
 * which costs more than the few perimeter tests.) */
enum { F_SEEN = 1, F_EDGE = 2, F_QUEUED = 4 /* waiting in the priority queue */ };

typedef struct {
    int nx, ny;
    double *z;        /* h0, raised in place to the filled surface */
    uint8_t *fl;      /* F_SEEN | F_EDGE */
    ptrdiff_t off[8];
    int noff;
    const uint8_t *type; /* the domain's cell types */
    int walls;           /* 8 neighbours and some WALL: corners may be shut */
} flood;

/* Faces first, then corners: the order in which neighbours are visited,
 * which fixes insertion order and so the tie-breaking. */
static const int NB_DI[8] = {1, 0, -1, 0, 1, -1, -1, 1};
static const int NB_DJ[8] = {0, 1, 0, -1, 1, 1, -1, -1};

/* Is the way from c to its corner neighbour s (s >= 4, inside the grid)
 * shut, both cells beside the corner being WALLs?  Water does not pass
 * there, as in the direct step's stencil (direct.c, neighbours_slow). */
static inline int corner_shut(const flood *F, size_t c, int s)
{
    return s >= 4 && F->walls &&
           F->type[(size_t)((ptrdiff_t)c + NB_DI[s])] == RP_CELL_WALL &&
           F->type[(size_t)((ptrdiff_t)c + (ptrdiff_t)NB_DJ[s] * F->nx)] == RP_CELL_WALL;
}

/* The unvisited neighbours of c, in NB order, into nb; their count. */
static inline int unseen_neighbours(const flood *F, size_t c, size_t nb[8])
{
    int m = 0;
    if (!(F->fl[c] & F_EDGE)) {
        for (int s = 0; s < F->noff; s++) {
            size_t n = (size_t)((ptrdiff_t)c + F->off[s]);
            if (!(F->fl[n] & F_SEEN) && !corner_shut(F, c, s))
                nb[m++] = n;
        }
        return m;
    }
    int i = (int)(c % (size_t)F->nx), j = (int)(c / (size_t)F->nx);
    for (int s = 0; s < F->noff; s++) {
        int a = i + NB_DI[s], b = j + NB_DJ[s];
        if (a < 0 || b < 0 || a >= F->nx || b >= F->ny)
            continue;
        size_t n = (size_t)b * (size_t)F->nx + (size_t)a;
        if (!(F->fl[n] & F_SEEN) && !corner_shut(F, c, s))
            nb[m++] = n;
    }
    return m;
}

/* Does a neighbour of n wait in the priority queue at a level <= level? */
static inline int queued_beside(const flood *F, size_t n, double level)
{
    if (!(F->fl[n] & F_EDGE)) {
        for (int s = 0; s < F->noff; s++) {
            size_t m = (size_t)((ptrdiff_t)n + F->off[s]);
            if ((F->fl[m] & F_QUEUED) && F->z[m] <= level && !corner_shut(F, n, s))
                return 1;
        }
        return 0;
    }
    int i = (int)(n % (size_t)F->nx), j = (int)(n / (size_t)F->nx);
    for (int s = 0; s < F->noff; s++) {
        int a = i + NB_DI[s], b = j + NB_DJ[s];
        if (a < 0 || b < 0 || a >= F->nx || b >= F->ny)
            continue;
        size_t m = (size_t)b * (size_t)F->nx + (size_t)a;
        if ((F->fl[m] & F_QUEUED) && F->z[m] <= level && !corner_shut(F, n, s))
            return 1;
    }
    return 0;
}

/* Does OUTLET cell k have an ACTIVE neighbour on F's stencil?  Only those
 * seed the flood: an outlet amid outlets and walls can give no cell a
 * level (on spDataLarge_nz_elev, 83 % sea, 1.35 million nodata outlets
 * went through the heap for nothing, 5.3 times richdem's time). */
static int touches_active(const flood *F, const rp_domain *d, size_t k)
{
    int i = (int)(k % (size_t)F->nx), j = (int)(k / (size_t)F->nx);
    for (int s = 0; s < F->noff; s++) {
        int a = i + NB_DI[s], b = j + NB_DJ[s];
        if (a >= 0 && b >= 0 && a < F->nx && b < F->ny &&
            d->type[(size_t)b * (size_t)F->nx + (size_t)a] == RP_CELL_ACTIVE && !corner_shut(F, k, s))
            return 1;
    }
    return 0;
}

/* Flags from the domain; every OUTLET cell beside an ACTIVE one seeds the
 * queue, in grid order; the others are only marked seen. */
static int flood_init(flood *F, const rp_domain *d, int connectivity, double *z, uint8_t *fl,
                      rp_pq *q)
{
    const rp_grid *g = &d->g;
    F->nx = g->nx;
    F->ny = g->ny;
    F->z = z;
    F->fl = fl;
    F->noff = connectivity;
    F->type = d->type;
    F->walls = connectivity == 8 && d->n_wall > 0;
    for (int s = 0; s < 8; s++)
        F->off[s] = (ptrdiff_t)NB_DJ[s] * g->nx + NB_DI[s];
    size_t n = rp_ncells(g);
    memcpy(z, d->h0, n * sizeof *z);
    for (size_t k = 0; k < n; k++)
        fl[k] = d->type[k] == RP_CELL_ACTIVE ? 0 : F_SEEN;
    for (int i = 0; i < g->nx; i++) {
        fl[rp_idx(g, i, 0)] |= F_EDGE;
        fl[rp_idx(g, i, g->ny - 1)] |= F_EDGE;
    }
    for (int j = 0; j < g->ny; j++) {
        fl[rp_idx(g, 0, j)] |= F_EDGE;
        fl[rp_idx(g, g->nx - 1, j)] |= F_EDGE;
    }
    for (size_t k = 0; k < n; k++)
        if (d->type[k] == RP_CELL_OUTLET && touches_active(F, d, k)) {
            fl[k] |= F_QUEUED;
            if (rp_pq_push(q, z[k], (uint32_t)k) != 0)
                return -1;
        }
    return 0;
}

/* Barnes et al. 2014, Algorithm 1. */
static int flood_original(flood *F, rp_pq *q)
{
    double *z = F->z;
    size_t nb[8];
    while (!rp_pq_empty(q)) {
        size_t c = rp_pq_pop(q).cell;
        double level = z[c];
        int m = unseen_neighbours(F, c, nb);
        for (int s = 0; s < m; s++) {
            size_t n = nb[s];
            F->fl[n] |= F_SEEN;
            if (z[n] < level)
                z[n] = level;
            if (rp_pq_push(q, z[n], n) != 0)
                return -1;
        }
    }
    return 0;
}

/* Barnes et al. 2014, Algorithm 2: cells at or below the spill level go
 * through the FIFO `pit`, which is served before the priority queue. */
static int flood_improved(flood *F, rp_pq *q, fifo *pit)
{
    double *z = F->z;
    size_t nb[8];
    while (!fifo_empty(pit) || !rp_pq_empty(q)) {
        size_t c = !fifo_empty(pit) ? fifo_pop(pit) : rp_pq_pop(q).cell;
        double level = z[c];
        int m = unseen_neighbours(F, c, nb);
        for (int s = 0; s < m; s++) {
            size_t n = nb[s];
            F->fl[n] |= F_SEEN;
            if (z[n] <= level) {
                z[n] = level;
                if (fifo_push(pit, n) != 0)
                    return -1;
            } else if (rp_pq_push(q, z[n], n) != 0) {
                return -1;
            }
        }
    }
    return 0;
}

/* The unseen neighbours of cell c, seen now: those no higher than level
 * are raised to it and join the depression (pit); higher ones go to the
 * trace queue. */
static int spread_from(flood *F, size_t c, double level, fifo *pit, fifo *trace)
{
    size_t nb[8];
    int m = unseen_neighbours(F, c, nb);
    for (int s = 0; s < m; s++) {
        size_t n = nb[s];
        F->fl[n] |= F_SEEN;
        if (F->z[n] <= level) {
            F->z[n] = level;
            if (fifo_push(pit, n) != 0)
                return -1;
        } else if (fifo_push(trace, n) != 0) {
            return -1;
        }
    }
    return 0;
}

/* Zhou, Sun & Fu 2016: as Algorithm 2, plus the trace queue of cells on
 * slopes that are final at their own height. */
static int flood_zhou(flood *F, rp_pq *q, fifo *pit, fifo *trace)
{
    double *z = F->z;
    uint8_t *fl = F->fl;
    size_t nb[8];
    while (!rp_pq_empty(q)) {
        size_t c = rp_pq_pop(q).cell;
        fl[c] &= (uint8_t)~F_QUEUED;
        double level = z[c];
        int m;
        /* c, then the depression reached from it, all at `level`: its
         * cells are final by the argument of Algorithm 2; higher rim cells
         * are final at their own height and go to the trace. */
        if (spread_from(F, c, level, pit, trace) != 0)
            return -1;
        while (!fifo_empty(pit))
            if (spread_from(F, fifo_pop(pit), level, pit, trace) != 0)
                return -1;
        /* Slopes: a neighbour at least as high as a final cell t is final
         * at its own height (the path through t never rises above it).  A
         * lower unvisited neighbour may still find a lower way out, so t
         * waits in the priority queue until its turn comes. */
        while (!fifo_empty(trace)) {
            size_t t = fifo_pop(trace);
            double zt = z[t];
            int wait = 0;
            m = unseen_neighbours(F, t, nb);
            for (int s = 0; s < m; s++) {
                size_t n = nb[s];
                if (z[n] < zt) {
                    /* t need not wait for n when a cell no higher than t
                     * already waits beside n: that one will reach n first
                     * and give it as low a level as t could (the "true
                     * border cell" test of Zhou et al., made exact by
                     * asking for a cell that is in the queue). */
                    if (!wait && !queued_beside(F, n, zt))
                        wait = 1;
                    continue;
                }
                fl[n] |= F_SEEN;
                if (fifo_push(trace, n) != 0)
                    return -1;
            }
            if (wait) {
                if (rp_pq_push(q, zt, t) != 0)
                    return -1;
                fl[t] |= F_QUEUED;
            }
        }
    }
    return 0;
}

rp_status rp_fill_water_variant(const rp_domain *d, int connectivity,
                                rp_fill_variant variant, double *filled,
                                size_t *n_undrained, rp_error *err)
{
    if (connectivity != 4 && connectivity != 8)
        return rp_fail(err, RP_ERR_INTERNAL, "fill: connectivity must be 4 or 8, not %d",
                       connectivity);
    if (variant != RP_FILL_ORIGINAL && variant != RP_FILL_IMPROVED && variant != RP_FILL_ZHOU)
        return rp_fail(err, RP_ERR_INTERNAL, "fill: unknown Priority-Flood variant %d",
                       (int)variant);
    size_t n = rp_ncells(&d->g);
    if (n >= UINT32_MAX)
        return rp_fail(err, RP_ERR_INPUT, "fill: a grid of %zu cells is beyond its 32-bit cell "
                       "indices (at most %u)", n, UINT32_MAX - 1);
    uint8_t *fl = malloc(n ? n : 1);
    if (!fl)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the fill of a %d x %d grid",
                       d->g.nx, d->g.ny);
    rp_pq q;
    rp_pq_init(&q);
    fifo pit = {0}, trace = {0};
    flood F;
    int rc = flood_init(&F, d, connectivity, filled, fl, &q);
    if (rc == 0) {
        if (variant == RP_FILL_ORIGINAL) rc = flood_original(&F, &q);
        else if (variant == RP_FILL_IMPROVED) rc = flood_improved(&F, &q, &pit);
        else rc = flood_zhou(&F, &q, &pit, &trace);
    }
    rp_status st = RP_OK;
    if (rc == 0) {
        /* Cells never reached drain nowhere: they keep h0 (untouched in
         * place), and are counted. */
        size_t und = 0;
        for (size_t k = 0; k < n; k++)
            und += !(fl[k] & F_SEEN);
        if (n_undrained)
            *n_undrained = und;
    } else {
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory in the fill of a %d x %d grid",
                     d->g.nx, d->g.ny);
    }
    free(pit.a);
    free(trace.a);
    rp_pq_free(&q);
    free(fl);
    return st;
}

rp_status rp_fill_water(const rp_domain *d, int connectivity, double *filled, rp_error *err)
{
    return rp_fill_water_variant(d, connectivity, RP_FILL_ZHOU, filled, NULL, err);
}

/* ---- sand ----------------------------------------------------------- */

/* The upwind eikonal update of one cell from its lower accepted
 * neighbours hx (in x, spacing dx) and hy (in y); INFINITY = none. */
static double eikonal(double hx, double hy, double dx, double dy, double gamma)
{
    double ux = hx + gamma * dx, uy = hy + gamma * dy;
    double one = ux < uy ? ux : uy;
    if (!isfinite(hx) || !isfinite(hy))
        return one;
    /* a (u - hx)^2 + b (u - hy)^2 = gamma^2 with a = 1/dx^2, b = 1/dy^2. */
    double a = 1.0 / (dx * dx), b = 1.0 / (dy * dy);
    double disc = (a + b) * gamma * gamma - a * b * (hx - hy) * (hx - hy);
    if (disc < 0.0)
        return one;
    double u = (a * hx + b * hy + sqrt(disc)) / (a + b);
    if (u < hx || u < hy)
        return one;
    return u < one ? u : one;
}

rp_status rp_fill_sand(const rp_domain *d, double gamma, double *surface,
                       size_t *n_undrained, rp_error *err)
{
    if (!(gamma > 0.0) || !isfinite(gamma))
        return rp_fail(err, RP_ERR_INTERNAL, "sand fill: gamma must be positive and finite, not %g",
                       gamma);
    pad P;
    rp_status st = pad_init(&P, d, err);
    if (st != RP_OK)
        return st;
    /* h: the marching values, INFINITY until first reached; P.z keeps h0.
     * P.seen: 1 = accepted (or outside the domain), 0 = not yet. */
    double *h = malloc(P.np * sizeof *h);
    rp_pq q;
    rp_pq_init(&q);
    int rc = h ? 0 : -1;
    if (rc == 0) {
        for (size_t p = 0; p < P.np; p++)
            h[p] = INFINITY;
        for (int j = 0; j < P.ny && rc == 0; j++)
            for (int i = 0; i < P.nx; i++) {
                size_t k = rp_idx(&d->g, i, j);
                if (d->type[k] != RP_CELL_OUTLET)
                    continue;
                size_t p = pad_index(&P, i, j);
                h[p] = P.z[p];
                if (rp_pq_push(&q, h[p], p) != 0) {
                    rc = -1;
                    break;
                }
            }
    }
    const double dx = d->g.dx, dy = d->g.dy;
    const ptrdiff_t w = (ptrdiff_t)P.w;
    const ptrdiff_t off4[4] = {1, w, -1, -w};
    /* The accepted value of a padded cell, INFINITY when not accepted. */
#define ACC(p) (P.seen[p] && isfinite(h[p]) ? h[p] : INFINITY)
    while (rc == 0 && !rp_pq_empty(&q)) {
        rp_pq_item c = rp_pq_pop(&q);
        if (P.seen[c.cell] || c.key > h[c.cell])
            continue; /* a stale entry: the cell was reached lower since */
        P.seen[c.cell] = 1;
        for (int s = 0; s < 4; s++) {
            size_t n = (size_t)((ptrdiff_t)c.cell + off4[s]);
            if (P.seen[n])
                continue;
            double ax = ACC(n - 1), bx = ACC(n + 1);
            double ay = ACC(n - P.w), by = ACC(n + P.w);
            double u = eikonal(ax < bx ? ax : bx, ay < by ? ay : by, dx, dy, gamma);
            if (u < P.z[n])
                u = P.z[n]; /* the obstacle: sand rests on the support */
            if (u < h[n]) {
                h[n] = u;
                if (rp_pq_push(&q, u, n) != 0) {
                    rc = -1;
                    break;
                }
            }
        }
    }
#undef ACC
    if (rc == 0) {
        /* Hand the marching values to the unloader: cells never accepted
         * keep h0 and count as undrained. */
        for (size_t p = 0; p < P.np; p++)
            if (P.seen[p] && isfinite(h[p]))
                P.z[p] = h[p];
        pad_unload(&P, d, surface, n_undrained);
    } else {
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory in the sand fill of a %d x %d grid",
                     d->g.nx, d->g.ny);
    }
    free(h);
    rp_pq_free(&q);
    pad_free(&P);
    return st;
}

/* Labelling by runs: each row's runs of masked cells are joined (union
 * find, path halving) with the runs of the row below that they touch
 * (overlapping columns; one column wider on the 8-stencil), then numbered
 * in the order of their first run, which is grid order of the first cell.
 * Sequential passes over the mask, instead of a depth-first walk that
 * jumps about the grid (which took 2.6 s on a 4096^2 DEM of large
 * lakes). */
typedef struct {
    int32_t i0, i1; /* columns [i0, i1] */
    uint32_t up;    /* union-find parent; then the root itself */
    int32_t lab;    /* the label, on roots */
} run;

static uint32_t find_root(run *r, uint32_t x)
{
    while (r[x].up != x) {
        r[x].up = r[r[x].up].up;
        x = r[x].up;
    }
    return x;
}

/* On the 8-stencil two runs of neighbouring rows that share no column
 * touch at one corner only; the corner is shut, as in the direct step and
 * the fill, when both cells beside it are WALL (type may be NULL: none
 * is).  a is the run of row j, b the run of row j - 1. */
static int corner_joins(const rp_grid *g, const uint8_t *type, int j, const run *a,
                        const run *b)
{
    if (!type || (b->i1 >= a->i0 && b->i0 <= a->i1))
        return 1; /* no walls, or they share a column: face neighbours */
    /* the corner between (ia, j) and (ib, j - 1); beside it (ib, j) and (ia, j - 1) */
    int ia = b->i1 < a->i0 ? a->i0 : a->i1, ib = b->i1 < a->i0 ? b->i1 : b->i0;
    size_t w = (size_t)g->nx;
    return !(type[(size_t)j * w + (size_t)ib] == RP_CELL_WALL &&
             type[(size_t)(j - 1) * w + (size_t)ia] == RP_CELL_WALL);
}

/* mask: a byte a cell, or NULL when labels itself holds the mask (nonzero
 * where masked) on entry; it is read only while the runs are built, before
 * labels is written. */
static rp_status label_mask(const rp_grid *g, const uint8_t *mask, const uint8_t *type,
                            int connectivity, int32_t *labels, int *n_labels, rp_error *err)
{
    if (connectivity != 4 && connectivity != 8)
        return rp_fail(err, RP_ERR_INTERNAL, "lake labels: connectivity must be 4 or 8, not %d",
                       connectivity);
    size_t n = rp_ncells(g);
    *n_labels = 0;
    run *r = NULL;
    size_t nr = 0, cap = 0;
    size_t *row0 = malloc(((size_t)g->ny + 1) * sizeof *row0);
    if (!row0)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory labelling lakes");
    const int wide = connectivity == 8;
    for (int j = 0; j < g->ny; j++) {
        row0[j] = nr;
        const size_t row = (size_t)j * (size_t)g->nx;
        const uint8_t *m = mask ? mask + row : NULL;
        const int32_t *m32 = labels + row;
#define MASKED(i) (m ? m[i] != 0 : m32[i] != 0)
        size_t below = j > 0 ? row0[j - 1] : 0, below_end = j > 0 ? row0[j] : 0;
        for (int i = 0; i < g->nx;) {
            if (!MASKED(i)) {
                i++;
                continue;
            }
            int i0 = i;
            while (i < g->nx && MASKED(i))
                i++;
#undef MASKED
            if (nr == cap) {
                size_t c2 = cap ? 2 * cap : 4096;
                run *r2 = realloc(r, c2 * sizeof *r2);
                if (!r2) {
                    free(r);
                    free(row0);
                    return rp_fail(err, RP_ERR_INTERNAL, "out of memory labelling lakes");
                }
                r = r2;
                cap = c2;
            }
            r[nr] = (run){i0, i - 1, (uint32_t)nr, 0};
            /* the runs below that touch this one */
            while (below < below_end && r[below].i1 < i0 - wide)
                below++;
            for (size_t b = below; b < below_end && r[b].i0 <= i - 1 + wide; b++) {
                if (wide && !corner_joins(g, type, j, &r[nr], &r[b]))
                    continue;
                uint32_t x = find_root(r, (uint32_t)nr), y = find_root(r, (uint32_t)b);
                if (x != y) {
                    if (x < y) r[y].up = x;
                    else r[x].up = y;
                }
            }
            nr++;
        }
    }
    row0[g->ny] = nr;
    /* every run to its root (the lowest run of its component, since the
     * smaller index always becomes the parent), then the roots numbered in
     * order */
    int32_t next = 0;
    for (size_t q = 0; q < nr; q++) {
        r[q].up = find_root(r, (uint32_t)q);
        if (r[q].up == q) {
            if (next == INT32_MAX) {
                free(r);
                free(row0);
                return rp_fail(err, RP_ERR_INTERNAL, "lake labels: more than %d lakes",
                               INT32_MAX - 1);
            }
            r[q].lab = ++next;
        }
    }
    for (size_t k = 0; k < n; k++)
        labels[k] = 0;
    for (int j = 0; j < g->ny; j++)
        for (size_t q = row0[j]; q < row0[j + 1]; q++) {
            int32_t lab = r[r[q].up].lab, *L = labels + (size_t)j * (size_t)g->nx;
            for (int i = r[q].i0; i <= r[q].i1; i++)
                L[i] = lab;
        }
    free(r);
    free(row0);
    *n_labels = (int)next;
    return RP_OK;
}

rp_status rp_label_mask(const rp_grid *g, const uint8_t *mask, int connectivity,
                        int32_t *labels, int *n_labels, rp_error *err)
{
    return label_mask(g, mask, NULL, connectivity, labels, n_labels, err);
}

/* depth of cell k from a depth array, or from a surface (surface - h0) */
static inline double depth_at(const rp_domain *d, const double *v, int is_surface, size_t k)
{
    if (!is_surface)
        return v[k];
    return d->type[k] == RP_CELL_WALL ? 0.0 : v[k] - d->h0[k];
}

static rp_status label_lakes(const rp_domain *d, const double *v, int is_surface,
                             double threshold_m, int connectivity, int32_t *labels,
                             int *n_lakes, rp_error *err)
{
    size_t n = rp_ncells(&d->g);
    /* the mask in labels' own array: a byte a cell less at a fill's peak */
    for (size_t k = 0; k < n; k++)
        labels[k] = d->type[k] != RP_CELL_WALL && depth_at(d, v, is_surface, k) > threshold_m;
    return label_mask(&d->g, NULL, d->type, connectivity, labels, n_lakes, err);
}

rp_status rp_label_lakes(const rp_domain *d, const double *depth, double threshold_m,
                         int connectivity, int32_t *labels, int *n_lakes, rp_error *err)
{
    return label_lakes(d, depth, 0, threshold_m, connectivity, labels, n_lakes, err);
}

rp_status rp_label_lakes_surface(const rp_domain *d, const double *surface, double threshold_m,
                                 int connectivity, int32_t *labels, int *n_lakes, rp_error *err)
{
    return label_lakes(d, surface, 1, threshold_m, connectivity, labels, n_lakes, err);
}

static rp_status lake_stats(const rp_domain *d, const double *v, int is_surface,
                            const int32_t *labels, int n_lakes, rp_lake *lakes, rp_error *err)
{
    const double cell = d->g.dx * d->g.dy;
    for (int l = 0; l < n_lakes; l++) {
        rp_lake *L = &lakes[l];
        memset(L, 0, sizeof *L);
        L->label = l + 1;
        L->max_depth_m = -INFINITY;
        L->level_min_m = INFINITY;
        L->level_max_m = -INFINITY;
    }
    size_t n = rp_ncells(&d->g);
    for (size_t k = 0; k < n; k++) {
        int32_t lab = labels[k];
        if (lab <= 0)
            continue;
        if (lab > n_lakes)
            return rp_fail(err, RP_ERR_INTERNAL, "lake statistics: label %d above the count %d",
                           (int)lab, n_lakes);
        rp_lake *L = &lakes[lab - 1];
        double depth = depth_at(d, v, is_surface, k);
        double level = d->h0[k] + depth;
        L->cells++;
        L->volume_m3 += depth * cell;
        if (depth > L->max_depth_m) {
            L->max_depth_m = depth;
            L->deepest = k;
        }
        if (level < L->level_min_m) L->level_min_m = level;
        if (level > L->level_max_m) L->level_max_m = level;
    }
    for (int l = 0; l < n_lakes; l++)
        lakes[l].area_m2 = (double)lakes[l].cells * cell;
    return RP_OK;
}

rp_status rp_lake_stats(const rp_domain *d, const double *depth,
                        const int32_t *labels, int n_lakes, rp_lake *lakes,
                        rp_error *err)
{
    return lake_stats(d, depth, 0, labels, n_lakes, lakes, err);
}

rp_status rp_lake_stats_surface(const rp_domain *d, const double *surface,
                                const int32_t *labels, int n_lakes, rp_lake *lakes,
                                rp_error *err)
{
    return lake_stats(d, surface, 1, labels, n_lakes, lakes, err);
}
