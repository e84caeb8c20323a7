/* test_summary.c - summary.json (summary_json.c): every field read back,
 * non-finite numbers as null, strict JSON, exact numbers, failures.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <json-c/json.h>

#include "repose/io/lake_table.h"
#include "repose/io/summary.h"
#include "test_util.h"


static int setup(void **state)
{
    (void)state;
    return tu_dir_make("summary");
}

static int teardown(void **state)
{
    (void)state;
    return tu_dir_remove();
}

/* A resolved job built by hand, so that this test needs no YAML. */
static void make_job(rp_job *job, rp_source src[2])
{
    memset(job, 0, sizeof *job);
    memset(src, 0, 2 * sizeof *src);
    job->job_path = "jobs/bowl.yaml";
    job->job_dir = "jobs";
    job->dem = "jobs/../data/bowl.tif";
    job->band = 1;
    job->material = RP_MATERIAL_WATER;
    job->boundary = RP_BOUNDARY_CLOSED;
    job->nodata = RP_NODATA_WALL;
    src[0].shape = RP_SHAPE_UNIFORM;
    src[0].intensity = RP_INTENSITY_RATE;
    src[0].rate_m_per_s = 40e-3 / 3600.0;
    src[0].start_s = 0.0;
    src[0].end_s = INFINITY;
    src[1].shape = RP_SHAPE_DISK;
    src[1].intensity = RP_INTENSITY_DISCHARGE;
    src[1].discharge_m3_per_s = 2.0;
    src[1].center_x = 150.0;
    src[1].center_y = 400.5;
    src[1].radius_m = 60.0;
    src[1].start_s = 600.0;
    src[1].end_s = 3600.0;
    job->sources = src;
    job->n_sources = 2;
    job->end_s = 86400.0;
    job->step_s = 1800.0;
    job->output_every_s = 7200.0;
    job->solver.method = RP_METHOD_ALG;
    job->solver.r1 = 1.0;
    job->solver.r2 = 0.5;
    job->solver.r3 = 0.25;
    job->solver.r4 = 2.0;
    job->solver.theta = 1.0;
    job->solver.omega = 1.5;
    job->solver.tolerance = 1e-3;
    job->solver.max_iterations = 500;
    job->solver.fail_on_no_convergence = 1;
    job->output_dir = "jobs/out/bowl";
    job->lake_threshold_m = 1e-3;
    job->rasters = RP_RASTER_DEPTH | RP_RASTER_LAKES;
    job->format = "GTiff";
}

static void make_summary(rp_summary *s, const char *const *warnings, size_t n)
{
    memset(s, 0, sizeof *s);
    s->version = "0.1.0";
    s->method = "alg";
    s->method_reason = "asked for";
    s->formulation = "water: q, h, zeta; no p, nu";
    s->exit_status = RP_ERR_NOCONV;
    s->status_message = "step 3 did not converge \"quoted\" / slash";
    s->nx = 5;
    s->ny = 3;
    s->dx = 10.0;
    s->dy = 20.0;
    s->steps = 48;
    s->t_end_s = 86400.0;
    s->volume_in = 0.1;
    s->volume_stored = NAN;
    s->volume_out = INFINITY;
    s->mass_error_final = 1.2345678901234567e-17;
    s->mass_error_max_abs = -INFINITY;
    s->lake_count = 3;
    s->lake_area_m2 = 1500.0;
    s->lake_volume_m3 = 123.456;
    s->iterations_total = 5000000000L; /* beyond 32 bits */
    s->iterations_max = 500;
    s->steps_not_converged = 2;
    s->wall_seconds = 1.5;
    s->warnings = warnings;
    s->n_warnings = n;
}

static json_object *get(json_object *o, const char *path)
{
    /* "a.b.c" */
    char buf[128];
    snprintf(buf, sizeof buf, "%s", path);
    json_object *cur = o;
    for (char *tok = strtok(buf, "."); tok; tok = strtok(NULL, ".")) {
        json_object *next = NULL;
        if (!json_object_object_get_ex(cur, tok, &next))
            fail_msg("no member <%s> (in %s)", tok, path);
        cur = next;
    }
    return cur;
}

static double num(json_object *o, const char *path)
{
    json_object *v = get(o, path);
    assert_true(json_object_is_type(v, json_type_double) || json_object_is_type(v, json_type_int));
    return json_object_get_double(v);
}

static const char *str(json_object *o, const char *path)
{
    json_object *v = get(o, path);
    assert_true(json_object_is_type(v, json_type_string));
    return json_object_get_string(v);
}

