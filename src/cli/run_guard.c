/* run_guard.c - what keeps a run from hurting the machine or the user
 * (run_state.h): the memory a DEM needs with the chosen method against the
 * memory available, checked before anything is allocated; the output
 * format checked before the first step (GDAL's metadata, then a trial
 * write); a run whose outputs are already complete skipped (--resume,
 * --skip-done); the --timeout timer; and checkpoints (on a stop, and every
 * output.checkpoint_every of wall time), with the series copied as it
 * stood, so that a run killed later resumes from a consistent pair.
 */
#define _GNU_SOURCE
#include "run_state.h"

#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/statvfs.h>
#include <sys/time.h>

#include "repose/io/digest.h"
#include "repose/io/raster.h"
#include "repose/io/summary.h"

#define SERIES_COPY "series.checkpoint.h5"

/* "1.8 kB", "12.0 GB" (SI units). */
static void bytes_text(double b, char *buf, size_t size)
{
    static const char *unit[] = {"bytes", "kB", "MB", "GB", "TB", "PB", "EB"};
    int u = 0;
    while (b >= 1000.0 && u < 6) {
        b /= 1000.0;
        u++;
    }
    snprintf(buf, size, u == 0 ? "%.0f %s" : "%.1f %s", b, unit[u]);
}

/* MemAvailable of /proc/meminfo in bytes, or 0 when it cannot be read. */
static double mem_available(void)
{
    FILE *f = fopen("/proc/meminfo", "r");
    char line[256];
    double kb = 0.0;
    while (f && fgets(line, sizeof line, f))
        if (sscanf(line, "MemAvailable: %lf kB", &kb) == 1)
            break;
    if (f)
        fclose(f);
    return kb * 1024.0;
}

rp_status run_check_memory(run_state *r, rp_error *err)
{
    int nx = 0, ny = 0;
    rp_status st = rp_raster_probe(r->dem, r->job->band, r->o->max_cells, &nx, &ny, err);
    if (st != RP_OK)
        return st;
    double cells = (double)nx * (double)ny, per = r->method->bytes_per_cell;
    double need = cells * per, avail = r->o->max_memory;
    const char *whence = "--max-memory";
    if (!(avail > 0.0)) {
        avail = mem_available() / (r->o->jobs > 1 ? r->o->jobs : 1);
        whence = r->o->jobs > 1 ? "MemAvailable in /proc/meminfo, shared by --jobs"
                                : "MemAvailable in /proc/meminfo";
    }
    if (!(avail > 0.0) || !(per > 0.0) || need <= avail)
        return RP_OK;
    char a[32], b[32];
    bytes_text(need, a, sizeof a);
    bytes_text(avail, b, sizeof b);
    return rp_fail(err, RP_ERR_INPUT, "DEM <%s> (%d x %d cells) needs about %s with method %s "
                   "(%.0f bytes a cell, measured), more than the %s available (%s); nothing was "
                   "allocated (--max-memory sets the figure)", r->dem, nx, ny, a,
                   r->method->name, per, b, whence);
}

rp_status run_check_format(run_state *r, int trial, rp_error *err)
{
    char why[1024];
    const char *f = r->job->format;
    int bad = trial ? rp_raster_format_trial(f, r->out.lib, &r->ref, why, sizeof why)
                    : rp_raster_format_check(f, why, sizeof why);
    if (!bad)
        return RP_OK;
    rp_outdir_unmask(&r->out, why, sizeof why);
    return rp_fail(err, RP_ERR_JOB, "%s: output.format: <%s> cannot be used: %s (GTiff, COG, "
                   "AAIGrid, netCDF and HFA can)", r->job->job_path, f, why);
}

/* The DEM as the run sees it: grid, georeference, validity and heights. */
void run_dem_digest(run_state *r)
{
    const rp_grid *g = &r->ref.g;
    size_t n = rp_ncells(g);
    rp_sha256 *h = rp_sha256_begin();
    int dims[2] = {g->nx, g->ny};
    rp_sha256_add(h, dims, sizeof dims);
    rp_sha256_add(h, r->ref.geotransform, sizeof r->ref.geotransform);
    if (r->ref.crs_wkt)
        rp_sha256_add(h, r->ref.crs_wkt, strlen(r->ref.crs_wkt));
    rp_sha256_add(h, r->valid, n);
    for (size_t k = 0; k < n; k++)
        if (r->valid[k])
            rp_sha256_add(h, &r->dem_v[k], sizeof *r->dem_v);
    if (rp_sha256_end(h, r->dem_sha256) != 0)
        r->dem_sha256[0] = 0;
}

/* --resume without a checkpoint, or --skip-done: are the outputs in the
 * folder complete (exit 0 or 12) for this very job (and, for --skip-done,
 * this DEM content)?  Then there is nothing to do. */
