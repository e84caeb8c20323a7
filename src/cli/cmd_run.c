/* cmd_run.c - the `run` and `validate` verbs.
 *
 * run: read the options; load the job (with --set overrides); install the
 * SIGINT/SIGTERM handlers that stop a run at the end of its step; then run
 * the job's one DEM into output.dir, or each tile of a batch (a list or
 * glob patterns in `dem:`) into output.dir/<tile-stem>/, this machine's
 * share of them (--shard I/N), N at a time (--jobs N, one process each),
 * and write the batch table (batch.csv, batch.json).  A batch does every
 * tile even when some fail, and then exits RP_ERR_BATCH; when none failed
 * but some had steps that did not converge, RP_DONE_NOT_CONVERGED.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "repose/cli/cmd.h"
#include "cmd_args.h"
#include "repose/job/job.h"
#include "repose/io/raster.h"
#include "repose/io/summary.h"
#include "run_tile.h"

static volatile sig_atomic_t g_stop;

static void on_signal(int sig)
{
    g_stop = sig;
}

static void usage_run(FILE *f)
{
    fprintf(f,
            "usage: repose run JOB.yaml [--set KEY=VALUE]... [--quiet] [--log FILE]\n"
            "                  [--max-cells N] [--resume] [--jobs N] [--shard I/N]\n"
            "  (every option also as --name=VALUE; -- ends the options)\n"
            "  --set KEY=VALUE  override a job key (solver.r2=8, time.step=30min, dem=[a.tif,b.tif])\n"
            "  --quiet          only warnings and errors on stderr (for cron)\n"
            "  --log FILE       append every log line to FILE as well\n"
            "  --max-cells N    refuse DEMs of more cells (default %zu)\n"
            "  --resume         continue an interrupted run from its checkpoint\n"
            "  --jobs N         run N tiles of a batch at once, one process each\n"
            "  --shard I/N      run only tiles I, I+N, I+2N, ... (1 <= I <= N) of the sorted list\n",
            (size_t)RP_DEFAULT_MAX_CELLS);
}

static void csv_field(FILE *f, const char *s)
{
    fputc('"', f);
    for (; *s; s++) {
        if (*s == '"')
            fputc('"', f);
        fputc(*s == '\n' ? ' ' : *s, f);
    }
    fputc('"', f);
}

/* batch.csv and batch.json, each written beside and renamed into place. */
static rp_status write_batch(const rp_job *job, const char *suffix, const rp_batch_row *rows,
                             size_t n, rp_error *err)
{
    char path[4200], tmp[4300];
    snprintf(path, sizeof path, "%s/batch%s.csv", job->output_dir, suffix);
    snprintf(tmp, sizeof tmp, "%s.partial", path);
    FILE *f = fopen(tmp, "w");
    if (!f)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s", tmp, strerror(errno));
    fprintf(f, "tile,dem,output_dir,status,exit_code,lake_count,lake_area_m2,lake_volume_m3,"
               "mass_error_max_abs,iterations,wall_seconds,message\n");
    for (size_t k = 0; k < n; k++) {
        const rp_batch_row *r = &rows[k];
        csv_field(f, r->tile);
        fputc(',', f);
        csv_field(f, r->dem);
        fputc(',', f);
        csv_field(f, r->output_dir);
        fprintf(f, ",%s,%d,%d,%.10g,%.10g,%.3e,%ld,%.3f,", r->status, r->exit_code, r->lake_count,
                r->lake_area_m2, r->lake_volume_m3, r->mass_error_max_abs, r->iterations,
                r->wall_seconds);
        csv_field(f, r->message);
        fputc('\n', f);
    }
    int bad = fflush(f) != 0 || ferror(f);
    if (fclose(f) != 0 || bad || rename(tmp, path) != 0) {
        unlink(tmp);
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s", path, strerror(errno));
    }
    snprintf(path, sizeof path, "%s/batch%s.json", job->output_dir, suffix);
    snprintf(tmp, sizeof tmp, "%s.partial", path);
    rp_status st = rp_batch_write_json(tmp, job->job_path, rows, n, err);
    if (st == RP_OK && rename(tmp, path) != 0)
        st = rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s", path, strerror(errno));
    if (st != RP_OK)
        unlink(tmp);
    return st;
}

