/* test_job.c - the job-file module: defaults, every duration form, every
 * class of error with its FILE:LINE:COL and key path, hostile documents
 * (billion laughs, deep nesting, long strings, binary junk), warnings,
 * relative paths, the round trip rp_job_to_yaml -> rp_job_load, DEM lists
 * and glob patterns, tiles, and --set overrides.
 * Job files are written under a mkdtemp folder (test_util.h), removed at
 * the end.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "repose/job/job.h"
#include "test_util.h"


/* ---- helpers ---- */

#define assert_has(hay, needle) do {                                        \
        const char *hay_ = (hay), *needle_ = (needle);                      \
        if (!strstr(hay_, needle_))                                         \
            fail_msg("expected <%s> in\n    <%s>", needle_, hay_);          \
    } while (0)

static void write_bytes(const char *path, const char *bytes, size_t n)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(bytes, 1, n, f), n);
    assert_int_equal(fclose(f), 0);
}

/* tu_dir/name, created with text; path receives its name. */
static void job_file(char *path, size_t size, const char *name, const char *text)
{
    snprintf(path, size, "%s/%s", tu_dir, name);
    write_bytes(path, text, strlen(text));
}

static rp_status load_text(const char *text, rp_job *job, rp_error *err)
{
    char path[PATH_MAX];
    job_file(path, sizeof path, "job.yaml", text);
    return rp_job_load(path, job, err);
}

static void load_ok(const char *text, rp_job *job)
{
    rp_error err = {RP_OK, ""};
    rp_status st = load_text(text, job, &err);
    if (st != RP_OK)
        fail_msg("load failed (%d): %s\n--- job ---\n%s", st, err.msg, text);
}

/* Load text, expect status code and every NULL-terminated needle in the
 * message. */
static void expect_error(const char *text, rp_status code, ...)
{
    rp_job job;
    rp_error err = {RP_OK, ""};
    rp_status st = load_text(text, &job, &err);
    if (st != code)
        fail_msg("status %d, wanted %d; message <%s>\n--- job ---\n%s", st, code, err.msg, text);
    va_list ap;
    va_start(ap, code);
    for (const char *needle = va_arg(ap, const char *); needle;
         needle = va_arg(ap, const char *))
        assert_has(err.msg, needle);
    va_end(ap);
    rp_job_free(&job);
}

static char *in_tmp(const char *name)
{
    static char buf[PATH_MAX];
    snprintf(buf, sizeof buf, "%s/%s", tu_dir, name);
    return buf;
}

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* "Refused quickly": a few ms natively, well under this under valgrind;
 * expanding the aliases or scanning the nesting unbounded takes minutes. */
#define QUICK_S 10.0

#define BASE "dem: bowl.tif\ntime:\n  end: 1h\n" /* 3 lines */

/* ---- defaults ---- */

static void test_defaults_filled(void **state)
{
    (void)state;
    rp_job job;
    load_ok("dem: bowl.tif\ntime:\n  end: 1h\n", &job);
    assert_string_equal(job.job_dir, tu_dir);
    assert_string_equal(job.dem, in_tmp("bowl.tif"));
    assert_int_equal(job.band, 1);
    assert_int_equal(job.material, RP_MATERIAL_WATER);
    assert_true(job.repose_angle_deg == 0.0);
    assert_int_equal(job.boundary, RP_BOUNDARY_OPEN);
    assert_int_equal(job.nodata, RP_NODATA_OUTLET);
    assert_int_equal(job.n_sources, 0);
    assert_true(job.end_s == 3600.0);
    assert_true(job.step_s == 360.0);          /* end / 10 */
    assert_true(job.output_every_s == 360.0);  /* = step */
    assert_int_equal(job.solver.method, RP_METHOD_AUTO);
    assert_true(job.solver.r1 == 4.0 && job.solver.r2 == 4.0 && job.solver.r3 == 4.0);
    assert_true(job.solver.r4 == 0.075);
    assert_true(job.solver.theta == 1.0);
    assert_true(job.solver.omega == 1.4);
    assert_true(job.solver.tolerance == 1e-3);
    assert_true(job.solver.flat_threshold_m == RP_FLAT_THRESHOLD_DEFAULT_M);
    assert_int_equal(job.solver.max_iterations, 300);
    assert_int_equal(job.solver.fail_on_no_convergence, 0);
    assert_string_equal(job.output_dir, in_tmp("out"));
    assert_true(job.lake_threshold_m == 1e-3);
    assert_int_equal(job.rasters, RP_RASTER_ALL);
    assert_string_equal(job.format, "GTiff");
    assert_int_equal(job.n_warnings, 0);
    rp_job_free(&job);
}

static void test_empty_sections_take_defaults(void **state)
{
    (void)state;
    rp_job job;
    load_ok(BASE "solver:\n  # r1: 4\noutput:\nsources:\n", &job);
    assert_true(job.solver.r1 == 4.0);
    assert_int_equal(job.rasters, RP_RASTER_ALL);
    assert_int_equal(job.n_sources, 0);
    rp_job_free(&job);

    load_ok(BASE "sources: []\noutput:\n  rasters: []\n", &job);
    assert_int_equal(job.n_sources, 0);
    assert_int_equal(job.rasters, 0);
    rp_job_free(&job);
}

static void test_finish_in_code(void **state)
{
    (void)state;
    rp_job job;
    rp_error err = {RP_OK, ""};
    rp_job_defaults(&job);
    job.dem = strdup("x.tif");
    job.end_s = 100.0;
    assert_int_equal(rp_job_finish(&job, &err), RP_OK);
    assert_true(job.step_s == 10.0);
    assert_true(job.output_every_s == 10.0);
    assert_string_equal(job.output_dir, "out");
    assert_string_equal(job.format, "GTiff");
    job.step_s = 200.0;
    assert_int_equal(rp_job_finish(&job, &err), RP_ERR_JOB);
    assert_has(err.msg, "time.step: 200 s is longer than time.end (100 s)");
    job.step_s = 10.0;
    job.material = RP_MATERIAL_SAND;
    assert_int_equal(rp_job_finish(&job, &err), RP_ERR_JOB);
    assert_has(err.msg, "repose_angle_deg");
    rp_job_free(&job);
    assert_null(job.dem); /* rp_job_free leaves a default job */
    rp_job_free(&job);    /* and freeing it again is harmless */
}

static void test_names(void **state)
{
    (void)state;
    assert_string_equal(rp_method_name(RP_METHOD_AUTO), "auto");
    assert_string_equal(rp_method_name(RP_METHOD_DIRECT), "direct");
    assert_string_equal(rp_method_name(RP_METHOD_ALG), "alg");
    assert_string_equal(rp_shape_name(RP_SHAPE_UNIFORM), "uniform");
    assert_string_equal(rp_shape_name(RP_SHAPE_DISK), "disk");
    assert_string_equal(rp_shape_name(RP_SHAPE_RING), "ring");
    assert_string_equal(rp_shape_name(RP_SHAPE_RASTER), "raster");
    assert_string_equal(rp_shape_name((rp_shape)42), "unknown");
}

/* ---- durations ---- */

static void test_duration_forms(void **state)
{
    (void)state;
    static const struct { const char *text; double s; } forms[] = {
        {"3600", 3600.0}, {"90s", 90.0}, {"10min", 600.0}, {"6h", 21600.0},
        {"2d", 172800.0}, {"1.5h", 5400.0}, {"30 s", 30.0}, {"\"2 min\"", 120.0},
        {"'90s'", 90.0}, {"1e3", 1000.0}, {"0.5d", 43200.0}, {"2.5", 2.5},
        {"1e1min", 600.0}, {".5h", 1800.0},
    };
    for (size_t k = 0; k < sizeof forms / sizeof *forms; k++) {
        char text[256];
        rp_job job;
        snprintf(text, sizeof text, "dem: a.tif\ntime:\n  end: %s\n  step: %s\n"
                 "  output_every: %s\nsources:\n  - {shape: uniform, rate_m_per_s: 1,"
                 " start: %s, end: %s}\n", forms[k].text, forms[k].text, forms[k].text,
                 "0", forms[k].text);
        load_ok(text, &job);
        if (job.end_s != forms[k].s || job.step_s != forms[k].s
            || job.output_every_s != forms[k].s || job.sources[0].end_s != forms[k].s)
            fail_msg("%s read as %.17g s, wanted %.17g", forms[k].text, job.end_s, forms[k].s);
        rp_job_free(&job);
    }
}

static void test_duration_errors(void **state)
{
    (void)state;
    expect_error("dem: a.tif\ntime:\n  end: 10 ms\n", RP_ERR_JOB,
                 ":3:8: time.end: bad duration <10 ms>", "s, min, h, d", NULL);
    expect_error("dem: a.tif\ntime:\n  end: 10 minutes\n", RP_ERR_JOB,
                 ":3:8: time.end: bad duration <10 minutes>", NULL);
    expect_error("dem: a.tif\ntime:\n  end: h\n", RP_ERR_JOB,
                 ":3:8: time.end: bad duration <h>", NULL);
    expect_error("dem: a.tif\ntime:\n  end: \"90\"\n", RP_ERR_JOB,
                 ":3:8: time.end: bad duration <90>", NULL);
    expect_error("dem: a.tif\ntime:\n  end: 1h\n  step: -5min\n", RP_ERR_JOB,
                 ":4:9: time.step: must be a duration > 0, got <-5min>", NULL);
    expect_error("dem: a.tif\ntime:\n  end: 0\n", RP_ERR_JOB,
                 ":3:8: time.end: must be a duration > 0", NULL);
    expect_error("dem: a.tif\ntime:\n  end: .inf\n", RP_ERR_JOB,
                 ":3:8: time.end: <.inf> must be finite", NULL);
    expect_error("dem: a.tif\ntime:\n  end: 1e999s\n", RP_ERR_JOB,
                 ":3:8: time.end: <1e999s> must be finite", NULL);
    expect_error("dem: a.tif\ntime:\n  end: [1, h]\n", RP_ERR_JOB,
                 ":3:8: time.end: expected a duration, got a list", NULL);
    expect_error(BASE "sources:\n  - {shape: uniform, rate_m_per_s: 1, start: 1h, end: 10min}\n",
                 RP_ERR_JOB, ":5:46: sources[0].start: 3600 s must be before sources[0].end (600 s)", NULL);
}

