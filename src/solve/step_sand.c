/* step_sand.c - the augmented Lagrangian for granular material (sand.h)
 * behind the step interface (step.h), registered as method "alg" for
 * gamma > 0.  The formulation (reduced, full, obstacle, qvi) is decided
 * when the solver is made, from the support of the whole DEM, and
 * described here.
 *
 * The active window (solver.window: auto).  A step solves only on the
 * rectangle where the sand can be: the bounding box of the cells with
 * sand (h - h0 above the flat threshold) or input in the step, widened by
 * a margin, joined to the window of the step before (it never shrinks),
 * clipped to the DEM.  The window is a domain of its own
 * (rp_domain_window, grid.h): the DEM's cells, their h0 and types, the
 * DEM's own edges where it reaches them, and a closed WALL border on
 * each side inside the DEM.  Its solver models the DEM, not the window:
 * the formulation and the slope scale S_c come from the DEM's support and
 * |Omega| is the DEM's (rp_sand_params.support, omega_cells), so that
 * every penalty and tolerance is the one of the whole-DEM solve (the
 * constraints' depth scale d_s is the sand's own region's, inside the
 * window on both).
 *
 * Margin: on flat ground a pile that takes the volume V of a step grows
 * by less than the radius of a cone of V at gamma, R = (3 V / (pi
 * gamma))^(1/3) (the cube root is subadditive: a cone of V0 + V is no
 * wider than one of V0 plus one of V); the margin is that in cells, plus
 * 2, and at least 4 (rp_sand_reach_cells, sand.h: the same reach sets the
 * region of the solver's depth scale d_s, which the window therefore
 * holds whole: its checks do not depend on the window, sand.c section
 * 5).  On a support steeper than
 * gamma the sand may run further (down bare steep faces), so the margin is
 * a guess that the step checks: a step whose sand (h - h0 above the
 * threshold) or flux (moving more than the threshold's depth across a
 * face in the step) reaches the WINDOW_GUARD cells beside an inner edge
 * is thrown away, the window widened by the margin on every inner side,
 * the margin doubled, and the step solved again from h_prev on the
 * bigger window with the warm start of the step's beginning carried over
 * (rp_sand_warm_from).  A step whose pile touches an inner edge is never
 * accepted; the window can always grow to the whole DEM, which has none.
 *
 * Outside the window h stays h_prev (below the threshold, or bare) and
 * the flux is 0.  The warm start of a checkpoint is the window (its
 * rectangle and whether it is provisional) and the window solver's state,
 * padded to the size of the whole-DEM state, so that state_size is fixed
 * for the run (run_tile.c asks once) and a resumed run takes the same
 * windows as one that was not stopped.
 *
 * solver.window: off solves every step on the whole DEM (a window that is
 * the DEM, no inner edge): the comparison of tests/unit/test_step.c. */
#include "repose/solve/sand.h"
#include "repose/solve/step.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum {
    WINDOW_MIN_MARGIN = 4, /* cells: the provisional window's (rp_sand_reach_cells' least) */
    WINDOW_GUARD = 2,      /* cells beside an inner edge that must stay bare and still */
    HEADER = 5             /* i0, j0, nx, ny, provisional: the checkpoint's window */
};

typedef struct {
    int i0, j0, nx, ny;
} rect;

typedef struct {
    rp_sand *solver;   /* on sub */
    const rp_domain *d;
    rp_domain *sub;    /* the window's domain (its solver keeps the pointer) */
    rect win;          /* in d's cells; nx = 0 before the first solver */
    int provisional;   /* win was made at creation, before any sand was seen */
    int windowed;      /* solver.window: auto */
    rp_sand_params sp; /* the template of every window's solver */
    rp_sand_survey survey; /* of d's support */
    int asked;         /* the formulation was asked for (not auto) */
    double gamma;
    double *fx, *fy;   /* the last step's face flux on d */
    size_t nfx, nfy;
    double *hp, *wr, *hw; /* h_prev, w and h on the window */
    double *saved;     /* the window solver's warm start at the step's start */
    size_t n_state;    /* the whole-DEM bound: HEADER + rp_sand_state_size_on(d) */
    long grown;        /* times a step was solved again on a wider window */
} step_sand;

