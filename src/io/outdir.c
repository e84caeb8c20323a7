/* outdir.c - staging outputs and moving them into place as a set, never
 * through a link; see outdir.h.
 *
 * Every operation after rp_outdir_open is relative to a descriptor of the
 * output folder or of the staging folder (openat, renameat, unlinkat with
 * O_NOFOLLOW or AT_SYMLINK_NOFOLLOW), so a name planted or swapped in the
 * folder by someone else is at worst replaced (a rename over a link
 * replaces the link), never followed.
 */
#define _GNU_SOURCE
#include "repose/io/outdir.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "repose/io/summary.h"

#define SUMMARY "summary.json"
#define MAX_SUMMARY_BYTES (64L * 1024 * 1024)

void rp_outdir_init(rp_outdir *o)
{
    memset(o, 0, sizeof *o);
    o->dir_fd = o->stage_fd = o->lock_fd = -1;
}

/* mkdir -p: every missing component of path; *made says whether the last
 * one was created here. */
static int make_dirs(const char *path, int *made)
{
    char buf[4096];
    size_t n = strlen(path);
    *made = 0;
    if (n >= sizeof buf) {
        errno = ENAMETOOLONG;
        return -1;
    }
    memcpy(buf, path, n + 1);
    while (n > 1 && buf[n - 1] == '/')
        buf[--n] = 0;
    for (size_t k = 1; k <= n; k++) {
        if (buf[k] != '/' && buf[k] != 0)
            continue;
        char c = buf[k];
        buf[k] = 0;
        int rc = mkdir(buf, 0777);
        if (rc != 0 && errno != EEXIST)
            return -1;
        if (k == n)
            *made = rc == 0;
        buf[k] = c;
    }
    return 0;
}

/* Open the output folder itself.  Its path is the user's; a link as its
 * last component is followed only when this user or root made it, and
 * never for a name repose chose or a folder made just now. */
static rp_status open_dir(rp_outdir *o, int flags, int made, rp_error *err)
{
    struct stat sb;
    int nofollow = 1;
    if (lstat(o->dir, &sb) == 0 && S_ISLNK(sb.st_mode)) {
        if ((flags & RP_OUTDIR_OURS) || made)
            return rp_fail(err, RP_ERR_OUTPUT, "output folder <%s> is a symbolic link, and its name "
                           "is one repose chose: refusing to follow it (remove the link)", o->dir);
        if (sb.st_uid != geteuid() && sb.st_uid != 0)
            return rp_fail(err, RP_ERR_OUTPUT, "output folder <%s> is a symbolic link owned by "
                           "uid %ld, not by this user (uid %ld) or root: refusing to follow it",
                           o->dir, (long)sb.st_uid, (long)geteuid());
        nofollow = 0;
    }
    o->dir_fd = open(o->dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC | (nofollow ? O_NOFOLLOW : 0));
    if (o->dir_fd < 0)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot open output folder <%s>: %s", o->dir,
                       errno == ELOOP ? "it became a symbolic link" : strerror(errno));
    return RP_OK;
}

static rp_status take_lock(rp_outdir *o, rp_error *err)
{
    char who[256] = "";
    int fd = openat(o->dir_fd, o->lock_name,
                    O_RDWR | O_CREAT | O_NOFOLLOW | O_CLOEXEC | O_NONBLOCK | O_NOCTTY, 0644);
    if (fd < 0 && errno == ELOOP)
        return rp_fail(err, RP_ERR_OUTPUT, "lock <%s/%s> is a symbolic link, which repose did not "
                       "make and will not follow: remove it", o->dir, o->lock_name);
    if (fd < 0)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write in output folder <%s>: %s", o->dir,
                       strerror(errno));
    struct stat sb;
    memset(&sb, 0, sizeof sb);
    if (fstat(fd, &sb) != 0 || !S_ISREG(sb.st_mode) || sb.st_nlink != 1) {
        close(fd);
        return rp_fail(err, RP_ERR_OUTPUT, "lock <%s/%s> is not a plain file of its own (%s): "
                       "repose will not write into it; remove it", o->dir, o->lock_name,
                       S_ISREG(sb.st_mode) ? "it has other hard links" : "not a regular file");
    }
    if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
        int e = errno;
        ssize_t n = pread(fd, who, sizeof who - 1, 0);
        close(fd);
        if (e != EWOULDBLOCK)
            return rp_fail(err, RP_ERR_OUTPUT, "cannot lock output folder <%s>: %s", o->dir,
                           strerror(e));
        who[n > 0 ? n : 0] = 0;
        who[strcspn(who, "\n")] = 0;
        return rp_fail(err, RP_ERR_LOCKED,
                       "output folder <%s> is in use by another repose run (%s); wait for it "
                       "or choose another output.dir", o->dir, who[0] ? who : "pid unknown");
    }
    char line[256], ts[32];
    time_t t = time(NULL);
    struct tm tm;
    gmtime_r(&t, &tm);
    strftime(ts, sizeof ts, "%Y-%m-%dT%H:%M:%SZ", &tm);
    int len = snprintf(line, sizeof line, "pid %ld, started %s\n", (long)getpid(), ts);
    if (ftruncate(fd, 0) != 0 || pwrite(fd, line, (size_t)len, 0) != len) {
        close(fd);
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write the lock in <%s>: %s", o->dir,
                       strerror(errno));
    }
    o->lock_fd = fd;
    return RP_OK;
}

