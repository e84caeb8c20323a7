/* sand.c - the seed paper's augmented Lagrangian method for granular
 * material, gamma > 0: eqs. (10)-(21), the Appendix, and section IV's
 * reduced formulation.  Notation as in alg.c (the water limit): D, G and
 * A = dx dy from stencil.h; cells ACTIVE (Act), OUTLET (Out) or WALL;
 * h^ is h on Act and h0 on Out; f = h_prev + w dt on Act, h0 on Out.
 *
 * 1. The discrete problem of one step
 * -----------------------------------
 * Unknowns: face fluxes q (0 on closed faces, eq. 15; only into outlets
 * on faces to an outlet), and per ACTIVE cell k a friction flux p_k with
 * one slot per face of k (W, E, S, N), a slack zeta_k >= 0 and the height
 * h_k >= h0_k.  A cell's vectors are measured in the MAC quadrature
 *   <x, y>_k = sum_s x_s y_s / 2,   |x|_k = sqrt(<x, x>_k),
 * which is the Euclidean length sqrt(qx^2 + qy^2) for a uniform flux:
 * the friction is the Euclidean norm of the whole flux vector at a cell
 * (docs/MATH.md 3.2: charging |q| per face grows diamonds 16% too high).
 *
 *   (S10) Phi = sum_Act A [dt/2 (Dq)^2 + gamma |p_k|_k] - sum_{Act+Out} A f Dq
 *   (S11) phi1_k = h_k - f_k + dt (Dq)_k
 *   (S12) phi2_k = <q, G h^>_k + gamma |p_k|_k + zeta_k          (q.grad h + gamma|p| + zeta)
 *   (S13) phi3_k = Qx Gy - Qy Gx, (Qx, Qy), (Gx, Gy) the centred cell
 *         averages of q and G h^ (q.e.grad h, e12 = -e21 = -1)
 *   (S14) phi4_k = q|_k - p_k   (q|_k: the four face values of q at k)
 *   (S16) h >= h0,   (S17) zeta >= 0.
 * (S12) is taken per cell, not per face as alg.c does at gamma = 0: the
 * friction |p|_k lives on the cell, and by Cauchy-Schwarz (S12) <= 0 with
 * zeta >= 0 needs |G h|_k >= gamma along the flux, i.e. the flux runs
 * down a slope at least as steep as the angle of repose, the paper's (7).
 *
 *   L = Phi + sum_Act A [lam phi1 + r1 phi1^2 + mu1 phi2 + r2 phi2^2
 *                        + mu2 phi3 + r2 phi3^2 + <nu, phi4>_k + r3 |phi4|_k^2]   (S18)
 * with the corrections of alg.c section 1 to the paper's (18) (its r1
 * stands for r1 dt; the h-only terms are kept).
 *
 * Reduced formulation (section IV: "when |grad h0| <= gamma everywhere
 * the slack zeta and the constraints (11)-(13) and (16) are not
 * required"): unknowns q and p; h = f - dt Dq (eq. 8) by construction;
 *   L_red = Phi + sum_Act A [<nu, phi4>_k + r3 |phi4|_k^2].
 * It is the dual of the L2 projection of f onto {|grad h| <= gamma}
 * (docs/MATH.md 1), a convex problem, and the iteration below is then ALG2 /
 * ADMM, which converges for any r3 > 0.  On a steeper support it would
 * carve the support (h < h0), so it is refused there.
 * The support test: a cell is steeper than gamma when
 *   S_k = sqrt( max(gW^2, gE^2) + max(gS^2, gN^2) ),  g = G h0 on its
 * open faces, exceeds gamma: exact for a plane, and it sees a one-face
 * step that a centred average would halve.
 *
 * Obstacle formulation: (S10), (S11), (S14), (S16), without (S12)-(S13)
 * and zeta: convex, and it converges where the full one stalls; but it is
 * an optimal-transport problem in which sand may cross bare ground for
 * gamma per unit length (h = h0 there, the obstacle's multiplier pays the
 * slope), so a cone 0.3 from a 1 m cliff poured all its sand onto the
 * floor, converged (scene_sand.c).  The bare-flux residual of section 5
 * reports that as non-convergence.
 *
 * QVI formulation (Prigozhin's model, MATH.md 6; Barrett and Prigozhin,
 * ESAIM: M2AN 47 (2013)): the step's h is the L2-closest point to f in
 * K(h) = {v : |grad v| <= M(h)}, M = gamma where there is sand or the
 * support is gentle, M = the support's own slope where it is bare and
 * steeper.  K depends on h; it is solved as a fixed point of convex
 * problems, each the reduced one above (q and p; h = f - dt Dq, mass
 * conserved by construction) with the bare steep faces of the current h
 * treated apart:
 *   a face f is BARE STEEP when |G h|_f > gamma and the cell on its upper
 *     side (higher h) is bare (an OUTLET, a cell capped by (S16') earlier
 *     in the step, or h - h0 no more than the flat threshold or twice the
 *     accuracy of the support residual, 2 MASS_TOL d_s); it leaves both
 *     cells' norms and gets its own bound M_f, the drop from the upper
 *     cell's support to the lower cell's surface (its support if it is
 *     bare too) over the face's spacing: cell k's friction is gamma
 *     |p_k|_k over its other slots plus (M_f / 2) |p_{k,s}| for each bare
 *     steep slot s (the slot's half of M_f |q_f|, the dual of
 *     |G v|_f <= M_f);
 *   (S16'') a cell on steep support that is not capped stays on it,
 *     h_k >= h0_k: phi6_k = h0_k - h_k + zeta_k = 0, slack zeta_k >= 0,
 *     multiplier mu1_k >= 0, penalty r1 (zeta and mu1 are free here: no
 *     (12)).  Only on steep support: on gentle support h >= h0 comes out
 *     of the projection (docs/MATH.md 1), and an obstacle there is what
 *     lets the obstacle formulation jump; without it the platform of the
 *     paper's Fig. 1 was dug 3.7 mm deep at the foot of its flank.
 *   (S16') the upper cell of a bare steep face stays bare: h_k = h0_k,
 *     imposed like (S11), phi5_k = h_k - h0_k = 0 with the multiplier
 *     mu2_k and the penalty r1 (mu2 is free in this formulation: no (13)).
 *     With h = f - dt Dq this fixes the cell's divergence: what lands on
 *     it or flows into it leaves, nothing more, so mass is conserved; and
 *     it is an equality, because h <= h0 alone let the projection's
 *     iterates dig under the support above a source on an incline by
 *     2e-4 of the step's depth.
 * Why per face: a steep support step is a face; at the foot of a cliff
 * the sand cell has the cliff face among its four, and a per-cell bound
 * gamma would make the set empty there.  Why (S16'): with only M_f the
 * projection may keep a layer parallel to a steep incline near a source
 * on it (closer to f than sending the sand down), which the next
 * classification turns into sand at gamma and the one after back into
 * a layer: the rounds flip; bounds that regularize M in the layer's
 * thickness (Barrett and Prigozhin's) let the projection dig under the
 * support instead.  So: sand runs down a bare steep face at a cost equal
 * to its drop (nothing gained or lost), a bare gentle cell carries
 * nothing unless sand stands on it at gamma (no jump), sand never rests
 * on bare steep support, and a pile climbing a steep support covers a
 * cell once its slope to it falls to gamma (the face is then no longer
 * bare steep).  The first problem takes its faces from h_prev (the step's
 * new input is not on the ground yet); whenever one has converged
 * (section 5) they are taken again from its h, until no face changes
 * class and no M_f moves by more than QVI_TOL of max(gamma, M_f), or after
 * QVI_ROUNDS problems (then the step reports non-convergence).  h >= h0 is
 * not imposed: the support residual checks it.
 *
 * 2. Euler equations (test_sand.c checks them against finite differences
 *    of L)
 * -------------------------------------------------------------------
 * q step (19), (A1): L is quadratic in q, 1/2 q^T Aq q - bq^T q, with
 *   Aq = A { dt (1 + 2 r1 dt) D^T D + 2 r2 sum_k (a_k a_k^T + t_k t_k^T) + r3 W },
 *   bq = A { D^T [f - dt lam - 2 r1 dt (h - f)] - sum_k (mu1 + 2 r2 (gamma|p| + zeta)) a_k
 *            - sum_k mu2 t_k + sum_k (r3 p_k - nu_k / 2) },
 * a_k = (gW, gE, gS, gN)/2 on the faces of k (phi2 = a_k.q + ...), t_k =
 * (Gy, Gy, -Gx, -Gx)/2 (phi3 = t_k.q), W the number of ACTIVE cells beside
 * a face (each slot adds r3 to its face's diagonal).  Reduced: r1 = lam =
 * 0, no a, t terms.  Closed faces are identity rows with q = 0.
 *
 * h step (20), (A2), full only: L is quadratic in h on Act with
 *   Ah = A { 2 r1 I + 2 r2 sum_k (s_k s_k^T + u_k u_k^T) },
 *   bh = A { 2 r1 (f - dt Dq) - lam - sum_k (mu1 + 2 r2 c2_k) s_k - sum_k (mu2 + 2 r2 c3_k) u_k },
 * phi2_k = s_k.h + c2_k and phi3_k = u_k.h + c3_k split into their parts in
 * the ACTIVE heights and the rest; solved over h >= h0 by projected SOR.
 *
 * (p, zeta) step (21): p_k and zeta_k enter only the terms of cell k.
 * For fixed |p| = m, <nu, q - p> + r3 |q - p|^2 is least with p parallel
 * to P = 2 r3 q + nu, where it equals const - |P| m + r3 m^2; so
 *   F(m, z) = (gamma - |P|) m + r3 m^2 + mu1 (c + gamma m + z) + r2 (c + gamma m + z)^2,
 * c = <q, G h>_k, over m >= 0, z >= 0: a convex quadratic (Hessian
 * determinant 4 r2 r3 > 0) on a quadrant.  Its stationary point is
 *   m = (|P| - gamma) / (2 r3),   z = -c - gamma m - mu1 / (2 r2)
 * (the paper's "p >= 0, zeta >= 0" case).  When it lies outside, the
 * minimum is on an edge: on z = 0,
 *   m = max(0, [|P| - gamma (1 + mu1 + 2 r2 c)] / (2 (r3 + r2 gamma^2))),
 * on m = 0, z = max(0, -c - mu1 / (2 r2)); the lower F of the two wins.
 * The paper prints the edge formula with 1 - mu1, a factor 1/2 and
 * (r2 gamma^2 + 2 r3) (docs/MATH.md 5); test_sand.c checks every branch against
 * a brute-force minimization of F.  Reduced: F = (gamma - |P|) m + r3 m^2,
 * m = max(0, (|P| - gamma) / (2 r3)) (shrinkage).
 *
 * Multipliers (alg.c section 2: the natural step with r phi^2 penalties
 * is 2 r phi):  lam += 2 theta r1 phi1,  mu1 = max(0, mu1 + 2 theta r2 phi2),
 *   mu2 += 2 theta r2 phi3,  nu += 2 theta r3 phi4.
 *
 * 3. Scaling
 * ----------
 *   r1 = rho1 / dt,  r2_k = rho2 dt / (A S_k^2),  r3 = rho3 dt / sqrt(A |Omega|),
 * S_k = max(S_c, |G f|_k), S_c = max(gamma, RMS slope of h0).  r1 as in
 * alg.c.  r2 per cell: with one S_c, r2 (q.grad h)^2 at the slope of a
 * fresh source column (600 per cell on the 21-cell cone) made the q step
 * so stiff that the sand never left its cell; scaled by the cell's own
 * slope of f, the penalty weighs alike on every slope.  r3 weighs |q - p|^2
 * against the energy's curvature in q, which runs from about dt / |Omega|
 * (the domain-scale mode) to 2 dt / A (the grid scale, alg.c section 3);
 * ADMM's penalty is best near the geometric mean, dt / sqrt(A |Omega|)
 * (measured on the cone: rho3 in [1, 4] took the fewest sweeps on 41
 * cells, and with r3 = rho3 dt / A the best rho3 moved with the grid).
 * Then r3 is balanced every BALANCE_EVERY iterations (balance_r3) and
 * frozen after BALANCE_UNTIL; each step starts again from the scaled
 * value.
 * Per cell the split's penalty is r3_k = w_k r3 (a diagonal penalty
 * metric, still ADMM): w_k = OUT_WEIGHT on an ACTIVE cell with no sand
 * and p_k = 0, 1 elsewhere, set at every balancing (reweight) and frozen
 * with r3.  Where the answer is q = p = 0, ADMM's multiplier error in a
 * mode of curvature lambda of dt D^T D contracts by lambda / (lambda + r3_k):
 * with r3 chosen for the pile (the geometric mean above) the rough modes
 * there (lambda up to 8 dt / A) contracted by 1 - O(dx) per iteration,
 * and the toe of the 41-cell cone sat below the support (h < h0, the
 * support residual) for 870 of its 1,069 iterations after every other
 * check had passed.  Under the similarity of alg.c section 3 every term scales alike.  lam is stored
 * in m/s and rescaled when dt changes; mu1, mu2, nu are per unit of
 * their constraint.  Chosen defaults (job: solver.r1..r3) were measured on
 * the cone and table tests (tests/unit/test_sand.c, README "Sand").
 *
 * 4. The iteration
 * ----------------
 * Reduced (ADMM): per outer iteration, q = argmin L_red (line SOR on the
 * screened grad-div system, the paper's alternating directions), then p
 * by shrinkage, then nu, both from the over-relaxed q^ = alpha q +
 * (1 - alpha) p_prev (RELAX_ALPHA; qvi too, except on capped cells).  Aq
 * does not change between iterations there: it is assembled again only
 * when r3 or the capped cells do (mat_ok); and the constraints' residuals
 * of section 5 are measured only once the iteration's are met.
 * With the exact q step (reduced, qvi) the outer fixed point (p, nu, and
 * qvi's zeta, mu1, mu2) is Anderson-accelerated (al.c; accel_weights;
 * memory ACCEL_MEMORY): after each iteration whose test has not passed,
 * the next state is extrapolated from the last iterates, kept only when
 * the iteration from it leaves a smaller fixed-point residual, and the
 * history is dropped whenever r3, the per-cell weights or the
 * classification change.  The test judges plain iterates only (q from
 * the exact step, p by shrinkage, h = f - dt Dq: mass is conserved as
 * without it).  Measured: the cone 181 / 481 / 2,813 iterations at 41 /
 * 81 / 161 cells before, 77 / 152 / 234 with it; the roof at 81 cells 184
 * and 68.  Full: per outer iteration, up to INNER_CYCLES
 * cycles of q (A1), h (A2, projected point SOR), (p, zeta) (21), until q
 * and h stop moving; then the four multipliers.  The loop is the skeleton
 * shared with alg.c (al.c, al_internal.h); this file supplies the
 * Lagrangian.
 *
 * 5. Stopping
 * -----------
 * Section IV's criterion with the square root, made dimensionless like
 * the water one (alg.c section 5):
 *   C = sqrt( sum_{Act+Out} |q^n - q^{n-1}|_k^2 / n_Omega ) / q_c,
 *   d_c = max(Qin dt / |Omega|, 1e-6 m), q_c = d_c sqrt(|Omega|) / dt
 * (C = sqrt(A sum |dq|^2) / Qin: it does not depend on |Omega|, nor does
 * the split residual below; a DEM with empty cells around the pile leaves
 * them unchanged).  The checks of the constraints need a depth, and that
 * of the whole DEM is not the sand's: a source on 1024^2 cells spreads its
 * step over |Omega| to 5.6 mm under a pile hundreds of metres high, and
 * 1e-4 of that asks 5.6e-7 m of h >= h0 (23 of 24 such steps ran to
 * max_iterations on it alone, their iterates still).  So they take the
 * depth of the step over the region its sand can reach,
 *   d_s = max(Qin dt / |Omega_s|, 1e-6 m),
 *   Omega_s = the ACTIVE and OUTLET cells within R cells (per axis: a
 *     square) of a cell with sand in h_prev (h - h0 above the flat
 *     threshold) or with input in the step, R = rp_sand_reach_cells(Qin
 *     dt) (sand.h: a cone at gamma holding the step's volume, plus 2,
 *     at least 4),
 * the mean depth the step adds where it lands (a fresh cone of V has a
 * mean thickness gamma R / 3 over its disk, 1.3 to 3 times d_s over the
 * square around it, for R from 100 cells down to 6).  Omega_s depends on the scene, not on the DEM around it
 * nor on the window (the window holds it: step_sand.c); with no input
 * d_s is the floor, 1e-6 m, as d_c.  Where the sand runs further than R
 * (down steep bare support) the step's true depth is smaller than d_s,
 * by the ratio of the areas; MASS_TOL d_s then stays 1e-4 of the depth
 * the step would have on flat ground.
 * It measures how little q moves, not how far q still is from its limit:
 * ADMM contracts linearly with a rate rho close to 1 (on the 41-cell cone
 * the pile was 2 % too high when C first fell below 1e-3, and C kept
 * falling), so a step also needs the remaining distance, estimated from
 * the rate over the last RATE_WINDOW iterations,
 *   R = C rho / (1 - rho),  rho = (C_n / C_{n-W})^(1/W)  (infinite when C grows),
 * to be <= tolerance.  Neither says whether the constraints hold
 * (docs/MATH.md 5), so a step also needs
 *   split residual  sqrt( sum_Act |q - p|_k^2 / n_Omega ) / q_c <= tolerance;
 *   repose residual max over sand cells (h - h0 > threshold, not next to a
 *     WALL) of (|Gbar h|_k - gamma) / gamma <= REPOSE_TOL, Gbar per axis the
 *     mean slope of the faces to sand neighbours and to lower bare ones (a
 *     cone's apex has one-sided slopes of opposite sign, the mean is the
 *     flank's; a bare support rising above the pile may be steeper);
 *     REPOSE_TOL says why 0.25;
 *   support residual max (min(h0, h_prev) - h)^+ <= MASS_TOL d_s (qvi: also
 *     (h - h0)^+ on the cells (S16') holds bare): what the step digs, below
 *     the support or below h_prev where an earlier step, accepted to its
 *     own d_s, left a cell lower (a bare cell that no sand reaches keeps
 *     h = h_prev, and d_s falls as a pile spreads: measured on the 1024^2
 *     crop, step 4 kept 6.4e-4 m that step 3 had dug, 1.09e-4 of step 4's
 *     d_s, while moving nothing there); a run's digging is at most the sum
 *     of its steps' MASS_TOL d_s;
 *   bare-flux residual: the largest through-flow (the lesser of a cell's
 *     inflow and outflow) of a cell whose surface is flatter than
 *     FLAT_SLOPE gamma, over the largest of any cell, <= BARE_TOL (sand
 *     crosses nothing flatter than its angle of repose: this is what the
 *     obstacle formulation's jumps over bare ground fail);
 *   qvi: the bare steep faces of the final h are those the last problem
 *     was solved with (section 1);
 *   full only: mass residual max |phi1| <= MASS_TOL d_s and downhill
 *     residual max over cells with flux above FLUX_TINY d_s dx / dt of
 *     phi2 without the slack, (<q, G h>_k + gamma |q|_k)^+ / (|q|_k max(|G h|_k, gamma)),
 *     <= DOWNHILL_TOL.
 */