static char *slurp(const char *path)
{
    FILE *f = fopen(path, "r");
    assert_non_null(f);
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *t = calloc((size_t)n + 1, 1);
    assert_non_null(t);
    assert_int_equal(fread(t, 1, (size_t)n, f), (size_t)n);
    fclose(f);
    return t;
}

static void test_fields(void **state)
{
    (void)state;
    rp_job job;
    rp_source src[2];
    make_job(&job, src);
    const char *warn[2] = {"jobs/bowl.yaml:4:3: rate is large", "second"};
    rp_summary s;
    make_summary(&s, warn, 2);
    char path[512];
    snprintf(path, sizeof path, "%s/summary.json", tu_dir);
    rp_error err = {0};
    assert_int_equal(rp_summary_write(path, &job, &s, &err), RP_OK);

    /* Strict JSON: no NaN/Infinity literals, which lenient parsers take. */
    char *text = slurp(path);
    json_tokener *tok = json_tokener_new();
    json_tokener_set_flags(tok, JSON_TOKENER_STRICT);
    json_object *strict = json_tokener_parse_ex(tok, text, (int)strlen(text));
    if (!strict)
        fail_msg("not strict JSON (%s):\n%s",
                 json_tokener_error_desc(json_tokener_get_error(tok)), text);
    json_object_put(strict);
    json_tokener_free(tok);
    assert_null(strstr(text, "nan"));
    assert_null(strstr(text, "inf"));
    assert_non_null(strstr(text, "\"in_m3\": 0.1,"));   /* shortest digits */
    assert_non_null(strstr(text, "data/bowl.tif"));     /* no "\/" */
    assert_true(text[strlen(text) - 1] == '\n');
    free(text);

    json_object *o = json_object_from_file(path);
    assert_non_null(o);
    assert_string_equal(str(o, "repose_version"), "0.1.0");
    assert_int_equal((int)num(o, "status.exit_code"), RP_ERR_NOCONV);
    assert_string_equal(str(o, "status.message"), "step 3 did not converge \"quoted\" / slash");
    assert_string_equal(str(o, "status.name"), rp_status_name(RP_ERR_NOCONV));
    assert_string_equal(str(o, "job_file"), "jobs/bowl.yaml");

    assert_string_equal(str(o, "job.dem"), "jobs/../data/bowl.tif");
    assert_int_equal((int)num(o, "job.band"), 1);
    assert_string_equal(str(o, "job.material"), "water");
    assert_string_equal(str(o, "job.boundary"), "closed");
    assert_string_equal(str(o, "job.nodata"), "wall");
    json_object *srcs = get(o, "job.sources");
    assert_int_equal(json_object_array_length(srcs), 2);
    json_object *s0 = json_object_array_get_idx(srcs, 0);
    json_object *s1 = json_object_array_get_idx(srcs, 1);
    assert_string_equal(str(s0, "shape"), rp_shape_name(RP_SHAPE_UNIFORM));
    assert_true(num(s0, "rate_m_per_s") == 40e-3 / 3600.0); /* exact */
    assert_true(json_object_is_type(get(s0, "end_s"), json_type_null)); /* never */
    assert_false(json_object_object_get_ex(s0, "center", NULL));
    assert_string_equal(str(s1, "shape"), rp_shape_name(RP_SHAPE_DISK));
    assert_true(num(s1, "discharge_m3_per_s") == 2.0);
    assert_false(json_object_object_get_ex(s1, "rate_m_per_s", NULL));
    json_object *c = get(s1, "center");
    assert_int_equal(json_object_array_length(c), 2);
    assert_true(json_object_get_double(json_object_array_get_idx(c, 1)) == 400.5);
    assert_true(num(s1, "radius_m") == 60.0);
    assert_true(num(s1, "start_s") == 600.0);
    assert_true(num(s1, "end_s") == 3600.0);
    assert_true(num(o, "job.time.end_s") == 86400.0);
    assert_true(num(o, "job.time.step_s") == 1800.0);
    assert_true(num(o, "job.time.output_every_s") == 7200.0);
    assert_string_equal(str(o, "job.solver.method"), rp_method_name(RP_METHOD_ALG));
    assert_true(num(o, "job.solver.r3") == 0.25);
    assert_true(num(o, "job.solver.omega") == 1.5);
    assert_true(num(o, "job.solver.tolerance") == 1e-3);
    assert_int_equal((int)num(o, "job.solver.max_iterations"), 500);
    assert_string_equal(str(o, "job.solver.on_no_convergence"), "fail");
    assert_string_equal(str(o, "job.output.dir"), "jobs/out/bowl");
    assert_string_equal(str(o, "job.output.format"), "GTiff");
    json_object *ras = get(o, "job.output.rasters");
    assert_int_equal(json_object_array_length(ras), 2);
    assert_string_equal(json_object_get_string(json_object_array_get_idx(ras, 0)), "depth");
    assert_string_equal(json_object_get_string(json_object_array_get_idx(ras, 1)), "lakes");

    assert_string_equal(str(o, "method.name"), "alg");
    assert_string_equal(str(o, "method.reason"), "asked for");
    assert_string_equal(str(o, "method.formulation"), "water: q, h, zeta; no p, nu");
    assert_int_equal((int)num(o, "grid.nx"), 5);
    assert_int_equal((int)num(o, "grid.ny"), 3);
    assert_true(num(o, "grid.dx_m") == 10.0);
    assert_true(num(o, "grid.dy_m") == 20.0);
    assert_int_equal((int)num(o, "steps"), 48);
    assert_true(num(o, "t_end_s") == 86400.0);
    assert_true(num(o, "volumes.in_m3") == 0.1);
    assert_true(json_object_is_type(get(o, "volumes.stored_m3"), json_type_null));
    assert_true(json_object_is_type(get(o, "volumes.out_m3"), json_type_null));
    assert_true(json_object_is_type(get(o, "volumes.mass_error_max_abs"), json_type_null));
    assert_true(num(o, "volumes.mass_error_final") == 1.2345678901234567e-17);
    assert_int_equal((int)num(o, "lakes.count"), 3);
    assert_true(num(o, "lakes.area_m2") == 1500.0);
    assert_true(num(o, "lakes.volume_m3") == 123.456);
    assert_true(json_object_get_int64(get(o, "iterations.total")) == 5000000000LL);
    assert_int_equal((int)num(o, "iterations.max_per_step"), 500);
    assert_int_equal((int)num(o, "iterations.steps_not_converged"), 2);
    assert_true(num(o, "wall_seconds") == 1.5);
    json_object *w = get(o, "warnings");
    assert_int_equal(json_object_array_length(w), 2);
    assert_string_equal(json_object_get_string(json_object_array_get_idx(w, 0)), warn[0]);
    json_object_put(o);
}