/* Names are read with a directory stream of a duplicate descriptor, so
 * that closing the stream leaves fd open.  fn gets each entry but . and
 * ..; a non-zero return stops the walk and is returned. */
static int each_entry(int fd, int (*fn)(void *ctx, int fd, const char *name), void *ctx)
{
    int dup_fd = fcntl(fd, F_DUPFD_CLOEXEC, 0);
    DIR *d = dup_fd >= 0 ? fdopendir(dup_fd) : NULL;
    if (!d) {
        if (dup_fd >= 0)
            close(dup_fd);
        return -1;
    }
    rewinddir(d);
    struct dirent *e;
    int rc = 0;
    while (rc == 0 && (e = readdir(d)))
        if (strcmp(e->d_name, ".") && strcmp(e->d_name, ".."))
            rc = fn(ctx, fd, e->d_name);
    closedir(d);
    return rc;
}

static int is_kind(int fd, const char *name, mode_t kind)
{
    struct stat sb;
    return fstatat(fd, name, &sb, AT_SYMLINK_NOFOLLOW) == 0 && (sb.st_mode & S_IFMT) == kind;
}

/* Everything but folders goes: a link is removed itself, never followed. */
static int unlink_entry(void *ctx, int fd, const char *name)
{
    (void)ctx;
    if (!is_kind(fd, name, S_IFDIR))
        unlinkat(fd, name, 0);
    return 0;
}

static int stage_entries_cleared(rp_outdir *o)
{
    return o->stage_fd >= 0 ? each_entry(o->stage_fd, unlink_entry, NULL) : 0;
}

static void set_lib_path(rp_outdir *o)
{
    char p[64];
    snprintf(p, sizeof p, "/proc/self/fd/%d", o->stage_fd);
    /* /proc resolves the descriptor, not the name: a staging folder renamed
     * or replaced by a link under the run does not redirect the libraries */
    struct stat a, b;
    if (stat(p, &a) == 0 && fstat(o->stage_fd, &b) == 0 && a.st_ino == b.st_ino &&
        a.st_dev == b.st_dev)
        snprintf(o->lib, sizeof o->lib, "%s", p);
    else
        snprintf(o->lib, sizeof o->lib, "%.63s", o->stage);
}

