/* scene_water.c - the shipped water scenes, run through build/repose with
 * each method and checked against their exact answers (docs/MATH.md section 2):
 * the bowl's level against the inverse of the discrete volume, the two
 * reservoirs' spill time and final levels, the plane's flux, flat lakes,
 * mass balance, and a long run ending on the priority-flood surface.
 * The exact answers are computed here from the DEM itself, never stored. */
#include <hdf5.h>
#include <setjmp.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include "repose/solve/fill.h"
#include "repose/core/pq.h"
#include "scene_util.h"

/* Level H with sum over cells in mask of (H - h0)^+ * area = v. */
static double level_for(const raster *dem, const uint8_t *mask, double v)
{
    const rp_grid *g = &dem->ref.g;
    double lo = -1e4, hi = 1e4, a = g->dx * g->dy;
    for (int it = 0; it < 200; it++) {
        double mid = 0.5 * (lo + hi), s = 0.0;
        for (size_t k = 0; k < rp_ncells(g); k++)
            if ((!mask || mask[k]) && mid > dem->v[k])
                s += (mid - dem->v[k]) * a;
        if (s < v) lo = mid; else hi = mid;
    }
    return 0.5 * (lo + hi);
}

/* depth snapshot t of series.h5 into grid order (the file is north-up). */
static int read_depth(const char *path, int t, int nx, int ny, double *out, int *nt)
{
    hid_t f = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (f < 0) return -1;
    hid_t ds = H5Dopen2(f, "depth", H5P_DEFAULT);
    hid_t sp = H5Dget_space(ds);
    hsize_t dims[3];
    H5Sget_simple_extent_dims(sp, dims, NULL);
    *nt = (int)dims[0];
    int rc = -1;
    if (t < (int)dims[0] && dims[1] == (hsize_t)ny && dims[2] == (hsize_t)nx) {
        hsize_t start[3] = {(hsize_t)t, 0, 0}, count[3] = {1, (hsize_t)ny, (hsize_t)nx};
        H5Sselect_hyperslab(sp, H5S_SELECT_SET, start, NULL, count, NULL);
        hid_t mem = H5Screate_simple(3, count, NULL);
        float *buf = malloc((size_t)nx * ny * sizeof *buf);
        if (H5Dread(ds, H5T_NATIVE_FLOAT, mem, sp, H5P_DEFAULT, buf) >= 0) {
            for (int r = 0; r < ny; r++)
                for (int i = 0; i < nx; i++)
                    out[(size_t)(ny - 1 - r) * nx + i] = buf[(size_t)r * nx + i];
            rc = 0;
        }
        free(buf);
        H5Sclose(mem);
    }
    H5Sclose(sp);
    H5Dclose(ds);
    H5Fclose(f);
    return rc;
}

static int setup(void **state) { (void)state; scene_setup_dir(); return 0; }
static int teardown(void **state) { (void)state; scene_cleanup_dir(); return 0; }

/* ---- the bowl ---- */
/* alg runs on coarser grids than direct (it iterates; docs/MATH.md 3.8): the
 * exact answers are computed from whatever DEM the test made. */
#define ALG_JOB_EXTRA "solver: {method: alg, max_iterations: 80}\n"

static const char *solver_line(const char *method)
{
    return !strcmp(method, "alg") ? ALG_JOB_EXTRA : "solver: {method: direct}\n";
}

/* A run's exit: 0, or for alg 12 exactly when a step did not converge
 * (its log then holds a warning naming it). */
static void assert_run_exit(const char *job, int rc, int expect_exact)
{
    char log[1200], cmd[1400];
    snprintf(log, sizeof log, "%s.log", job);
    snprintf(cmd, sizeof cmd, "grep -q 'did not converge' '%s'", log);
    int warned = system(cmd) == 0;
    if (expect_exact)
        assert_int_equal(rc, 0);
    else
        assert_int_equal(rc, warned ? 12 : 0);
}

