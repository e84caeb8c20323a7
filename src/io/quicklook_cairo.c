/* quicklook_cairo.c - a snapshot's picture (quicklook.h): GDAL resamples
 * and shades the map, cairo composes and labels it and writes the PNG.
 *
 * The recipe: the ground (water) or surface (sand) and the thickness are
 * put in MEM datasets north-up, resampled by gdal_translate to the map's
 * size in pixels (cubic convolution when enlarging, so small grids are
 * smooth, not blown-up blocks; averaging when shrinking), the relief is
 * shaded by gdaldem (multidirectional hillshade), and each map pixel is
 * the shade blended with the thickness ramp (and the rivers).  cairo then
 * draws the title, the colour bar with its unit, the time stamp and the
 * scale bar around it, in DejaVu Sans (fontconfig finds it).
 */
#include "repose/io/quicklook.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cairo.h>
#include <fontconfig/fontconfig.h>
#include <gdal.h>
#include <gdal_utils.h>

#include "gdal_scope.h"
#include "partial.h"

/* Margins around the map, pixels: title above, time and scale bar below,
 * colour bar to the right. */
#define M_TOP 40
#define M_BOTTOM 56
#define M_LEFT 16
#define M_RIGHT 120
#define NODATA_F (-3.0e38f)

/* Sequential ramps (light to dark), 5 stops each, sRGB 0..1.  Water is
 * the blues of ColorBrewer's "Blues" (Brewer, colorbrewer2.org), sand its
 * "YlOrBr"; both read in grey and for the common colour blindnesses. */
static const double ramp_water[5][3] = {
    {0.776, 0.859, 0.937}, {0.620, 0.792, 0.882}, {0.420, 0.682, 0.839},
    {0.129, 0.443, 0.710}, {0.031, 0.188, 0.420}};
static const double ramp_sand[5][3] = {
    {1.000, 0.969, 0.737}, {0.996, 0.890, 0.569}, {0.996, 0.769, 0.310},
    {0.851, 0.373, 0.055}, {0.600, 0.204, 0.016}};
static const double river_rgb[3] = {0.020, 0.300, 0.750};

/* cairo's font caches first (they hold fontconfig patterns), then
 * fontconfig's own configuration; both come back on the next picture. */
void rp_pictures_release(void)
{
    cairo_debug_reset_static_data();
    FcFini();
}

double rp_nice_number(double v, int down)
{
    if (!(v > 0.0) || !isfinite(v))
        return 1.0;
    double p = pow(10.0, floor(log10(v)));
    static const double steps[4] = {1.0, 2.0, 5.0, 10.0};
    if (down) {
        for (int k = 3; k >= 0; k--)
            if (steps[k] * p <= v * (1.0 + 1e-12))
                return steps[k] * p;
        return p;
    }
    for (int k = 0; k < 4; k++)
        if (steps[k] * p >= v * (1.0 - 1e-12))
            return steps[k] * p;
    return 10.0 * p;
}

static void ramp_colour(const double (*ramp)[3], double u, double rgb[3])
{
    u = u < 0.0 ? 0.0 : u > 1.0 ? 1.0 : u;
    double x = u * 4.0;
    int k = x >= 4.0 ? 3 : (int)x;
    double f = x - k;
    for (int c = 0; c < 3; c++)
        rgb[c] = ramp[k][c] * (1.0 - f) + ramp[k + 1][c] * f;
}

/* ---- the map, by GDAL ------------------------------------------------- */