/* Make or check the staging folder: a real folder, ours, that no one else may write. */
static rp_status open_stage(rp_outdir *o, int keep, int depth, rp_error *err)
{
    int made = mkdirat(o->dir_fd, o->stage_name, 0700) == 0;
    if (!made && errno != EEXIST)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write in output folder <%s>: %s", o->dir,
                       strerror(errno));
    int fd = openat(o->dir_fd, o->stage_name, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    if (fd < 0)
        return rp_fail(err, RP_ERR_OUTPUT, "staging folder <%s> is %s, which repose did not make: "
                       "it will neither use nor remove it (remove it by hand)", o->stage,
                       errno == ELOOP || errno == ENOTDIR ? "not a folder (a symbolic link or a file)"
                                                           : strerror(errno));
    struct stat sb;
    memset(&sb, 0, sizeof sb);
    /* ours, and nobody else may write into it (repose makes it 0700; an
     * older repose made it 0755, which is as safe) */
    if (fstat(fd, &sb) != 0 || sb.st_uid != geteuid() || (sb.st_mode & 022)) {
        close(fd);
        return rp_fail(err, RP_ERR_OUTPUT, "staging folder <%s> is owned by uid %ld with mode %03o, "
                       "not a folder repose made (uid %ld, writable by no one else): it will "
                       "neither use nor remove it (remove it by hand)", o->stage, (long)sb.st_uid,
                       (unsigned)(sb.st_mode & 0777), (long)geteuid());
    }
    o->stage_fd = fd;
    o->active = 1;
    set_lib_path(o);
    if (made)
        return RP_OK;
    if (rp_outdir_has(o, SUMMARY, 1) && depth == 0) {
        /* a run killed while committing: finish its commit, then start afresh */
        rp_status st = rp_outdir_commit(o, err);
        if (st != RP_OK)
            return st;
        o->rolled_forward = 1;
        return open_stage(o, keep, 1, err);
    }
    if (!keep)
        stage_entries_cleared(o); /* what a killed run left */
    return RP_OK;
}

rp_status rp_outdir_open_named(rp_outdir *o, const char *dir, const char *lock_name,
                               const char *stage_name, int flags, rp_error *err)
{
    rp_outdir_init(o);
    if (strlen(dir) >= sizeof o->dir - 100 || !dir[0])
        return rp_fail(err, RP_ERR_OUTPUT, "output folder name <%.64s...> is empty or too long",
                       dir);
    snprintf(o->dir, sizeof o->dir, "%s", dir);
    snprintf(o->lock_name, sizeof o->lock_name, "%s", lock_name);
    snprintf(o->stage_name, sizeof o->stage_name, "%s", stage_name);
    snprintf(o->stage, sizeof o->stage, "%s/%s", dir, stage_name);
    int made = 0;
    if (make_dirs(dir, &made) != 0)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot create output folder <%s>: %s", dir,
                       strerror(errno));
    rp_status st = open_dir(o, flags, made, err);
    if (st == RP_OK)
        st = take_lock(o, err);
    if (st == RP_OK)
        st = open_stage(o, flags & RP_OUTDIR_KEEP, 0, err);
    if (st != RP_OK) {
        o->active = 0;
        rp_outdir_close(o);
    }
    return st;
}

rp_status rp_outdir_open(rp_outdir *o, const char *dir, int flags, rp_error *err)
{
    return rp_outdir_open_named(o, dir, ".repose.lock", ".repose-partial", flags, err);
}

void rp_outdir_close(rp_outdir *o)
{
    int *fds[] = {&o->stage_fd, &o->dir_fd, &o->lock_fd}; /* the lock last */
    for (size_t k = 0; k < 3; k++) {
        if (*fds[k] >= 0)
            close(*fds[k]);
        *fds[k] = -1;
    }
}

const char *rp_outdir_path(const rp_outdir *o, const char *name, char *buf, size_t n)
{
    snprintf(buf, n, "%s/%s", o->lib, name);
    return buf;
}

const char *rp_outdir_shown(const rp_outdir *o, const char *name, char *buf, size_t n)
{
    snprintf(buf, n, "%s/%s", o->stage, name);
    return buf;
}

void rp_outdir_unmask(const rp_outdir *o, char *msg, size_t size)
{
    size_t nl = strlen(o->lib), ns = strlen(o->stage);
    if (!nl || !strcmp(o->lib, o->stage))
        return;
    char *p;
    while ((p = strstr(msg, o->lib)) && strlen(msg) - nl + ns < size) {
        memmove(p + ns, p + nl, strlen(p + nl) + 1);
        memcpy(p, o->stage, ns);
    }
}

int rp_outdir_has(const rp_outdir *o, const char *name, int staged)
{
    int fd = staged ? o->stage_fd : o->dir_fd;
    return fd >= 0 && is_kind(fd, name, S_IFREG);
}

rp_status rp_outdir_unstage(rp_outdir *o, const char *name, rp_error *err)
{
    if (o->stage_fd >= 0 && unlinkat(o->stage_fd, name, 0) != 0 && errno != ENOENT)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot remove <%s/%s>: %s", o->stage, name,
                       strerror(errno));
    return RP_OK;
}