/* ---- errors: keys ---- */

static void test_unknown_key_suggestion(void **state)
{
    (void)state;
    expect_error("dem: a.tif\ntime: {end: 1h}\nsolvr:\n  r1: 4\n", RP_ERR_JOB,
                 "job.yaml:3:1: unknown key <solvr> (did you mean <solver>?)", NULL);
    expect_error("dem: a.tif\ntime: {end: 1h}\nsolver:\n  metod: alg\n", RP_ERR_JOB,
                 ":4:3: solver: unknown key <metod> (did you mean <method>?)", NULL);
    expect_error("dem: a.tif\ntime: {end: 1h}\nrepose_angle: 30\n", RP_ERR_JOB,
                 ":3:1: unknown key <repose_angle> (did you mean <repose_angle_deg>?)", NULL);
    expect_error("dem: a.tif\ntime: {end: 1h}\nzzzzzz: 1\n", RP_ERR_JOB,
                 ":3:1: unknown key <zzzzzz> (valid keys here: dem, band,", NULL);
    expect_error("dem: a.tif\ntime: {end: 1h, stpe: 1min}\n", RP_ERR_JOB,
                 ":2:17: time: unknown key <stpe> (did you mean <step>?)", NULL);
    expect_error(BASE "sources:\n  - shape: disk\n    radius: 3\n", RP_ERR_JOB,
                 ":6:5: sources[0]: unknown key <radius> (did you mean <radius_m>?)", NULL);
    expect_error(BASE "material: snad\n", RP_ERR_JOB,
                 ":4:11: material: must be one of water, sand, got <snad> (did you mean <sand>?)",
                 NULL);
    expect_error(BASE "solver: {method: direkt}\n", RP_ERR_JOB,
                 ":4:18: solver.method: must be one of auto, direct, alg, got <direkt> "
                 "(did you mean <direct>?)", NULL);
}

static void test_duplicate_key(void **state)
{
    (void)state;
    expect_error("dem: a.tif\ntime: {end: 1h}\ndem: b.tif\n", RP_ERR_JOB,
                 ":3:1: duplicate key <dem> (first given at line 1)", NULL);
    expect_error(BASE "solver:\n  r1: 4\n  r1: 5\n", RP_ERR_JOB,
                 ":6:3: solver: duplicate key <r1> (first given at line 5)", NULL);
}

static void test_missing_required(void **state)
{
    (void)state;
    expect_error("time:\n  end: 1h\n", RP_ERR_JOB, ":1:1: missing required key <dem>", NULL);
    expect_error("# a job\n\ndem: a.tif\ntime:\n  step: 1min\n", RP_ERR_JOB,
                 ":5:3: time: missing required key <end>", NULL);
    expect_error("dem: a.tif\n", RP_ERR_JOB, ":1:1: missing required key <time>", NULL);
    expect_error(BASE "sources:\n  - shape: disk\n    rate_m_per_s: 1\n    center: [0, 0]\n",
                 RP_ERR_JOB, ":5:5: sources[0]: missing required key <radius_m> for shape <disk>",
                 NULL);
    expect_error(BASE "sources:\n  - rate_m_per_s: 1\n", RP_ERR_JOB,
                 ":5:5: sources[0]: missing required key <shape>", NULL);
    expect_error(BASE "sources:\n  - shape: uniform\n", RP_ERR_JOB,
                 ":5:5: sources[0]: missing the intensity", NULL);
    expect_error(BASE "sources:\n  - shape: raster\n", RP_ERR_JOB,
                 ":5:5: sources[0]: missing required key <path> for shape <raster>", NULL);
}

/* ---- errors: types and values ---- */

static void test_type_errors(void **state)
{
    (void)state;
    expect_error(BASE "solver:\n  r1: {a: 1}\n", RP_ERR_JOB,
                 ":5:7: solver.r1: expected a number, got a mapping", NULL);
    expect_error(BASE "solver:\n  r1: abc\n", RP_ERR_JOB,
                 ":5:7: solver.r1: expected a number, got <abc>", NULL);
    expect_error(BASE "solver:\n  r1: \"5\"\n", RP_ERR_JOB,
                 ":5:7: solver.r1: expected a number, got the quoted string <5>", NULL);
    expect_error(BASE "solver:\n  tolerance: yes\n", RP_ERR_JOB,
                 ":5:14: solver.tolerance: expected a number, got <yes>", NULL);
    expect_error(BASE "solver:\n  r1:\n", RP_ERR_JOB,
                 "solver.r1: expected a number, got an empty value", NULL);
    expect_error(BASE "band: 1.5\n", RP_ERR_JOB, ":4:7: band: expected an integer, got <1.5>", NULL);
    expect_error(BASE "band: 010\n", RP_ERR_JOB, ":4:7: band: <010>: a number must not start with 0",
                 NULL);
    expect_error(BASE "solver: {max_iterations: 0x10}\n", RP_ERR_JOB,
                 "solver.max_iterations: expected a number, got <0x10>", NULL);
    expect_error(BASE "solver: {max_iterations: 1e12}\n", RP_ERR_JOB,
                 "solver.max_iterations: <1e12> is out of the range of an integer", NULL);
    expect_error(BASE "solver:\n  r2: .inf\n", RP_ERR_JOB, ":5:7: solver.r2: <.inf> must be finite",
                 NULL);
    expect_error(BASE "solver:\n  r2: -.Inf\n", RP_ERR_JOB, "solver.r2: <-.Inf> must be finite",
                 NULL);
    expect_error(BASE "solver:\n  r2: .nan\n", RP_ERR_JOB, "solver.r2: <.nan> must be finite", NULL);
    expect_error(BASE "solver:\n  r2: nan\n", RP_ERR_JOB, "solver.r2: expected a number, got <nan>",
                 NULL);
    expect_error(BASE "solver:\n  r2: 1e400\n", RP_ERR_JOB, "solver.r2: <1e400> must be finite", NULL);
    expect_error(BASE "solver: [1, 2]\n", RP_ERR_JOB,
                 ":4:9: solver: expected a mapping (keys such as <method>), got a list", NULL);
    expect_error("dem: [a, [b]]\ntime: {end: 1h}\n", RP_ERR_JOB,
                 ":1:10: dem[1]: expected a string, got a list", NULL);
    expect_error("dem: {a: 1}\ntime: {end: 1h}\n", RP_ERR_JOB,
                 ":1:6: dem: expected a DEM name, a glob pattern or a list of them, got a mapping",
                 NULL);
    expect_error("dem: []\ntime: {end: 1h}\n", RP_ERR_JOB,
                 ":1:6: dem: the list is empty: name at least one DEM", NULL);
    expect_error("dem: \"\"\ntime: {end: 1h}\n", RP_ERR_JOB, ":1:6: dem: must not be empty", NULL);
    expect_error(BASE "output:\n  rasters: depth\n", RP_ERR_JOB,
                 ":5:12: output.rasters: expected a list of depth, surface, flux, lakes", NULL);
    expect_error(BASE "output:\n  rasters:\n", RP_ERR_JOB,
                 "output.rasters: expected a list", "write [] for none", NULL);
    expect_error(BASE "output:\n  rasters: [depth, dpth]\n", RP_ERR_JOB,
                 ":5:20: output.rasters[1]: must be one of depth, surface, flux, lakes, got <dpth> "
                 "(did you mean <depth>?)", NULL);
    expect_error(BASE "? [a, b]\n: 1\n", RP_ERR_JOB, ":4:3: a key must be a name, got a list", NULL);
    expect_error(BASE "sources: {shape: uniform}\n", RP_ERR_JOB,
                 ":4:10: sources: expected a list of sources, got a mapping", NULL);
    expect_error(BASE "sources:\n  - uniform\n", RP_ERR_JOB,
                 ":5:5: sources[0]: expected a mapping with <shape> and its keys, got <uniform>", NULL);
}