/* A north-up float MEM dataset of v (grid order), nodata where !valid. */
static GDALDatasetH mem_field(const rp_georef *ref, const double *v, const float *vf,
                              const uint8_t *valid)
{
    int nx = ref->g.nx, ny = ref->g.ny;
    GDALDriverH mem = GDALGetDriverByName("MEM");
    GDALDatasetH ds = mem ? GDALCreate(mem, "", nx, ny, 1, GDT_Float32, NULL) : NULL;
    float *row = malloc((size_t)nx * sizeof *row);
    if (!ds || !row) {
        free(row);
        if (ds)
            GDALClose(ds);
        return NULL;
    }
    /* square metres per pixel: the shading's slopes are then true */
    double gt[6] = {0.0, ref->g.dx, 0.0, ny * ref->g.dy, 0.0, -ref->g.dy};
    GDALSetGeoTransform(ds, gt);
    GDALRasterBandH b = GDALGetRasterBand(ds, 1);
    GDALSetRasterNoDataValue(b, NODATA_F);
    int ok = 1;
    for (int r = 0; r < ny && ok; r++) {
        int j = ny - 1 - r;
        for (int i = 0; i < nx; i++) {
            size_t k = (size_t)j * (size_t)nx + (size_t)i;
            row[i] = valid[k] ? (v ? (float)v[k] : vf[k]) : NODATA_F;
        }
        ok = GDALRasterIO(b, GF_Write, 0, r, nx, 1, row, nx, 1, GDT_Float32, 0, 0) == CE_None;
    }
    free(row);
    if (!ok) {
        GDALClose(ds);
        return NULL;
    }
    return ds;
}

/* src resampled to w x h pixels (gdal_translate -outsize), into out[w*h]
 * (NODATA_F where no data); enlarge: 2 cubic (the relief), 1 bilinear
 * (thickness and flux, which must not overshoot), 0 averaging. */
static int resample(GDALDatasetH src, int w, int h, int enlarge, float *out)
{
    char ws[16], hs[16];
    snprintf(ws, sizeof ws, "%d", w);
    snprintf(hs, sizeof hs, "%d", h);
    char *args[] = {"-of", "MEM", "-outsize", ws, hs, "-r",
                    enlarge == 2 ? "cubic" : enlarge ? "bilinear" : "average", NULL};
    GDALTranslateOptions *o = GDALTranslateOptionsNew(args, NULL);
    int usage = 0;
    GDALDatasetH d = o ? GDALTranslate("", src, o, &usage) : NULL;
    if (o)
        GDALTranslateOptionsFree(o);
    if (!d)
        return -1;
    int rc = GDALRasterIO(GDALGetRasterBand(d, 1), GF_Read, 0, 0, w, h, out, w, h, GDT_Float32,
                          0, 0) == CE_None ? 0 : -1;
    GDALClose(d);
    return rc;
}

/* The hillshade (0..255, 0 = no data) of a w x h relief with pixels of
 * px_m metres: gdaldem hillshade -multidirectional, relief exaggerated
 * to at least 2 % of the map's width so that gentle ground still shows. */
static int shade(const float *z, int w, int h, double px_m, unsigned char *out)
{
    float lo = INFINITY, hi = -INFINITY;
    for (size_t k = 0; k < (size_t)w * (size_t)h; k++)
        if (z[k] != NODATA_F) {
            lo = fminf(lo, z[k]);
            hi = fmaxf(hi, z[k]);
        }
    double width = px_m * (w > h ? w : h), zf = 1.0;
    if (hi > lo && (hi - lo) < 0.02 * width)
        zf = fmin(20.0, 0.02 * width / (hi - lo));
    GDALDriverH mem = GDALGetDriverByName("MEM");
    GDALDatasetH ds = GDALCreate(mem, "", w, h, 1, GDT_Float32, NULL);
    if (!ds)
        return -1;
    double gt[6] = {0.0, px_m, 0.0, h * px_m, 0.0, -px_m};
    GDALSetGeoTransform(ds, gt);
    GDALRasterBandH b = GDALGetRasterBand(ds, 1);
    GDALSetRasterNoDataValue(b, NODATA_F);
    char zs[32];
    snprintf(zs, sizeof zs, "%g", zf);
    char *args[] = {"-of", "MEM", "-compute_edges", "-multidirectional", "-z", zs, NULL};
    GDALDEMProcessingOptions *o = NULL;
    GDALDatasetH hs = NULL;
    int rc = -1, usage = 0;
    if (GDALRasterIO(b, GF_Write, 0, 0, w, h, (void *)z, w, h, GDT_Float32, 0, 0) == CE_None &&
        (o = GDALDEMProcessingOptionsNew(args, NULL)) &&
        (hs = GDALDEMProcessing("", ds, "hillshade", NULL, o, &usage)))
        rc = GDALRasterIO(GDALGetRasterBand(hs, 1), GF_Read, 0, 0, w, h, out, w, h, GDT_Byte, 0,
                          0) == CE_None ? 0 : -1;
    if (o)
        GDALDEMProcessingOptionsFree(o);
    if (hs)
        GDALClose(hs);
    GDALClose(ds);
    return rc;
}

