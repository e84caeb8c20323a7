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
#include <unistd.h>

#include "repose/cli/cmd.h"
#include "cmd_args.h"
#include "cmd_batch.h"
#include "repose/job/job.h"
#include "repose/io/raster.h"
#include "repose/io/summary.h"
#include "run_tile.h"

static volatile sig_atomic_t g_stop;

/* SIGINT, SIGTERM, and SIGALRM of the --timeout timer: the run stops at
 * the next look at the flag (within a fraction of a second: every method
 * looks inside its long loops) with a checkpoint. */
static void on_signal(int sig)
{
    g_stop = sig;
}

static void usage_run(FILE *f)
{
    fprintf(f,
            "usage: repose run JOB.yaml [--set KEY=VALUE]... [--quiet] [--log FILE]\n"
            "                  [--max-cells N] [--max-memory BYTES] [--timeout DURATION]\n"
            "                  [--resume] [--skip-done] [--only-failed] [--jobs N] [--shard I/N]\n"
            "  (every option also as --name=VALUE; -- ends the options)\n"
            "  --set KEY=VALUE  override a job key (solver.r2=8, time.step=30min, dem=[a.tif,b.tif])\n"
            "  --quiet          only warnings and errors on stderr (for cron)\n"
            "  --log FILE       append every log line to FILE as well\n"
            "  --max-cells N    refuse DEMs of more cells (default %zu)\n"
            "  --max-memory B   memory a run may take (2G, 500M; default: MemAvailable,\n"
            "                   shared by --jobs); a DEM that needs more is refused (exit 5)\n"
            "  --timeout D      stop a run (each tile of a batch) after D (90s, 2h) with a\n"
            "                   checkpoint, exit 10; --resume continues\n"
            "  --resume         continue from the checkpoint; without one, skip complete\n"
            "                   outputs of the same job and run the rest\n"
            "  --skip-done      skip runs whose complete outputs the same job made from the\n"
            "                   same DEM content (listed as skipped)\n"
            "  --only-failed    a batch: run only the tiles the last batch.csv lists as failed\n"
            "  --jobs N         run N tiles of a batch at once, one process each\n"
            "  --shard I/N      run only tiles I, I+N, I+2N, ... (1 <= I <= N) of the sorted list\n",
            (size_t)RP_DEFAULT_MAX_CELLS);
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

static void install_handlers(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal; /* no SA_RESTART: a batch's waitpid wakes up */
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGALRM, &sa, NULL);
}

/* "repose run ARGS... --resume", shell-quoted: what the resume hint prints
 * and the checkpoint records. */
static char *resume_command(int argc, char **argv, int resume)
{
    char *args = rp_args_command_line(argc, argv, resume ? NULL : "--resume");
    size_t n = args ? strlen(args) + 8 : 0;
    char *s = args ? malloc(n) : NULL;
    if (s)
        snprintf(s, n, "repose %s", args);
    free(args);
    return s;
}

int rp_cmd_run(int argc, char **argv)
{
    run_opts o = {.max_cells = RP_DEFAULT_MAX_CELLS, .jobs = 1, .stop = &g_stop};
    batch_opts b = {.jobs = 1, .shard_i = 1, .shard_n = 1};
    const char *job_path = NULL, *log_path = NULL;
    const char **sets = calloc((size_t)argc + 1, sizeof *sets);
    size_t n_sets = 0;
    int shard[2] = {1, 1}, n_operands = 0;
    if (!sets)
        return RP_ERR_INTERNAL;
    const rp_opt opts[] = {
        {.name = "set", .kind = RP_OPT_LIST, .dest = sets, .n = &n_sets},
        {.name = "quiet", .kind = RP_OPT_FLAG, .dest = &o.quiet},
        {.name = "resume", .kind = RP_OPT_FLAG, .dest = &o.resume},
        {.name = "skip-done", .kind = RP_OPT_FLAG, .dest = &o.skip_done},
        {.name = "only-failed", .kind = RP_OPT_FLAG, .dest = &b.only_failed},
        {.name = "log", .kind = RP_OPT_STRING, .dest = &log_path},
        {.name = "max-cells", .kind = RP_OPT_COUNT, .dest = &o.max_cells, .min = 1, .max = 1e18,
         .what = "a number of cells >= 1"},
        {.name = "max-memory", .kind = RP_OPT_CUSTOM, .dest = &o.max_memory,
         .parse = rp_arg_bytes, .what = "a size such as 2G, 500M or 8GiB"},
        {.name = "timeout", .kind = RP_OPT_CUSTOM, .dest = &o.timeout_s,
         .parse = rp_arg_duration, .what = "a duration > 0 such as 90s, 10min or 2h"},
        {.name = "jobs", .kind = RP_OPT_INT, .dest = &b.jobs, .min = 1, .max = 256,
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
    for (int a = 1; a < argc; a++) /* as given, for messages */
        if (!strncmp(argv[a], "--timeout", 9))
            o.timeout_text = argv[a][9] == '=' ? argv[a] + 10 : a + 1 < argc ? argv[a + 1] : "";
    b.shard_i = shard[0];
    b.shard_n = shard[1];
    o.jobs = b.jobs;
    char *command = resume_command(argc, argv, o.resume);
    o.command = command;
    if (log_path && !(o.log = fopen(log_path, "a"))) {
        fprintf(stderr, "repose run: cannot open log file <%s>: %s\n", log_path, strerror(errno));
        free(sets);
        free(command);
        return RP_ERR_OUTPUT;
    }
    o.progress = !o.quiet && isatty(STDERR_FILENO);

    rp_job job;
    rp_error err = {RP_OK, ""};
    install_handlers(); /* before the job loads: a signal from now on stops the run cleanly */
    rp_status st = rp_job_load_ex(job_path, sets, n_sets, &job, &err);
    free(sets);
    if (st != RP_OK) {
        run_log(&o, 1, "error: %s", err.msg);
        rc = st;
    } else {
        for (size_t k = 0; k < job.n_warnings; k++)
            run_log(&o, 1, "warning: %s", job.warnings[k]);
        if (b.only_failed && !(job.dem_batch || b.shard_n > 1)) {
            run_log(&o, 1, "error: --only-failed takes a batch (a list or pattern in dem:)");
            rc = RP_ERR_USAGE;
        } else if (job.dem_batch || b.shard_n > 1) {
            rc = run_batch(&job, o, &b);
        } else {
            tile_result res;
            rc = run_tile(&job, &o, &res);
        }
        rp_job_free(&job);
    }
    /* The run's exit code stands (its outputs are in place or not on their
     * own account), but a log that could not be written is said. */
    int log_bad = o.log && ferror(o.log);
    if (o.log && fclose(o.log) != 0)
        log_bad = 1;
    if (log_bad)
        fprintf(stderr, "repose run: warning: the log file <%s> could not be written in full "
                "(a full disk?); the exit code is the run's\n", log_path);
    free(command);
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
    /* the resolved job is validate's product: a short write is an error */
    if (fflush(stdout) != 0 || ferror(stdout)) {
        fprintf(stderr, "repose validate: cannot write the job to standard output: %s\n",
                strerror(errno));
        return RP_ERR_OUTPUT;
    }
    return RP_OK;
}
