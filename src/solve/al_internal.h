/* al_internal.h - the augmented-Lagrangian skeleton that alg.c (water,
 * gamma = 0) and sand.c (gamma > 0) share: what is the same in both
 * whatever their Lagrangian.  Not installed.
 *
 * A solver's struct starts with an rp_al (so that a pointer to one is a
 * pointer to the other) and hands the driver a table of callbacks, its
 * Lagrangian:
 *
 *   warm start (carried q, multipliers; h = max(h0, f - dt D q))
 *   outer iteration n = 1, 2, ... max_iterations:
 *     qbar = q; begin()                          (the anchors of the iteration)
 *     up to inner_cycles cycles:
 *       q = argmin L   (assemble_q, then the inner solver of inner.h)
 *       h = argmin L over h >= h0   (assemble_h; only when h is a variable)
 *       local()        (the one-point problem: zeta, or (p, zeta))
 *       until neither q nor h moved by more than INNER_TOL q_c / d_c
 *     multipliers()
 *     NaN/Inf in any carried array or h: h = h_prev, q = 0, warm start
 *       dropped, RP_ERR_NUMERIC
 *     test(): the solver's criterion and residuals into the report;
 *       stop when it says all pass
 *     ops->accel_weights: Anderson acceleration of the carried state
 *       (al.c), safeguarded, restarted on al->accel_restart
 *   report: iterations, converged, outflow, h and q.
 * A non-zero *p.cancel, checked at every outer iteration, abandons the
 * step with RP_ERR_INTERRUPTED and puts the warm start back as it was
 * when the step began, so that a checkpoint written then resumes exactly.
 *
 * Arrays: the driver allocates the core arrays below and every array of
 * the solver's own table (rp_al_array), frees both from the same tables,
 * and reads the CARRIED ones (in table order, core first) as the warm
 * start that checkpoints save.  Adding an array to a solver is one line
 * in its table.
 */
#ifndef REPOSE_SOLVE_AL_INTERNAL_H
#define REPOSE_SOLVE_AL_INTERNAL_H

#include <signal.h>
#include <stddef.h>
#include <stdint.h>

#include "repose/core/csr.h"
#include "repose/core/grid.h"
#include "repose/core/inner.h"
#include "repose/core/status.h"
#include "repose/solve/step.h"

/* How long an array is: one double per cell, per face (x-faces first),
 * or per slot (four per cell: W, E, S, N); one byte (uint8_t) per cell or
 * per face; or one size_t per slot (SLOT_INDICES). */
enum { RP_AL_CELLS = 0, RP_AL_FACES = 1, RP_AL_SLOTS = 2, RP_AL_CELL_BYTES = 3,
       RP_AL_FACE_BYTES = 4, RP_AL_SLOT_INDICES = 5 };
/* CARRIED: part of the warm start (saved in checkpoints, zeroed when a
 * step meets NaN/Inf); NONNEG: a carried slack or inequality multiplier,
 * refused when negative in a restored state. */
enum { RP_AL_CARRIED = 1, RP_AL_NONNEG = 2 };

/* One array of a solver: the offset of its `double *` (`uint8_t *` for
 * the BYTES extents, `size_t *` for SLOT_INDICES) member in the solver's struct, its extent and flags.  Only
 * arrays of doubles may be CARRIED. */
typedef struct {
    size_t offset;
    uint8_t extent;
    uint8_t flags;
} rp_al_array;

#define RP_AL_ARRAY(type, member, extent, flags) {offsetof(type, member), (extent), (flags)}

/* The parameters every augmented Lagrangian takes (the solver checks its
 * own penalties: rp_al_check_positive). */
typedef struct {
    double r1;             /* dimensionless penalty of mass conservation (11) */
    double theta;          /* multiplier step factor, (0, 2] */
    double omega;          /* over-relaxation of the inner solves, (0, 2) */
    double tolerance;      /* threshold of the stopping criterion, > 0 */
    int max_iterations;    /* outer iterations per step, >= 1 */
    double flat_threshold_m; /* h - h0 above this is material; a face whose
                                height step is below it is flat; >= 0 */
    volatile sig_atomic_t *cancel; /* checked every outer iteration; may be NULL */
} rp_al_params;