typedef struct {
    rp_job job;  /* this tile as a job of its own */
    int have_job;
    const char *dem;
    char stem[256];
    tile_result res;
    pid_t pid;
    int fd;      /* read end of the child's result pipe */
    int done, started;
} tile;

/* Run one tile in a child process; its result comes back through a pipe. */
static int start_child(tile *t, run_opts o)
{
    int p[2];
    if (pipe(p) != 0)
        return -1;
    fflush(NULL);
    pid_t pid = fork();
    if (pid < 0) {
        close(p[0]);
        close(p[1]);
        return -1;
    }
    if (pid == 0) {
        close(p[0]);
        o.progress = 0;
        o.tile = t->stem;
        tile_result res;
        run_tile(&t->job, &o, &res);
        ssize_t w = write(p[1], &res, sizeof res);
        (void)w;
        close(p[1]);
        _exit(res.status);
    }
    close(p[1]);
    t->pid = pid;
    t->fd = p[0];
    t->started = 1;
    return 0;
}

static void finish_child(tile *t, int wstatus)
{
    ssize_t got = read(t->fd, &t->res, sizeof t->res);
    close(t->fd);
    if (got != (ssize_t)sizeof t->res) {
        memset(&t->res, 0, sizeof t->res);
        t->res.status = RP_ERR_INTERNAL;
        if (WIFSIGNALED(wstatus))
            snprintf(t->res.message, sizeof t->res.message, "the tile's process died of signal %d",
                     WTERMSIG(wstatus));
        else
            snprintf(t->res.message, sizeof t->res.message, "the tile's process exited %d without a result",
                     WEXITSTATUS(wstatus));
    }
    t->done = 1;
}

