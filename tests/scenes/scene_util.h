/* scene_util.h - what the scene tests share: the quick/long split, a
 * scratch folder, job files, running build/repose (under valgrind when
 * VALGRIND=1), reading outputs back through the project's own raster
 * adapter and summary.json through json-c.  Header-only: each scene test
 * is one translation unit; include it after <cmocka.h>.  Every helper is
 * `static inline` (or marked unused), so a test may use any few of them.
 *
 * The quick/long split.  `make test` must stay under 5 minutes on the
 * project's 2 cores, so a case that takes more than about 20 s is a long
 * case: it runs only when REPOSE_LONG=1 (`make check-long`, which CI also
 * runs), and is counted as skipped otherwise.  Mark it in the test table,
 *     scene_long_test(test_x),            instead of cmocka_unit_test(test_x)
 * or at the top of the case,
 *     SCENE_LONG_CASE();
 * tests/run_all.sh --long runs the binaries whose source names either. */
#ifndef SCENE_UTIL_H
#define SCENE_UTIL_H

#include <json-c/json.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "repose/core/grid.h"
#include "repose/io/raster.h"

#ifndef cmocka_unit_test
#error "include <cmocka.h> before scene_util.h"
#endif

/* 1 when long cases run (REPOSE_LONG=1: make check-long). */
static inline int scene_long(void)
{
    const char *v = getenv("REPOSE_LONG");
    return v && !strcmp(v, "1");
}

/* A long case outside make check-long: skipped, and said so. */
static inline void scene_skip_long(void **state)
{
    (void)state;
    print_message("a long case: make check-long (REPOSE_LONG=1) runs it\n");
    skip();
}

#define SCENE_LONG_CASE()                                                                          \
    do {                                                                                           \
        if (!scene_long())                                                                         \
            scene_skip_long(NULL);                                                                 \
    } while (0)

/* A test-table entry like cmocka_unit_test(f), run only when scene_long(). */
#define scene_long_test(f) {#f, scene_long() ? f : scene_skip_long, NULL, NULL, NULL}

static char scene_dir[512] __attribute__((unused));

static inline const char *build_dir(void)
{
    const char *b = getenv("BUILD");
    return b && *b ? b : "build";
}

static inline void scene_setup_dir(void)
{
    snprintf(scene_dir, sizeof scene_dir, "/tmp/repose-scene-XXXXXX");
    if (!mkdtemp(scene_dir)) {
        perror("mkdtemp");
        exit(1);
    }
}

static inline void scene_cleanup_dir(void)
{
    char cmd[1024];
    if (getenv("KEEP"))
        return;
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", scene_dir);
    if (system(cmd) != 0)
        fprintf(stderr, "could not remove %s\n", scene_dir);
}

/* Run a shell command, return its exit status (or -1). */
static inline int sh(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static inline int sh(const char *fmt, ...)
{
    char cmd[8192];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(cmd, sizeof cmd, fmt, ap);
    va_end(ap);
    int rc = system(cmd);
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

/* Generate scene DEM `name` as DIR/name.tif (with NX cells across, or the
 * scene's default when 0); returns its path in a static buffer. */
static inline const char *make_dem(const char *name, int nx)
{
    static char path[1024];
    snprintf(path, sizeof path, "%s/%s-%d.tif", scene_dir, name, nx);
    if (sh("%s/mkdem %s %s %d", build_dir(), name, path, nx) != 0) {
        fprintf(stderr, "mkdem %s failed\n", name);
        exit(1);
    }
    return path;
}

/* Write a job file (printf format) as DIR/<name>.yaml; returns its path. */
static inline const char *write_job(const char *name, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));
static inline const char *write_job(const char *name, const char *fmt, ...)
{
    static char path[1024];
    snprintf(path, sizeof path, "%s/%s.yaml", scene_dir, name);
    FILE *f = fopen(path, "w");
    if (!f)
        exit(1);
    va_list ap;
    va_start(ap, fmt);
    vfprintf(f, fmt, ap);
    va_end(ap);
    fclose(f);
    return path;
}

/* repose run JOB --quiet; returns the exit status.  The log goes to
 * DIR/<job>.log so a failing test can show it; a log of an earlier run of
 * the same job is removed first (--log appends), so that what the test
 * reads from the log is this run's. */
static inline int run_job(const char *job)
{
    char p[1100];
    snprintf(p, sizeof p, "%s.log", job);
    unlink(p);
    snprintf(p, sizeof p, "%s.err", job);
    unlink(p);
    const char *vg = getenv("VALGRIND") && *getenv("VALGRIND") == '1'
                         ? "valgrind -q --error-exitcode=99 --leak-check=full " : "";
    return sh("%s%s/repose run '%s' --log '%s.log' --quiet 2>>'%s.err'", vg, build_dir(), job,
              job, job);
}

typedef struct {
    rp_georef ref;
    double *v;
    uint8_t *valid;
} raster;

static inline int read_raster(const char *path, int band, raster *r)
{
    rp_error err;
    memset(r, 0, sizeof *r);
    if (rp_raster_read_dem(path, band, RP_DEFAULT_MAX_CELLS, &r->v, &r->valid, &r->ref, &err)) {
        fprintf(stderr, "%s\n", err.msg);
        return -1;
    }
    return 0;
}

static inline void free_raster(raster *r)
{
    free(r->v);
    free(r->valid);
    rp_georef_free(&r->ref);
}

/* A number in summary.json by a dotted path ("volumes.in_m3"); NAN if absent. */
static inline double summary_num(const char *dir, const char *dotted)
{
    char path[1100], key[256];
    snprintf(path, sizeof path, "%s/summary.json", dir);
    json_object *root = json_object_from_file(path), *o = root;
    if (!root)
        return NAN;
    snprintf(key, sizeof key, "%s", dotted);
    for (char *tok = strtok(key, "."); tok && o; tok = strtok(NULL, "."))
        if (!json_object_object_get_ex(o, tok, &o))
            o = NULL;
    double v = o ? json_object_get_double(o) : NAN;
    json_object_put(root);
    return v;
}

#endif