static void bowl(const char *method, int expect_exact)
{
    const char *dem = make_dem("bowl", expect_exact ? 0 : 12);
    char out[1024];
    snprintf(out, sizeof out, "%s/bowl-%s", scene_dir, method);
    const char *job = write_job(method,
        "dem: %s\nboundary: closed\nsources:\n  - shape: uniform\n    rate_mm_per_h: 20\n"
        "time: {end: 12h, step: %s}\n%soutput: {dir: %s}\n", dem, expect_exact ? "1h" : "4h",
        solver_line(method), out);
    int rc = run_job(job);
    assert_run_exit(job, rc, expect_exact);
    raster d0, depth, surf;
    assert_int_equal(read_raster(dem, 1, &d0), 0);
    char p[1100];
    snprintf(p, sizeof p, "%s/depth.tif", out);
    assert_int_equal(read_raster(p, 1, &depth), 0);
    snprintf(p, sizeof p, "%s/surface.tif", out);
    assert_int_equal(read_raster(p, 1, &surf), 0);
    const rp_grid *g = &d0.ref.g;
    double vin = summary_num(out, "volumes.in_m3");
    double expect = 0.02 / 3600.0 * 12 * 3600.0 * g->nx * g->dx * g->ny * g->dy;
    assert_true(fabs(vin - expect) < 1e-9 * expect);
    double H = level_for(&d0, NULL, vin), hmin = 1e30, hmax = -1e30, dmax = 0;
    for (size_t k = 0; k < rp_ncells(g); k++)
        if (depth.v[k] > 1e-3) {
            hmin = fmin(hmin, surf.v[k]);
            hmax = fmax(hmax, surf.v[k]);
            dmax = fmax(dmax, depth.v[k]);
        }
    double lake_depth = H - 0.0; /* the bowl's floor is near 0 */
    int level_ok = fabs(hmax - H) <= 0.01 * lake_depth;
    int flat_ok = hmax - hmin <= 1e-3 * dmax;
    double merr = summary_num(out, "volumes.mass_error_max_abs");
    double notconv = summary_num(out, "iterations.steps_not_converged");
    print_message("bowl %s: level %.6f m, exact %.6f m (error %.2e of the depth), spread %.2e m, "
                  "max |mass error| %.2e, steps not converged %g\n",
                  method, hmax, H, fabs(hmax - H) / lake_depth, hmax - hmin, merr, notconv);
    if (expect_exact) {
        assert_true(level_ok);
        assert_true(flat_ok);
        assert_true(merr < 1e-9);
    } else {
        /* not exact: then the run must have said so */
        assert_true((level_ok && flat_ok) || notconv > 0);
    }
    free_raster(&d0);
    free_raster(&depth);
    free_raster(&surf);
}

static void test_bowl_direct(void **s) { (void)s; bowl("direct", 1); }
static void test_bowl_alg_exact_or_reported(void **s) { (void)s; bowl("alg", 0); }

/* ---- two reservoirs (the paper's Fig. 6) ---- */
typedef struct {
    double hs, va, vb;
    uint8_t *in_a, *in_b; /* cells of each basin below the sill */
} sill_info;

/* Flood from the lowest cell of basin A (x > x_split) until the flood
 * first pops a cell lower than its level: that level is the sill Hs, the
 * cells flooded so far are A.  B is the same from B's side. */