static int run_batch(const rp_job *job, run_opts o, int jobs, int shard_i, int shard_n)
{
    size_t nt = 0;
    tile *tiles = calloc(job->n_dems, sizeof *tiles);
    if (!tiles) {
        fprintf(stderr, "repose run: out of memory\n");
        return RP_ERR_INTERNAL;
    }
    for (size_t k = 0; k < job->n_dems; k++) {
        if ((int)(k % (size_t)shard_n) != shard_i - 1)
            continue;
        tile *t = &tiles[nt++];
        t->dem = job->dems[k];
        rp_job_dem_stem(t->dem, t->stem, sizeof t->stem);
        rp_error e;
        if (rp_job_for_tile(job, k, &t->job, &e) != RP_OK) {
            t->res.status = e.code;
            snprintf(t->res.message, sizeof t->res.message, "%.1000s", e.msg);
            t->started = t->done = 1;
            continue;
        }
        t->have_job = 1;
    }
    run_log(&o, 0, "batch of %zu tiles%s, %d at a time", nt,
            shard_n > 1 ? " (this shard's share)" : "", jobs);
    size_t next = 0, running = 0;
    while (next < nt || running > 0) {
        while (!g_stop && next < nt && (int)running < jobs) {
            tile *t = &tiles[next++];
            if (t->done)
                continue;
            if (jobs == 1) {
                run_opts so = o;
                so.tile = t->stem;
                so.progress = 0;
                run_tile(&t->job, &so, &t->res);
                t->started = t->done = 1;
                continue;
            }
            if (start_child(t, o) != 0) {
                t->res.status = RP_ERR_INTERNAL;
                snprintf(t->res.message, sizeof t->res.message, "cannot start a process: %s",
                         strerror(errno));
                t->started = t->done = 1;
                continue;
            }
            running++;
        }
        if (running == 0)
            break;
        int ws;
        pid_t pid = waitpid(-1, &ws, 0);
        if (pid < 0) {
            if (errno == EINTR)
                continue;
            break;
        }
        for (size_t k = 0; k < nt; k++)
            if (tiles[k].started && !tiles[k].done && tiles[k].pid == pid) {
                finish_child(&tiles[k], ws);
                running--;
            }
    }
    rp_batch_row *rows = calloc(nt ? nt : 1, sizeof *rows);
    int failed = 0, interrupted = 0, unconverged = 0;
    for (size_t k = 0; k < nt && rows; k++) {
        tile *t = &tiles[k];
        rp_batch_row *r = &rows[k];
        r->tile = t->stem;
        r->dem = t->dem;
        r->output_dir = t->have_job ? t->job.output_dir : "";
        r->exit_code = t->started ? (int)t->res.status : RP_ERR_INTERRUPTED;
        r->status = !t->started ? "not run" : t->res.status == RP_OK ? "ok"
                    : t->res.status == RP_DONE_NOT_CONVERGED ? "not_converged"
                    : t->res.status == RP_ERR_INTERRUPTED ? "interrupted" : "failed";
        r->message = t->started ? t->res.message : "not started: the batch was interrupted";
        r->lake_count = t->res.lake_count;
        r->lake_area_m2 = t->res.lake_area_m2;
        r->lake_volume_m3 = t->res.lake_volume_m3;
        r->mass_error_max_abs = t->res.mass_error_max_abs;
        r->iterations = t->res.iterations;
        r->wall_seconds = t->res.wall_seconds;
        if (r->exit_code == RP_ERR_INTERRUPTED)
            interrupted++;
        else if (r->exit_code == RP_DONE_NOT_CONVERGED)
            unconverged++;
        else if (r->exit_code != 0)
            failed++;
    }
    char suffix[64] = "";
    if (shard_n > 1)
        snprintf(suffix, sizeof suffix, ".shard-%d-of-%d", shard_i, shard_n);
    rp_error err = {RP_OK, ""};
    rp_status st = rows ? write_batch(job, suffix, rows, nt, &err)
                        : rp_fail(&err, RP_ERR_INTERNAL, "out of memory");
    free(rows);
    for (size_t k = 0; k < nt; k++)
        if (tiles[k].have_job)
            rp_job_free(&tiles[k].job);
    free(tiles);
    if (st != RP_OK) {
        run_log(&o, 1, "error: %s", err.msg);
        return st;
    }
    run_log(&o, failed || interrupted || unconverged,
            "batch: %zu tiles, %zu ok, %d not converged, %d failed, %d interrupted or not run; "
            "table in <%s/batch%s.csv>", nt, nt - failed - interrupted - unconverged, unconverged,
            failed, interrupted, job->output_dir, suffix);
    /* the worst first: an interruption, then failures, then unconverged steps */
    if (interrupted)
        return RP_ERR_INTERRUPTED;
    if (failed)
        return RP_ERR_BATCH;
    return unconverged ? RP_DONE_NOT_CONVERGED : RP_OK;
}

static int parse_shard(const char *v, void *dest)
{
    int *s = dest, i = 0, n = 0;
    char tail;
    if (sscanf(v, "%d/%d%c", &i, &n, &tail) != 2 || n < 1 || i < 1 || i > n)
        return -1;
    s[0] = i;
    s[1] = n;
    return 0;
}