static void test_impossible_values(void **state)
{
    (void)state;
    expect_error(BASE "solver:\n  theta: 2.5\n", RP_ERR_JOB,
                 ":5:10: solver.theta: must be in (0, 2], got <2.5>", NULL);
    expect_error(BASE "solver:\n  omega: 0\n", RP_ERR_JOB,
                 ":5:10: solver.omega: must be in (0, 2), got <0>", NULL);
    expect_error(BASE "solver:\n  r1: -1\n", RP_ERR_JOB, ":5:7: solver.r1: must be > 0, got <-1>", NULL);
    expect_error(BASE "solver:\n  r4: 0\n", RP_ERR_JOB, ":5:7: solver.r4: must be > 0, got <0>", NULL);
    expect_error(BASE "solver:\n  tolerance: 0\n", RP_ERR_JOB,
                 ":5:14: solver.tolerance: must be > 0, got <0>", NULL);
    expect_error(BASE "solver:\n  max_iterations: 0\n", RP_ERR_JOB,
                 ":5:19: solver.max_iterations: must be >= 1, got <0>", NULL);
    expect_error(BASE "band: 0\n", RP_ERR_JOB, ":4:7: band: must be >= 1", NULL);
    expect_error(BASE "output:\n  lake_threshold_m: -1e-3\n", RP_ERR_JOB,
                 ":5:21: output.lake_threshold_m: must be >= 0, got <-1e-3>", NULL);
    expect_error(BASE "solver:\n  flat_threshold_m: 0\n", RP_ERR_JOB,
                 ":5:21: solver.flat_threshold_m: must be > 0, got <0>", NULL);
    /* theta's range is (0, 2]: 2 itself is allowed (with the paper-range warning) */
    rp_job job;
    load_ok(BASE "solver:\n  theta: 2\n  flat_threshold_m: 0.01\n", &job);
    assert_true(job.solver.theta == 2.0 && job.solver.flat_threshold_m == 0.01);
    assert_true(job.lake_threshold_m == RP_LAKE_THRESHOLD_DEFAULT_M); /* untouched */
    rp_job_free(&job);
    expect_error(BASE "sources:\n  - {shape: uniform, rate_mm_per_h: -2}\n", RP_ERR_JOB,
                 ":5:37: sources[0].rate_mm_per_h: must be >= 0, got <-2>", NULL);
}

static void test_time_cross_checks(void **state)
{
    (void)state;
    expect_error("dem: a.tif\ntime:\n  end: 10s\n  step: 20s\n", RP_ERR_JOB,
                 ":4:9: time.step: 20 s is longer than time.end (10 s)", NULL);
    expect_error("dem: a.tif\ntime:\n  end: 1h\n  output_every: 2h\n", RP_ERR_JOB,
                 ":4:17: time.output_every: 7200 s is longer than time.end (3600 s)", NULL);
    rp_job job;
    load_ok("dem: a.tif\ntime:\n  end: 1h\n  step: 10min\n", &job);
    assert_true(job.output_every_s == 600.0);
    rp_job_free(&job);
}

static void test_material(void **state)
{
    (void)state;
    expect_error(BASE "repose_angle_deg: 30\n", RP_ERR_JOB,
                 ":4:19: repose_angle_deg: 30 is given for material water", NULL);
    expect_error(BASE "material: sand\n", RP_ERR_JOB,
                 ":4:11: material: sand needs <repose_angle_deg>", NULL);
    expect_error(BASE "material: sand\nrepose_angle_deg: 95\n", RP_ERR_JOB,
                 ":5:19: repose_angle_deg: 95 is not an angle of repose", NULL);
    rp_job job;
    load_ok(BASE "repose_angle_deg: 0\n", &job);
    rp_job_free(&job);
    load_ok(BASE "repose_angle_deg: 33.5\nmaterial: sand\n", &job);
    assert_int_equal(job.material, RP_MATERIAL_SAND);
    assert_true(job.repose_angle_deg == 33.5);
    assert_int_equal(job.solver.window, RP_WINDOW_AUTO);
    rp_job_free(&job);
}

static void round_trip(const rp_job *job, const char *name);

/* solver.window: auto (default) or off, for sand; water has no window. */
static void test_solver_window(void **state)
{
    (void)state;
    rp_job job;
    load_ok(BASE "material: sand\nrepose_angle_deg: 30\nsolver: {window: off}\n", &job);
    assert_int_equal(job.solver.window, RP_WINDOW_OFF);
    round_trip(&job, "rt_window.yaml");
    rp_job_free(&job);
    load_ok(BASE "material: sand\nrepose_angle_deg: 30\nsolver: {window: auto}\n", &job);
    assert_int_equal(job.solver.window, RP_WINDOW_AUTO);
    rp_job_free(&job);
    load_ok(BASE "solver: {window: auto}\n", &job);
    rp_job_free(&job);
    expect_error(BASE "material: sand\nrepose_angle_deg: 30\nsolver: {window: of}\n", RP_ERR_JOB,
                 ":6:18: solver.window: must be one of auto, off, got <of>", NULL);
    expect_error(BASE "solver:\n  window: off\n", RP_ERR_JOB,
                 ":5:11: solver.window: off is for sand", NULL);
}

/* ---- sources ---- */

static void test_sources(void **state)
{
    (void)state;
    rp_job job;
    load_ok(BASE
            "sources:\n"                                  /* 4 */
            "  - shape: uniform\n"                        /* 5 */
            "    rate_mm_per_h: 36\n"
            "  - shape: disk\n"                           /* 7 */
            "    discharge_m3_per_s: 2.5\n"
            "    center: [100.5, -20]\n"
            "    radius_m: 30\n"
            "    start: 10min\n"
            "    end: 1h\n"
            "  - {shape: ring, rate_m_per_s: 1e-6, center: [1, 2], inner_m: 0, outer_m: 5}\n"
            "  - shape: raster\n"                         /* 14 */
            "    path: rain/r.tif\n"
            "  - shape: raster\n"
            "    path: r.tif\n"
            "    discharge_m3_per_s: 1\n", &job);
    assert_int_equal(job.n_sources, 5);
    const rp_source *s = job.sources;
    assert_int_equal(s[0].shape, RP_SHAPE_UNIFORM);
    assert_int_equal(s[0].intensity, RP_INTENSITY_RATE);
    assert_true(fabs(s[0].rate_m_per_s - 1e-5) < 1e-20); /* 36 mm/h = 1e-5 m/s */
    assert_true(s[0].start_s == 0.0 && isinf(s[0].end_s));
    assert_int_equal(s[0].line, 5);
    assert_int_equal(s[0].column, 5);
    assert_int_equal(s[1].shape, RP_SHAPE_DISK);
    assert_int_equal(s[1].intensity, RP_INTENSITY_DISCHARGE);
    assert_true(s[1].discharge_m3_per_s == 2.5);
    assert_true(s[1].center_x == 100.5 && s[1].center_y == -20.0);
    assert_true(s[1].radius_m == 30.0);
    assert_true(s[1].start_s == 600.0 && s[1].end_s == 3600.0);
    assert_int_equal(s[1].line, 7);
    assert_int_equal(s[2].shape, RP_SHAPE_RING);
    assert_true(s[2].rate_m_per_s == 1e-6);
    assert_true(s[2].inner_m == 0.0 && s[2].outer_m == 5.0);
    assert_int_equal(s[2].line, 13);
    assert_int_equal(s[2].column, 5);
    assert_int_equal(s[3].shape, RP_SHAPE_RASTER);
    assert_int_equal(s[3].intensity, RP_INTENSITY_RATE);
    assert_string_equal(s[3].path, in_tmp("rain/r.tif"));
    assert_int_equal(s[3].line, 14);
    assert_int_equal(s[4].intensity, RP_INTENSITY_DISCHARGE);
    assert_true(s[4].discharge_m3_per_s == 1.0);
    rp_job_free(&job);
}

/* Hyetographs, losses, time.start and the output switches: read, checked,
 * printed and read back to the same job. */
static void test_storm_keys(void **state)
{
    (void)state;
    rp_job job;
    load_ok("dem: d.tif\n"
            "sources:\n"
            "  - shape: uniform\n"
            "    rate_mm_per_h: [[0, 0], [1h, 36], [90min, 7.2]]\n"
            "    interpolate: linear\n"
            "  - shape: disk\n"
            "    center: [1, 2]\n"
            "    radius_m: 3\n"
            "    discharge_m3_per_s: {csv: in/flow.csv}\n"
            "losses:\n"
            "  - shape: uniform\n"
            "    rate_mm_per_h: 3.6\n"
            "time:\n  start: 2024-06-01 14:00:00+02:00\n  end: 2h\n"
            "output:\n  quicklooks: false\n  overviews: false\n", &job);
    const rp_source *a = &job.sources[0], *b = &job.sources[1];
    assert_int_equal(a->n_series, 3);
    assert_true(a->series_t_s[1] == 3600.0 && a->series_t_s[2] == 5400.0);
    assert_true(a->series_v[1] == 36 / 3.6e6 && a->series_v[2] == 7.2 / 3.6e6);
    assert_int_equal(a->interpolate, RP_INTERP_LINEAR);
    assert_non_null(b->series_csv);
    assert_has(b->series_csv, "in/flow.csv");
    assert_true(b->series_csv_divisor == 1.0);
    assert_int_equal(b->interpolate, RP_INTERP_STEP);
    assert_int_equal(job.n_losses, 1);
    assert_true(job.losses[0].rate_m_per_s == 3.6 / 3.6e6);
    assert_true(job.time_start_unix == 1717243200LL); /* 2024-06-01T12:00:00Z */
    assert_false(job.quicklooks);
    assert_false(job.overviews);
    char *yaml = rp_job_to_yaml(&job);
    assert_non_null(yaml);
    rp_job again;
    rp_error err = {RP_OK, ""};
    assert_int_equal(rp_job_load_buffer(yaml, strlen(yaml), in_tmp("again.yaml"), NULL, 0,
                                        &again, &err), RP_OK);
    assert_int_equal(again.sources[0].n_series, 3);
    assert_true(again.sources[0].series_v[2] == a->series_v[2]);
    assert_string_equal(again.sources[1].series_csv, b->series_csv);
    assert_true(again.time_start_unix == job.time_start_unix);
    assert_int_equal(again.n_losses, 1);
    assert_false(again.quicklooks);
    free(yaml);
    rp_job_free(&again);
    rp_job_free(&job);

    load_ok("dem: d.tif\ntime:\n  end: 1h\n", &job);
    assert_string_equal(job.time_start, "1970-01-01T00:00:00Z");
    assert_true(job.time_start_unix == 0);
    assert_true(job.quicklooks && job.overviews);
    rp_job_free(&job);

    expect_error("dem: d.tif\ntime:\n  end: 1h\n  start: 2024-13-01\n", RP_ERR_JOB,
                 "job.yaml:4:10: time.start: <2024-13-01> is not an ISO 8601", NULL);
    expect_error("dem: d.tif\nsources:\n  - shape: uniform\n    rate_mm_per_h: 5\n"
                 "    interpolate: linear\ntime:\n  end: 1h\n", RP_ERR_JOB,
                 "<interpolate> applies to a hyetograph", NULL);
    expect_error("dem: d.tif\nsources:\n  - shape: uniform\n    rate_mm_per_h: [[0, 1], [0, 2]]\n"
                 "time:\n  end: 1h\n", RP_ERR_JOB, "times must increase", NULL);
    expect_error("dem: d.tif\nsources:\n  - shape: uniform\n    rate_mm_per_h: {file: x.csv}\n"
                 "time:\n  end: 1h\n", RP_ERR_JOB, "expected {csv: FILE}", NULL);
    expect_error("dem: d.tif\nlosses:\n  - shape: uniform\n    discharge_m3_per_s: 1\n"
                 "time:\n  end: 1h\n", RP_ERR_JOB, "losses[0].discharge_m3_per_s: a loss takes a rate",
                 NULL);
    expect_error("dem: d.tif\ntime:\n  end: 1h\noutput:\n  quicklooks: yes\n", RP_ERR_JOB,
                 "output.quicklooks: must be one of", NULL);
}

