/* outdir.c - staging outputs and moving them into place; see outdir.h. */
#include "repose/outdir.h"

#include <dirent.h>
#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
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

rp_status rp_outdir_open(rp_outdir *o, const char *dir, rp_error *err)
{
    memset(o, 0, sizeof *o);
    if (strlen(dir) >= sizeof o->dir)
        return rp_fail(err, RP_ERR_OUTPUT, "output folder name too long <%.64s...>", dir);
    snprintf(o->dir, sizeof o->dir, "%s", dir);
    if (make_dirs(dir) != 0)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot create output folder <%s>: %s", dir,
                       strerror(errno));
    snprintf(o->stage, sizeof o->stage, "%s/.repose-partial-%ld", dir, (long)getpid());
    remove_flat_dir(o->stage); /* a leftover of a killed run with our pid */
    if (mkdir(o->stage, 0777) != 0)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write in output folder <%s>: %s", dir,
                       strerror(errno));
    o->active = 1;
    return RP_OK;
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