rp_status rp_outdir_read(const rp_outdir *o, const char *name, int staged, size_t max,
                         char **text, rp_error *err)
{
    *text = NULL;
    int dfd = staged ? o->stage_fd : o->dir_fd;
    int fd = dfd >= 0 ? openat(dfd, name, O_RDONLY | O_NOFOLLOW | O_CLOEXEC | O_NONBLOCK | O_NOCTTY)
                      : -1;
    if (fd < 0)
        return RP_OK;
    struct stat sb;
    char *buf = NULL;
    if (fstat(fd, &sb) != 0 || !S_ISREG(sb.st_mode) || (size_t)sb.st_size > max ||
        !(buf = malloc((size_t)sb.st_size + 1))) {
        close(fd);
        return RP_OK; /* not a plain file of a sensible size: as if absent */
    }
    size_t got = 0;
    while (got < (size_t)sb.st_size) {
        ssize_t r = read(fd, buf + got, (size_t)sb.st_size - got);
        if (r < 0 && errno == EINTR)
            continue;
        if (r <= 0) {
            int e = errno;
            free(buf);
            close(fd);
            return rp_fail(err, RP_ERR_OUTPUT, "cannot read <%s/%s>: %s", o->dir, name,
                           r == 0 ? "it shrank while read" : strerror(e));
        }
        got += (size_t)r;
    }
    close(fd);
    buf[got] = 0;
    *text = buf;
    return RP_OK;
}

void rp_outdir_clear(rp_outdir *o)
{
    stage_entries_cleared(o);
}

static int copy_fd(int in, int out)
{
    char buf[1 << 15];
    for (;;) {
        ssize_t got = read(in, buf, sizeof buf);
        if (got < 0 && errno == EINTR)
            continue;
        if (got <= 0)
            return got < 0 ? -1 : 0;
        for (ssize_t off = 0; off < got;) {
            ssize_t w = write(out, buf + off, (size_t)(got - off));
            if (w < 0 && errno == EINTR)
                continue;
            if (w <= 0)
                return -1;
            off += w;
        }
    }
}

