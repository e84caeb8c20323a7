/* status.c - filling rp_error messages; see status.h. */
#include "repose/core/status.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

rp_status rp_fail(rp_error *e, rp_status code, const char *fmt, ...)
{
    if (e) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(e->msg, sizeof e->msg, fmt, ap);
        va_end(ap);
        e->code = code;
    }
    return code;
}

void rp_error_prefix(rp_error *e, const char *fmt, ...)
{
    if (!e)
        return;
    char pre[512];
    char old[RP_ERROR_MSG_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(pre, sizeof pre, fmt, ap);
    va_end(ap);
    memcpy(old, e->msg, sizeof old);
    size_t np = strlen(pre);
    if (np + 2 >= sizeof e->msg)
        np = sizeof e->msg - 3;
    memcpy(e->msg, pre, np);
    e->msg[np] = ':';
    e->msg[np + 1] = ' ';
    size_t room = sizeof e->msg - np - 3;
    size_t no = strlen(old);
    if (no > room)
        no = room;
    memcpy(e->msg + np + 2, old, no);
    e->msg[np + 2 + no] = 0;
}

const char *rp_status_name(rp_status s)
{
    switch (s) {
    case RP_OK: return "ok";
    case RP_ERR_INTERNAL: return "internal error";
    case RP_ERR_USAGE: return "usage error";
    case RP_ERR_JOB: return "invalid job";
    case RP_ERR_NOCONV: return "no convergence";
    case RP_ERR_INPUT: return "input error";
    case RP_ERR_OUTPUT: return "output error";
    case RP_ERR_NUMERIC: return "numerical failure";
    case RP_ERR_LOCKED: return "output folder in use";
    case RP_ERR_INTERRUPTED: return "interrupted";
    case RP_ERR_BATCH: return "some tiles failed";
    case RP_DONE_NOT_CONVERGED: return "not_converged";
    }
    return "unknown status";
}
