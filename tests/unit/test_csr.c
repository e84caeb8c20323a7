/* test_csr.c - the fixed-pattern sparse matrix (csr.h): the invariants the
 * header states after the last row (columns sorted and unique, every row
 * holds its diagonal, diag[r] its position), whatever order and repeats
 * the rows were pushed in; find and add inside and outside the pattern;
 * y = M x against a dense product; zero keeps the pattern; the errors
 * (a column or a row beyond n, more than cap entries) and that a pattern
 * of exactly cap entries fits. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "repose/core/csr.h"

static uint32_t lcg(uint32_t *s)
{
    *s = *s * 1664525u + 1013904223u;
    return *s >> 8;
}

/* The invariants of csr.h after the last rp_csr_end_row. */
static void assert_invariants(const rp_csr *m)
{
    assert_int_equal(m->rows_done, m->n);
    assert_int_equal(m->rowptr[0], 0);
    assert_int_equal(m->rowptr[m->n], m->nnz);
    assert_true(m->nnz <= m->cap);
    for (size_t r = 0; r < m->n; r++) {
        assert_true(m->rowptr[r] < m->rowptr[r + 1]); /* at least the diagonal */
        for (size_t p = m->rowptr[r]; p + 1 < m->rowptr[r + 1]; p++)
            assert_true(m->col[p] < m->col[p + 1]); /* sorted and unique */
        assert_true(m->diag[r] >= m->rowptr[r] && m->diag[r] < m->rowptr[r + 1]);
        assert_int_equal(m->col[m->diag[r]], r);
    }
}

/* Random rows, pushed unsorted with repeats and without their diagonal
 * half of the time: the pattern is the set of columns plus the diagonal. */
static void test_pattern_invariants_from_any_push_order(void **state)
{
    (void)state;
    enum { N = 60 };
    rp_csr m;
    rp_error err;
    assert_int_equal(rp_csr_init(&m, N, N * 12, &err), RP_OK);
    uint8_t want[N][N];
    memset(want, 0, sizeof want);
    uint32_t s = 99;
    for (size_t r = 0; r < N; r++) {
        int k = (int)(lcg(&s) % 10);
        for (int e = 0; e < k; e++) {
            size_t c = lcg(&s) % N;
            assert_int_equal(rp_csr_push(&m, c, &err), RP_OK);
            want[r][c] = 1;
            if (e % 3 == 0) { /* a repeat */
                assert_int_equal(rp_csr_push(&m, c, &err), RP_OK);
            }
        }
        if (lcg(&s) % 2)
            assert_int_equal(rp_csr_push(&m, r, &err), RP_OK);
        want[r][r] = 1;
        assert_int_equal(rp_csr_end_row(&m, &err), RP_OK);
    }
    assert_invariants(&m);
    size_t count = 0;
    for (size_t r = 0; r < N; r++)
        for (size_t c = 0; c < N; c++) {
            count += want[r][c];
            size_t p = rp_csr_find(&m, r, c);
            if (want[r][c]) {
                assert_true(p != (size_t)-1);
                assert_int_equal(m.col[p], c);
                assert_true(p >= m.rowptr[r] && p < m.rowptr[r + 1]);
            } else {
                assert_true(p == (size_t)-1);
            }
        }
    assert_int_equal(m.nnz, count);
    rp_csr_free(&m);
}

/* add accumulates inside the pattern and refuses outside it; apply is the
 * dense product; zero clears the values and keeps the pattern. */