typedef struct {
    int w, h;                 /* map size, pixels */
    double px_m;              /* metres per pixel */
    float *relief, *thick, *q;
    unsigned char *shade;
} map_layers;

static void layers_free(map_layers *m)
{
    free(m->relief);
    free(m->thick);
    free(m->q);
    free(m->shade);
}

/* Resample the relief, the thickness (and |q|) and shade the relief. */
static const char *make_layers(const rp_quicklook *q, map_layers *m)
{
    const rp_georef *ref = q->ref;
    int nx = ref->g.nx, ny = ref->g.ny;
    double wm = nx * ref->g.dx, hm = ny * ref->g.dy;
    m->w = wm >= hm ? RP_QUICKLOOK_LONG_SIDE : (int)fmax(1.0, round(RP_QUICKLOOK_LONG_SIDE * wm / hm));
    m->h = hm > wm ? RP_QUICKLOOK_LONG_SIDE : (int)fmax(1.0, round(RP_QUICKLOOK_LONG_SIDE * hm / wm));
    m->px_m = wm / m->w;
    size_t n = (size_t)m->w * (size_t)m->h, cells = rp_ncells(&ref->g);
    int enlarge = m->w >= nx;
    m->relief = malloc(n * sizeof *m->relief);
    m->thick = malloc(n * sizeof *m->thick);
    m->q = q->q_mag ? malloc(n * sizeof *m->q) : NULL;
    m->shade = malloc(n);
    double *d = malloc(cells * sizeof *d);
    if (!m->relief || !m->thick || (q->q_mag && !m->q) || !m->shade || !d) {
        free(d);
        return "out of memory";
    }
    for (size_t k = 0; k < cells; k++)
        d[k] = q->h[k] - q->h0[k];
    const char *what = NULL;
    GDALDatasetH a = mem_field(ref, q->sand ? q->h : q->h0, NULL, q->valid);
    GDALDatasetH b = mem_field(ref, d, NULL, q->valid);
    GDALDatasetH c = q->q_mag ? mem_field(ref, NULL, q->q_mag, q->valid) : NULL;
    if (!a || !b || (q->q_mag && !c))
        what = "a memory dataset";
    else if (resample(a, m->w, m->h, 2 * enlarge, m->relief) ||
             resample(b, m->w, m->h, enlarge, m->thick) ||
             (c && resample(c, m->w, m->h, enlarge, m->q)))
        what = "resampling";
    else if (shade(m->relief, m->w, m->h, m->px_m, m->shade))
        what = "hillshading";
    if (a)
        GDALClose(a);
    if (b)
        GDALClose(b);
    if (c)
        GDALClose(c);
    free(d);
    return what;
}

/* ---- composing ----------------------------------------------------------- */

