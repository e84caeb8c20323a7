/* main.c - the repose binary: dispatch a verb; say how to use it. */
#include <stdio.h>
#include <string.h>

#include "repose/cli/cmd.h"
#include "repose/core/status.h"

static void help(FILE *f)
{
    fprintf(f,
            "repose %s - water and granular material on a DEM (variational model, Phys. Rev. E 1997)\n"
            "\n"
            "usage:\n"
            "  repose run JOB.yaml [--set KEY=VALUE]... [--quiet] [--log FILE] [--max-cells N]\n"
            "                 [--max-memory B] [--timeout D] [--resume] [--skip-done]\n"
            "                 [--only-failed] [--jobs N] [--shard I/N]\n"
            "                                 run a job: depth, surface, flux, lakes rasters,\n"
            "                                 series.h5 and summary.json in output.dir\n"
            "                                 (a batch of tiles: output.dir/<tile>/, batch.csv)\n"
            "  repose validate JOB.yaml [--set KEY=VALUE]...\n"
            "                                 check a job and print it resolved with defaults\n"
            "  repose fill DEM OUT_DIR [--repose-angle-deg A] [--boundary open|closed]\n"
            "                 [--nodata outlet|wall] [--connectivity 4|8] [--format DRIVER]\n"
            "                                 steady state: depression-filled (or sand) surface\n"
            "  repose compare REFERENCE CANDIDATE [--threshold-m T] [--align | --by-pixel]\n"
            "                 [--format text|json|csv]\n"
            "                 [--dem DEM] [--fail-below-iou X]\n"
            "                                 lake extents and depths of two rasters\n"
            "  repose batch-report DIR        merge a sharded batch's tables in DIR into\n"
            "                                 batch.csv and batch.json\n"
            "  repose VERB --help             the options of one verb\n"
            "  repose --help | --version\n"
            "\n"
            "exit codes:\n"
            "  0 success            1 internal error or out of memory\n"
            "  2 usage error        3 invalid job file (message names file:line:column and key)\n"
            "  4 a step did not converge with solver.on_no_convergence: fail\n"
            "  5 input error (DEM or source raster missing, unreadable, all nodata, too large)\n"
            "  6 output error (folder not writable, disk full)\n"
            "  7 numerical failure (NaN or Inf; the step and iteration are named)\n"
            "  8 the output folder is in use by another run (its pid and start time are named)\n"
            "  9 repose compare: IoU below --fail-below-iou\n"
            "  10 stopped by SIGINT/SIGTERM or --timeout (within 2 s, the step in progress\n"
            "     abandoned); a checkpoint of the last whole step is written (none\n"
            "     when stopped in the set-up), --resume continues\n"
            "  11 a batch finished, but some tiles failed (see batch.csv)\n"
            "  12 finished and outputs written, but some steps did not converge\n"
            "     (solver.on_no_convergence: warn; the warnings name the steps and checks)\n"
            "A failed run never puts an output in place; summary.json marks a finished run.\n",
            REPOSE_VERSION);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        help(stderr);
        return RP_ERR_USAGE;
    }
    const char *v = argv[1];
    if (!strcmp(v, "--help") || !strcmp(v, "-h") || !strcmp(v, "help")) {
        help(stdout);
        return RP_OK;
    }
    if (!strcmp(v, "--version")) {
        printf("repose %s (commit %s)\n", REPOSE_VERSION, rp_build_commit());
        return RP_OK;
    }
    if (!strcmp(v, "run"))
        return rp_cmd_run(argc - 1, argv + 1);
    if (!strcmp(v, "validate"))
        return rp_cmd_validate(argc - 1, argv + 1);
    if (!strcmp(v, "fill"))
        return rp_cmd_fill(argc - 1, argv + 1);
    if (!strcmp(v, "compare"))
        return rp_cmd_compare(argc - 1, argv + 1);
    if (!strcmp(v, "batch-report"))
        return rp_cmd_batch_report(argc - 1, argv + 1);
    fprintf(stderr, "repose: unknown verb <%s>; try `repose --help`\n", v);
    return RP_ERR_USAGE;
}