/* The audit fields: provenance, CRS, cells, largest lakes, the log's
 * notes, and the files list written only when given. */
static void test_audit_fields(void **state)
{
    (void)state;
    rp_job job;
    rp_source src[2];
    make_job(&job, src);
    rp_summary s;
    make_summary(&s, NULL, 0);
    s.commit = "v0.1.0-3-gabcdef";
    s.host = "node7";
    s.started_utc = "2026-01-02T03:04:05Z";
    s.finished_utc = "2026-01-02T03:05:00Z";
    s.job_file = "/abs/jobs/bowl.yaml";
    s.crs_wkt = "PROJCS[\"x\"]";
    s.epsg = 32633;
    s.cells_active = 10;
    s.cells_outlet = 3;
    s.cells_wall = 2;
    s.cells_nodata = 2;
    s.depth_max_m = 1.25;
    s.volume_lost = 0.5;
    rp_summary_lake lakes[2] = {{7, 300.0, 90.0, 1.25, 105.5, 410.0}, {2, 100.0, 5.0, 0.1, 1.0, 2.0}};
    s.lakes = lakes;
    s.n_lakes = 2;
    const char *log[2] = {"note: DEM <a.tif> is in feet", "warning: step 3 did not converge"};
    s.log_lines = log;
    s.n_log_lines = 2;
    char path[512];
    snprintf(path, sizeof path, "%s/audit.json", tu_dir);
    rp_error err = {0};
    assert_int_equal(rp_summary_write(path, &job, &s, &err), RP_OK);
    json_object *o = json_object_from_file(path);
    assert_non_null(o);
    assert_string_equal(str(o, "repose_commit"), "v0.1.0-3-gabcdef");
    assert_string_equal(str(o, "host"), "node7");
    assert_string_equal(str(o, "started_utc"), "2026-01-02T03:04:05Z");
    assert_string_equal(str(o, "finished_utc"), "2026-01-02T03:05:00Z");
    assert_string_equal(str(o, "job_file"), "/abs/jobs/bowl.yaml");
    assert_int_equal((int)num(o, "grid.crs.epsg"), 32633);
    assert_string_equal(str(o, "grid.crs.wkt"), "PROJCS[\"x\"]");
    assert_int_equal((int)num(o, "grid.cells.outlet"), 3);
    assert_int_equal((int)num(o, "grid.cells.nodata"), 2);
    assert_true(num(o, "depth_max_m") == 1.25);
    assert_true(num(o, "volumes.lost_m3") == 0.5);
    json_object *big = get(o, "lakes.largest");
    assert_int_equal(json_object_array_length(big), 2);
    json_object *l0 = json_object_array_get_idx(big, 0);
    assert_int_equal((int)num(l0, "id"), 7);
    assert_true(num(l0, "volume_m3") == 90.0);
    json_object *c = get(l0, "centroid");
    assert_true(json_object_get_double(json_object_array_get_idx(c, 0)) == 105.5);
    json_object *lg = get(o, "log");
    assert_int_equal(json_object_array_length(lg), 2);
    assert_string_equal(json_object_get_string(json_object_array_get_idx(lg, 1)), log[1]);
    assert_false(json_object_object_get_ex(o, "files", NULL)); /* not given: no list */
    json_object_put(o);

    rp_summary_file files[1] = {{"depth.tif", 1234, "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"}};
    s.files = files;
    s.n_files = 1;
    s.epsg = 0;
    assert_int_equal(rp_summary_write(path, &job, &s, &err), RP_OK);
    o = json_object_from_file(path);
    json_object *f0 = json_object_array_get_idx(get(o, "files"), 0);
    assert_string_equal(str(f0, "name"), "depth.tif");
    assert_int_equal((int)num(f0, "bytes"), 1234);
    assert_true(json_object_is_type(get(o, "grid.crs.epsg"), json_type_null));
    json_object_put(o);
}

