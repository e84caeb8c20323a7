/* stencil.h - the discrete operators of the staggered (MAC) grid.
 *
 * One job: the few operators every solver builds its equations from, on
 * the layout of grid.h (heights at cell centres, normal flux components
 * on faces).  With A = dx dy,
 *
 *   divergence   (D q)_k  = (qx_{i+1,j} - qx_{i,j})/dx + (qy_{i,j+1} - qy_{i,j})/dy
 *   gradient     (G u)_f  = (u_R - u_L)/dx on an open x-face (R east, L west),
 *                           (u_R - u_L)/dy on an open y-face (R north, L south),
 *                           0 on a closed face
 *   average      (M q)_k  = ( (qx_{i,j} + qx_{i+1,j})/2, (qy_{i,j} + qy_{i,j+1})/2 )
 *
 * Every face has the control volume A (half of each neighbour), so both
 * quadratures use the weight A, and for any face field q that vanishes on
 * the closed faces (eq. 15) summation by parts holds exactly:
 *
 *   sum_k A u_k (D q)_k = - sum_f A q_f (G u)_f.                    (SBP)
 *
 * It is the discrete Gauss theorem that turns (4)-(5) into the force
 * balance, and what makes D and -G adjoint in the alg Euler equations.
 * The outer edge of the grid is always closed (grid.h), so no boundary
 * term appears.
 *
 * Face fields are passed as two arrays (qx with rp_nfx(g) entries, qy
 * with rp_nfy(g)), or as one array of rp_nfx + rp_nfy entries with the
 * x-faces first (rp_stencil_nfaces); the functions below take the pair.
 */
#ifndef REPOSE_STENCIL_H
#define REPOSE_STENCIL_H

#include "repose/core/grid.h"

static inline size_t rp_stencil_nfaces(const rp_grid *g)
{
    return rp_nfx(g) + rp_nfy(g);
}

/* div[k] = (D q)_k on every cell (m/s for q in m^2/s).  Reads every face
 * as given: closed faces must hold 0 (rp_stencil_mask). */
void rp_stencil_div(const rp_grid *g, const double *qx, const double *qy, double *div);

/* gx, gy = G u on the open faces of d, 0 on the closed ones. */
void rp_stencil_grad(const rp_domain *d, const double *u, double *gx, double *gy);

/* cx, cy = M q: the two face components of each cell brought to its
 * centre by averaging the opposite faces. */
void rp_stencil_to_cells(const rp_grid *g, const double *qx, const double *qy, double *cx,
                         double *cy);

/* The adjoint of rp_stencil_to_cells in the A-weighted inner products:
 * fx, fy += M^T (cx, cy), i.e. each face receives half of each adjacent
 * cell's component.  Accumulates (does not clear fx, fy). */
void rp_stencil_to_faces_add(const rp_grid *g, const double *cx, const double *cy, double *fx,
                             double *fy);

/* Set q = 0 on the closed faces of d (eq. 15). */
void rp_stencil_mask(const rp_domain *d, double *qx, double *qy);

/* sum_k A u_k v_k over all cells. */
double rp_stencil_dot_cells(const rp_grid *g, const double *u, const double *v);

/* sum_f A a_f b_f over all faces. */
double rp_stencil_dot_faces(const rp_grid *g, const double *ax, const double *ay,
                            const double *bx, const double *by);

#endif
