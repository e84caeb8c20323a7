/* fuzz_job.c - libFuzzer target for the job parser (make fuzz).
 *
 * An input is a job file, optionally preceded by override lines
 * "--set KEY=VALUE\n" (at most 8), loaded with rp_job_load_buffer as if it
 * were <dir>/job.yaml in a scratch folder that holds a few tiles, so that
 * patterns can match.  Beyond "no crash, no leak, no undefined behaviour"
 * (ASan, UBSan) it checks the module's promises: a failure has a status of
 * the job module and a message; a success satisfies the invariants of
 * job.h, prints (rp_job_to_yaml), and the printed text loads again and
 * prints the same.  A broken promise aborts, which libFuzzer reports as a
 * crash with the input saved.
 */
#define _GNU_SOURCE
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "repose/job/job.h"

#define MAX_SETS 8

static char dir[64];
static char job_path[128];

static void touch(const char *name)
{
    char path[256];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "w");
    if (f)
        fclose(f);
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc, (void)argv;
    char tmpl[] = "/tmp/repose-fuzz-job-XXXXXX";
    if (!mkdtemp(tmpl))
        abort();
    snprintf(dir, sizeof dir, "%s", tmpl);
    snprintf(job_path, sizeof job_path, "%s/job.yaml", dir);
    char sub[128];
    snprintf(sub, sizeof sub, "%s/tiles", dir);
    mkdir(sub, 0700);
    touch("a.tif");
    touch("b.asc");
    touch("tiles/n1.tif");
    touch("tiles/n2.tif");
    touch("tiles/x[1].tif");
    return 0;
}

static void broken(const char *what, const char *detail, const char *text)
{
    fprintf(stderr, "fuzz_job: %s\n%s\n--- text ---\n%s\n", what, detail ? detail : "",
            text ? text : "");
    abort();
}

static void check_job(const rp_job *job)
{
    if (job->n_dems < 1 || !job->dems || job->dem != job->dems[0])
        broken("dem is not dems[0]", NULL, NULL);
    for (size_t k = 1; k < job->n_dems; k++)
        if (strcmp(job->dems[k - 1], job->dems[k]) >= 0)
            broken("dems not sorted and distinct", job->dems[k], NULL);
    if (!(job->end_s > 0) || !(job->step_s > 0) || job->step_s > job->end_s
        || !(job->output_every_s > 0) || job->output_every_s > job->end_s)
        broken("time out of its rules", NULL, NULL);
    if (!job->output_dir || !job->format || job->band < 1)
        broken("output or band unset", NULL, NULL);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char *buf = malloc(size + 1);
    if (!buf)
        return 0;
    memcpy(buf, data, size);
    buf[size] = '\0';

    const char *sets[MAX_SETS];
    size_t n_sets = 0;
    char *text = buf;
    while (n_sets < MAX_SETS && strncmp(text, "--set ", 6) == 0) {
        char *nl = strchr(text, '\n');
        if (!nl)
            break;
        *nl = '\0';
        sets[n_sets++] = text + 6;
        text = nl + 1;
    }
    size_t n = size - (size_t)(text - buf);

    rp_job job;
    rp_error err = {RP_OK, ""};
    rp_status st = rp_job_load_buffer(text, n, job_path, sets, n_sets, &job, &err);
    if (st != RP_OK) {
        if (st != RP_ERR_JOB && st != RP_ERR_USAGE && st != RP_ERR_INPUT)
            broken("unexpected status", err.msg, text);
        if (!err.msg[0] || !memchr(err.msg, '\0', sizeof err.msg))
            broken("failure without a message", NULL, text);
        if (job.dems || job.dem || job.sources || job.warnings)
            broken("a failed load left allocations in the job", err.msg, text);
        free(buf);
        return 0;
    }
    check_job(&job);
    char *yaml = rp_job_to_yaml(&job);
    if (!yaml)
        broken("rp_job_to_yaml failed", NULL, text);
    rp_job again;
    st = rp_job_load_buffer(yaml, strlen(yaml), job_path, NULL, 0, &again, &err);
    if (st != RP_OK)
        broken("the printed job does not load again", err.msg, yaml);
    char *yaml2 = rp_job_to_yaml(&again);
    if (!yaml2 || strcmp(yaml, yaml2) != 0)
        broken("the printed job prints differently once reloaded", yaml2, yaml);
    if (job.n_dems && job.dem_batch) {
        rp_job tile;
        if (rp_job_for_tile(&job, job.n_dems - 1, &tile, &err) != RP_OK)
            broken("rp_job_for_tile failed", err.msg, yaml);
        check_job(&tile);
        rp_job_free(&tile);
    }
    free(yaml);
    free(yaml2);
    rp_job_free(&again);
    rp_job_free(&job);
    free(buf);
    return 0;
}
