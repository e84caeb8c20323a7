/* sources.c - the job's sources laid on the grid; see sources.h.
 *
 * Shapes select cells by their centres: a disk takes the cells whose
 * centre lies within radius_m of its centre, a ring those with
 * inner_m <= r < outer_m.  A disk with a radius under one cell
 * (radius_m < min(dx, dy)) is a point source on the cell holding its
 * centre.  A discharge (m^3/s) is spread evenly over the selected cells.
 * Centres are in map units, radii in metres: distances are measured in
 * metres, with the reader's metres per map unit on each axis (1 for a
 * metric CRS; the local scale at the tile's latitude for degrees, the
 * unit's length for feet), so that a 100 m disk on a geographic DEM is
 * 100 m wide and not 100 degrees.  A source with a hyetograph is laid at
 * unit intensity and its intensity integrated over each step
 * (series_integral), piece by piece: a step's volume is exact for steps
 * and for linear joins alike (the trapezoid is exact on a line). */
#include "repose/solve/sources.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static rp_status lay_one(const rp_source_spec *src, const rp_domain *d, const rp_georef *ref,
                         double *rate, rp_error *err)
{
    const rp_grid *g = &d->g;
    size_t n = rp_ncells(g), count = 0;
    uint8_t *sel = calloc(n, 1);
    if (!sel)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory laying out a source");
    rp_status st = RP_OK;
    const char *where = src->where ? src->where : "source";
    if (src->shape == RP_SHAPE_RASTER) {
        const double *v = src->field;
        for (size_t k = 0; k < n; k++) {
            double x = isfinite(v[k]) && v[k] > 0.0 ? v[k] : 0.0;
            rate[k] = d->type[k] == RP_CELL_WALL ? 0.0 : x;
            if (rate[k] > 0.0)
                count++;
        }
        free(sel);
        if (count == 0)
            return rp_fail(err, RP_ERR_INPUT, "%s: raster <%s> gives no positive rate on the DEM's cells",
                           where, src->field_name ? src->field_name : "?");
        return RP_OK;
    }
    int point = src->shape == RP_SHAPE_DISK && src->radius_m < fmin(g->dx, g->dy);
    if (point) {
        int i, j;
        if (rp_georef_cell(ref, src->center_x, src->center_y, &i, &j) &&
            d->type[rp_idx(g, i, j)] != RP_CELL_WALL) {
            sel[rp_idx(g, i, j)] = 1;
            count = 1;
        }
    } else {
        double mx = rp_georef_mx(ref), my = rp_georef_my(ref);
        for (int j = 0; j < g->ny; j++) {
            double y = rp_georef_y(ref, j);
            for (int i = 0; i < g->nx; i++) {
                size_t k = rp_idx(g, i, j);
                if (d->type[k] == RP_CELL_WALL)
                    continue;
                double x = rp_georef_x(ref, i);
                double r = hypot((x - src->center_x) * mx, (y - src->center_y) * my);
                int in = src->shape == RP_SHAPE_UNIFORM ||
                         (src->shape == RP_SHAPE_DISK && r <= src->radius_m) ||
                         (src->shape == RP_SHAPE_RING && r >= src->inner_m && r < src->outer_m);
                if (in) {
                    sel[k] = 1;
                    count++;
                }
            }
        }
    }
    if (count == 0) {
        free(sel);
        return rp_fail(err, RP_ERR_INPUT,
                       "%s: the source covers no cell of the DEM (centre %g, %g in map coordinates)",
                       where, src->center_x, src->center_y);
    }
    /* with a hyetograph the field is at unit intensity (the series holds
     * the values) */
    double q = src->n_series ? 1.0 : src->discharge_m3_per_s;
    double r = src->is_discharge ? q / ((double)count * g->dx * g->dy)
                                 : src->n_series ? 1.0 : src->rate_m_per_s;
    for (size_t k = 0; k < n; k++)
        rate[k] = sel[k] ? r : 0.0;
    free(sel);
    return st;
}

/* A copy of the spec's hyetograph into f (n == 0: none). */
static int copy_series(rp_series_fn *f, const rp_source_spec *spec)
{
    f->n = 0;
    f->linear = spec->linear;
    if (spec->n_series == 0)
        return 1;
    f->t_s = malloc(spec->n_series * sizeof *f->t_s);
    f->v = malloc(spec->n_series * sizeof *f->v);
    if (!f->t_s || !f->v)
        return 0;
    memcpy(f->t_s, spec->series_t_s, spec->n_series * sizeof *f->t_s);
    memcpy(f->v, spec->series_v, spec->n_series * sizeof *f->v);
    f->n = spec->n_series;
    return 1;
}

/* The intensity of f at t inside piece p: p = -1 before the first point
 * (0), p = n - 1 from the last point on (its value), else [t_p, t_p+1). */
static double piece_value(const rp_series_fn *f, size_t p1, double t)
{
    if (p1 == 0)
        return 0.0;
    size_t p = p1 - 1;
    if (p + 1 == f->n || !f->linear)
        return f->v[p];
    double u = (t - f->t_s[p]) / (f->t_s[p + 1] - f->t_s[p]);
    return f->v[p] + (f->v[p + 1] - f->v[p]) * u;
}

