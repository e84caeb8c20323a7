/* plot_cairo.c - the run's story (quicklook.h): timeseries.png, two
 * panels drawn with cairo (volumes above; lake area and count below),
 * and steps.csv, the same per-step records as a table.
 *
 * The axes run from 0 to a nice number ({1, 2, 5} x 10^k) at or above
 * the data's largest value, with ticks at a nice step; time is shown in
 * s, min, h or d, whichever keeps the run's length between 1 and 1000 or
 * so.  Both files are read back from series.h5's step variables (so a
 * resumed run's are whole).
 */
#include "repose/io/quicklook.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cairo.h>

#include "partial.h"

#define W 960
#define H 680
#define PL 96   /* panel left, right, and the two panels' tops and bottoms */
#define PR (W - 84)

enum { V_IN, V_STORED, V_OUT, V_LOST, V_MASS, V_AREA, V_COUNT }; /* rp_series_step_var order */

typedef struct {
    double x0, x1, y0, y1;   /* pixels: left, right, bottom, top */
    double xmax, ymax;       /* data: the axes run from 0 */
} panel;

static double px(const panel *p, double x)
{
    return p->x0 + (p->x1 - p->x0) * (p->xmax > 0 ? x / p->xmax : 0.0);
}

static double py(const panel *p, double y)
{
    return p->y0 - (p->y0 - p->y1) * (p->ymax > 0 ? y / p->ymax : 0.0);
}

static void text(cairo_t *cr, double x, double y, double size, int align, const char *s)
{
    cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
    cairo_set_font_size(cr, size);
    cairo_text_extents_t te;
    cairo_text_extents(cr, s, &te);
    /* align: 0 left, 1 centre, 2 right */
    cairo_move_to(cr, x - (align == 1 ? te.width / 2 : align == 2 ? te.width : 0), y);
    cairo_show_text(cr, s);
}

/* Ticks of an axis from 0 to max: the step is a nice number near max/5. */
static double tick_step(double max)
{
    return rp_nice_number(max / 5.0, 1);
}

/* The axis' end: the first tick at or above v. */
static double axis_max(double v)
{
    if (!(v > 0.0))
        return 1.0;
    double st = tick_step(v);
    return ceil(v / st * (1.0 - 1e-12)) * st;
}

/* The frame, x ticks (time in unit), y ticks on the left (or right). */
static void axes(cairo_t *cr, const panel *p, double t_unit, const char *t_name,
                 const char *ylabel, int right, double y_scale)
{
    cairo_set_source_rgb(cr, 0.15, 0.15, 0.15);
    cairo_set_line_width(cr, 1.0);
    cairo_rectangle(cr, p->x0, p->y1, p->x1 - p->x0, p->y0 - p->y1);
    cairo_stroke(cr);
    char lab[48];
    if (!right) {
        double st = tick_step(p->xmax / t_unit);
        for (double t = 0; t <= p->xmax / t_unit * (1 + 1e-9); t += st) {
            double x = px(p, t * t_unit);
            cairo_move_to(cr, x, p->y0);
            cairo_line_to(cr, x, p->y0 + 5);
            cairo_stroke(cr);
            snprintf(lab, sizeof lab, "%g", t);
            text(cr, x, p->y0 + 18, 11, 1, lab);
        }
        snprintf(lab, sizeof lab, "time (%s)", t_name);
        text(cr, (p->x0 + p->x1) / 2, p->y0 + 34, 12, 1, lab);
    }
    double sy = tick_step(p->ymax);
    for (double y = 0; p->ymax > 0 && y <= p->ymax * (1 + 1e-9); y += sy) {
        double yy = py(p, y), xe = right ? p->x1 : p->x0;
        cairo_move_to(cr, xe, yy);
        cairo_line_to(cr, xe + (right ? 5 : -5), yy);
        cairo_stroke(cr);
        snprintf(lab, sizeof lab, "%g", y / y_scale);
        text(cr, xe + (right ? 8 : -8), yy + 4, 11, right ? 0 : 2, lab);
    }
    cairo_save(cr);
    cairo_translate(cr, right ? p->x1 + 62 : p->x0 - 70, (p->y0 + p->y1) / 2);
    cairo_rotate(cr, -M_PI / 2);
    text(cr, 0, 0, 12, 1, ylabel);
    cairo_restore(cr);
}

/* A line through (t[r], v[r]), from (0, 0); step: a staircase. */
static void line(cairo_t *cr, const panel *p, const rp_step_table *t, const double *v,
                 const double rgb[3], int step)
{
    cairo_set_source_rgb(cr, rgb[0], rgb[1], rgb[2]);
    cairo_set_line_width(cr, 2.0);
    cairo_move_to(cr, px(p, 0), py(p, step ? v[0] : 0));
    for (size_t r = 0; r < t->n; r++) {
        if (step && r > 0)
            cairo_line_to(cr, px(p, t->t_s[r - 1]), py(p, v[r]));
        cairo_line_to(cr, px(p, t->t_s[r]), py(p, v[r]));
    }
    cairo_stroke(cr);
}

static void legend(cairo_t *cr, double x, double y, const char *name, const double rgb[3])
{
    cairo_set_source_rgb(cr, rgb[0], rgb[1], rgb[2]);
    cairo_set_line_width(cr, 2.0);
    cairo_move_to(cr, x, y - 4);
    cairo_line_to(cr, x + 24, y - 4);
    cairo_stroke(cr);
    cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
    text(cr, x + 30, y, 12, 0, name);
}

