/* step.h - what one time step of a method reports.
 *
 * Every method takes the surface h_prev at the start of the step and the
 * material input of the step, and returns the surface at its end.  The
 * report carries what the command layer logs and writes to the series,
 * and, when a step did not converge, which checks failed. */
#ifndef REPOSE_STEP_H
#define REPOSE_STEP_H

typedef struct {
    int iterations;          /* outer (multiplier) iterations; 0 for direct */
    long inner_iterations;   /* inner relaxation sweeps, summed */
    double criterion;        /* the final value of the stopping criterion */
    double mass_residual_m;  /* max over cells of |h - f + dt div q| (metres) */
    double uphill_residual;  /* alg: max over cells of max(0, q.grad h)/(|q||grad h|) */
    double downhill_residual;/* sand (full): the downhill residual of (12), sand.h */
    double repose_residual;  /* sand: max (|grad h| - gamma)/gamma on sand cells */
    double split_residual;   /* sand: RMS |q - p| of (14) in units of q_c */
    int converged;           /* criterion met AND residuals within limits */
    unsigned failed_checks;  /* RP_CHECK_* bits of the checks that failed at the
                                last iteration; 0 when converged */
    int nonfinite;           /* NaN or Inf met: the step is unusable */
    int nonfinite_iteration; /* where it was first met */
    double volume_out_m3;    /* volume that left through outlets in the step */
} rp_step_report;

/* The checks a step must pass (alg.h and sand.h say which method uses
 * which and their limits).  rp_step_check_name names one bit, for the
 * log: "criterion", "mass residual", ... */
enum {
    RP_CHECK_CRITERION = 1u << 0,  /* the iterates still move (section IV/V criterion) */
    RP_CHECK_REMAINING = 1u << 1,  /* sand: estimated distance to the limit */
    RP_CHECK_MASS = 1u << 2,       /* mass conservation (11) */
    RP_CHECK_UPHILL = 1u << 3,     /* alg: flux runs uphill (12) */
    RP_CHECK_REPOSE = 1u << 4,     /* slope of the material: flat lakes, sand at gamma */
    RP_CHECK_SPLIT = 1u << 5,      /* sand: p = q (14) */
    RP_CHECK_SUPPORT = 1u << 6,    /* h >= h0 (16) */
    RP_CHECK_DOWNHILL = 1u << 7,   /* sand full: downhill residual of (12) */
    RP_CHECK_FLAT_FLUX = 1u << 8,  /* alg: flux across a level face of dry land (13) */
    RP_CHECK_BARE_FLUX = 1u << 9,  /* sand: flux over bare support flatter than gamma */
    RP_CHECK_ACTIVE_SET = 1u << 10,/* sand qvi: the set of bare steep cells still changes */
    RP_CHECK_FINITE = 1u << 11,    /* NaN or Inf */
    RP_CHECK_ITERATIONS = 1u << 12,/* stopped at max_iterations (set with the others) */
    RP_CHECK_PARALLEL = 1u << 13   /* alg: flux not along the steepest descent (13) */
};

static inline const char *rp_step_check_name(unsigned bit)
{
    static const char *const names[] = {
        "criterion", "remaining distance", "mass residual", "uphill residual",
        "repose residual", "split residual", "support residual", "downhill residual",
        "flux across a level dry face", "flux over bare gentle support", "qvi active set",
        "NaN or Inf", "iteration limit", "parallel residual"};
    for (unsigned i = 0; i < sizeof names / sizeof *names; i++)
        if (bit == 1u << i)
            return names[i];
    return "unknown check";
}

#endif