/* The map's pixels into the surface at (M_LEFT, M_TOP). */
static void paint_map(cairo_surface_t *sf, const rp_quicklook *q, const map_layers *m)
{
    unsigned char *data = cairo_image_surface_get_data(sf);
    int stride = cairo_image_surface_get_stride(sf);
    const double (*ramp)[3] = q->sand ? ramp_sand : ramp_water;
    for (int r = 0; r < m->h; r++) {
        uint32_t *row = (uint32_t *)(void *)(data + (size_t)(r + M_TOP) * (size_t)stride) + M_LEFT;
        for (int c = 0; c < m->w; c++) {
            size_t k = (size_t)r * (size_t)m->w + (size_t)c;
            double rgb[3] = {1.0, 1.0, 1.0};
            if (m->relief[k] != NODATA_F) {
                /* lifted so that faces turned away stay readable */
                double s = (60.0 + 0.75 * (m->shade[k] ? m->shade[k] : 180)) / 255.0;
                rgb[0] = rgb[1] = rgb[2] = fmin(1.0, s);
                double t = m->thick[k];
                int river = m->q && m->q[k] != NODATA_F && m->q[k] > q->river_q_m2_s;
                if (t != NODATA_F && t > q->min_depth_m) {
                    double col[3];
                    ramp_colour(ramp, t / q->ramp_top_m, col);
                    for (int i = 0; i < 3; i++) /* the ramp, shaded a little */
                        rgb[i] = col[i] * (0.75 + 0.25 * s);
                } else if (river && !q->sand) {
                    for (int i = 0; i < 3; i++)
                        rgb[i] = river_rgb[i] * 0.85 + rgb[i] * 0.15;
                }
            }
            row[c] = 0xff000000u | (uint32_t)(rgb[0] * 255.0 + 0.5) << 16 |
                     (uint32_t)(rgb[1] * 255.0 + 0.5) << 8 | (uint32_t)(rgb[2] * 255.0 + 0.5);
        }
    }
    cairo_surface_mark_dirty(sf);
}

static void text_at(cairo_t *cr, double x, double y, double size, int bold, const char *s)
{
    cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL,
                           bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
    cairo_set_font_size(cr, size);
    cairo_move_to(cr, x, y);
    cairo_show_text(cr, s);
}

/* "0.5 m", "20 cm", "3 mm": a length for a label. */
static void length_text(double m, char *buf, size_t size)
{
    if (m >= 1000.0)
        snprintf(buf, size, "%g km", m / 1000.0);
    else if (m >= 1.0)
        snprintf(buf, size, "%g m", m);
    else if (m >= 0.01)
        snprintf(buf, size, "%g cm", m * 100.0);
    else
        snprintf(buf, size, "%g mm", m * 1000.0);
}

/* The colour bar: the ramp from 0 (bottom) to its top, five ticks in m. */
static void colour_bar(cairo_t *cr, const rp_quicklook *q, const map_layers *m)
{
    const double (*ramp)[3] = q->sand ? ramp_sand : ramp_water;
    double x = M_LEFT + m->w + 24, y0 = M_TOP + 24, bh = fmin(300.0, m->h - 40);
    if (bh < 200)
        bh = 200; /* the picture is at least this tall (rp_quicklook_write) */
    cairo_pattern_t *p = cairo_pattern_create_linear(0, y0 + bh, 0, y0);
    for (int k = 0; k < 5; k++)
        cairo_pattern_add_color_stop_rgb(p, k / 4.0, ramp[k][0], ramp[k][1], ramp[k][2]);
    cairo_rectangle(cr, x, y0, 18, bh);
    cairo_set_source(cr, p);
    cairo_fill_preserve(cr);
    cairo_pattern_destroy(p);
    cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
    cairo_set_line_width(cr, 1.0);
    cairo_stroke(cr);
    text_at(cr, x - 6, y0 - 10, 12, 1, q->sand ? "sand (m)" : "depth (m)");
    for (int k = 0; k <= 4; k++) {
        char lab[32];
        double v = q->ramp_top_m * k / 4.0, y = y0 + bh - bh * k / 4.0;
        snprintf(lab, sizeof lab, "%.3g", v);
        cairo_move_to(cr, x + 18, y);
        cairo_line_to(cr, x + 23, y);
        cairo_stroke(cr);
        text_at(cr, x + 26, y + 4, 11, 0, lab);
    }
    if (!q->sand && q->q_mag) {
        double ry = y0 + bh + 28;
        cairo_set_source_rgb(cr, river_rgb[0], river_rgb[1], river_rgb[2]);
        cairo_rectangle(cr, x, ry - 9, 18, 10);
        cairo_fill(cr);
        cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
        text_at(cr, x + 24, ry, 11, 0, "river");
        char lab[48];
        snprintf(lab, sizeof lab, "|q| > %.2g m2/s", q->river_q_m2_s);
        text_at(cr, x - 6, ry + 16, 9, 0, lab);
    }
}

