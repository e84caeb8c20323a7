/* region_mg.c - conjugate gradients with an aggregation multigrid V-cycle
 * for the Neumann Laplacian of a set of grid cells (region_mg.h).
 *
 * Level 0 is the region itself: its operator is never stored, only one
 * byte per cell saying which of its neighbours are in the region (the
 * weights are the three constants of the graph).  Levels 1, 2, ... are
 * stored: each cell's coordinates (i >> l, j >> l), up to 8 neighbours and
 * their summed weights.  Cells of every level are kept in grid order (row
 * by row), so that a level is built from the one below by merging its rows
 * in pairs, in one pass, with no map of the grid.
 */
#include "repose/core/region_mg.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "repose/core/grid.h"
/* The coarse correction is scaled by 1.9: with piecewise constant
 * prolongation the Galerkin coarse operator of a 2 x 2 aggregation is about
 * half as stiff as the error it must correct, and unscaled V-cycles took
 * 93 PCG iterations on a 628,301-cell disk where 1.5 took 27, 1.8 13 and
 * 1.9 10 (to 6e-8; 2.0 is the edge of positive definiteness). */
#define RMG_ALPHA 1.9
/* Semi-coarsening (below): the over-correction of a 2 x 1 aggregation.
 * Not sensitive: 1.0 to 1.9 gave 16 iterations at wx/wy = 3.4. */
#define RMG_ALPHA_SEMI 1.4
/* Coarsen along one direction when its mean edge weight is more than
 * RMG_STRONG times the other's (1.5 and 1.3 took 20 iterations at
 * wx/wy = 3.4 where 2.0 took 16). */
#define RMG_STRONG 2.0
/* CG steps behind the energy-error estimate (a delay of 4 misses the tail
 * by about 0.6^8, 2 %, at the 0.6 contraction of hard regions). */
#define RMG_DELAY 4




const int RP_RMG_DI[8] = {1, -1, 0, 0, 1, -1, 1, -1};
const int RP_RMG_DJ[8] = {0, 0, 1, -1, 1, 1, -1, -1};
const int RP_RMG_OPP[8] = {1, 0, 3, 2, 7, 6, 5, 4};

/* The direction index of offset (di, dj), both in {-1, 0, 1}, not both 0. */
static const int8_t DIR_OF[9] = {7, 3, 6, 1, -1, 0, 5, 2, 4};
#define DIR(di, dj) DIR_OF[((dj) + 1) * 3 + ((di) + 1)]

int rp_rmg_edge_open(const rp_rmg_graph *g, int i, int j, int s)
{
    int a = i + RP_RMG_DI[s], b = j + RP_RMG_DJ[s];
    if (a < 0 || b < 0 || a >= g->nx || b >= g->ny)
        return 0;
    if (s < 4 || !g->type)
        return 1;
    /* a corner: shut only when both cells beside it are WALL */
    return !(g->type[(size_t)j * (size_t)g->nx + (size_t)a] == RP_CELL_WALL &&
             g->type[(size_t)b * (size_t)g->nx + (size_t)i] == RP_CELL_WALL);
}

double rp_rmg_edge_weight(const rp_rmg_graph *g, int s)
{
    return s < 2 ? g->wx : s < 4 ? g->wy : g->wd;
}

/* A coarse level. */
typedef struct {
    size_t m;
    int32_t *ci, *cj;  /* coordinates at this level */
    int32_t *nb;       /* 8 slots per cell: neighbour index, the first cnt used */
    double *w;         /* 8 slots per cell: summed fine edge weights */
    uint8_t *cnt;      /* neighbours of each cell */
    double *diag;      /* 1 / (sum of the cell's weights) */
    double *x, *b;
    int32_t *up;       /* the cell's aggregate on the next level */
    double ax, ay;     /* mean weight of its x-edges and of its y-edges */
    double alpha;      /* over-correction of the correction from this level */
} level;

typedef struct {
    const rp_rmg_graph *g;
    const uint32_t *cells;
    const int32_t *pos;
    size_t m;
    int nconn;
    uint8_t *mask;     /* level 0: bit s = neighbour s is in the region */
    double wt[8], diag0[256], inv0[256];
    ptrdiff_t off[8];  /* grid offset of direction s */
    int32_t *up0;      /* level 0 cell -> level 1 aggregate */
    double ax0, ay0;   /* level 0: mean x- and y-edge weights */
    level *lv;         /* lv[0] = level 1 */
    int nlv;
} mg;

