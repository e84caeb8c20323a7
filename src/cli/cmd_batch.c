/* cmd_batch.c - a batch of tiles (`dem:` a list or patterns) and the
 * `batch-report` verb.
 *
 * A batch runs each tile of its share (--shard I/N) into
 * output.dir/<tile-stem>/, N at a time (--jobs N, a process each), and
 * writes its table (batch.csv and batch.json, or batch.shard-I-of-N.*).
 * It holds a lock on output.dir for its whole length (.repose.lock, or
 * .repose-shard-I-of-N.lock for a shard, so that the shards of one batch
 * share the folder while two copies of one batch do not): a second batch
 * exits at once (RP_ERR_LOCKED) naming the first.  A tile that another run
 * holds is `busy`, not failed.  The tables are staged and renamed into
 * place like every other output (outdir.h).  SIGINT and SIGTERM are passed
 * on to the running tiles, which stop with a checkpoint; the queued tiles
 * are `not run`, and the batch exits RP_ERR_INTERRUPTED.  --resume resumes
 * tiles with a checkpoint, skips complete ones and runs the rest;
 * --skip-done skips tiles whose outputs the same job made from the same
 * DEM content; --only-failed runs only the tiles that the last table lists
 * as failed and keeps the other rows.
 *
 * batch-report DIR merges the shard tables in DIR into one batch.csv and
 * batch.json.
 */
#define _GNU_SOURCE
#include "cmd_batch.h"

#include <dirent.h>
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "repose/cli/cmd.h"
#include "repose/io/outdir.h"
#include "repose/io/summary.h"
#include "cmd_args.h"

#define TABLE_MAX_BYTES (256L << 20)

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

static rp_status write_csv(const char *path, const rp_batch_row *rows, size_t n, rp_error *err)
{
    FILE *f = fopen(path, "w");
    if (!f)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s", path, strerror(errno));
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
    int bad = fflush(f) != 0 || ferror(f) || (fsync(fileno(f)) != 0 && errno != EINVAL);
    if (fclose(f) != 0 || bad)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s", path, strerror(errno));
    return RP_OK;
}

/* The table, staged in the batch's own staging folder and renamed into
 * output.dir (never through a link planted at its name). */
static rp_status write_tables(rp_outdir *bo, const char *job_file, const char *suffix,
                              const rp_batch_row *rows, size_t n, rp_error *err)
{
    char name[128], path[4400];
    snprintf(name, sizeof name, "batch%s.csv", suffix);
    rp_status st = write_csv(rp_outdir_path(bo, name, path, sizeof path), rows, n, err);
    snprintf(name, sizeof name, "batch%s.json", suffix);
    if (st == RP_OK)
        st = rp_batch_write_json(rp_outdir_path(bo, name, path, sizeof path), job_file, rows, n,
                                 err);
    if (st == RP_OK)
        st = rp_outdir_commit(bo, err);
    rp_outdir_unmask(bo, err->msg, sizeof err->msg);
    return st;
}

/* ---- the tiles ---------------------------------------------------------- */

typedef struct {
    rp_job job;  /* this tile as a job of its own */
    int have_job;
    const char *dem;
    char stem[256];
    tile_result res;
    pid_t pid;
    int fd;      /* read end of the child's result pipe */
    int done, started, keep_old; /* keep_old: --only-failed kept the last row */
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
            snprintf(t->res.message, sizeof t->res.message,
                     "the tile's process exited %d without a result", WEXITSTATUS(wstatus));
    }
    t->done = 1;
}

static void fail_tile(tile *t, rp_status st, const char *msg)
{
    t->res.status = st;
    snprintf(t->res.message, sizeof t->res.message, "%.1000s", msg);
    t->started = t->done = 1;
}

/* This shard's tiles, each a job of its own. */
static tile *make_tiles(const rp_job *job, int shard_i, int shard_n, size_t *nt)
{
    tile *tiles = calloc(job->n_dems ? job->n_dems : 1, sizeof *tiles);
    *nt = 0;
    for (size_t k = 0; tiles && k < job->n_dems; k++) {
        if ((int)(k % (size_t)shard_n) != shard_i - 1)
            continue;
        tile *t = &tiles[(*nt)++];
        t->dem = job->dems[k];
        rp_job_dem_stem(t->dem, t->stem, sizeof t->stem);
        rp_error e;
        if (!strncmp(t->stem, ".repose", 7))
            fail_tile(t, RP_ERR_INPUT, "the tile's stem starts with .repose, which names repose's "
                      "own files in output.dir: rename the DEM");
        else if (rp_job_for_tile(job, k, &t->job, &e) != RP_OK)
            fail_tile(t, e.code, e.msg);
        else
            t->have_job = 1;
    }
    return tiles;
}