typedef struct rp_al rp_al;

typedef struct {
    const char *name;          /* "alg", "sand": the prefix of messages */
    const rp_al_array *arrays; /* the solver's own arrays */
    size_t n_arrays;
    /* The solver's scaling of its penalties for the step just prepared
     * (dt, f, w, depth_c, flux_c are set). */
    void (*scale)(rp_al *al);
    /* Start of an outer iteration, after qbar = q. */
    void (*begin)(rp_al *al);
    rp_status (*assemble_q)(rp_al *al, rp_error *err);
    /* When not NULL, the whole q step (19) instead of assemble_q and the
     * inner solver: it adds the work it did (solves) to *work. */
    rp_status (*solve_q)(rp_al *al, long *work, rp_error *err);
    rp_status (*assemble_h)(rp_al *al, rp_error *err); /* used when al->h_variable */
    void (*local)(rp_al *al);
    void (*multipliers)(rp_al *al);
    /* After the multiplier step of iteration n: measure, write the
     * criterion, the residuals and the failed checks (RP_CHECK_*) into rep,
     * return 1 when every check passes, 0 to go on, -1 when more iterations
     * cannot make them pass (the step ends, not converged, before
     * max_iterations). */
    int (*test)(rp_al *al, int n, rp_step_report *rep);
    /* When not NULL, frees what the solver holds beside its table. */
    void (*release)(rp_al *al);
    /* When not NULL, the outer fixed point may be Anderson-accelerated
     * (al.c, "Anderson acceleration"): fill w (rp_al_state_size values,
     * in the layout of rp_al_state_get) with each value's weight in the
     * fixed-point residual's norm, 0 for a value the extrapolation leaves
     * to the iteration; return the memory (0: no acceleration in this
     * step).  Called when a step starts and after every al->accel_restart. */
    int (*accel_weights)(rp_al *al, double *w);
} rp_al_ops;

struct rp_al {
    const rp_domain *d;
    const rp_al_ops *ops;
    rp_al_params p;
    int h_variable;        /* h has its own step (20); else h = f - dt D q */
    int inner_cycles;      /* (q, h, local) cycles per outer iteration */
    size_t nc, nfx, nf;
    double area;           /* A = dx dy, the weight of every cell and face */
    double omega_area;     /* |Omega|: area of the ACTIVE and OUTLET cells, m^2 */
    size_t n_omega;        /* their number: |Omega| = n_omega A (a solver on a window
                              of a DEM may set the DEM's, rp_al_set_omega) */

    /* The step being solved (rp_al_prepare). */
    double dt, dt_prev;    /* s; dt_prev 0 before the first step (carried) */
    double r1;             /* r1 = rho1 / dt */
    double depth_c;        /* d_c = max(Qin dt / |Omega|, 1e-6 m) */
    double flux_c;         /* q_c = d_c sqrt(|Omega|) / dt */

    /* Core arrays (rp_al_core_arrays in al.c). */
    double *q;             /* faces, m^2/s; carried */
    double *lam;           /* cells, multiplier of (11), m/s; carried */
    double *f;             /* cells: h_prev + w dt on ACTIVE, h0 on OUTLET (eq. 8) */
    double *w;             /* cells: the input rate, 0 on WALL cells */
    double *h;             /* cells: h on ACTIVE, h0 elsewhere */
    double *qbar;          /* faces: q^{n-1} */
    double *g;             /* faces: G h, as the solver last derived it */
    double *div;           /* cells: D q */
    double *tq, *th;       /* copies for the inner loop's test */
    double *bq, *bh, *qlo, *qhi, *hlo;

    rp_csr Aq, Ah;         /* patterns from mac.h; Ah only when h_variable */
    rp_lines qlines;
    size_t *ql_start, *ql_idx;
    uint8_t *ql_member;
    rp_inner *inner;
    double *backup;        /* the warm start at the step's start (cancel) */
    /* Anderson acceleration (al.c): the solver sets accel_restart when its
     * map changes (a penalty, a classification); the history is then
     * dropped.  accel_* count the step's extrapolations and rejections. */
    int accel_restart;
    struct rp_al_aa *aa;
    long accel_steps, accel_rejected;
};

