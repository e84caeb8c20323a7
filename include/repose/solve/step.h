/* step.h - one interface for the step methods, and what a step reports.
 *
 * A step method takes the surface h_prev at the start of a time step and
 * the material input rate of the step, and returns the surface at its end
 * (and, when asked, the flux that carried the material there).  The run
 * recipe (cli/run_tile.c) drives every method through the function table
 * rp_step_method and never knows which one answers, as inner.h does for
 * the inner solvers.  Each method fills the table in its own file
 * (step_direct.c, step_alg.c, step_sand.c) and is registered by one line
 * in step.c; adding a method is one new file and one line there.
 *
 * Ownership: create() allocates the method's state, which free() releases
 * (free(NULL) is harmless); the domain must outlive it.  A failed create()
 * leaves *self NULL.  A failed step() leaves h unspecified and the
 * method's warm start dropped (the run stops).
 */
#ifndef REPOSE_SOLVE_STEP_H
#define REPOSE_SOLVE_STEP_H

#include <signal.h>
#include <stddef.h>

#include "repose/core/grid.h"
#include "repose/core/status.h"

/* The solvers' own threshold of a "flat" face, a "wet" or "sand" cell and
 * of their stopping tests (solver.flat_threshold_m), metres of depth: one
 * default for every method.  1 mm: a lake shallower than that is not
 * worth a multiplier (alg.c, sand.c). */
#define RP_FLAT_THRESHOLD_DEFAULT_M 1e-3

/* Which checks of a step failed (rp_step_report.failed_checks). */
enum {
    RP_CHECK_CRITERION = 1u << 0, /* the stopping criterion (section IV/V) */
    RP_CHECK_MASS = 1u << 1,      /* mass conservation, eq. (11) */
    RP_CHECK_UPHILL = 1u << 2,    /* water: flux uphill, eq. (12) */
    RP_CHECK_DOWNHILL = 1u << 3,  /* sand: the downhill constraint (12) */
    RP_CHECK_REPOSE = 1u << 4,    /* slope above gamma on material (water: lake steps) */
    RP_CHECK_SPLIT = 1u << 5,     /* sand: the split q = p, eq. (14) */
    RP_CHECK_SUPPORT = 1u << 6,   /* h >= h0, eq. (16) */
    RP_CHECK_BARE_FLUX = 1u << 7, /* sand: flux over bare ground flatter than gamma */
    RP_CHECK_FLUX_SOLVE = 1u << 8, /* direct: a lake-flux solve stopped short */
    RP_CHECK_REMAINING = 1u << 9, /* sand: the estimated distance to the limit */
    RP_CHECK_LEVEL_FLUX = 1u << 10, /* water alg: flux across a level face of dry land (13') */
    RP_CHECK_ACTIVE_SET = 1u << 11, /* sand qvi: the bare steep faces still change */
    RP_CHECK_FINITE = 1u << 12,   /* NaN or Inf */
    RP_CHECK_ITERATIONS = 1u << 13, /* stopped at max_iterations (with the others) */
    RP_CHECK_PARALLEL = 1u << 14, /* water alg: flux off the steepest descent, (13) */
    RP_CHECK_EXACT_STEP = 1u << 15 /* water alg: h differs from direct's exact step
                                       (step_alg.c) */
};
#define RP_CHECK_COUNT 16

/* The name of check bit k ("criterion", "mass", ...), NULL past the end. */
const char *rp_step_check_name(unsigned bit_index);

/* Names of the bits of mask, ", "-separated, into buf (always terminated). */
void rp_step_checks_text(unsigned mask, char *buf, size_t size);

typedef struct {
    int iterations;          /* outer (multiplier) iterations; 0 for direct */
    long inner_iterations;   /* inner relaxation sweeps, summed */
    double criterion;        /* the final value of the stopping criterion */
    double mass_residual_m;  /* max over cells of |h - f + dt div q| (metres) */
    double uphill_residual;  /* water: max over cells of max(0, q.grad h)/(|q||grad h|) */
    double downhill_residual; /* sand: the residual of (12), sand.h */
    double repose_residual;  /* sand: max (|grad h| - gamma)/gamma on sand cells */
    double split_residual;   /* sand: RMS |q - p| of (14) in units of q_c */
    int converged;           /* criterion met AND residuals within limits */
    unsigned failed_checks;  /* RP_CHECK_* bits of the checks that failed (0 when
                                converged, or when the method cannot say) */
    int nonfinite;           /* NaN or Inf met: the step is unusable */
    int nonfinite_iteration; /* where it was first met */
    double volume_out_m3;    /* volume that left through outlets in the step */
    double exact_step_diff_m; /* water alg: max |h - h of the exact step| (step_alg.c) */
} rp_step_report;

