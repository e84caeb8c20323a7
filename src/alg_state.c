/* alg_state.c - the warm-start state of the alg solver as one vector, so
 * that a checkpoint (checkpoint.h) can carry it and a resumed run goes on
 * with exactly the multipliers an uninterrupted one would have. */
#include <string.h>

#include "alg_internal.h"
#include "repose/alg.h"

size_t rp_alg_state_size(const rp_alg *a)
{
    return 3 * a->nf + 2 * a->nc + 1;
}

void rp_alg_state_get(const rp_alg *a, double *v)
{
    memcpy(v, a->q, a->nf * sizeof *v);
    memcpy(v + a->nf, a->zeta, a->nf * sizeof *v);
    memcpy(v + 2 * a->nf, a->mu1, a->nf * sizeof *v);
    memcpy(v + 3 * a->nf, a->lam, a->nc * sizeof *v);
    memcpy(v + 3 * a->nf + a->nc, a->mu2, a->nc * sizeof *v);
    v[3 * a->nf + 2 * a->nc] = a->dt_prev;
}

rp_status rp_alg_state_set(rp_alg *a, const double *v, rp_error *err)
{
    (void)err;
    memcpy(a->q, v, a->nf * sizeof *v);
    memcpy(a->zeta, v + a->nf, a->nf * sizeof *v);
    memcpy(a->mu1, v + 2 * a->nf, a->nf * sizeof *v);
    memcpy(a->lam, v + 3 * a->nf, a->nc * sizeof *v);
    memcpy(a->mu2, v + 3 * a->nf + a->nc, a->nc * sizeof *v);
    a->dt_prev = v[3 * a->nf + 2 * a->nc];
    return RP_OK;
}