static void test_time_words(void **state)
{
    (void)state;
    long long t = 0;
    assert_int_equal(rp_job_parse_time("2024-06-01T12:00:00Z", &t), 0);
    assert_true(t == 1717243200LL);
    assert_int_equal(rp_job_parse_time("2024-06-01", &t), 0);
    assert_true(t == 1717200000LL);
    assert_int_equal(rp_job_parse_time("2024-06-01T12:00:00-03:30", &t), 0);
    assert_true(t == 1717243200LL + 3 * 3600 + 1800);
    assert_int_equal(rp_job_parse_time("1969-12-31T23:59:59Z", &t), 0);
    assert_true(t == -1);
    assert_int_equal(rp_job_parse_time("2024-02-30", &t), -1);
    assert_int_equal(rp_job_parse_time("2024-06-01T12:00:00Zjunk", &t), -1);
    assert_int_equal(rp_job_parse_time("yesterday", &t), -1);
    char buf[32];
    rp_job_format_time(1717243200LL, buf, sizeof buf);
    assert_string_equal(buf, "2024-06-01T12:00:00Z");
    double d = 0;
    assert_int_equal(rp_job_parse_duration("1.5h", &d), 0);
    assert_true(d == 5400.0);
    assert_int_equal(rp_job_parse_duration(" 30 s ", &d), 0);
    assert_true(d == 30.0);
    assert_int_equal(rp_job_parse_duration("90", &d), 0);
    assert_true(d == 90.0);
    assert_int_equal(rp_job_parse_duration("2 weeks", &d), -1);
    assert_int_equal(rp_job_parse_duration("", &d), -1);
}

static void test_source_errors(void **state)
{
    (void)state;
    expect_error(BASE "sources:\n  - shape: uniform\n    rate_m_per_s: 1\n    radius_m: 3\n",
                 RP_ERR_JOB, ":7:5: sources[0].radius_m: does not apply to shape <uniform>", NULL);
    expect_error(BASE "sources:\n  - {shape: uniform, rate_m_per_s: 1}\n"
                 "  - {shape: disk, rate_m_per_s: 1, center: [0, 0], radius_m: 1, outer_m: 2}\n",
                 RP_ERR_JOB, ":6:65: sources[1].outer_m: does not apply to shape <disk>", NULL);
    expect_error(BASE "sources:\n  - shape: uniform\n    rate_m_per_s: 1\n    rate_mm_per_h: 1\n",
                 RP_ERR_JOB, ":7:5: sources[0].rate_mm_per_h: a source has one intensity, "
                 "and <rate_m_per_s> is already given at line 6", NULL);
    expect_error(BASE "sources:\n  - shape: raster\n    path: r.tif\n    rate_m_per_s: 1\n",
                 RP_ERR_JOB, ":7:5: sources[0].rate_m_per_s: does not apply to shape <raster>", NULL);
    expect_error(BASE "sources:\n  - {shape: ring, rate_m_per_s: 1, center: [0, 0], inner_m: 5, "
                 "outer_m: 5}\n", RP_ERR_JOB, ":5:61: sources[0].inner_m: 5 m must be less than "
                 "outer_m (5 m)", NULL);
    expect_error(BASE "sources:\n  - {shape: disk, rate_m_per_s: 1, center: [0, 0, 0], radius_m: 1}\n",
                 RP_ERR_JOB, ":5:44: sources[0].center: expected [x, y] (map coordinates), got a "
                 "list of 3 items", NULL);
    expect_error(BASE "sources:\n  - {shape: disk, rate_m_per_s: 1, center: [0, x], radius_m: 1}\n",
                 RP_ERR_JOB, ":5:48: sources[0].center[1]: expected a number, got <x>", NULL);
    expect_error(BASE "sources:\n  - {shape: disk, rate_m_per_s: 1, center: 5, radius_m: 1}\n",
                 RP_ERR_JOB, "sources[0].center: expected [x, y]", NULL);
    expect_error(BASE "sources:\n  - shape: circle\n", RP_ERR_JOB,
                 ":5:12: sources[0].shape: must be one of uniform, disk, ring, raster, got <circle>",
                 NULL);
    expect_error(BASE "sources:\n  - {shape: disk, rate_m_per_s: 1, center: [0, 0], radius_m: -1}\n",
                 RP_ERR_JOB, "sources[0].radius_m: must be >= 0, got <-1>", NULL);
}

/* ---- errors: the file and the document ---- */

static void test_yaml_syntax_error(void **state)
{
    (void)state;
    expect_error("dem: a.tif\ntime: [1, 2\nsolver: {}\n", RP_ERR_JOB,
                 "job.yaml:3:7: YAML syntax error: did not find expected ',' or ']'", NULL);
    expect_error("dem: a.tif\n  bad: indent\n", RP_ERR_JOB, ":2:6: YAML syntax error:", NULL);
    expect_error("dem: *nowhere\n", RP_ERR_JOB, "YAML syntax error: found undefined alias", NULL);

    /* binary junk: invalid UTF-8 and control bytes */
    static const char junk[] = "dem: a\x01\xff\xfe\x80\x00\x13zz\n";
    char path[PATH_MAX];
    rp_job job;
    rp_error err = {RP_OK, ""};
    snprintf(path, sizeof path, "%s/junk.yaml", tu_dir);
    write_bytes(path, junk, sizeof junk - 1);
    assert_int_equal(rp_job_load(path, &job, &err), RP_ERR_JOB);
    assert_has(err.msg, "junk.yaml:1:7: YAML syntax error:");
    unsigned char noise[4096];
    unsigned seed = 12345;
    for (size_t k = 0; k < sizeof noise; k++) {
        seed = seed * 1103515245u + 12345u;
        noise[k] = (unsigned char)(seed >> 16);
    }
    write_bytes(path, (const char *)noise, sizeof noise);
    assert_int_equal(rp_job_load(path, &job, &err), RP_ERR_JOB);
    assert_has(err.msg, "YAML syntax error");
}

static void test_file_errors(void **state)
{
    (void)state;
    rp_job job;
    rp_error err = {RP_OK, ""};
    assert_int_equal(rp_job_load(in_tmp("no-such.yaml"), &job, &err), RP_ERR_INPUT);
    assert_has(err.msg, "cannot open job file <");
    assert_has(err.msg, "no-such.yaml>: No such file or directory");
    assert_int_equal(rp_job_load(tu_dir, &job, &err), RP_ERR_INPUT);
    assert_has(err.msg, "cannot read job file <");

    /* a valid job padded with a comment past 16 MiB */
    size_t n = 16 * 1024 * 1024 + 10;
    char *big = malloc(n + 1);
    assert_non_null(big);
    memset(big, ' ', n);
    memcpy(big, BASE "#", sizeof BASE);
    big[n - 1] = '\n';
    big[n] = '\0';
    expect_error(big, RP_ERR_JOB, "job.yaml: the job file is larger than 16 MiB", NULL);
    free(big);
}

static void test_document_not_a_mapping(void **state)
{
    (void)state;
    expect_error("", RP_ERR_JOB, "job.yaml:1:1: the job file is empty", NULL);
    expect_error("# only a comment\n", RP_ERR_JOB, "the job file is empty", NULL);
    expect_error("---\n...\n", RP_ERR_JOB, "the job file is empty", NULL);
    expect_error("- dem: a.tif\n- time: 1h\n", RP_ERR_JOB,
                 "job.yaml:1:1: the job file is a list; expected a mapping", NULL);
    expect_error("42\n", RP_ERR_JOB, "job.yaml:1:1: the job file is the single value <42>", NULL);
    expect_error(BASE "---\n" BASE, RP_ERR_JOB,
                 "job.yaml:4:1: a job file holds one YAML document", NULL);
}

/* ---- hostile documents ---- */

