/* job_dem.c - what `dem:` names: one DEM, a glob pattern, or a list of
 * both, turned into the job's sorted list of distinct DEMs (job.h), and
 * the stem that names each tile's output folder.
 *
 * An entry is taken literally when it is a GDAL virtual file (/vsi...,
 * where a '?' starts a URL's query), when it has no glob character
 * (* ? [), or when a file of exactly that name exists (a tile called
 * "a[1].tif"); otherwise it is a pattern, expanded with glob(3) relative to
 * the job's folder, and a pattern that matches nothing is an error, except
 * that a name with a ':' may be GDAL's DRIVER:"file":sub syntax and is then
 * kept as it is.  Literal names are not checked
 * here: `repose validate` touches no raster, and a missing DEM is the
 * reader's error, at run time.  The list is then sorted by strcmp, so that
 * a batch (and a shard of it) is the same whatever order glob, the file
 * system or the user gave, and duplicates are dropped.
 *
 * A pattern walk is bounded: glob reads each directory its wildcards
 * reach, so "/x/x/x/x" written with stars in place of the x's would list
 * a whole file system; RP_JOB_GLOB_MAX_ENTRIES directory entries per
 * pattern are enough for any real tile folder and keep a hostile job from
 * hanging a cron run.
 */
#define _GNU_SOURCE /* GLOB_ALTDIRFUNC and glob_t's gl_* hooks */

#include "job_internal.h"

#include <dirent.h>
#include <glob.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/* glibc's glob recurses once per folder level of a pattern, each level
 * with a copy of the pattern on the stack: a pattern of 3000 slashes
 * overflows an 8 MiB stack (found by fuzz_job).  Runs of '/' are one
 * separator; past that, a real tile path has a few dozen levels. */
#define RP_JOB_GLOB_MAX_LEVELS 64
#define RP_JOB_GLOB_MAX_BYTES 4096

/* Overridable so that the fuzz build can keep each input fast. */
#ifndef RP_JOB_GLOB_MAX_ENTRIES
#define RP_JOB_GLOB_MAX_ENTRIES 1000000L
#endif

/* More DEMs than this in one job is a mistake (a pattern that reached
 * the wrong folder), not a batch: 5 10^4 tiles of 10^6 cells is already a
 * national LiDAR archive.  Count and total length are bounded so that the
 * list `repose validate` prints stays within the reader's limits (10^5
 * nodes, 16 MiB; job_yaml.c) and reloads. */
#define RP_JOB_MAX_DEMS 50000
#define RP_JOB_MAX_DEM_BYTES (4L * 1024L * 1024L)

/* ---- bounded glob ---- */

/* glob(3) has no user pointer for its directory hooks, so the budget of
 * the walk in progress is a thread-local counter; glob runs only inside
 * expand_pattern, which sets it first. */
static _Thread_local long glob_entries_left;

static void *glob_opendir(const char *name)
{
    return opendir(name);
}

static struct dirent *glob_readdir(void *d)
{
    if (glob_entries_left <= 0)
        return NULL; /* out of budget: end the listing; the caller reports it */
    glob_entries_left--;
    return readdir(d);
}

static void glob_closedir(void *d)
{
    closedir(d);
}

static int glob_lstat(const char *name, struct stat *st)
{
    return lstat(name, st);
}

static int glob_stat(const char *name, struct stat *st)
{
    return stat(name, st);
}

static int has_glob_char(const char *s)
{
    return strpbrk(s, "*?[") != NULL;
}

/* dir with glob's special characters escaped, then "/", then pattern: the
 * job's folder is a name, not a pattern. */
static char *escaped_join(const char *dir, const char *pattern)
{
    size_t nd = strlen(dir), np = strlen(pattern);
    char *out = malloc(2 * nd + 1 + np + 1);
    if (!out)
        return NULL;
    size_t k = 0;
    for (size_t i = 0; i < nd; i++) {
        if (strchr("*?[]\\", dir[i]))
            out[k++] = '\\';
        out[k++] = dir[i];
    }
    if (k > 0 && out[k - 1] != '/')
        out[k++] = '/';
    memcpy(out + k, pattern, np + 1);
    return out;
}

