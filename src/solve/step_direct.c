/* step_direct.c - the exact water step (direct.h) behind the step
 * interface (step.h).  direct works in volumes: the input rate becomes
 * the volume landing on each cell during the step; its flux is derived
 * from what the step moved, only when asked for. */
#include "repose/solve/direct.h"
#include "repose/solve/step.h"

#include <stdlib.h>
#include <string.h>

typedef struct {
    rp_direct *w;
    const rp_domain *d;
    double dt_s;      /* of the last step, for its flux */
} step_direct;

static void direct_free(void *self)
{
    step_direct *s = self;
    if (!s)
        return;
    rp_direct_free(s->w);
    free(s);
}

static rp_status direct_create(void **self, const rp_domain *d, const rp_step_params *p,
                               rp_error *err)
{
    *self = NULL;
    if (p->gamma != 0.0)
        return rp_fail(err, RP_ERR_INPUT, "direct: is the water step (gamma = 0), not gamma = %g",
                       p->gamma);
    step_direct *s = calloc(1, sizeof *s);
    if (!s)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the direct step");
    s->d = d;
    rp_direct_opts o;
    rp_direct_opts_default(&o);
    o.connectivity = p->connectivity ? p->connectivity : 4;
    o.routing = (rp_direct_routing)p->routing;
    o.flux = !p->no_flux;
    o.cancel = p->cancel;
    o.face_x = p->flux_x; /* the recipe's flux arrays hold the step's moves */
    o.face_y = p->flux_y;
    o.excess = p->w_scratch; /* the rates a step reads once, then its water in motion */
    rp_status st = rp_direct_create(&s->w, d, &o, err);
    if (st != RP_OK) {
        direct_free(s);
        return st;
    }
    *self = s;
    return RP_OK;
}

static rp_status direct_step(void *self, double dt_s, const double *h_prev, const double *w,
                             double *h, rp_step_report *rep, rp_error *err)
{
    step_direct *s = self;
    const rp_domain *d = s->d;
    size_t n = rp_ncells(&d->g);
    double area = d->g.dx * d->g.dy;
    if (h != h_prev)
        memcpy(h, h_prev, n * sizeof *h);
    memset(rep, 0, sizeof *rep);
    s->dt_s = dt_s;
    /* the volume on cell k is w[k] dt dx dy (direct ignores WALL cells) */
    rp_status st = rp_direct_step_scaled(s->w, h, w, dt_s * area, &rep->volume_out_m3, err);
    rep->converged = st == RP_OK;
    return st;
}

static rp_status direct_flux(void *self, double *qx, double *qy, unsigned *failed, rp_error *err)
{
    step_direct *s = self;
    rp_direct_flux_report rep;
    rp_status st = rp_direct_flux(s->w, s->dt_s, qx, qy, &rep, err);
    if (st == RP_OK && !rep.complete && failed)
        *failed |= RP_CHECK_FLUX_SOLVE; /* a lake solve stopped at its cap or by a stop */
    return st;
}

static void direct_flux_next(void *self, int wanted)
{
    step_direct *s = self;
    rp_direct_record_next(s->w, wanted);
}

static size_t direct_state_size(const void *self)
{
    (void)self;
    return 0; /* the exact step carries nothing between steps */
}

static void direct_state_get(const void *self, double *state)
{
    (void)self;
    (void)state;
}

static rp_status direct_state_set(void *self, const double *state, rp_error *err)
{
    (void)self;
    (void)state;
    (void)err;
    return RP_OK;
}

static void direct_describe(const void *self, rp_step_description *dd)
{
    (void)self;
    memset(dd, 0, sizeof *dd);
    dd->method = "direct";
    dd->in_place = 1; /* direct.h: an interrupted step leaves h as it was */
    strcpy(dd->formulation,
           "water: fill and spill (the exact step), no friction variables, no iteration");
}

static void direct_report_text(const rp_step_report *rep, char *buf, size_t size)
{
    (void)rep;
    if (size)
        buf[0] = 0;
}

const rp_step_method rp_step_direct = {
    .name = "direct",
    .sand = 0,
    .create = direct_create,
    .step = direct_step,
    .flux = direct_flux,
    .flux_next = direct_flux_next,
    .state_size = direct_state_size,
    .state_get = direct_state_get,
    .state_set = direct_state_set,
    .describe = direct_describe,
    .report_text = direct_report_text,
    .free = direct_free,
    /* peak RSS of whole runs (bench/memory.sh): 130-160 bytes a cell on
     * generated 200^2 to 800^2 DEMs; 195 taken, as measured on a 1201^2 SRTM
     * tile with many lakes, whose lake-flux solves take more (measured
     * before the run lent its rates as direct's excess and stopped keeping
     * f1, labels, balances and the step's lists between phases: 24 steps of
     * nested 2048^2 then took 95 bytes a cell whole; kept as the guard) */
    .bytes_per_cell = 195.0,
};