static void mg_free(mg *M)
{
    free(M->mask);
    free(M->up0);
    for (int l = 0; l < M->nlv; l++) {
        level *L = &M->lv[l];
        free(L->ci);
        free(L->cj);
        free(L->nb);
        free(L->w);
        free(L->cnt);
        free(L->diag);
        free(L->x);
        free(L->b);
        free(L->up);
    }
    free(M->lv);
}

/* Coordinates of cell a of level l (0 = the region). */
static inline void coord(const mg *M, int l, size_t a, int *i, int *j)
{
    if (l == 0) {
        uint32_t k = M->cells[a];
        *i = (int)(k % (uint32_t)M->g->nx);
        *j = (int)(k / (uint32_t)M->g->nx);
    } else {
        *i = M->lv[l - 1].ci[a];
        *j = M->lv[l - 1].cj[a];
    }
}

/* Aggregates of level l (m cells, grid order) into up[]: cells that share
 * (i >> sx, j >> sy), rows merged in pairs when sy = 1.  Returns the
 * number of aggregates. */
static size_t aggregate(const mg *M, int l, size_t m, int sx, int sy, int32_t *up)
{
    size_t a = 0, mc = 0;
    while (a < m) {
        int i, j;
        coord(M, l, a, &i, &j);
        int J = j >> sy;
        size_t mid = a, end = a;
        while (end < m) {
            int ie, je;
            coord(M, l, end, &ie, &je);
            if ((je >> sy) != J)
                break;
            if (je == J << sy)
                mid = end + 1;
            end++;
        }
        size_t p = a, q = mid;
        while (p < mid || q < end) {
            int ip = 0, iq = 0, jj;
            if (p < mid)
                coord(M, l, p, &ip, &jj);
            if (q < end)
                coord(M, l, q, &iq, &jj);
            int I = p < mid && (q >= end || (ip >> sx) <= (iq >> sx)) ? ip >> sx : iq >> sx;
            while (p < mid) {
                coord(M, l, p, &ip, &jj);
                if ((ip >> sx) != I)
                    break;
                up[p++] = (int32_t)mc;
            }
            while (q < end) {
                coord(M, l, q, &iq, &jj);
                if ((iq >> sx) != I)
                    break;
                up[q++] = (int32_t)mc;
            }
            mc++;
        }
        a = end;
    }
    return mc;
}

/* Neighbour s of cell a of level l: its index, or -1; *w its weight. */
static inline int32_t neighbour(const mg *M, int l, size_t a, int s, double *w)
{
    if (l == 0) {
        if (!(M->mask[a] >> s & 1))
            return -1;
        *w = M->wt[s];
        return M->pos[(ptrdiff_t)M->cells[a] + M->off[s]];
    }
    const level *L = &M->lv[l - 1];
    if (s >= L->cnt[a])
        return -1;
    *w = L->w[a * 8 + (size_t)s];
    return L->nb[a * 8 + (size_t)s];
}