rp_status run_already_done(run_state *r, rp_error *err)
{
    int resume_without = r->o->resume && !rp_outdir_has(&r->out, "checkpoint.h5", 1);
    if (!resume_without && !r->o->skip_done)
        return RP_OK;
    char *text = NULL;
    rp_status st = rp_outdir_read(&r->out, "summary.json", 0, 64 << 20, &text, err);
    if (st != RP_OK || !text)
        return st;
    rp_summary_info in;
    rp_error ignored;
    int done = rp_summary_parse(text, &in, &ignored) == RP_OK &&
               (in.exit_code == 0 || in.exit_code == RP_DONE_NOT_CONVERGED) &&
               !strcmp(in.job_sha256, r->job_sha256) &&
               (!r->o->skip_done || resume_without || !strcmp(in.dem_sha256, r->dem_sha256));
    rp_summary_info_free(&in);
    free(text);
    if (done) {
        r->skipped = 1;
        run_log(r->o, 0, "outputs in <%s> are complete for this job%s: nothing to do",
                r->job->output_dir, r->o->skip_done ? " and DEM" : "");
    }
    return RP_OK;
}

void run_timer(const run_opts *o, int on)
{
    if (!(o->timeout_s > 0.0))
        return;
    struct itimerval it;
    memset(&it, 0, sizeof it);
    if (on) {
        it.it_value.tv_sec = (time_t)o->timeout_s;
        it.it_value.tv_usec = (suseconds_t)((o->timeout_s - floor(o->timeout_s)) * 1e6);
        if (!it.it_value.tv_sec && !it.it_value.tv_usec)
            it.it_value.tv_usec = 1;
    }
    setitimer(ITIMER_REAL, &it, NULL);
}

void run_stop_reason(const run_opts *o, char *buf, size_t size)
{
    int sig = o->stop ? (int)*o->stop : 0;
    if (sig == SIGALRM)
        snprintf(buf, size, "stopped: --timeout %s reached", o->timeout_text ? o->timeout_text : "");
    else
        snprintf(buf, size, "stopped by %s (signal %d)", sig == SIGINT ? "SIGINT" : sig == SIGTERM
                                                                       ? "SIGTERM" : "a signal", sig);
}

/* A checkpoint of the last whole step: the series closed, copied as it
 * stands (a run killed later may leave series.h5 unreadable), the
 * checkpoint written; the series reopened when the run goes on. */
rp_status run_checkpoint(run_state *r, int go_on, rp_error *err)
{
    size_t n = rp_ncells(&r->dom.g);
    r->cm.wall_seconds = r->wall_before + run_now_s() - r->t_start;
    if (r->n_state && !r->mid_step)
        r->method->state_get(r->self, r->state);
    rp_status st = rp_series_close(r->series, err);
    r->series = NULL;
    if (st == RP_OK)
        st = rp_outdir_copy(&r->out, "series.h5", SERIES_COPY, err);
    if (st == RP_OK)
        st = rp_checkpoint_write(r->ckpt_path, &r->cm, r->yaml, r->desc.method, r->o->command,
                                 r->h, n, r->state, r->n_state, err);
    if (st == RP_OK && go_on)
        st = rp_series_reopen(&r->series, r->series_path, &r->ref, run_series_flux(r),
                              r->cm.step, r->cm.snapshots, err);
    r->ckpt_wall = run_now_s();
    return st;
}

/* Resuming: the series back as it stood at the checkpoint. */
rp_status run_series_as_checkpointed(run_state *r, rp_error *err)
{
    if (!rp_outdir_has(&r->out, SERIES_COPY, 1))
        return RP_OK; /* a checkpoint of an older repose: series.h5 is as it stood */
    return rp_outdir_copy(&r->out, SERIES_COPY, "series.h5", err);
}

/* The files of the checkpoint are not outputs. */
rp_status run_drop_checkpoint(run_state *r, rp_error *err)
{
    rp_status st = rp_outdir_unstage(&r->out, "checkpoint.h5", err);
    return st == RP_OK ? rp_outdir_unstage(&r->out, SERIES_COPY, err) : st;
}

/* A warning when the snapshots of the series could fill the disk. */
void run_warn_series_disk(run_state *r)
{
    struct statvfs fs;
    if (fstatvfs(r->out.dir_fd, &fs) != 0)
        return;
    double snaps = floor(r->job->end_s / r->job->output_every_s) + 1.0;
    double need = snaps * (double)rp_ncells(&r->dom.g) * 3.0 * sizeof(float);
    double free_b = (double)fs.f_bavail * (double)fs.f_frsize;
    if (need <= free_b)
        return;
    char a[32], b[32];
    bytes_text(need, a, sizeof a);
    bytes_text(free_b, b, sizeof b);
    run_log(r->o, 1, "warning: the series may take up to %s (%.0f snapshots of 3 fields, before "
            "compression), more than the %s free in <%s>; time.output_every sets the number",
            a, snaps, b, r->job->output_dir);
}