static void test_add_apply_zero_against_dense(void **state)
{
    (void)state;
    enum { N = 25 };
    rp_csr m;
    rp_error err;
    assert_int_equal(rp_csr_init(&m, N, N * 5, &err), RP_OK);
    /* a 1D Laplacian plus one long-range coupling per row */
    for (size_t r = 0; r < N; r++) {
        if (r > 0)
            assert_int_equal(rp_csr_push(&m, r - 1, &err), RP_OK);
        if (r + 1 < N)
            assert_int_equal(rp_csr_push(&m, r + 1, &err), RP_OK);
        assert_int_equal(rp_csr_push(&m, (r * 7 + 3) % N, &err), RP_OK);
        assert_int_equal(rp_csr_end_row(&m, &err), RP_OK);
    }
    assert_invariants(&m);
    double dense[N][N], x[N], y[N];
    memset(dense, 0, sizeof dense);
    uint32_t s = 5;
    for (int pass = 0; pass < 2; pass++) /* twice: add accumulates */
        for (size_t r = 0; r < N; r++)
            for (size_t c = 0; c < N; c++) {
                double v = (double)(lcg(&s) % 1000) / 100.0 - 5.0;
                int in = rp_csr_find(&m, r, c) != (size_t)-1;
                assert_int_equal(rp_csr_add(&m, r, c, v), in ? 0 : -1);
                if (in)
                    dense[r][c] += v;
            }
    for (size_t c = 0; c < N; c++)
        x[c] = sin((double)c) + 0.5;
    rp_csr_apply(&m, x, y);
    for (size_t r = 0; r < N; r++) {
        double want = 0.0;
        for (size_t c = 0; c < N; c++)
            want += dense[r][c] * x[c];
        assert_true(fabs(y[r] - want) <= 1e-12 * (1.0 + fabs(want)));
    }
    size_t nnz = m.nnz;
    rp_csr_zero(&m);
    assert_int_equal(m.nnz, nnz);
    rp_csr_apply(&m, x, y);
    for (size_t r = 0; r < N; r++)
        assert_true(y[r] == 0.0);
    assert_int_equal(rp_csr_add(&m, 4, 5, 2.0), 0);
    assert_true(m.val[rp_csr_find(&m, 4, 5)] == 2.0);
    rp_csr_free(&m);
    assert_null(m.val);
}

/* The errors of pattern building are RP_ERR_INTERNAL with a message. */
static void test_pattern_errors(void **state)
{
    (void)state;
    rp_csr m;
    rp_error err;
    /* a column beyond n */
    assert_int_equal(rp_csr_init(&m, 3, 20, &err), RP_OK);
    err.msg[0] = 0;
    assert_int_equal(rp_csr_push(&m, 3, &err), RP_ERR_INTERNAL);
    assert_true(strlen(err.msg) > 0);
    rp_csr_free(&m);
    /* more rows than n */
    assert_int_equal(rp_csr_init(&m, 2, 20, &err), RP_OK);
    assert_int_equal(rp_csr_end_row(&m, &err), RP_OK);
    assert_int_equal(rp_csr_end_row(&m, &err), RP_OK);
    assert_int_equal(rp_csr_end_row(&m, &err), RP_ERR_INTERNAL);
    assert_int_equal(rp_csr_push(&m, 0, &err), RP_ERR_INTERNAL);
    assert_invariants(&m);
    rp_csr_free(&m);
    /* more entries than cap: 3 distinct columns and the diagonal in room for 3 */
    assert_int_equal(rp_csr_init(&m, 4, 3, &err), RP_OK);
    assert_int_equal(rp_csr_push(&m, 1, &err), RP_OK);
    assert_int_equal(rp_csr_push(&m, 2, &err), RP_OK);
    assert_int_equal(rp_csr_push(&m, 3, &err), RP_OK);
    assert_int_equal(rp_csr_end_row(&m, &err), RP_ERR_INTERNAL);
    rp_csr_free(&m);
}

/* csr.h: "room for n rows and at most cap entries".  A pattern whose final
 * entries number exactly cap fits, also when a row names its own diagonal
 * (the duplicate that end_row adds is removed again). */
static void test_pattern_of_exactly_cap_entries_fits(void **state)
{
    (void)state;
    rp_csr m;
    rp_error err;
    /* the identity of 3 rows, each row naming its diagonal: 3 entries */
    assert_int_equal(rp_csr_init(&m, 3, 3, &err), RP_OK);
    for (size_t r = 0; r < 3; r++) {
        assert_int_equal(rp_csr_push(&m, r, &err), RP_OK);
        rp_status st = rp_csr_end_row(&m, &err);
        if (st != RP_OK)
            print_message("row %zu of a 3-entry pattern in room for 3: %s\n", r, err.msg);
        assert_int_equal(st, RP_OK);
    }
    assert_invariants(&m);
    assert_int_equal(m.nnz, 3);
    rp_csr_free(&m);
}

/* n = 0: an empty matrix is valid and apply does nothing. */
static void test_empty_matrix(void **state)
{
    (void)state;
    rp_csr m;
    rp_error err;
    assert_int_equal(rp_csr_init(&m, 0, 0, &err), RP_OK);
    assert_invariants(&m);
    rp_csr_apply(&m, NULL, NULL);
    rp_csr_zero(&m);
    rp_csr_free(&m);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pattern_invariants_from_any_push_order),
        cmocka_unit_test(test_add_apply_zero_against_dense),
        cmocka_unit_test(test_pattern_errors),
        cmocka_unit_test(test_pattern_of_exactly_cap_entries_fits),
        cmocka_unit_test(test_empty_matrix),
    };
    return cmocka_run_group_tests_name("csr", tests, NULL, NULL);
}
