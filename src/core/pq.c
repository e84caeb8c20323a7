/* pq.c - binary min-heap with insertion-order ties; see pq.h. */
#include "repose/core/pq.h"

#include <stdlib.h>

static int less(const rp_pq_item *a, const rp_pq_item *b)
{
    if (a->key != b->key)
        return a->key < b->key;
    return a->order < b->order;
}

void rp_pq_init(rp_pq *q)
{
    q->items = NULL;
    q->n = q->cap = 0;
    q->counter = 0;
}

void rp_pq_free(rp_pq *q)
{
    free(q->items);
    rp_pq_init(q);
}

void rp_pq_clear(rp_pq *q)
{
    q->n = 0;
    q->counter = 0;
}

int rp_pq_push(rp_pq *q, double key, uint32_t cell)
{
    if (q->n == q->cap) {
        size_t cap = q->cap ? 2 * q->cap : 256;
        rp_pq_item *it = realloc(q->items, cap * sizeof *it);
        if (!it)
            return -1;
        q->items = it;
        q->cap = cap;
    }
    rp_pq_item x = {key, q->counter++, cell};
    size_t k = q->n++;
    while (k > 0) {
        size_t p = (k - 1) / 2;
        if (!less(&x, &q->items[p]))
            break;
        q->items[k] = q->items[p];
        k = p;
    }
    q->items[k] = x;
    return 0;
}

rp_pq_item rp_pq_pop(rp_pq *q)
{
    rp_pq_item top = q->items[0];
    rp_pq_item x = q->items[--q->n];
    size_t k = 0, n = q->n;
    for (;;) {
        size_t c = 2 * k + 1;
        if (c >= n)
            break;
        if (c + 1 < n && less(&q->items[c + 1], &q->items[c]))
            c++;
        if (!less(&q->items[c], &x))
            break;
        q->items[k] = q->items[c];
        k = c;
    }
    if (n > 0)
        q->items[k] = x;
    return top;
}
