/* test_outdir.c - the output folder (outdir.c): staging and commit as a
 * set, the lock, and what a hostile co-user of the folder can plant.
 *
 * Each test works in a fresh temporary folder holding an output folder
 * `out` and a `victim` file outside it; whatever is planted in `out`, the
 * victim must stay byte for byte as it was, and nothing outside `out` may
 * appear or vanish.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "repose/io/outdir.h"
#include "repose/io/summary.h"

static char root[128], out[300], victim[300];
static const char victim_text[] = "the victim's own bytes\n";

static void path_in(char *buf, size_t n, const char *dir, const char *name)
{
    if (snprintf(buf, n, "%s/%s", dir, name) >= (int)n)
        fail_msg("path too long: %s/%s", dir, name);
}

static void write_file(const char *path, const char *text)
{
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs(text, f);
    assert_int_equal(fclose(f), 0);
}

static char *read_file(const char *path)
{
    static char buf[4096];
    FILE *f = fopen(path, "r");
    if (!f)
        return NULL;
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    buf[n] = 0;
    fclose(f);
    return buf;
}

static void victim_intact(void)
{
    char *t = read_file(victim);
    assert_non_null(t);
    assert_string_equal(t, victim_text);
}

static int setup(void **state)
{
    (void)state;
    snprintf(root, sizeof root, "/tmp/repose-test-outdir-XXXXXX");
    if (!mkdtemp(root))
        return -1;
    path_in(out, sizeof out, root, "out");
    path_in(victim, sizeof victim, root, "victim");
    write_file(victim, victim_text);
    return mkdir(out, 0777);
}

static int teardown(void **state)
{
    (void)state;
    char cmd[600];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", root);
    return system(cmd) == 0 ? 0 : -1;
}

/* Stage a file through the path a library would use. */
static void stage(rp_outdir *o, const char *name, const char *text)
{
    char p[4400];
    write_file(rp_outdir_path(o, name, p, sizeof p), text);
}

/* A summary.json listing the staged files (what the recipe writes). */
static void stage_summary(rp_outdir *o)
{
    rp_output_file *files;
    size_t n;
    rp_error e;
    assert_int_equal(rp_outdir_list(o, NULL, 0, &files, &n, &e), RP_OK);
    rp_summary_file *list = calloc(n ? n : 1, sizeof *list);
    assert_non_null(list);
    for (size_t k = 0; k < n; k++)
        list[k] = (rp_summary_file){files[k].name, files[k].bytes, files[k].sha256};
    rp_summary s;
    memset(&s, 0, sizeof s);
    s.version = "test";
    s.files = list;
    s.n_files = n;
    char p[4400];
    assert_int_equal(rp_summary_write(rp_outdir_path(o, "summary.json", p, sizeof p), NULL, &s, &e),
                     RP_OK);
    free(list);
    free(files);
}

static void commit_set(const char *a_text, const char *b_name)
{
    rp_outdir o;
    rp_error e;
    assert_int_equal(rp_outdir_open(&o, out, 0, &e), RP_OK);
    stage(&o, "a.tif", a_text);
    if (b_name)
        stage(&o, b_name, "b");
    stage_summary(&o);
    assert_int_equal(rp_outdir_commit(&o, &e), RP_OK);
    rp_outdir_close(&o);
}

/* Staged files appear only at the commit, summary.json with them; the
 * staging folder is 0700 and goes away. */
static void test_commit(void **state)
{
    (void)state;
    rp_outdir o;
    rp_error e;
    char p[600];
    assert_int_equal(rp_outdir_open(&o, out, 0, &e), RP_OK);
    struct stat sb;
    path_in(p, sizeof p, out, ".repose-partial");
    assert_int_equal(lstat(p, &sb), 0);
    assert_true(S_ISDIR(sb.st_mode) && (sb.st_mode & 0777) == 0700);
    stage(&o, "a.tif", "A");
    path_in(p, sizeof p, out, "a.tif");
    assert_int_equal(access(p, F_OK), -1);
    assert_true(rp_outdir_has(&o, "a.tif", 1));
    stage_summary(&o);
    assert_int_equal(rp_outdir_commit(&o, &e), RP_OK);
    assert_string_equal(read_file(p), "A");
    path_in(p, sizeof p, out, ".repose-partial");
    assert_int_equal(access(p, F_OK), -1);
    /* summary.json lists a.tif with its size and SHA-256 (of "A") */
    path_in(p, sizeof p, out, "summary.json");
    rp_summary_info in;
    assert_int_equal(rp_summary_parse(read_file(p), &in, &e), RP_OK);
    assert_int_equal(in.n_files, 1);
    assert_string_equal(in.files[0].name, "a.tif");
    assert_int_equal(in.files[0].bytes, 1);
    assert_string_equal(in.files[0].sha256,
                        "559aead08264d5795d3909718cdd05abd49572e84fe55590eef31a88a08fdffd");
    rp_summary_info_free(&in);
    rp_outdir_close(&o);
}