static void drop_window(step_sand *s)
{
    rp_sand_free(s->solver);
    s->solver = NULL;
    if (s->sub)
        rp_domain_free(s->sub);
    free(s->sub);
    s->sub = NULL;
    free(s->hp);
    free(s->wr);
    free(s->hw);
    free(s->saved);
    s->hp = s->wr = s->hw = s->saved = NULL;
    s->win.nx = s->win.ny = 0;
}

static void sand_free(void *self)
{
    step_sand *s = self;
    if (!s)
        return;
    drop_window(s);
    free(s->fx);
    free(s->fy);
    free(s);
}

static int contains(rect a, rect b)
{
    return b.i0 >= a.i0 && b.j0 >= a.j0 && b.i0 + b.nx <= a.i0 + a.nx &&
           b.j0 + b.ny <= a.j0 + a.ny;
}

/* A solver on the window r (replacing the one there was); when `from` is
 * not NULL its warm start moves over (it lay on a window inside r). */
static rp_status make_window(step_sand *s, rect r, rp_error *err)
{
    rp_domain *sub = calloc(1, sizeof *sub);
    rp_sand *solver = NULL;
    if (!sub)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for a sand window");
    rp_status st = rp_domain_window(sub, s->d, r.i0, r.j0, r.nx, r.ny, err);
    if (st) {
        free(sub);
        return st;
    }
    if ((st = rp_sand_create(&solver, sub, &s->sp, err))) {
        rp_domain_free(sub);
        free(sub);
        return st;
    }
    size_t n = rp_ncells(&sub->g), ns = rp_sand_state_size(solver);
    double *hp = malloc(n * sizeof *hp), *wr = malloc(n * sizeof *wr),
           *hw = malloc(n * sizeof *hw), *saved = malloc(ns * sizeof *saved);
    if (!hp || !wr || !hw || !saved) {
        free(hp);
        free(wr);
        free(hw);
        free(saved);
        rp_sand_free(solver);
        rp_domain_free(sub);
        free(sub);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for a %d x %d sand window", r.nx,
                       r.ny);
    }
    /* the old window's warm start moves over when it lies inside r (it
     * does, but for the provisional window of creation, which carries
     * none worth keeping) */
    if (s->solver && contains(r, s->win))
        rp_sand_warm_from(solver, s->solver, s->win.i0 - r.i0, s->win.j0 - r.j0);
    drop_window(s);
    s->sub = sub;
    s->solver = solver;
    s->hp = hp;
    s->wr = wr;
    s->hw = hw;
    s->saved = saved;
    s->win = r;
    s->provisional = 0;
    return RP_OK;
}

static rect whole(const rp_domain *d) { return (rect){0, 0, d->g.nx, d->g.ny}; }

static int same_rect(rect a, rect b)
{
    return a.i0 == b.i0 && a.j0 == b.j0 && a.nx == b.nx && a.ny == b.ny;
}

static int is_whole(const step_sand *s) { return same_rect(s->win, whole(s->d)); }

/* r widened by m cells on every side, clipped to d; joined to u when u
 * has cells. */
static rect widen(const rp_domain *d, rect r, int m, rect u)
{
    int i0 = r.i0 - m, j0 = r.j0 - m, i1 = r.i0 + r.nx + m, j1 = r.j0 + r.ny + m;
    if (u.nx > 0) {
        i0 = i0 < u.i0 ? i0 : u.i0;
        j0 = j0 < u.j0 ? j0 : u.j0;
        i1 = i1 > u.i0 + u.nx ? i1 : u.i0 + u.nx;
        j1 = j1 > u.j0 + u.ny ? j1 : u.j0 + u.ny;
    }
    i0 = i0 < 0 ? 0 : i0;
    j0 = j0 < 0 ? 0 : j0;
    i1 = i1 > d->g.nx ? d->g.nx : i1;
    j1 = j1 > d->g.ny ? d->g.ny : j1;
    return (rect){i0, j0, i1 - i0, j1 - j0};
}