/* Is s valid UTF-8 (RFC 3629: no overlong forms, no surrogates, at most
 * U+10FFFF)?  YAML text is UTF-8, so a file name that is not cannot be
 * written into the resolved job. */
static int is_utf8(const unsigned char *s)
{
    while (*s) {
        unsigned c = *s++;
        int more = c < 0x80 ? 0 : (c & 0xE0) == 0xC0 ? 1 : (c & 0xF0) == 0xE0 ? 2
                 : (c & 0xF8) == 0xF0 ? 3 : -1;
        if (more < 0)
            return 0;
        unsigned v = more == 0 ? c : c & (0x3Fu >> more);
        for (int k = 0; k < more; k++, s++) {
            if ((*s & 0xC0) != 0x80)
                return 0;
            v = (v << 6) | (*s & 0x3Fu);
        }
        static const unsigned least[4] = {0, 0x80, 0x800, 0x10000};
        if (v < least[more] || v > 0x10FFFF || (v >= 0xD800 && v <= 0xDFFF))
            return 0;
    }
    return 1;
}

static rp_status push_dem(rp_job *job, char *name, rp_error *err)
{
    if (!name)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory listing the DEMs");
    if (job->n_dems >= RP_JOB_MAX_DEMS) {
        free(name);
        return rp_fail(err, RP_ERR_JOB, "more than %d DEMs in one job; split the batch",
                       RP_JOB_MAX_DEMS);
    }
    char **grown = realloc(job->dems, (job->n_dems + 1) * sizeof *grown);
    if (!grown) {
        free(name);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory listing the DEMs");
    }
    grown[job->n_dems++] = name;
    job->dems = grown;
    job->dem = job->dems[0];
    return RP_OK;
}

/* keep_if_none: an entry that may also be GDAL syntax is kept as a
 * literal name when it matches nothing.  Messages show at most the first
 * 200 bytes of the entry. */
static rp_status expand_pattern(rp_job *job, const char *entry, const char *where,
                                const char *path, int keep_if_none, rp_error *err)
{
    const char *dir = job->job_dir ? job->job_dir : ".";
    const char *more = strlen(entry) > 200 ? "..." : "";
    char *pattern = entry[0] == '/' ? strdup(entry) : escaped_join(dir, entry);
    if (!pattern)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory expanding <%.200s%s>", entry, more);
    size_t levels = 0, len = 0;
    for (size_t k = 0; pattern[k]; k++) {
        if (pattern[k] == '/' && len > 0 && pattern[len - 1] == '/')
            continue; /* "a//b" is "a/b" */
        levels += pattern[k] == '/';
        pattern[len++] = pattern[k];
    }
    pattern[len] = '\0';
    if (levels > RP_JOB_GLOB_MAX_LEVELS || len > RP_JOB_GLOB_MAX_BYTES) {
        free(pattern);
        return rp_fail(err, RP_ERR_JOB, "%s: %s: the pattern <%.200s%s> has %zu folder levels "
                       "and %zu bytes once joined to the job's folder; the limits are %d and %d",
                       where, path, entry, more, levels, len, RP_JOB_GLOB_MAX_LEVELS,
                       RP_JOB_GLOB_MAX_BYTES);
    }
    glob_t g;
    memset(&g, 0, sizeof g);
    g.gl_opendir = glob_opendir;
    g.gl_readdir = glob_readdir;
    g.gl_closedir = glob_closedir;
    g.gl_lstat = glob_lstat;
    g.gl_stat = glob_stat;
    glob_entries_left = RP_JOB_GLOB_MAX_ENTRIES;
    int rc = glob(pattern, GLOB_ALTDIRFUNC, NULL, &g);
    int none = rc == GLOB_NOMATCH || (rc == 0 && g.gl_pathc == 0);
    rp_status st = RP_OK;
    if (glob_entries_left <= 0)
        st = rp_fail(err, RP_ERR_JOB, "%s: %s: the pattern <%.200s%s> reads more than %ld "
                     "directory entries; name the tiles' folder more narrowly", where, path,
                     entry, more, (long)RP_JOB_GLOB_MAX_ENTRIES);
    else if (rc == GLOB_NOSPACE)
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory expanding <%.200s%s>", entry, more);
    else if (none && keep_if_none)
        st = push_dem(job, rp_job_dataset_in_dir(job->job_dir, entry), err);
    else if (none)
        st = rp_fail(err, RP_ERR_INPUT, "%s: %s: the pattern <%.200s%s> matches no file (looked "
                     "in <%s>)", where, path, entry, more, entry[0] == '/' ? "/" : dir);
    else if (rc != 0)
        st = rp_fail(err, RP_ERR_INPUT, "%s: %s: cannot read the folders of the pattern "
                     "<%.200s%s>", where, path, entry, more);
    else
        job->dem_batch = 1;
    for (size_t k = 0; rc == 0 && st == RP_OK && k < g.gl_pathc; k++) {
        if (!is_utf8((const unsigned char *)g.gl_pathv[k]))
            st = rp_fail(err, RP_ERR_INPUT, "%s: %s: the pattern <%.200s%s> matches a file whose "
                         "name is not UTF-8, which a job cannot name; rename it", where, path,
                         entry, more);
        else
            st = push_dem(job, strdup(g.gl_pathv[k]), err);
    }
    globfree(&g);
    free(pattern);
    return st;
}

