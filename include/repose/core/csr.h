/* csr.h - a symmetric sparse matrix with a fixed pattern, the format in
 * which the augmented Lagrangian hands its quadratic subproblems (eqs.
 * A1, A2) to the inner solvers (inner.h).
 *
 * Compressed sparse rows.  The pattern is built once (rp_csr_push,
 * rp_csr_end_row), before the first step; afterwards only the values
 * change (rp_csr_zero, rp_csr_add), so that no step allocates.
 * Invariants after the last rp_csr_end_row: the columns of each row are
 * sorted and unique, and every row holds its diagonal (diag[r] is its
 * position in col/val).
 */
#ifndef REPOSE_CSR_H
#define REPOSE_CSR_H

#include <stddef.h>

#include "repose/core/status.h"

typedef struct {
    size_t n;       /* rows = columns */
    size_t nnz;     /* entries so far */
    size_t cap;     /* room for entries */
    size_t *rowptr; /* n + 1 */
    size_t *col;    /* cap */
    size_t *diag;   /* n */
    double *val;    /* cap */
    size_t rows_done;
} rp_csr;

/* Room for n rows and at most cap entries; the pattern starts empty. */
rp_status rp_csr_init(rp_csr *m, size_t n, size_t cap, rp_error *err);
void rp_csr_free(rp_csr *m);

/* Pattern building, row after row: push the columns of the current row
 * (in any order, repeats allowed), then close it.  The diagonal is added
 * if missing.  Returns RP_ERR_INTERNAL when cap is exceeded. */
rp_status rp_csr_push(rp_csr *m, size_t col, rp_error *err);
rp_status rp_csr_end_row(rp_csr *m, rp_error *err);

void rp_csr_zero(rp_csr *m);

/* Position of (r, c) in val, or (size_t)-1 when outside the pattern. */
size_t rp_csr_find(const rp_csr *m, size_t r, size_t c);

/* val(r, c) += v; returns 0, or -1 when (r, c) is outside the pattern. */
int rp_csr_add(rp_csr *m, size_t r, size_t c, double v);

/* y = M x. */
void rp_csr_apply(const rp_csr *m, const double *x, double *y);

#endif