/* The margin of the step (top of the file), in cells. */
static int step_margin(const step_sand *s, const double *w, double dt)
{
    const rp_grid *g = &s->d->g;
    double v = 0.0;
    for (size_t k = 0; k < rp_ncells(g); k++)
        if (s->d->type[k] != RP_CELL_WALL)
            v += w[k];
    v *= dt * g->dx * g->dy;
    return rp_sand_reach_cells(v, s->gamma, g->dx, g->dy);
}

/* The window of a step from h_prev and w: the box of the sand and the
 * input, widened by the margin and a cell for the border, joined to the
 * window before (unless it was provisional). */
static rect step_window(const step_sand *s, const double *h_prev, const double *w, int margin)
{
    const rp_domain *d = s->d;
    const rp_grid *g = &d->g;
    const double thr = s->sp.flat_threshold_m;
    int i0 = g->nx, j0 = g->ny, i1 = -1, j1 = -1;
    for (int j = 0; j < g->ny; j++)
        for (int i = 0; i < g->nx; i++) {
            size_t k = rp_idx(g, i, j);
            if (d->type[k] == RP_CELL_WALL || !(h_prev[k] - d->h0[k] > thr || w[k] > 0.0))
                continue;
            i0 = i < i0 ? i : i0;
            i1 = i > i1 ? i : i1;
            j0 = j < j0 ? j : j0;
            j1 = j > j1 ? j : j1;
        }
    rect before = s->provisional ? (rect){0, 0, 0, 0} : s->win;
    if (i1 < 0) /* nothing to move: the window before, or the provisional one */
        return s->win;
    return widen(d, (rect){i0, j0, i1 - i0 + 1, j1 - j0 + 1}, margin + 1, before);
}

/* The step on the window reached an inner edge: sand, or flux moving more
 * than the threshold's depth, in the WINDOW_GUARD cells beside it. */
static int touches_edge(const step_sand *s, double dt, const double *qx, const double *qy)
{
    const rp_domain *d = s->d, *w = s->sub;
    const rect r = s->win;
    const double thr = s->sp.flat_threshold_m;
    const int ww = r.i0 > 0, we = r.i0 + r.nx < d->g.nx, ws = r.j0 > 0,
              wn = r.j0 + r.ny < d->g.ny;
    const int G = WINDOW_GUARD;
    for (int j = 0; j < r.ny; j++)
        for (int i = 0; i < r.nx; i++) {
            int near = (ww && i <= G) || (we && i >= r.nx - 1 - G) || (ws && j <= G) ||
                       (wn && j >= r.ny - 1 - G);
            size_t k = rp_idx(&w->g, i, j);
            if (!near || w->type[k] == RP_CELL_WALL)
                continue;
            if (s->hw[k] - w->h0[k] > thr)
                return 1;
            double q[4] = {qx[rp_fx(&w->g, i, j)], qx[rp_fx(&w->g, i + 1, j)],
                           qy[rp_fy(&w->g, i, j)], qy[rp_fy(&w->g, i, j + 1)]};
            for (int u = 0; u < 4; u++)
                if (fabs(q[u]) * dt / (u < 2 ? w->g.dx : w->g.dy) > thr)
                    return 1;
        }
    return 0;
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
    s->windowed = p->window != RP_WINDOW_OFF;
    s->nfx = rp_nfx(&d->g);
    s->nfy = rp_nfy(&d->g);
    s->fx = calloc(s->nfx, sizeof *s->fx);
    s->fy = calloc(s->nfy, sizeof *s->fy);
    s->n_state = HEADER + rp_sand_state_size_on(&d->g);
    if (!s->fx || !s->fy) {
        sand_free(s);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the sand step");
    }
    rp_status st = RP_OK;
    if (p->gamma > 0.0 && (st = rp_sand_survey_support(d, p->gamma, &s->survey, err))) {
        sand_free(s);
        return st;
    }
    s->sp = (rp_sand_params){.gamma = p->gamma, .r1 = p->r1, .r2 = p->r2, .r3 = p->r3,
                             .theta = p->theta, .omega = p->omega, .tolerance = p->tolerance,
                             .max_iterations = p->max_iterations,
                             .formulation = (rp_sand_formulation)p->formulation,
                             .flat_threshold_m = p->flat_threshold_m, .cancel = p->cancel,
                             .support = &s->survey, .omega_cells = d->n_active + d->n_outlet};
    /* the solver now: its checks of the parameters, its formulation; a
     * provisional window (the first cell that is not a WALL, and the margin) until the first
     * step shows where the sand is */
    rect r = whole(d);
    size_t k0 = 0;
    while (s->windowed && d->type[k0] == RP_CELL_WALL) /* some cell is not (grid.h) */
        k0++;
    if (s->windowed) {
        rect first = {(int)(k0 % (size_t)d->g.nx), (int)(k0 / (size_t)d->g.nx), 1, 1};
        r = widen(d, first, WINDOW_MIN_MARGIN + 1, (rect){0, 0, 0, 0});
    }
    if ((st = make_window(s, r, err))) {
        sand_free(s);
        return st;
    }
    s->provisional = s->windowed;
    *self = s;
    return RP_OK;
}

