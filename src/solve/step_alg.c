/* step_alg.c - the paper's augmented Lagrangian for water (alg.h) behind
 * the step interface (step.h).  alg computes the face flux with the step;
 * it is kept here until the recipe asks for it.
 *
 * Every step is checked against the exact step (direct.h, on the same
 * stencil and routing) from the same h_prev and input: where alg's h
 * differs from it by more than EXACT_TOL of the exact step's largest change
 * of h, the step fails RP_CHECK_EXACT_STEP and is not converged.  alg's
 * own checks (its criterion and the residuals of (11)-(13), alg.c) pass on
 * states that are at rest and conserve mass but hold the wrong amount in a
 * pit: on a 1 % plane with a 1 m one-cell pit (20 x 20, 2 h of 5 mm/h) alg
 * converged holding 24.9 m3 where the exact step holds 26.3 m3, part of the
 * water routed past the pit; a converged, silent wrong answer.  The exact
 * step costs a small share of an alg step. */
#include "repose/solve/alg.h"
#include "repose/solve/direct.h"
#include "repose/solve/step.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Of the exact step's largest change of h: the water alg scenes are
 * within 1e-4 of the depth where they converge (scene_water). */
#define EXACT_TOL 1e-2

typedef struct {
    rp_alg *a;
    rp_direct *exact; /* the exact step, for the check */
    const rp_domain *d;
    double *qx, *qy; /* the last step's flux */
    double *hx;      /* the exact step's h */
    size_t nfx, nfy;
} step_alg;

static void alg_free(void *self)
{
    step_alg *s = self;
    if (!s)
        return;
    rp_alg_free(s->a);
    rp_direct_free(s->exact);
    free(s->hx);
    free(s->qx);
    free(s->qy);
    free(s);
}

static rp_status alg_create(void **self, const rp_domain *d, const rp_step_params *p,
                            rp_error *err)
{
    *self = NULL;
    step_alg *s = calloc(1, sizeof *s);
    if (!s)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the alg step");
    s->nfx = rp_nfx(&d->g);
    s->nfy = rp_nfy(&d->g);
    s->d = d;
    s->qx = calloc(s->nfx, sizeof *s->qx);
    s->qy = calloc(s->nfy, sizeof *s->qy);
    s->hx = malloc(rp_ncells(&d->g) * sizeof *s->hx);
    if (!s->qx || !s->qy || !s->hx) {
        alg_free(s);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the alg step");
    }
    rp_alg_params ap = {.r1 = p->r1, .r2 = p->r2, .r3 = p->r3, .r4 = p->r4,
                        .theta = p->theta, .omega = p->omega, .tolerance = p->tolerance,
                        .max_iterations = p->max_iterations,
                        .flat_threshold_m = p->flat_threshold_m, .cancel = p->cancel};
    rp_status st = rp_alg_create(&s->a, d, &ap, err);
    rp_direct_opts o;
    rp_direct_opts_default(&o);
    o.flux = 0;
    o.cancel = p->cancel;
    if (st == RP_OK)
        st = rp_direct_create(&s->exact, d, &o, err);
    if (st != RP_OK) {
        alg_free(s);
        return st;
    }
    *self = s;
    return RP_OK;
}

static rp_status alg_step(void *self, double dt_s, const double *h_prev, const double *w,
                          double *h, rp_step_report *rep, rp_error *err)
{
    step_alg *s = self;
    memset(rep, 0, sizeof *rep);
    rp_status st = rp_alg_step(s->a, dt_s, h_prev, w, h, s->qx, s->qy, rep, err);
    if (st != RP_OK)
        return st;
    const rp_grid *g = &s->d->g;
    const size_t n = rp_ncells(g);
    double out;
    memcpy(s->hx, h_prev, n * sizeof *s->hx);
    if ((st = rp_direct_step_scaled(s->exact, s->hx, w, dt_s * g->dx * g->dy, &out, err)))
        return st;
    double change = 0.0, diff = 0.0;
    for (size_t k = 0; k < n; k++) {
        if (s->d->type[k] != RP_CELL_ACTIVE)
            continue;
        change = fmax(change, fabs(s->hx[k] - h_prev[k]));
        diff = fmax(diff, fabs(h[k] - s->hx[k]));
    }
    rep->exact_step_diff_m = diff;
    if (diff > EXACT_TOL * change) {
        rep->failed_checks |= RP_CHECK_EXACT_STEP;
        rep->converged = 0;
    }
    return RP_OK;
}

static rp_status alg_flux(void *self, double *qx, double *qy, unsigned *failed, rp_error *err)
{
    const step_alg *s = self;
    (void)failed;
    (void)err;
    memcpy(qx, s->qx, s->nfx * sizeof *qx);
    memcpy(qy, s->qy, s->nfy * sizeof *qy);
    return RP_OK;
}

static size_t alg_state_size(const void *self)
{
    return rp_alg_state_size(((const step_alg *)self)->a);
}

static void alg_state_get(const void *self, double *state)
{
    rp_alg_state_get(((const step_alg *)self)->a, state);
}

static rp_status alg_state_set(void *self, const double *state, rp_error *err)
{
    return rp_alg_state_set(((step_alg *)self)->a, state, err);
}

static void alg_describe(const void *self, rp_step_description *dd)
{
    (void)self;
    memset(dd, 0, sizeof *dd);
    dd->method = "alg";
    strcpy(dd->formulation, "water: q, h, zeta with multipliers lambda, mu1, mu2 and the r4 "
                            "anti-swirl term; no p, no nu, no constraint (14)");
}

static void alg_report_text(const rp_step_report *rep, char *buf, size_t size)
{
    snprintf(buf, size,
             "iterations=%d inner=%ld criterion=%.3g mass_residual=%.3gm uphill=%.3g "
             "exact_step_diff=%.3gm",
             rep->iterations, rep->inner_iterations, rep->criterion, rep->mass_residual_m,
             rep->uphill_residual, rep->exact_step_diff_m);
}

const rp_step_method rp_step_alg = {
    .name = "alg",
    .sand = 0,
    .create = alg_create,
    .step = alg_step,
    .flux = alg_flux,
    .state_size = alg_state_size,
    .state_get = alg_state_get,
    .state_set = alg_state_set,
    .describe = alg_describe,
    .report_text = alg_report_text,
    .free = alg_free,
    /* peak RSS of whole runs, 200^2 against 400^2 generated DEMs
     * (bench/memory.sh): 658 bytes a cell */
    .bytes_per_cell = 660.0,
};
