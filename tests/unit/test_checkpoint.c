/* test_checkpoint.c - checkpoints (checkpoint.h, checkpoint_h5.c): the
 * round trip gives back every field and every value bit for bit (what
 * --resume relies on to end where an uninterrupted run ends); a
 * checkpoint of another job, another method, or another size is refused
 * with RP_ERR_INPUT naming what differs, and so are a missing file, junk,
 * a truncated file, an empty one, and one whose bytes were changed after
 * it was written (a flipped bit of the surface or of a meta field);
 * writing is whole or not at all (no .partial left behind; a failed write
 * keeps the previous checkpoint). */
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

#include "repose/io/checkpoint.h"
#include "test_util.h"

enum { NH = 37, NS = 101 };

static const char *JOB = "dem: \"/data/tile.tif\"\ntime: {end_s: 7200, step_s: 600}\n"
                         "solver: {method: alg, r1: 30}\n";

static rp_checkpoint_meta sample_meta(void)
{
    rp_checkpoint_meta m;
    memset(&m, 0, sizeof m);
    m.step = 123456789;
    m.t_s = 7403.25;
    m.next_out_s = 9000.0 + 1.0 / 3.0;
    m.volume_in = 1.0e6 / 7.0;
    m.volume_out = 2.5e-17;
    m.mass_error_max_abs = 3.1e-13;
    m.iterations_total = 9876543210L;
    m.steps_not_converged = 3;
    m.iterations_max = 2000;
    m.wall_seconds = 12.75;
    m.snapshots = 41;
    return m;
}

/* values that a lossy path would change: thirds, subnormals, huge,
 * negative zero */
static void sample_arrays(double *h, double *s)
{
    for (int k = 0; k < NH; k++)
        h[k] = 100.0 + k / 3.0 + (k % 5 == 0 ? 1e-300 : 0.0);
    h[3] = -0.0;
    h[4] = 4.9e-324;
    for (int k = 0; k < NS; k++)
        s[k] = sin(k) * pow(10.0, (k % 21) - 10);
}

static int setup(void **state)
{
    (void)state;
    return tu_dir_make("checkpoint");
}

static int teardown(void **state)
{
    (void)state;
    return tu_dir_remove();
}

static void write_sample(const char *path)
{
    rp_checkpoint_meta m = sample_meta();
    double h[NH], s[NS];
    rp_error err;
    sample_arrays(h, s);
    assert_int_equal(rp_checkpoint_write(path, &m, JOB, "alg", h, NH, s, NS, &err), RP_OK);
}

static void test_round_trip_is_exact(void **state)
{
    (void)state;
    const char *path = tu_path("rt.h5");
    write_sample(path);
    /* whole or not at all: the staging name is gone */
    char part[512];
    snprintf(part, sizeof part, "%s.partial", path);
    assert_int_not_equal(access(part, F_OK), 0);
    rp_checkpoint_meta m, want = sample_meta();
    memset(&m, 0xab, sizeof m);
    double h[NH], s[NS], h0[NH], s0[NS];
    rp_error err;
    sample_arrays(h0, s0);
    assert_int_equal(rp_checkpoint_read(path, JOB, "alg", &m, h, NH, s, NS, &err), RP_OK);
    assert_memory_equal(h, h0, sizeof h);
    assert_memory_equal(s, s0, sizeof s);
    assert_int_equal(m.step, want.step);
    assert_memory_equal(&m.t_s, &want.t_s, sizeof(double));
    assert_memory_equal(&m.next_out_s, &want.next_out_s, sizeof(double));
    assert_memory_equal(&m.volume_in, &want.volume_in, sizeof(double));
    assert_memory_equal(&m.volume_out, &want.volume_out, sizeof(double));
    assert_memory_equal(&m.mass_error_max_abs, &want.mass_error_max_abs, sizeof(double));
    assert_int_equal(m.iterations_total, want.iterations_total);
    assert_int_equal(m.steps_not_converged, want.steps_not_converged);
    assert_int_equal(m.iterations_max, want.iterations_max);
    assert_memory_equal(&m.wall_seconds, &want.wall_seconds, sizeof(double));
    assert_int_equal(m.snapshots, want.snapshots);
}