/* The classic: nine levels of ten aliases, 10^9 strings if expanded. */
static void test_billion_laughs(void **state)
{
    (void)state;
    char text[4096];
    size_t used = (size_t)snprintf(text, sizeof text, BASE "output:\n  rasters: &l0 [depth, depth, "
                                   "depth, depth, depth, depth, depth, depth, depth, depth]\n");
    for (int level = 1; level <= 9; level++) {
        used += (size_t)snprintf(text + used, sizeof text - used, "l%d: &l%d [", level, level);
        for (int k = 0; k < 10; k++)
            used += (size_t)snprintf(text + used, sizeof text - used, "%s*l%d", k ? ", " : "",
                                     level - 1);
        used += (size_t)snprintf(text + used, sizeof text - used, "]\n");
    }
    assert_true(used < sizeof text);
    double t0 = now_s();
    expect_error(text, RP_ERR_JOB, ":6:1: unknown key <l1>", NULL);

    /* a list that holds itself, where the reader looks for sources */
    expect_error("dem: a.tif\ntime: {end: 1h}\nsources: &s [*s]\n", RP_ERR_JOB,
                 ":3:10: sources[0]: expected a mapping", NULL);
    assert_true(now_s() - t0 < QUICK_S);
}

/* Each use of an alias is counted: 40000 uses of one source anchor run
 * out of the visit budget although the file holds few nodes. */
static void test_alias_budget(void **state)
{
    (void)state;
    size_t n = 40000, cap = 64 + n * 8;
    char *text = malloc(cap);
    assert_non_null(text);
    size_t used = (size_t)snprintf(text, cap, BASE "sources:\n  - &s {shape: uniform, "
                                   "rate_m_per_s: 1e-6}\n");
    for (size_t k = 0; k < n; k++)
        used += (size_t)snprintf(text + used, cap - used, "  - *s\n");
    assert_true(used < cap);
    expect_error(text, RP_ERR_JOB, "more than 200000 nodes to read", NULL);

    /* and 100 uses are fine */
    text[strlen(BASE "sources:\n  - &s {shape: uniform, rate_m_per_s: 1e-6}\n") + 100 * 7] = '\0';
    rp_job job;
    load_ok(text, &job);
    assert_int_equal(job.n_sources, 101);
    assert_true(job.sources[100].rate_m_per_s == 1e-6);
    rp_job_free(&job);
    free(text);
}

/* libyaml's scanner costs O(depth) per token: unbounded, this file takes
 * minutes.  The pre-pass stops it at the nesting limit. */
static void test_deep_nesting(void **state)
{
    (void)state;
    size_t n = 1000 * 1000;
    char *text = malloc(n + 2);
    assert_non_null(text);
    memset(text, '[', n);
    text[n] = '\n';
    text[n + 1] = '\0';
    double t0 = now_s();
    expect_error(text, RP_ERR_JOB, "job.yaml:1:33: nested deeper than 32 levels", NULL);
    assert_true(now_s() - t0 < QUICK_S);
    free(text);
}

static void test_long_string(void **state)
{
    (void)state;
    size_t n = 5000;
    char *text = malloc(n + 128);
    assert_non_null(text);
    strcpy(text, "time: {end: 1h}\ndem: ");
    size_t used = strlen(text);
    memset(text + used, 'x', n);
    strcpy(text + used + n, "\n");
    expect_error(text, RP_ERR_JOB, ":2:6: dem: a string of 5000 bytes is longer than the limit "
                 "of 4096", NULL);
    /* 4096 is still fine */
    strcpy(text + used + 4096, "\n");
    rp_job job;
    load_ok(text, &job);
    rp_job_free(&job);
    /* a long key (explicit: YAML caps implicit keys at 1024 characters) */
    strcpy(text, "? ");
    memset(text + 2, 'k', n);
    strcpy(text + 2 + n, "\n: 1\n");
    expect_error(text, RP_ERR_JOB, ":1:3: a string of 5000 bytes is longer than the limit", NULL);
    free(text);
}

/* ---- warnings ---- */

static void test_out_of_range_warnings(void **state)
{
    (void)state;
    rp_job job;
    load_ok(BASE
            "solver:\n"           /* 4 */
            "  r2: 50\n"          /* 5 */
            "  r4: 0.2\n"
            "  theta: 1.3\n"
            "  omega: 1.7\n"
            "  r1: 10\n"          /* on the edge: no warning */
            "sources:\n"
            "  - {shape: uniform, rate_m_per_s: 1, start: 2h}\n", &job);
    assert_int_equal(job.n_warnings, 5);
    assert_has(job.warnings[0], "job.yaml:5:7: solver.r2 = 50 is outside the paper's range [1, 10]");
    assert_has(job.warnings[1], ":6:7: solver.r4 = 0.2 is outside the paper's range [0.05, 0.1]");
    assert_has(job.warnings[2], ":7:10: solver.theta = 1.3 is outside the paper's range [0.8, 1.2]");
    assert_has(job.warnings[3], ":8:10: solver.omega = 1.7 is outside the paper's range [1.2, 1.6]");
    assert_has(job.warnings[4], ":11:46: sources[0].start = 7200 s is not before time.end = 3600 s");
    assert_true(job.solver.r2 == 50.0);
    rp_job_free(&job);
}

/* ---- paths ---- */

static void test_relative_paths(void **state)
{
    (void)state;
    rp_job job;
    char path[PATH_MAX], colon[PATH_MAX];

    load_ok("dem: ./sub/bowl.tif\ntime: {end: 1h}\noutput: {dir: ../res}\n", &job);
    assert_string_equal(job.dem, in_tmp("sub/bowl.tif"));
    assert_string_equal(job.output_dir, in_tmp("../res"));
    rp_job_free(&job);

    load_ok("dem: /data/bowl.tif\ntime: {end: 1h}\noutput: {dir: /tmp/o}\n", &job);
    assert_string_equal(job.dem, "/data/bowl.tif");
    assert_string_equal(job.output_dir, "/tmp/o");
    rp_job_free(&job);

    load_ok("dem: /vsicurl/https://example.org/dem.tif\ntime: {end: 1h}\n", &job);
    assert_string_equal(job.dem, "/vsicurl/https://example.org/dem.tif");
    rp_job_free(&job);

    load_ok("dem: 'NETCDF:\"f.nc\":z'\ntime: {end: 1h}\n", &job);
    assert_string_equal(job.dem, "NETCDF:\"f.nc\":z");
    rp_job_free(&job);

    /* a file whose name has a colon, next to the job: resolved */
    job_file(colon, sizeof colon, "a:b.tif", "not a raster");
    load_ok("dem: a:b.tif\ntime: {end: 1h}\n", &job);
    assert_string_equal(job.dem, colon);
    rp_job_free(&job);

    /* a job in a subfolder: paths follow the job, not the working folder */
    snprintf(path, sizeof path, "%s/sub", tu_dir);
    assert_int_equal(mkdir(path, 0700), 0);
    job_file(path, sizeof path, "sub/j.yaml",
             "dem: bowl.tif\ntime: {end: 1h}\nsources:\n  - {shape: raster, path: r.tif}\n");
    rp_error err = {RP_OK, ""};
    assert_int_equal(rp_job_load(path, &job, &err), RP_OK);
    assert_string_equal(job.job_path, path);
    assert_string_equal(job.dem, in_tmp("sub/bowl.tif"));
    assert_string_equal(job.sources[0].path, in_tmp("sub/r.tif"));
    assert_string_equal(job.output_dir, in_tmp("sub/out"));
    rp_job_free(&job);
}

/* ---- round trip ---- */

static void assert_jobs_equal(const rp_job *a, const rp_job *b)
{
    assert_string_equal(a->dem, b->dem);
    assert_int_equal(a->band, b->band);
    assert_int_equal(a->material, b->material);
    assert_true(a->repose_angle_deg == b->repose_angle_deg);
    assert_int_equal(a->boundary, b->boundary);
    assert_int_equal(a->nodata, b->nodata);
    assert_int_equal(a->n_sources, b->n_sources);
    for (size_t k = 0; k < a->n_sources; k++) {
        const rp_source *s = &a->sources[k], *t = &b->sources[k];
        assert_int_equal(s->shape, t->shape);
        assert_int_equal(s->intensity, t->intensity);
        assert_true(s->rate_m_per_s == t->rate_m_per_s);
        assert_true(s->discharge_m3_per_s == t->discharge_m3_per_s);
        assert_true(s->center_x == t->center_x && s->center_y == t->center_y);
        assert_true(s->radius_m == t->radius_m);
        assert_true(s->inner_m == t->inner_m && s->outer_m == t->outer_m);
        if (s->path || t->path)
            assert_string_equal(s->path, t->path);
        assert_true(s->start_s == t->start_s);
        assert_true(s->end_s == t->end_s);
    }
    assert_true(a->end_s == b->end_s);
    assert_true(a->step_s == b->step_s);
    assert_true(a->output_every_s == b->output_every_s);
    assert_int_equal(a->solver.method, b->solver.method);
    assert_true(a->solver.r1 == b->solver.r1 && a->solver.r2 == b->solver.r2);
    assert_true(a->solver.r3 == b->solver.r3 && a->solver.r4 == b->solver.r4);
    assert_true(a->solver.theta == b->solver.theta && a->solver.omega == b->solver.omega);
    assert_true(a->solver.tolerance == b->solver.tolerance);
    assert_int_equal(a->solver.max_iterations, b->solver.max_iterations);
    assert_int_equal(a->solver.fail_on_no_convergence, b->solver.fail_on_no_convergence);
    assert_int_equal(a->solver.window, b->solver.window);
    assert_string_equal(a->output_dir, b->output_dir);
    assert_true(a->lake_threshold_m == b->lake_threshold_m);
    assert_int_equal(a->rasters, b->rasters);
    assert_string_equal(a->format, b->format);
}