/* A rerun that writes fewer files removes what the previous summary.json
 * lists and it did not write, but only while the file is the one listed. */
static void test_stale_removed_only_when_proven(void **state)
{
    (void)state;
    char p[600];
    commit_set("A1", "b.asc");
    path_in(p, sizeof p, out, "b.asc");
    assert_int_equal(access(p, F_OK), 0);
    commit_set("A2", NULL);
    assert_int_equal(access(p, F_OK), -1); /* listed, unchanged: removed */
    /* a listed file changed since: kept */
    commit_set("A3", "c.nc");
    path_in(p, sizeof p, out, "c.nc");
    write_file(p, "the user edited this");
    commit_set("A4", NULL);
    assert_string_equal(read_file(p), "the user edited this");
    /* a forged summary.json naming a file outside: nothing outside goes */
    path_in(p, sizeof p, out, "summary.json");
    write_file(p, "{\"files\": [{\"name\": \"../victim\", \"bytes\": 23, \"sha256\": "
                  "\"0000000000000000000000000000000000000000000000000000000000000000\"}]}");
    commit_set("A5", NULL);
    victim_intact();
}

/* A second open is refused while the first holds the lock, naming it. */
static void test_lock(void **state)
{
    (void)state;
    rp_outdir a, b;
    rp_error e;
    assert_int_equal(rp_outdir_open(&a, out, 0, &e), RP_OK);
    assert_int_equal(rp_outdir_open(&b, out, 0, &e), RP_ERR_LOCKED);
    char pid[64];
    snprintf(pid, sizeof pid, "pid %ld", (long)getpid());
    assert_non_null(strstr(e.msg, pid));
    rp_outdir_discard(&a);
    rp_outdir_close(&a);
    assert_int_equal(rp_outdir_open(&b, out, 0, &e), RP_OK);
    rp_outdir_discard(&b);
    rp_outdir_close(&b);
}

/* Links planted at the lock and the staging folder are refused, and the
 * files they point at keep their bytes; a hard link at the lock too. */
static void test_planted_lock_and_stage(void **state)
{
    (void)state;
    rp_outdir o;
    rp_error e;
    char p[600], vd[600], keep[600];
    path_in(p, sizeof p, out, ".repose.lock");
    assert_int_equal(symlink(victim, p), 0);
    assert_int_equal(rp_outdir_open(&o, out, 0, &e), RP_ERR_OUTPUT);
    assert_non_null(strstr(e.msg, "symbolic link"));
    victim_intact();
    unlink(p);
    assert_int_equal(link(victim, p), 0);
    assert_int_equal(rp_outdir_open(&o, out, 0, &e), RP_ERR_OUTPUT);
    victim_intact();
    unlink(p);
    /* the staging folder as a link to a folder with a file in it */
    path_in(vd, sizeof vd, root, "victimdir");
    assert_int_equal(mkdir(vd, 0777), 0);
    path_in(keep, sizeof keep, vd, "keep.txt");
    write_file(keep, "keep");
    path_in(p, sizeof p, out, ".repose-partial");
    assert_int_equal(symlink(vd, p), 0);
    assert_int_equal(rp_outdir_open(&o, out, 0, &e), RP_ERR_OUTPUT);
    assert_non_null(strstr(e.msg, "not a folder"));
    assert_string_equal(read_file(keep), "keep");
    unlink(p);
    /* a real folder that others may write into is not ours either */
    assert_int_equal(mkdir(p, 0777), 0);
    assert_int_equal(chmod(p, 0777), 0);
    write_file(keep, "keep");
    assert_int_equal(rp_outdir_open(&o, out, 0, &e), RP_ERR_OUTPUT);
    assert_non_null(strstr(e.msg, "mode 777"));
    rmdir(p);
}

/* A link planted at an output name or summary.json is replaced by the
 * rename, never written through; a folder at an output name stops the
 * commit before anything moves. */
static void test_planted_outputs(void **state)
{
    (void)state;
    rp_outdir o;
    rp_error e;
    char p[600], q[600];
    path_in(p, sizeof p, out, "a.tif");
    assert_int_equal(symlink(victim, p), 0);
    path_in(q, sizeof q, out, "summary.json");
    assert_int_equal(symlink(victim, q), 0);
    commit_set("new", NULL);
    victim_intact();
    struct stat sb;
    assert_int_equal(lstat(p, &sb), 0);
    assert_true(S_ISREG(sb.st_mode));
    assert_string_equal(read_file(p), "new");
    /* a folder where an output goes */
    path_in(p, sizeof p, out, "d.tif");
    assert_int_equal(mkdir(p, 0777), 0);
    assert_int_equal(rp_outdir_open(&o, out, 0, &e), RP_OK);
    stage(&o, "a.tif", "newer");
    stage(&o, "d.tif", "d");
    stage_summary(&o);
    assert_int_equal(rp_outdir_commit(&o, &e), RP_ERR_OUTPUT);
    assert_non_null(strstr(e.msg, "nothing was moved"));
    path_in(p, sizeof p, out, "a.tif");
    assert_string_equal(read_file(p), "new"); /* the previous set stands */
    rp_outdir_discard(&o);
    rp_outdir_close(&o);
}