rp_status rp_outdir_copy(rp_outdir *o, const char *from, const char *to, rp_error *err)
{
    char tmp[300];
    snprintf(tmp, sizeof tmp, "%.250s.partial", to);
    int in = openat(o->stage_fd, from, O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
    int out = in >= 0 ? openat(o->stage_fd, tmp, O_WRONLY | O_CREAT | O_TRUNC | O_NOFOLLOW |
                                                     O_CLOEXEC, 0600)
                      : -1;
    int bad = in < 0 || out < 0 || copy_fd(in, out) != 0 || (fsync(out) != 0 && errno != EINVAL);
    int e = errno;
    if (in >= 0)
        close(in);
    if (out >= 0 && close(out) != 0 && !bad) {
        bad = 1;
        e = errno;
    }
    if (!bad && renameat(o->stage_fd, tmp, o->stage_fd, to) != 0) {
        bad = 1;
        e = errno;
    }
    if (bad) {
        unlinkat(o->stage_fd, tmp, 0);
        return rp_fail(err, RP_ERR_OUTPUT, "cannot copy <%s/%s> to <%s>: %s", o->stage, from, to,
                       strerror(e));
    }
    return RP_OK;
}

/* ---- listing ---------------------------------------------------------- */

typedef struct {
    const char *const *skip;
    size_t n_skip;
    rp_output_file *files;
    size_t n, cap;
    int err_no;
    char bad[256];
} lister;

static int list_entry(void *ctx, int fd, const char *name)
{
    lister *L = ctx;
    if (!strcmp(name, SUMMARY) || !is_kind(fd, name, S_IFREG))
        return 0;
    for (size_t k = 0; k < L->n_skip; k++)
        if (!strcmp(name, L->skip[k]))
            return 0;
    if (L->n == L->cap) {
        size_t cap = L->cap ? 2 * L->cap : 16;
        rp_output_file *f = realloc(L->files, cap * sizeof *f);
        if (!f) {
            L->err_no = ENOMEM;
            return -1;
        }
        L->files = f;
        L->cap = cap;
    }
    rp_output_file *f = &L->files[L->n];
    memset(f, 0, sizeof *f);
    snprintf(f->name, sizeof f->name, "%s", name);
    int ffd = openat(fd, name, O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
    int bad = ffd < 0 || (fsync(ffd) != 0 && errno != EINVAL) ||
              rp_sha256_fd(ffd, f->sha256, &f->bytes) != 0;
    int e = errno;
    if (ffd >= 0)
        close(ffd);
    if (bad) {
        L->err_no = e;
        snprintf(L->bad, sizeof L->bad, "%s", name);
        return -1;
    }
    L->n++;
    return 0;
}

static int cmp_file(const void *a, const void *b)
{
    return strcmp(((const rp_output_file *)a)->name, ((const rp_output_file *)b)->name);
}

rp_status rp_outdir_list(rp_outdir *o, const char *const *skip, size_t n_skip,
                         rp_output_file **files, size_t *n, rp_error *err)
{
    lister L = {skip, n_skip, NULL, 0, 0, 0, ""};
    *files = NULL;
    *n = 0;
    if (each_entry(o->stage_fd, list_entry, &L) != 0) {
        free(L.files);
        if (!L.bad[0])
            return rp_fail(err, RP_ERR_OUTPUT, "cannot read staging folder <%s>: %s", o->stage,
                           strerror(L.err_no ? L.err_no : errno));
        return rp_fail(err, RP_ERR_OUTPUT, "cannot sync and hash <%s/%s>: %s", o->stage, L.bad,
                       strerror(L.err_no));
    }
    if (L.n)
        qsort(L.files, L.n, sizeof *L.files, cmp_file);
    *files = L.files;
    *n = L.n;
    return RP_OK;
}

/* ---- the commit ---------------------------------------------------------- */

typedef struct {
    char (*names)[256];
    size_t n, cap;
} name_list;

static int collect_name(void *ctx, int fd, const char *name)
{
    name_list *L = ctx;
    if (!strcmp(name, SUMMARY) || !is_kind(fd, name, S_IFREG))
        return 0;
    if (L->n == L->cap) {
        size_t cap = L->cap ? 2 * L->cap : 16;
        char (*p)[256] = realloc(L->names, cap * sizeof *p);
        if (!p)
            return -1;
        L->names = p;
        L->cap = cap;
    }
    snprintf(L->names[L->n++], 256, "%s", name);
    return 0;
}

/* A name a summary.json may list: a plain file name of this folder. */
static int plain_name(const char *s)
{
    return s[0] && s[0] != '.' && !strchr(s, '/') && strcmp(s, SUMMARY) != 0;
}

/* Remove what the previous summary.json lists and this run did not write,
 * when the file is still the one it describes (size and SHA-256). */
static void remove_stale(rp_outdir *o, const rp_summary_info *old, const name_list *now)
{
    for (size_t k = 0; k < old->n_files; k++) {
        const rp_output_file *f = &old->files[k];
        int kept = !plain_name(f->name);
        for (size_t j = 0; j < now->n && !kept; j++)
            kept = !strcmp(now->names[j], f->name);
        if (kept)
            continue;
        int fd = openat(o->dir_fd, f->name, O_RDONLY | O_NOFOLLOW | O_CLOEXEC | O_NONBLOCK);
        struct stat sb;
        char hex[RP_SHA256_HEX];
        long long bytes = -1;
        int same = fd >= 0 && fstat(fd, &sb) == 0 && S_ISREG(sb.st_mode) &&
                   sb.st_size == f->bytes && rp_sha256_fd(fd, hex, &bytes) == 0 &&
                   bytes == f->bytes && !strcmp(hex, f->sha256);
        if (fd >= 0)
            close(fd);
        if (same)
            unlinkat(o->dir_fd, f->name, 0);
    }
}

/* Before anything moves: every destination must be free, a regular file
 * or a link (which a rename replaces); a folder there would stop the set
 * half way. */
static rp_status check_targets(const rp_outdir *o, const name_list *L, int have_summary,
                               rp_error *err)
{
    for (size_t k = 0; k <= L->n; k++) {
        const char *name = k < L->n ? L->names[k] : SUMMARY;
        struct stat sb;
        if ((k < L->n || have_summary) && fstatat(o->dir_fd, name, &sb, AT_SYMLINK_NOFOLLOW) == 0 &&
            !S_ISREG(sb.st_mode) && !S_ISLNK(sb.st_mode))
            return rp_fail(err, RP_ERR_OUTPUT, "cannot put <%s/%s> in place: something that is not "
                           "a file (a folder?) has that name; nothing was moved", o->dir, name);
    }
    return RP_OK;
}

static rp_status previous_files(rp_outdir *o, rp_summary_info *old, rp_error *err)
{
    char *text = NULL;
    memset(old, 0, sizeof *old);
    rp_status st = rp_outdir_read(o, SUMMARY, 0, MAX_SUMMARY_BYTES, &text, err);
    if (st == RP_OK && text) {
        rp_error ignored;
        if (rp_summary_parse(text, old, &ignored) != RP_OK)
            memset(old, 0, sizeof *old); /* not ours to trust: remove nothing */
    }
    free(text);
    return st;
}

static rp_status sync_fd(const rp_outdir *o, int fd, rp_error *err)
{
    if (fsync(fd) != 0 && errno != EINVAL)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot sync output folder <%s>: %s", o->dir,
                       strerror(errno));
    return RP_OK;
}

static rp_status move_all(rp_outdir *o, const name_list *L, rp_error *err)
{
    for (size_t k = 0; k < L->n; k++)
        if (renameat(o->stage_fd, L->names[k], o->dir_fd, L->names[k]) != 0)
            return rp_fail(err, RP_ERR_OUTPUT, "cannot move <%s/%s> into place: %s", o->dir,
                           L->names[k], strerror(errno));
    return RP_OK;
}

rp_status rp_outdir_commit(rp_outdir *o, rp_error *err)
{
    name_list L = {NULL, 0, 0};
    rp_summary_info old;
    memset(&old, 0, sizeof old);
    if (!o->active || o->stage_fd < 0)
        return rp_fail(err, RP_ERR_INTERNAL, "no staging folder to commit in <%s>", o->dir);
    if (each_entry(o->stage_fd, collect_name, &L) != 0) {
        free(L.names);
        return rp_fail(err, RP_ERR_OUTPUT, "cannot read staging folder <%s>: %s", o->stage,
                       strerror(errno));
    }
    int have_summary = rp_outdir_has(o, SUMMARY, 1);
    rp_status st = check_targets(o, &L, have_summary, err);
    if (st == RP_OK && have_summary)
        st = previous_files(o, &old, err);
    if (st == RP_OK)
        st = sync_fd(o, o->stage_fd, err);
    /* the old summary goes first: a folder caught half way never looks finished */
    if (st == RP_OK && have_summary && unlinkat(o->dir_fd, SUMMARY, 0) != 0 && errno != ENOENT)
        st = rp_fail(err, RP_ERR_OUTPUT, "cannot replace <%s/%s>: %s", o->dir, SUMMARY,
                     strerror(errno));
    if (st == RP_OK)
        st = sync_fd(o, o->dir_fd, err);
    if (st == RP_OK)
        st = move_all(o, &L, err);
    if (st == RP_OK && have_summary)
        remove_stale(o, &old, &L);
    if (st == RP_OK)
        st = sync_fd(o, o->dir_fd, err);
    if (st == RP_OK && have_summary && renameat(o->stage_fd, SUMMARY, o->dir_fd, SUMMARY) != 0)
        st = rp_fail(err, RP_ERR_OUTPUT, "cannot move <%s/%s> into place: %s", o->dir, SUMMARY,
                     strerror(errno));
    free(L.names);
    rp_summary_info_free(&old);
    if (st != RP_OK)
        return st;
    stage_entries_cleared(o); /* a checkpoint.partial, or the like */
    close(o->stage_fd);
    o->stage_fd = -1;
    unlinkat(o->dir_fd, o->stage_name, AT_REMOVEDIR);
    o->active = 0;
    return sync_fd(o, o->dir_fd, err);
}

void rp_outdir_discard(rp_outdir *o)
{
    if (o->active && o->stage_fd >= 0 && o->dir_fd >= 0) {
        stage_entries_cleared(o);
        close(o->stage_fd);
        o->stage_fd = -1;
        unlinkat(o->dir_fd, o->stage_name, AT_REMOVEDIR);
    }
    o->active = 0;
}
