/* step_sand.c - the augmented Lagrangian for granular material (sand.h)
 * behind the step interface (step.h), registered as method "alg" for
 * gamma > 0.  The formulation (reduced, full, obstacle) is decided when
 * the solver is made, from the support, and described here. */
#include "repose/solve/sand.h"
#include "repose/solve/step.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    rp_sand *solver;
    const rp_domain *d;
    int asked;       /* the formulation was asked for (not auto) */
    double gamma;
    double *fx, *fy; /* the last step's face flux */
    size_t nfx, nfy;
} step_sand;

static void sand_free(void *self)
{
    step_sand *s = self;
    if (!s)
        return;
    rp_sand_free(s->solver);
    free(s->fx);
    free(s->fy);
    free(s);
}

static rp_status sand_create(void **self, const rp_domain *d, const rp_step_params *p,
                             rp_error *err)
{
    *self = NULL;
    step_sand *s = calloc(1, sizeof *s);
    if (!s)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the sand step");
    s->d = d;
    s->gamma = p->gamma;
    s->asked = p->formulation != RP_SAND_AUTO;
    s->nfx = rp_nfx(&d->g);
    s->nfy = rp_nfy(&d->g);
    s->fx = calloc(s->nfx, sizeof *s->fx);
    s->fy = calloc(s->nfy, sizeof *s->fy);
    if (!s->fx || !s->fy) {
        sand_free(s);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the sand step");
    }
    rp_sand_params sp = {.gamma = p->gamma, .r1 = p->r1, .r2 = p->r2, .r3 = p->r3,
                         .theta = p->theta, .omega = p->omega, .tolerance = p->tolerance,
                         .max_iterations = p->max_iterations,
                         .formulation = (rp_sand_formulation)p->formulation,
                         .flat_threshold_m = p->flat_threshold_m, .cancel = p->cancel};
    rp_status st = rp_sand_create(&s->solver, d, &sp, err);
    if (st != RP_OK) {
        sand_free(s);
        return st;
    }
    *self = s;
    return RP_OK;
}

static rp_status sand_step(void *self, double dt_s, const double *h_prev, const double *w,
                           double *h, rp_step_report *rep, rp_error *err)
{
    step_sand *s = self;
    memset(rep, 0, sizeof *rep);
    return rp_sand_step(s->solver, dt_s, h_prev, w, h, s->fx, s->fy, rep, err);
}

static rp_status sand_flux(void *self, double *qx, double *qy, unsigned *failed, rp_error *err)
{
    const step_sand *s = self;
    (void)failed;
    (void)err;
    memcpy(qx, s->fx, s->nfx * sizeof *qx);
    memcpy(qy, s->fy, s->nfy * sizeof *qy);
    return RP_OK;
}

static size_t sand_state_size(const void *self)
{
    return rp_sand_state_size(((const step_sand *)self)->solver);
}

static void sand_state_get(const void *self, double *state)
{
    rp_sand_state_get(((const step_sand *)self)->solver, state);
}

static rp_status sand_state_set(void *self, const double *state, rp_error *err)
{
    return rp_sand_state_set(((step_sand *)self)->solver, state, err);
}

static void sand_describe(const void *self, rp_step_description *dd)
{
    const step_sand *s = self;
    memset(dd, 0, sizeof *dd);
    dd->method = "alg";
    size_t n_steep = 0;
    rp_sand_support(s->solver, &n_steep, &dd->max_support_slope);
    dd->steep_cells = (long)n_steep;
    rp_sand_formulation fu = rp_sand_formulation_used(s->solver);
    static const char *const names[] = {"auto", "reduced", "full", "obstacle", "qvi"};
    dd->formulation_name = names[fu];
    const char *what =
        fu == RP_SAND_REDUCED
            ? "q and p with multiplier nu; h from mass conservation (eq. 8); no zeta, no "
              "constraints (11)-(13), (16)"
        : fu == RP_SAND_FULL
            ? "q, p, h, zeta with multipliers lambda, mu1, mu2, nu: eqs. (10)-(21)"
        : fu == RP_SAND_QVI
            ? "q and p with multiplier nu, h from mass conservation; bare steep faces bounded "
              "by their own drop, a fixed point of convex problems (Prigozhin)"
            : "q, p, h with multipliers lambda, nu and h >= h0; without the downhill "
              "constraints (12)-(13) and zeta";
    const char *why = s->asked ? "asked for in the job"
                      : n_steep ? "auto: part of the support is steeper than gamma"
                                : "auto: the support is nowhere steeper than gamma";
    snprintf(dd->formulation, sizeof dd->formulation,
             "sand, gamma = %g: %s formulation (%s): %s; support steeper than gamma on %zu "
             "of %zu active cells (steepest %.3g)",
             s->gamma, dd->formulation_name, why, what, n_steep, s->d->n_active,
             dd->max_support_slope);
    if (fu == RP_SAND_FULL)
        snprintf(dd->note, sizeof dd->note,
                 "the full formulation (12)-(13) often stops short of convergence (README, "
                 "\"Sand\"); formulation: qvi converges on steep supports");
}

static void sand_report_text(const rp_step_report *rep, char *buf, size_t size)
{
    snprintf(buf, size,
             "iterations=%d inner=%ld criterion=%.3g split=%.3g repose=%.3g mass_residual=%.3gm "
             "downhill=%.3g",
             rep->iterations, rep->inner_iterations, rep->criterion, rep->split_residual,
             rep->repose_residual, rep->mass_residual_m, rep->downhill_residual);
}

const rp_step_method rp_step_sand = {
    .name = "alg",
    .sand = 1,
    .create = sand_create,
    .step = sand_step,
    .flux = sand_flux,
    .state_size = sand_state_size,
    .state_get = sand_state_get,
    .state_set = sand_state_set,
    .describe = sand_describe,
    .report_text = sand_report_text,
    .free = sand_free,
    /* peak RSS of whole runs, 200^2 against 400^2 generated DEMs (full
     * formulation; obstacle the same; bench/memory.sh): 706 bytes a cell */
    .bytes_per_cell = 710.0,
};