#include "sand_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "repose/core/graddiv.h"
#include "repose/core/mac.h"
#include "repose/core/stencil.h"

/* Inner (q, h, p, zeta) cycles per outer iteration of the full and obstacle
 * formulations (the reduced one has no h step: one cycle).  Measured with
 * the obstacle formulation: paper-fig2 took 1,519 outer iterations and
 * 262 k sweeps with 5 cycles (67 s), 1,657 and 495 k with 20 (99 s), the
 * same pile to 1e-5 m; the incline onto a floor 10 k / 14 k / 19 k / 29 k
 * sweeps with 5 / 10 / 20 / 50; the slope-3 hill 43 k / 47 k / 56 k with
 * 5 / 20 / 50.  (Water's alg takes 50, alg.c: its h step is no longer
 * diagonal and a lake needs the cycles to spread.) */
enum { INNER_CYCLES = 5 };
/* The constraints' residuals in units of d_s (section 5): the support and
 * mass residuals to 1e-4 of the step's depth; a through-flow that moves
 * less than FLUX_TINY of it per cell is round-off. */
#define MASS_TOL 1e-4
#define FLUX_TINY 1e-3
#define DOWNHILL_TOL 1e-2
/* The repose residual is a discretization measure more than an iteration
 * one: converged piles stand 1 % over gamma on the flank of the 41-cell
 * cone, 3 % on the creases of a table's roof and 16 % on the diagonal of a
 * skirt four cells wide.  It rejects gross failures (a column standing in
 * its source cell), not those. */
#define REPOSE_TOL 0.25
/* RATE_WINDOW: iterations over which the contraction rate is measured.
 * BALANCE_UNTIL: r3 is frozen after that many iterations; ADMM converges
 * only with an eventually fixed penalty, and balancing all along made the
 * 44-cell table's roof-closing step cycle with residuals near 1e-3. */