/* to_yaml, save next to the original (or elsewhere), load, compare; and
 * printing again gives the same text. */
static void round_trip(const rp_job *job, const char *name)
{
    rp_job again;
    rp_error err = {RP_OK, ""};
    char path[PATH_MAX];
    char *text = rp_job_to_yaml(job);
    assert_non_null(text);
    job_file(path, sizeof path, name, text);
    if (rp_job_load(path, &again, &err) != RP_OK)
        fail_msg("reloading failed: %s\n--- text ---\n%s", err.msg, text);
    assert_jobs_equal(job, &again);
    char *text2 = rp_job_to_yaml(&again);
    assert_non_null(text2);
    assert_string_equal(text, text2);
    free(text);
    free(text2);
    rp_job_free(&again);
}

static void test_round_trip_fields(void **state)
{
    (void)state;
    rp_job job;
    load_ok("dem: 'dir with space/bowl: 1.tif'\n"
            "band: 2\n"
            "material: sand\n"
            "repose_angle_deg: 33.3\n"
            "boundary: closed\n"
            "nodata: wall\n"
            "sources:\n"
            "  - {shape: uniform, rate_mm_per_h: 7, end: 1000.1}\n"
            "  - {shape: disk, discharge_m3_per_s: 0.3, center: [0.1, 1e-7], radius_m: 12.25,"
            " start: 1s}\n"
            "  - {shape: ring, rate_m_per_s: 3e-300, center: [-5e5, 4.4e6], inner_m: 1,"
            " outer_m: 1.0000000000000002}\n"
            "  - {shape: raster, path: \"r\\u00e9seau.tif\", discharge_m3_per_s: 5}\n"
            "  - {shape: raster, path: \"true\"}\n"
            "time:\n  end: 1.1d\n  step: 0.1h\n  output_every: 0.7h\n"
            "solver:\n  method: alg\n  r1: 0.3\n  r2: 123.456\n  r3: 7\n  r4: 0.07500000000000001\n"
            "  theta: 0.9\n  omega: 1.9\n  tolerance: 1e-9\n  max_iterations: 12345\n"
            "  on_no_convergence: fail\n"
            "output:\n  dir: 'res/a b'\n  lake_threshold_m: 0\n  rasters: [lakes, depth, lakes]\n"
            "  format: '123'\n", &job);
    assert_string_equal(job.format, "123");
    assert_int_equal(job.rasters, RP_RASTER_LAKES | RP_RASTER_DEPTH);
    round_trip(&job, "rt_same_dir.yaml");
    rp_job_free(&job);

    /* defaults, no sources, no rasters, and printed from a default job */
    load_ok(BASE "output: {rasters: []}\n", &job);
    char *text = rp_job_to_yaml(&job);
    assert_non_null(text);
    assert_has(text, "sources: []");
    assert_has(text, "rasters: []");
    assert_has(text, "r4: 0.075\n");
    assert_has(text, "step: 360\n");
    free(text);
    round_trip(&job, "rt_defaults.yaml");
    rp_job_free(&job);
}

static void test_to_yaml_layout(void **state)
{
    (void)state;
    rp_job job;
    load_ok(BASE "sources:\n  - {shape: disk, rate_mm_per_h: 3.6, center: [1, 2], radius_m: 3}\n",
            &job);
    char *text = rp_job_to_yaml(&job);
    assert_non_null(text);
    /* in reference.yaml's order, end of the source omitted (never stops),
     * the rate in m/s */
    const char *keys[] = {"dem: \"", "band: 1\n", "material: water\n", "repose_angle_deg: 0\n",
                          "boundary: open\n", "nodata: outlet\n", "sources:\n", "- shape: disk\n",
                          "rate_m_per_s: 1e-06\n", "center: [1, 2]\n",
                          "radius_m: 3\n", "start: 0\n", "time:\n", "end: 3600\n", "step: 360\n",
                          "output_every: 360\n", "solver:\n", "method: auto\n", "r1: 4\n",
                          "on_no_convergence: warn\n", "output:\n", "dir: \"",
                          "lake_threshold_m: 0.001\n", "rasters: [depth, surface, flux, lakes]\n",
                          "format: \"GTiff\"\n"};
    const char *at = text;
    for (size_t k = 0; k < sizeof keys / sizeof *keys; k++) {
        const char *hit = strstr(at, keys[k]);
        if (!hit)
            fail_msg("<%s> missing or out of order in\n%s", keys[k], text);
        at = hit;
    }
    const char *src = strstr(text, "sources:\n"), *time = strstr(text, "time:\n");
    assert_true(src && time && src < time);
    const char *end = strstr(src, "end:");
    assert_true(end > time); /* the source's end is not printed */
    free(text);
    rp_job_free(&job);
}

static void test_reference_yaml(void **state)
{
    (void)state;
    /* BUILD/tests/test_job -> config/reference.yaml, whatever the working
     * folder; else from this source's name (make runs in the root) */
    char path[PATH_MAX + 64], exe[PATH_MAX];
    struct stat st;
    ssize_t n = readlink("/proc/self/exe", exe, sizeof exe - 1);
    exe[n > 0 ? n : 0] = '\0';
    char *slash = strrchr(exe, '/');
    if (slash)
        *slash = '\0';
    snprintf(path, sizeof path, "%s/../../config/reference.yaml", exe);
    if (stat(path, &st) != 0) {
        const char *here = __FILE__;
        const char *tail = strstr(here, "tests/unit/test_job.c");
        assert_non_null(tail);
        snprintf(path, sizeof path, "%.*sconfig/reference.yaml", (int)(tail - here), here);
    }
    rp_job job;
    rp_error err = {RP_OK, ""};
    if (rp_job_load(path, &job, &err) != RP_OK)
        fail_msg("%s", err.msg);
    assert_int_equal(job.n_warnings, 0);
    assert_int_equal(job.n_sources, 4); /* the fourth: a linear hyetograph */
    assert_int_equal(job.sources[3].n_series, 4);
    assert_int_equal(job.n_losses, 1);
    assert_true(job.end_s == 21600.0 && job.step_s == 600.0 && job.output_every_s == 3600.0);
    assert_true(job.sources[1].discharge_m3_per_s == 0.5);
    assert_has(job.dem, "config/../data/bowl.tif");
    round_trip(&job, "rt_reference.yaml");
    rp_job_free(&job);
}

/* ---- DEM lists and patterns ---- */

static void touch(const char *name)
{
    write_bytes(in_tmp(name), "x", 1);
}

static void make_dir(const char *name)
{
    assert_int_equal(mkdir(in_tmp(name), 0700), 0);
}

static void test_dem_patterns(void **state)
{
    (void)state;
    rp_job job;
    make_dir("tiles");
    make_dir("other");
    touch("tiles/b.tif");
    touch("tiles/a.tif");
    touch("tiles/c.asc");
    touch("other/d.tif");
    touch("other/a.tif");

    /* one plain name: not a batch, need not exist */
    load_ok(BASE, &job);
    assert_int_equal(job.n_dems, 1);
    assert_int_equal(job.dem_batch, 0);
    assert_ptr_equal(job.dem, job.dems[0]);
    rp_job_free(&job);

    /* a pattern, relative to the job's folder, sorted */
    load_ok("dem: tiles/*.tif\ntime: {end: 1h}\n", &job);
    assert_int_equal(job.n_dems, 2);
    assert_int_equal(job.dem_batch, 1);
    assert_string_equal(job.dems[0], in_tmp("tiles/a.tif"));
    assert_string_equal(job.dems[1], in_tmp("tiles/b.tif"));
    assert_ptr_equal(job.dem, job.dems[0]);
    rp_job_free(&job);

    /* a list of names and patterns: sorted, duplicates dropped */
    load_ok("dem: [other/d.tif, 'tiles/*.tif', ./tiles/a.tif, tiles/?.asc]\ntime: {end: 1h}\n",
            &job);
    assert_int_equal(job.n_dems, 4);
    assert_string_equal(job.dems[0], in_tmp("other/d.tif"));
    assert_string_equal(job.dems[1], in_tmp("tiles/a.tif"));
    assert_string_equal(job.dems[2], in_tmp("tiles/b.tif"));
    assert_string_equal(job.dems[3], in_tmp("tiles/c.asc"));
    rp_job_free(&job);

    /* a list of one is a batch too (outputs in output.dir/<stem>/) */
    load_ok("dem: [x.tif]\ntime: {end: 1h}\n", &job);
    assert_int_equal(job.n_dems, 1);
    assert_int_equal(job.dem_batch, 1);
    rp_job_free(&job);

    /* a pattern that matches nothing names itself and its place */
    expect_error("time: {end: 1h}\ndem: [tiles/a.tif, 'nope/*.tif']\n", RP_ERR_INPUT,
                 "job.yaml:2:20: dem[1]: the pattern <nope/*.tif> matches no file", NULL);
    expect_error("time: {end: 1h}\ndem: tiles/*.png\n", RP_ERR_INPUT,
                 "job.yaml:2:6: dem: the pattern <tiles/*.png> matches no file", NULL);

    /* two tiles with one stem would share an output folder */
    expect_error("time: {end: 1h}\ndem: ['*/a.tif']\n", RP_ERR_JOB, "job.yaml:2:6: dem: the tiles <",
                 "other/a.tif> and <", "tiles/a.tif> have the same stem <a>", NULL);
    expect_error("time: {end: 1h}\ndem: [tiles/a.tif, tiles/a.asc]\n", RP_ERR_JOB,
                 "have the same stem <a>", NULL);
    /* ... but one DEM's stem is never used */
    load_ok("dem: ..\ntime: {end: 1h}\n", &job);
    rp_job_free(&job);
    expect_error("dem: [.., b.tif]\ntime: {end: 1h}\n", RP_ERR_JOB,
                 "has no file name to name its output folder", NULL);

    /* an existing file whose name looks like a pattern is taken as it is */
    make_dir("lit");
    touch("lit/x[1].tif");
    touch("lit/x1.tif");
    load_ok("dem: 'lit/x[1].tif'\ntime: {end: 1h}\n", &job);
    assert_int_equal(job.n_dems, 1);
    assert_int_equal(job.dem_batch, 0);
    assert_string_equal(job.dem, in_tmp("lit/x[1].tif"));
    rp_job_free(&job);

    /* a file name that YAML cannot hold */
    make_dir("latin1");
    touch("latin1/caf\xe9.tif");
    expect_error("time: {end: 1h}\ndem: latin1/*.tif\n", RP_ERR_INPUT,
                 "job.yaml:2:6: dem: the pattern <latin1/*.tif> matches a file whose name is not "
                 "UTF-8", NULL);

    /* GDAL's syntax is never globbed */
    load_ok("dem: '/vsicurl/https://h.org/t.tif?sig=a*b'\ntime: {end: 1h}\n", &job);
    assert_int_equal(job.n_dems, 1);
    assert_string_equal(job.dem, "/vsicurl/https://h.org/t.tif?sig=a*b");
    rp_job_free(&job);

    /* the job's folder is a name, not a pattern */
    char path[PATH_MAX];
    rp_error err = {RP_OK, ""};
    make_dir("odd[dir]*");
    touch("odd[dir]*/p.tif");
    job_file(path, sizeof path, "odd[dir]*/j.yaml", "dem: '*.tif'\ntime: {end: 1h}\n");
    if (rp_job_load(path, &job, &err) != RP_OK)
        fail_msg("%s", err.msg);
    assert_int_equal(job.n_dems, 1);
    assert_string_equal(job.dem, in_tmp("odd[dir]*/p.tif"));
    rp_job_free(&job);
}

