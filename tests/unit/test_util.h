/* test_util.h - the scratch folder of the unit tests that make files.
 *
 * tu_dir_make(TAG) creates a fresh folder /tmp/repose-TAG-XXXXXX
 * (mkdtemp: mode 0700, a name nobody else holds) and keeps its real path
 * in tu_dir, for tests that compare resolved paths; tu_path(NAME) is
 * tu_dir/NAME; tu_dir_remove() removes the folder and everything in it,
 * depth first, never following a symbolic link (a link is removed, not
 * what it points to), and only what lies inside the folder this test
 * made.  KEEP=1 keeps the folder and says where it is.  Header-only;
 * every helper is `static inline`, so a test uses the ones it needs.
 * Usual use, as cmocka group fixtures:
 *
 *     static int setup(void **s) { (void)s; return tu_dir_make("series"); }
 *     static int teardown(void **s) { (void)s; return tu_dir_remove(); }
 */
#ifndef TEST_UTIL_H
#define TEST_UTIL_H

#include <dirent.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* short, so that the tests' path buffers hold tu_dir plus a file name */
static char tu_dir[200] __attribute__((unused));

static inline int tu_dir_make(const char *tag)
{
    char tmpl[PATH_MAX], real[PATH_MAX];
    snprintf(tmpl, sizeof tmpl, "/tmp/repose-%.40s-XXXXXX", tag);
    if (!mkdtemp(tmpl) || !realpath(tmpl, real)) {
        perror("test_util: mkdtemp");
        return -1;
    }
    if (strlen(real) >= sizeof tu_dir) {
        fprintf(stderr, "test_util: %s is too long a name\n", real);
        rmdir(tmpl);
        return -1;
    }
    strcpy(tu_dir, real);
    return 0;
}

/* tu_dir/name, in one of four rotating buffers (so that a few may be used
 * in one expression). */
static inline const char *tu_path(const char *name)
{
    static char buf[4][sizeof tu_dir + 256];
    static int next;
    char *b = buf[next++ % 4];
    snprintf(b, sizeof buf[0], "%s/%s", tu_dir, name);
    return b;
}

/* Remove path and, when it is a folder (not a link to one), all inside it. */
static inline int tu_remove_tree(const char *path)
{
    struct stat sb;
    if (lstat(path, &sb) != 0)
        return -1;
    if (!S_ISDIR(sb.st_mode))
        return unlink(path);
    DIR *d = opendir(path);
    if (!d)
        return -1;
    int rc = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, ".."))
            continue;
        char sub[PATH_MAX];
        if (snprintf(sub, sizeof sub, "%s/%s", path, e->d_name) >= (int)sizeof sub) {
            rc = -1;
            continue;
        }
        if (tu_remove_tree(sub) != 0)
            rc = -1;
    }
    closedir(d);
    return rmdir(path) == 0 ? rc : -1;
}

static inline int tu_dir_remove(void)
{
    if (!tu_dir[0])
        return 0;
    if (getenv("KEEP")) {
        fprintf(stderr, "kept %s\n", tu_dir);
        return 0;
    }
    int rc = tu_remove_tree(tu_dir);
    if (rc != 0)
        fprintf(stderr, "test_util: could not remove all of %s\n", tu_dir);
    tu_dir[0] = 0;
    return rc;
}

#endif