enum { RATE_WINDOW = RP_SAND_RATE_WINDOW, BALANCE_EVERY = 10, BALANCE_UNTIL = 200 };
#define STILL 1e-3 /* of tolerance: C this small means q no longer moves */
/* Flux over ground flatter than gamma: a cell whose surface slope is
 * below FLAT_SLOPE gamma and through which more than BARE_TOL of the
 * largest through-flow of any cell passes fails the step (section 5).
 * Sand moves only down a surface at its angle of repose: a pile's flank
 * stands at gamma (to the repose residual's 25 %), a toe takes sand in
 * and keeps it (no through-flow), and a jump over bare ground carries the
 * discharge across the bare ground's own slope.  A thin layer on a pile's
 * edge (thinner than the flat threshold, so "bare" by depth) passes sand
 * legitimately: its surface is at gamma (a 1 m pile on 2 m cells). */
#define BARE_TOL 1e-2
/* Over-relaxation of the split (section 4).  Measured (iterations of one
 * step): the 41-cell cone 1,993 / 1,286 / 1,112 / 1,044 / 989 with alpha
 * 1 / 1.5 / 1.7 / 1.8 / 1.9, the same pile to 1e-5; the 41-cell table to
 * the DEM's edge 280 / 194 / 174 / 165 / 158; 1.9 took more sweeps per
 * iteration and more time.  On capped cells (qvi) it stays 1: relaxed,
 * the slope-3 hill stalled with 1.1e-3 of digging. */
#define RELAX_ALPHA 1.8
/* The split's penalty on cells without sand, over r3 (section 3).
 * Measured on the cone from a point source (iterations of its step,
 * defaults otherwise): 41 cells 1,069 / 398 / 223 / 181 / 161 with 1 / 4 /
 * 16 / 64 / 256, 81 cells 2,090 / 924 / 924 / 924 with 1 / 16 / 64 / 256. */
#define OUT_WEIGHT 64.0
#define FLAT_SLOPE 0.5
/* qvi: convex projections per step before the classification of the bare
 * steep faces is given up as not settling (section 1). */
enum { QVI_ROUNDS = 30 };
#define QVI_TOL 1e-3
#define BALANCE_RATIO 10.0
#define BALANCE_STEP 2.0
/* r3 stays within BALANCE_RANGE of its scaled value either way: a small r3
 * leaves the q step an ill-conditioned grad-div problem that a fixed number
 * of sweeps no longer solves, and inexact ADMM stalls.  The exact q step
 * (graddiv.h) has no such limit: BALANCE_RANGE_EXACT, in the reduced and
 * qvi formulations where it was measured (obstacle keeps 8).  Measured
 * (iterations of one step, OUT_WEIGHT 64): the cone 181 / 924 at 41 / 81
 * cells with 8, 181 / 529 with 16 and 32 (balancing stopped at r3 = 20
 * dt / |Omega| on both grids, 8 had held it at twice that on 81); the
 * roof to the DEM's edge 169 / 335 with 8, 100 / 184 with 16. */
#define BALANCE_RANGE 8.0
#define BALANCE_RANGE_EXACT 16.0
/* d_s (section 5): the reach of a step in cells, as the active window's
 * margin (step_sand.c), and the floor of the depth scale, al.c's */
enum { REACH_MIN = 4, REACH_SLACK = 2 };
#define DEPTH_S_FLOOR_M 1e-6
/* Anderson acceleration of the outer iteration (section 4): its memory.
 * Measured (iterations of one step; before it 181 / 481 / 2,813 on the
 * cone at 41 / 81 / 161 cells, 184 on the roof at 81): memory 3: 121 /
 * 244 / - and 67; 5: 77 / 152 / 234 and 68; 10: 72 / 202 / 478 and 67. */
enum { ACCEL_MEMORY = 5 };

static const rp_al_array sand_arrays[] = {
    /* carried after q and lam, in this order (the checkpoint's state) */
    RP_AL_ARRAY(rp_sand, pp, RP_AL_SLOTS, RP_AL_CARRIED),
    RP_AL_ARRAY(rp_sand, nu, RP_AL_SLOTS, RP_AL_CARRIED),
    RP_AL_ARRAY(rp_sand, zeta, RP_AL_CELLS, RP_AL_CARRIED | RP_AL_NONNEG),
    RP_AL_ARRAY(rp_sand, mu1, RP_AL_CELLS, RP_AL_CARRIED | RP_AL_NONNEG),
    RP_AL_ARRAY(rp_sand, mu2, RP_AL_CELLS, RP_AL_CARRIED),
    /* work */
    RP_AL_ARRAY(rp_sand, r2k, RP_AL_CELLS, 0), RP_AL_ARRAY(rp_sand, r3w, RP_AL_CELLS, 0),
    RP_AL_ARRAY(rp_sand, pprev, RP_AL_SLOTS, 0),
    RP_AL_ARRAY(rp_sand, mf, RP_AL_FACES, 0), RP_AL_ARRAY(rp_sand, mf_new, RP_AL_FACES, 0),
    RP_AL_ARRAY(rp_sand, bare, RP_AL_CELL_BYTES, 0), RP_AL_ARRAY(rp_sand, cap, RP_AL_CELL_BYTES, 0),
    RP_AL_ARRAY(rp_sand, cap_new, RP_AL_CELL_BYTES, 0),
    RP_AL_ARRAY(rp_sand, cf, RP_AL_SLOT_INDICES, 0), RP_AL_ARRAY(rp_sand, cfo, RP_AL_CELL_BYTES, 0),
    RP_AL_ARRAY(rp_sand, gd_lam, RP_AL_FACES, 0), RP_AL_ARRAY(rp_sand, gd_c, RP_AL_CELLS, 0),
    RP_AL_ARRAY(rp_sand, steep, RP_AL_CELL_BYTES, 0),
    RP_AL_ARRAY(rp_sand, reach, RP_AL_CELL_BYTES, 0),
};

static const rp_al_ops sand_ops; /* the Lagrangian's callbacks, at the end */

static rp_sand *of(rp_al *al) { return (rp_sand *)al; }

static int is_act(const rp_sand *s, size_t k) { return s->al.d->type[k] == RP_CELL_ACTIVE; }
/* The split's penalty at cell k (section 3). */
static double r3_at(const rp_sand *s, size_t k) { return s->r3 * s->r3w[k]; }
/* A face that may carry flux: open, or an EDGE face (grid.h, section 1). */
static int face_open(const rp_sand *s, size_t fa) { return rp_mac_face_flux(s->al.d, fa); }

/* ---- the one-point problem (21) ------------------------------------------ */

static double point_F(double gamma, double P, double c, double mu1, double r2, double r3,
                      double m, double z)
{
    double ph = c + gamma * m + z;
    return (gamma - P) * m + r3 * m * m + mu1 * ph + r2 * ph * ph;
}

int rp_sand_point(double gamma, double P, double c, double mu1, double r2, double r3, double *m,
                  double *z)
{
    double mi = (P - gamma) / (2.0 * r3);
    double zi = -c - gamma * mi - mu1 / (2.0 * r2);
    if (mi > 0.0 && zi > 0.0) {
        *m = mi;
        *z = zi;
        return 0;
    }
    double ma = fmax(0.0, (P - gamma * (1.0 + mu1 + 2.0 * r2 * c)) / (2.0 * (r3 + r2 * gamma * gamma)));
    double zb = fmax(0.0, -c - mu1 / (2.0 * r2));
    double Fa = point_F(gamma, P, c, mu1, r2, r3, ma, 0.0);
    double Fb = point_F(gamma, P, c, mu1, r2, r3, 0.0, zb);
    if (Fa <= Fb) {
        *m = ma;
        *z = 0.0;
        return ma > 0.0 ? 1 : 3;
    }
    *m = 0.0;
    *z = zb;
    return zb > 0.0 ? 2 : 3;
}

/* ---- per-cell geometry ----------------------------------------------------- */

/* The open faces of cell k = (i, j): indices, D coefficients and the mask. */
static int cell_open_faces(const rp_domain *d, size_t k, size_t cf[4], double dc[4], int open[4])
{
    const rp_grid *g = &d->g;
    rp_mac_cell_faces(g, (int)(k % (size_t)g->nx), (int)(k / (size_t)g->nx), cf, dc);
    int n = 0;
    for (int e = 0; e < 4; e++)
        n += open[e] = rp_mac_face_flux(d, cf[e]);
    return n;
}

/* |x|_k^2 of the slots x[0..3] */
static double norm2(const double *x)
{
    return 0.5 * (x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3]);
}

/* Face values of a face array at cell k (0 on closed faces). */
static void face_values(const rp_domain *d, const double *fv, size_t k, double out[4])
{
    size_t cf[4];
    double dc[4];
    int op[4];
    cell_open_faces(d, k, cf, dc, op);
    for (int e = 0; e < 4; e++)
        out[e] = op[e] ? fv[cf[e]] : 0.0;
}

/* cell_open_faces from the solver's tables (made once, at creation):
 * the faces of cell k, their D coefficients and which carry flux. */
static int slots(const rp_sand *s, size_t k, size_t cf[4], double dc[4], int open[4])
{
    const rp_grid *g = &s->al.d->g;
    const size_t *c = s->cf + 4 * k;
    const uint8_t m = s->cfo[k];
    int n = 0;
    for (int e = 0; e < 4; e++) {
        cf[e] = c[e];
        n += open[e] = (m >> e) & 1;
    }
    dc[0] = -1.0 / g->dx;
    dc[1] = 1.0 / g->dx;
    dc[2] = -1.0 / g->dy;
    dc[3] = 1.0 / g->dy;
    return n;
}

static void at_cell(const rp_sand *s, const double *fv, size_t k, double out[4])
{
    const size_t *c = s->cf + 4 * k;
    const uint8_t m = s->cfo[k];
    for (int e = 0; e < 4; e++)
        out[e] = (m >> e) & 1 ? fv[c[e]] : 0.0;
}

/* S_k of section 1 from the support's face gradients g0. */
static double support_slope_cell(const rp_domain *d, size_t k, const double *g0)
{
    double v[4];
    face_values(d, g0, k, v);
    double ax = fmax(v[0] * v[0], v[1] * v[1]), ay = fmax(v[2] * v[2], v[3] * v[3]);
    return sqrt(ax + ay);
}

/* ---- creation ----------------------------------------------------------------- */

/* The support (section 1): the cells steeper than gamma, the steepest
 * slope, and S_c. */