static void test_dem_round_trip_and_tiles(void **state)
{
    (void)state;
    rp_job job, tile;
    rp_error err = {RP_OK, ""};
    /* the tiles exist from test_dem_patterns */
    load_ok("dem: 'tiles/*'\ntime: {end: 1h}\noutput: {dir: res}\n", &job);
    assert_int_equal(job.n_dems, 3);
    char *text = rp_job_to_yaml(&job);
    assert_non_null(text);
    char want[2 * PATH_MAX + 32], a[PATH_MAX];
    snprintf(a, sizeof a, "%s", in_tmp("tiles/a.tif"));
    snprintf(want, sizeof want, "dem:\n- \"%s\"\n- \"%s\"\n", a, in_tmp("tiles/b.tif"));
    assert_has(text, want);
    free(text);
    round_trip(&job, "rt_batch.yaml");

    assert_int_equal(rp_job_for_tile(&job, 2, &tile, &err), RP_OK);
    assert_int_equal(tile.n_dems, 1);
    assert_int_equal(tile.dem_batch, 0);
    assert_ptr_equal(tile.dem, tile.dems[0]);
    assert_string_equal(tile.dem, in_tmp("tiles/c.asc"));
    assert_string_equal(tile.output_dir, in_tmp("res/c"));
    assert_true(tile.end_s == 3600.0);
    text = rp_job_to_yaml(&tile);
    assert_non_null(text);
    snprintf(want, sizeof want, "dem: \"%s\"\n", in_tmp("tiles/c.asc"));
    assert_has(text, want);
    free(text);
    rp_job_free(&tile);
    assert_int_equal(rp_job_for_tile(&job, 3, &tile, &err), RP_ERR_INTERNAL);
    rp_job_free(&job);

    /* a single DEM's tile keeps output.dir */
    load_ok(BASE "sources:\n  - {shape: raster, path: r.tif}\n", &job);
    assert_int_equal(rp_job_for_tile(&job, 0, &tile, &err), RP_OK);
    assert_string_equal(tile.output_dir, job.output_dir);
    assert_string_equal(tile.sources[0].path, job.sources[0].path);
    assert_ptr_not_equal(tile.sources[0].path, job.sources[0].path);
    rp_job_free(&tile);
    rp_job_free(&job);

    /* a job built in code: dems sorted and checked by rp_job_finish */
    rp_job_defaults(&job);
    job.end_s = 10.0;
    job.dems = malloc(3 * sizeof *job.dems);
    assert_non_null(job.dems);
    job.dems[0] = strdup("z/t2.tif");
    job.dems[1] = strdup("z/t1.tif");
    job.dems[2] = strdup("z/t2.tif");
    job.n_dems = 3;
    job.dem_batch = 1;
    assert_int_equal(rp_job_finish(&job, &err), RP_OK);
    assert_int_equal(job.n_dems, 2);
    assert_string_equal(job.dem, "z/t1.tif");
    rp_job_free(&job);
}

static void test_dem_stem(void **state)
{
    (void)state;
    static const char *const cases[][2] = {
        {"tiles/n45e006.tif", "n45e006"}, {"a.b.tif", "a.b"}, {".hidden", ".hidden"},
        {"noext", "noext"}, {"dir/sub.SAFE/", "sub"}, {"NETCDF:\"/x/f.nc\":z", "f_z"},
        {"HDF5:\"/x/g.h5\"", "g"}, {"/vsizip/a.zip/x.tif", "x"},
        {"/vsicurl/https://h/y.tif?sig=1", "y"}, {"..tif", "..tif"}, {"/a/b c.tif", "b_c"},
        {"..", ".."},
    };
    char buf[64];
    for (size_t k = 0; k < sizeof cases / sizeof *cases; k++) {
        size_t n = rp_job_dem_stem(cases[k][0], buf, sizeof buf);
        if (strcmp(buf, cases[k][1]) != 0 || n != strlen(cases[k][1]))
            fail_msg("stem of <%s> is <%s> (%zu), wanted <%s>", cases[k][0], buf, n, cases[k][1]);
    }
    assert_int_equal(rp_job_dem_stem("abcdef.tif", buf, 3), 6);
    assert_string_equal(buf, "ab");
    assert_int_equal(rp_job_dem_stem("abcdef.tif", NULL, 0), 6);
}

/* ---- --set overrides ---- */

static rp_status load_sets(const char *text, const char *const *sets, size_t n, rp_job *job,
                           rp_error *err)
{
    char path[PATH_MAX];
    job_file(path, sizeof path, "job.yaml", text);
    return rp_job_load_ex(path, sets, n, job, err);
}

static void sets_ok(const char *text, const char *const *sets, size_t n, rp_job *job)
{
    rp_error err = {RP_OK, ""};
    if (load_sets(text, sets, n, job, &err) != RP_OK)
        fail_msg("load with %zu overrides failed: %s\n--- job ---\n%s", n, err.msg, text);
}

static void sets_error(const char *text, const char *set, rp_status code, const char *needle)
{
    rp_job job;
    rp_error err = {RP_OK, ""};
    const char *sets[1] = {set};
    rp_status st = load_sets(text, sets, 1, &job, &err);
    if (st != code)
        fail_msg("--set %s: status %d, wanted %d; message <%s>", set, st, code, err.msg);
    assert_has(err.msg, needle);
    rp_job_free(&job);
}

#define SRC_JOB BASE "sources:\n  - {shape: uniform, rate_mm_per_h: 10}\n"