/* No solver state (the direct method keeps none): m = 0 both ways; and a
 * second write replaces the first. */
static void test_empty_state_and_rewrite(void **state)
{
    (void)state;
    const char *path = tu_path("empty.h5");
    write_sample(path);
    rp_checkpoint_meta m = sample_meta(), back;
    m.step = 7;
    double h[NH], s[NS];
    rp_error err;
    sample_arrays(h, s);
    h[0] = 55.5;
    assert_int_equal(rp_checkpoint_write(path, &m, JOB, "direct", h, NH, NULL, 0, &err), RP_OK);
    double hb[NH];
    assert_int_equal(rp_checkpoint_read(path, JOB, "direct", &back, hb, NH, NULL, 0, &err), RP_OK);
    assert_int_equal(back.step, 7);
    assert_true(hb[0] == 55.5);
    /* the rewrite is the whole file: the old state is gone */
    assert_int_equal(rp_checkpoint_read(path, JOB, "direct", &back, hb, NH, s, NS, &err),
                     RP_ERR_INPUT);
}

static void expect_refused(const char *path, const char *job, const char *method, size_t n,
                           size_t m, const char *piece)
{
    rp_checkpoint_meta meta;
    double h[NH + 1], s[NS + 1];
    rp_error err;
    err.msg[0] = 0;
    rp_status st = rp_checkpoint_read(path, job, method, &meta, h, n, s, m, &err);
    print_message("%s: %s\n", piece, err.msg);
    assert_int_equal(st, RP_ERR_INPUT);
    assert_non_null(strstr(err.msg, piece));
    assert_non_null(strstr(err.msg, path));
}

static void test_wrong_job_method_or_size_refused(void **state)
{
    (void)state;
    const char *path = tu_path("job.h5");
    write_sample(path);
    /* one character of the resolved job differs */
    char other[512];
    snprintf(other, sizeof other, "%s", JOB);
    other[strlen(other) - 3] = '1';
    expect_refused(path, other, "alg", NH, NS, "another job");
    expect_refused(path, "", "alg", NH, NS, "another job");
    expect_refused(path, JOB, "sand", NH, NS, "method alg, not sand");
    expect_refused(path, JOB, "alg", NH - 1, NS, "does not fit");
    expect_refused(path, JOB, "alg", NH + 1, NS, "does not fit");
    expect_refused(path, JOB, "alg", NH, NS + 1, "does not fit");
    expect_refused(path, JOB, "alg", NH, 0, "does not fit");
}

static void write_bytes(const char *path, const void *b, size_t n)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(b, 1, n, f), n);
    assert_int_equal(fclose(f), 0);
}

static void test_missing_junk_truncated_refused(void **state)
{
    (void)state;
    expect_refused(tu_path("none.h5"), JOB, "alg", NH, NS, "none.h5");
    write_bytes(tu_path("empty.h5"), "", 0);
    expect_refused(tu_path("empty.h5"), JOB, "alg", NH, NS, "empty.h5");
    write_bytes(tu_path("junk.h5"), "this is not an HDF5 file\n", 25);
    expect_refused(tu_path("junk.h5"), JOB, "alg", NH, NS, "junk.h5");
    /* a folder where the file should be */
    assert_int_equal(mkdir(tu_path("dir.h5"), 0700), 0);
    expect_refused(tu_path("dir.h5"), JOB, "alg", NH, NS, "dir.h5");
    /* a good checkpoint cut at every eighth of its length */
    const char *good = tu_path("good.h5");
    write_sample(good);
    FILE *f = fopen(good, "rb");
    assert_non_null(f);
    static unsigned char buf[1 << 20];
    size_t len = fread(buf, 1, sizeof buf, f);
    fclose(f);
    assert_true(len > 0 && len < sizeof buf);
    for (int e = 1; e < 8; e++) {
        const char *cut = tu_path("cut.h5");
        write_bytes(cut, buf, len * e / 8);
        expect_refused(cut, JOB, "alg", NH, NS, "cut.h5");
    }
}

