/* al.c - the augmented-Lagrangian skeleton shared by the water (alg.c)
 * and sand (sand.c) solvers: parameter checks, the arrays of a solver
 * allocated and freed from one table, the step data, the outer/inner
 * loop with its NaN/Inf abort, the report, and the warm start as a flat
 * array.  The loop is stated in al_internal.h; each Lagrangian (its
 * assembly, its one-point step, its multipliers and its stopping test) is
 * in its own file.
 */
#include "al_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "repose/core/mac.h"
#include "repose/core/stencil.h"

/* The inner cycles stop when neither q nor h moves by more than this
 * fraction of q_c or d_c in a cycle; INNER_SWEEPS bounds each sub-solve. */
#define INNER_TOL 1e-6
enum { INNER_SWEEPS = 50 };
#define DEPTH_FLOOR_M 1e-6 /* d_c when nothing falls in the step */

static const rp_al_array core_arrays[] = {
    RP_AL_ARRAY(rp_al, q, RP_AL_FACES, RP_AL_CARRIED),
    RP_AL_ARRAY(rp_al, lam, RP_AL_CELLS, RP_AL_CARRIED),
    RP_AL_ARRAY(rp_al, f, RP_AL_CELLS, 0),     RP_AL_ARRAY(rp_al, w, RP_AL_CELLS, 0),
    RP_AL_ARRAY(rp_al, h, RP_AL_CELLS, 0),     RP_AL_ARRAY(rp_al, qbar, RP_AL_FACES, 0),
    RP_AL_ARRAY(rp_al, g, RP_AL_FACES, 0),     RP_AL_ARRAY(rp_al, div, RP_AL_CELLS, 0),
    RP_AL_ARRAY(rp_al, tq, RP_AL_FACES, 0),    RP_AL_ARRAY(rp_al, th, RP_AL_CELLS, 0),
    RP_AL_ARRAY(rp_al, bq, RP_AL_FACES, 0),    RP_AL_ARRAY(rp_al, bh, RP_AL_CELLS, 0),
    RP_AL_ARRAY(rp_al, qlo, RP_AL_FACES, 0),   RP_AL_ARRAY(rp_al, qhi, RP_AL_FACES, 0),
    RP_AL_ARRAY(rp_al, hlo, RP_AL_CELLS, 0),
};
enum { N_CORE = sizeof core_arrays / sizeof *core_arrays };

/* ---- the two tables ---------------------------------------------------- */

/* Entry i of the core table then of the solver's: where its pointer
 * lives, how many elements and bytes it has, its flags.  The pointers are
 * read and written with memcpy, so that one table serves double and byte
 * arrays. */
typedef struct {
    void *slot;
    size_t len, bytes;
    uint8_t flags;
} entry;

static entry entry_at(const rp_al *al, size_t i)
{
    const rp_al_array *t = i < N_CORE ? &core_arrays[i] : &al->ops->arrays[i - N_CORE];
    entry e = {(char *)al + t->offset, 0, 0, t->flags};
    int bytes = t->extent == RP_AL_CELL_BYTES || t->extent == RP_AL_FACE_BYTES;
    int slots = t->extent == RP_AL_SLOTS || t->extent == RP_AL_SLOT_INDICES;
    e.len = t->extent == RP_AL_FACES || t->extent == RP_AL_FACE_BYTES ? al->nf
            : slots                                                  ? 4 * al->nc
                                                                      : al->nc;
    e.bytes = e.len * (bytes                                   ? 1
                       : t->extent == RP_AL_SLOT_INDICES ? sizeof(size_t)
                                                         : sizeof(double));
    return e;
}

static void *get_ptr(const entry *e)
{
    void *p;
    memcpy(&p, e->slot, sizeof p);
    return p;
}

static void set_ptr(const entry *e, void *p) { memcpy(e->slot, &p, sizeof p); }

static size_t n_arrays(const rp_al *al) { return N_CORE + al->ops->n_arrays; }