/* --only-failed: the tiles the last table lists as failed run again; the
 * rest keep their rows.  RP_ERR_INPUT when there is no table. */
static rp_status only_failed(rp_outdir *bo, const char *suffix, tile *tiles, size_t nt,
                             rp_batch_row **old, size_t *n_old, rp_error *err)
{
    char name[128], *text = NULL;
    snprintf(name, sizeof name, "batch%s.json", suffix);
    rp_status st = rp_outdir_read(bo, name, 0, TABLE_MAX_BYTES, &text, err);
    if (st == RP_OK && !text)
        st = rp_fail(err, RP_ERR_INPUT, "--only-failed: <%s/%s> does not exist: there is no last "
                     "table to take the failed tiles from", bo->dir, name);
    if (st == RP_OK)
        st = rp_batch_read_json(text, old, n_old, err);
    free(text);
    if (st != RP_OK)
        return st;
    for (size_t k = 0; k < nt; k++) {
        if (tiles[k].done)
            continue;
        tiles[k].keep_old = 1; /* a tile not in the table is not a failed one */
        for (size_t j = 0; j < *n_old; j++)
            if (!strcmp((*old)[j].tile, tiles[k].stem))
                tiles[k].keep_old = strcmp((*old)[j].status, "failed") != 0;
        if (tiles[k].keep_old)
            tiles[k].started = tiles[k].done = 1;
    }
    return RP_OK;
}

static void run_tiles(tile *tiles, size_t nt, run_opts o, int jobs)
{
    size_t next = 0, running = 0;
    int forwarded = 0;
    while (next < nt || running > 0) {
        while (!*o.stop && next < nt && (int)running < jobs) {
            tile *t = &tiles[next++];
            if (t->done)
                continue;
            if (jobs == 1) {
                run_opts so = o;
                so.tile = t->stem;
                so.progress = 0;
                run_tile(&t->job, &so, &t->res);
                t->started = t->done = 1;
                if (*o.stop == SIGALRM) /* this tile's --timeout: the next one goes on */
                    *o.stop = 0;
                continue;
            }
            if (start_child(t, o) != 0) {
                fail_tile(t, RP_ERR_INTERNAL, strerror(errno));
                continue;
            }
            running++;
        }
        if (running == 0)
            break;
        if (*o.stop && !forwarded) { /* SIGINT/SIGTERM: each running tile stops with a checkpoint */
            for (size_t k = 0; k < nt; k++)
                if (tiles[k].started && !tiles[k].done)
                    kill(tiles[k].pid, (int)*o.stop);
            forwarded = 1;
        }
        int ws;
        pid_t pid = waitpid(-1, &ws, 0);
        if (pid < 0 && errno == EINTR)
            continue;
        if (pid < 0)
            break;
        for (size_t k = 0; k < nt; k++)
            if (tiles[k].started && !tiles[k].done && tiles[k].pid == pid) {
                finish_child(&tiles[k], ws);
                running--;
            }
    }
}

static const char *status_word(const tile *t)
{
    if (!t->started)
        return "not run";
    switch (t->res.status) {
    case RP_OK: return t->res.skipped ? "skipped" : "ok";
    case RP_DONE_NOT_CONVERGED: return "not_converged";
    case RP_ERR_INTERRUPTED: return "interrupted";
    case RP_ERR_LOCKED: return "busy";
    default: return "failed";
    }
}

static void tile_row(const tile *t, rp_batch_row *r)
{
    r->tile = t->stem;
    r->dem = t->dem;
    r->output_dir = t->have_job ? t->job.output_dir : "";
    r->exit_code = t->started ? (int)t->res.status : RP_ERR_INTERRUPTED;
    r->status = status_word(t);
    r->message = t->started ? t->res.message : "not started: the batch was interrupted";
    r->lake_count = t->res.lake_count;
    r->lake_area_m2 = t->res.lake_area_m2;
    r->lake_volume_m3 = t->res.lake_volume_m3;
    r->mass_error_max_abs = t->res.mass_error_max_abs;
    r->iterations = t->res.iterations;
    r->wall_seconds = t->res.wall_seconds;
}

/* The batch's exit status from its rows: an interruption first, then
 * failures, then unconverged steps; busy and skipped tiles count as
 * neither. */