static void test_no_job_no_warnings(void **state)
{
    (void)state;
    rp_summary s;
    make_summary(&s, NULL, 0);
    s.exit_status = RP_ERR_JOB;
    s.method = NULL;
    s.method_reason = NULL;
    char path[512];
    snprintf(path, sizeof path, "%s/failed.json", tu_dir);
    rp_error err = {0};
    assert_int_equal(rp_summary_write(path, NULL, &s, &err), RP_OK);
    json_object *o = json_object_from_file(path);
    assert_non_null(o);
    assert_true(json_object_is_type(get(o, "job"), json_type_null));
    assert_true(json_object_is_type(get(o, "method.name"), json_type_null));
    assert_int_equal(json_object_array_length(get(o, "warnings")), 0);
    assert_int_equal((int)num(o, "status.exit_code"), RP_ERR_JOB);
    json_object_put(o);
}

static void test_write_failures(void **state)
{
    (void)state;
    rp_summary s;
    make_summary(&s, NULL, 0);
    rp_error err = {0};
    assert_int_equal(rp_summary_write("/nonexistent_repose_dir/summary.json", NULL, &s, &err),
                     RP_ERR_OUTPUT);
    assert_non_null(strstr(err.msg, "cannot write </nonexistent_repose_dir/summary.json>: "));
    assert_non_null(strstr(err.msg, "No such file"));

    struct stat sb;
    if (stat("/dev/full", &sb) == 0 && S_ISCHR(sb.st_mode)) {
        assert_int_equal(rp_summary_write("/dev/full", NULL, &s, &err), RP_ERR_OUTPUT);
        assert_non_null(strstr(err.msg, "</dev/full>"));
        assert_int_equal(stat("/dev/full", &sb), 0);
        assert_true(S_ISCHR(sb.st_mode));
    }
    /* a folder in the way */
    assert_int_equal(rp_summary_write(tu_dir, NULL, &s, &err), RP_ERR_OUTPUT);
    assert_non_null(strstr(err.msg, tu_dir));
}

/* The streamed lake table (fill's summary): a failed write names the path
 * and removes only a regular file it wrote, never a device or a link. */
static void test_lake_table_failures(void **state)
{
    (void)state;
    rp_georef ref;
    memset(&ref, 0, sizeof ref);
    rp_error err = {0};
    struct stat sb;
    if (stat("/dev/full", &sb) == 0 && S_ISCHR(sb.st_mode)) {
        assert_int_equal(rp_lake_table_write("/dev/full", "{}", "depressions", NULL, 0, 1, &ref, 1,
                                             &err),
                         RP_ERR_OUTPUT);
        assert_non_null(strstr(err.msg, "cannot write </dev/full>: "));
        assert_int_equal(stat("/dev/full", &sb), 0);
        assert_true(S_ISCHR(sb.st_mode));
    }
    char path[4200];
    snprintf(path, sizeof path, "%s/table.json", tu_dir);
    assert_int_equal(rp_lake_table_write(path, "{\"a\": 1}", "depressions", NULL, 0, 1, &ref, 1,
                                         &err),
                     RP_OK);
    json_object *o = json_object_from_file(path);
    assert_non_null(o);
    assert_int_equal((int)num(o, "a"), 1);
    assert_int_equal(json_object_array_length(get(o, "depressions.rows")), 0);
    json_object_put(o);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fields),
        cmocka_unit_test(test_audit_fields),
        cmocka_unit_test(test_no_job_no_warnings),
        cmocka_unit_test(test_write_failures),
        cmocka_unit_test(test_lake_table_failures),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