static void test_set_values(void **state)
{
    (void)state;
    rp_job job;
    const char *a[] = {"solver.r2=8", "time.step=30min", "dem=[a.tif,b.tif]",
                       "sources[0].rate_mm_per_h=5", "output.lake_threshold_m=0.5",
                       "solver.r1=2", "solver.r1=3", "solver.method=direct"};
    sets_ok(SRC_JOB, a, sizeof a / sizeof *a, &job);
    assert_true(job.solver.r2 == 8.0);
    assert_true(job.step_s == 1800.0);
    assert_int_equal(job.n_dems, 2);
    assert_int_equal(job.dem_batch, 1);
    assert_string_equal(job.dems[1], in_tmp("b.tif"));
    assert_true(job.sources[0].rate_m_per_s == 5 / 3.6e6);
    assert_true(job.lake_threshold_m == 0.5);
    assert_true(job.solver.r1 == 3.0); /* the later override wins */
    assert_int_equal(job.solver.method, RP_METHOD_DIRECT);
    assert_int_equal(job.n_warnings, 0);
    /* what the outputs record includes the overrides, and reads back */
    char *text = rp_job_to_yaml(&job);
    assert_non_null(text);
    assert_has(text, "r2: 8\n");
    assert_has(text, "step: 1800\n");
    assert_has(text, "method: direct\n");
    free(text);
    round_trip(&job, "rt_sets.yaml");
    rp_job_free(&job);

    /* a source appended, a section given as null filled, an empty file
     * completed, a whole section replaced */
    const char *b[] = {"sources[1]={shape: disk, discharge_m3_per_s: 1, center: [5, 5], radius_m: 2}",
                       "solver.r3=5"};
    sets_ok(SRC_JOB "solver:\n", b, 2, &job);
    assert_int_equal(job.n_sources, 2);
    assert_int_equal(job.sources[1].shape, RP_SHAPE_DISK);
    assert_int_equal(job.sources[1].line, 0); /* from an override: no line */
    assert_int_equal(job.sources[0].line, 5);
    assert_true(job.solver.r3 == 5.0);
    rp_job_free(&job);
    const char *c[] = {"dem=x.tif", "time={end: 2h}"};
    sets_ok("", c, 2, &job);
    assert_true(job.end_s == 7200.0);
    rp_job_free(&job);
    const char *d[] = {"dem='tiles/*.tif'", "output.dir=", "output.dir=elsewhere"};
    sets_ok(BASE, d, 3, &job);
    assert_int_equal(job.n_dems, 2); /* tiles/ from test_dem_patterns */
    assert_string_equal(job.output_dir, in_tmp("elsewhere"));
    rp_job_free(&job);

    /* an anchor's other uses keep their value */
    const char *e[] = {"sources[0].rate_mm_per_h=5"};
    sets_ok(BASE "sources:\n  - &s {shape: uniform, rate_mm_per_h: 10}\n  - *s\n", e, 1, &job);
    assert_true(job.sources[0].rate_m_per_s == 5 / 3.6e6);
    assert_true(job.sources[1].rate_m_per_s == 10 / 3.6e6);
    rp_job_free(&job);

    /* a warning is located by its override */
    const char *f[] = {"solver.r2=50"};
    sets_ok(BASE, f, 1, &job);
    assert_int_equal(job.n_warnings, 1);
    assert_has(job.warnings[0], "--set solver.r2=50: solver.r2 = 50 is outside the paper's range");
    rp_job_free(&job);

    /* rp_job_load_buffer: text need not end in NUL, the file need not exist */
    rp_error err = {RP_OK, ""};
    static const char buf[] = BASE "XXXX: 1";
    assert_int_equal(rp_job_load_buffer(buf, strlen(BASE), "/nowhere/j.yaml", f, 1, &job, &err),
                     RP_OK);
    assert_string_equal(job.dem, "/nowhere/bowl.tif");
    assert_true(job.solver.r2 == 50.0);
    rp_job_free(&job);
    assert_int_equal(rp_job_load_buffer(buf, sizeof buf - 1, "/nowhere/j.yaml", NULL, 0, &job,
                                        &err), RP_ERR_JOB);
    assert_has(err.msg, "/nowhere/j.yaml:4:1: unknown key <XXXX>");
}

static void test_set_errors(void **state)
{
    (void)state;
    /* the reader's own messages, located by the override */
    sets_error(BASE, "solver.r9=8", RP_ERR_JOB,
               "--set solver.r9=8: solver: unknown key <r9> (did you mean <r1>?)");
    sets_error(BASE, "solvr.r1=3", RP_ERR_JOB,
               "--set solvr.r1=3: unknown key <solvr> (did you mean <solver>?)");
    sets_error(BASE, "solver.r1=-1", RP_ERR_JOB, "--set solver.r1=-1: solver.r1: must be > 0, got <-1>");
    sets_error(BASE, "solver.r1=abc", RP_ERR_JOB, "--set solver.r1=abc: solver.r1: expected a number");
    sets_error(BASE, "time.step=2h", RP_ERR_JOB,
               "--set time.step=2h: time.step: 7200 s is longer than time.end (3600 s)");
    sets_error("dem: a.tif\n", "time.step=1h", RP_ERR_JOB,
               "--set time.step=1h: time: missing required key <end>");
    sets_error(BASE, "dem=[]", RP_ERR_JOB, "--set dem=[]: dem: the list is empty");
    sets_error(BASE, "dem=nope/*.tif", RP_ERR_INPUT,
               "--set dem=nope/*.tif: dem: the pattern <nope/*.tif> matches no file");
    sets_error(BASE, "dem.x=1", RP_ERR_JOB, "--set dem.x=1: dem: expected a DEM name");
    sets_error(SRC_JOB, "sources[0].rate_m_per_s=1", RP_ERR_JOB,
               "--set sources[0].rate_m_per_s=1: sources[0].rate_m_per_s: a source has one "
               "intensity, and <rate_mm_per_h> is already given at line 5");
    sets_error(BASE "solver: {r1: 1}\n", "solver.r1=", RP_ERR_JOB,
               "--set solver.r1=: solver.r1: expected a number, got an empty value");
    /* the value's syntax */
    sets_error(BASE, "solver.r2=[8", RP_ERR_JOB, "--set solver.r2=[8 (at the end of the value)");
    sets_error(BASE, "solver.r2=[8, ]]", RP_ERR_JOB, "--set solver.r2=[8, ]] (value, column 6)");
    sets_error(BASE, "solver.r2=[8", RP_ERR_JOB, "YAML syntax error");
    sets_error(BASE, "dem=*.tif", RP_ERR_JOB, "quote it, as in --set 'dem=\"*.tif\"'");
    sets_error(BASE, "solver.r2=8\n---\n9", RP_ERR_JOB, "a job file holds one YAML document");
    /* the shape of the path */
    sets_error(SRC_JOB, "sources.rate_mm_per_h=1", RP_ERR_JOB,
               "--set sources.rate_mm_per_h=1: <sources> is a list: name one of its items as sources[N]");
    sets_error(SRC_JOB, "sources[5].rate_mm_per_h=1", RP_ERR_JOB,
               "<sources> has 1 item: [5] is neither one of them nor the next");
    sets_error(BASE "solver: {r1: 1}\n", "solver[0]=1", RP_ERR_JOB,
               "<solver> is not a list, so it has no item [0]");
    sets_error(BASE, "dem[0].x=1", RP_ERR_JOB, "<dem> is not a list, so it has no item [0]");
    /* malformed overrides are usage errors */
    sets_error(BASE, "solver.r2", RP_ERR_USAGE, "--set solver.r2: expected KEY=VALUE");
    sets_error(BASE, "=5", RP_ERR_USAGE, "with a key before the '='");
    sets_error(BASE, "solver..r2=1", RP_ERR_USAGE, "bad key path <solver..r2>");
    sets_error(BASE, "solver.=1", RP_ERR_USAGE, "bad key path <solver.>");
    sets_error(BASE, "sources[x]=1", RP_ERR_USAGE, "a list item is written [N]");
    sets_error(BASE, "[0]=1", RP_ERR_USAGE, "bad key path <[0]>");
    sets_error(BASE, "so lver=1", RP_ERR_USAGE, "bad key path <so lver>");
    /* a document that is not a mapping is still refused as such */
    sets_error("- a\n", "dem=a.tif", RP_ERR_JOB, "job.yaml:1:1: the job file is a list");
    /* control bytes in a message are shown as '?' */
    sets_error(BASE, "solver.r\x01=1", RP_ERR_USAGE, "--set solver.r?=1");
}

/* ---- fixture ---- */

static int setup(void **state)
{
    (void)state;
    return tu_dir_make("job");
}

static int teardown(void **state)
{
    (void)state;
    return tu_dir_remove();
}

/* A snapshot interval that is not a multiple of the step is allowed, and
 * warned of, located at its key; a multiple is not. */
static void test_output_every_not_multiple(void **state)
{
    (void)state;
    rp_job job;
    load_ok("dem: bowl.tif\ntime:\n  end: 6h\n  step: 1h\n  output_every: 90min\n", &job);
    assert_int_equal(job.n_warnings, 1);
    assert_has(job.warnings[0], ":5:");
    assert_has(job.warnings[0], "time.output_every (5400 s) is not a multiple of time.step (3600 s)");
    rp_job_free(&job);
    load_ok("dem: bowl.tif\ntime:\n  end: 6h\n  step: 20min\n  output_every: 2h\n", &job);
    assert_int_equal(job.n_warnings, 0);
    rp_job_free(&job);
    load_ok("dem: bowl.tif\ntime:\n  end: 1h\n  step: 0.1h\n  output_every: 0.3h\n", &job);
    assert_int_equal(job.n_warnings, 0); /* 1080 / 360 in floating point */
    rp_job_free(&job);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults_filled),
        cmocka_unit_test(test_empty_sections_take_defaults),
        cmocka_unit_test(test_finish_in_code),
        cmocka_unit_test(test_names),
        cmocka_unit_test(test_duration_forms),
        cmocka_unit_test(test_duration_errors),
        cmocka_unit_test(test_unknown_key_suggestion),
        cmocka_unit_test(test_duplicate_key),
        cmocka_unit_test(test_missing_required),
        cmocka_unit_test(test_type_errors),
        cmocka_unit_test(test_impossible_values),
        cmocka_unit_test(test_time_cross_checks),
        cmocka_unit_test(test_material),
        cmocka_unit_test(test_sources),
        cmocka_unit_test(test_storm_keys),
        cmocka_unit_test(test_time_words),
        cmocka_unit_test(test_source_errors),
        cmocka_unit_test(test_yaml_syntax_error),
        cmocka_unit_test(test_file_errors),
        cmocka_unit_test(test_document_not_a_mapping),
        cmocka_unit_test(test_billion_laughs),
        cmocka_unit_test(test_alias_budget),
        cmocka_unit_test(test_deep_nesting),
        cmocka_unit_test(test_long_string),
        cmocka_unit_test(test_out_of_range_warnings),
        cmocka_unit_test(test_relative_paths),
        cmocka_unit_test(test_solver_window),
        cmocka_unit_test(test_round_trip_fields),
        cmocka_unit_test(test_to_yaml_layout),
        cmocka_unit_test(test_reference_yaml),
        cmocka_unit_test(test_dem_patterns),
        cmocka_unit_test(test_dem_round_trip_and_tiles),
        cmocka_unit_test(test_dem_stem),
        cmocka_unit_test(test_set_values),
        cmocka_unit_test(test_set_errors),
        cmocka_unit_test(test_output_every_not_multiple),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
