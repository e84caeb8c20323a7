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

struct rp_al_aa;
static void aa_free(struct rp_al_aa *a);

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
    aa_free(al->aa);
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


/* ---- Anderson acceleration ------------------------------------------------------ */

/* Type-II Anderson acceleration of the outer fixed point x -> T(x), x
 * the carried values the solver weights (ops->accel_weights), measured
 * in those weights (Walker and Ni, SIAM J. Numer. Anal. 49 (2011); for
 * ADMM and Douglas-Rachford with a safeguard: Fu, Zhang and Boyd 2019,
 * Zhang, O'Donoghue and Boyd 2020).  After iteration n, with y = T(x_n)
 * (the iterate the solver's test has just judged) and f = y - x_n:
 *   x_{n+1} = y - sum_i g_i dY_i,
 *   g = argmin |f - sum_i g_i dF_i|^2 + reg,
 * dY, dF the differences of the last m accepted y and f.  Safeguard: an
 * extrapolated point is kept only when the iteration from it leaves a
 * smaller residual |f| than the one it was made from; else the state goes
 * back to the plain iterate T(x_{n-1}) and the history is dropped (one
 * iteration lost).  The history is dropped as well when the solver
 * changes its map (accel_restart: residual balancing, reweighting, a new
 * classification).  NONNEG values are clipped at 0.  Every step the
 * solver's test passes on is a plain iterate T(x), so the checks are
 * those of the unaccelerated iteration. */
struct rp_al_aa {
    int m;              /* memory */
    size_t ns;          /* weighted values */
    size_t *idx;        /* their place in the state */
    double *w;          /* state's weights; then, compact, the weights */
    uint8_t *nonneg;    /* compact: clip at 0 */
    double **at;        /* compact: where value i lives */
    double *x, *y, *f, *yprev, *fprev;
    double *dY, *dF;    /* m x ns, ring */
    double *gram;       /* m x m by ring slot, then the k x k system */
    int count, head;    /* pairs held, next slot */
    int have_prev, pending;
    double rprev;       /* |f| at the base of a pending extrapolation */
};

static void aa_free(struct rp_al_aa *a)
{
    if (!a)
        return;
    free(a->idx);
    free(a->w);
    free(a->nonneg);
    free(a->at);
    free(a->x);
    free(a->y);
    free(a->f);
    free(a->yprev);
    free(a->fprev);
    free(a->dY);
    free(a->dF);
    free(a->gram);
    free(a);
}

/* The weights for the step or after a restart; (re)allocates when the
 * weighted set grows.  Returns 0 when acceleration is off (or no memory:
 * then the iteration runs unaccelerated, as without it). */
