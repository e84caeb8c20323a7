/* region_mg.c - conjugate gradients with an aggregation multigrid V-cycle
 * for the Neumann Laplacian of a set of grid cells (region_mg.h).
 *
 * Level 0 is the region itself: its operator is never stored, only one
 * byte per cell saying which of its neighbours are in the region (the
 * weights are the three constants of the graph) and the positions of its
 * north and south neighbours (east and west are the next and previous
 * cell).  Levels 1, 2, ... are stored in compressed rows: each cell's
 * coordinates (i >> l, j >> l), its neighbours and their summed weights.
 * Cells of every level are kept in grid order (row by row; the parts of
 * one block share its coordinates), so that a level is built from the one
 * below by merging its rows in pairs, in one pass, with no map of the grid.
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

/* A coarse level: its graph in compressed rows (each cell's neighbours
 * col[rp[c] .. rp[c + 1]) and the summed fine weights of those edges). */
typedef struct {
    size_t m;
    int32_t *ci, *cj;  /* coordinates at this level (shared by the parts of a split block) */
    size_t *rp;        /* m + 1 row starts */
    int32_t *col;      /* neighbour indices */
    double *w;         /* summed fine edge weights */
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
    int32_t *in, *is;  /* level 0: position of the north / south neighbour, m when absent */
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
    free(M->in);
    free(M->is);
    free(M->up0);
    for (int l = 0; l < M->nlv; l++) {
        level *L = &M->lv[l];
        free(L->ci);
        free(L->cj);
        free(L->rp);
        free(L->col);
        free(L->w);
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

/* Blocks of level l (m cells, grid order) into up[]: cells that share
 * (i >> sx, j >> sy), rows merged in pairs when sy = 1, numbered in the
 * coarse grid order.  Returns the number of blocks. */
static size_t blocks(const mg *M, int l, size_t m, int sx, int sy, int32_t *up)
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

/* Neighbour t of cell a of level l (t < 8 on level 0, a direction; on a
 * coarse level any slot of its row): its index, or -1; *w its weight. */
static inline int32_t neighbour(const mg *M, int l, size_t a, int t, double *w)
{
    if (l == 0) {
        if (!(M->mask[a] >> t & 1))
            return -1;
        *w = M->wt[t];
        return M->pos[(ptrdiff_t)M->cells[a] + M->off[t]];
    }
    const level *L = &M->lv[l - 1];
    if ((size_t)t >= L->rp[a + 1] - L->rp[a])
        return -1;
    *w = L->w[L->rp[a] + (size_t)t];
    return L->col[L->rp[a] + (size_t)t];
}

static int degree(const mg *M, int l, size_t a)
{
    return l == 0 ? M->nconn : (int)(M->lv[l - 1].rp[a + 1] - M->lv[l - 1].rp[a]);
}

static uint32_t find(uint32_t *parent, uint32_t a)
{
    while (parent[a] != a) {
        parent[a] = parent[parent[a]];
        a = parent[a];
    }
    return a;
}

/* The aggregates of level l into up[] (returns their number): the blocks
 * of blocks(), each split into its connected parts (edges of level l
 * inside the block).  A block whose cells are not joined inside it (two
 * arms of water on either side of a spit of land) would otherwise be one
 * coarse unknown across the land: the coarse space then cannot hold the
 * jump of the potential there, and on N57E011's sea (a coast of islands
 * and sounds) PCG took 43 iterations where split blocks take fewer. */
static size_t aggregate(const mg *M, int l, size_t m, int sx, int sy, int32_t *up)
{
    size_t nb = blocks(M, l, m, sx, sy, up);
    uint32_t *parent = malloc(m * sizeof *parent);
    size_t *base = calloc(nb + 1, sizeof *base);
    if (!parent || !base) {
        free(parent);
        free(base);
        return 0;
    }
    for (size_t a = 0; a < m; a++)
        parent[a] = (uint32_t)a;
    for (size_t a = 0; a < m; a++) {
        int ns = degree(M, l, a);
        for (int t = 0; t < ns; t++) {
            double w;
            int32_t b = neighbour(M, l, a, t, &w);
            if (b <= (int32_t)a || up[b] != up[a])
                continue;
            uint32_t ra = find(parent, (uint32_t)a), rb = find(parent, (uint32_t)b);
            if (ra < rb)
                parent[rb] = ra;
            else if (rb < ra)
                parent[ra] = rb;
        }
    }
    /* the root of a part is its first cell (unions keep the smaller);
     * parts numbered block by block, in the order of their first cells */
    for (size_t a = 0; a < m; a++) {
        parent[a] = find(parent, (uint32_t)a);
        if (parent[a] == a)
            base[up[a] + 1]++;
    }
    for (size_t c = 0; c < nb; c++)
        base[c + 1] += base[c];
    size_t mc = base[nb];
    for (size_t a = 0; a < m; a++) /* a root comes first: its number is up[root] */
        up[a] = parent[a] == a ? (int32_t)base[up[a]]++ : up[parent[a]];
    free(parent);
    free(base);
    return mc;
}
/* Build level l + 1 (M->lv[l]) from level l of m cells. */
static int build_level(mg *M, int l, size_t m)
{
    int32_t *up = malloc(m * sizeof *up);
    if (!up)
        return -1;
    if (l == 0)
        M->up0 = up;
    else
        M->lv[l - 1].up = up;
    /* Coarsen along the strong direction only when one is more than twice
     * the other (anisotropic cells, e.g. geographic grids): point
     * smoothing cannot damp errors smooth along the strong direction, and
     * 2 x 2 blocks then leave them to the coarse grid unresolved (on a
     * 628,301-cell disk with wx/wy = 3.4, 25 PCG iterations instead of 10;
     * with 9, 74). */
    double ax = l == 0 ? M->ax0 : M->lv[l - 1].ax, ay = l == 0 ? M->ay0 : M->lv[l - 1].ay;
    int sx = !(ay > RMG_STRONG * ax), sy = !(ax > RMG_STRONG * ay);
    size_t mc = aggregate(M, l, m, sx, sy, up);
    if (mc == 0)
        return -1;
    level *C = &M->lv[l];
    memset(C, 0, sizeof *C);
    M->nlv = l + 1;
    C->m = mc;
    C->ci = malloc(mc * sizeof *C->ci);
    C->cj = malloc(mc * sizeof *C->cj);
    C->rp = calloc(mc + 1, sizeof *C->rp);
    C->diag = calloc(mc, sizeof *C->diag);
    C->x = malloc(mc * sizeof *C->x);
    C->b = malloc(mc * sizeof *C->b);
    if (!C->ci || !C->cj || !C->rp || !C->diag || !C->x || !C->b)
        return -1;
    for (size_t a = 0; a < m; a++) {
        int i, j;
        coord(M, l, a, &i, &j);
        C->ci[up[a]] = i >> sx;
        C->cj[up[a]] = j >> sy;
    }
    C->alpha = sx && sy ? RMG_ALPHA : RMG_ALPHA_SEMI;
    /* the fine edges between aggregates, counted, placed, then merged
     * pair by pair within each coarse row (a handful of entries each) */
    for (size_t a = 0; a < m; a++) {
        int ns = degree(M, l, a);
        for (int t = 0; t < ns; t++) {
            double w;
            int32_t b = neighbour(M, l, a, t, &w);
            if (b >= 0 && up[b] != up[a])
                C->rp[up[a] + 1]++;
        }
    }
    for (size_t c = 0; c < mc; c++)
        C->rp[c + 1] += C->rp[c];
    size_t nnz = C->rp[mc];
    C->col = malloc((nnz ? nnz : 1) * sizeof *C->col);
    C->w = malloc((nnz ? nnz : 1) * sizeof *C->w);
    size_t *fill = malloc((mc ? mc : 1) * sizeof *fill);
    if (!C->col || !C->w || !fill) {
        free(fill);
        return -1;
    }
    memcpy(fill, C->rp, mc * sizeof *fill);
    for (size_t a = 0; a < m; a++) {
        int ns = degree(M, l, a);
        int32_t ca = up[a];
        for (int t = 0; t < ns; t++) {
            double w;
            int32_t b = neighbour(M, l, a, t, &w);
            if (b < 0 || up[b] == ca)
                continue;
            int32_t cb = up[b];
            size_t u = C->rp[ca];
            while (u < fill[ca] && C->col[u] != cb)
                u++;
            if (u == fill[ca]) {
                C->col[u] = cb;
                C->w[u] = 0.0;
                fill[ca]++;
            }
            C->w[u] += w;
            C->diag[ca] += w;
        }
    }
    /* compact the rows, and the mean weights of x- and y-edges */
    double sxw = 0.0, syw = 0.0;
    size_t nxe = 0, nye = 0, out = 0;
    for (size_t c = 0; c < mc; c++) {
        size_t lo = C->rp[c];
        C->rp[c] = out;
        for (size_t u = lo; u < fill[c]; u++) {
            int32_t cb = C->col[u];
            if (C->cj[cb] == C->cj[c] && C->ci[cb] != C->ci[c]) {
                sxw += C->w[u];
                nxe++;
            } else if (C->ci[cb] == C->ci[c] && C->cj[cb] != C->cj[c]) {
                syw += C->w[u];
                nye++;
            }
            C->col[out] = cb;
            C->w[out++] = C->w[u];
        }
        C->diag[c] = C->diag[c] > 0.0 ? 1.0 / C->diag[c] : 0.0; /* kept as its inverse */
    }
    C->rp[mc] = out;
    free(fill);
    C->ax = nxe ? sxw / (double)nxe : 0.0;
    C->ay = nye ? syw / (double)nye : 0.0;
    return 0;
}

/* Is grid cell k = (i, j) + direction s open (inside the grid, a corner
 * not shut by two WALLs)?  rp_rmg_edge_open, with the interior cells of a
 * 4-stencil answered without a test of the edges. */
static inline int open_dir(const rp_rmg_graph *g, int i, int j, int s)
{
    if (s < 4 && i > 0 && j > 0 && i + 1 < g->nx && j + 1 < g->ny)
        return 1;
    return rp_rmg_edge_open(g, i, j, s);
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
    M->in = malloc((m ? m : 1) * sizeof *M->in);
    M->is = malloc((m ? m : 1) * sizeof *M->is);
    M->lv = calloc(64, sizeof *M->lv);
    if (!M->mask || !M->in || !M->is || !M->lv)
        return -1;
    for (size_t a = 0; a < m; a++) {
        uint32_t k = cells[a];
        int i = (int)(k % (uint32_t)g->nx), j = (int)(k / (uint32_t)g->nx);
        uint8_t v = 0;
        for (int s = 0; s < M->nconn; s++)
            if (open_dir(g, i, j, s) && pos[(ptrdiff_t)k + M->off[s]] >= 0)
                v |= (uint8_t)(1u << s);
        M->mask[a] = v;
        M->in[a] = v & 4u ? pos[(ptrdiff_t)k + M->off[2]] : (int32_t)m;
        M->is[a] = v & 8u ? pos[(ptrdiff_t)k + M->off[3]] : (int32_t)m;
    }
    M->ax0 = g->wx;
    M->ay0 = g->wy;
    size_t ml = m;
    for (int l = 0; ml > 1 && l < 64; l++) {
        if (build_level(M, l, ml) != 0)
            return -1;
        const level *C = &M->lv[l];
        int top = 1; /* one block holds every cell: parts left apart stay apart */
        for (size_t c = 0; c < C->m && top; c++)
            top = C->ci[c] == 0 && C->cj[c] == 0;
        if (C->m == ml && top)
            break;
        ml = C->m;
    }
    return 0;
}

/* Level 0 kernels.  In grid order the east neighbour of position a is
 * a + 1 and the west one a - 1; the north and south ones are in[a] and
 * is[a], which point at the zero kept in x[m] when absent (vectors of
 * level 0 have m + 1 entries, the last 0); corners are found through pos. */
static inline double corners0(const mg *M, size_t a, unsigned v, unsigned which,
                              const double *x)
{
    double acc = 0.0;
    uint32_t k = M->cells[a];
    for (int s = 4; s < 8; s++)
        if (v & which & 1u << s)
            acc += M->wt[s] * x[M->pos[(ptrdiff_t)k + M->off[s]]];
    return acc;
}

/* sum over the neighbours of cell a (level 0) of w x_nb */
static inline double nsum0(const mg *M, size_t a, const double *x)
{
    unsigned v = M->mask[a];
    double ew = (v & 1u ? x[a + 1] : 0.0) + (v & 2u ? x[a - 1] : 0.0);
    double acc = M->wt[0] * ew + M->wt[2] * (x[M->in[a]] + x[M->is[a]]);
    if (v > 15u)
        acc += corners0(M, a, v, 0xf0u, x);
    return acc;
}

/* the same over the neighbours before a in grid order (W, S, SE, SW) */
static inline double nsum0_before(const mg *M, size_t a, const double *x)
{
    unsigned v = M->mask[a];
    double acc = M->wt[0] * (v & 2u ? x[a - 1] : 0.0) + M->wt[2] * x[M->is[a]];
    if (v > 15u)
        acc += corners0(M, a, v, 0xc0u, x);
    return acc;
}

/* and over those after it (E, N, NE, NW) */
static inline double nsum0_after(const mg *M, size_t a, const double *x)
{
    unsigned v = M->mask[a];
    double acc = M->wt[0] * (v & 1u ? x[a + 1] : 0.0) + M->wt[2] * x[M->in[a]];
    if (v > 15u)
        acc += corners0(M, a, v, 0x30u, x);
    return acc;
}

/* the same on a coarse level */
static inline double nsumc(const level *L, size_t a, const double *x)
{
    double acc = 0.0;
    for (size_t u = L->rp[a]; u < L->rp[a + 1]; u++)
        acc += L->w[u] * x[L->col[u]];
    return acc;
}

/* q = L p on level 0; returns p . q. */
static double apply0(const mg *M, const double *p, double *q)
{
    double s = 0.0;
    for (size_t a = 0; a < M->m; a++) {
        q[a] = M->diag0[M->mask[a]] * p[a] - nsum0(M, a, p);
        s += p[a] * q[a];
    }
    return s;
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

/* x = V-cycle applied to rhs on coarse level l >= 1 (m cells): a forward
 * Gauss-Seidel sweep from zero, the coarse correction (over-corrected,
 * see RMG_ALPHA), a backward sweep. */
static void vcycle_c(const mg *M, int l, const double *rhs, double *x)
{
    const level *F = &M->lv[l - 1];
    size_t m = F->m;
    if (m <= 1 || l >= M->nlv) {
        for (size_t a = 0; a < m; a++)
            x[a] = 0.0;
        return;
    }
    const int32_t *up = F->up;
    level *C = &M->lv[l];
    for (size_t c = 0; c < C->m; c++)
        C->b[c] = 0.0;
    for (size_t a = 0; a < m; a++)
        x[a] = 0.0;
    for (size_t a = 0; a < m; a++)
        x[a] = (rhs[a] + nsumc(F, a, x)) * F->diag[a];
    for (size_t a = 0; a < m; a++)
        C->b[up[a]] += rhs[a] - (F->diag[a] > 0.0 ? x[a] / F->diag[a] : 0.0) + nsumc(F, a, x);
    vcycle_c(M, l + 1, C->b, C->x);
    for (size_t a = 0; a < m; a++)
        x[a] += C->alpha * C->x[up[a]];
    for (size_t a = m; a-- > 0;)
        x[a] = (rhs[a] + nsumc(F, a, x)) * F->diag[a];
}

/* The same on level 0 (x of m + 1 entries, x[m] = 0 on return); returns
 * rhs . x.  The forward sweep from zero reads only the neighbours before
 * each cell, and leaves as residual the pull of those after it. */
static double vcycle0(const mg *M, const double *rhs, double *x)
{
    size_t m = M->m;
    x[m] = 0.0;
    if (m <= 1 || M->nlv == 0) {
        for (size_t a = 0; a < m; a++)
            x[a] = 0.0;
        return 0.0;
    }
    const int32_t *up = M->up0;
    level *C = &M->lv[0];
    for (size_t c = 0; c < C->m; c++)
        C->b[c] = 0.0;
    for (size_t a = 0; a < m; a++)
        x[a] = (rhs[a] + nsum0_before(M, a, x)) * M->inv0[M->mask[a]];
    for (size_t a = 0; a < m; a++)
        C->b[up[a]] += nsum0_after(M, a, x);
    vcycle_c(M, 1, C->b, C->x);
    for (size_t a = 0; a < m; a++)
        x[a] += C->alpha * C->x[up[a]];
    double s = 0.0;
    for (size_t a = m; a-- > 0;) {
        x[a] = (rhs[a] + nsum0(M, a, x)) * M->inv0[M->mask[a]];
        s += rhs[a] * x[a];
    }
    return s;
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
    return rp_rmg_solve_from(g, cells, m, pos, b, phi, 0, tol, max_iterations, cancel, rep, err);
}

/* The guess phi scaled by the s that minimizes ||s phi0 - phi*||_L,
 * s = phi0 . b / ||phi0||_L^2 (a lake whose inflow grew by 10 % has the
 * same shape of potential, 10 % larger), so that phi0 . r0 = 0 and
 * ||phi*||_L^2 = s^2 ||phi0||_L^2 + the error; its residual into r (p and
 * zq are work vectors of m + 1).  Returns s^2 ||phi0||_L^2. */
static double warm_start(const mg *M, const double *b, double *phi, double *r, double *p,
                         double *zq, size_t m)
{
    p[m] = 0.0;
    memcpy(p, phi, m * sizeof *p);
    double e0 = apply0(M, p, zq), pb = dot(p, b, m);
    double s = e0 > 0.0 && pb > 0.0 ? pb / e0 : 0.0;
    for (size_t a = 0; a < m; a++) {
        phi[a] = s * p[a];
        r[a] = b[a] - s * zq[a];
    }
    return s * pb;
}

rp_status rp_rmg_solve_from(const rp_rmg_graph *g, const uint32_t *cells, size_t m,
                            const int32_t *pos, double *b, double *phi, int warm, double tol,
                            int max_iterations, volatile sig_atomic_t *cancel,
                            rp_rmg_report *rep, rp_error *err)
{
    memset(rep, 0, sizeof *rep);
    if (m == 0)
        return RP_OK;
    double mean = mean_of(b, m);
    for (size_t a = 0; a < m; a++)
        b[a] -= mean;
    if (warm) { /* a guess that is not finite is no guess */
        for (size_t a = 0; a < m && warm; a++)
            warm = isfinite(phi[a]);
    }
    if (!warm)
        for (size_t a = 0; a < m; a++)
            phi[a] = 0.0;
    double bnorm = sqrt(dot(b, b, m));
    rep->levels = 1;
    if (!(bnorm > 0.0) || m == 1) {
        rep->converged = 1;
        for (size_t a = 0; a < m; a++)
            phi[a] = 0.0;
        return isfinite(bnorm) ? RP_OK
                               : rp_fail(err, RP_ERR_NUMERIC, "lake flux: the source is not finite");
    }
    mg M;
    /* level 0 vectors of m + 1 entries: x[m] = 0 stands for an absent neighbour */
    double *r = malloc((m + 1) * sizeof *r), *p = malloc((m + 1) * sizeof *p);
    double *zq = malloc((m + 1) * sizeof *zq);
    rp_status st = RP_OK;
    if (!r || !p || !zq || mg_init(&M, g, cells, m, pos) != 0) {
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory for the lake flux of %zu cells", m);
        goto done;
    }
    rep->levels = M.nlv + 1;
    /* ||phi*||_L^2 = ||phi0||_L^2 + 2 phi0 . r0 + ||phi* - phi0||_L^2, the
     * last what CG's sum of alpha_j rho_j estimates from phi0 (below). */
    double known = warm ? warm_start(&M, b, phi, r, p, zq, m) : 0.0;
    if (!warm)
        memcpy(r, b, m * sizeof *r);
    r[m] = 0.0;
    double rn = sqrt(dot(r, r, m));
    double rz = vcycle0(&M, r, zq);
    memcpy(p, zq, (m + 1) * sizeof *p);
    /* The stopping test: the error of the flux in the norm it minimizes,
     * ||phi - phi*||_L, relative to ||phi*||_L, below tol.  CG gives both
     * (Hestenes and Stiefel 1952; Strakos and Tichy 2002): ||phi*||_L^2 is
     * the sum of alpha_j rho_j over all iterations from zero, and the last
     * RMG_DELAY terms bound the error of the iterate RMG_DELAY steps back
     * from below, the current one's being smaller still.  (A residual test
     * at the same tol took 38 iterations on N57E011's sea where this took
     * 43 before blocks were split into their parts, 32 since; the residual
     * is reported all the same.) */
    double tail[RMG_DELAY] = {0}, total = 0.0, recent = 0.0;
    int it = 0, energy_ok = 0;
    while (it < max_iterations && rn > tol * bnorm && !energy_ok) {
        if (cancel && *cancel) {
            st = rp_fail(err, RP_ERR_INTERRUPTED, "lake flux solve interrupted after %d iterations",
                         it);
            break;
        }
        double pq = apply0(&M, p, zq);
        if (!(pq > 0.0))
            break; /* p in the null space: nothing left to reduce */
        double alpha = rz / pq;
        double rr = 0.0;
        for (size_t a = 0; a < m; a++) {
            phi[a] += alpha * p[a];
            r[a] -= alpha * zq[a];
            rr += r[a] * r[a];
        }
        recent += alpha * rz - tail[it % RMG_DELAY];
        tail[it % RMG_DELAY] = alpha * rz;
        total += alpha * rz;
        it++;
        energy_ok = it >= RMG_DELAY && recent <= tol * tol * (known + total);
        rn = sqrt(rr);
        if (!isfinite(rn)) {
            st = rp_fail(err, RP_ERR_NUMERIC, "lake flux: the solve of %zu cells gave NaN", m);
            break;
        }
        if (rn <= tol * bnorm || energy_ok)
            break;
        double rz2 = vcycle0(&M, r, zq);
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
    rep->energy_error = known + total > 0.0 ? sqrt(fmax(recent, 0.0) / (known + total)) : 0.0;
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