/* Build level l + 1 (M->lv[l]) from level l of m cells. */
static int build_level(mg *M, int l, size_t m)
{
    int32_t *up = malloc(m * sizeof *up);
    if (!up)
        return -1;
    /* Coarsen along the strong direction only when one is more than twice
     * the other (anisotropic cells, e.g. geographic grids): point
     * smoothing cannot damp errors smooth along the strong direction, and
     * 2 x 2 blocks then leave them to the coarse grid unresolved (on a
     * 628,301-cell disk with wx/wy = 3.4, 25 PCG iterations instead of 10;
     * with 9, 74). */
    double ax = l == 0 ? M->ax0 : M->lv[l - 1].ax, ay = l == 0 ? M->ay0 : M->lv[l - 1].ay;
    int sx = !(ay > RMG_STRONG * ax), sy = !(ax > RMG_STRONG * ay);
    size_t mc = aggregate(M, l, m, sx, sy, up);
    if (l == 0)
        M->up0 = up;
    else
        M->lv[l - 1].up = up;
    level *C = &M->lv[l];
    memset(C, 0, sizeof *C);
    M->nlv = l + 1;
    C->m = mc;
    C->ci = malloc(mc * sizeof *C->ci);
    C->cj = malloc(mc * sizeof *C->cj);
    C->nb = malloc(mc * 8 * sizeof *C->nb);
    C->w = calloc(mc * 8, sizeof *C->w);
    C->diag = calloc(mc, sizeof *C->diag);
    C->x = malloc(mc * sizeof *C->x);
    C->b = malloc(mc * sizeof *C->b);
    if (!C->ci || !C->cj || !C->nb || !C->w || !C->diag || !C->x || !C->b)
        return -1;
    for (size_t c = 0; c < mc * 8; c++)
        C->nb[c] = -1;
    for (size_t a = 0; a < m; a++) {
        int i, j;
        coord(M, l, a, &i, &j);
        C->ci[up[a]] = i >> sx;
        C->cj[up[a]] = j >> sy;
    }
    C->alpha = sx && sy ? RMG_ALPHA : RMG_ALPHA_SEMI;
    int ns = l == 0 ? M->nconn : 8;
    double sxw = 0.0, syw = 0.0;
    size_t nxe = 0, nye = 0;
    for (size_t a = 0; a < m; a++) {
        int32_t ca = up[a];
        for (int s = 0; s < ns; s++) {
            double w;
            int32_t b = neighbour(M, l, a, s, &w);
            if (b < 0 || up[b] == ca)
                continue;
            int32_t cb = up[b];
            int d = DIR(C->ci[cb] - C->ci[ca], C->cj[cb] - C->cj[ca]);
            C->nb[(size_t)ca * 8 + (size_t)d] = cb;
            C->w[(size_t)ca * 8 + (size_t)d] += w;
            C->diag[ca] += w;
        }
    }
    for (size_t c = 0; c < mc; c++)
        for (int d = 0; d < 4; d++) /* E, W: x-edges; N, S: y-edges */
            if (C->nb[c * 8 + (size_t)d] >= 0) {
                if (d < 2) { sxw += C->w[c * 8 + (size_t)d]; nxe++; }
                else { syw += C->w[c * 8 + (size_t)d]; nye++; }
            }
    C->ax = nxe ? sxw / (double)nxe : 0.0;
    C->ay = nye ? syw / (double)nye : 0.0;
    /* compact each cell's slots: the first cnt hold its neighbours */
    C->cnt = malloc(mc ? mc : 1);
    if (!C->cnt)
        return -1;
    for (size_t c = 0; c < mc; c++) {
        int t = 0;
        for (int d = 0; d < 8; d++)
            if (C->nb[c * 8 + (size_t)d] >= 0) {
                C->nb[c * 8 + (size_t)t] = C->nb[c * 8 + (size_t)d];
                C->w[c * 8 + (size_t)t] = C->w[c * 8 + (size_t)d];
                t++;
            }
        C->cnt[c] = (uint8_t)t;
        C->diag[c] = C->diag[c] > 0.0 ? 1.0 / C->diag[c] : 0.0; /* kept as its inverse */
    }
    return 0;
}

/* The hierarchy: levels until one cell is left. */
static int mg_init(mg *M, const rp_rmg_graph *g, const uint32_t *cells, size_t m,
                   const int32_t *pos)
{
    memset(M, 0, sizeof *M);
    M->g = g;
    M->cells = cells;
    M->pos = pos;
    M->m = m;
    M->nconn = g->connectivity == 8 ? 8 : 4;
    for (int s = 0; s < 8; s++) {
        M->wt[s] = rp_rmg_edge_weight(g, s);
        M->off[s] = (ptrdiff_t)RP_RMG_DJ[s] * g->nx + RP_RMG_DI[s];
    }
    for (int v = 0; v < 256; v++) {
        M->diag0[v] = 0.0;
        for (int s = 0; s < 8; s++)
            if (v >> s & 1)
                M->diag0[v] += M->wt[s];
        M->inv0[v] = M->diag0[v] > 0.0 ? 1.0 / M->diag0[v] : 0.0;
    }
    M->mask = malloc(m ? m : 1);
    M->lv = calloc(40, sizeof *M->lv);
    if (!M->mask || !M->lv)
        return -1;
    for (size_t a = 0; a < m; a++) {
        uint32_t k = cells[a];
        int i = (int)(k % (uint32_t)g->nx), j = (int)(k / (uint32_t)g->nx);
        uint8_t v = 0;
        for (int s = 0; s < M->nconn; s++)
            if (rp_rmg_edge_open(g, i, j, s) && pos[(ptrdiff_t)k + M->off[s]] >= 0)
                v |= (uint8_t)(1u << s);
        M->mask[a] = v;
    }
    M->ax0 = g->wx;
    M->ay0 = g->wy;
    size_t ml = m;
    for (int l = 0; ml > 1 && l < 40; l++) {
        if (build_level(M, l, ml) != 0)
            return -1;
        ml = M->lv[l].m;
    }
    return 0;
}