static void survey_support(const rp_domain *d, double gamma, double *g0, size_t *n_steep,
                           double *max_slope, double *slope_c)
{
    const size_t nf = rp_stencil_nfaces(&d->g), nfx = rp_nfx(&d->g);
    rp_stencil_grad(d, d->h0, g0, g0 + nfx);
    double ss = 0.0;
    size_t ns = 0;
    for (size_t fa = 0; fa < nf; fa++)
        if (rp_mac_face_open(d, fa)) {
            ss += g0[fa] * g0[fa];
            ns++;
        }
    *n_steep = 0;
    *max_slope = 0.0;
    for (size_t k = 0; k < rp_ncells(&d->g); k++)
        if (d->type[k] == RP_CELL_ACTIVE) {
            double sk = support_slope_cell(d, k, g0);
            *max_slope = fmax(*max_slope, sk);
            *n_steep += sk > gamma * (1.0 + 1e-9);
        }
    *slope_c = fmax(gamma, ns ? sqrt(ss / (double)ns) : 0.0);
}

rp_status rp_sand_survey_support(const rp_domain *d, double gamma, rp_sand_survey *out,
                                 rp_error *err)
{
    double *g0 = malloc(rp_stencil_nfaces(&d->g) * sizeof *g0);
    if (!g0)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the sand solver");
    survey_support(d, gamma, g0, &out->n_steep, &out->max_slope, &out->slope_c);
    free(g0);
    return RP_OK;
}

rp_status rp_sand_create(rp_sand **out, const rp_domain *d, const rp_sand_params *p,
                         rp_error *err)
{
    *out = NULL;
    const rp_al_params ap = {p->r1, p->theta, p->omega, p->tolerance, p->max_iterations,
                             p->flat_threshold_m, p->cancel};
    rp_status st;
    if ((st = rp_al_check_positive("sand", "gamma", p->gamma, "gamma = tan(repose angle)", err)) ||
        (st = rp_al_check("sand", &ap, err)) ||
        (st = rp_al_check_positive("sand", "r2", p->r2, NULL, err)) ||
        (st = rp_al_check_positive("sand", "r3", p->r3, NULL, err)))
        return st;
    rp_sand_survey sv;
    if (p->support)
        sv = *p->support;
    else if ((st = rp_sand_survey_support(d, p->gamma, &sv, err)))
        return st;
    const size_t n_steep = sv.n_steep;
    const double max_slope = sv.max_slope, slope_c = sv.slope_c;
    rp_sand_formulation form = p->formulation;
    if (form == RP_SAND_AUTO)
        form = n_steep ? RP_SAND_QVI : RP_SAND_REDUCED;
    else if (form == RP_SAND_REDUCED && n_steep)
        return rp_fail(err, RP_ERR_INPUT,
                       "sand: the reduced formulation needs |grad h0| <= gamma = %g everywhere, "
                       "but %zu cells are steeper (up to %g); use formulation qvi or auto",
                       p->gamma, n_steep, max_slope);
    int full = form == RP_SAND_FULL || form == RP_SAND_OBSTACLE;
    rp_sand *s = rp_al_new(sizeof *s, d, &sand_ops, &ap, full, err);
    if (!s)
        return err ? err->code : RP_ERR_INTERNAL;
    if (p->omega_cells)
        rp_al_set_omega(&s->al, p->omega_cells);
    s->p = *p;
    s->p.formulation = form;
    s->full = full;
    s->downhill = form == RP_SAND_FULL;
    s->qvi = form == RP_SAND_QVI;
    s->al.inner_cycles = full ? INNER_CYCLES : 1;
    s->n_steep = n_steep;
    s->max_slope = max_slope;
    /* the exact q step where its banded factor fits (graddiv.h); beyond,
     * SOR as with (12)-(13), and no over-relaxation, which wants the exact
     * step */
    int exact_q = !s->downhill && rp_graddiv_fits(d, p->exact_q_max_band);
    s->alpha = exact_q ? RELAX_ALPHA : 1.0;
    if (exact_q && (st = rp_graddiv_create(&s->gd, d, err))) {
        rp_sand_free(s);
        return st;
    }
    s->slope_c = slope_c;
    rp_stencil_grad(d, d->h0, s->al.g, s->al.g + s->al.nfx);
    for (size_t k = 0; k < s->al.nc; k++) {
        s->r3w[k] = 1.0; /* until a step's reweight (section 3) */
        s->steep[k] = is_act(s, k) && support_slope_cell(d, k, s->al.g) > p->gamma * (1.0 + 1e-9);
        double dc[4];
        int op[4];
        cell_open_faces(d, k, s->cf + 4 * k, dc, op);
        s->cfo[k] = (uint8_t)(op[0] | op[1] << 1 | op[2] << 2 | op[3] << 3);
    }

    *out = s;
    return RP_OK;
}

rp_sand_formulation rp_sand_formulation_used(const rp_sand *s) { return s->p.formulation; }

void rp_sand_support(const rp_sand *s, size_t *n_steep, double *max_slope)
{
    *n_steep = s->n_steep;
    *max_slope = s->max_slope;
}


/* ---- step data ------------------------------------------------------------------ */

int rp_sand_reach_cells(double volume_m3, double gamma, double dx, double dy)
{
    double r = cbrt(3.0 * fmax(volume_m3, 0.0) / (M_PI * gamma)) / fmin(dx, dy);
    double m = ceil(r) + REACH_SLACK;
    return m < REACH_MIN ? REACH_MIN : m > 1e6 ? 1000000 : (int)m;
}

void rp_sand_depth_scale(const rp_sand *s, double *depth_m, double *area_m2)
{
    *depth_m = s->depth_s;
    *area_m2 = s->area_s;
}

/* One line of n bytes at stride st: bit `to` set within m of a bit `from`
 * (a dilation by 1 + 2 m, two sweeps). */
static void dilate_line(uint8_t *b, size_t n, size_t st, int m, uint8_t from, uint8_t to)
{
    long last = -(long)m - 1;
    for (size_t i = 0; i < n; i++) {
        if (b[i * st] & from)
            last = (long)i;
        if ((long)i - last <= m)
            b[i * st] |= to;
    }
    last = (long)n + m + 1;
    for (size_t i = n; i-- > 0;) {
        if (b[i * st] & from)
            last = (long)i;
        if (last - (long)i <= m)
            b[i * st] |= to;
    }
}

/* d_s and |Omega_s| of the step just prepared (section 5): the cells
 * with sand in h_prev = f - w dt or with input, dilated by the reach R
 * along rows, then columns (a square of 2 R + 1); their ACTIVE and OUTLET
 * cells are Omega_s. */
static void depth_scale(rp_sand *s)
{
    const rp_al *al = &s->al;
    const rp_domain *d = al->d;
    const rp_grid *g = &d->g;
    const double thr = al->p.flat_threshold_m;
    double qin = 0.0;
    for (size_t k = 0; k < al->nc; k++) {
        s->reach[k] = 0;
        if (d->type[k] == RP_CELL_WALL)
            continue;
        qin += al->w[k] * al->area;
        if (al->w[k] > 0.0 || (is_act(s, k) && al->f[k] - al->w[k] * al->dt - d->h0[k] > thr))
            s->reach[k] = 1;
    }
    const int R = rp_sand_reach_cells(qin * al->dt, s->p.gamma, g->dx, g->dy);
    for (int j = 0; j < g->ny; j++)
        dilate_line(s->reach + rp_idx(g, 0, j), (size_t)g->nx, 1, R, 1, 2);
    for (int i = 0; i < g->nx; i++)
        dilate_line(s->reach + i, (size_t)g->ny, (size_t)g->nx, R, 2, 4);
    size_t n = 0;
    for (size_t k = 0; k < al->nc; k++)
        n += d->type[k] != RP_CELL_WALL && (s->reach[k] & 4);
    s->area_s = n ? (double)n * al->area : al->omega_area;
    s->depth_s = fmax(qin * al->dt / s->area_s, DEPTH_S_FLOOR_M);
}

/* The penalties of section 3 for the step just prepared, and d_s. */
static void scale(rp_al *al)
{
    rp_sand *s = of(al);
    depth_scale(s);
    const rp_domain *d = al->d;
    const double dt = al->dt;
    s->r2 = s->p.r2 * dt / (al->area * s->slope_c * s->slope_c);
    /* per cell: the slope S_k of f where it is steeper than S_c (section 3) */
    rp_stencil_grad(d, al->f, al->g, al->g + al->nfx);
    for (size_t k = 0; k < al->nc; k++) {
        double gv[4];
        at_cell(s, al->g, k, gv);
        double sk = fmax(s->slope_c, sqrt(norm2(gv)));
        s->r2k[k] = s->p.r2 * dt / (al->area * sk * sk);
    }
    s->r3 = s->p.r3 * dt / (sqrt(al->area) * sqrt(al->omega_area));
    for (size_t k = 0; k < al->nc; k++) /* reweight sets the cells without sand */
        s->r3w[k] = 1.0;
    s->rounds = 0;
    s->hist_start = 0;
    s->started = 0;
    s->mat_ok = 0;
    if (s->qvi) { /* a step's classification depends on h_prev alone (resume) */
        memset(s->mf, 0, al->nf * sizeof *s->mf);
        memset(s->cap, 0, al->nc);
    }
}

/* G u on the EDGE faces (section 1): h = h0 of the cell on the face, half
 * a cell from its centre, so g = outward 2 (h0_k - u_k) / delta. */
static void edge_gradients(const rp_sand *s, const double *u, double *g)
{
    const rp_domain *d = s->al.d;
    if (!d->edge_faces)
        return;
    for (size_t fa = 0; fa < s->al.nf; fa++) {
        size_t k;
        double out;
        if (rp_mac_edge_face(d, fa, &k, &out))
            g[fa] = out * 2.0 * (d->h0[k] - u[k]) / (fa < s->al.nfx ? d->g.dx : d->g.dy);
    }
}

/* The energy's boundary term on the EDGE faces: each is an outlet at
 * h = h0 of its cell, -A h0 (D q) of that virtual outlet cell in (S10),
 * whose D coefficient is -outward / delta.  Adds it to L (when L is not
 * NULL) and its gradient's negative to b (when b is not NULL). */
static double edge_energy(const rp_sand *s, double *b)
{
    const rp_domain *d = s->al.d;
    double L = 0.0;
    for (size_t fa = 0; d->edge_faces && fa < s->al.nf; fa++) {
        size_t k;
        double out;
        if (!rp_mac_edge_face(d, fa, &k, &out))
            continue;
        double dv = -out / (fa < s->al.nfx ? d->g.dx : d->g.dy);
        L -= s->al.area * d->h0[k] * dv * s->al.q[fa];
        if (b)
            b[fa] += s->al.area * d->h0[k] * dv;
    }
    return L;
}

