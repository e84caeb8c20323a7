/* graddiv.c - the screened grad-div system of the staggered grid solved
 * exactly through its five-point Schur complement on the cells and a
 * banded Cholesky factor (graddiv.h states the algebra).
 */
#include "repose/core/graddiv.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "repose/core/mac.h"
#include "repose/core/stencil.h"

#define NONE SIZE_MAX
enum { BOUND_ROUNDS = 8 };

struct rp_graddiv {
    const rp_domain *d;
    size_t nc, nf, bw;     /* cells, faces, band (the grid's shorter side) */
    int transposed;        /* cells numbered column by column (nx > ny) */
    size_t *fc;            /* faces: their ACTIVE cells, 2 per face (NONE) */
    double *fdc;           /* faces: D's coefficient for each of them */
    uint8_t *flux;         /* faces: carry flux (open or EDGE) */
    uint8_t *held;         /* faces: held at 0 by a bound */
    double *ilam0;         /* faces: 1 / Lam (0 where closed) */
    double *ilam;          /* faces: 1 / Lam of the operator factored (0 where held) */
    double *c;             /* cells: C */
    double *L;             /* the band of the factor, nc x (bw + 1) */
    double *y, *dq;        /* cells */
};

/* The banded position of cell k. */
static size_t pos(const rp_graddiv *s, size_t k)
{
    const rp_grid *g = &s->d->g;
    if (!s->transposed)
        return k;
    size_t i = k % (size_t)g->nx, j = k / (size_t)g->nx;
    return i * (size_t)g->ny + j;
}

static double *band(const rp_graddiv *s, size_t p, size_t q) /* q <= p, p - q <= bw */
{
    return &s->L[p * (s->bw + 1) + (p - q)];
}

void rp_graddiv_free(rp_graddiv *s)
{
    if (!s)
        return;
    free(s->fc);
    free(s->fdc);
    free(s->flux);
    free(s->held);
    free(s->ilam);
    free(s->ilam0);
    free(s->c);
    free(s->L);
    free(s->y);
    free(s->dq);
    free(s);
}

int rp_graddiv_fits(const rp_domain *d, size_t max_band)
{
    const rp_grid *g = &d->g;
    size_t bw = (size_t)(g->nx > g->ny ? g->ny : g->nx);
    return rp_ncells(g) <= (max_band ? max_band : RP_GRADDIV_MAX_BAND) / (bw + 1);
}

rp_status rp_graddiv_create(rp_graddiv **out, const rp_domain *d, rp_error *err)
{
    *out = NULL;
    const rp_grid *g = &d->g;
    rp_graddiv *s = calloc(1, sizeof *s);
    if (!s)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the grad-div solver");
    s->d = d;
    s->nc = rp_ncells(g);
    s->nf = rp_stencil_nfaces(g);
    s->transposed = g->nx > g->ny;
    s->bw = (size_t)(s->transposed ? g->ny : g->nx);
    s->fc = malloc(2 * s->nf * sizeof *s->fc);
    s->fdc = calloc(2 * s->nf, sizeof *s->fdc);
    s->flux = calloc(s->nf, 1);
    s->held = calloc(s->nf, 1);
    s->ilam = calloc(s->nf, sizeof *s->ilam);
    s->ilam0 = calloc(s->nf, sizeof *s->ilam0);
    s->c = calloc(s->nc, sizeof *s->c);
    s->L = calloc(s->nc * (s->bw + 1), sizeof *s->L);
    s->y = calloc(s->nc, sizeof *s->y);
    s->dq = calloc(s->nc, sizeof *s->dq);
    if (!s->fc || !s->fdc || !s->flux || !s->held || !s->ilam || !s->ilam0 || !s->c || !s->L ||
        !s->y || !s->dq) {
        rp_graddiv_free(s);
        return rp_fail(err, RP_ERR_INTERNAL,
                       "out of memory for the grad-div solver on %d x %d cells (band %zu)", g->nx,
                       g->ny, s->bw);
    }
    for (size_t f = 0; f < 2 * s->nf; f++)
        s->fc[f] = NONE;
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j), cf[4];
            double dc[4];
            if (d->type[k] != RP_CELL_ACTIVE)
                continue;
            rp_mac_cell_faces(g, i, j, cf, dc);
            for (int e = 0; e < 4; e++) {
                if (!rp_mac_face_flux(d, cf[e]))
                    continue;
                int slot = s->fc[2 * cf[e]] == NONE ? 0 : 1;
                s->fc[2 * cf[e] + slot] = k;
                s->fdc[2 * cf[e] + slot] = dc[e];
            }
        }
    for (size_t f = 0; f < s->nf; f++)
        s->flux[f] = (uint8_t)rp_mac_face_flux(d, f);
    *out = s;
    return RP_OK;
}