/* Level 0 kernels.  In grid order the east neighbour of position a is
 * a + 1 and the west one a - 1; the others are found through pos. */
/* sum over the neighbours of cell a (level 0) of w x_nb */
static inline double nsum0(const mg *M, size_t a, const double *x)
{
    uint32_t k = M->cells[a];
    unsigned v = M->mask[a];
    double acc = 0.0;
    if (v & 1u) acc += M->wt[0] * x[a + 1];
    if (v & 2u) acc += M->wt[1] * x[a - 1];
    if (v & 4u) acc += M->wt[2] * x[M->pos[(ptrdiff_t)k + M->off[2]]];
    if (v & 8u) acc += M->wt[3] * x[M->pos[(ptrdiff_t)k + M->off[3]]];
    if (v > 15u)
        for (int s = 4; s < 8; s++)
            if (v >> s & 1u)
                acc += M->wt[s] * x[M->pos[(ptrdiff_t)k + M->off[s]]];
    return acc;
}

/* the same on a coarse level */
static inline double nsumc(const level *L, size_t a, const double *x)
{
    const int32_t *nb = L->nb + a * 8;
    const double *w = L->w + a * 8;
    double acc = 0.0;
    for (int t = 0; t < L->cnt[a]; t++)
        acc += w[t] * x[nb[t]];
    return acc;
}

/* q = L p on level 0. */
static void apply0(const mg *M, const double *p, double *q)
{
    for (size_t a = 0; a < M->m; a++)
        q[a] = M->diag0[M->mask[a]] * p[a] - nsum0(M, a, p);
}

/* q = L p on level 0 in edge form, sum of w (p_a - p_b): the flows that
 * callers form edge by edge as w (phi_a - phi_b) then cancel exactly in
 * the sum over the region, so that the residual left for the spanning
 * tree (and dumped at its root) is round-off of the flows, not of phi,
 * which is larger (the diagonal form left 1.5e-10 m on a 120,774-cell
 * lake, this one under 1e-13). */
static void apply0_edges(const mg *M, const double *p, double *q)
{
    for (size_t a = 0; a < M->m; a++) {
        uint32_t k = M->cells[a];
        unsigned v = M->mask[a];
        double acc = 0.0;
        for (int s = 0; s < M->nconn; s++) {
            if (!(v >> s & 1u))
                continue;
            int32_t b = s == 0 ? (int32_t)a + 1 : s == 1 ? (int32_t)a - 1
                                                         : M->pos[(ptrdiff_t)k + M->off[s]];
            acc += M->wt[s] * (p[a] - p[b]);
        }
        q[a] = acc;
    }
}

/* x = V-cycle applied to rhs on level l (m cells): a forward Gauss-Seidel
 * sweep from zero, the coarse correction (over-corrected, see RMG_ALPHA),
 * a backward sweep. */