static double column_max(const rp_step_table *t, int k)
{
    double m = 0.0;
    for (size_t r = 0; r < t->n; r++)
        if (isfinite(t->v[k][r]))
            m = fmax(m, t->v[k][r]);
    return m;
}

/* The time unit that keeps the run's length readable. */
static double time_unit(double t_end, const char **name)
{
    static const struct {
        double s;
        const char *name;
    } u[] = {{86400.0, "d"}, {3600.0, "h"}, {60.0, "min"}, {1.0, "s"}};
    for (int k = 0; k < 3; k++)
        if (t_end >= 3.0 * u[k].s) {
            *name = u[k].name;
            return u[k].s;
        }
    *name = "s";
    return 1.0;
}

static void volumes_panel(cairo_t *cr, const rp_step_table *t, double tmax, double tu,
                          const char *tn)
{
    static const double rgb[4][3] = {
        {0.1, 0.1, 0.1}, {0.13, 0.44, 0.71}, {0.85, 0.37, 0.05}, {0.2, 0.6, 0.2}};
    static const char *const names[4] = {"in", "stored", "out", "lost"};
    int lost = column_max(t, V_LOST) > 0.0;
    double vmax = 0.0;
    for (int k = V_IN; k <= V_LOST; k++)
        vmax = fmax(vmax, column_max(t, k));
    panel p = {PL, PR, 330, 56, tmax, axis_max(vmax)};
    axes(cr, &p, tu, tn, "volume (m³)", 0, 1.0);
    for (int k = V_IN; k <= V_LOST; k++)
        if (k != V_LOST || lost) {
            line(cr, &p, t, t->v[k], rgb[k], 0);
            legend(cr, PL + 14 + 100 * k, 76, names[k], rgb[k]);
        }
}

static void lakes_panel(cairo_t *cr, const rp_step_table *t, double tmax, double tu,
                        const char *tn, int water)
{
    static const double area_rgb[3] = {0.13, 0.44, 0.71}, count_rgb[3] = {0.75, 0.1, 0.1};
    double amax = column_max(t, V_AREA), cmax = column_max(t, V_COUNT);
    int km2 = amax >= 1e6;
    panel a = {PL, PR, 610, 392, tmax, axis_max(amax)};
    axes(cr, &a, tu, tn, km2 ? "lake area (km²)" : "lake area (m²)", 0, km2 ? 1e6 : 1.0);
    if (!water) {
        text(cr, (PL + PR) / 2.0, 500, 14, 1, "sand: no lakes");
        return;
    }
    panel c = {PL, PR, 610, 392, tmax, axis_max(cmax)};
    if (c.ymax < 5)
        c.ymax = 5; /* counts are whole: keep ticks on integers */
    axes(cr, &c, tu, tn, "lake count", 1, 1.0);
    line(cr, &a, t, t->v[V_AREA], area_rgb, 0);
    line(cr, &c, t, t->v[V_COUNT], count_rgb, 1);
    legend(cr, PL + 14, 412, "area", area_rgb);
    legend(cr, PL + 114, 412, "count", count_rgb);
}

rp_status rp_timeseries_write(const char *path, const rp_step_table *t, const char *title,
                              int water, rp_error *err)
{
    if (t->n == 0)
        return rp_fail(err, RP_ERR_INTERNAL, "<%s>: no steps to plot", path);
    cairo_surface_t *sf = cairo_image_surface_create(CAIRO_FORMAT_RGB24, W, H);
    cairo_t *cr = cairo_create(sf);
    cairo_set_source_rgb(cr, 1, 1, 1);
    cairo_paint(cr);
    const char *tn;
    double tmax = t->t_s[t->n - 1], tu = time_unit(tmax, &tn);
    tmax = axis_max(tmax / tu) * tu;
    cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
    text(cr, PL, 30, 16, 0, title ? title : "");
    volumes_panel(cr, t, tmax, tu, tn);
    lakes_panel(cr, t, tmax, tu, tn, water);
    cairo_status_t cs = cairo_status(cr);
    cairo_destroy(cr);
    if (cs == CAIRO_STATUS_SUCCESS)
        cs = cairo_surface_write_to_png(sf, path);
    cairo_surface_destroy(sf);
    if (cs != CAIRO_STATUS_SUCCESS) {
        io_remove_partial(path);
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s", path,
                       cairo_status_to_string(cs));
    }
    return RP_OK;
}

/* ---- steps.csv -------------------------------------------------------- */

rp_status rp_steps_csv_write(const char *path, const rp_step_table *t, rp_error *err)
{
    FILE *f = fopen(path, "w");
    if (!f)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s", path, strerror(errno));
    int ok = fprintf(f, "time_s") > 0;
    for (int k = 0; k < RP_SERIES_N_STEP_VARS; k++)
        ok = ok && fprintf(f, ",%s", rp_series_step_var(k, NULL)) > 0;
    ok = ok && fputc('\n', f) != EOF;
    for (size_t r = 0; ok && r < t->n; r++) {
        ok = fprintf(f, "%.17g", t->t_s[r]) > 0;
        for (int k = 0; ok && k < RP_SERIES_N_STEP_VARS; k++)
            ok = fprintf(f, ",%.17g", t->v[k][r]) > 0;
        ok = ok && fputc('\n', f) != EOF;
    }
    return io_finish_file(f, path, ok, err);
}