/* g = G h^, div = D q; in the reduced formulation h = f - dt Dq first. */
static void derive(rp_sand *s)
{
    const rp_domain *d = s->al.d;
    rp_stencil_div(&d->g, s->al.q, s->al.q + s->al.nfx, s->al.div);
    if (!s->full)
        for (size_t k = 0; k < s->al.nc; k++)
            s->al.h[k] = is_act(s, k) ? s->al.f[k] - s->al.dt * s->al.div[k] : d->h0[k];
    rp_stencil_grad(d, s->al.h, s->al.g, s->al.g + s->al.nfx);
    edge_gradients(s, s->al.h, s->al.g);
}

/* The pieces of (S12)-(S14) at cell k from the current q, g, p. */
typedef struct {
    double q[4], g[4], p[4];
    double c;       /* <q, G h>_k */
    double phi3;    /* Qx Gy - Qy Gx */
    double pn;      /* |p|_k */
    double fric;    /* the friction of (S10) at cell k: gamma |p|_k; qvi, section 1 */
} cell_terms;

static void terms(const rp_sand *s, size_t k, cell_terms *t)
{
    at_cell(s, s->al.q, k, t->q);
    at_cell(s, s->al.g, k, t->g);
    memcpy(t->p, s->pp + 4 * k, sizeof t->p);
    t->c = 0.5 * (t->q[0] * t->g[0] + t->q[1] * t->g[1] + t->q[2] * t->g[2] + t->q[3] * t->g[3]);
    double Qx = 0.5 * (t->q[0] + t->q[1]), Qy = 0.5 * (t->q[2] + t->q[3]);
    double Gx = 0.5 * (t->g[0] + t->g[1]), Gy = 0.5 * (t->g[2] + t->g[3]);
    t->phi3 = Qx * Gy - Qy * Gx;
    t->pn = sqrt(norm2(t->p));
    t->fric = s->p.gamma * t->pn;
    if (s->qvi && s->bare[k]) {
        size_t cf[4];
        double dc[4], pg[4];
        int op[4];
        slots(s, k, cf, dc, op);
        t->fric = 0.0;
        for (int u = 0; u < 4; u++) {
            int b = (s->bare[k] >> u) & 1;
            pg[u] = b ? 0.0 : t->p[u];
            if (b)
                t->fric += 0.5 * s->mf[cf[u]] * fabs(t->p[u]);
        }
        t->fric += s->p.gamma * sqrt(norm2(pg));
    }
}

/* qvi: a cell held above its support by (S16''): steep support, not capped. */
static int floored(const rp_sand *s, size_t k) { return s->qvi && s->steep[k] && !s->cap[k]; }

/* ---- the Lagrangian (S18) ---------------------------------------------------------- */

double rp_sand_lagrangian(rp_sand *s)
{
    const rp_domain *d = s->al.d;
    derive(s);
    const double A = s->al.area, dt = s->al.dt, gam = s->p.gamma;
    double L = 0.0;
    for (size_t k = 0; k < s->al.nc; k++) {
        if (d->type[k] == RP_CELL_WALL)
            continue;
        L -= A * s->al.f[k] * s->al.div[k];
        if (!is_act(s, k))
            continue;
        cell_terms t;
        terms(s, k, &t);
        double e = 0.5 * dt * s->al.div[k] * s->al.div[k] + t.fric;
        double p4[4], n4 = 0.0;
        for (int e4 = 0; e4 < 4; e4++) {
            p4[e4] = t.q[e4] - t.p[e4];
            n4 += 0.5 * s->nu[4 * k + e4] * p4[e4];
        }
        e += n4 + r3_at(s, k) * norm2(p4);
        if (s->qvi && s->cap[k]) { /* (S16') */
            double p5 = s->al.h[k] - d->h0[k];
            e += s->mu2[k] * p5 + s->al.r1 * p5 * p5;
        }
        if (floored(s, k)) { /* (S16''): h0 - h + zeta = 0, zeta >= 0 */
            double p6 = d->h0[k] - s->al.h[k] + s->zeta[k];
            e += s->mu1[k] * p6 + s->al.r1 * p6 * p6;
        }
        if (s->full) {
            double p1 = s->al.h[k] - s->al.f[k] + dt * s->al.div[k];
            double p2 = t.c + gam * t.pn + s->zeta[k];
            e += s->al.lam[k] * p1 + s->al.r1 * p1 * p1;
            if (s->downhill)
                e += s->mu1[k] * p2 + s->r2k[k] * p2 * p2 + s->mu2[k] * t.phi3 +
                     s->r2k[k] * t.phi3 * t.phi3;
        }
        L += A * e;
    }
    L += edge_energy(s, NULL);
    return L;
}

/* ---- assembly -------------------------------------------------------------------------- */

rp_status rp_sand_assemble_q(rp_sand *s, rp_error *err)
{
    const rp_domain *d = s->al.d;
    const double A = s->al.area, dt = s->al.dt, r1 = s->full ? s->al.r1 : 0.0;
    const double gam = s->p.gamma;
    rp_csr *M = &s->al.Aq;
    double *b = s->al.bq;
    int miss = 0;
    /* Without (12)-(13) Aq does not depend on the iterate: it is made again
     * only when the step, r3 or the capped cells (S16') change (mat_ok). */
    const int build = s->downhill || !s->mat_ok;
    if (s->full)
        derive(s);
    if (build)
        rp_csr_zero(M);
    memset(b, 0, s->al.nf * sizeof *b);
    for (size_t k = 0; k < s->al.nc; k++) {
        if (d->type[k] == RP_CELL_WALL)
            continue;
        size_t cf[4], e[4];
        double dc[4], de[4], ae[4], te[4];
        int op[4], n = 0, slot[4];
        slots(s, k, cf, dc, op);
        cell_terms t;
        if (s->downhill && is_act(s, k))
            terms(s, k, &t);
        for (int u = 0; u < 4; u++)
            if (op[u]) {
                e[n] = cf[u];
                de[n] = dc[u];
                slot[n] = u;
                if (s->downhill && is_act(s, k)) {
                    double Gx = 0.5 * (t.g[0] + t.g[1]), Gy = 0.5 * (t.g[2] + t.g[3]);
                    ae[n] = 0.5 * t.g[u];
                    te[n] = u < 2 ? 0.5 * Gy : -0.5 * Gx;
                }
                n++;
            }
        if (!is_act(s, k)) { /* outlet: -A h0 Dq in (S10) */
            for (int u = 0; u < n; u++)
                b[e[u]] += A * s->al.f[k] * de[u];
            continue;
        }
        double r5 = s->qvi && (s->cap[k] || floored(s, k)) ? s->al.r1 : 0.0; /* (S16'), (S16'') */
        if (build)
            miss |= rp_mac_add_outer(M, n, e, de, A * dt * (1.0 + 2.0 * (r1 + r5) * dt));
        double c = s->al.f[k];
        if (s->full)
            c += -dt * s->al.lam[k] - 2.0 * r1 * dt * (s->al.h[k] - s->al.f[k]);
        if (r5 > 0.0 && s->cap[k])
            c += dt * (s->mu2[k] + 2.0 * r5 * (s->al.f[k] - d->h0[k]));
        else if (r5 > 0.0) /* floored */
            c += dt * (-s->mu1[k] + 2.0 * r5 * (s->al.f[k] - d->h0[k] - s->zeta[k]));
        for (int u = 0; u < n; u++)
            b[e[u]] += A * c * de[u];
        if (s->downhill) {
            const double r2 = s->r2k[k];
            miss |= rp_mac_add_outer(M, n, e, ae, 2.0 * A * r2);
            miss |= rp_mac_add_outer(M, n, e, te, 2.0 * A * r2);
            double c2 = gam * t.pn + s->zeta[k];
            for (int u = 0; u < n; u++)
                b[e[u]] -= A * ((s->mu1[k] + 2.0 * r2 * c2) * ae[u] + s->mu2[k] * te[u]);
        }
        const double r3 = r3_at(s, k);
        for (int u = 0; u < n; u++) {
            if (build)
                miss |= rp_csr_add(M, e[u], e[u], A * r3);
            b[e[u]] += A * (r3 * s->pp[4 * k + slot[u]] - 0.5 * s->nu[4 * k + slot[u]]);
        }
    }
    edge_energy(s, b);
    for (size_t fa = 0; fa < s->al.nf; fa++)
        if (!face_open(s, fa)) {
            M->val[M->diag[fa]] = 1.0;
            b[fa] = 0.0;
        }
    if (miss)
        return rp_fail(err, RP_ERR_INTERNAL, "sand: q-step entry outside its sparse pattern");
    s->mat_ok = 1;
    return RP_OK;
}

/* Add the square of a constraint linear in the heights, sum_u cc[u]
 * h[cell[u]] + c0, weighted by 2 A r2, with multiplier mu: ACTIVE cells
 * go to the matrix, the others (fixed h0) to the constant. */
static int add_height_constraint(rp_sand *s, const size_t *cell, const double *cc, int nc,
                                 double c0, double mu, double r2)
{
    const rp_domain *d = s->al.d;
    size_t idx[5] = {0};
    double t[5] = {0};
    int n = 0;
    for (int u = 0; u < nc; u++) {
        if (is_act(s, cell[u])) {
            idx[n] = cell[u];
            t[n++] = cc[u];
        } else {
            c0 += cc[u] * d->h0[cell[u]];
        }
    }
    int miss = rp_mac_add_outer(&s->al.Ah, n, idx, t, 2.0 * s->al.area * r2);
    for (int u = 0; u < n; u++)
        s->al.bh[idx[u]] -= s->al.area * (mu + 2.0 * r2 * c0) * t[u];
    return miss;
}