static void vcycle(const mg *M, int l, size_t m, const double *rhs, double *x)
{
    if (m <= 1 || l >= M->nlv) {
        for (size_t a = 0; a < m; a++)
            x[a] = 0.0;
        return;
    }
    const level *F = l == 0 ? NULL : &M->lv[l - 1];
    const int32_t *up = l == 0 ? M->up0 : F->up;
    level *C = &M->lv[l];
    for (size_t c = 0; c < C->m; c++)
        C->b[c] = 0.0;
    if (l == 0) {
        for (size_t a = 0; a < m; a++)
            x[a] = 0.0;
        for (size_t a = 0; a < m; a++)
            x[a] = (rhs[a] + nsum0(M, a, x)) * M->inv0[M->mask[a]];
        for (size_t a = 0; a < m; a++)
            C->b[up[a]] += rhs[a] - M->diag0[M->mask[a]] * x[a] + nsum0(M, a, x);
    } else {
        for (size_t a = 0; a < m; a++)
            x[a] = 0.0;
        for (size_t a = 0; a < m; a++)
            x[a] = (rhs[a] + nsumc(F, a, x)) * F->diag[a];
        for (size_t a = 0; a < m; a++)
            C->b[up[a]] += rhs[a] - (F->diag[a] > 0.0 ? x[a] / F->diag[a] : 0.0) + nsumc(F, a, x);
    }
    vcycle(M, l + 1, C->m, C->b, C->x);
    for (size_t a = 0; a < m; a++)
        x[a] += C->alpha * C->x[up[a]];
    if (l == 0)
        for (size_t a = m; a-- > 0;)
            x[a] = (rhs[a] + nsum0(M, a, x)) * M->inv0[M->mask[a]];
    else
        for (size_t a = m; a-- > 0;)
            x[a] = (rhs[a] + nsumc(F, a, x)) * F->diag[a];
}

/* The mean of v[0..m), summed with Neumaier's compensation: a plain sum of
 * a lake's balances is off by round-off of its largest partial sums (on a
 * 100,473-cell region with one sink, 7e-12 where the compensated sum is
 * 1e-16), and what is left of it after the mean is removed lands on one
 * cell. */
static double mean_of(const double *v, size_t m)
{
    double s = 0.0, c = 0.0;
    for (size_t a = 0; a < m; a++) {
        double t = s + v[a];
        c += fabs(s) >= fabs(v[a]) ? (s - t) + v[a] : (v[a] - t) + s;
        s = t;
    }
    return (s + c) / (double)m;
}

static double dot(const double *a, const double *b, size_t m)
{
    double s = 0.0;
    for (size_t k = 0; k < m; k++)
        s += a[k] * b[k];
    return s;
}

