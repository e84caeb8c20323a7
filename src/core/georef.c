/* georef.c - map coordinates of the grid's cells; see georef.h. */
#include "repose/core/georef.h"

#include <math.h>
#include <stdlib.h>

int rp_georef_north_up(const rp_georef *ref)
{
    return ref->geotransform[5] < 0.0;
}

double rp_georef_x(const rp_georef *ref, int i)
{
    return ref->geotransform[0] + (i + 0.5) * ref->geotransform[1];
}

double rp_georef_y(const rp_georef *ref, int j)
{
    const double *gt = ref->geotransform;
    int r = rp_georef_north_up(ref) ? ref->g.ny - 1 - j : j;
    return gt[3] + (r + 0.5) * gt[5];
}

int rp_georef_cell(const rp_georef *ref, double x, double y, int *i, int *j)
{
    const double *gt = ref->geotransform;
    double c = floor((x - gt[0]) / gt[1]);
    double r = floor((y - gt[3]) / gt[5]);
    if (!(c >= 0.0 && c < ref->g.nx && r >= 0.0 && r < ref->g.ny))
        return 0;
    *i = (int)c;
    *j = rp_georef_north_up(ref) ? ref->g.ny - 1 - (int)r : (int)r;
    return 1;
}

double rp_georef_mx(const rp_georef *ref)
{
    return ref->g.dx / fabs(ref->geotransform[1]);
}

double rp_georef_my(const rp_georef *ref)
{
    return ref->g.dy / fabs(ref->geotransform[5]);
}

void rp_georef_free(rp_georef *ref)
{
    if (!ref)
        return;
    free(ref->crs_wkt);
    ref->crs_wkt = NULL;
}
