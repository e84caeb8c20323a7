/* job_time.c - the job's words for time: ISO 8601 instants (time.start)
 * and durations ("90s", "1.5h") as plain strings, for the parts of a job
 * that are not YAML scalars (a hyetograph's CSV file).  Instants are read
 * with strptime(3) and turned into seconds with timegm(3); nothing here
 * counts days by hand.
 */
#define _GNU_SOURCE /* strptime, timegm, tm_gmtoff */
#include "job_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

const char *rp_interp_name(rp_interp i)
{
    return i == RP_INTERP_LINEAR ? "linear" : "step";
}

/* The forms tried, longest first; %z takes "Z", "+02:00" and "+0200"
 * (glibc).  A form without a zone is UTC. */
static const struct {
    const char *fmt;
    int zone;
} time_forms[] = {
    {"%Y-%m-%dT%H:%M:%S%z", 1}, {"%Y-%m-%dT%H:%M:%S", 0}, {"%Y-%m-%d %H:%M:%S%z", 1},
    {"%Y-%m-%d %H:%M:%S", 0},   {"%Y-%m-%dT%H:%M%z", 1},  {"%Y-%m-%dT%H:%M", 0},
    {"%Y-%m-%d", 0},
};

int rp_job_parse_time(const char *s, long long *unix_s)
{
    if (!s)
        return -1;
    for (size_t k = 0; k < sizeof time_forms / sizeof *time_forms; k++) {
        struct tm tm;
        memset(&tm, 0, sizeof tm);
        const char *end = strptime(s, time_forms[k].fmt, &tm);
        if (!end || *end)
            continue;
        /* strptime takes 2024-02-30; timegm would roll it to March:
         * read back what timegm made and refuse a day that moved. */
        long off = time_forms[k].zone ? tm.tm_gmtoff : 0;
        struct tm want = tm;
        time_t t = timegm(&tm);
        if (t == (time_t)-1 && !(want.tm_year == 69 && want.tm_mon == 11 && want.tm_mday == 31))
            return -1;
        if (tm.tm_mday != want.tm_mday || tm.tm_mon != want.tm_mon || tm.tm_hour != want.tm_hour ||
            tm.tm_min != want.tm_min || tm.tm_sec != want.tm_sec)
            return -1;
        *unix_s = (long long)t - off;
        return 0;
    }
    return -1;
}

void rp_job_format_time(long long unix_s, char *buf, size_t size)
{
    time_t t = (time_t)unix_s;
    struct tm tm;
    if (!gmtime_r(&t, &tm) || strftime(buf, size, "%Y-%m-%dT%H:%M:%SZ", &tm) == 0)
        snprintf(buf, size, "%lld", unix_s);
}

int rp_job_parse_duration(const char *s, double *out_s)
{
    static const struct {
        const char *name;
        double s;
    } units[] = {{"", 1.0}, {"s", 1.0}, {"min", 60.0}, {"h", 3600.0}, {"d", 86400.0}};
    if (!s)
        return -1;
    while (*s == ' ')
        s++;
    char *end;
    double v = strtod(s, &end);
    if (end == s || !isfinite(v))
        return -1;
    while (*end == ' ')
        end++;
    size_t len = strlen(end);
    while (len > 0 && (end[len - 1] == ' ' || end[len - 1] == '\r'))
        len--;
    for (size_t k = 0; k < sizeof units / sizeof *units; k++)
        if (len == strlen(units[k].name) && strncmp(end, units[k].name, len) == 0) {
            *out_s = v * units[k].s;
            return isfinite(*out_s) ? 0 : -1;
        }
    return -1;
}