rp_status rp_sand_assemble_h(rp_sand *s, rp_error *err)
{
    const rp_domain *d = s->al.d;
    const rp_grid *g = &d->g;
    const double A = s->al.area, dt = s->al.dt, r1 = s->al.r1, gam = s->p.gamma;
    rp_csr *M = &s->al.Ah;
    double *b = s->al.bh;
    int miss = 0;
    derive(s);
    rp_csr_zero(M);
    for (size_t k = 0; k < s->al.nc; k++) {
        if (is_act(s, k)) {
            M->val[M->diag[k]] += 2.0 * A * r1;
            b[k] = A * (2.0 * r1 * (s->al.f[k] - dt * s->al.div[k]) - s->al.lam[k]);
        } else {
            M->val[M->diag[k]] = 1.0;
            b[k] = d->h0[k];
        }
    }
    for (size_t k = 0; s->downhill && k < s->al.nc; k++) {
        if (!is_act(s, k))
            continue;
        size_t cf[4];
        double dc[4];
        int op[4];
        slots(s, k, cf, dc, op);
        cell_terms t;
        terms(s, k, &t);
        const size_t nb[4] = {k - 1, k + 1, k - (size_t)g->nx, k + (size_t)g->nx};
        /* face u's gradient: W/S (h_k - h_nb)/delta, E/N (h_nb - h_k)/delta;
         * |dc| = 1/delta, sign(dc) = +1 on E/N */
        double Qx = 0.5 * (t.q[0] + t.q[1]), Qy = 0.5 * (t.q[2] + t.q[3]);
        size_t cell2[5], cell3[5];
        double c2c[5], c3c[5], e2 = 0.0, e3 = 0.0;
        int n2 = 0, n3 = 0;
        for (int u = 0; u < 4; u++) {
            if (!op[u])
                continue;
            double inv = fabs(dc[u]), sg = dc[u] > 0.0 ? 1.0 : -1.0;
            /* g_u = sg * inv * (h_nb - h_k) */
            double w2 = 0.5 * t.q[u];                 /* phi2: <q, g>_k */
            double w3 = u < 2 ? -0.5 * Qy : 0.5 * Qx; /* phi3: Qx Gy - Qy Gx */
            if (rp_mac_edge_face(d, cf[u], NULL, NULL)) {
                /* an EDGE face: h0_k on the face, half a cell away */
                inv *= 2.0;
                e2 += w2 * sg * inv * d->h0[k];
                e3 += w3 * sg * inv * d->h0[k];
            } else {
                rp_mac_push_term(cell2, c2c, &n2, nb[u], w2 * sg * inv);
                rp_mac_push_term(cell3, c3c, &n3, nb[u], w3 * sg * inv);
            }
            rp_mac_push_term(cell2, c2c, &n2, k, -w2 * sg * inv);
            rp_mac_push_term(cell3, c3c, &n3, k, -w3 * sg * inv);
        }
        miss |= add_height_constraint(s, cell2, c2c, n2, gam * t.pn + s->zeta[k] + e2, s->mu1[k],
                                      s->r2k[k]);
        miss |= add_height_constraint(s, cell3, c3c, n3, e3, s->mu2[k], s->r2k[k]);
    }
    if (miss)
        return rp_fail(err, RP_ERR_INTERNAL, "sand: h-step entry outside its sparse pattern");
    return RP_OK;
}

/* Over-relaxed ADMM (Boyd et al., Found. Trends Mach. Learn. 3 (2011),
 * section 3.4.3) where the q step is exact enough for it (one cycle, no
 * h step): the p and nu steps see q^ = alpha q + (1 - alpha) p_prev. */
static double relaxed(const rp_sand *s, double q, size_t k, int u)
{
    if (s->full || (s->qvi && (s->cap[k] || floored(s, k)))) /* (S16'), (S16''): not relaxed */
        return q;
    return s->alpha * q + (1.0 - s->alpha) * s->pprev[4 * k + u];
}

/* qvi, a cell with bare steep slots (section 1): minimize over p
 *   gamma |p_g|_k + sum_bare (M_f / 2) |p_s| + r3 |p|_k^2 - <P, p>_k,
 * p_g the other slots: a shrinkage of the group by gamma and a soft
 * threshold of each bare slot by its M_f (its own face's half). */
static void shrink_qvi(const rp_sand *s, size_t k, const double P[4], double p[4])
{
    const double gam = s->p.gamma, r3 = r3_at(s, k);
    size_t cf[4];
    double dc[4], Pg[4];
    int op[4];
    slots(s, k, cf, dc, op);
    for (int u = 0; u < 4; u++)
        Pg[u] = (s->bare[k] >> u) & 1 ? 0.0 : P[u];
    double Pn = sqrt(norm2(Pg)), m = fmax(0.0, (Pn - gam) / (2.0 * r3));
    for (int u = 0; u < 4; u++) {
        if ((s->bare[k] >> u) & 1) {
            double a = fmax(0.0, fabs(P[u]) - s->mf[cf[u]]) / (2.0 * r3);
            p[u] = P[u] < 0.0 ? -a : a;
        } else {
            p[u] = Pn > 0.0 ? m * Pg[u] / Pn : 0.0;
        }
    }
}

void rp_sand_update_pz(rp_sand *s)
{
    if (s->downhill || s->qvi) /* (21) needs <q, G h>_k, (S16'') h; shrinkage only q */
        derive(s);
    const double gam = s->p.gamma;
    for (size_t k = 0; k < s->al.nc; k++) {
        double *p = s->pp + 4 * k;
        const double r3 = r3_at(s, k);
        if (!is_act(s, k)) {
            memset(p, 0, 4 * sizeof *p);
            continue;
        }
        cell_terms t;
        terms(s, k, &t);
        double P[4];
        for (int u = 0; u < 4; u++)
            P[u] = 2.0 * r3 * relaxed(s, t.q[u], k, u) + s->nu[4 * k + u];
        if (s->qvi) /* the slack of (S16''): argmin mu1 phi6 + r1 phi6^2 over zeta >= 0 */
            s->zeta[k] = floored(s, k) ? fmax(0.0, s->al.h[k] - s->al.d->h0[k] -
                                                       s->mu1[k] / (2.0 * s->al.r1))
                                       : 0.0;
        if (s->qvi && s->bare[k]) {
            shrink_qvi(s, k, P, p);
            continue;
        }
        double Pn = sqrt(norm2(P)), m, z = 0.0;
        if (s->downhill)
            rp_sand_point(gam, Pn, t.c, s->mu1[k], s->r2k[k], r3, &m, &z);
        else
            m = fmax(0.0, (Pn - gam) / (2.0 * r3));
        for (int u = 0; u < 4; u++)
            p[u] = Pn > 0.0 ? m * P[u] / Pn : 0.0;
        if (!s->qvi)
            s->zeta[k] = z;
    }
}

/* The multiplier step; leaves g and div current for measure. */
static void update_multipliers(rp_al *al)
{
    rp_sand *s = of(al);
    const double th = s->al.p.theta, gam = s->p.gamma;
    derive(s);
    for (size_t k = 0; k < s->al.nc; k++) {
        if (!is_act(s, k))
            continue;
        cell_terms t;
        terms(s, k, &t);
        for (int u = 0; u < 4; u++)
            s->nu[4 * k + u] += 2.0 * th * r3_at(s, k) * (relaxed(s, t.q[u], k, u) - t.p[u]);
        if (s->qvi && s->cap[k]) /* (S16') */
            s->mu2[k] += 2.0 * th * s->al.r1 * (s->al.h[k] - s->al.d->h0[k]);
        if (floored(s, k)) /* (S16'') */
            s->mu1[k] = fmax(0.0, s->mu1[k] + 2.0 * th * s->al.r1 *
                                                  (s->al.d->h0[k] - s->al.h[k] + s->zeta[k]));
        if (s->full) {
            double p1 = s->al.h[k] - s->al.f[k] + s->al.dt * s->al.div[k];
            s->al.lam[k] += 2.0 * th * s->al.r1 * p1;
            if (!s->downhill)
                continue;
            s->mu1[k] = fmax(0.0, s->mu1[k] + 2.0 * th * s->r2k[k] * (t.c + gam * t.pn + s->zeta[k]));
            s->mu2[k] += 2.0 * th * s->r2k[k] * t.phi3;
        }
    }
}

/* ---- criterion and residuals (section 5) -------------------------------------- */

/* ---- qvi: the bare steep faces (section 1) ------------------------------------- */

/* Cell k with surface value v is bare: an OUTLET, a cell capped by
 * (S16') in this step (held at h0 to the iteration's accuracy: a cap is
 * released only when its face stops being steep), or one with no more
 * than thr of sand. */
static int bare(const rp_sand *s, size_t k, double v, double thr)
{
    return s->al.d->type[k] != RP_CELL_ACTIVE || s->cap[k] || v - s->al.d->h0[k] <= thr;
}

/* The bare steep faces of the surface hh (section 1, g = G hh current):
 * mf_new gets their bounds M_f (0 elsewhere), cap_new the upper cells they
 * keep bare.  Returns 1 when a face changed class or an M_f moved by more
 * than QVI_TOL against the classification in use. */
static int classify(rp_sand *s, const double *hh)
{
    const rp_al *al = &s->al;
    const rp_domain *d = al->d;
    /* bare: the flat threshold, or the accuracy to which (S16') holds a
     * capped cell at h0 (section 5), when that is larger */
    const double thr = fmax(al->p.flat_threshold_m, 2.0 * MASS_TOL * s->depth_s);
    const double gam = s->p.gamma;
    int changed = 0;
    memset(s->cap_new, 0, al->nc);
    for (size_t fa = 0; fa < al->nf; fa++) {
        s->mf_new[fa] = 0.0;
        if (!rp_mac_face_open(d, fa) || !(fabs(al->g[fa]) > gam))
            continue; /* EDGE faces never: the support's step to h0_k is 0 */
        size_t L, R;
        double delta;
        rp_mac_face_cells(&d->g, fa, &L, &R, &delta);
        size_t up = hh[R] > hh[L] ? R : L, lo = up == R ? L : R;
        if (bare(s, up, hh[up], thr)) {
            /* the drop from the bare upper cell's support to the lower
             * cell's surface: its support when it is bare too (no
             * iteration noise), its sand when it has some */
            double hl = bare(s, lo, hh[lo], thr) ? d->h0[lo] : hh[lo];
            s->mf_new[fa] = fmax(gam, fabs(d->h0[up] - hl) / delta);
            if (d->type[up] == RP_CELL_ACTIVE)
                s->cap_new[up] = 1;
        }
    }
    for (size_t fa = 0; fa < al->nf && !changed; fa++)
        changed = (s->mf_new[fa] > 0.0) != (s->mf[fa] > 0.0) ||
                  fabs(s->mf_new[fa] - s->mf[fa]) > QVI_TOL * fmax(gam, s->mf[fa]);
    return changed || memcmp(s->cap_new, s->cap, al->nc) != 0;
}

/* Solve with the classification just made: M_f, per cell the slots that
 * leave its norm, the capped cells (S16'); a cell no longer capped drops
 * its slack and multiplier. */
static void apply_classification(rp_sand *s)
{
    const rp_al *al = &s->al;
    memcpy(s->mf, s->mf_new, al->nf * sizeof *s->mf);
    if (memcmp(s->cap, s->cap_new, al->nc))
        s->mat_ok = 0;
    memcpy(s->cap, s->cap_new, al->nc);
    s->al.accel_restart = 1; /* a new projection */
    for (size_t k = 0; k < al->nc; k++) {
        s->bare[k] = 0;
        if (!s->cap[k])
            s->mu2[k] = 0.0;
        if (!(s->steep[k] && !s->cap_new[k]))
            s->mu1[k] = s->zeta[k] = 0.0;
        if (!is_act(s, k))
            continue;
        size_t cf[4];
        double dc[4];
        int op[4];
        slots(s, k, cf, dc, op);
        for (int u = 0; u < 4; u++)
            if (op[u] && s->mf[cf[u]] > 0.0)
                s->bare[k] |= (uint8_t)(1u << u);
    }
}