rp_status rp_job_expand_dem(rp_job *job, const char *entry, const char *where,
                            const char *path, rp_error *err)
{
    if (strncmp(entry, "/vsi", 4) != 0 && has_glob_char(entry)) {
        char *literal = rp_job_path_in_dir(job->job_dir, entry);
        struct stat st;
        if (!literal)
            return rp_fail(err, RP_ERR_INTERNAL, "out of memory listing the DEMs");
        if (stat(literal, &st) == 0)
            return push_dem(job, literal, err);
        free(literal);
        return expand_pattern(job, entry, where, path, strchr(entry, ':') != NULL, err);
    }
    return push_dem(job, rp_job_dataset_in_dir(job->job_dir, entry), err);
}

/* ---- the list ---- */

static int by_name(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

rp_status rp_job_dems_sort_unique(rp_job *job, rp_error *err)
{
    size_t bytes = 0;
    for (size_t k = 0; k < job->n_dems; k++)
        bytes += strlen(job->dems[k]);
    if (bytes > (size_t)RP_JOB_MAX_DEM_BYTES)
        return rp_fail(err, RP_ERR_JOB, "the DEMs' names take %zu bytes, more than the limit of "
                       "%ld; split the batch", bytes, RP_JOB_MAX_DEM_BYTES);
    if (job->n_dems == 0)
        return RP_OK;
    qsort(job->dems, job->n_dems, sizeof *job->dems, by_name);
    size_t kept = 1;
    for (size_t k = 1; k < job->n_dems; k++) {
        if (strcmp(job->dems[k], job->dems[kept - 1]) == 0)
            free(job->dems[k]);
        else
            job->dems[kept++] = job->dems[k];
    }
    job->n_dems = kept;
    job->dem = job->dems[0];
    return RP_OK;
}

/* ---- stems ---- */

/* Append [s, s+n) to buf at *used with characters that do not belong in
 * a folder name replaced by '_'. */
static void put_clean(char *buf, size_t size, size_t *used, const char *s, size_t n)
{
    for (size_t k = 0; k < n; k++, (*used)++) {
        unsigned char c = (unsigned char)s[k];
        int ok = c >= 0x80 || (c > 0x20 && c != 0x7f && !strchr("/\\:*?\"<>|", c));
        if (*used + 1 < size)
            buf[*used] = ok ? (char)c : '_';
    }
}

/* The last path component of [s, s+n), trailing slashes dropped, then
 * without its extension; a component that is all dots keeps them. */
static void file_stem(const char *s, size_t n, const char **out, size_t *len)
{
    while (n > 1 && s[n - 1] == '/')
        n--;
    const char *base = s;
    for (size_t k = 0; k < n; k++)
        if (s[k] == '/' && k + 1 < n)
            base = s + k + 1;
    size_t nb = (size_t)(s + n - base);
    size_t cut = nb;
    for (size_t k = nb; k-- > 1;)
        if (base[k] == '.') {
            cut = k;
            break;
        }
    /* "..tif" would become "." and "..": keep such names whole */
    int dots_only = 1;
    for (size_t k = 0; k < cut; k++)
        if (base[k] != '.')
            dots_only = 0;
    *out = base;
    *len = dots_only ? nb : cut;
}

size_t rp_job_dem_stem(const char *dem, char *buf, size_t size)
{
    size_t used = 0;
    const char *s = dem;
    size_t n = strlen(dem);
    const char *q1 = strchr(dem, '"');
    const char *q2 = q1 ? strchr(q1 + 1, '"') : NULL;
    const char *stem;
    size_t len;
    if (q1 && q2 && !(strncmp(dem, "/vsi", 4) == 0)) {
        /* DRIVER:"file":sub -> stem of file, then _sub */
        file_stem(q1 + 1, (size_t)(q2 - q1 - 1), &stem, &len);
        put_clean(buf, size, &used, stem, len);
        const char *sub = q2[1] == ':' ? q2 + 2 : NULL;
        if (sub && *sub) {
            put_clean(buf, size, &used, "_", 1);
            put_clean(buf, size, &used, sub, strlen(sub));
        }
    } else {
        if (strncmp(dem, "/vsicurl", 8) == 0 && strchr(dem, '?'))
            n = (size_t)(strchr(dem, '?') - dem); /* a URL's query is no part of the name */
        file_stem(s, n, &stem, &len);
        put_clean(buf, size, &used, stem, len);
    }
    if (size > 0)
        buf[used < size ? used : size - 1] = '\0';
    return used;
}

/* First pair of DEMs with the same stem, or a stem unusable as a folder
 * name (a = b then).  Returns 1 and sets *a, *b when found.  O(n^2) on
 * stems would be 10^10 for a big batch: compare neighbours of a sorted
 * index instead. */
typedef struct {
    char *stem;
    size_t k;
} stem_entry;

static int by_stem(const void *a, const void *b)
{
    const stem_entry *x = a, *y = b;
    int c = strcmp(x->stem, y->stem);
    return c ? c : (x->k > y->k) - (x->k < y->k);
}

rp_status rp_job_dems_stem_clash(const rp_job *job, size_t *a, size_t *b, rp_error *err)
{
    stem_entry *e = calloc(job->n_dems ? job->n_dems : 1, sizeof *e);
    rp_status st = RP_OK;
    *a = *b = (size_t)-1;
    if (!e)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory checking the DEMs' names");
    for (size_t k = 0; k < job->n_dems && st == RP_OK; k++) {
        size_t n = rp_job_dem_stem(job->dems[k], NULL, 0);
        e[k].k = k;
        e[k].stem = malloc(n + 1);
        if (!e[k].stem) {
            st = rp_fail(err, RP_ERR_INTERNAL, "out of memory checking the DEMs' names");
            break;
        }
        rp_job_dem_stem(job->dems[k], e[k].stem, n + 1);
        if (n == 0 || strcmp(e[k].stem, ".") == 0 || strcmp(e[k].stem, "..") == 0) {
            *a = *b = k;
            goto done;
        }
    }
    if (st == RP_OK) {
        qsort(e, job->n_dems, sizeof *e, by_stem);
        for (size_t k = 1; k < job->n_dems; k++)
            if (strcmp(e[k].stem, e[k - 1].stem) == 0) {
                *a = e[k - 1].k;
                *b = e[k].k;
                break;
            }
    }
done:
    for (size_t k = 0; k < job->n_dems; k++)
        free(e[k].stem);
    free(e);
    return st;
}