/* ---- parameters --------------------------------------------------------- */

rp_status rp_al_check_positive(const char *who, const char *name, double v, const char *why,
                               rp_error *err)
{
    if (v > 0.0 && isfinite(v))
        return RP_OK;
    return rp_fail(err, RP_ERR_INPUT, "%s: invalid argument: %s = %g (must be finite and > 0%s%s)",
                   who, name, v, why ? ": " : "", why ? why : "");
}

rp_status rp_al_check(const char *who, const rp_al_params *p, rp_error *err)
{
    rp_status st;
    if ((st = rp_al_check_positive(who, "r1", p->r1, NULL, err)) ||
        (st = rp_al_check_positive(who, "tolerance", p->tolerance, NULL, err)))
        return st;
    if (!(p->theta > 0.0 && p->theta <= 2.0))
        return rp_fail(err, RP_ERR_INPUT, "%s: invalid argument: theta = %g (must be in (0, 2])",
                       who, p->theta);
    if (!(p->omega > 0.0 && p->omega < 2.0))
        return rp_fail(err, RP_ERR_INPUT, "%s: invalid argument: omega = %g (must be in (0, 2))",
                       who, p->omega);
    if (p->max_iterations < 1)
        return rp_fail(err, RP_ERR_INPUT, "%s: invalid argument: max_iterations = %d (must be >= 1)",
                       who, p->max_iterations);
    if (!(p->flat_threshold_m >= 0.0 && isfinite(p->flat_threshold_m)))
        return rp_fail(err, RP_ERR_INPUT,
                       "%s: invalid argument: flat_threshold_m = %g (must be finite and >= 0)", who,
                       p->flat_threshold_m);
    return RP_OK;
}

/* ---- creation ------------------------------------------------------------ */

void *rp_al_new(size_t size, const rp_domain *d, const rp_al_ops *ops, const rp_al_params *p,
                int h_variable, rp_error *err)
{
    rp_al *al = calloc(1, size);
    if (!al) {
        rp_fail(err, RP_ERR_INTERNAL, "out of memory for the %s solver", ops->name);
        return NULL;
    }
    const rp_grid *g = &d->g;
    al->d = d;
    al->ops = ops;
    al->p = *p;
    al->h_variable = h_variable;
    al->inner_cycles = 1;
    al->nc = rp_ncells(g);
    al->nfx = rp_nfx(g);
    al->nf = rp_stencil_nfaces(g);
    al->area = g->dx * g->dy;
    rp_al_set_omega(al, d->n_active + d->n_outlet);
    int oom = 0;
    for (size_t i = 0; i < n_arrays(al); i++) {
        entry e = entry_at(al, i);
        void *a = calloc(e.bytes ? e.bytes : 1, 1);
        set_ptr(&e, a);
        oom |= !a;
    }
    size_t nf = al->nf;
    al->ql_start = calloc(nf + 1, sizeof *al->ql_start);
    al->ql_idx = calloc(nf, sizeof *al->ql_idx);
    al->ql_member = calloc(nf, 1);
    oom |= !al->ql_start || !al->ql_idx || !al->ql_member;
    oom |= !(al->backup = malloc(rp_al_state_size(al) * sizeof *al->backup));
    if (oom) {
        rp_al_free(al);
        rp_fail(err, RP_ERR_INTERNAL, "out of memory for the %s solver on %d x %d cells",
                ops->name, g->nx, g->ny);
        return NULL;
    }
    size_t maxline = (size_t)(g->nx > g->ny ? g->nx : g->ny) + 1;
    if (rp_mac_q_pattern(d, &al->Aq, err) || (h_variable && rp_mac_h_pattern(d, &al->Ah, err)) ||
        rp_inner_sor_create(&al->inner, maxline, err)) {
        rp_al_free(al);
        return NULL;
    }
    rp_mac_q_bounds_lines(d, al->qlo, al->qhi, al->ql_start, al->ql_idx, al->ql_member,
                          &al->qlines);
    for (size_t k = 0; k < al->nc; k++)
        al->hlo[k] = d->h0[k];
    return al;
}

