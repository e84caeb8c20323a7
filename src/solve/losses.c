/* losses.c - water taken from where it stands (losses.h).  The loss of a
 * cell is the smaller of its potential loss e dt and its water h - h0, so
 * the surface never drops below the ground and dry cells lose nothing.
 * The volume is summed cell by cell from the same numbers that change h,
 * so that in = stored + out + lost closes to round-off. */
#include "repose/solve/losses.h"

double rp_losses_apply(const rp_domain *d, const double *e_m_per_s, double dt_s, double *h)
{
    const size_t n = rp_ncells(&d->g);
    const double area = d->g.dx * d->g.dy;
    double lost = 0.0;
    for (size_t k = 0; k < n; k++) {
        if (d->type[k] != RP_CELL_ACTIVE || !(e_m_per_s[k] > 0.0))
            continue;
        double water = h[k] - d->h0[k];
        if (!(water > 0.0))
            continue;
        double take = e_m_per_s[k] * dt_s;
        if (take >= water) {
            take = water;
            h[k] = d->h0[k]; /* exactly the ground, not h - (h - h0) */
        } else {
            h[k] -= take;
        }
        lost += take * area;
    }
    return lost;
}