/* A scale bar of a nice length near a fifth of the map's width. */
static void scale_bar(cairo_t *cr, const map_layers *m, double y)
{
    double len_m = rp_nice_number(0.2 * m->w * m->px_m, 1), len_px = len_m / m->px_m;
    double x = M_LEFT + m->w - len_px - 8;
    cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
    cairo_rectangle(cr, x, y - 6, len_px / 2, 6);
    cairo_fill(cr);
    cairo_rectangle(cr, x, y - 6, len_px, 6);
    cairo_set_line_width(cr, 1.0);
    cairo_stroke(cr);
    char lab[32];
    length_text(len_m, lab, sizeof lab);
    cairo_text_extents_t te;
    cairo_set_font_size(cr, 12);
    cairo_text_extents(cr, lab, &te);
    text_at(cr, x + len_px / 2 - te.width / 2, y + 12, 12, 0, lab);
}

static void decorate(cairo_surface_t *sf, const rp_quicklook *q, const map_layers *m)
{
    cairo_t *cr = cairo_create(sf);
    cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
    text_at(cr, M_LEFT, 26, 16, 1, q->title ? q->title : "");
    cairo_set_source_rgb(cr, 0.4, 0.4, 0.4);
    cairo_rectangle(cr, M_LEFT - 0.5, M_TOP - 0.5, m->w + 1, m->h + 1);
    cairo_set_line_width(cr, 1.0);
    cairo_stroke(cr);
    double yb = M_TOP + m->h + 24;
    cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
    text_at(cr, M_LEFT, yb, 13, 0, q->time_text ? q->time_text : "");
    scale_bar(cr, m, yb);
    colour_bar(cr, q, m);
    cairo_destroy(cr);
}

rp_status rp_quicklook_write(const char *path, const rp_quicklook *q, rp_error *err)
{
    if (!(q->ramp_top_m > 0.0))
        return rp_fail(err, RP_ERR_INTERNAL, "quicklook <%s>: ramp top %g m", path, q->ramp_top_m);
    gdal_scope sc;
    gdal_scope_begin(&sc);
    map_layers m = {0};
    const char *what = make_layers(q, &m);
    rp_status st = RP_OK;
    if (what) {
        st = rp_fail(err, what[0] == 'o' ? RP_ERR_INTERNAL : RP_ERR_OUTPUT,
                     "cannot draw the quicklook <%s>: %s: %s", path, what,
                     gdal_scope_why(&sc, "GDAL gave no reason"));
        goto done;
    }
    /* tall enough for the colour bar beside a flat map */
    int height = M_TOP + (m.h > 300 ? m.h : 300) + M_BOTTOM;
    cairo_surface_t *sf = cairo_image_surface_create(CAIRO_FORMAT_RGB24, M_LEFT + m.w + M_RIGHT,
                                                     height);
    if (cairo_surface_status(sf) != CAIRO_STATUS_SUCCESS) {
        st = rp_fail(err, RP_ERR_INTERNAL, "cannot draw the quicklook <%s>: %s", path,
                     cairo_status_to_string(cairo_surface_status(sf)));
        cairo_surface_destroy(sf);
        goto done;
    }
    cairo_t *bg = cairo_create(sf);
    cairo_set_source_rgb(bg, 1, 1, 1);
    cairo_paint(bg);
    cairo_destroy(bg);
    cairo_surface_flush(sf);
    paint_map(sf, q, &m);
    decorate(sf, q, &m);
    cairo_status_t cs = cairo_surface_write_to_png(sf, path);
    cairo_surface_destroy(sf);
    if (cs != CAIRO_STATUS_SUCCESS) {
        io_remove_partial(path);
        st = rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s", path, cairo_status_to_string(cs));
    }
done:
    layers_free(&m);
    gdal_scope_end();
    return st;
}