void rp_al_free(rp_al *al)
{
    if (!al)
        return;
    if (al->ops->release)
        al->ops->release(al);
    for (size_t i = 0; i < n_arrays(al); i++) {
        entry e = entry_at(al, i);
        free(get_ptr(&e));
    }
    free(al->ql_start);
    free(al->ql_idx);
    free(al->ql_member);
    free(al->backup);
    rp_csr_free(&al->Aq);
    rp_csr_free(&al->Ah);
    rp_inner_destroy(al->inner);
    free(al);
}

void rp_al_set_omega(rp_al *al, size_t n_omega)
{
    al->n_omega = n_omega;
    al->omega_area = (double)n_omega * al->area;
}

/* ---- the step data -------------------------------------------------------- */

rp_status rp_al_prepare(rp_al *al, double dt, const double *h_prev, const double *w,
                        rp_error *err)
{
    double qin;
    rp_status st = rp_mac_step_input(al->d, al->ops->name, dt, h_prev, w, al->w, al->f, &qin, err);
    if (st)
        return st;
    al->dt = dt;
    al->r1 = al->p.r1 / dt;
    al->depth_c = fmax(qin * dt / al->omega_area, DEPTH_FLOOR_M);
    al->flux_c = al->depth_c * sqrt(al->omega_area) / dt;
    /* lam is stored in m/s: dt lam is the height it stands for */
    if (al->dt_prev > 0.0 && al->dt_prev != dt)
        for (size_t k = 0; k < al->nc; k++)
            al->lam[k] *= al->dt_prev / dt;
    al->dt_prev = dt;
    al->ops->scale(al);
    return RP_OK;
}

/* ---- the loop ---------------------------------------------------------------- */

rp_status rp_al_solve_q_inner(rp_al *al, long *work, rp_error *err)
{
    const rp_inner_control cq = {INNER_SWEEPS, INNER_TOL * al->flux_c, al->p.omega, al->p.cancel};
    const rp_inner_problem pq = {&al->Aq, al->bq, al->qlo, al->qhi, &al->qlines, &al->d->g,
                                 RP_INNER_FACES};
    rp_inner_result r;
    rp_status st;
    if ((st = al->ops->assemble_q(al, err)) ||
        (st = rp_inner_solve(al->inner, &pq, &cq, al->q, &r, err)))
        return st;
    *work += r.sweeps;
    return RP_OK;
}

/* The inner cycles of one outer iteration (al_internal.h). */
static rp_status inner_cycles(rp_al *al, rp_step_report *rep, rp_error *err)
{
    const rp_domain *d = al->d;
    const rp_inner_control ch = {INNER_SWEEPS, INNER_TOL * al->depth_c, al->p.omega, al->p.cancel};
    const rp_inner_problem ph = {&al->Ah, al->bh, al->hlo, NULL, NULL, &d->g, RP_INNER_CELLS};
    rp_status st;
    for (int cyc = 0; cyc < al->inner_cycles; cyc++) {
        rp_inner_result r;
        int last = cyc + 1 == al->inner_cycles;
        if (!last) {
            memcpy(al->tq, al->q, al->nf * sizeof *al->q);
            memcpy(al->th, al->h, al->nc * sizeof *al->h);
        }
        if ((st = (al->ops->solve_q ? al->ops->solve_q : rp_al_solve_q_inner)(
                 al, &rep->inner_iterations, err)))
            return st;
        if (al->h_variable) {
            if ((st = al->ops->assemble_h(al, err)) ||
                (st = rp_inner_solve(al->inner, &ph, &ch, al->h, &r, err)))
                return st;
            rep->inner_iterations += r.sweeps;
        }
        al->ops->local(al);
        if (last || (!(rp_mac_max_change(al->q, al->tq, al->nf) > INNER_TOL * al->flux_c) &&
                     !(rp_mac_max_change(al->h, al->th, al->nc) > INNER_TOL * al->depth_c)))
            break;
    }
    return RP_OK;
}