/* S into the band and its Cholesky factor, in place. */
static rp_status factor(rp_graddiv *s, rp_error *err)
{
    const rp_domain *d = s->d;
    const size_t n = s->nc, bw = s->bw;
    memset(s->L, 0, n * (bw + 1) * sizeof *s->L);
    for (size_t k = 0; k < n; k++)
        *band(s, pos(s, k), pos(s, k)) = d->type[k] == RP_CELL_ACTIVE ? 1.0 / s->c[k] : 1.0;
    for (size_t f = 0; f < s->nf; f++) {
        if (s->ilam[f] == 0.0)
            continue;
        const size_t *c = s->fc + 2 * f;
        const double *a = s->fdc + 2 * f;
        for (int u = 0; u < 2; u++)
            if (c[u] != NONE)
                *band(s, pos(s, c[u]), pos(s, c[u])) += a[u] * a[u] * s->ilam[f];
        if (c[0] != NONE && c[1] != NONE) {
            size_t p = pos(s, c[0]), q = pos(s, c[1]);
            if (p < q) {
                size_t t = p;
                p = q;
                q = t;
            }
            *band(s, p, q) += a[0] * a[1] * s->ilam[f];
        }
    }
    for (size_t p = 0; p < n; p++) {
        size_t j0 = p > bw ? p - bw : 0;
        for (size_t j = j0; j <= p; j++) {
            double sum = *band(s, p, j);
            size_t t0 = j > bw ? j - bw : 0;
            if (t0 < j0)
                t0 = j0;
            for (size_t t = t0; t < j; t++)
                sum -= *band(s, p, t) * *band(s, j, t);
            if (j < p) {
                *band(s, p, j) = sum / *band(s, j, j);
            } else {
                if (!(sum > 0.0))
                    return rp_fail(err, RP_ERR_INTERNAL,
                                   "grad-div solver: the Schur complement is not positive at "
                                   "cell %zu (%g)", p, sum);
                *band(s, p, p) = sqrt(sum);
            }
        }
    }
    return RP_OK;
}

rp_status rp_graddiv_factor(rp_graddiv *s, const double *lam, const double *c, rp_error *err)
{
    for (size_t k = 0; k < s->nc; k++) {
        s->c[k] = s->d->type[k] == RP_CELL_ACTIVE ? c[k] : 1.0;
        if (!(s->c[k] > 0.0 && isfinite(s->c[k])))
            return rp_fail(err, RP_ERR_INTERNAL, "grad-div solver: C = %g at cell %zu", s->c[k], k);
    }
    for (size_t f = 0; f < s->nf; f++) {
        s->held[f] = 0;
        s->ilam[f] = s->ilam0[f] = 0.0;
        if (!s->flux[f])
            continue;
        if (!(lam[f] > 0.0 && isfinite(lam[f])))
            return rp_fail(err, RP_ERR_INTERNAL, "grad-div solver: Lam = %g at face %zu", lam[f],
                           f);
        s->ilam[f] = s->ilam0[f] = 1.0 / lam[f];
    }
    return factor(s, err);
}