/* The integral of f over [a, b]: the sum over the pieces it overlaps of
 * the piece's exact integral (a rectangle, or a trapezoid under a line). */
static double series_integral(const rp_series_fn *f, double a, double b)
{
    if (!(b > a))
        return 0.0;
    if (f->n == 0)
        return b - a;
    double sum = 0.0;
    for (size_t p1 = 1; p1 <= f->n; p1++) { /* piece p1 - 1 = [t_p, next) */
        double lo = f->t_s[p1 - 1], hi = p1 < f->n ? f->t_s[p1] : INFINITY;
        double x0 = fmax(a, lo), x1 = fmin(b, hi);
        if (!(x1 > x0))
            continue;
        sum += 0.5 * (piece_value(f, p1, x0) + piece_value(f, p1, x1)) * (x1 - x0);
    }
    return sum;
}

double rp_sources_integral(const rp_sources *s, size_t a, double a_s, double b_s)
{
    double lo = fmax(a_s, s->start_s[a]), hi = fmin(b_s, s->end_s[a]);
    return series_integral(&s->series[a], lo, hi);
}

rp_status rp_sources_init(rp_sources *s, const rp_source_spec *spec, size_t n_spec,
                          const rp_domain *d, const rp_georef *ref, rp_error *err)
{
    memset(s, 0, sizeof *s);
    s->n_cells = rp_ncells(&d->g);
    if (n_spec == 0)
        return RP_OK;
    s->rate = calloc(n_spec, sizeof *s->rate);
    s->start_s = calloc(n_spec, sizeof *s->start_s);
    s->end_s = calloc(n_spec, sizeof *s->end_s);
    s->series = calloc(n_spec, sizeof *s->series);
    s->uniform = calloc(n_spec, sizeof *s->uniform);
    s->type = d->type;
    if (!s->rate || !s->start_s || !s->end_s || !s->series || !s->uniform) {
        rp_sources_free(s);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the sources");
    }
    for (size_t a = 0; a < n_spec; a++) {
        s->n = a + 1;
        if (spec[a].shape == RP_SHAPE_UNIFORM && !spec[a].is_discharge) {
            /* the rate lay_one would lay on every cell but WALLs */
            s->uniform[a] = spec[a].n_series ? 1.0 : spec[a].rate_m_per_s;
            if (!copy_series(&s->series[a], &spec[a])) {
                rp_sources_free(s);
                return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the sources");
            }
            if (d->n_wall >= s->n_cells) {
                rp_sources_free(s);
                return rp_fail(err, RP_ERR_INPUT, "%s: the source covers no cell of the DEM",
                               spec[a].where ? spec[a].where : "source");
            }
            s->start_s[a] = spec[a].start_s;
            s->end_s[a] = spec[a].end_s;
            continue;
        }
        s->rate[a] = malloc(s->n_cells * sizeof(double));
        if (!s->rate[a] || !copy_series(&s->series[a], &spec[a])) {
            rp_sources_free(s);
            return rp_fail(err, RP_ERR_INTERNAL, "out of memory for the sources");
        }
        if (spec[a].shape == RP_SHAPE_RASTER && !spec[a].field) {
            rp_sources_free(s);
            return rp_fail(err, RP_ERR_INTERNAL, "%s: a raster source without its values",
                           spec[a].where ? spec[a].where : "source");
        }
        rp_status st = lay_one(&spec[a], d, ref, s->rate[a], err);
        if (st != RP_OK) {
            rp_sources_free(s);
            return st;
        }
        s->start_s[a] = spec[a].start_s;
        s->end_s[a] = spec[a].end_s;
    }
    return RP_OK;
}

void rp_sources_rate(const rp_sources *s, double t0_s, double t1_s, double *w)
{
    memset(w, 0, s->n_cells * sizeof *w);
    double len = t1_s - t0_s;
    for (size_t a = 0; a < s->n; a++) {
        if (!(len > 0.0))
            continue;
        double frac = rp_sources_integral(s, a, t0_s, t1_s) / len;
        if (frac == 0.0)
            continue;
        if (!s->rate[a]) { /* uniform: what lay_one would have laid, cell by cell */
            const double r = s->uniform[a];
            for (size_t k = 0; k < s->n_cells; k++)
                w[k] += frac * (s->type[k] == RP_CELL_WALL ? 0.0 : r);
            continue;
        }
        for (size_t k = 0; k < s->n_cells; k++)
            w[k] += frac * s->rate[a][k];
    }
}

void rp_sources_free(rp_sources *s)
{
    if (s->rate)
        for (size_t a = 0; a < s->n; a++)
            free(s->rate[a]);
    free(s->rate);
    free(s->uniform);
    if (s->series)
        for (size_t a = 0; a < s->n; a++) {
            free(s->series[a].t_s);
            free(s->series[a].v);
        }
    free(s->series);
    free(s->start_s);
    free(s->end_s);
    memset(s, 0, sizeof *s);
}
