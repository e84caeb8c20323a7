/* scene_water.c - the shipped water scenes, run through build/repose with
 * each method and checked against their exact answers (docs/MATH.md section 2)
 * after every step, from series.h5: the bowl's level against the inverse
 * of the discrete volume and its flatness, the two reservoirs' state (A
 * filling, then spilling over the sill into B, then one lake), the
 * plane's flux, the step's mass balance; and a long run ending on the
 * priority-flood surface.  The exact answers are computed here from the
 * DEM itself, never stored.
 *
 * Each step is judged on its own: direct must be right at every step; alg
 * must be right at every step its log does not report as not converged
 * (a reported step may be wrong: it said so).  A step that is wrong and
 * not reported fails the test, whatever the other steps did. */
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

/* Snapshot t of the field `name` (depth, flux_x, flux_y) of series.h5
 * into grid order (the file is north-up); *nt gets the snapshot count. */
static int read_field(const char *path, const char *name, int t, int nx, int ny, double *out,
                      int *nt)
{
    hid_t f = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (f < 0) return -1;
    hid_t ds = H5Dopen2(f, name, H5P_DEFAULT);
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

/* The per-step record `name` of series.h5 (volume_in, volume_stored,
 * volume_out, lake_count, ...): n values into v; returns how many the
 * file holds (-1 when unreadable). */
static int read_steps(const char *path, const char *name, double *v, int n)
{
    hid_t f = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (f < 0) return -1;
    hid_t ds = H5Dopen2(f, name, H5P_DEFAULT);
    hid_t sp = H5Dget_space(ds);
    hsize_t dim = 0;
    H5Sget_simple_extent_dims(sp, &dim, NULL);
    int rc = -1;
    if ((int)dim == n && H5Dread(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v) >= 0)
        rc = (int)dim;
    else if ((int)dim != n)
        rc = (int)dim; /* the caller's count check fails */
    H5Sclose(sp);
    H5Dclose(ds);
    H5Fclose(f);
    return rc;
}

/* The steps the run's log reports as not converged ("warning: step K (t =
 * ...) did not converge"): rep[K - 1] = 1.  Returns their count. */
static int read_reported(const char *log, int n, uint8_t *rep)
{
    memset(rep, 0, (size_t)n);
    FILE *f = fopen(log, "r");
    if (!f) return -1;
    char line[4096];
    int count = 0;
    while (fgets(line, sizeof line, f)) {
        const char *w = strstr(line, "warning: step ");
        long k;
        if (w && strstr(line, "did not converge") && sscanf(w, "warning: step %ld (", &k) == 1 &&
            k >= 1 && k <= n && !rep[k - 1]) {
            rep[k - 1] = 1;
            count++;
        }
    }
    fclose(f);
    return count;
}

/* A run's per-step records: the cumulative volumes (series.h5) and which
 * steps the log reported as not converged. */
typedef struct {
    int n;
    double *in, *stored, *out, *lakes;
    uint8_t *reported;
    int n_reported;
} steps;

static void read_run(const char *outdir, const char *job, int n, steps *st)
{
    char p[1100];
    st->n = n;
    st->in = calloc((size_t)n, sizeof(double));
    st->stored = calloc((size_t)n, sizeof(double));
    st->out = calloc((size_t)n, sizeof(double));
    st->lakes = calloc((size_t)n, sizeof(double));
    st->reported = calloc((size_t)n, 1);
    snprintf(p, sizeof p, "%s/series.h5", outdir);
    assert_int_equal(read_steps(p, "volume_in", st->in, n), n);
    assert_int_equal(read_steps(p, "volume_stored", st->stored, n), n);
    assert_int_equal(read_steps(p, "volume_out", st->out, n), n);
    assert_int_equal(read_steps(p, "lake_count", st->lakes, n), n);
    snprintf(p, sizeof p, "%s.log", job);
    st->n_reported = read_reported(p, n, st->reported);
    assert_true(st->n_reported >= 0);
    /* the summary counts the steps the log reported */
    assert_true(summary_num(outdir, "iterations.steps_not_converged") == st->n_reported);
}

/* A run's exit: 0, or for alg 12 exactly when a step did not converge
 * (its log then holds a warning naming it). */
static void assert_run_exit(const steps *st, int rc, int expect_exact)
{
    if (expect_exact)
        assert_int_equal(rc, 0);
    else
        assert_int_equal(rc, st->n_reported ? 12 : 0);
}

static void free_run(steps *st)
{
    free(st->in);
    free(st->stored);
    free(st->out);
    free(st->lakes);
    free(st->reported);
}

/* Step k's mass balance, relative to its input: (d in - d stored - d out) / d in. */
static double step_mass_error(const steps *st, int k)
{
    double din = st->in[k] - (k ? st->in[k - 1] : 0.0);
    double dst = st->stored[k] - (k ? st->stored[k - 1] : 0.0);
    double dout = st->out[k] - (k ? st->out[k - 1] : 0.0);
    return (din - dst - dout) / din;
}

/* The verdict on step k: exact methods must be right at every step and
 * report nothing; alg must be right at every step it does not report.  A
 * wrong step that the run reported counts as reported, not as wrong. */
typedef struct {
    int right, reported, silent_wrong;
} verdict;

static void judge(verdict *v, int expect_exact, int reported, int right)
{
    if (right && !reported)
        v->right++;
    else if (reported && !expect_exact)
        v->reported++;
    else
        v->silent_wrong++; /* wrong and not reported, or an exact method that reported */
}

static const char *word(int expect_exact, int reported, int right)
{
    if (reported)
        return expect_exact ? "REPORTED (an exact method)" : right ? "reported, right" : "reported";
    return right ? "right" : "WRONG, NOT REPORTED";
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

/* Tolerances.  direct: exact to the float32 series and round-off.  alg: to
 * what its convergence test promises for a converged step (alg.c section
 * 5): the step's volume error below 1e-4 of its input; levels to 1 % of
 * the lake depth and flat to 1e-3 of it, the flux to 1e-3. */
#define EXACT_MASS 1e-9
#define ALG_MASS 1e-4

/* Rain on a closed bowl: after every step one flat lake whose level H
 * holds the volume fallen so far (the inverse of the discrete volume). */
static void bowl(const char *method, int expect_exact)
{
    const char *dem = make_dem("bowl", expect_exact ? 0 : 12);
    char out[1024];
    snprintf(out, sizeof out, "%s/bowl-%s", scene_dir, method);
    const int nsteps = expect_exact ? 12 : 3;
    const char *job = write_job(strrchr(out, '/') + 1,
        "dem: %s\nboundary: closed\nsources:\n  - shape: uniform\n    rate_mm_per_h: 20\n"
        "time: {end: 12h, step: %s}\n%soutput: {dir: %s}\n", dem, expect_exact ? "1h" : "4h",
        solver_line(method), out);
    int rc = run_job(job);
    raster d0;
    assert_int_equal(read_raster(dem, 1, &d0), 0);
    const rp_grid *g = &d0.ref.g;
    size_t n = rp_ncells(g);
    double vin = summary_num(out, "volumes.in_m3");
    double expect = 0.02 / 3600.0 * 12 * 3600.0 * g->nx * g->dx * g->ny * g->dy;
    assert_true(fabs(vin - expect) < 1e-9 * expect);
    double floor_ = 1e30;
    for (size_t k = 0; k < n; k++)
        floor_ = fmin(floor_, d0.v[k]);
    steps st;
    read_run(out, job, nsteps, &st);
    assert_run_exit(&st, rc, expect_exact);
    char p[1100];
    snprintf(p, sizeof p, "%s/series.h5", out);
    double *depth = malloc(n * sizeof *depth);
    verdict v = {0, 0, 0};
    double w_level = 0.0, w_spread = 0.0, w_mass = 0.0; /* worst over unreported steps */
    for (int t = 0; t < nsteps; t++) {
        int nt = 0;
        assert_int_equal(read_field(p, "depth", t, g->nx, g->ny, depth, &nt), 0);
        assert_int_equal(nt, nsteps);
        double H = level_for(&d0, NULL, st.in[t]), hmin = 1e30, hmax = -1e30, dmax = 0;
        for (size_t k = 0; k < n; k++)
            if (depth[k] > 1e-3) {
                hmin = fmin(hmin, d0.v[k] + depth[k]);
                hmax = fmax(hmax, d0.v[k] + depth[k]);
                dmax = fmax(dmax, depth[k]);
            }
        double lake_depth = H - floor_, merr = step_mass_error(&st, t);
        int right = fabs(hmax - H) <= (expect_exact ? 1e-6 : 0.01) * lake_depth &&
                    hmax - hmin <= (expect_exact ? 1e-6 : 1e-3) * dmax &&
                    fabs(merr) <= (expect_exact ? EXACT_MASS : ALG_MASS);
        judge(&v, expect_exact, st.reported[t], right);
        if (!st.reported[t]) {
            w_level = fmax(w_level, fabs(hmax - H) / lake_depth);
            w_spread = fmax(w_spread, (hmax - hmin) / dmax);
            w_mass = fmax(w_mass, fabs(merr));
        }
        if (!expect_exact || !right || st.reported[t])
            print_message("bowl %s step %d: level %.6f m, exact %.6f m (error %.2e of the depth), "
                      "spread %.2e of the depth, step mass error %.2e: %s\n",
                      method, t + 1, hmax, H, fabs(hmax - H) / lake_depth, (hmax - hmin) / dmax,
                      merr, word(expect_exact, st.reported[t], right));
    }
    print_message("bowl %s: %d steps right, %d reported, %d wrong and not reported; over the "
                  "steps not reported: level error up to %.2e of the depth, spread %.2e, step "
                  "mass error %.2e\n", method, v.right, v.reported, v.silent_wrong, w_level,
                  w_spread, w_mass);
    /* the depth raster is the last snapshot */
    raster last;
    snprintf(p, sizeof p, "%s/depth.tif", out);
    assert_int_equal(read_raster(p, 1, &last), 0);
    double dd = 0.0;
    for (size_t k = 0; k < n; k++)
        dd = fmax(dd, fabs(last.v[k] - depth[k]));
    assert_true(dd == 0.0);
    free_raster(&last);
    assert_int_equal(v.silent_wrong, 0);
    if (expect_exact)
        assert_true(summary_num(out, "volumes.mass_error_max_abs") < 1e-9);
    free(depth);
    free_run(&st);
    free_raster(&d0);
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

/* The exact state after volume V has come from the source in A: A fills
 * to level_A(V) until it holds V_A (its level reaches the sill Hs); then
 * A stays at Hs and B fills with the rest, to level_B(V - V_A); once B
 * too is full, one lake over both at level(V).  Returns the expected
 * surface of cell k. */
static double two_exact(const raster *d, const sill_info *si, double V, double HA, double HB,
                        double Hall, size_t k)
{
    double h0 = d->v[k];
    if (V > si->va + si->vb)
        return fmax(h0, Hall);
    if (si->in_a[k])
        return fmax(h0, HA);
    if (si->in_b[k] && V > si->va)
        return fmax(h0, HB);
    return h0;
}

static void two_reservoirs(const char *method, int expect_exact)
{
    const char *dem = make_dem("two-reservoirs", expect_exact ? 0 : 30);
    const double Q = 10.0, dt = expect_exact ? 900.0 : 8 * 3600.0, tend = 48 * 3600.0;
    const int nsteps = (int)(tend / dt);
    char out[1024];
    snprintf(out, sizeof out, "%s/two-%s", scene_dir, method);
    const char *job = write_job(strrchr(out, '/') + 1,
        "dem: %s\nboundary: closed\nsources:\n  - shape: disk\n    center: [405, 145]\n"
        "    radius_m: 0\n    discharge_m3_per_s: %g\ntime: {end: %g, step: %g, output_every: %g}\n"
        "%soutput: {dir: %s}\n", dem, Q, tend, dt, dt, solver_line(method), out);
    int rc = run_job(job);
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
    steps st;
    read_run(out, job, nsteps, &st);
    assert_run_exit(&st, rc, expect_exact);
    char p[1100];
    snprintf(p, sizeof p, "%s/series.h5", out);
    double *depth = malloc(n * sizeof *depth);
    int first_b = -1, early_leak = 0;
    double worst_all = 0.0, w_mass = 0.0; /* worst over unreported steps */
    verdict v = {0, 0, 0};
    for (int t = 0; t < nsteps; t++) {
        int nt = 0;
        assert_int_equal(read_field(p, "depth", t, g->nx, g->ny, depth, &nt), 0);
        assert_int_equal(nt, nsteps);
        double V = Q * (t + 1) * dt;
        assert_true(fabs(st.in[t] - V) <= 1e-9 * V);
        double HA = level_for(&d0, si.in_a, fmin(V, si.va));
        double HB = level_for(&d0, si.in_b, fmax(V - si.va, 0.0));
        double Hall = level_for(&d0, NULL, V);
        double worst = 0.0, scale = 0.0, vb = 0.0;
        for (size_t k = 0; k < n; k++) {
            double e = two_exact(&d0, &si, V, HA, HB, Hall, k);
            scale = fmax(scale, e - d0.v[k]);
            worst = fmax(worst, fabs(d0.v[k] + depth[k] - e));
            if (rp_georef_x(&d0.ref, (int)(k % g->nx)) < 300.6)
                vb += depth[k] * g->dx * g->dy;
        }
        if (vb > 0.0 && first_b < 0)
            first_b = t;
        /* a step that ends before t1 ends with A not yet full: B dry */
        int leak = vb > 0.0 && V < si.va * (1.0 - 1e-9);
        /* a step that ends after t1 has water beyond the sill */
        int late = vb == 0.0 && V > si.va * (1.0 + 1e-9);
        early_leak |= leak;
        double merr = step_mass_error(&st, t);
        int right = !leak && !late && worst <= (expect_exact ? 1e-5 : 0.01) * scale &&
                    fabs(merr) <= (expect_exact ? EXACT_MASS : ALG_MASS);
        judge(&v, expect_exact, st.reported[t], right);
        if (!st.reported[t]) {
            worst_all = fmax(worst_all, worst / scale);
            w_mass = fmax(w_mass, fabs(merr));
        }
        if (!expect_exact || !right || st.reported[t])
            print_message("two reservoirs %s step %d (t = %.0f s, V %s V_A): worst surface error %.2e "
                      "of the depth%s%s, step mass error %.2e: %s\n",
                      method, t + 1, (t + 1) * dt, V < si.va ? "<" : ">", worst / scale,
                      leak ? ", water beyond the sill before t1" : "",
                      late ? ", no water beyond the sill after t1" : "", merr,
                      word(expect_exact, st.reported[t], right));
    }
    print_message("two reservoirs %s: sill %.4f m, V_A %.6g m3, t1 = V_A/Q = %.1f s, first water "
                  "west of the sill in the step ending %.1f s (%s); %d steps right, %d "
                  "reported, %d wrong and not reported; over the steps not reported: surface "
                  "error up to %.2e of the depth, step mass error %.2e\n",
                  method, si.hs, si.va, t1, (first_b + 1) * dt,
                  early_leak ? "EARLY" : "not before t1", v.right, v.reported, v.silent_wrong,
                  worst_all, w_mass);
    assert_int_equal(v.silent_wrong, 0);
    if (expect_exact)
        assert_true(summary_num(out, "volumes.mass_error_max_abs") < 1e-9);
    free(depth);
    free_run(&st);
    free(si.in_a);
    free(si.in_b);
    free_raster(&d0);
}

static void test_two_reservoirs_direct(void **s) { (void)s; two_reservoirs("direct", 1); }
static void test_two_reservoirs_alg_exact_or_reported(void **s) { (void)s; two_reservoirs("alg", 0); }

/* ---- the plane ---- */
/* Rain on a plane with open edges: no lake, what falls in a step leaves
 * in it, and |q| at cell centre i of a row = w dx (i - 1/2) (the west
 * column being the outlet the water runs to), at every step. */
static void plane(const char *method, int expect_exact)
{
    const char *dem = make_dem("plane", expect_exact ? 0 : 20);
    char out[1024];
    snprintf(out, sizeof out, "%s/plane-%s", scene_dir, method);
    const double w = 10e-3 / 3600.0;
    const int nsteps = 4;
    const char *job = write_job(strrchr(out, '/') + 1,
        "dem: %s\nboundary: open\nsources:\n  - shape: uniform\n    rate_mm_per_h: 10\n"
        "time: {end: 2h, step: 30min}\n%soutput: {dir: %s}\n", dem, solver_line(method), out);
    int rc = run_job(job);
    raster d0;
    assert_int_equal(read_raster(dem, 1, &d0), 0);
    const rp_grid *g = &d0.ref.g;
    size_t n = rp_ncells(g);
    steps st;
    read_run(out, job, nsteps, &st);
    assert_run_exit(&st, rc, expect_exact);
    char p[1100];
    snprintf(p, sizeof p, "%s/series.h5", out);
    double *fx = malloc(n * sizeof *fx), *fy = malloc(n * sizeof *fy), *depth = malloc(n * sizeof *depth);
    verdict v = {0, 0, 0};
    double w_q = 0.0, w_mass = 0.0; /* worst over unreported steps */
    int j = g->ny / 2;
    for (int t = 0; t < nsteps; t++) {
        int nt = 0;
        assert_int_equal(read_field(p, "flux_x", t, g->nx, g->ny, fx, &nt), 0);
        assert_int_equal(read_field(p, "flux_y", t, g->nx, g->ny, fy, &nt), 0);
        assert_int_equal(read_field(p, "depth", t, g->nx, g->ny, depth, &nt), 0);
        assert_int_equal(nt, nsteps);
        double worst = 0.0, dmax = 0.0;
        int upstream = 0;
        for (int i = 1; i < g->nx - 1; i++) {
            double exact = w * g->dx * (i - 0.5);
            size_t k = rp_idx(g, i, j);
            worst = fmax(worst, fabs(hypot(fx[k], fy[k]) - exact) / exact);
            upstream += fx[k] < 0.0; /* east, downhill */
        }
        for (size_t k = 0; k < n; k++)
            dmax = fmax(dmax, depth[k]);
        double merr = step_mass_error(&st, t);
        /* direct: exact to the float32 series (1e-5) and round-off, and
         * no water stands anywhere; alg: to what its convergence test asks */
        int right = expect_exact
                        ? worst < 1e-5 && fabs(merr) < EXACT_MASS && st.lakes[t] == 0 &&
                              dmax == 0.0 && upstream == 0
                        : worst < 1e-3 && fabs(merr) < ALG_MASS && st.lakes[t] == 0;
        judge(&v, expect_exact, st.reported[t], right);
        if (!st.reported[t]) {
            w_q = fmax(w_q, worst);
            w_mass = fmax(w_mass, fabs(merr));
        }
        if (!expect_exact || !right || st.reported[t])
            print_message("plane %s step %d: worst relative |q| error along the row %.2e, step out/in "
                      "- 1 = %.2e (mass error %.2e), max depth %.3g m, lakes %g: %s\n",
                      method, t + 1, worst,
                      (st.out[t] - (t ? st.out[t - 1] : 0.0)) /
                              (st.in[t] - (t ? st.in[t - 1] : 0.0)) - 1.0,
                      merr, dmax, st.lakes[t], word(expect_exact, st.reported[t], right));
    }
    double vin = summary_num(out, "volumes.in_m3"), vout = summary_num(out, "volumes.out_m3");
    print_message("plane %s: out/in over the run %.12f; %d steps right, %d reported, %d wrong and "
                  "not reported; over the steps not reported: |q| error up to %.2e, step mass "
                  "error %.2e\n", method, vout / vin, v.right, v.reported, v.silent_wrong, w_q,
                  w_mass);
    /* the flux raster is the last snapshot (float32 both) */
    raster mag;
    snprintf(p, sizeof p, "%s/flux.tif", out);
    assert_int_equal(read_raster(p, 3, &mag), 0);
    for (size_t k = 0; k < n; k++)
        if (mag.valid[k])
            assert_true(fabs(mag.v[k] - hypot(fx[k], fy[k])) <= 1e-6 * fabs(mag.v[k]) + 1e-12);
    free_raster(&mag);
    assert_int_equal(v.silent_wrong, 0);
    if (expect_exact)
        assert_true(fabs(vout / vin - 1.0) < 1e-9);
    free(fx);
    free(fy);
    free(depth);
    free_run(&st);
    free_raster(&d0);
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
        scene_long_test(test_two_reservoirs_alg_exact_or_reported), /* 35 s */
        cmocka_unit_test(test_plane_alg_exact_or_reported),
    };
    if (getenv("SCENE_FILTER")) /* e.g. SCENE_FILTER='*direct*' */
        cmocka_set_test_filter(getenv("SCENE_FILTER"));
    return cmocka_run_group_tests_name("water scenes", tests, setup, teardown);
}
