/* test_pq.c - the priority queue of the floods (pq.h): pops come out in
 * key order, equal keys in the order they were pushed (the documented
 * tie rule that makes every flood deterministic), against a stable sort
 * of the same pushes; interleaved pushes and pops; clear restarts the
 * insertion counter; growth past the first allocation; NaN-free keys of
 * every sign, and infinities. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <math.h>
#include <stdlib.h>

#include "repose/core/pq.h"

typedef struct {
    double key;
    size_t cell;
    size_t seq; /* push order */
} pushed;

/* stable order: key, then push order */
static int by_key_then_seq(const void *a, const void *b)
{
    const pushed *x = a, *y = b;
    if (x->key != y->key)
        return x->key < y->key ? -1 : 1;
    return (x->seq > y->seq) - (x->seq < y->seq);
}

/* a small deterministic generator (LCG, Numerical Recipes constants) */
static uint32_t lcg(uint32_t *s)
{
    *s = *s * 1664525u + 1013904223u;
    return *s >> 8;
}

static void test_pops_in_key_order_ties_by_insertion(void **state)
{
    (void)state;
    enum { N = 5000 };
    pushed *p = malloc(N * sizeof *p);
    rp_pq q;
    rp_pq_init(&q);
    uint32_t s = 7;
    for (size_t k = 0; k < N; k++) {
        /* few distinct keys, so that most pops are ties */
        p[k].key = (double)(lcg(&s) % 17) - 8.0;
        p[k].cell = lcg(&s); /* cells carry no order of their own */
        p[k].seq = k;
        assert_int_equal(rp_pq_push(&q, p[k].key, p[k].cell), 0);
    }
    qsort(p, N, sizeof *p, by_key_then_seq);
    for (size_t k = 0; k < N; k++) {
        assert_false(rp_pq_empty(&q));
        rp_pq_item it = rp_pq_pop(&q);
        assert_true(it.key == p[k].key);
        assert_int_equal(it.cell, p[k].cell);
        assert_int_equal(it.order, p[k].seq);
    }
    assert_true(rp_pq_empty(&q));
    rp_pq_free(&q);
    free(p);
}

/* Equal keys only: the queue is a FIFO. */
static void test_equal_keys_come_out_first_in_first_out(void **state)
{
    (void)state;
    rp_pq q;
    rp_pq_init(&q);
    for (size_t c = 0; c < 1000; c++)
        assert_int_equal(rp_pq_push(&q, 3.5, 999 - c), 0);
    for (size_t c = 0; c < 1000; c++)
        assert_int_equal(rp_pq_pop(&q).cell, 999 - c);
    assert_true(rp_pq_empty(&q));
    rp_pq_free(&q);
}

/* Pushes between pops (as a flood pushes its neighbours): each pop is the
 * smallest key among those in the queue, earliest pushed among equals;
 * checked against a linear scan of what is in the queue. */
static void test_interleaved_push_and_pop(void **state)
{
    (void)state;
    enum { N = 3000 };
    pushed *in = malloc(N * sizeof *in);
    uint8_t *gone = calloc(N, 1);
    size_t n = 0, pops = 0;
    rp_pq q;
    rp_pq_init(&q);
    uint32_t s = 12345;
    while (n < N || !rp_pq_empty(&q)) {
        int push = n < N && (rp_pq_empty(&q) || lcg(&s) % 3 != 0);
        if (push) {
            in[n].key = (double)(lcg(&s) % 50) * 0.25;
            in[n].cell = n;
            in[n].seq = n;
            assert_int_equal(rp_pq_push(&q, in[n].key, in[n].cell), 0);
            n++;
            continue;
        }
        size_t best = N;
        for (size_t k = 0; k < n; k++)
            if (!gone[k] && (best == N || in[k].key < in[best].key))
                best = k; /* the first of the smallest: earliest pushed */
        rp_pq_item it = rp_pq_pop(&q);
        assert_int_equal(it.cell, in[best].cell);
        assert_true(it.key == in[best].key);
        gone[best] = 1;
        pops++;
    }
    assert_int_equal(pops, N);
    rp_pq_free(&q);
    free(in);
    free(gone);
}

/* Negative, zero, huge and infinite keys order as doubles do; -0 and +0
 * are equal keys, so they keep their push order. */
static void test_extreme_keys(void **state)
{
    (void)state;
    const double keys[] = {INFINITY, 1e300, 0.0, -1e-300, -INFINITY, -0.0, 1.0, -1e300};
    const size_t order[] = {4, 7, 3, 2, 5, 6, 1, 0}; /* indices into keys, popped */
    rp_pq q;
    rp_pq_init(&q);
    for (size_t k = 0; k < 8; k++)
        assert_int_equal(rp_pq_push(&q, keys[k], k), 0);
    for (size_t k = 0; k < 8; k++)
        assert_int_equal(rp_pq_pop(&q).cell, order[k]);
    rp_pq_free(&q);
}

/* clear empties the queue and restarts the tie counter; the storage is
 * kept (no reallocation on the next pushes). */
static void test_clear_restarts(void **state)
{
    (void)state;
    rp_pq q;
    rp_pq_init(&q);
    for (size_t c = 0; c < 600; c++) /* past the first allocation (256) */
        assert_int_equal(rp_pq_push(&q, (double)(c % 7), c), 0);
    size_t cap = q.cap;
    assert_true(cap >= 600);
    rp_pq_clear(&q);
    assert_true(rp_pq_empty(&q));
    assert_int_equal(q.cap, cap);
    assert_int_equal(rp_pq_push(&q, 2.0, 11), 0);
    assert_int_equal(rp_pq_push(&q, 1.0, 12), 0);
    assert_int_equal(rp_pq_push(&q, 2.0, 13), 0);
    rp_pq_item a = rp_pq_pop(&q), b = rp_pq_pop(&q), c = rp_pq_pop(&q);
    assert_int_equal(a.cell, 12);
    assert_int_equal(a.order, 1);
    assert_int_equal(b.cell, 11);
    assert_int_equal(b.order, 0);
    assert_int_equal(c.cell, 13);
    assert_true(rp_pq_empty(&q));
    rp_pq_free(&q);
    assert_null(q.items);
    assert_int_equal(q.n, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pops_in_key_order_ties_by_insertion),
        cmocka_unit_test(test_equal_keys_come_out_first_in_first_out),
        cmocka_unit_test(test_interleaved_push_and_pop),
        cmocka_unit_test(test_extreme_keys),
        cmocka_unit_test(test_clear_restarts),
    };
    return cmocka_run_group_tests_name("pq", tests, NULL, NULL);
}