/* A run killed inside a commit left summary.json staged: the next open
 * finishes the move (roll forward) before anything else. */
static void test_roll_forward(void **state)
{
    (void)state;
    rp_outdir o;
    rp_error e;
    char p[600];
    assert_int_equal(rp_outdir_open(&o, out, 0, &e), RP_OK);
    stage(&o, "a.tif", "finished");
    stage_summary(&o);
    rp_outdir_close(&o); /* "killed" before the commit */
    assert_int_equal(rp_outdir_open(&o, out, 0, &e), RP_OK);
    assert_true(o.rolled_forward);
    path_in(p, sizeof p, out, "a.tif");
    assert_string_equal(read_file(p), "finished");
    path_in(p, sizeof p, out, "summary.json");
    assert_int_equal(access(p, F_OK), 0);
    rp_outdir_discard(&o);
    rp_outdir_close(&o);
}

/* A killed run's staging folder is emptied by the next run, not kept;
 * --resume (KEEP) keeps it; reading never follows a link. */
static void test_leftovers_and_read(void **state)
{
    (void)state;
    rp_outdir o;
    rp_error e;
    assert_int_equal(rp_outdir_open(&o, out, 0, &e), RP_OK);
    stage(&o, "checkpoint.h5", "ck");
    rp_outdir_close(&o);
    assert_int_equal(rp_outdir_open(&o, out, RP_OUTDIR_KEEP, &e), RP_OK);
    assert_true(rp_outdir_has(&o, "checkpoint.h5", 1));
    rp_outdir_close(&o);
    assert_int_equal(rp_outdir_open(&o, out, 0, &e), RP_OK);
    assert_false(rp_outdir_has(&o, "checkpoint.h5", 1));
    char p[600], *text = (char *)1;
    path_in(p, sizeof p, out, "summary.json");
    assert_int_equal(symlink(victim, p), 0);
    assert_int_equal(rp_outdir_read(&o, "summary.json", 0, 1 << 20, &text, &e), RP_OK);
    assert_null(text);
    unlink(p);
    rp_outdir_discard(&o);
    rp_outdir_close(&o);
}

/* The folder itself: a link at a name repose chose (a tile) is refused. */
static void test_tile_folder_link(void **state)
{
    (void)state;
    rp_outdir o;
    rp_error e;
    char p[600], vd[600];
    path_in(vd, sizeof vd, root, "elsewhere");
    assert_int_equal(mkdir(vd, 0777), 0);
    path_in(p, sizeof p, out, "tile1");
    assert_int_equal(symlink(vd, p), 0);
    assert_int_equal(rp_outdir_open(&o, p, RP_OUTDIR_OURS, &e), RP_ERR_OUTPUT);
    char q[700];
    path_in(q, sizeof q, vd, ".repose.lock");
    assert_int_equal(access(q, F_OK), -1);
}

/* Messages show the staging folder, not /proc/self/fd. */
static void test_unmask(void **state)
{
    (void)state;
    rp_outdir o;
    rp_error e;
    assert_int_equal(rp_outdir_open(&o, out, 0, &e), RP_OK);
    char p[4400], msg[8192];
    snprintf(msg, sizeof msg, "cannot write <%s>", rp_outdir_path(&o, "x.tif", p, sizeof p));
    rp_outdir_unmask(&o, msg, sizeof msg);
    char want[4400];
    snprintf(want, sizeof want, "cannot write <%s/.repose-partial/x.tif>", out);
    assert_string_equal(msg, want);
    rp_outdir_discard(&o);
    rp_outdir_close(&o);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_commit, setup, teardown),
        cmocka_unit_test_setup_teardown(test_stale_removed_only_when_proven, setup, teardown),
        cmocka_unit_test_setup_teardown(test_lock, setup, teardown),
        cmocka_unit_test_setup_teardown(test_planted_lock_and_stage, setup, teardown),
        cmocka_unit_test_setup_teardown(test_planted_outputs, setup, teardown),
        cmocka_unit_test_setup_teardown(test_roll_forward, setup, teardown),
        cmocka_unit_test_setup_teardown(test_leftovers_and_read, setup, teardown),
        cmocka_unit_test_setup_teardown(test_tile_folder_link, setup, teardown),
        cmocka_unit_test_setup_teardown(test_unmask, setup, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
