/* pq.h - a binary min-heap of cells keyed by height, ties broken by
 * insertion order (GRASS r.fill.dir's rule), so that every flood built on
 * it is deterministic.  Used by the priority-flood fill and by the direct
 * water step.
 *
 * An item is 16 bytes: the key, a 32-bit insertion counter and a 32-bit
 * cell index, so grids must have fewer than 2^32 cells (callers check),
 * and ties follow insertion order for the first 2^32 pushes after a clear
 * (past that the counter wraps: still deterministic, no longer first-in
 * first-out among equal keys). */
#ifndef REPOSE_PQ_H
#define REPOSE_PQ_H

#include <stddef.h>
#include <stdint.h>

typedef struct {
    double key;
    uint32_t order;  /* insertion counter: earlier wins a tie */
    uint32_t cell;
} rp_pq_item;

typedef struct {
    rp_pq_item *items;
    size_t n, cap;
    uint32_t counter;
} rp_pq;

void rp_pq_init(rp_pq *q);
void rp_pq_free(rp_pq *q);
void rp_pq_clear(rp_pq *q);
/* Returns 0 on success, -1 when memory runs out. */
int rp_pq_push(rp_pq *q, double key, uint32_t cell);
/* Pops the smallest key (earliest pushed among equals); q must be non-empty. */
rp_pq_item rp_pq_pop(rp_pq *q);
static inline int rp_pq_empty(const rp_pq *q) { return q->n == 0; }

#endif
