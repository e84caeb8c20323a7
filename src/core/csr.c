/* csr.c - fixed-pattern compressed sparse rows (see csr.h). */
#include "repose/core/csr.h"

#include <stdlib.h>
#include <string.h>

rp_status rp_csr_init(rp_csr *m, size_t n, size_t cap, rp_error *err)
{
    memset(m, 0, sizeof *m);
    m->n = n;
    m->cap = cap;
    m->rowptr = calloc(n + 1, sizeof *m->rowptr);
    m->diag = calloc(n ? n : 1, sizeof *m->diag);
    m->col = malloc((cap ? cap : 1) * sizeof *m->col);
    m->val = calloc(cap ? cap : 1, sizeof *m->val);
    if (!m->rowptr || !m->diag || !m->col || !m->val) {
        rp_csr_free(m);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for a sparse matrix of %zu rows", n);
    }
    return RP_OK;
}

void rp_csr_free(rp_csr *m)
{
    free(m->rowptr);
    free(m->diag);
    free(m->col);
    free(m->val);
    memset(m, 0, sizeof *m);
}

rp_status rp_csr_push(rp_csr *m, size_t col, rp_error *err)
{
    if (m->rows_done >= m->n || col >= m->n)
        return rp_fail(err, RP_ERR_INTERNAL, "sparse pattern: entry (%zu, %zu) outside %zu rows",
                       m->rows_done, col, m->n);
    if (m->nnz >= m->cap)
        return rp_fail(err, RP_ERR_INTERNAL, "sparse pattern: more than %zu entries", m->cap);
    m->col[m->nnz++] = col;
    return RP_OK;
}

static int cmp_size(const void *a, const void *b)
{
    size_t x = *(const size_t *)a, y = *(const size_t *)b;
    return (x > y) - (x < y);
}

rp_status rp_csr_end_row(rp_csr *m, rp_error *err)
{
    size_t r = m->rows_done;
    if (r >= m->n)
        return rp_fail(err, RP_ERR_INTERNAL, "sparse pattern: more than %zu rows", m->n);
    /* the diagonal, when the row does not hold it already: a pattern of
     * exactly cap entries fits (csr.h) */
    int has_diag = 0;
    for (size_t p = m->rowptr[r]; p < m->nnz && !has_diag; p++)
        has_diag = m->col[p] == r;
    if (!has_diag) {
        rp_status st = rp_csr_push(m, r, err);
        if (st)
            return st;
    }
    size_t b = m->rowptr[r], e = m->nnz;
    qsort(m->col + b, e - b, sizeof *m->col, cmp_size);
    size_t w = b;
    for (size_t p = b; p < e; p++)
        if (p == b || m->col[p] != m->col[w - 1])
            m->col[w++] = m->col[p];
    m->nnz = w;
    m->rowptr[r + 1] = w;
    for (size_t p = b; p < w; p++)
        if (m->col[p] == r)
            m->diag[r] = p;
    m->rows_done = r + 1;
    return RP_OK;
}

void rp_csr_zero(rp_csr *m)
{
    memset(m->val, 0, m->nnz * sizeof *m->val);
}

size_t rp_csr_find(const rp_csr *m, size_t r, size_t c)
{
    size_t lo = m->rowptr[r], hi = m->rowptr[r + 1];
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (m->col[mid] < c)
            lo = mid + 1;
        else
            hi = mid;
    }
    return (lo < m->rowptr[r + 1] && m->col[lo] == c) ? lo : (size_t)-1;
}

int rp_csr_add(rp_csr *m, size_t r, size_t c, double v)
{
    size_t p = rp_csr_find(m, r, c);
    if (p == (size_t)-1)
        return -1;
    m->val[p] += v;
    return 0;
}

void rp_csr_apply(const rp_csr *m, const double *x, double *y)
{
    for (size_t r = 0; r < m->n; r++) {
        double s = 0.0;
        for (size_t p = m->rowptr[r]; p < m->rowptr[r + 1]; p++)
            s += m->val[p] * x[m->col[p]];
        y[r] = s;
    }
}