static int aa_setup(rp_al *al)
{
    struct rp_al_aa *a = al->aa;
    size_t S = rp_al_state_size(al);
    if (!a) {
        if (!(a = al->aa = calloc(1, sizeof *a)))
            return 0;
        a->w = malloc(S * sizeof *a->w);
        a->idx = malloc(S * sizeof *a->idx);
        a->nonneg = malloc(S);
        if (!a->w || !a->idx || !a->nonneg) {
            aa_free(a);
            al->aa = NULL;
            return 0;
        }
    }
    for (size_t i = 0; i < S; i++)
        a->w[i] = 0.0;
    int m = al->ops->accel_weights(al, a->w);
    if (m > 32)
        m = 32;
    a->count = a->head = a->have_prev = a->pending = 0;
    if (m <= 0)
        return a->m = 0;
    /* which values are NONNEG, in state order */
    size_t o = 0;
    for (size_t i = 0; i < n_arrays(al); i++) {
        entry e = entry_at(al, i);
        if (!(e.flags & RP_AL_CARRIED))
            continue;
        for (size_t j = 0; j < e.len; j++)
            a->nonneg[o + j] = (e.flags & RP_AL_NONNEG) != 0;
        o += e.len;
    }
    a->nonneg[S - 1] = 0;
    /* where each value of the state lives (dt_prev: nowhere, weight 0) */
    if (!a->at && !(a->at = malloc(S * sizeof *a->at))) {
        aa_free(a);
        al->aa = NULL;
        return 0;
    }
    o = 0;
    for (size_t i = 0; i < n_arrays(al); i++) {
        entry e = entry_at(al, i);
        if (!(e.flags & RP_AL_CARRIED))
            continue;
        double *base = get_ptr(&e);
        for (size_t j = 0; j < e.len; j++)
            a->at[o + j] = base + j;
        o += e.len;
    }
    a->at[S - 1] = &al->dt_prev;
    a->w[S - 1] = 0.0;
    size_t ns = 0;
    for (size_t i = 0; i < S; i++)
        if (a->w[i] > 0.0 && isfinite(a->w[i]))
            a->idx[ns++] = i;
    if (ns > a->ns || m > a->m || !a->x) {
        size_t cap = ns > a->ns ? ns : a->ns;
        int mm = m > a->m ? m : a->m;
        free(a->x); free(a->y); free(a->f); free(a->yprev); free(a->fprev);
        free(a->dY); free(a->dF); free(a->gram);
        a->x = malloc((cap ? cap : 1) * sizeof *a->x);
        a->y = malloc((cap ? cap : 1) * sizeof *a->y);
        a->f = malloc((cap ? cap : 1) * sizeof *a->f);
        a->yprev = malloc((cap ? cap : 1) * sizeof *a->yprev);
        a->fprev = malloc((cap ? cap : 1) * sizeof *a->fprev);
        a->dY = malloc((size_t)mm * (cap ? cap : 1) * sizeof *a->dY);
        a->dF = malloc((size_t)mm * (cap ? cap : 1) * sizeof *a->dF);
        a->gram = malloc((size_t)2 * (size_t)mm * (size_t)mm * sizeof *a->gram);
        a->ns = cap;
        a->m = mm;
        if (!a->x || !a->y || !a->f || !a->yprev || !a->fprev || !a->dY || !a->dF || !a->gram) {
            aa_free(a);
            al->aa = NULL;
            return 0;
        }
    }
    a->m = m;
    a->ns = ns;
    /* compact weights into nonneg's order: w[i] for value idx[i] */
    for (size_t i = 0; i < ns; i++) {
        a->w[i] = a->w[a->idx[i]];
        a->nonneg[i] = a->nonneg[a->idx[i]];
        a->at[i] = a->at[a->idx[i]];
    }
    return ns > 0;
}

static void aa_gather(rp_al *al, double *x)
{
    struct rp_al_aa *a = al->aa;
    for (size_t i = 0; i < a->ns; i++)
        x[i] = a->w[i] * *a->at[i];
}

/* Write x back into the carried arrays (the others as they are). */
static void aa_scatter(rp_al *al, const double *x)
{
    struct rp_al_aa *a = al->aa;
    for (size_t i = 0; i < a->ns; i++) {
        double v = x[i] / a->w[i];
        *a->at[i] = a->nonneg[i] && v < 0.0 ? 0.0 : v;
    }
}

/* Solve the (k x k) symmetric positive system G g = b in place (Cholesky);
 * returns 0 when it is not positive definite. */
static int aa_cholesky_solve(double *G, int k, double *b)
{
    for (int j = 0; j < k; j++) {
        double d = G[j * k + j];
        for (int l = 0; l < j; l++)
            d -= G[j * k + l] * G[j * k + l];
        if (!(d > 0.0))
            return 0;
        d = sqrt(d);
        G[j * k + j] = d;
        for (int i = j + 1; i < k; i++) {
            double v = G[i * k + j];
            for (int l = 0; l < j; l++)
                v -= G[i * k + l] * G[j * k + l];
            G[i * k + j] = v / d;
        }
    }
    for (int i = 0; i < k; i++) {
        double v = b[i];
        for (int l = 0; l < i; l++)
            v -= G[i * k + l] * b[l];
        b[i] = v / G[i * k + i];
    }
    for (int i = k - 1; i >= 0; i--) {
        double v = b[i];
        for (int l = i + 1; l < k; l++)
            v -= G[l * k + i] * b[l];
        b[i] = v / G[i * k + i];
    }
    return 1;
}