/* The window's part of a field of d, and back (WALL border cells keep
 * the field's value: the solver ignores them, sand.h). */
static void crop(const step_sand *s, const double *full, double *part)
{
    const rp_grid *G = &s->d->g, *g = &s->sub->g;
    for (int j = 0; j < g->ny; j++)
        memcpy(part + rp_idx(g, 0, j), full + rp_idx(G, s->win.i0, s->win.j0 + j),
               (size_t)g->nx * sizeof *part);
}

static void uncrop(const step_sand *s, double *h)
{
    const rp_grid *G = &s->d->g, *g = &s->sub->g;
    for (int j = 0; j < g->ny; j++) {
        int jj = s->win.j0 + j;
        for (int i = 0; i < g->nx; i++) {
            int ii = s->win.i0 + i;
            size_t k = rp_idx(g, i, j);
            if (s->sub->type[k] != RP_CELL_WALL)
                h[rp_idx(G, ii, jj)] = s->hw[k];
        }
    }
}

/* The window's flux into the whole-DEM arrays (0 outside). */
static void flux_out(step_sand *s, const double *qx, const double *qy)
{
    const rp_grid *G = &s->d->g, *g = &s->sub->g;
    memset(s->fx, 0, s->nfx * sizeof *s->fx);
    memset(s->fy, 0, s->nfy * sizeof *s->fy);
    for (int j = 0; j < g->ny; j++)
        memcpy(s->fx + rp_fx(G, s->win.i0, s->win.j0 + j), qx + rp_fx(g, 0, j),
               (size_t)(g->nx + 1) * sizeof *qx);
    for (int j = 0; j <= g->ny; j++)
        memcpy(s->fy + rp_fy(G, s->win.i0, s->win.j0 + j), qy + rp_fy(g, 0, j),
               (size_t)g->nx * sizeof *qy);
}