static int batch_status(const rp_batch_row *rows, size_t n, const run_opts *o, const char *where,
                        size_t *count)
{
    size_t c[6] = {0}; /* ok, skipped, not converged, failed, interrupted, busy */
    for (size_t k = 0; k < n; k++) {
        const char *s = rows[k].status;
        c[!strcmp(s, "skipped") ? 1 : !strcmp(s, "not_converged") ? 2
          : !strcmp(s, "failed") ? 3 : !strcmp(s, "busy") ? 5
          : strcmp(s, "ok") ? 4 : 0]++;
    }
    run_log(o, c[2] || c[3] || c[4] || c[5],
            "batch: %zu tiles, %zu ok, %zu skipped, %zu not converged, %zu failed, %zu "
            "interrupted or not run, %zu busy (another run holds them); table in <%s>", n, c[0],
            c[1], c[2], c[3], c[4], c[5], where);
    if (count)
        *count = c[3];
    return c[4] ? RP_ERR_INTERRUPTED : c[3] ? RP_ERR_BATCH : c[2] ? RP_DONE_NOT_CONVERGED : RP_OK;
}

int run_batch(const rp_job *job, run_opts o, const batch_opts *b)
{
    char suffix[64] = "", lock[96] = ".repose.lock", stage[96] = ".repose-partial";
    if (b->shard_n > 1) {
        snprintf(suffix, sizeof suffix, ".shard-%d-of-%d", b->shard_i, b->shard_n);
        snprintf(lock, sizeof lock, ".repose%s.lock", suffix);
        snprintf(stage, sizeof stage, ".repose%s-partial", suffix);
    }
    rp_outdir bo;
    rp_error err = {RP_OK, ""};
    rp_status st = rp_outdir_open_named(&bo, job->output_dir, lock, stage, 0, &err);
    if (st != RP_OK) {
        run_log(&o, 1, "error: batch: %s", err.msg);
        return st;
    }
    size_t nt = 0, n_old = 0;
    rp_batch_row *old = NULL;
    tile *tiles = make_tiles(job, b->shard_i, b->shard_n, &nt);
    rp_batch_row *rows = tiles ? calloc(nt ? nt : 1, sizeof *rows) : NULL;
    if (!rows)
        st = rp_fail(&err, RP_ERR_INTERNAL, "out of memory");
    if (st == RP_OK && b->only_failed)
        st = only_failed(&bo, suffix, tiles, nt, &old, &n_old, &err);
    if (st == RP_OK) {
        run_log(&o, 0, "batch of %zu tiles%s, %d at a time", nt,
                b->shard_n > 1 ? " (this shard's share)" : "", b->jobs);
        o.tile_folder = 1;
        run_tiles(tiles, nt, o, b->jobs);
        for (size_t k = 0; k < nt; k++) {
            tile_row(&tiles[k], &rows[k]);
            for (size_t j = 0; tiles[k].keep_old && j < n_old; j++)
                if (!strcmp(old[j].tile, tiles[k].stem))
                    rows[k] = old[j];
        }
        st = write_tables(&bo, job->job_path, suffix, rows, nt, &err);
    }
    int rc = st;
    if (st != RP_OK) {
        run_log(&o, 1, "error: %s", err.msg);
        rp_outdir_discard(&bo);
    } else {
        char where[4400];
        snprintf(where, sizeof where, "%s/batch%s.csv", job->output_dir, suffix);
        rc = batch_status(rows, nt, &o, where, NULL);
    }
    rp_outdir_close(&bo);
    free(rows);
    rp_batch_rows_free(old, n_old);
    for (size_t k = 0; tiles && k < nt; k++)
        if (tiles[k].have_job)
            rp_job_free(&tiles[k].job);
    free(tiles);
    return rc;
}

/* ---- batch-report --------------------------------------------------------- */

static void usage_report(FILE *f)
{
    fprintf(f, "usage: repose batch-report DIR\n"
               "  merge the shard tables of a batch (DIR/batch.shard-I-of-N.json, written by\n"
               "  `repose run --shard I/N`) into DIR/batch.csv and DIR/batch.json, one row\n"
               "  per tile (sorted; a tile in several tables: the last table's row).\n"
               "exit status: 0 every tile ok, 11 some failed, 12 some not converged, 10 some\n"
               "interrupted or not run, 5 no shard table, 8 DIR in use by another run\n");
}

static int shard_table(const char *name)
{
    int i, n;
    char tail[8];
    return sscanf(name, "batch.shard-%d-of-%d.jso%1s", &i, &n, tail) == 3 && !strcmp(tail, "n") &&
           strlen(name) < 100;
}

