/* inner_sor.c - projected successive over-relaxation, point and line.
 *
 * The seed solves (A1) "by the method of alternating directions with
 * over-relaxation" and (A2) "by the point over-relaxation method" with
 * omega in [1.2, 1.6] (Appendix).  For the QP of inner.h one sweep is
 *
 *   point unknowns, in index order (projected SOR, Cryer 1971):
 *     x_i <- clamp( (1 - omega) x_i + omega (b_i - sum_{j != i} a_ij x_j) / a_ii, lo_i, hi_i )
 *   then each line L (block SOR): solve the tridiagonal system
 *     a_{i,i-1} y_{i-1} + a_ii y_i + a_{i,i+1} y_{i+1} = b_i - sum_{j not in {i-1,i,i+1}} a_ij x_j
 *     by the Thomas algorithm, and set x_L <- x_L + omega (y_L - x_L).
 *
 * For A symmetric positive definite and 0 < omega < 2 both iterations
 * converge to the minimizer of (QP) (Cryer, SIAM J. Control 9 (1971); for
 * the block form, Varga, Matrix Iterative Analysis, ch. 3).  Lines are
 * x-face rows and y-face columns for the q step: sweeping both is the
 * alternating-direction relaxation of the paper.  The work space (one
 * line) is allocated at creation; a solve allocates nothing.
 */
#include "repose/core/inner.h"

#include <math.h>
#include <stdlib.h>

#define CANCEL_SWEEPS 16 /* sweeps between looks at rp_inner_control.cancel */

typedef struct {
    rp_inner base;
    size_t max_line;
    double *sub, *dia, *sup, *rhs, *y;
} sor_solver;

static double clampd(double x, const double *lo, const double *hi, size_t i)
{
    if (lo && x < lo[i])
        x = lo[i];
    if (hi && x > hi[i])
        x = hi[i];
    return x;
}

/* Thomas algorithm for a diagonally dominant or SPD tridiagonal block;
 * sub[0] and sup[n-1] are not read.  Overwrites dia and rhs. */
static void thomas(size_t n, const double *sub, double *dia, const double *sup, double *rhs,
                   double *y)
{
    for (size_t p = 1; p < n; p++) {
        double m = sub[p] / dia[p - 1];
        dia[p] -= m * sup[p - 1];
        rhs[p] -= m * rhs[p - 1];
    }
    y[n - 1] = rhs[n - 1] / dia[n - 1];
    for (size_t p = n - 1; p-- > 0;)
        y[p] = (rhs[p] - sup[p] * y[p + 1]) / dia[p];
}

static rp_status sor_solve(rp_inner *s, const rp_inner_problem *pb, const rp_inner_control *c,
                           double *x, rp_inner_result *r, rp_error *err)
{
    sor_solver *S = (sor_solver *)s;
    const rp_csr *a = pb->a;
    const size_t *rp = a->rowptr, *col = a->col;
    const double *v = a->val, *b = pb->b;
    const rp_lines *L = pb->lines;
    const double om = c->omega;

    if (!(om > 0.0 && om < 2.0))
        return rp_fail(err, RP_ERR_INTERNAL, "SOR: omega %g outside (0, 2)", om);
    if (L)
        for (size_t l = 0; l < L->n_lines; l++) {
            size_t len = L->start[l + 1] - L->start[l];
            if (len > S->max_line)
                return rp_fail(err, RP_ERR_INTERNAL, "SOR: line of %zu unknowns, room for %zu", len,
                               S->max_line);
            for (size_t p = L->start[l]; p < L->start[l + 1]; p++) {
                size_t i = L->idx[p];
                if ((pb->lo && isfinite(pb->lo[i])) || (pb->hi && isfinite(pb->hi[i])))
                    return rp_fail(err, RP_ERR_INTERNAL, "SOR: bounded unknown %zu in a line", i);
            }
        }

    r->sweeps = 0;
    r->change = 0.0;
    for (int sweep = 0; sweep < c->max_sweeps; sweep++) {
        double change = 0.0;
        /* a stop is looked at every CANCEL_SWEEPS sweeps: a sweep of a
         * million cells takes some 10 ms, so a stop is seen within 0.2 s */
        if (c->cancel && *c->cancel && sweep % CANCEL_SWEEPS == 0)
            return rp_fail(err, RP_ERR_INTERRUPTED, "SOR: stopped after %d sweeps", sweep);
        for (size_t i = 0; i < a->n; i++) {
            if (L && L->member[i])
                continue;
            double sum = b[i];
            for (size_t p = rp[i]; p < rp[i + 1]; p++)
                if (col[p] != i)
                    sum -= v[p] * x[col[p]];
            double xn = clampd((1.0 - om) * x[i] + om * sum / v[a->diag[i]], pb->lo, pb->hi, i);
            double d = fabs(xn - x[i]);
            if (d > change)
                change = d;
            x[i] = xn;
        }
        for (size_t l = 0; L && l < L->n_lines; l++) {
            size_t b0 = L->start[l], n = L->start[l + 1] - b0;
            const size_t *idx = L->idx + b0;
            for (size_t q = 0; q < n; q++) {
                size_t i = idx[q];
                size_t prev = q > 0 ? idx[q - 1] : (size_t)-1;
                size_t next = q + 1 < n ? idx[q + 1] : (size_t)-1;
                double sum = b[i], lo_ = 0.0, up = 0.0;
                for (size_t p = rp[i]; p < rp[i + 1]; p++) {
                    size_t j = col[p];
                    if (j == i)
                        continue;
                    if (j == prev)
                        lo_ = v[p];
                    else if (j == next)
                        up = v[p];
                    else
                        sum -= v[p] * x[j];
                }
                S->sub[q] = lo_;
                S->sup[q] = up;
                S->dia[q] = v[a->diag[i]];
                S->rhs[q] = sum;
            }
            thomas(n, S->sub, S->dia, S->sup, S->rhs, S->y);
            for (size_t q = 0; q < n; q++) {
                size_t i = idx[q];
                double xn = x[i] + om * (S->y[q] - x[i]);
                double d = fabs(xn - x[i]);
                if (d > change)
                    change = d;
                x[i] = xn;
            }
        }
        r->sweeps = sweep + 1;
        r->change = change;
        if (!(change > c->atol)) /* also stops on NaN; the caller checks finiteness */
            break;
    }
    return RP_OK;
}

static void sor_destroy(rp_inner *s)
{
    sor_solver *S = (sor_solver *)s;
    free(S->sub);
    free(S->dia);
    free(S->sup);
    free(S->rhs);
    free(S->y);
    free(S);
}

rp_status rp_inner_sor_create(rp_inner **out, size_t max_line, rp_error *err)
{
    *out = NULL;
    sor_solver *S = calloc(1, sizeof *S);
    if (!S)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the SOR solver");
    S->base.name = "sor";
    S->base.solve = sor_solve;
    S->base.destroy = sor_destroy;
    S->max_line = max_line;
    size_t m = max_line ? max_line : 1;
    S->sub = malloc(m * sizeof *S->sub);
    S->dia = malloc(m * sizeof *S->dia);
    S->sup = malloc(m * sizeof *S->sup);
    S->rhs = malloc(m * sizeof *S->rhs);
    S->y = malloc(m * sizeof *S->y);
    if (!S->sub || !S->dia || !S->sup || !S->rhs || !S->y) {
        sor_destroy(&S->base);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the SOR solver (lines of %zu)",
                       max_line);
    }
    *out = &S->base;
    return RP_OK;
}
