/* step.c - the registry of step methods and the names of their checks
 * (step.h).  A new method adds its table to rp_step_methods[]. */
#include "repose/solve/step.h"

#include <stdio.h>
#include <string.h>

extern const rp_step_method rp_step_direct, rp_step_alg, rp_step_sand;

const rp_step_method *const rp_step_methods[] = {
    &rp_step_direct, /* water: the exact fill-and-spill step */
    &rp_step_alg,    /* water: the paper's augmented Lagrangian */
    &rp_step_sand,   /* sand: the paper's augmented Lagrangian, gamma > 0 */
    NULL
};

const rp_step_method *rp_step_method_find(const char *name, int sand)
{
    for (size_t k = 0; rp_step_methods[k]; k++)
        if (!strcmp(rp_step_methods[k]->name, name) && rp_step_methods[k]->sand == !!sand)
            return rp_step_methods[k];
    return NULL;
}

static const char *const check_names[RP_CHECK_COUNT] = {
    "criterion", "mass", "uphill", "downhill", "repose", "split", "support", "bare-flux",
    "flux-solve", "remaining", "level-flux", "active-set", "finite", "iterations", "parallel",
    "exact-step"
};

const char *rp_step_check_name(unsigned bit_index)
{
    return bit_index < RP_CHECK_COUNT ? check_names[bit_index] : NULL;
}

void rp_step_checks_text(unsigned mask, char *buf, size_t size)
{
    size_t used = 0;
    if (size == 0)
        return;
    buf[0] = 0;
    for (unsigned b = 0; b < RP_CHECK_COUNT; b++) {
        if (!(mask & (1u << b)))
            continue;
        int w = snprintf(buf + used, size - used, "%s%s", used ? ", " : "", check_names[b]);
        if (w < 0 || (size_t)w >= size - used)
            return;
        used += (size_t)w;
    }
}