rp_status rp_rmg_solve(const rp_rmg_graph *g, const uint32_t *cells, size_t m,
                       const int32_t *pos, double *b, double *phi, double tol,
                       int max_iterations, volatile sig_atomic_t *cancel,
                       rp_rmg_report *rep, rp_error *err)
{
    memset(rep, 0, sizeof *rep);
    if (m == 0)
        return RP_OK;
    double mean = mean_of(b, m);
    for (size_t a = 0; a < m; a++) {
        b[a] -= mean;
        phi[a] = 0.0;
    }
    double bnorm = sqrt(dot(b, b, m));
    rep->levels = 1;
    if (!(bnorm > 0.0) || m == 1) {
        rep->converged = 1;
        return isfinite(bnorm) ? RP_OK
                               : rp_fail(err, RP_ERR_NUMERIC, "lake flux: the source is not finite");
    }
    mg M;
    double *r = malloc(m * sizeof *r), *p = malloc(m * sizeof *p), *zq = malloc(m * sizeof *zq);
    rp_status st = RP_OK;
    if (!r || !p || !zq || mg_init(&M, g, cells, m, pos) != 0) {
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory for the lake flux of %zu cells", m);
        goto done;
    }
    rep->levels = M.nlv + 1;
    memcpy(r, b, m * sizeof *r);
    vcycle(&M, 0, m, r, zq);
    memcpy(p, zq, m * sizeof *p);
    double rz = dot(r, zq, m), rn = bnorm;
    /* The stopping test: the error of the flux in the norm it minimizes,
     * ||phi - phi*||_L, relative to ||phi*||_L, below tol.  CG gives both
     * (Hestenes and Stiefel 1952; Strakos and Tichy 2002): ||phi*||_L^2 is
     * the sum of alpha_j rho_j over all iterations from zero, and the last
     * RMG_DELAY terms bound the error of the iterate RMG_DELAY steps back
     * from below, the current one's being smaller still.  (A residual test
     * at the same tol took 38 iterations on N57E011's sea where this takes
     * fewer; the residual is reported all the same.) */
    double tail[RMG_DELAY] = {0}, total = 0.0, recent = 0.0;
    int it = 0, energy_ok = 0;
    while (it < max_iterations && rn > tol * bnorm && !energy_ok) {
        if (cancel && *cancel) {
            st = rp_fail(err, RP_ERR_INTERRUPTED, "lake flux solve interrupted after %d iterations",
                         it);
            break;
        }
        apply0(&M, p, zq);
        double pq = dot(p, zq, m);
        if (!(pq > 0.0))
            break; /* p in the null space: nothing left to reduce */
        double alpha = rz / pq;
        for (size_t a = 0; a < m; a++) {
            phi[a] += alpha * p[a];
            r[a] -= alpha * zq[a];
        }
        recent += alpha * rz - tail[it % RMG_DELAY];
        tail[it % RMG_DELAY] = alpha * rz;
        total += alpha * rz;
        it++;
        energy_ok = it >= RMG_DELAY && recent <= tol * tol * total;
        rn = sqrt(dot(r, r, m));
        if (!isfinite(rn)) {
            st = rp_fail(err, RP_ERR_NUMERIC, "lake flux: the solve of %zu cells gave NaN", m);
            break;
        }
        if (rn <= tol * bnorm || energy_ok)
            break;
        vcycle(&M, 0, m, r, zq);
        double rz2 = dot(r, zq, m);
        double beta = rz2 / rz;
        rz = rz2;
        for (size_t a = 0; a < m; a++)
            p[a] = zq[a] + beta * p[a];
    }
    rep->iterations = it;
    /* The true residual, into b, and phi of mean zero. */
    apply0_edges(&M, phi, zq);
    double pm = 0.0;
    for (size_t a = 0; a < m; a++) {
        b[a] -= zq[a];
        pm += phi[a];
    }
    pm /= (double)m;
    for (size_t a = 0; a < m; a++)
        phi[a] -= pm;
    rep->residual = sqrt(dot(b, b, m)) / bnorm;
    rep->energy_error = total > 0.0 ? sqrt(fmax(recent, 0.0) / total) : 0.0;
    rep->converged = st == RP_OK && (rep->residual <= tol || energy_ok);
done:
    if (r && p && zq)
        mg_free(&M);
    free(r);
    free(p);
    free(zq);
    return st;
}

rp_status rp_rmg_tree_flow(const rp_rmg_graph *g, const uint32_t *cells, size_t m,
                           const int32_t *pos, double *r, uint8_t *parent_dir,
                           rp_error *err)
{
    if (m == 0)
        return RP_OK;
    uint32_t *order = malloc(m * sizeof *order);
    if (!order)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the lake flux of %zu cells", m);
    int ns = g->connectivity == 8 ? 8 : 4;
    double mean = mean_of(r, m); /* round-off: spread evenly, not left at the root */
    for (size_t a = 0; a < m; a++)
        r[a] -= mean;
    memset(parent_dir, 254, m);
    parent_dir[0] = 255;
    order[0] = 0;
    size_t head = 0, tail = 1;
    while (head < tail) {
        uint32_t a = order[head++];
        uint32_t k = cells[a];
        int i = (int)(k % (uint32_t)g->nx), j = (int)(k / (uint32_t)g->nx);
        for (int s = 0; s < ns; s++) {
            if (!rp_rmg_edge_open(g, i, j, s))
                continue;
            int32_t b = pos[(ptrdiff_t)k + (ptrdiff_t)RP_RMG_DJ[s] * g->nx + RP_RMG_DI[s]];
            if (b < 0 || parent_dir[b] != 254)
                continue;
            parent_dir[b] = (uint8_t)RP_RMG_OPP[s];
            order[tail++] = (uint32_t)b;
        }
    }
    rp_status st = RP_OK;
    if (tail != m)
        st = rp_fail(err, RP_ERR_INTERNAL, "lake flux: the region of %zu cells is not connected "
                     "(%zu reached)", m, tail);
    for (size_t t = tail; st == RP_OK && t-- > 1;) {
        uint32_t a = order[t];
        uint32_t k = cells[a];
        int s = parent_dir[a];
        int32_t p = pos[(ptrdiff_t)k + (ptrdiff_t)RP_RMG_DJ[s] * g->nx + RP_RMG_DI[s]];
        r[p] += r[a];
    }
    free(order);
    return st;
}
