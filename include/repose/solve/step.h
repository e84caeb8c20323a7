/* step.h - what one time step of a method reports.
 *
 * Both methods take the surface h_prev at the start of the step and the
 * material input of the step, and return the surface at its end.  The
 * report carries what the command layer logs and writes to the series. */
#ifndef REPOSE_STEP_H
#define REPOSE_STEP_H

typedef struct {
    int iterations;          /* outer (multiplier) iterations; 0 for direct */
    long inner_iterations;   /* inner relaxation sweeps, summed */
    double criterion;        /* the final value of the stopping criterion */
    double mass_residual_m;  /* max over cells of |h - f + dt div q| (metres) */
    double uphill_residual;  /* max over cells of max(0, q.grad h)/(|q||grad h|);
                                sand: the downhill residual of (12), sand.h */
    double repose_residual;  /* sand: max (|grad h| - gamma)/gamma on sand cells */
    double split_residual;   /* sand: RMS |q - p| of (14) in units of q_c */
    int converged;           /* criterion met AND residuals within limits */
    int nonfinite;           /* NaN or Inf met: the step is unusable */
    int nonfinite_iteration; /* where it was first met */
    double volume_out_m3;    /* volume that left through outlets in the step */
} rp_step_report;

#endif