static void basin(const raster *d, double x_lo, double x_hi, uint8_t *in, double *hs, double *v)
{
    const rp_grid *g = &d->ref.g;
    size_t n = rp_ncells(g), s = 0;
    double best = 1e30;
    for (size_t k = 0; k < n; k++) {
        double x = rp_georef_x(&d->ref, (int)(k % g->nx));
        if (x > x_lo && x < x_hi && d->v[k] < best) { best = d->v[k]; s = k; }
    }
    uint8_t *seen = calloc(n, 1);
    size_t *members = malloc(n * sizeof *members), nm = 0;
    rp_pq q;
    rp_pq_init(&q);
    rp_pq_push(&q, d->v[s], s);
    seen[s] = 1;
    double level = d->v[s];
    while (!rp_pq_empty(&q)) {
        rp_pq_item it = rp_pq_pop(&q);
        if (it.key < level) break;
        level = it.key;
        members[nm++] = it.cell;
        int i = (int)(it.cell % g->nx), j = (int)(it.cell / g->nx);
        int di[4] = {1, -1, 0, 0}, dj[4] = {0, 0, 1, -1};
        for (int t = 0; t < 4; t++) {
            int a = i + di[t], b = j + dj[t];
            if (a < 0 || b < 0 || a >= g->nx || b >= g->ny) continue;
            size_t o = rp_idx(g, a, b);
            if (!seen[o]) { seen[o] = 1; rp_pq_push(&q, d->v[o], o); }
        }
    }
    *hs = level;
    *v = 0.0;
    for (size_t m = 0; m < nm; m++) {
        in[members[m]] = 1;
        *v += (level - d->v[members[m]]) * g->dx * g->dy;
    }
    rp_pq_free(&q);
    free(seen);
    free(members);
}

static void two_reservoirs(const char *method, int expect_exact)
{
    const char *dem = make_dem("two-reservoirs", expect_exact ? 0 : 30);
    const double Q = 10.0, dt = expect_exact ? 900.0 : 8 * 3600.0, tend = 48 * 3600.0;
    char out[1024];
    snprintf(out, sizeof out, "%s/two-%s", scene_dir, method);
    const char *job = write_job(method,
        "dem: %s\nboundary: closed\nsources:\n  - shape: disk\n    center: [405, 145]\n"
        "    radius_m: 0\n    discharge_m3_per_s: %g\ntime: {end: %g, step: %g, output_every: %g}\n"
        "%soutput: {dir: %s}\n", dem, Q, tend, dt, dt, solver_line(method), out);
    int rc = run_job(job);
    assert_run_exit(job, rc, expect_exact);
    raster d0;
    assert_int_equal(read_raster(dem, 1, &d0), 0);
    const rp_grid *g = &d0.ref.g;
    size_t n = rp_ncells(g);
    sill_info si;
    si.in_a = calloc(n, 1);
    si.in_b = calloc(n, 1);
    double hs_b;
    basin(&d0, 300.6, 1e9, si.in_a, &si.hs, &si.va);
    basin(&d0, -1e9, 300.6, si.in_b, &hs_b, &si.vb);
    assert_true(fabs(hs_b - si.hs) < 1e-9); /* one sill between them */
    double t1 = si.va / Q;
    /* the first snapshot with water west of the sill */
    char p[1100];
    snprintf(p, sizeof p, "%s/series.h5", out);
    double *depth = malloc(n * sizeof *depth);
    int nt = 0, first_b = -1, early_leak = 0;
    for (int t = 0;; t++) {
        if (read_depth(p, t, g->nx, g->ny, depth, &nt) != 0)
            break;
        double vb = 0.0;
        for (size_t k = 0; k < n; k++)
            if (rp_georef_x(&d0.ref, (int)(k % g->nx)) < 300.6)
                vb += depth[k] * g->dx * g->dy;
        double tt = (t + 1) * dt;
        if (vb > 0.0 && first_b < 0)
            first_b = t;
        /* a step that ends before t1 ends with A not yet full: B dry */
        if (vb > 0.0 && tt < t1 * (1.0 - 1e-9))
            early_leak = 1;
    }
    assert_int_equal(nt, (int)(tend / dt));
    double t_spill = (first_b + 1) * dt;
    /* the spill happens in the step that contains t1 */
    int spill_ok = first_b >= 0 && !early_leak && fabs(t_spill - t1) <= 0.05 * t1 &&
                   t_spill - dt < t1 + 1e-6;
    /* the end: one lake with V_A(H) + V_B(H) = Q t */
    raster surf;
    snprintf(p, sizeof p, "%s/surface.tif", out);
    assert_int_equal(read_raster(p, 1, &surf), 0);
    double H = level_for(&d0, NULL, Q * tend), worst = 0.0, floor_a = 1e30, floor_b = 1e30;
    for (size_t k = 0; k < n; k++) {
        if (si.in_a[k]) floor_a = fmin(floor_a, d0.v[k]);
        if (si.in_b[k]) floor_b = fmin(floor_b, d0.v[k]);
    }
    for (size_t k = 0; k < n; k++)
        if ((si.in_a[k] || si.in_b[k]) && surf.v[k] - d0.v[k] > 0)
            worst = fmax(worst, fabs(surf.v[k] - H));
    double depth_scale = H - fmin(floor_a, floor_b);
    int end_ok = H > si.hs && worst <= 0.01 * depth_scale;
    double notconv = summary_num(out, "iterations.steps_not_converged");
    print_message("two reservoirs %s: sill %.4f m, V_A %.6g m3, t1 = V_A/Q = %.1f s, first water "
                  "west of the sill in the step ending %.1f s (%s), final level exact %.4f m, worst "
                  "error %.2e of the depth, steps not converged %g\n",
                  method, si.hs, si.va, t1, t_spill, early_leak ? "EARLY" : "not before t1", H,
                  worst / depth_scale, notconv);
    if (expect_exact) {
        assert_true(spill_ok);
        assert_true(end_ok);
        assert_true(summary_num(out, "volumes.mass_error_max_abs") < 1e-9);
    } else if (!(spill_ok && end_ok)) {
        /* Not exact: the step where water first crossed the sill too
         * early (or, failing that, some step) must be flagged as not
         * converged in the log. */
        assert_true(notconv > 0);
        if (early_leak) {
            char pat[128], logp[1100];
            snprintf(pat, sizeof pat, "warning: step %d (", first_b + 1);
            snprintf(logp, sizeof logp, "%s.log", job);
            FILE *f = fopen(logp, "r");
            assert_non_null(f);
            char line[4096];
            int flagged = 0;
            while (fgets(line, sizeof line, f))
                flagged |= strstr(line, pat) != NULL && strstr(line, "did not converge") != NULL;
            fclose(f);
            print_message("two reservoirs %s: the first leaking step %d is %s\n", method,
                          first_b + 1, flagged ? "reported as not converged" : "NOT reported");
            assert_true(flagged);
        }
    }
    free(depth);
    free(si.in_a);
    free(si.in_b);
    free_raster(&d0);
    free_raster(&surf);
}

