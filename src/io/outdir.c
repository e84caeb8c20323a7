/* outdir.c - staging outputs and moving them into place; see outdir.h. */
#include "repose/io/outdir.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

/* mkdir -p: every missing component of path. */
static int make_dirs(const char *path)
{
    char buf[4096];
    size_t n = strlen(path);
    if (n >= sizeof buf) {
        errno = ENAMETOOLONG;
        return -1;
    }
    memcpy(buf, path, n + 1);
    for (size_t k = 1; k <= n; k++) {
        if (buf[k] != '/' && buf[k] != 0)
            continue;
        char c = buf[k];
        buf[k] = 0;
        if (mkdir(buf, 0777) != 0 && errno != EEXIST)
            return -1;
        buf[k] = c;
    }
    struct stat sb;
    if (stat(path, &sb) != 0)
        return -1;
    if (!S_ISDIR(sb.st_mode)) {
        errno = ENOTDIR;
        return -1;
    }
    return 0;
}

/* The staging folder holds plain files only. */
static void remove_flat_dir(const char *dir)
{
    DIR *d = opendir(dir);
    if (!d)
        return;
    struct dirent *e;
    char p[4480];
    while ((e = readdir(d))) {
        if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, ".."))
            continue;
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        unlink(p);
    }
    closedir(d);
    rmdir(dir);
}

static rp_status take_lock(rp_outdir *o, rp_error *err)
{
    char path[4200], who[256] = "";
    snprintf(path, sizeof path, "%s/.repose.lock", o->dir);
    int fd = open(path, O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write in output folder <%s>: %s", o->dir,
                       strerror(errno));
    if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
        int e = errno;
        ssize_t n = read(fd, who, sizeof who - 1);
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
    if (ftruncate(fd, 0) != 0 || write(fd, line, (size_t)len) != len) {
        close(fd);
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write the lock in <%s>: %s", o->dir,
                       strerror(errno));
    }
    o->lock_fd = fd;
    return RP_OK;
}

rp_status rp_outdir_open(rp_outdir *o, const char *dir, int keep, rp_error *err)
{
    memset(o, 0, sizeof *o);
    o->lock_fd = -1;
    if (strlen(dir) >= sizeof o->dir)
        return rp_fail(err, RP_ERR_OUTPUT, "output folder name too long <%.64s...>", dir);
    snprintf(o->dir, sizeof o->dir, "%s", dir);
    if (make_dirs(dir) != 0)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot create output folder <%s>: %s", dir,
                       strerror(errno));
    rp_status st = take_lock(o, err);
    if (st != RP_OK)
        return st;
    snprintf(o->stage, sizeof o->stage, "%s/.repose-partial", dir);
    struct stat sb;
    if (keep && stat(o->stage, &sb) == 0 && S_ISDIR(sb.st_mode)) {
        o->active = 1;
        return RP_OK;
    }
    remove_flat_dir(o->stage); /* what a killed run left */
    if (mkdir(o->stage, 0777) != 0) {
        rp_outdir_close(o);
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write in output folder <%s>: %s", dir,
                       strerror(errno));
    }
    o->active = 1;
    return RP_OK;
}

void rp_outdir_close(rp_outdir *o)
{
    if (o->lock_fd >= 0)
        close(o->lock_fd);
    o->lock_fd = -1;
}

const char *rp_outdir_path(const rp_outdir *o, const char *name, char *buf, size_t n)
{
    snprintf(buf, n, "%s/%s", o->stage, name);
    return buf;
}

rp_status rp_outdir_commit(rp_outdir *o, rp_error *err)
{
    char from[4480], to[4480];
    snprintf(to, sizeof to, "%s/summary.json", o->dir);
    if (unlink(to) != 0 && errno != ENOENT)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot replace <%s>: %s", to, strerror(errno));
    DIR *d = opendir(o->stage);
    if (!d)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot read staging folder <%s>: %s", o->stage,
                       strerror(errno));
    struct dirent *e;
    rp_status st = RP_OK;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.' || !strcmp(e->d_name, "summary.json"))
            continue;
        snprintf(from, sizeof from, "%s/%s", o->stage, e->d_name);
        snprintf(to, sizeof to, "%s/%s", o->dir, e->d_name);
        if (rename(from, to) != 0) {
            st = rp_fail(err, RP_ERR_OUTPUT, "cannot move <%s> into place: %s", to,
                         strerror(errno));
            break;
        }
    }
    closedir(d);
    if (st != RP_OK)
        return st;
    snprintf(from, sizeof from, "%s/summary.json", o->stage);
    snprintf(to, sizeof to, "%s/summary.json", o->dir);
    if (rename(from, to) != 0)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot move <%s> into place: %s", to,
                       strerror(errno));
    rmdir(o->stage);
    o->active = 0;
    return RP_OK;
}

void rp_outdir_discard(rp_outdir *o)
{
    if (o->active)
        remove_flat_dir(o->stage);
    o->active = 0;
}

const char *rp_format_ext(const char *driver)
{
    return !strcmp(driver, "GTiff") ? "tif"
           : !strcmp(driver, "AAIGrid") ? "asc"
           : !strcmp(driver, "netCDF") ? "nc" : "img";
}