typedef struct {
    double crit, remaining, split, repose, below, mass, downhill, bare;
} residuals;

static int next_to_wall(const rp_sand *s, size_t k)
{
    const rp_grid *g = &s->al.d->g;
    int i = (int)(k % (size_t)g->nx), j = (int)(k / (size_t)g->nx);
    const int di[4] = {-1, 1, 0, 0}, dj[4] = {0, 0, -1, 1};
    for (int u = 0; u < 4; u++) {
        int ii = i + di[u], jj = j + dj[u];
        if (ii < 0 || jj < 0 || ii >= g->nx || jj >= g->ny) {
            if (!s->al.d->edge_faces) /* the grid's edge is a wall, unless it is open */
                return 1;
            continue;
        }
        if (s->al.d->type[rp_idx(g, ii, jj)] == RP_CELL_WALL)
            return 1;
    }
    return 0;
}

/* |grad h| of the pile at sand cell k: per axis the mean of the face
 * slopes to sand neighbours and to lower bare ones (a cliff at the pile's
 * edge counts; a bare support rising above the pile, steeper than gamma
 * by right, does not). */
static double pile_slope(const rp_sand *s, size_t k, const cell_terms *t)
{
    const rp_grid *gr = &s->al.d->g;
    const size_t nb[4] = {k - 1, k + 1, k - (size_t)gr->nx, k + (size_t)gr->nx};
    double G[2] = {0.0, 0.0};
    for (int ax = 0; ax < 2; ax++) {
        double sum = 0.0;
        int cnt = 0;
        for (int u = 2 * ax; u < 2 * ax + 2; u++) {
            if (t->g[u] == 0.0)
                continue; /* closed, or level */
            size_t cf[4];
            double dc[4];
            rp_mac_cell_faces(gr, (int)(k % (size_t)gr->nx), (int)(k / (size_t)gr->nx), cf, dc);
            int edge = rp_mac_edge_face(s->al.d, cf[u], NULL, NULL), sand = 0;
            if (!edge) {
                size_t m = nb[u];
                sand = s->al.h[m] - s->al.d->h0[m] > s->al.p.flat_threshold_m ||
                       s->al.h[m] < s->al.h[k];
            }
            if (edge || sand) { /* an EDGE face's h0 lies below the pile */
                sum += t->g[u];
                cnt++;
            }
        }
        G[ax] = cnt ? sum / cnt : 0.0;
    }
    return sqrt(G[0] * G[0] + G[1] * G[1]);
}

/* The volume rate that crosses cell k: the lesser of what flows in and
 * what flows out through its faces (m^3/s).  A toe that receives sand
 * and keeps it has none; a bare cell in a jump carries the discharge. */
static double through_flow(const rp_sand *s, size_t k)
{
    const rp_grid *g = &s->al.d->g;
    size_t cf[4];
    double dc[4], in = 0.0, out = 0.0;
    int op[4];
    slots(s, k, cf, dc, op);
    for (int u = 0; u < 4; u++) {
        if (!op[u])
            continue;
        /* outward flux: +q on E/N faces, -q on W/S (dc has that sign) */
        double o = (dc[u] > 0.0 ? 1.0 : -1.0) * s->al.q[cf[u]] * (u < 2 ? g->dy : g->dx);
        if (o > 0.0)
            out += o;
        else
            in -= o;
    }
    return fmin(in, out);
}

/* The residuals of section 5 at the current state; g and div must be
 * current (update_multipliers leaves them so). */
/* The residuals of section 5: the iteration's (crit, split) always, the
 * constraints' (repose, support, bare flux, mass, downhill) when physics
 * is set (they decide nothing while the iterates still move). */
static void measure(rp_sand *s, residuals *r, int physics)
{
    const rp_domain *d = s->al.d;
    const double gam = s->p.gamma, thr = s->al.p.flat_threshold_m;
    const double qtiny = FLUX_TINY * s->depth_s * fmin(d->g.dx, d->g.dy) / s->al.dt;
    double sq = 0.0, s4 = 0.0, qmax = 0.0, qbare = 0.0;
    const size_t nomega = s->al.n_omega; /* a window's: the DEM's (sand.h) */
    memset(r, 0, sizeof *r);
    for (size_t k = 0; k < s->al.nc; k++) {
        if (d->type[k] == RP_CELL_WALL)
            continue;
        double dq[4], qb[4], qk[4];
        at_cell(s, s->al.q, k, qk);
        at_cell(s, s->al.qbar, k, qb);
        for (int u = 0; u < 4; u++)
            dq[u] = qk[u] - qb[u];
        sq += norm2(dq);
        if (!is_act(s, k))
            continue;
        double p4[4];
        for (int u = 0; u < 4; u++)
            p4[u] = qk[u] - s->pp[4 * k + u];
        s4 += norm2(p4);
        if (!physics)
            continue;
        cell_terms t;
        terms(s, k, &t);
        /* the step digs no deeper than where it started: the support, or
         * h_prev where an earlier step left it lower (section 5) */
        double hp = s->al.f[k] - s->al.w[k] * s->al.dt;
        r->below = fmax(r->below, fmin(d->h0[k], hp) - s->al.h[k]);
        if (s->qvi && s->cap[k]) /* (S16'): bare steep support keeps no sand */
            r->below = fmax(r->below, s->al.h[k] - d->h0[k]);
        double qn = sqrt(norm2(t.q)), tf = through_flow(s, k);
        qmax = fmax(qmax, tf);
        /* sand does not cross a flat surface (a through-flow that moves
         * less than FLUX_TINY d_c per cell and step is round-off) */
        if (tf > qtiny * fmax(d->g.dx, d->g.dy) && sqrt(norm2(t.g)) < FLAT_SLOPE * gam)
            qbare = fmax(qbare, tf);
        if (s->al.h[k] - d->h0[k] > thr && !next_to_wall(s, k))
            r->repose = fmax(r->repose, (pile_slope(s, k, &t) - gam) / gam);
        if (s->full) {
            r->mass = fmax(r->mass, fabs(s->al.h[k] - s->al.f[k] + s->al.dt * s->al.div[k]));
            double gn = sqrt(norm2(t.g));
            if (s->downhill && qn > qtiny)
                r->downhill = fmax(r->downhill, fmax(0.0, t.c + gam * qn) / (qn * fmax(gn, gam)));
        }
    }
    r->crit = sqrt(sq / (double)nomega) / s->al.flux_c;
    r->split = sqrt(s4 / (double)nomega) / s->al.flux_c;
    r->bare = qmax > 0.0 ? qbare / qmax : 0.0;
}

/* Residual balancing (Boyd et al., Found. Trends Mach. Learn. 3 (2011),
 * section 3.4.1): the split penalty r3 sets how ADMM trades the primal
 * residual |q - p| against the dual one 2 r3 |p - p_prev|; when one
 * exceeds BALANCE_RATIO times the other, r3 moves by BALANCE_STEP toward
 * balance, within BALANCE_RANGE (BALANCE_RANGE_EXACT with the exact q
 * step in reduced and qvi) of its scaled value.  nu is kept (it is
 * the unscaled multiplier), so the iteration stays ADMM with a varying
 * penalty. */
static void balance_r3(rp_sand *s, const residuals *r)
{
    double sd = 0.0;
    const size_t nomega = s->al.n_omega;
    for (size_t k = 0; k < s->al.nc; k++) {
        if (s->al.d->type[k] == RP_CELL_WALL)
            continue;
        double dp[4];
        for (int u = 0; u < 4; u++)
            dp[u] = s->pp[4 * k + u] - s->pprev[4 * k + u];
        sd += s->r3w[k] * s->r3w[k] * norm2(dp);
    }
    /* both relative: flux in q_c, multiplier change in gamma */
    double dual = 2.0 * s->r3 * sqrt(sd / (double)nomega) / s->p.gamma;
    double primal = r->split;
    double base = s->p.r3 * s->al.dt / (sqrt(s->al.area) * sqrt(s->al.omega_area));
    const double range = s->gd && !s->full ? BALANCE_RANGE_EXACT : BALANCE_RANGE;
    if (primal > BALANCE_RATIO * dual && s->r3 < range * base) {
        s->r3 *= BALANCE_STEP;
        s->mat_ok = 0;
        s->al.accel_restart = 1;
    } else if (dual > BALANCE_RATIO * primal && s->r3 > base / range) {
        s->r3 /= BALANCE_STEP;
        s->mat_ok = 0;
        s->al.accel_restart = 1;
    }
}

/* The split's penalty per cell (section 3): OUT_WEIGHT r3 on an ACTIVE
 * cell with no sand (h - h0 within the bare threshold of classify) and no
 * friction flux (p = 0 on its four slots), r3 elsewhere.  Returns 1 when
 * a cell changed (Aq is then factored again). */
static int reweight(rp_sand *s)
{
    const rp_al *al = &s->al;
    const double thr = fmax(al->p.flat_threshold_m, 2.0 * MASS_TOL * s->depth_s);
    int changed = 0;
    for (size_t k = 0; k < al->nc; k++) {
        const double *p = s->pp + 4 * k;
        int out = is_act(s, k) && al->h[k] - al->d->h0[k] <= thr && p[0] == 0.0 &&
                  p[1] == 0.0 && p[2] == 0.0 && p[3] == 0.0;
        double w = out ? OUT_WEIGHT : 1.0;
        if (w != s->r3w[k]) {
            s->r3w[k] = w;
            s->mat_ok = 0;
            s->al.accel_restart = 1;
            changed = 1;
        }
    }
    return changed;
}

/* The checks of section 5 that r fails (RP_CHECK_* bits). */
static unsigned failures(const rp_sand *s, const residuals *r)
{
    const double tol = s->al.p.tolerance, dmax = MASS_TOL * s->depth_s;
    unsigned f = 0;
    f |= r->crit <= tol ? 0 : RP_CHECK_CRITERION;
    f |= r->remaining <= tol ? 0 : RP_CHECK_REMAINING;
    f |= r->split <= tol ? 0 : RP_CHECK_SPLIT;
    f |= r->repose <= REPOSE_TOL ? 0 : RP_CHECK_REPOSE;
    f |= r->below <= dmax ? 0 : RP_CHECK_SUPPORT;
    f |= r->mass <= dmax ? 0 : RP_CHECK_MASS;
    f |= r->downhill <= DOWNHILL_TOL ? 0 : RP_CHECK_DOWNHILL;
    f |= r->bare <= BARE_TOL ? 0 : RP_CHECK_BARE_FLUX;
    return f;
}