static void test_two_reservoirs_direct(void **s) { (void)s; two_reservoirs("direct", 1); }
static void test_two_reservoirs_alg_exact_or_reported(void **s) { (void)s; two_reservoirs("alg", 0); }

/* ---- the plane ---- */
static void plane(const char *method, int expect_exact)
{
    const char *dem = make_dem("plane", expect_exact ? 0 : 20);
    char out[1024];
    snprintf(out, sizeof out, "%s/plane-%s", scene_dir, method);
    const double w = 10e-3 / 3600.0;
    const char *job = write_job(method,
        "dem: %s\nboundary: open\nsources:\n  - shape: uniform\n    rate_mm_per_h: 10\n"
        "time: {end: 2h, step: 30min}\n%soutput: {dir: %s}\n", dem, solver_line(method), out);
    assert_run_exit(job, run_job(job), expect_exact);
    char p[1100];
    snprintf(p, sizeof p, "%s/flux.tif", out);
    raster fx, mag, depth;
    assert_int_equal(read_raster(p, 1, &fx), 0);
    assert_int_equal(read_raster(p, 3, &mag), 0);
    snprintf(p, sizeof p, "%s/depth.tif", out);
    assert_int_equal(read_raster(p, 1, &depth), 0);
    const rp_grid *g = &fx.ref.g;
    /* interior row: |q| at cell centre i = w dx (i - 1/2), the west column
     * being an outlet the water runs away from */
    int j = g->ny / 2;
    double worst = 0.0, dmax = 0.0;
    for (int i = 1; i < g->nx - 1; i++) {
        double exact = w * g->dx * (i - 0.5);
        worst = fmax(worst, fabs(mag.v[rp_idx(g, i, j)] - exact) / exact);
        assert_true(fx.v[rp_idx(g, i, j)] >= 0.0 || !expect_exact); /* east, downhill */
    }
    for (size_t k = 0; k < rp_ncells(g); k++)
        dmax = fmax(dmax, depth.v[k]);
    double vin = summary_num(out, "volumes.in_m3"), vout = summary_num(out, "volumes.out_m3");
    double lakes = summary_num(out, "lakes.count");
    double notconv = summary_num(out, "iterations.steps_not_converged");
    print_message("plane %s: worst relative |q| error along the row %.2e, out/in %.12f, max depth "
                  "%.3g m, lakes %g, steps not converged %g\n",
                  method, worst, vout / vin, dmax, lakes, notconv);
    /* direct: exact to the float32 raster (1e-5) and round-off; alg: to
     * what its own convergence test asks (mass residual 1e-4 of the
     * step's depth), so 1e-4 on the volumes and 1e-3 on the flux */
    int ok = expect_exact ? worst < 1e-5 && fabs(vout / vin - 1.0) < 1e-9 && lakes == 0
                          : worst < 1e-3 && fabs(vout / vin - 1.0) < 1e-4 && lakes == 0;
    if (expect_exact)
        assert_true(ok && dmax == 0.0);
    else
        assert_true(ok || notconv > 0);
    free_raster(&fx);
    free_raster(&mag);
    free_raster(&depth);
}