static int all_finite(const rp_al *al)
{
    if (!rp_mac_all_finite(al->h, al->nc))
        return 0;
    for (size_t i = 0; i < n_arrays(al); i++) {
        entry e = entry_at(al, i);
        if ((e.flags & RP_AL_CARRIED) && !rp_mac_all_finite(get_ptr(&e), e.len))
            return 0;
    }
    return 1;
}

rp_status rp_al_step(rp_al *al, double dt, const double *h_prev, const double *w, double *h,
                     double *qx, double *qy, rp_step_report *rep, rp_error *err)
{
    const rp_domain *d = al->d;
    memset(rep, 0, sizeof *rep);
    rp_al_state_get(al, al->backup);
    rp_status st = rp_al_prepare(al, dt, h_prev, w, err);
    if (st)
        return st;
    /* warm start: h from mass conservation with the carried q */
    rp_stencil_div(&d->g, al->q, al->q + al->nfx, al->div);
    for (size_t k = 0; k < al->nc; k++)
        al->h[k] = d->type[k] == RP_CELL_ACTIVE ? fmax(d->h0[k], al->f[k] - dt * al->div[k])
                                                : d->h0[k];
    int n;
    for (n = 1; n <= al->p.max_iterations; n++) {
        if (al->p.cancel && *al->p.cancel) {
            rp_al_state_set(al, al->backup, NULL); /* finite: it was the state before */
            rep->iterations = n - 1;
            return rp_fail(err, RP_ERR_INTERRUPTED, "%s step: cancelled at outer iteration %d",
                           al->ops->name, n);
        }
        memcpy(al->qbar, al->q, al->nf * sizeof *al->q);
        al->ops->begin(al);
        if ((st = inner_cycles(al, rep, err))) {
            if (st == RP_ERR_INTERRUPTED) /* stopped inside an inner solve */
                rp_al_state_set(al, al->backup, NULL);
            return st;
        }
        al->ops->multipliers(al);
        if (!all_finite(al)) {
            rep->iterations = n;
            rep->nonfinite = 1;
            rep->nonfinite_iteration = n;
            rep->failed_checks = RP_CHECK_FINITE;
            memcpy(h, h_prev, al->nc * sizeof *h);
            memset(qx, 0, al->nfx * sizeof *qx);
            memset(qy, 0, (al->nf - al->nfx) * sizeof *qy);
            rp_al_reset(al);
            return rp_fail(err, RP_ERR_NUMERIC, "%s step: NaN or Inf at outer iteration %d",
                           al->ops->name, n);
        }
        int t = al->ops->test(al, n, rep);
        if (t > 0)
            rep->converged = 1;
        if (t != 0)
            break;
    }
    rep->iterations = n > al->p.max_iterations ? al->p.max_iterations : n;
    if (!rep->converged && n > al->p.max_iterations)
        rep->failed_checks |= RP_CHECK_ITERATIONS;
    rep->volume_out_m3 = rp_mac_volume_out(d, al->q, al->w, al->dt);
    for (size_t k = 0; k < al->nc; k++)
        h[k] = d->type[k] == RP_CELL_WALL ? h_prev[k] : al->h[k];
    memcpy(qx, al->q, al->nfx * sizeof *qx);
    memcpy(qy, al->q + al->nfx, (al->nf - al->nfx) * sizeof *qy);
    return RP_OK;
}

/* ---- the warm start ------------------------------------------------------------ */

size_t rp_al_state_size(const rp_al *al)
{
    size_t n = 1; /* dt_prev */
    for (size_t i = 0; i < n_arrays(al); i++) {
        entry e = entry_at(al, i);
        if (e.flags & RP_AL_CARRIED)
            n += e.len;
    }
    return n;
}