int rp_cmd_run(int argc, char **argv)
{
    run_opts o = {0, 0, 0, NULL, RP_DEFAULT_MAX_CELLS, NULL, &g_stop};
    const char *job_path = NULL, *log_path = NULL;
    const char **sets = calloc((size_t)argc + 1, sizeof *sets);
    size_t n_sets = 0;
    int jobs = 1, shard[2] = {1, 1}, n_operands = 0;
    if (!sets)
        return RP_ERR_INTERNAL;
    const rp_opt opts[] = {
        {.name = "set", .kind = RP_OPT_LIST, .dest = sets, .n = &n_sets},
        {.name = "quiet", .kind = RP_OPT_FLAG, .dest = &o.quiet},
        {.name = "resume", .kind = RP_OPT_FLAG, .dest = &o.resume},
        {.name = "log", .kind = RP_OPT_STRING, .dest = &log_path},
        {.name = "max-cells", .kind = RP_OPT_COUNT, .dest = &o.max_cells, .min = 1, .max = 1e18,
         .what = "a number of cells >= 1"},
        {.name = "jobs", .kind = RP_OPT_INT, .dest = &jobs, .min = 1, .max = 256,
         .what = "a number from 1 to 256"},
        {.name = "shard", .kind = RP_OPT_CUSTOM, .dest = shard, .parse = parse_shard,
         .what = "I/N with 1 <= I <= N"},
    };
    int rc = rp_args_parse("run", argc, argv, opts, sizeof opts / sizeof *opts, &job_path, 1, 1,
                           &n_operands, "JOB.yaml", usage_run);
    if (rc != 0) {
        free(sets);
        return rc < 0 ? RP_OK : rc;
    }
    int shard_i = shard[0], shard_n = shard[1];
    if (log_path && !(o.log = fopen(log_path, "a"))) {
        fprintf(stderr, "repose run: cannot open log file <%s>: %s\n", log_path, strerror(errno));
        free(sets);
        return RP_ERR_OUTPUT;
    }
    o.progress = !o.quiet && isatty(STDERR_FILENO);

    rp_job job;
    rp_error err = {RP_OK, ""};
    rp_status st = rp_job_load_ex(job_path, sets, n_sets, &job, &err);
    free(sets);
    if (st != RP_OK) {
        run_log(&o, 1, "error: %s", err.msg);
        if (o.log)
            fclose(o.log);
        return st;
    }
    for (size_t k = 0; k < job.n_warnings; k++)
        run_log(&o, 1, "warning: %s", job.warnings[k]);

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    if (job.dem_batch || shard_n > 1) {
        rc = run_batch(&job, o, jobs, shard_i, shard_n);
    } else {
        tile_result res;
        rc = run_tile(&job, &o, &res);
    }
    rp_job_free(&job);
    if (o.log)
        fclose(o.log);
    return rc;
}

static void usage_validate(FILE *f)
{
    fprintf(f, "usage: repose validate JOB.yaml [--set KEY=VALUE]...\n"
               "Parse and check the job, print it resolved with defaults; touches no raster.\n");
}

int rp_cmd_validate(int argc, char **argv)
{
    const char *path = NULL;
    const char **sets = calloc((size_t)argc + 1, sizeof *sets);
    size_t n_sets = 0;
    int n_operands = 0;
    if (!sets)
        return RP_ERR_INTERNAL;
    const rp_opt opts[] = {{.name = "set", .kind = RP_OPT_LIST, .dest = sets, .n = &n_sets}};
    int rc = rp_args_parse("validate", argc, argv, opts, 1, &path, 1, 1, &n_operands, "JOB.yaml",
                           usage_validate);
    if (rc != 0) {
        free(sets);
        return rc < 0 ? RP_OK : rc;
    }
    rp_job job;
    rp_error err = {RP_OK, ""};
    rp_status st = rp_job_load_ex(path, sets, n_sets, &job, &err);
    free(sets);
    if (st != RP_OK) {
        fprintf(stderr, "repose validate: %s\n", err.msg);
        return st;
    }
    for (size_t k = 0; k < job.n_warnings; k++)
        fprintf(stderr, "repose validate: warning: %s\n", job.warnings[k]);
    char *y = rp_job_to_yaml(&job);
    rp_job_free(&job);
    if (!y) {
        fprintf(stderr, "repose validate: cannot print the job (out of memory)\n");
        return RP_ERR_INTERNAL;
    }
    fputs(y, stdout);
    free(y);
    return RP_OK;
}