unsigned rp_sand_check(rp_sand *s)
{
    residuals r;
    derive(s);
    measure(s, &r, 1);
    return failures(s, &r) & ~(unsigned)(RP_CHECK_CRITERION | RP_CHECK_REMAINING | RP_CHECK_SPLIT);
}

/* The stopping test of iteration n (section 5): measure, balance r3, and
 * estimate the remaining distance from the contraction rate. */
static int test(rp_al *al, int n, rp_step_report *rep)
{
    rp_sand *s = of(al);
    residuals res;
    measure(s, &res, 0);
    if (n % BALANCE_EVERY == 0 && n <= BALANCE_UNTIL) {
        balance_r3(s, &res);
        if (!s->full && reweight(s))
            s->hist_start = n; /* a new penalty: the rate is measured again */
    }
    /* how far the iterates still have to go: C rho / (1 - rho), rho the
     * contraction per iteration over the last RATE_WINDOW (section 5) */
    s->hist[n % (RATE_WINDOW + 1)] = res.crit;
    res.remaining = INFINITY;
    if (n - s->hist_start > RATE_WINDOW) {
        double old = s->hist[(n - RATE_WINDOW) % (RATE_WINDOW + 1)];
        double rho = old > 0.0 ? pow(res.crit / old, 1.0 / RATE_WINDOW) : 0.0;
        if (rho < 1.0)
            res.remaining = res.crit * rho / (1.0 - rho);
    }
    /* iterates that have stopped moving (round-off) have no rate */
    if (res.crit <= STILL * al->p.tolerance)
        res.remaining = res.crit;
    const double tol = al->p.tolerance;
    if ((res.crit <= tol && res.remaining <= tol && res.split <= tol) ||
        n == al->p.max_iterations) {
        double remaining = res.remaining;
        measure(s, &res, 1);
        res.remaining = remaining;
    }
    rep->criterion = res.crit;
    rep->mass_residual_m = s->full ? res.mass : 0.0;
    rep->downhill_residual = res.downhill;
    rep->repose_residual = res.repose;
    rep->split_residual = res.split;
    rep->failed_checks = failures(s, &res);
    /* qvi: a converged projection ends the step only when the bounds of
     * its h are those it was solved with (section 1) */
    const unsigned iterating = RP_CHECK_CRITERION | RP_CHECK_REMAINING | RP_CHECK_SPLIT;
    if (s->qvi && !(rep->failed_checks & iterating) && classify(s, al->h)) {
        rep->failed_checks |= RP_CHECK_ACTIVE_SET;
        if (s->rounds >= QVI_ROUNDS)
            return -1; /* the classification does not settle: more
                          iterations of this projection change nothing */
        apply_classification(s);
        s->rounds++;
        s->hist_start = n;
    }
    return rep->failed_checks == 0;
}

/* ---- the skeleton's callbacks ----------------------------------------------------------- */

/* A cold start of the projections (reduced, qvi: nu all zero, the first
 * step or after NaN/Inf): nu = -G h0, the value it takes on bare support
 * (stationarity in q with q = p gives nu = -G h on every slot).  From 0 it
 * has to grow to the support's slope through the multiplier steps: the
 * 61-cell cone beside a 0.2 m pit took 8,698 iterations from 0 and 3,804
 * from -G h0, as many as without the pit. */
static void cold_start_nu(rp_sand *s)
{
    const rp_al *al = &s->al;
    for (size_t k = 0; k < 4 * al->nc; k++)
        if (s->nu[k] != 0.0)
            return;
    rp_stencil_grad(al->d, al->d->h0, al->g, al->g + al->nfx);
    for (size_t k = 0; k < al->nc; k++) {
        double gv[4];
        at_cell(s, al->g, k, gv);
        for (int u = 0; u < 4; u++)
            s->nu[4 * k + u] = is_act(s, k) ? -gv[u] : 0.0;
    }
}

static void begin(rp_al *al)
{
    rp_sand *s = of(al);
    memcpy(s->pprev, s->pp, 4 * al->nc * sizeof *s->pp);
    if (s->started)
        return;
    s->started = 1;
    if (!s->full)
        cold_start_nu(s);
    if (s->qvi) { /* the first projection: the faces of h_prev (the new input is not on
                   * the ground yet) */
        double *hp = al->th;
        for (size_t k = 0; k < al->nc; k++) /* f = h0 on OUTLET cells (eq. 8) */
            hp[k] = is_act(s, k) ? al->f[k] - al->w[k] * al->dt : al->d->h0[k];
        rp_stencil_grad(al->d, hp, al->g, al->g + al->nfx);
        classify(s, hp);
        apply_classification(s);
        s->rounds = 1;
    }
}

static rp_status assemble_q(rp_al *al, rp_error *err) { return rp_sand_assemble_q(of(al), err); }

/* The q step (19) of the formulations without (12)-(13), solved exactly:
 * Aq = Lam + D^T C D with Lam = A r3 (slots of the face) and C = A dt
 * (1 + 2 (r1 + r5) dt) (rp_sand_assemble_q), by core/graddiv.h; S is
 * factored when Aq changes (mat_ok).  With (12)-(13), SOR. */
static rp_status solve_q(rp_al *al, long *work, rp_error *err)
{
    rp_sand *s = of(al);
    rp_status st;
    if (!s->gd)
        return rp_al_solve_q_inner(al, work, err);
    int fresh = !s->mat_ok;
    if ((st = rp_sand_assemble_q(s, err)))
        return st;
    if (fresh) {
        const double r1 = s->full ? al->r1 : 0.0;
        for (size_t fa = 0; fa < al->nf; fa++)
            s->gd_lam[fa] = 0.0;
        for (size_t k = 0; k < al->nc; k++) {
            if (!is_act(s, k))
                continue;
            double r5 = s->qvi && (s->cap[k] || floored(s, k)) ? al->r1 : 0.0;
            s->gd_c[k] = al->area * al->dt * (1.0 + 2.0 * (r1 + r5) * al->dt);
            for (int u = 0; u < 4; u++)
                if ((s->cfo[k] >> u) & 1)
                    s->gd_lam[s->cf[4 * k + u]] += al->area * r3_at(s, k);
        }
        if ((st = rp_graddiv_factor(s->gd, s->gd_lam, s->gd_c, err)))
            return st;
    }
    int nf = 0;
    if ((st = rp_graddiv_solve(s->gd, al->bq, al->qlo, al->qhi, al->q, &nf, err)))
        return st;
    *work += 1;
    return RP_OK;
}

static void release(rp_al *al) { rp_graddiv_free(of(al)->gd); }

/* Anderson acceleration of the outer iteration (al.c): reduced and qvi
 * with the exact q step, in ADMM's own metric, each block in its scale:
 * p / q_c and nu / (2 r3_k q_c) (the split's penalty 2 r3_k: the norm in
 * which the iteration is nonexpansive), qvi's slack zeta / d_s and its
 * multipliers mu1, mu2 / (2 r1 d_s).  q and lam are left to the iteration
 * (the exact q step does not start from q). */
static int accel_weights(rp_al *al, double *w)
{
    rp_sand *s = of(al);
    if (!s->gd || s->full)
        return 0;
    const size_t nc = al->nc;
    size_t o = al->nf + nc; /* after q and lam: pp, nu, zeta, mu1, mu2 */
    const double qc = al->flux_c, ds = s->depth_s;
    for (size_t k = 0; k < nc; k++) {
        if (!is_act(s, k))
            continue;
        for (int u = 0; u < 4; u++)
            if ((s->cfo[k] >> u) & 1) {
                w[o + 4 * k + u] = 1.0 / qc;
                w[o + 4 * nc + 4 * k + u] = 1.0 / (2.0 * r3_at(s, k) * qc);
            }
    }
    o += 8 * nc;
    for (size_t k = 0; s->qvi && k < nc; k++) {
        if (!is_act(s, k))
            continue;
        if (floored(s, k)) {
            w[o + k] = 1.0 / ds;
            w[o + nc + k] = 1.0 / (2.0 * al->r1 * ds);
        }
        if (s->cap[k])
            w[o + 2 * nc + k] = 1.0 / (2.0 * al->r1 * ds);
    }
    return ACCEL_MEMORY;
}
static rp_status assemble_h(rp_al *al, rp_error *err) { return rp_sand_assemble_h(of(al), err); }
static void local(rp_al *al) { rp_sand_update_pz(of(al)); }

/* ---- the Lagrangian, as the skeleton calls it ----------------------------- */

static const rp_al_ops sand_ops = {
    "sand", sand_arrays, sizeof sand_arrays / sizeof *sand_arrays, scale, begin, assemble_q,
    solve_q, assemble_h, local, update_multipliers, test, release, accel_weights,
};

/* ---- one step, free and the warm start: the skeleton's (al_internal.h) --- */

RP_AL_ENTRY_POINTS(rp_sand, rp_sand)

size_t rp_sand_state_size_on(const rp_grid *g)
{
    rp_al al = {.ops = &sand_ops, .nc = rp_ncells(g), .nfx = rp_nfx(g),
                .nf = rp_stencil_nfaces(g)};
    return rp_al_state_size(&al);
}

void rp_sand_warm_from(rp_sand *to, const rp_sand *from, int di, int dj)
{
    const rp_grid *g = &from->al.d->g, *G = &to->al.d->g;
    int warm = 0;
    for (size_t k = 0; k < 4 * from->al.nc && !warm; k++)
        warm = from->nu[k] != 0.0;
    rp_al_warm_from(&to->al, &from->al, di, dj);
    if (!warm) /* cold: begin() starts every slot alike */
        return;
    rp_stencil_grad(to->al.d, to->al.d->h0, to->al.g, to->al.g + to->al.nfx);
    for (size_t k = 0; k < to->al.nc; k++) {
        if (!is_act(to, k))
            continue;
        int i = (int)(k % (size_t)G->nx) - di, j = (int)(k / (size_t)G->nx) - dj;
        int inside = i >= 0 && j >= 0 && i < g->nx && j < g->ny;
        size_t kf = inside ? rp_idx(g, i, j) : 0;
        uint8_t had = inside && is_act(from, kf) ? from->cfo[kf] : 0;
        double gv[4];
        at_cell(to, to->al.g, k, gv);
        for (int u = 0; u < 4; u++)
            if (((to->cfo[k] >> u) & 1) && !((had >> u) & 1))
                to->nu[4 * k + u] = -gv[u];
    }
}