static rp_status sand_step(void *self, double dt_s, const double *h_prev, const double *w,
                           double *h, rp_step_report *rep, rp_error *err)
{
    step_sand *s = self;
    memset(rep, 0, sizeof *rep);
    int margin = step_margin(s, w, dt_s);
    rp_status st;
    if (s->windowed) {
        rect r = step_window(s, h_prev, w, margin);
        if (!same_rect(r, s->win) && (st = make_window(s, r, err)))
            return st;
    }
    if (h != h_prev)
        memcpy(h, h_prev, rp_ncells(&s->d->g) * sizeof *h);
    for (;;) {
        rp_sand_state_get(s->solver, s->saved);
        const rp_grid *g = &s->sub->g;
        double *qx = malloc(rp_nfx(g) * sizeof *qx), *qy = malloc(rp_nfy(g) * sizeof *qy);
        if (!qx || !qy) {
            free(qx);
            free(qy);
            return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the sand step");
        }
        crop(s, h_prev, s->hp);
        crop(s, w, s->wr);
        st = rp_sand_step(s->solver, dt_s, s->hp, s->wr, s->hw, qx, qy, rep, err);
        int again = st == RP_OK && !is_whole(s) && touches_edge(s, dt_s, qx, qy);
        if (st == RP_OK && !again) {
            uncrop(s, h);
            flux_out(s, qx, qy);
        }
        free(qx);
        free(qy);
        if (st != RP_OK || !again)
            return st;
        /* the pile reached an inner edge: wider, from the step's start */
        if ((st = rp_sand_state_set(s->solver, s->saved, err)) ||
            (st = make_window(s, widen(s->d, s->win, margin, s->win), err)))
            return st;
        margin = margin > 500000 ? 1000000 : 2 * margin;
        s->grown++;
        memset(rep, 0, sizeof *rep);
    }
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

static size_t sand_state_size(const void *self) { return ((const step_sand *)self)->n_state; }

static void sand_state_get(const void *self, double *state)
{
    const step_sand *s = self;
    memset(state, 0, s->n_state * sizeof *state);
    state[0] = s->win.i0;
    state[1] = s->win.j0;
    state[2] = s->win.nx;
    state[3] = s->win.ny;
    state[4] = s->provisional;
    rp_sand_state_get(s->solver, state + HEADER);
}

static rp_status sand_state_set(void *self, const double *state, rp_error *err)
{
    step_sand *s = self;
    const rp_grid *G = &s->d->g;
    double v[HEADER];
    for (int u = 0; u < HEADER; u++) {
        v[u] = state[u];
        if (!(v[u] >= 0.0 && v[u] <= 1e9 && v[u] == floor(v[u])))
            return rp_fail(err, RP_ERR_INPUT, "sand state: window value %d (%g) is not a count",
                           u, v[u]);
    }
    rect r = {(int)v[0], (int)v[1], (int)v[2], (int)v[3]};
    if (r.nx < 1 || r.ny < 1 || r.i0 + r.nx > G->nx || r.j0 + r.ny > G->ny || v[4] > 1.0 ||
        (!s->windowed && !same_rect(r, whole(s->d))))
        return rp_fail(err, RP_ERR_INPUT,
                       "sand state: window %d x %d at (%d, %d) does not fit this %d x %d DEM%s",
                       r.nx, r.ny, r.i0, r.j0, G->nx, G->ny,
                       s->windowed ? "" : " (solver.window: off)");
    rp_status st;
    if (!same_rect(r, s->win)) {
        drop_window(s); /* no warm start to carry: the state sets it */
        if ((st = make_window(s, r, err)))
            return st;
    }
    s->provisional = v[4] > 0.0;
    return rp_sand_state_set(s->solver, state + HEADER, err);
}

static void sand_describe(const void *self, rp_step_description *dd)
{
    const step_sand *s = self;
    memset(dd, 0, sizeof *dd);
    dd->method = "alg";
    size_t n_steep = s->survey.n_steep;
    dd->max_support_slope = s->survey.max_slope;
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
             "of %zu active cells (steepest %.3g); %s",
             s->gamma, dd->formulation_name, why, what, n_steep, s->d->n_active,
             dd->max_support_slope,
             s->windowed ? "solved on the active window (solver.window: auto)"
                         : "solved on the whole DEM (solver.window: off)");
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
     * formulation; obstacle the same; bench/memory.sh): 706 bytes a cell,
     * measured with the window off (a window is never bigger) */
    .bytes_per_cell = 710.0,
};