static int cmp_name(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

typedef struct {
    const rp_batch_row *row;
    size_t order; /* the row's place over all tables, in table-name order */
} ranked_row;

static int cmp_ranked(const void *a, const void *b)
{
    const ranked_row *x = a, *y = b;
    int c = strcmp(x->row->tile, y->row->tile);
    return c ? c : (x->order > y->order) - (x->order < y->order);
}

/* One row per tile, sorted by tile; of a tile's rows the last one. */
static size_t merge_rows(const rp_batch_row *all, size_t n, rp_batch_row *out)
{
    ranked_row *r = malloc((n ? n : 1) * sizeof *r);
    if (!r)
        return (size_t)-1;
    for (size_t k = 0; k < n; k++)
        r[k] = (ranked_row){&all[k], k};
    qsort(r, n, sizeof *r, cmp_ranked);
    size_t m = 0;
    for (size_t k = 0; k < n; k++)
        if (k + 1 == n || strcmp(r[k].row->tile, r[k + 1].row->tile))
            out[m++] = *r[k].row;
    free(r);
    return m;
}

/* Every shard table of the folder, read without following links. */
static rp_status read_shards(rp_outdir *bo, rp_batch_row **all, size_t *n_all, size_t *tables,
                             rp_error *err)
{
    DIR *d = opendir(bo->dir);
    char *names[4096];
    size_t nn = 0;
    struct dirent *e;
    while (d && (e = readdir(d)) && nn < 4096)
        if (shard_table(e->d_name) && (names[nn] = strdup(e->d_name)))
            nn++;
    if (d)
        closedir(d);
    qsort(names, nn, sizeof *names, cmp_name);
    rp_status st = RP_OK;
    for (size_t k = 0; k < nn && st == RP_OK; k++) {
        char *text = NULL;
        rp_batch_row *rows = NULL;
        size_t n = 0;
        if ((st = rp_outdir_read(bo, names[k], 0, TABLE_MAX_BYTES, &text, err)) || !text)
            continue;
        if ((st = rp_batch_read_json(text, &rows, &n, err)) != RP_OK)
            rp_error_prefix(err, "<%s/%s>", bo->dir, names[k]);
        rp_batch_row *grown = st == RP_OK ? realloc(*all, (*n_all + n + 1) * sizeof *grown) : NULL;
        if (st == RP_OK && grown) {
            memcpy(grown + *n_all, rows, n * sizeof *rows);
            *all = grown;
            *n_all += n;
            (*tables)++;
            free(rows);
        } else {
            rp_batch_rows_free(rows, n);
            if (st == RP_OK)
                st = rp_fail(err, RP_ERR_INTERNAL, "out of memory");
        }
        free(text);
    }
    for (size_t k = 0; k < nn; k++)
        free(names[k]);
    return st;
}

int rp_cmd_batch_report(int argc, char **argv)
{
    const char *dir = NULL;
    int n_operands = 0;
    int rc = rp_args_parse("batch-report", argc, argv, NULL, 0, &dir, 1, 1, &n_operands, "DIR",
                           usage_report);
    if (rc != 0)
        return rc < 0 ? RP_OK : rc;
    run_opts o;
    memset(&o, 0, sizeof o);
    rp_outdir bo;
    rp_error err = {RP_OK, ""};
    rp_batch_row *all = NULL;
    size_t n = 0, tables = 0;
    rp_status st = rp_outdir_open(&bo, dir, 0, &err);
    if (st == RP_OK)
        st = read_shards(&bo, &all, &n, &tables, &err);
    if (st == RP_OK && tables == 0)
        st = rp_fail(&err, RP_ERR_INPUT, "<%s> holds no shard table (batch.shard-I-of-N.json)",
                     dir);
    size_t m = 0;
    rp_batch_row *merged = st == RP_OK ? calloc(n ? n : 1, sizeof *merged) : NULL;
    if (st == RP_OK && (!merged || (m = merge_rows(all, n, merged)) == (size_t)-1))
        st = rp_fail(&err, RP_ERR_INTERNAL, "out of memory");
    if (st == RP_OK)
        st = write_tables(&bo, "", "", merged, m, &err);
    if (st != RP_OK) {
        fprintf(stderr, "repose batch-report: %s\n", err.msg);
        rp_outdir_discard(&bo);
        rc = st;
    } else {
        char where[4400];
        snprintf(where, sizeof where, "%s/batch.csv (from %zu shard tables)", dir, tables);
        rc = batch_status(merged, m, &o, where, NULL);
    }
    rp_outdir_close(&bo);
    free(merged);
    rp_batch_rows_free(all, n);
    return rc;
}