/* Changed bytes: a checkpoint read back after a bit of its surface, or of
 * one of its meta fields, flipped on disk must be refused, not resumed
 * from (a resumed run would go on from a state nobody computed: a silent
 * wrong answer).  The bytes are found by their values. */
static rp_status flip_and_read(const char *good, double value, const char *what)
{
    FILE *f = fopen(good, "rb");
    assert_non_null(f);
    static unsigned char buf[1 << 20];
    size_t len = fread(buf, 1, sizeof buf, f), at = len;
    fclose(f);
    for (size_t i = 0; i + sizeof value <= len; i++)
        if (!memcmp(buf + i, &value, sizeof value)) {
            at = i;
            break;
        }
    assert_true(at < len); /* stored as the float64 it was */
    buf[at + 2] ^= 0x10;   /* a bit of the mantissa */
    const char *bad = tu_path("flipped.h5");
    write_bytes(bad, buf, len);
    rp_checkpoint_meta meta;
    double h[NH], s[NS];
    rp_error err;
    err.msg[0] = 0;
    rp_status st = rp_checkpoint_read(bad, JOB, "alg", &meta, h, NH, s, NS, &err);
    print_message("a bit of %s flipped: %s%s\n", what, st ? "refused: " : "READ AS GOOD",
                  st ? err.msg : "");
    return st;
}

static void test_changed_bytes_refused(void **state)
{
    (void)state;
    const char *good = tu_path("flip-src.h5");
    write_sample(good);
    double h[NH], s[NS];
    sample_arrays(h, s);
    rp_status a = flip_and_read(good, h[10], "the surface h");
    rp_status b = flip_and_read(good, sample_meta().t_s, "the time reached (t_s)");
    assert_int_equal(a, RP_ERR_INPUT);
    assert_int_equal(b, RP_ERR_INPUT);
}

/* A write that cannot be done fails with RP_ERR_OUTPUT naming the file and
 * leaves the previous checkpoint as it was. */
static void test_failed_write_keeps_the_previous(void **state)
{
    (void)state;
    const char *path = tu_path("keep.h5");
    write_sample(path);
    /* the staging name is taken by a folder: the write cannot start */
    char part[512];
    snprintf(part, sizeof part, "%s.partial", path);
    assert_int_equal(mkdir(part, 0700), 0);
    rp_checkpoint_meta m = sample_meta();
    m.step = 1;
    double h[NH], s[NS];
    rp_error err;
    sample_arrays(h, s);
    err.msg[0] = 0;
    assert_int_equal(rp_checkpoint_write(path, &m, JOB, "alg", h, NH, s, NS, &err),
                     RP_ERR_OUTPUT);
    assert_non_null(strstr(err.msg, "keep.h5"));
    rp_checkpoint_meta back;
    assert_int_equal(rp_checkpoint_read(path, JOB, "alg", &back, h, NH, s, NS, &err), RP_OK);
    assert_int_equal(back.step, sample_meta().step);
    /* a folder that does not exist */
    assert_int_equal(rp_checkpoint_write(tu_path("no/such/dir/c.h5"), &m, JOB, "alg", h, NH, s,
                                         NS, &err),
                     RP_ERR_OUTPUT);
    assert_non_null(strstr(err.msg, "c.h5"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_round_trip_is_exact),
        cmocka_unit_test(test_empty_state_and_rewrite),
        cmocka_unit_test(test_wrong_job_method_or_size_refused),
        cmocka_unit_test(test_missing_junk_truncated_refused),
        cmocka_unit_test(test_changed_bytes_refused),
        cmocka_unit_test(test_failed_write_keeps_the_previous),
    };
    return cmocka_run_group_tests_name("checkpoint", tests, setup, teardown);
}