void rp_al_state_get(const rp_al *al, double *s)
{
    size_t o = 0;
    for (size_t i = 0; i < n_arrays(al); i++) {
        entry e = entry_at(al, i);
        if (e.flags & RP_AL_CARRIED) {
            memcpy(s + o, get_ptr(&e), e.bytes);
            o += e.len;
        }
    }
    s[o] = al->dt_prev;
}

rp_status rp_al_state_set(rp_al *al, const double *s, rp_error *err)
{
    size_t n = rp_al_state_size(al), o = 0;
    for (size_t i = 0; i < n; i++)
        if (!isfinite(s[i]))
            return rp_fail(err, RP_ERR_INPUT, "%s state: value %zu of %zu is not finite",
                           al->ops->name, i, n);
    for (size_t i = 0; i < n_arrays(al); i++) {
        entry e = entry_at(al, i);
        if (!(e.flags & RP_AL_CARRIED))
            continue;
        for (size_t j = 0; (e.flags & RP_AL_NONNEG) && j < e.len; j++)
            if (s[o + j] < 0.0)
                return rp_fail(err, RP_ERR_INPUT,
                               "%s state: negative slack or multiplier at %zu", al->ops->name,
                               o + j);
        o += e.len;
    }
    if (s[n - 1] < 0.0)
        return rp_fail(err, RP_ERR_INPUT, "%s state: negative time step %g s", al->ops->name,
                       s[n - 1]);
    o = 0;
    for (size_t i = 0; i < n_arrays(al); i++) {
        entry e = entry_at(al, i);
        if (e.flags & RP_AL_CARRIED) {
            memcpy(get_ptr(&e), s + o, e.bytes);
            o += e.len;
        }
    }
    al->dt_prev = s[n - 1];
    rp_mac_mask(al->d, al->q); /* eq. 15, whatever the file says */
    return RP_OK;
}

/* Where value v of an array of extent x on grid g (cells, slots or faces,
 * x-faces first) lands on grid G whose cell (di, dj) is g's (0, 0). */
static size_t moved(const rp_grid *g, const rp_grid *G, int x, size_t v, int di, int dj)
{
    if (x == RP_AL_FACES) {
        size_t nfx = rp_nfx(g);
        if (v < nfx) {
            size_t i = v % (size_t)(g->nx + 1), j = v / (size_t)(g->nx + 1);
            return rp_fx(G, (int)i + di, (int)j + dj);
        }
        v -= nfx;
        size_t i = v % (size_t)g->nx, j = v / (size_t)g->nx;
        return rp_nfx(G) + rp_fy(G, (int)i + di, (int)j + dj);
    }
    size_t per = x == RP_AL_SLOTS ? 4 : 1, k = v / per;
    size_t i = k % (size_t)g->nx, j = k / (size_t)g->nx;
    return per * rp_idx(G, (int)i + di, (int)j + dj) + v % per;
}

void rp_al_warm_from(rp_al *to, const rp_al *from, int di, int dj)
{
    const rp_grid *g = &from->d->g, *G = &to->d->g;
    for (size_t i = 0; i < n_arrays(to); i++) {
        entry et = entry_at(to, i), ef = entry_at(from, i);
        if (!(et.flags & RP_AL_CARRIED))
            continue;
        const rp_al_array *t = i < N_CORE ? &core_arrays[i] : &to->ops->arrays[i - N_CORE];
        double *a = get_ptr(&et);
        const double *b = get_ptr(&ef);
        memset(a, 0, et.bytes);
        for (size_t v = 0; v < ef.len; v++)
            a[moved(g, G, t->extent, v, di, dj)] = b[v];
    }
    to->dt_prev = from->dt_prev;
    rp_mac_mask(to->d, to->q); /* eq. 15 on the new grid */
}

void rp_al_reset(rp_al *al)
{
    for (size_t i = 0; i < n_arrays(al); i++) {
        entry e = entry_at(al, i);
        if (e.flags & RP_AL_CARRIED)
            memset(get_ptr(&e), 0, e.bytes);
    }
    al->dt_prev = 0.0;
}