static void test_plane_direct(void **s) { (void)s; plane("direct", 1); }
static void test_plane_alg_exact_or_reported(void **s) { (void)s; plane("alg", 0); }

/* ---- a long storm ends on the priority-flood surface ---- */
static void test_long_run_ends_on_priority_flood(void **s)
{
    (void)s;
    const char *dem = make_dem("demo", 0);
    char out[1024];
    snprintf(out, sizeof out, "%s/flood", scene_dir);
    const char *job = write_job("flood",
        "dem: %s\nboundary: open\nsources:\n  - shape: uniform\n    rate_mm_per_h: 500\n"
        "time: {end: 48h, step: 2h}\nsolver: {method: direct}\noutput: {dir: %s}\n", dem, out);
    assert_int_equal(run_job(job), 0);
    raster d0, surf;
    assert_int_equal(read_raster(dem, 1, &d0), 0);
    char p[1100];
    snprintf(p, sizeof p, "%s/surface.tif", out);
    assert_int_equal(read_raster(p, 1, &surf), 0);
    rp_domain d;
    rp_error err;
    assert_int_equal(rp_domain_init(&d, &d0.ref.g, d0.v, d0.valid, 1, 1, &err), RP_OK);
    size_t n = rp_ncells(&d.g);
    double *filled = malloc(n * sizeof *filled), worst = 0.0, deepest = 0.0;
    assert_int_equal(rp_fill_water(&d, 4, filled, &err), RP_OK);
    int lakes = 0;
    for (size_t k = 0; k < n; k++) {
        /* the surface raster is float32 */
        worst = fmax(worst, fabs(surf.v[k] - (float)filled[k]));
        deepest = fmax(deepest, filled[k] - d.h0[k]);
        lakes += filled[k] > d.h0[k];
    }
    print_message("long storm: %d lake cells in the priority-flood fill, deepest %.3f m, worst "
                  "|surface - fill| %.2e m\n", lakes, deepest, worst);
    assert_true(lakes > 100);
    assert_true(worst < 1e-5);
    free(filled);
    rp_domain_free(&d);
    free_raster(&d0);
    free_raster(&surf);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bowl_direct),
        cmocka_unit_test(test_two_reservoirs_direct),
        cmocka_unit_test(test_plane_direct),
        cmocka_unit_test(test_long_run_ends_on_priority_flood),
        cmocka_unit_test(test_bowl_alg_exact_or_reported),
        cmocka_unit_test(test_two_reservoirs_alg_exact_or_reported),
        cmocka_unit_test(test_plane_alg_exact_or_reported),
    };
    if (getenv("SCENE_FILTER")) /* e.g. SCENE_FILTER='*direct*' */
        cmocka_set_test_filter(getenv("SCENE_FILTER"));
    return cmocka_run_group_tests_name("water scenes", tests, setup, teardown);
}
