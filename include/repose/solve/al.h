/* al.h - what the two augmented-Lagrangian methods (alg.h for water,
 * sand.h for gamma > 0) have in common at their interface: the default
 * of their flat threshold.  The shared driver itself is private to the
 * solve layer (src/solve/al.c). */
#ifndef REPOSE_SOLVE_AL_H
#define REPOSE_SOLVE_AL_H

/* flat_threshold_m of rp_alg_params and rp_sand_params: material thinner
 * than this (h - h0) counts as none, and a face whose height step is no
 * larger is flat (no direction resolved).  The caller passes it; this is
 * the value a caller without its own should pass (1 mm: below the
 * vertical resolution of the DEMs the tool is for). */
#define RP_FLAT_THRESHOLD_DEFAULT_M 1e-3

#endif