/* z = S^-1 y in place (y indexed by cell). */
static void backsolve(rp_graddiv *s, double *y)
{
    const size_t n = s->nc, bw = s->bw;
    double *w = s->dq; /* by banded position */
    for (size_t k = 0; k < n; k++)
        w[pos(s, k)] = y[k];
    for (size_t p = 0; p < n; p++) {
        double sum = w[p];
        for (size_t t = p > bw ? p - bw : 0; t < p; t++)
            sum -= *band(s, p, t) * w[t];
        w[p] = sum / *band(s, p, p);
    }
    for (size_t p = n; p-- > 0;) {
        double sum = w[p];
        for (size_t r = p + 1; r <= p + bw && r < n; r++)
            sum -= *band(s, r, p) * w[r];
        w[p] = sum / *band(s, p, p);
    }
    for (size_t k = 0; k < n; k++)
        y[k] = w[pos(s, k)];
}

/* The unbounded solve with the faces held so far: q from b. */
static void solve_once(rp_graddiv *s, const double *b, double *q)
{
    double *y = s->y;
    memset(y, 0, s->nc * sizeof *y);
    for (size_t f = 0; f < s->nf; f++) {
        if (s->ilam[f] == 0.0)
            continue;
        for (int u = 0; u < 2; u++)
            if (s->fc[2 * f + u] != NONE)
                y[s->fc[2 * f + u]] += s->fdc[2 * f + u] * b[f] * s->ilam[f];
    }
    backsolve(s, y);
    for (size_t f = 0; f < s->nf; f++) {
        if (s->ilam[f] == 0.0) {
            q[f] = 0.0;
            continue;
        }
        double dtz = 0.0;
        for (int u = 0; u < 2; u++)
            if (s->fc[2 * f + u] != NONE)
                dtz += s->fdc[2 * f + u] * y[s->fc[2 * f + u]];
        q[f] = (b[f] - dtz) * s->ilam[f];
    }
}

rp_status rp_graddiv_solve(rp_graddiv *s, const double *b, const double *lo, const double *hi,
                           double *q, int *factorizations, rp_error *err)
{
    int nfact = 0;
    for (int round = 0;; round++) {
        solve_once(s, b, q);
        if ((!lo && !hi) || round + 1 == BOUND_ROUNDS)
            break;
        /* on a held face the residual r = b - (D^T C D q) (q_f = 0) is the
         * bound's multiplier: let the face go when r pushes q into the
         * feasible side; hold a free face whose q leaves it */
        double *cdq = s->dq;
        memset(cdq, 0, s->nc * sizeof *cdq);
        for (size_t f = 0; f < s->nf; f++)
            for (int u = 0; u < 2 && s->ilam[f] != 0.0; u++)
                if (s->fc[2 * f + u] != NONE)
                    cdq[s->fc[2 * f + u]] += s->fdc[2 * f + u] * q[f];
        for (size_t k = 0; k < s->nc; k++)
            cdq[k] *= s->c[k];
        int changed = 0;
        for (size_t f = 0; f < s->nf; f++) {
            double l = lo ? lo[f] : -INFINITY, h = hi ? hi[f] : INFINITY;
            if (!s->flux[f] || (!isfinite(l) && !isfinite(h)))
                continue;
            if (s->held[f]) {
                double r = b[f];
                for (int u = 0; u < 2; u++)
                    if (s->fc[2 * f + u] != NONE)
                        r -= s->fdc[2 * f + u] * cdq[s->fc[2 * f + u]];
                if ((r > 0.0 && h > 0.0) || (r < 0.0 && l < 0.0)) {
                    s->held[f] = 0;
                    s->ilam[f] = s->ilam0[f];
                    changed = 1;
                }
            } else if (q[f] < l || q[f] > h) {
                s->held[f] = 1;
                s->ilam[f] = 0.0;
                changed = 1;
            }
        }
        if (!changed)
            break;
        rp_status st = factor(s, err);
        nfact++;
        if (st)
            return st;
    }
    if (factorizations)
        *factorizations = nfact;
    for (size_t f = 0; f < s->nf; f++) /* the bounds, exactly */
        if (s->flux[f]) {
            if (lo && q[f] < lo[f])
                q[f] = lo[f];
            if (hi && q[f] > hi[f])
                q[f] = hi[f];
        }
    return RP_OK;
}
