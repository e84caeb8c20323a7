/* status.h - status codes and error messages shared by every layer.
 *
 * Library code never prints or exits: it returns an rp_status and, on
 * failure, fills an rp_error with one line of the form
 * "what failed <name>: why".  The command layer prints the message and
 * exits with the status value, so the values below ARE the documented
 * exit codes of the binary (README, `repose --help`).
 */
#ifndef REPOSE_STATUS_H
#define REPOSE_STATUS_H

#include <stddef.h>

typedef enum {
    RP_OK = 0,
    RP_ERR_INTERNAL = 1, /* out of memory, a bug, an unexpected library failure */
    RP_ERR_USAGE = 2,    /* bad command line */
    RP_ERR_JOB = 3,      /* invalid job file: syntax, unknown key, type, range */
    RP_ERR_NOCONV = 4,   /* a step did not converge and on_no_convergence: fail */
    RP_ERR_INPUT = 5,    /* DEM or source raster missing, unreadable, unusable */
    RP_ERR_OUTPUT = 6,   /* an output could not be written */
    RP_ERR_NUMERIC = 7,  /* NaN or Inf appeared in the solution */
    RP_ERR_LOCKED = 8,   /* another run holds the output folder */
    /* 9 is `repose compare --fail-below-iou` (cmd_compare.c) */
    RP_ERR_INTERRUPTED = 10, /* SIGINT/SIGTERM: checkpoint written, --resume continues */
    RP_ERR_BATCH = 11,   /* a batch finished, but some tiles failed */
    RP_DONE_NOT_CONVERGED = 12 /* finished and outputs written, but some steps did not
                                  converge (on_no_convergence: warn) */
} rp_status;

#define RP_ERROR_MSG_MAX 2048

typedef struct {
    rp_status code;
    char msg[RP_ERROR_MSG_MAX];
} rp_error;

/* Set e (when non-NULL) to code and a printf-formatted message; returns code. */
rp_status rp_fail(rp_error *e, rp_status code, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* Prefix the message already in e with "prefix: " (for adding context). */
void rp_error_prefix(rp_error *e, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));

/* Short human name of a status ("invalid job", "output error", ...). */
const char *rp_status_name(rp_status s);

#endif