/* What a method is given when it is made: plain numbers, checked by the
 * job layer before they get here (a method still refuses what it cannot
 * use, with RP_ERR_INPUT naming the parameter). */
typedef struct {
    double gamma;            /* tan(repose angle): 0 water, > 0 sand */
    double r1, r2, r3, r4;   /* dimensionless penalties (alg.h, sand.h) */
    double theta, omega;     /* multiplier step, over-relaxation */
    double tolerance;        /* the stopping criterion's threshold */
    int max_iterations;      /* outer iterations per step */
    int formulation;         /* sand: rp_sand_formulation (sand.h) */
    double flat_threshold_m; /* RP_FLAT_THRESHOLD_DEFAULT_M unless the job says */
    volatile sig_atomic_t *cancel; /* non-zero: abandon the step in progress
                                      (RP_ERR_INTERRUPTED); may be NULL */
    int connectivity;        /* direct: 4 or 8 (0 = 4); others: 4 only */
    int routing;             /* direct: rp_direct_routing (0 = proportional) */
    int no_flux;             /* 1: flux() will never be asked (output.flux: false) */
    double *flux_x, *flux_y; /* direct: the arrays flux() will be given, which it may
                                use between a step and flux() (direct.h face_x);
                                NULL: none */
    double *w_scratch;       /* direct: the array step() will be given as w, which it
                                may then overwrite, in step() and in flux() (its water
                                waiting to move, direct.h excess); NULL: none */
    int window;              /* sand: RP_WINDOW_AUTO (0) or RP_WINDOW_OFF (step_sand.c) */
} rp_step_params;

/* rp_step_params.window: sand solves each step on the active window, the
 * rectangle where the sand can be (step_sand.c), or on the whole DEM. */
enum { RP_WINDOW_AUTO = 0, RP_WINDOW_OFF = 1 };

/* What a method says of itself, for the log and summary.json. */
typedef struct {
    const char *method;         /* "direct", "alg" (summary.json's method) */
    char formulation[1024];     /* what is modelled, one line */
    const char *formulation_name; /* sand: "reduced", "full", ...; NULL for water */
    long steep_cells;           /* sand: ACTIVE cells with support steeper than gamma */
    double max_support_slope;   /* sand: the steepest support slope */
    char note[512];             /* a note: line for the log, or "" */
    int in_place;               /* 1: step() may be given h_prev == h, and leaves h as
                                   it was when interrupted (the recipe keeps no copy) */
} rp_step_description;

typedef struct {
    const char *name;  /* the job's solver.method spelling: "direct", "alg" */
    int sand;          /* 1: for gamma > 0; 0: for water */
    rp_status (*create)(void **self, const rp_domain *d, const rp_step_params *p,
                        rp_error *err);
    /* One step of length dt_s from h_prev under the input rate w (m/s,
     * averaged over the step; WALL cells ignored) to h.  RP_OK also when
     * the step did not converge (rep says so); RP_ERR_NUMERIC with
     * rep->nonfinite for NaN/Inf; RP_ERR_INTERRUPTED when p->cancel was
     * set during the step (h undefined). */
    rp_status (*step)(void *self, double dt_s, const double *h_prev, const double *w_m_per_s,
                      double *h, rp_step_report *rep, rp_error *err);
    /* The face flux of the last step (m^2/s, grid.h layout) into qx, qy;
     * a method that derives it on demand (direct) does so here, so the
     * recipe asks only when an output needs it.  May add RP_CHECK_* bits
     * to *failed (may be NULL). */
    rp_status (*flux)(void *self, double *qx, double *qy, unsigned *failed, rp_error *err);
    /* Optional (NULL: flux() may follow any step): the recipe says before
     * each step whether it will ask flux() after it (0: it will not), so a
     * method that prepares the flux during its step (direct) can skip that. */
    void (*flux_next)(void *self, int wanted);
    /* The warm start carried between steps, for checkpoints. */
    size_t (*state_size)(const void *self);
    void (*state_get)(const void *self, double *state);
    rp_status (*state_set)(void *self, const double *state, rp_error *err);
    void (*describe)(const void *self, rp_step_description *d);
    /* The step's solver figures for the log line ("" for direct). */
    void (*report_text)(const rp_step_report *rep, char *buf, size_t size);
    void (*free)(void *self);
    /* Peak bytes per DEM cell of a whole run with this method (the run's
     * own arrays included), measured (see the method's file): the run
     * refuses a DEM that needs more than the memory available before it
     * allocates anything. */
    double bytes_per_cell;
} rp_step_method;

/* The registered method named `name` for material sand (1) or water (0),
 * or NULL. */
const rp_step_method *rp_step_method_find(const char *name, int sand);

/* The registered methods, NULL-terminated. */
extern const rp_step_method *const rp_step_methods[];

#endif