/* The common parameters: RP_ERR_INPUT naming the parameter when one is
 * out of range (the job layer checks the job's keys; this is for any
 * other caller of the library). */
rp_status rp_al_check(const char *who, const rp_al_params *p, rp_error *err);
/* RP_ERR_INPUT "who: invalid argument: name = v (must be > 0 ...)" unless
 * v is finite and > 0. */
rp_status rp_al_check_positive(const char *who, const char *name, double v, const char *why,
                               rp_error *err);

/* Allocate a solver of `size` bytes (its struct starts with rp_al) on d:
 * the core arrays and the solver's own, the q pattern (and the h pattern
 * when h_variable), the q bounds and lines, the inner solver.  Returns
 * NULL with err set on failure. */
void *rp_al_new(size_t size, const rp_domain *d, const rp_al_ops *ops, const rp_al_params *p,
                int h_variable, rp_error *err);
void rp_al_free(rp_al *al);

/* The step data: f, w (checked, mac.h), dt, r1, d_c, q_c; lam rescaled
 * by dt_prev / dt when the step length changed; then ops->scale. */
rp_status rp_al_prepare(rp_al *al, double dt, const double *h_prev, const double *w,
                        rp_error *err);

/* The q step by assemble_q and the inner solver of inner.h (SOR), the
 * default when ops->solve_q is NULL; adds the sweeps to *work. */
rp_status rp_al_solve_q_inner(rp_al *al, long *work, rp_error *err);

/* One step (the loop at the top of this file). */
rp_status rp_al_step(rp_al *al, double dt, const double *h_prev, const double *w, double *h,
                     double *qx, double *qy, rp_step_report *rep, rp_error *err);

/* The warm start as a flat array: the carried arrays (core first, then
 * the solver's table, in order) and dt_prev. */
size_t rp_al_state_size(const rp_al *al);
void rp_al_state_get(const rp_al *al, double *state);
rp_status rp_al_state_set(rp_al *al, const double *state, rp_error *err);

/* |Omega| = n_omega A instead of d's own (a window of a larger DEM whose
 * scales it keeps: sand.h, rp_sand_params.omega_cells). */
void rp_al_set_omega(rp_al *al, size_t n_omega);

/* The carried arrays of `to` from those of `from` (the same solver kind
 * on a sub-rectangle of to's grid, its cell (0, 0) at to's (di, dj)):
 * each value moves with its cell, slot or face; zeros where to's grid is
 * new; dt_prev copied. */
void rp_al_warm_from(rp_al *to, const rp_al *from, int di, int dj);

/* Zero the warm start (after NaN/Inf: nothing of it can be trusted). */
void rp_al_reset(rp_al *al);

/* The public entry points of a solver T (alg.h, sand.h) that are the
 * skeleton's: one step, free, and the warm start.  T's struct starts
 * with `rp_al al`. */
#define RP_AL_ENTRY_POINTS(T, prefix)                                                           \
    rp_status prefix##_step(T *x, double dt_s, const double *h_prev, const double *w_m_per_s,  \
                            double *h, double *qx, double *qy, rp_step_report *rep,            \
                            rp_error *err)                                                     \
    {                                                                                          \
        return rp_al_step(&x->al, dt_s, h_prev, w_m_per_s, h, qx, qy, rep, err);               \
    }                                                                                          \
    void prefix##_free(T *x)                                                                   \
    {                                                                                          \
        if (x)                                                                                 \
            rp_al_free(&x->al);                                                                \
    }                                                                                          \
    size_t prefix##_state_size(const T *x) { return rp_al_state_size(&x->al); }                \
    void prefix##_state_get(const T *x, double *state) { rp_al_state_get(&x->al, state); }     \
    rp_status prefix##_state_set(T *x, const double *state, rp_error *err)                     \
    {                                                                                          \
        return rp_al_state_set(&x->al, state, err);                                            \
    }

#endif