/* After iteration n, its test not passed (the block comment above). */
static void aa_after(rp_al *al)
{
    struct rp_al_aa *a = al->aa;
    if (al->accel_restart) {
        al->accel_restart = 0;
        if (!aa_setup(al))
            return;
        aa_gather(al, a->x); /* the base of the next iteration, in the new weights */
        return;
    }
    if (!a || a->m <= 0)
        return;
    const size_t ns = a->ns;
    double r = 0.0;
    for (size_t i = 0; i < ns; i++) {
        a->y[i] = a->w[i] * *a->at[i];
        a->f[i] = a->y[i] - a->x[i];
        r += a->f[i] * a->f[i];
    }
    if (a->pending && !(r < a->rprev)) { /* the extrapolation did not pay: back to T(x_{n-1}) */
        aa_scatter(al, a->yprev);
        memcpy(a->x, a->yprev, ns * sizeof *a->x);
        a->count = a->head = a->have_prev = a->pending = 0;
        al->accel_rejected++;
        return;
    }
    const int m = a->m;
    double *Gs = a->gram, *G = a->gram + (size_t)m * (size_t)m;
    double bs[32]; /* dF_j . f by ring slot */
    int h = -1;
    if (a->have_prev) {
        h = a->head;
        double *dy = a->dY + (size_t)h * ns, *df = a->dF + (size_t)h * ns;
        for (size_t i = 0; i < ns; i++) {
            dy[i] = a->y[i] - a->yprev[i];
            df[i] = a->f[i] - a->fprev[i];
            a->yprev[i] = a->y[i];
            a->fprev[i] = a->f[i];
        }
        a->head = (h + 1) % m;
        if (a->count < m)
            a->count++;
    } else {
        memcpy(a->yprev, a->y, ns * sizeof *a->y);
        memcpy(a->fprev, a->f, ns * sizeof *a->f);
    }
    a->have_prev = 1;
    a->rprev = r;
    a->pending = 0;
    const int k = a->count;
    if (k == 0) {
        memcpy(a->x, a->y, ns * sizeof *a->x);
        return;
    }
    /* the new slot's row of the Gram matrix of the held dF, and dF_j . f,
     * in one pass per held slot */
    const double *dfh = a->dF + (size_t)h * ns;
    for (int j = 0; j < k; j++) {
        int sj = (h - j + m) % m;
        const double *dj = a->dF + (size_t)sj * ns;
        double g = 0.0, v = 0.0;
        for (size_t l = 0; l < ns; l++) {
            g += dfh[l] * dj[l];
            v += dj[l] * a->f[l];
        }
        Gs[h * m + sj] = Gs[sj * m + h] = g;
        bs[sj] = v;
    }
    /* normal equations of the least-squares problem, regularized; the
     * held slots in the order sl[0..k) (sl[0] = h) */
    int sl[32];
    double b[32], tr = 0.0;
    for (int i = 0; i < k; i++)
        sl[i] = (h - i + m) % m;
    for (int i = 0; i < k; i++) {
        for (int j = 0; j < k; j++)
            G[i * k + j] = Gs[sl[i] * m + sl[j]];
        b[i] = bs[sl[i]];
        tr += G[i * k + i];
    }
    for (int i = 0; i < k; i++)
        G[i * k + i] += 1e-10 * tr + 1e-300;
    if (!aa_cholesky_solve(G, k, b)) {
        memcpy(a->x, a->y, ns * sizeof *a->x);
        return;
    }
    /* x = y - sum_i b_i dY_i, written into the state (NONNEG clipped) and
     * kept as written */
    for (size_t l = 0; l < ns; l++) {
        double v = a->y[l];
        for (int i = 0; i < k; i++)
            v -= b[i] * a->dY[(size_t)sl[i] * ns + l];
        double u = v / a->w[l];
        if (a->nonneg[l] && u < 0.0)
            u = 0.0;
        *a->at[l] = u;
        a->x[l] = a->w[l] * u;
    }
    a->pending = 1;
    al->accel_steps++;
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
    al->accel_restart = 0;
    al->accel_steps = al->accel_rejected = 0;
    int accel = al->ops->accel_weights && aa_setup(al);
    if (accel)
        aa_gather(al, al->aa->x);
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
        if (accel)
            aa_after(al);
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
